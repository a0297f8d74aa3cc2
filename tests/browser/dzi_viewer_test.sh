#!/usr/bin/env bash
# ctest browser/dzi_viewer_test: `soffit pyramid` writes a Deep Zoom pyramid of an awkwardly
# sized image, and OpenSeadragon in headless Chromium loads every zoom level of it with no
# failed tile request and no console error (tests/browser/dzi_viewer_check.mjs).
# Usage: dzi_viewer_test.sh SOFFIT OIIOTOOL NODE. Exit 77 (skipped) when Chromium or the npm
# packages are missing; tools/quickstart.sh installs both.
set -euo pipefail
soffit="$1" oiiotool="$2" node="$3"
source "$(dirname "$0")/require_browser.sh"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
# 2049 x 1031: odd sizes at every level, so edge tiles and the 1x1 level are exercised.
"$oiiotool" --pattern fill:topleft=0.9,0.2,0.1:topright=0.1,0.8,0.2:bottomleft=0.2,0.3,0.9:bottomright=0.9,0.9,0.9 2049x1031 3 \
  --pattern checker:width=37:height=37 2049x1031 3 --mul -o "$work/in.png"
"$soffit" --quiet pyramid "$work/in.png" -o "$work/out" --format dzi
"$node" "$here/dzi_viewer_check.mjs" "$work/out.dzi" "$work/shot.png"
