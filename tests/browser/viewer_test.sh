#!/usr/bin/env bash
# ctest browser/viewer_test: the viewer page `soffit viewer` (and `soffit mosaic`) writes opens
# from file:// in headless Chromium, zooms to the deepest level and back, toggles every layer,
# with no failed request, no console error and a non-blank centre (viewer_check.mjs).
# Usage: viewer_test.sh SOFFIT OIIOTOOL NODE. Exit 77 (skipped) when Chromium or the npm
# packages are missing; tools/quickstart.sh installs both.
set -euo pipefail
soffit="$1" oiiotool="$2" node="$3"
source "$(dirname "$0")/require_browser.sh"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
"$oiiotool" --pattern fill:topleft=0.9,0.2,0.1:topright=0.1,0.8,0.2:bottomleft=0.2,0.3,0.9:bottomright=0.9,0.9,0.9 3001x1703 3 \
  --pattern checker:width=41:height=41 3001x1703 3 --mul -o "$work/in.png"
"$soffit" --quiet pyramid "$work/in.png" -o "$work/mosaic" --format dzi
"$soffit" --quiet pyramid "$work/in.png" -o "$work/overlay" --format dzi --dzi-format png
"$soffit" viewer "$work/mosaic.dzi" --layer "Overlay=$work/overlay.dzi" --gsd-mm 0.5 -o "$work/viewer"
"$node" "$here/viewer_check.mjs" "$work/viewer/index.html" "$work/shot.png"
