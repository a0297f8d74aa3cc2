#!/usr/bin/env bash
# ctest browser/mosaic_viewer_test: the viewer `soffit mosaic` writes for the tiny synthetic
# survey (the demo's tiny variant), with its crack and density layers, opens from file:// in
# headless Chromium; viewer_check.mjs zooms to the deepest level and back, toggles every layer,
# requires no failed request, no console error and a non-blank centre, and requires the crack
# mask to be a sparse overlay (switching it off changes under a quarter of the view).
# Usage: mosaic_viewer_test.sh SOFFIT NODE. Exit 77 (skipped) when Chromium or the npm
# packages are missing; tools/quickstart.sh installs both.
set -euo pipefail
soffit="$1" node="$2"
source "$(dirname "$0")/require_browser.sh"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
"$soffit" --quiet synth --preset tiny -o "$work/survey"
"$soffit" --quiet mosaic "$work/survey/survey.json" -o "$work/out" --memory 1GiB
for f in mosaic.dzi cracks/cracks_mask.dzi cracks/crack_heatmap.dzi viewer/index.html; do
  [ -f "$work/out/$f" ] || { echo "missing $f"; exit 1; }
done
"$node" "$here/viewer_check.mjs" "$work/out/viewer/index.html" "$work/shot.png" cracks
