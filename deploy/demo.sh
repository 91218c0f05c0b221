#!/usr/bin/env bash
# The main job on the default data: renders the default scene headless and writes out/demo.png.
# Called by ./lensroom demo with the tool directory as $1; extra arguments go to lensroom-render
# (e.g. --size 512x512 --step 0.25 --backend cpu).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
BIN="$1"; shift
mkdir -p "$ROOT/out"
"$BIN/lensroom-info" --gpu || echo "demo: no EGL/GL device here; the CPU reference renders anyway" >&2
if [[ ! -x "$BIN/lensroom-render" ]]; then
  echo "demo: lensroom-render is not built" >&2
  exit 1
fi
echo "demo: scene $ROOT/scenes/default.json (Colin27 head MR as context, brain ch2bet in a cylinder lens)"
"$BIN/lensroom-render" "$ROOT/scenes/default.json" --out "$ROOT/out/demo.png" "$@"
echo "demo: wrote $ROOT/out/demo.png"
