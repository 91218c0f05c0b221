#!/usr/bin/env bash
# The demo on the default data. Called by ./lensroom demo with the tool directory as $1.
#
#   ./lensroom demo                  with a display (DISPLAY or WAYLAND_DISPLAY): the server on the
#                                    default scene, the meeting-room window and a client window per
#                                    role (radiologist, surgeon); Ctrl-C stops everything.
#                                    Without a display: the scripted meeting (lensroom-meeting)
#                                    writes every view's frames and a contact sheet to out/demo/.
#   ./lensroom demo --headless ...   the scripted meeting even with a display; further arguments
#                                    go to lensroom-meeting (e.g. --size 256x256, --renderer cpu)
#   ./lensroom demo --render ...     the single image: the default scene rendered headless to
#                                    out/demo.png; further arguments go to lensroom-render
#                                    (e.g. --size 512x512 --step 0.25 --backend cpu)
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
BIN="$1"; shift
SCENE="$ROOT/scenes/default.json"
mode=auto
case "${1:-}" in
  --render) mode=render; shift ;;
  --headless) mode=headless; shift ;;
  --window|--windows) mode=windows; shift ;;
esac
if [[ "$mode" == auto ]]; then
  if [[ -n "${DISPLAY:-}" || -n "${WAYLAND_DISPLAY:-}" ]]; then mode=windows; else mode=headless; fi
fi
need() { [[ -x "$BIN/$1" ]] || { echo "demo: $BIN/$1 is not built" >&2; exit 1; }; }
mkdir -p "$ROOT/out"

if [[ "$mode" == render ]]; then
  need lensroom-render
  "$BIN/lensroom-info" --gpu || echo "demo: no EGL/GL device here; the CPU reference renders anyway" >&2
  echo "demo: scene $SCENE (Colin27 head MR as context, brain ch2bet in a cylinder lens)"
  "$BIN/lensroom-render" "$SCENE" --out "$ROOT/out/demo.png" "$@"
  echo "demo: wrote $ROOT/out/demo.png"
  exit 0
fi

if [[ "$mode" == headless ]]; then
  need lensroom-meeting
  need lensroom-serve
  echo "demo: no display: a scripted meeting on $SCENE (./lensroom demo --render for one image)"
  exec "$BIN/lensroom-meeting" --out "$ROOT/out/demo" --scene "$SCENE" "$@"
fi

# With a display: the server, the meeting-room screen and one window per role.
need lensroom-serve
need lensroom-client
log="$ROOT/out/demo-server.log"
pids=()
stop() {
  trap - INT TERM EXIT
  local p
  for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done
  for p in "${pids[@]}"; do wait "$p" 2>/dev/null || true; done
  echo "demo: stopped (server log: $log)"
}
trap stop EXIT
trap 'exit 130' INT TERM
"$BIN/lensroom-serve" --port 0 --scene "$SCENE" >"$log" 2>&1 &
pids+=($!)
url=""
# The server loads the volumes before it listens (seconds; up to a minute on a loaded machine).
for _ in $(seq 1 600); do
  url=$(grep -o 'ws://127\.0\.0\.1:[0-9]*/' "$log" | head -n 1 || true)
  [[ -n "$url" ]] && break
  kill -0 "${pids[0]}" 2>/dev/null || { cat "$log" >&2; echo "demo: lensroom-serve ended" >&2; exit 1; }
  sleep 0.2
done
[[ -n "$url" ]] || { cat "$log" >&2; echo "demo: lensroom-serve did not start listening" >&2; exit 1; }
token() { sed -n "s/^token for $1 ([a-z]*): //p" "$log" | head -n 1; }
rad=$(token radiologist); sur=$(token surgeon); obs=$(token observer)
echo "demo: server $url on $SCENE"
echo "demo: tokens  radiologist $rad  surgeon $sur  observer $obs"
echo "demo: join from elsewhere with ./lensroom client $url --token TOKEN"
web="http${url#ws}"
echo "demo: or in a browser: ${web}#token=TOKEN (the meeting-room screen: ${web}#room=1&token=$obs)"
"$BIN/lensroom-client" "$url" --token "$obs" --room --windowed --size 960x540 --name "Meeting room" &
pids+=($!)
"$BIN/lensroom-client" "$url" --token "$rad" --name Radiologist --size 512x512 &
pids+=($!)
"$BIN/lensroom-client" "$url" --token "$sur" --name Surgeon --size 512x512 &
pids+=($!)
echo "demo: meeting-room window and a window each for the radiologist and the surgeon (F1: keys);"
echo "demo: Ctrl-C stops them all"
# Runs until Ctrl-C, or until every window is closed.
wait "${pids[@]:1}" || true
