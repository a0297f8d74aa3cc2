#!/usr/bin/env bash
# soffit quickstart: the README's two commands.
#
#   tools/quickstart.sh demo   install what is missing, build (Release), generate the built-in
#                              synthetic bridge survey and run what the pipeline has on it
#   tools/quickstart.sh test   install what is missing, build, run every test (ctest)
#
# Installs Debian packages with apt-get (through sudo when not root), only those missing, so a
# second run installs nothing. Environment: SOFFIT_BUILD_DIR (default build/),
# SOFFIT_JOBS (default: all cores), SOFFIT_DEMO_DIR (default build/demo).
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
BUILD_DIR="${SOFFIT_BUILD_DIR:-$ROOT/build}"
JOBS="${SOFFIT_JOBS:-$(nproc)}"
DEMO_DIR="${SOFFIT_DEMO_DIR:-$BUILD_DIR/demo}"

# What the build needs. openimageio-tools and python3-imath are listed because Debian 12's
# OpenImageIO and Imath CMake configs refer to files those packages ship.
BUILD_PACKAGES=(
  cmake g++ make pkg-config
  libopenimageio-dev openimageio-tools python3-imath libopenexr-dev
  libeigen3-dev libceres-dev libopencv-dev libtbb-dev libtiff-dev libzstd-dev libjpeg-dev
  libpng-dev libdeflate-dev
  nlohmann-json3-dev libcli11-dev
)
# What the tests need besides: GoogleTest, and the peers that open our outputs.
TEST_PACKAGES=(
  libgtest-dev libgmock-dev
  libvips-tools libtiff-tools gdal-bin openslide-tools
  chromium
)

log() { printf 'quickstart: %s\n' "$*" >&2; }
die() { printf 'quickstart: error: %s\n' "$*" >&2; exit 1; }

as_root() {
  if [ "$(id -u)" -eq 0 ]; then "$@"
  elif command -v sudo >/dev/null 2>&1; then sudo "$@"
  else die "need root to install packages (no sudo): $*"
  fi
}

install_packages() {
  local missing=()
  local p
  for p in "$@"; do
    if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
      missing+=("$p")
    fi
  done
  [ ${#missing[@]} -eq 0 ] && return 0
  log "installing ${missing[*]}"
  as_root env DEBIAN_FRONTEND=noninteractive apt-get update -qq >/dev/null
  as_root env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends \
    "${missing[@]}" >/dev/null || die "apt-get install failed for: ${missing[*]}"
}

# OpenSeadragon (the viewer) and playwright-core (browser tests) come from npm, pinned in
# package.json / package-lock.json. Node.js itself comes with the machine or from Debian.
install_node_modules() {
  if ! command -v npm >/dev/null 2>&1; then install_packages nodejs npm; fi
  if [ ! -f "$ROOT/node_modules/.package-lock.json" ] ||
     [ "$ROOT/package-lock.json" -nt "$ROOT/node_modules/.package-lock.json" ]; then
    log "installing npm packages (package-lock.json)"
    (cd "$ROOT" && npm ci --no-audit --no-fund --loglevel=error >/dev/null) ||
      die "npm ci failed"
  fi
}

build() {
  log "configuring and building in $BUILD_DIR (Release, $JOBS jobs)"
  cmake -S "$ROOT" -B "$BUILD_DIR" -DCMAKE_BUILD_TYPE=Release -DSOFFIT_BUILD_TESTS="$1" >/dev/null
  cmake --build "$BUILD_DIR" -j "$JOBS"
}

cmd_test() {
  install_packages "${BUILD_PACKAGES[@]}" "${TEST_PACKAGES[@]}"
  install_node_modules
  build ON
  log "running the tests"
  ctest --test-dir "$BUILD_DIR" --output-on-failure
}

cmd_demo() {
  install_packages "${BUILD_PACKAGES[@]}" "${TEST_PACKAGES[@]}"
  install_node_modules
  build ON
  local soffit="$BUILD_DIR/tools/soffit"
  log "generating the demo survey in $DEMO_DIR"
  "$soffit" synth --preset demo --seed 1 -o "$DEMO_DIR"
  "$soffit" info "$DEMO_DIR/survey.json"
  log "running the whole mosaic job on it"
  "$soffit" mosaic "$DEMO_DIR/survey.json" --select --memory 1GiB -o "$DEMO_DIR/mosaic"
  cat <<MSG

Demo survey:    $DEMO_DIR/survey.json  (ground truth in $DEMO_DIR/truth/)
Pyramidal TIFF: $DEMO_DIR/mosaic/mosaic.tif
Deep Zoom:      $DEMO_DIR/mosaic/mosaic.dzi
Cracks:         $DEMO_DIR/mosaic/cracks/  (mask, density, heatmap, polylines, crack_stats.csv)
Report:         $DEMO_DIR/mosaic/report.html  (alignment error against the truth included)
Viewer:         $DEMO_DIR/mosaic/viewer/index.html  (open it in a browser, from disk; crack and
                density layers have toggles)
MSG
}

case "${1:-}" in
  demo) cmd_demo ;;
  test) cmd_test ;;
  *) echo "usage: tools/quickstart.sh demo|test" >&2; exit 2 ;;
esac
