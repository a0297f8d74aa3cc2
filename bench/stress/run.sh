#!/usr/bin/env bash
# bench/stress: the memory-bounded stress run. `soffit mosaic` on the large synthetic preset
# (>= 1 gigapixel of canvas) under --memory 512MiB, then at about 4x the canvas area (twice
# the strips, twice the frames per strip), recording for each: peak RSS (/usr/bin/time -v),
# wall time per stage (report.json), and megapixels of canvas per second of render. Peak RSS
# must stay under the budget and grow less than 10% from one size to the next.
#
#   bench/stress/run.sh [--scales "1 4"] [--memory 512MiB] [--work DIR] [--store DIR]
#                       [--soffit PATH] [--cracks on|off]
#
#   --scales S    canvas-area multiples of the large preset to run (default "1 4")
#   --memory M    the one budget of the run (default 512MiB)
#   --work DIR    surveys (kept between runs) and outputs (default build/bench-stress)
#   --store DIR   a feature/match store from an earlier run of the same survey (scale 1 only),
#                 copied into the output so matching is reused
#   --soffit P    the binary (default build/tools/soffit)
#
# Prints one table row per scale and the RSS ratio. Needs a Release build and /usr/bin/time.
# The large preset's matching alone takes tens of minutes on 2 cores; 4x takes hours.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
SCALES="1 4" MEMORY=512MiB WORK="$ROOT/build/bench-stress" STORE="" SOFFIT="$ROOT/build/tools/soffit"
CRACKS=on
while [ $# -gt 0 ]; do
  case "$1" in
    --scales) SCALES="$2"; shift 2 ;;
    --memory) MEMORY="$2"; shift 2 ;;
    --work) WORK="$2"; shift 2 ;;
    --store) STORE="$2"; shift 2 ;;
    --soffit) SOFFIT="$2"; shift 2 ;;
    --cracks) CRACKS="$2"; shift 2 ;;
    *) echo "bench/stress: unknown option $1" >&2; exit 2 ;;
  esac
done
for f in "$SOFFIT" /usr/bin/time; do
  [ -x "$f" ] || { echo "bench/stress: missing $f (build first: tools/quickstart.sh test)" >&2; exit 1; }
done
mkdir -p "$WORK"
PY=/usr/bin/python3
RESULTS="$WORK/results.tsv"
[ -f "$RESULTS" ] || printf 'scale\tcanvas_mpx\tpeak_rss_mib\twall_s\tstages\trender_mpx_per_s\n' > "$RESULTS"

for scale in $SCALES; do
  # Resolved, so a survey linked in from elsewhere keeps the image paths its store was keyed by.
  survey="$(readlink -f "$WORK/survey_x$scale")"
  if [ ! -f "$survey/survey.json" ]; then
    # The large preset has 4 strips of 130 instants; 4x the area is 8 strips of 260.
    case "$scale" in
      1) extra="" ;;
      4) extra="--strips 8 --frames 260" ;;
      *) echo "bench/stress: scale $scale: only 1 and 4 are defined" >&2; exit 2 ;;
    esac
    echo "== making the x$scale survey" >&2
    "$SOFFIT" --quiet synth --preset large $extra -o "$survey"
  fi
  out="$WORK/out_x$scale"
  if [ -n "$STORE" ] && [ "$scale" = 1 ] && [ ! -d "$out/store" ]; then
    mkdir -p "$out" && cp -r "$STORE" "$out/store"
  fi
  echo "== soffit mosaic x$scale --memory $MEMORY" >&2
  /usr/bin/time -v -o "$WORK/time_x$scale.txt" "$SOFFIT" mosaic "$survey/survey.json" \
    -o "$out" --select --memory "$MEMORY" --cracks "$CRACKS" 2> "$WORK/log_x$scale.txt"
  rss_kib=$(awk -F': ' '/Maximum resident set size/ {print $2}' "$WORK/time_x$scale.txt")
  wall=$(awk -F': ' '/Elapsed \(wall clock\)/ {print $2}' "$WORK/time_x$scale.txt")
  "$PY" - "$out/report.json" "$scale" "$rss_kib" "$wall" >> "$RESULTS" <<'PY'
import json, sys
r = json.load(open(sys.argv[1]))
scale, rss_kib, wall = sys.argv[2], int(sys.argv[3]), sys.argv[4]
parts = [float(p) for p in wall.split(':')]
secs = sum(p * 60 ** i for i, p in enumerate(reversed(parts)))
c = r['alignment']['canvas'] if 'alignment' in r else r['canvas']
mpx = c['width'] * c['height'] / 1e6
stages = {s['name']: s['seconds'] for s in r['stages']}
render = stages.get('render', 0)
print(f"{scale}\t{mpx:.0f}\t{rss_kib / 1024:.0f}\t{secs:.0f}\t" +
      ",".join(f"{k}={v:.0f}s" for k, v in stages.items()) +
      f"\t{mpx / render if render else 0:.2f}")
PY
done
column -t -s$'\t' "$RESULTS"
"$PY" - "$RESULTS" "$MEMORY" <<'PY'
import sys
rows = [l.rstrip('\n').split('\t') for l in open(sys.argv[1])][1:]
budget = sys.argv[2]
units = {'KiB': 1 / 1024, 'MiB': 1, 'GiB': 1024}
b = next(float(budget[:-3]) * f for u, f in units.items() if budget.endswith(u))
for r in rows:
    print(f"x{r[0]}: peak RSS {r[2]} MiB of a {b:.0f} MiB budget ({'under' if float(r[2]) < b else 'OVER'})")
if len(rows) >= 2:
    a, c = float(rows[0][2]), float(rows[-1][2])
    print(f"peak RSS x{rows[-1][0]} / x{rows[0][0]}: {c / a:.3f} (target < 1.10)")
PY
