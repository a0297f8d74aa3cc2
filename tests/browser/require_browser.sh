# Sourced by the browser tests: exits 77 (ctest: skipped) unless Debian's Chromium and the npm
# packages (playwright-core, openseadragon) that tools/quickstart.sh installs are present.
# Sets `here` (this folder), `root` (the source tree) and `chromium`.
here="$(cd "$(dirname "${BASH_SOURCE[1]}")" && pwd)"
root="$(cd "$here/../.." && pwd)"
chromium="${SOFFIT_CHROMIUM:-/usr/bin/chromium}"
if [ ! -x "$chromium" ] || [ ! -d "$root/node_modules/playwright-core" ] ||
   [ ! -d "$root/node_modules/openseadragon" ]; then
  echo "skipped: needs $chromium and npm packages (run tools/quickstart.sh test)"
  exit 77
fi
