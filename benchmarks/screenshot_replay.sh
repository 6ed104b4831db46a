#!/usr/bin/env bash
# Headless Chromium screenshot of a replay.html (the manual check of issue 6, item 3).
#
#   benchmarks/screenshot_replay.sh runs/x/replay.html [out.png] [virtual_time_ms]
#
# Installs Debian's `chromium` when it is missing (needs root and the package mirror).
# Software WebGL (SwiftShader); no network: the replay is self-contained.  virtual_time_ms
# (default 8000) is how long the page runs before the shot: the recording plays from load,
# so a longer budget shows more of the drawing (after the run's length, all of it).
set -euo pipefail
html=$(realpath "${1:?usage: $0 replay.html [out.png] [virtual_time_ms]}")
png=$(realpath -m "${2:-/tmp/replay.png}")
budget=${3:-8000}
if ! command -v chromium >/dev/null 2>&1; then
    if [ "$(id -u)" = 0 ]; then
        apt-get update -q && DEBIAN_FRONTEND=noninteractive apt-get install -y -q chromium
    else
        echo "chromium is not installed (Debian: apt-get install chromium)" >&2
        exit 1
    fi
fi
profile=$(mktemp -d)
trap 'rm -rf "$profile"' EXIT
# Headless Chromium now and then hangs after taking no shot: cap each try, try twice.
shoot() {
    rm -f "$png"
    timeout -k 5 "${SCREENSHOT_TIMEOUT_S:-90}" chromium --headless --no-sandbox --disable-gpu \
        --use-gl=swiftshader --enable-unsafe-swiftshader --disable-background-networking \
        --disable-component-update --disable-sync --no-first-run --user-data-dir="$profile" \
        --window-size=1280,800 --virtual-time-budget="$budget" --screenshot="$png" \
        "file://$html" 2>/dev/null || true
    [ -s "$png" ]
}
shoot || shoot || { echo "chromium took no screenshot of $html" >&2; exit 1; }
echo "$png"
