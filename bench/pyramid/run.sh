#!/usr/bin/env bash
# bench/pyramid: soffit pyramid against libvips (dzsave, tiffsave --pyramid) on the same
# real-looking gigapixel input, in one invocation, alternating, with wall time, CPU time, peak
# RSS (/usr/bin/time -v) and megapixels per second for each, and the ratios.
#
#   bench/pyramid/run.sh [--side N] [--big-side N] [--rounds R] [--memory M] [--work DIR]
#                        [--report]
#
#   --side N      the input is N x N pixels (default 32768: 1.07 gigapixels)
#   --big-side N  a second input for the memory-flatness run, soffit only (default 65536:
#                 4.3 gigapixels; 0 skips it)
#   --rounds R    alternating rounds of every peer (default 1)
#   --memory M    soffit's --memory (default 256MiB)
#   --work DIR    where inputs (kept between runs) and outputs go (default build/bench-pyramid)
#   --report      only print the summary of the rows already in DIR/results.tsv
#
# The machine is shared and wall times are noisy; the CPU-time ratios (user + system) stay
# fair under load, so both are printed.
#
# Needs a build (tools/quickstart.sh test builds one), vips (libvips-tools) and /usr/bin/time.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
SIDE=32768 BIG_SIDE=65536 ROUNDS=1 MEMORY=256MiB WORK="$ROOT/build/bench-pyramid" REPORT_ONLY=0
while [ $# -gt 0 ]; do
  case "$1" in
    --side) SIDE="$2"; shift 2 ;;
    --big-side) BIG_SIDE="$2"; shift 2 ;;
    --rounds) ROUNDS="$2"; shift 2 ;;
    --memory) MEMORY="$2"; shift 2 ;;
    --work) WORK="$2"; shift 2 ;;
    --report) REPORT_ONLY=1; shift ;;
    *) echo "unknown option $1" >&2; exit 2 ;;
  esac
done
RESULTS="$WORK/results.tsv"

# Means per peer, megapixels per second, and soffit / vips ratios.
summary() {
  awk -F'\t' -v mem="$MEMORY" '
  NR == 1 { next }
  { n[$1]++; px[$1] = $2; wall[$1] += $3; cpu[$1] += $4; if ($5 > rss[$1]) rss[$1] = $5; order[$1] = order[$1] ? order[$1] : NR }
  END {
    printf "\n%-20s %12s %9s %9s %10s %9s\n", "peer", "megapixels", "wall s", "cpu s", "peak MiB", "MP/s"
    for (k in n) keys[order[k]] = k
    for (i = 2; i <= NR; i++) if (i in keys) { k = keys[i]
      w = wall[k] / n[k]; mps[k] = px[k] / 1e6 / w
      printf "%-20s %12.0f %9.2f %9.2f %10.1f %9.1f\n", k, px[k] / 1e6, w, cpu[k] / n[k], rss[k], mps[k] }
    printf "\nratios (soffit / vips; throughput > 1, CPU time and memory < 1 favour soffit), soffit --memory %s\n", mem
    if (("soffit tiff" in n) && ("vips tiffsave" in n))
      printf "  tiff: throughput %.2fx (wall), CPU time %.2fx, peak RSS %.2fx\n", mps["soffit tiff"] / mps["vips tiffsave"], cpu["soffit tiff"] / n["soffit tiff"] / (cpu["vips tiffsave"] / n["vips tiffsave"]), rss["soffit tiff"] / rss["vips tiffsave"]
    if (("soffit dzi" in n) && ("vips dzsave" in n))
      printf "  dzi:  throughput %.2fx (wall), CPU time %.2fx, peak RSS %.2fx\n", mps["soffit dzi"] / mps["vips dzsave"], cpu["soffit dzi"] / n["soffit dzi"] / (cpu["vips dzsave"] / n["vips dzsave"]), rss["soffit dzi"] / rss["vips dzsave"]
    if (("soffit tiff+dzi" in n) && ("vips dzsave" in n) && ("vips tiffsave" in n))
      printf "  both outputs: soffit one pass %.1f s vs vips two runs %.1f s\n", wall["soffit tiff+dzi"] / n["soffit tiff+dzi"], wall["vips tiffsave"] / n["vips tiffsave"] + wall["vips dzsave"] / n["vips dzsave"]
    if (("soffit tiff (big)" in n) && ("soffit tiff" in n))
      printf "  memory flatness: peak RSS %.1f MiB at %.0f MP vs %.1f MiB at %.0f MP (%+.1f%%)\n", rss["soffit tiff (big)"], px["soffit tiff (big)"] / 1e6, rss["soffit tiff"], px["soffit tiff"] / 1e6, 100 * (rss["soffit tiff (big)"] / rss["soffit tiff"] - 1)
    if (("soffit dzi (big)" in n) && ("soffit dzi" in n))
      printf "  memory flatness (dzi): %.1f MiB vs %.1f MiB (%+.1f%%)\n", rss["soffit dzi (big)"], rss["soffit dzi"], 100 * (rss["soffit dzi (big)"] / rss["soffit dzi"] - 1)
  }' "$RESULTS"
  echo "raw rows: $RESULTS"
  [ -s "$WORK/memory.log" ] && { echo "soffit's memory lines:"; cat "$WORK/memory.log"; }
  return 0
}
if [ "$REPORT_ONLY" = 1 ]; then summary; exit 0; fi

SOFFIT="$ROOT/build/tools/soffit"
TEXTURE="$ROOT/build/bench/soffit_bench_texture"
for f in "$SOFFIT" "$TEXTURE" /usr/bin/time; do
  [ -x "$f" ] || { echo "bench/pyramid: missing $f (build first: tools/quickstart.sh test)" >&2; exit 1; }
done
command -v vips >/dev/null || { echo "bench/pyramid: vips not found (apt-get install libvips-tools)" >&2; exit 1; }
mkdir -p "$WORK"
printf 'name\tpixels\twall_s\tcpu_s\trss_mib\n' > "$RESULTS"
: > "$WORK/memory.log"

make_input() {  # SIDE -> path
  local side="$1" path="$WORK/input_${1}.tif"
  if [ ! -f "$path" ]; then
    echo "making ${side}x${side} input $path" >&2
    "$TEXTURE" "$path.tmp" "$side" "$side" && mv "$path.tmp" "$path"
  fi
  echo "$path"
}

# run NAME PIXELS COMMAND...: times the command, appends a row, removes its outputs after.
run() {
  local name="$1" pixels="$2"; shift 2
  local log="$WORK/time.log"
  rm -rf "$WORK/out" && mkdir -p "$WORK/out"
  sync
  /usr/bin/time -v "$@" > "$WORK/run.log" 2> "$log" || { echo "$name failed:" >&2; tail -5 "$log" >&2; exit 1; }
  awk -v name="$name" -v px="$pixels" -F': ' '
    /Elapsed \(wall clock\)/ { n = split($2, t, ":"); wall = (n == 3) ? t[1]*3600 + t[2]*60 + t[3] : t[1]*60 + t[2] }
    /User time/ { user = $2 } /System time/ { sys = $2 }
    /Maximum resident set size/ { rss = $2 / 1024 }
    END { printf "%s\t%.0f\t%.2f\t%.2f\t%.1f\n", name, px, wall, user + sys, rss }' "$log" >> "$RESULTS"
  tail -1 "$RESULTS" >&2
  # soffit's own account of its memory (tile cache and Deep Zoom seam peaks), per run.
  grep '^memory' "$WORK/run.log" | sed "s/^memory */$name: /" >> "$WORK/memory.log" || true
  rm -rf "$WORK/out"
}

IN="$(make_input "$SIDE")"
PIXELS=$((SIDE * SIDE))
for round in $(seq "$ROUNDS"); do
  run "soffit tiff" "$PIXELS" "$SOFFIT" --quiet pyramid "$IN" -o "$WORK/out/s" --format tiff --memory "$MEMORY" --scratch "$WORK/out"
  run "vips tiffsave" "$PIXELS" vips tiffsave "$IN" "$WORK/out/v.tif" --tile --pyramid --compression jpeg --Q 85 --tile-width 256 --tile-height 256 --bigtiff
  run "soffit dzi" "$PIXELS" "$SOFFIT" --quiet pyramid "$IN" -o "$WORK/out/s" --format dzi --memory "$MEMORY" --scratch "$WORK/out"
  run "vips dzsave" "$PIXELS" vips dzsave "$IN" "$WORK/out/v" --suffix ".jpeg[Q=85]" --tile-size 254 --overlap 1
  run "soffit tiff+dzi" "$PIXELS" "$SOFFIT" --quiet pyramid "$IN" -o "$WORK/out/s" --format tiff,dzi --memory "$MEMORY" --scratch "$WORK/out"
done
if [ "$BIG_SIDE" -gt 0 ]; then
  BIG="$(make_input "$BIG_SIDE")"
  run "soffit tiff (big)" $((BIG_SIDE * BIG_SIDE)) "$SOFFIT" --quiet pyramid "$BIG" -o "$WORK/out/s" --format tiff --memory "$MEMORY" --scratch "$WORK/out"
  run "soffit dzi (big)" $((BIG_SIDE * BIG_SIDE)) "$SOFFIT" --quiet pyramid "$BIG" -o "$WORK/out/s" --format dzi --memory "$MEMORY" --scratch "$WORK/out"
fi

summary
