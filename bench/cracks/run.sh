#!/usr/bin/env bash
# bench/cracks: soffit cracks on a real-looking concrete mosaic (bench/pyramid's texture maker,
# a pyramidal JPEG TIFF at 0.5 mm/px with synthetic cracks), with wall time, CPU time, peak RSS
# (/usr/bin/time -v) and megapixels per second; run at two sizes to show peak RSS stays flat.
#
#   bench/cracks/run.sh [--sides "8192 16384"] [--memory 512MiB] [--threads N] [--work DIR]
#
# Needs a build (tools/quickstart.sh test builds one) and /usr/bin/time.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
SIDES="8192 16384" MEMORY=512MiB THREADS=0 WORK="$ROOT/build/bench-cracks"
while [ $# -gt 0 ]; do
  case "$1" in
    --sides) SIDES="$2"; shift 2 ;;
    --memory) MEMORY="$2"; shift 2 ;;
    --threads) THREADS="$2"; shift 2 ;;
    --work) WORK="$2"; shift 2 ;;
    *) echo "unknown option $1" >&2; exit 2 ;;
  esac
done
SOFFIT="$ROOT/build/tools/soffit"
TEXTURE="$ROOT/build/bench/soffit_bench_texture"
for f in "$SOFFIT" "$TEXTURE" /usr/bin/time; do
  [ -x "$f" ] || { echo "bench/cracks: missing $f (build first)" >&2; exit 1; }
done
mkdir -p "$WORK"
printf 'side\tmegapixels\twall_s\tcpu_s\trss_mib\tmpx_per_s\n' > "$WORK/results.tsv"
for side in $SIDES; do
  in="$WORK/mosaic_${side}.tif"
  [ -f "$in" ] || "$TEXTURE" "$in" "$side" "$((side / 2))" 7
  log="$WORK/time_${side}.txt"
  /usr/bin/time -v "$SOFFIT" -q cracks "$in" --mm-per-pixel 0.5 --memory "$MEMORY" \
    --threads "$THREADS" --no-dzi -o "$WORK/out_${side}" > "$WORK/out_${side}.txt" 2> "$log"
  wall=$(awk -F': ' '/Elapsed \(wall clock\)/ {n = split($2, t, ":"); s = 0;
         for (i = 1; i <= n; i++) s = s * 60 + t[i]; print s}' "$log")
  cpu=$(awk -F': ' '/User time/ {u = $2} /System time/ {s = $2} END {print u + s}' "$log")
  rss=$(awk -F': ' '/Maximum resident/ {print $2 / 1024}' "$log")
  mpx=$(awk -v s="$side" 'BEGIN {print s * (s / 2) / 1e6}')
  rate=$(awk -v m="$mpx" -v w="$wall" 'BEGIN {printf "%.2f", m / w}')
  printf '%s\t%s\t%s\t%s\t%.0f\t%s\n' "$side" "$mpx" "$wall" "$cpu" "$rss" "$rate" >> "$WORK/results.tsv"
  cat "$WORK/out_${side}.txt"
done
column -t "$WORK/results.tsv"
