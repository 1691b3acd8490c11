#!/usr/bin/env bash
cd /tmp/fresh
echo "== $(date -u +%H:%M:%S) commit $(git rev-parse --short HEAD), $(nproc) cores, $(lscpu | grep 'Model name' | sed 's/ \+/ /g')"
t() { local s=$(date +%s); "$@"; local rc=$?; echo "== ($(( $(date +%s) - s )) s, exit $rc): $*"; }
t cargo build --release 2>&1 | tail -3
t cargo run --release -- train --env four-rooms --method risc --preset interactive --steps 20000 --out runs/smoke-risc
t cargo run --release -- train --env four-rooms --method rc --preset interactive --steps 20000 --out runs/smoke-rc
t cargo run --release -- train --env four-rooms --method risc --preset tuned --steps 50000 --out runs/risc-four-rooms
t cargo run --release -- train --env four-rooms --method rc --preset tuned --steps 50000 --out runs/rc-four-rooms
t cargo run --release -- figure3 --runs runs/rc-four-rooms runs/risc-four-rooms --out runs/fig3/fig3.png
echo "== done $(date -u +%H:%M:%S)"
