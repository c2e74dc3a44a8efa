#!/usr/bin/env bash
# Runs `vlf view` on a virtual X server (Xvfb), drives it with a few keys and a
# mouse drag (when xdotool is available), and saves a screenshot of the screen
# as docs/images/viewer.png. Needs no GPU and no real display.
#
# Environment (all optional):
#   FIELD   field file to view (default: target/vlf-demo/demo.vlf, built if missing)
#   WIDTH   window width  (default 480)
#   HEIGHT  window height (default 360)
#   OUT     screenshot file (default docs/images/viewer.png)
#   SECONDS_TOTAL  how long the viewer runs (default 12)
#   VIEW_ARGS      more options for `vlf view` (e.g. "--budget-ms 20 --reconstruction lens";
#                  "--stats --budget-ms 100000" reports, once a second, the frame rate while
#                  moving at full resolution)
#   MOVE_SECONDS   how long the forward key is held (default 0.8)
set -euo pipefail

cd "$(dirname "$0")/.."
ROOT=$(pwd)
WIDTH=${WIDTH:-480}
HEIGHT=${HEIGHT:-360}
OUT=${OUT:-$ROOT/docs/images/viewer.png}
FIELD=${FIELD:-$ROOT/target/vlf-demo/demo.vlf}
SECONDS_TOTAL=${SECONDS_TOTAL:-12}
VIEW_ARGS=${VIEW_ARGS:-}
MOVE_SECONDS=${MOVE_SECONDS:-0.8}
VLF=$ROOT/target/release/vlf

say() { echo "viewer-xvfb: $*" >&2; }

# 1. Tools.
need=()
command -v Xvfb >/dev/null || need+=(xvfb)
command -v import >/dev/null || need+=(imagemagick)
command -v xdotool >/dev/null || need+=(xdotool)
command -v xwd >/dev/null || need+=(x11-apps)
if [ ${#need[@]} -gt 0 ]; then
    if command -v apt-get >/dev/null; then
        SUDO=""
        [ "$(id -u)" -ne 0 ] && command -v sudo >/dev/null && SUDO=sudo
        say "installing ${need[*]} (and the X libraries minifb loads)"
        $SUDO apt-get update -qq || true
        DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y --no-install-recommends \
            xvfb x11-apps imagemagick libxcursor1 libxi6 libxkbcommon-x11-0 xdotool \
            || say "could not install everything; going on with what is there"
    else
        say "missing ${need[*]} and no apt-get: install them by hand"
    fi
fi
command -v Xvfb >/dev/null || { say "Xvfb is required"; exit 1; }
command -v import >/dev/null || { say "ImageMagick's import is required"; exit 1; }

# 2. The program and a field.
cargo build --release --quiet
if [ ! -f "$FIELD" ]; then
    say "building the demo field into $(dirname "$FIELD")"
    "$VLF" demo -o "$(dirname "$FIELD")" -n 100 -m 8 >/dev/null
fi

# 3. A virtual X server on a free display number.
DISPLAY_NO=99
while [ -e "/tmp/.X${DISPLAY_NO}-lock" ] || [ -e "/tmp/.X11-unix/X${DISPLAY_NO}" ]; do
    DISPLAY_NO=$((DISPLAY_NO + 1))
done
export DISPLAY=":${DISPLAY_NO}"
unset WAYLAND_DISPLAY
WORK=$(mktemp -d)
XVFB_PID=""
VLF_PID=""
cleanup() {
    [ -n "$VLF_PID" ] && kill "$VLF_PID" 2>/dev/null || true
    [ -n "$XVFB_PID" ] && kill "$XVFB_PID" 2>/dev/null || true
    [ -n "$VLF_PID" ] && wait "$VLF_PID" 2>/dev/null || true
    [ -n "$XVFB_PID" ] && wait "$XVFB_PID" 2>/dev/null || true
    rm -rf "$WORK"
}
trap cleanup EXIT
Xvfb "$DISPLAY" -screen 0 "${WIDTH}x${HEIGHT}x24" -nolisten tcp >"$WORK/xvfb.log" 2>&1 &
XVFB_PID=$!
for _ in $(seq 50); do
    [ -e "/tmp/.X11-unix/X${DISPLAY_NO}" ] && break
    sleep 0.1
done
[ -e "/tmp/.X11-unix/X${DISPLAY_NO}" ] || { say "Xvfb did not start:"; cat "$WORK/xvfb.log" >&2; exit 1; }
say "Xvfb on $DISPLAY (${WIDTH}x${HEIGHT})"

# 4. The viewer.
"$VLF" view "$FIELD" --width "$WIDTH" --height "$HEIGHT" --quit-after "$SECONDS_TOTAL" \
    --screenshot-dir "$ROOT/target/viewer-xvfb" $VIEW_ARGS >"$WORK/view.log" 2>&1 &
VLF_PID=$!
sleep 2
kill -0 "$VLF_PID" 2>/dev/null || { say "vlf view stopped:"; cat "$WORK/view.log" >&2; exit 1; }

# 5. Walk a little: forward, turn by dragging, zoom out, then rest so the
#    full-resolution frame comes back.
# minifb polls the keyboard once per frame: hold each key long enough to be seen.
tap() { xdotool keydown "$1"; sleep 0.15; xdotool keyup "$1"; }
if command -v xdotool >/dev/null; then
    WID=$(xdotool search --sync --limit 1 --name "vlf view" 2>/dev/null || true)
    if [ -n "$WID" ]; then
        xdotool windowfocus "$WID" 2>/dev/null || true
        xdotool mousemove --window "$WID" $((WIDTH / 2)) $((HEIGHT / 2))
        xdotool keydown w; sleep "$MOVE_SECONDS"; xdotool keyup w
        xdotool mousedown 1
        for _ in $(seq 10); do xdotool mousemove_relative -- -3 1; sleep 0.05; done
        xdotool mouseup 1
        xdotool keydown d; sleep 0.3; xdotool keyup d
        tap x
        sleep 2
        tap p
        sleep 1
    else
        say "no viewer window found by xdotool; taking the screenshot without input"
        sleep 3
    fi
else
    say "xdotool not available: waiting instead of sending keys"
    sleep 4
fi

# 6. The screenshot of the screen (the window fills it).
mkdir -p "$(dirname "$OUT")"
import -window root "$WORK/screen.png"
mv "$WORK/screen.png" "$OUT"
say "screenshot: $OUT"

# 7. Let the viewer finish and print its frame statistics.
if command -v xdotool >/dev/null; then tap Escape 2>/dev/null || true; fi
wait "$VLF_PID" || { say "vlf view failed:"; cat "$WORK/view.log" >&2; VLF_PID=""; exit 1; }
VLF_PID=""
cat "$WORK/view.log"
