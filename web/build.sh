#!/usr/bin/env bash
# Builds the playground into dist/ without trunk: cargo (wasm32, release) + wasm-bindgen
# --target web + web/index.html with a module loader. Same page as `trunk build --release`.
# Usage: web/build.sh [dist-dir, default target/dist]      (needs wasm-bindgen at the Cargo.lock version on PATH)
set -euo pipefail
cd "$(dirname "$0")/.."
DIST=${1:-target/dist}
TARGET_DIR=${CARGO_TARGET_DIR:-target}
want=$(awk '/^name = "wasm-bindgen"$/{getline; gsub(/[^0-9.]/,""); print; exit}' Cargo.lock)
have=$(wasm-bindgen --version 2>/dev/null | awk '{print $2}')
if [ "$have" != "$want" ]; then
  echo "wasm-bindgen $want is needed (found '${have:-none}'): cargo install wasm-bindgen-cli --version $want" >&2
  exit 1
fi
# WEB_PROFILE=dev reuses the wasm test build's artifacts (CI); the default is release.
PROFILE=${WEB_PROFILE:-release}
if [ "$PROFILE" = dev ]; then
  cargo build --locked --target wasm32-unknown-unknown --bin playground
  OUT_DIR=debug
else
  cargo build --locked --release --target wasm32-unknown-unknown --bin playground
  OUT_DIR=release
fi
mkdir -p "$DIST"
cp web/worker.js "$DIST/worker.js"   # the training worker (loads playground.js)
wasm-bindgen --target web --no-typescript --out-dir "$DIST" --out-name playground \
  "$TARGET_DIR/wasm32-unknown-unknown/$OUT_DIR/playground.wasm"
loader='<script type="module">
    import init, * as risc from "./playground.js";
    // Test hook once the module is ready: risc.risc_test_play(), risc.risc_test_status().
    init().then(() => { window.risc = risc; }).catch(e => window.rischowError(String(e)));
  </script>'
# Drop the trunk link, insert the loader.
python3 - "$DIST/index.html" "$loader" <<'PY'
import sys
src = open("web/index.html").read()
out, loader = sys.argv[1], sys.argv[2]
lines = [l for l in src.splitlines() if "data-trunk" not in l]
open(out, "w").write("\n".join(lines).replace("<!--NO-TRUNK-LOADER-->", loader) + "\n")
PY
python3 web/gallery.py "$DIST"   # the viewer's gallery of committed runs (dist/runs/)
web/book.sh "$DIST"              # the book at dist/docs/
echo "built $DIST/ ($(du -h "$DIST/playground_bg.wasm" | cut -f1) wasm)"
