#!/usr/bin/env bash
# Against VTK 9.1, side by side in one run: Colin27, shaded and unshaded, 256x256 and 512x512.
# Usage: ./lensroom bench vtk [--frames N] [--sizes 256,512] [--quick]
# For each scene: our export (volume placement, TF points, lighting, camera) -> VTK's GPU and
# fixed-point mappers under Xvfb -> our CPU reference at step 0.125 and the GL raycaster at several
# steps -> one table per scene in out/bench/vtk/SCENE/ (vtk-compare.{csv,json}, every PNG).
set -euo pipefail
BIN="${LENSROOM_BIN:?run through ./lensroom bench vtk}"
frames=5
sizes=256,512
quick=()
while [[ $# -gt 0 ]]; do
  case "$1" in
    --frames) frames="$2"; shift 2 ;;
    --sizes) sizes="$2"; shift 2 ;;
    --quick) quick=(--quick); frames=2; shift ;;
    -h | --help) sed -n '2,6s/^# //p' "$0"; exit 0 ;;
    *) echo "bench vtk: unknown argument $1" >&2; exit 2 ;;
  esac
done
for scene in scenes/bench-vtk-colin.json scenes/bench-vtk-colin-unshaded.json; do
  name=$(basename "$scene" .json)
  out="out/bench/vtk/$name"
  mkdir -p "$out"
  "$BIN/lensroom-bench-error_time_peer" export "$scene" "$out/export.json"
  # VTK is built for GLX: a virtual X server per run (-a picks a free display number).
  xvfb-run -a -s "-screen 0 1024x768x24" /usr/bin/python3 bench/vtk_peer.py "$out/export.json" "$out" \
    --sizes "$sizes" --steps 0.5 --frames "$frames" --warmup 2
  echo
  echo "## $name"
  "$BIN/lensroom-bench-error_time_peer" compare "$scene" "$out" --sizes "$sizes" --frames "$frames" \
    --out "$out" "${quick[@]}"
done
