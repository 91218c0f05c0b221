#!/usr/bin/env bash
# Error against time for every mode, the head, CT and phantom scenes, with the Pareto front.
# Usage: ./lensroom bench error_time [SCENE.json ...] [--size N] [--frames N] [--out DIR] [--quick] [--reuse-reference]
# Tables on stdout; DIR/error_time.{csv,json} and the plot DIR/error_time.png (DIR: out/bench).
set -euo pipefail
BIN="${LENSROOM_BIN:?run through ./lensroom bench error_time}"
out=out/bench
args=("$@")
# A question for the benchmark itself: no run, no plot.
for a in "$@"; do
  [[ "$a" == -h || "$a" == --help || "$a" == --version ]] && exec "$BIN/lensroom-bench-error_time" "$@"
done
for ((i = 0; i < ${#args[@]}; i++)); do
  [[ "${args[$i]}" == --out && $((i + 1)) -lt ${#args[@]} ]] && out="${args[$((i + 1))]}"
done
"$BIN/lensroom-bench-error_time" "$@"
/usr/bin/python3 bench/plot_error_time.py "$out/error_time.csv" "$out/error_time.png"
