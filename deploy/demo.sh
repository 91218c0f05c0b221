#!/usr/bin/env bash
# The main job on the default data: renders the default scene headless and writes out/demo.png.
# Called by ./lensroom demo with the tool directory as $1.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
BIN="$1"; shift
mkdir -p "$ROOT/out"
"$BIN/lensroom-info" --gpu
if [[ ! -x "$BIN/lensroom-render" ]]; then
  echo "demo: lensroom-render is not built yet (the renderer issue adds it)" >&2
  exit 1
fi
"$BIN/lensroom-render" "$ROOT/scenes/default.json" --out "$ROOT/out/demo.png" "$@"
echo "demo: wrote $ROOT/out/demo.png"
