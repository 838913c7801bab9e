#!/bin/sh
# docs/console.png: the caregiver web console during a simulated YCB session, taken by
# Debian's headless Chromium. Usage: tools/console-screenshot.sh [OUT.png] [SECONDS]
# (run from the repo root after `cargo build --bin dgui`; uses 127.0.4.x only).
set -eu
out=${1:-docs/console.png}
wait_s=${2:-30}
dgui=${DGUI:-target/debug/dgui}
profile=$(mktemp -d)
"$dgui" sim --web 127.0.4.1:8090 --blocks 2 --robot 127.0.4.10 --glasses 127.0.4.11 \
  >"$profile/sim.log" 2>&1 &
sim=$!
trap 'kill "$sim" 2>/dev/null || true; rm -rf "$profile"' EXIT
sleep "$wait_s"
mkdir -p "$(dirname "$out")"
chromium --headless --no-sandbox --disable-gpu --disable-quic --no-first-run \
  --disable-background-networking --disable-component-update --disable-sync \
  --user-data-dir="$profile/chromium" --window-size=1280,900 --virtual-time-budget=4000 \
  --screenshot="$out" http://127.0.4.1:8090/ 2>/dev/null
echo "wrote $out"
