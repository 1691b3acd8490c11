#!/usr/bin/env bash
# Builds the book (docs/, mdBook) into DIST/docs/, where the page's "The risc book" link
# points. Usage: web/book.sh DIST      (web/build.sh and trunk's post-build hook run it)
# Without mdbook on PATH the dist gets a one-page note saying how to build the book, and a
# warning goes to stderr; CI installs mdbook, and its browser test reads the real book.
set -euo pipefail
cd "$(dirname "$0")/.."
DIST=${1:?usage: web/book.sh DIST}
mkdir -p "$DIST"
OUT="$(cd "$DIST" && pwd)/docs"
rm -rf "$OUT"
if command -v mdbook >/dev/null; then
  mdbook build docs --dest-dir "$OUT" >/dev/null
else
  echo "warning: mdbook is not on PATH, so $OUT holds a note instead of the book" \
       "(cargo install mdbook --version 0.5.4)" >&2
  mkdir -p "$OUT"
  cat >"$OUT/index.html" <<'HTML'
<!DOCTYPE html><html lang="en"><head><meta charset="utf-8"><title>risc book (not built)</title></head>
<body><p>This playground was built without mdBook, so the book is not here. Read its sources in
the repository's <code>docs/src/</code>, or install mdBook
(<code>cargo install mdbook --version 0.5.4</code>) and build the playground again.</p></body></html>
HTML
fi
