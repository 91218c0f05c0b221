#!/usr/bin/env bash
# Against VTK 9.1, side by side in one run: Colin27, shaded and unshaded, 256x256 and 512x512.
# Usage: ./lensroom bench vtk [--frames N] [--sizes 256,512] [--quick]
# For each scene: our export (volume placement, TF points, lighting, camera) -> VTK's GPU and
# fixed-point mappers under Xvfb, each at sample distances 0.5-4 mm and image sample distances
# 1 and 2 -> our CPU reference at step 0.125 and the GL raycaster at several steps and resolution
# scales -> one table per scene in out/bench/vtk/SCENE/ (vtk-compare.{csv,json}, every PNG), and
# the two error-against-time fronts compared level by level (the headline: the worst ratio).
set -euo pipefail
BIN="${LENSROOM_BIN:?run through ./lensroom bench vtk}"
frames=5
sizes=256,512
quick=()
# VTK's own two knobs, swept as ours are: SampleDistance (in voxels of the finest dataset, as
# our step) and ImageSampleDistance (a ray every N pixels, the image interpolated between).
vtk_steps=0.5,1,2,4
vtk_isds=1,2
while [[ $# -gt 0 ]]; do
  case "$1" in
    --frames) frames="$2"; shift 2 ;;
    --sizes) sizes="$2"; shift 2 ;;
    --quick) quick=(--quick); frames=2; vtk_steps=0.5,2; shift ;;
    -h | --help) sed -n '2,8s/^# //p' "$0"; exit 0 ;;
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
    --sizes "$sizes" --steps "$vtk_steps" --image-sample-distances "$vtk_isds" \
    --frames "$frames" --warmup 2
  echo
  echo "## $name"
  "$BIN/lensroom-bench-error_time_peer" compare "$scene" "$out" --sizes "$sizes" --frames "$frames" \
    --out "$out" "${quick[@]}"
done
