#!/usr/bin/env bash
# TensorBoard over a 4rooms sweep, photographed by headless Chromium.
#   risc sweep assets/sweeps/tensorboard-demo.toml          # 8 runs, ~8 min on 2 cores
#   bash assets/results/tensorboard/screenshot.sh [runs/sweeps/tensorboard-demo] [venv]
# Needs `pip install tensorboard` in the venv (default target/py-venv) and Debian's chromium.
set -euo pipefail
logdir=${1:-runs/sweeps/tensorboard-demo}
venv=${2:-target/py-venv}
out=$(dirname "$0")
port=6123
"$venv/bin/tensorboard" --logdir "$logdir" --port "$port" --host localhost \
  >/tmp/risc-tensorboard.log 2>&1 &
tb=$!
trap 'kill $tb 2>/dev/null || true' EXIT
for _ in $(seq 150); do
  curl -sf "http://localhost:$port/data/runs" >/dev/null && break
  sleep 0.2
done
curl -sf "http://localhost:$port/data/runs" >/dev/null || { cat /tmp/risc-tensorboard.log; exit 1; }
shoot() { # name, URL fragment
  chromium --headless=new --no-sandbox --use-angle=swiftshader --enable-unsafe-swiftshader --hide-scrollbars \
    --window-size=1600,1100 --virtual-time-budget=20000 \
    --screenshot="$out/$1.png" "http://localhost:$port/$2" 2>/dev/null
}
shoot scalars '?darkMode=false#scalars&tagFilter=eval%2Fsuccess%7Ctrain%2Fswitch_rate%7Cphases%2Fforward%2Flength'
shoot fig3-images '?darkMode=false#images&tagFilter=fig3%2Fsuccess_forward'
ls -la "$out"/*.png
