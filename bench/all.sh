#!/usr/bin/env bash
# Every table of bench/README.md in one run: error_time, vtk, dissertation, raycast, sculpt, shaders, server_load, live.
# Usage: ./lensroom bench all [--quick]   (output also kept in out/bench/all.txt)
set -euo pipefail
: "${LENSROOM_BIN:?run through ./lensroom bench all}"
quick=()
case "${1:-}" in
  "") ;;
  --quick) quick=(--quick) ;;
  -h | --help) sed -n '2,3s/^# //p' "$0"; exit 0 ;;
  *) echo "bench all: unknown argument $1 (--quick or --help)" >&2; exit 2 ;;
esac
mkdir -p out/bench
{
  echo "# lensroom bench all, $(date -u +%Y-%m-%dT%H:%MZ), $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2-), $(nproc) cores"
  echo "# load average at start: $(cut -d' ' -f1-3 /proc/loadavg)"
  bash bench/error_time.sh "${quick[@]}"
  bash bench/vtk.sh "${quick[@]}"
  "$LENSROOM_BIN/lensroom-bench-dissertation" "${quick[@]}"
  "$LENSROOM_BIN/lensroom-bench-raycast" --size 256
  "$LENSROOM_BIN/lensroom-bench-sculpt" "${quick[@]}"
  "$LENSROOM_BIN/lensroom-bench-shaders"
  "$LENSROOM_BIN/lensroom-bench-server_load" "${quick[@]}"
  "$LENSROOM_BIN/lensroom-bench-live"
  echo "# load average at end: $(cut -d' ' -f1-3 /proc/loadavg)"
} 2>&1 | tee out/bench/all.txt
