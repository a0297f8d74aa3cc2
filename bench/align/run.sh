#!/usr/bin/env bash
# bench/align: soffit align's ablation (hierarchy levels, lines, loop closures, frame
# selection) on a synthetic survey, the pose-less folder form, and OpenCV's SCANS stitching
# pipeline on one strip, in one invocation, each scored by `soffit evaluate` against the
# synthetic truth, with wall time and peak RSS (/usr/bin/time -v). Prints markdown tables.
#
#   bench/align/run.sh [--preset demo] [--work DIR] [--large | --large-only] [--skip-opencv]
#                      [--no-select] [--keep-store] [--strip S] [--cameras 0,1] [--threads N]
#
#   --preset P     the survey for the ablation (default demo: 104 images of 3000x2000)
#   --work DIR     surveys (kept between runs, regenerated when their synth flags change),
#                  the match store and outputs (default /tmp/soffit-bench-align)
#   --large        also align `soffit synth --preset large` (1,060 images) with the default
#                  configuration: generating it took 34 min on 2 busy cores, aligning it
#                  much longer
#   --large-only   only that (outputs in WORK/runs-large, so WORK/runs is kept)
#   --skip-opencv  leave out OpenCV (needs Debian's python3-opencv)
#   --no-select    leave out the --select variants
#   --keep-store   reuse the match store of an earlier invocation; by default it is emptied,
#                  so the first run measures matching
#   --strip S, --cameras LIST   the subset compared with OpenCV (default strip 0, cameras 0,1)
#   --threads N    soffit's --threads (default 0: every core)
#
# One store is shared by the ablation runs: the first (the default configuration, marked
# "cold store") pays for matching, every later run reads features and matches from it.
# Needs a build (tools/quickstart.sh test builds one), /usr/bin/time and /usr/bin/python3.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
HERE="$ROOT/bench/align"
PRESET=demo WORK=/tmp/soffit-bench-align LARGE=0 DEMO_RUNS=1 OPENCV=1 SELECT=1 KEEP_STORE=0 STRIP=0 CAMERAS=0,1 THREADS=0
while [ $# -gt 0 ]; do
  case "$1" in
    --preset) PRESET="$2"; shift 2 ;;
    --work) WORK="$2"; shift 2 ;;
    --large) LARGE=1; shift ;;
    --large-only) LARGE=1; DEMO_RUNS=0; shift ;;
    --skip-opencv) OPENCV=0; shift ;;
    --no-select) SELECT=0; shift ;;
    --keep-store) KEEP_STORE=1; shift ;;
    --strip) STRIP="$2"; shift 2 ;;
    --cameras) CAMERAS="$2"; shift 2 ;;
    --threads) THREADS="$2"; shift 2 ;;
    *) echo "unknown option $1" >&2; exit 2 ;;
  esac
done
SOFFIT="$ROOT/build/tools/soffit"
PY=/usr/bin/python3
TOOLS="$HERE/alignment_tools.py"
for f in "$SOFFIT" /usr/bin/time "$PY"; do
  [ -x "$f" ] || { echo "bench/align: missing $f (build first: tools/quickstart.sh test)" >&2; exit 1; }
done
if [ "$OPENCV" = 1 ] && [ "$DEMO_RUNS" = 1 ] && ! "$PY" -c 'import cv2' 2>/dev/null; then
  echo "bench/align: python3 cannot import cv2 (apt-get install python3-opencv, or --skip-opencv)" >&2
  exit 1
fi
mkdir -p "$WORK"
WORK="$(cd "$WORK" && pwd)"
RUNS="$WORK/runs"
[ "$DEMO_RUNS" = 1 ] || RUNS="$WORK/runs-large"  # keep the demo invocation's outputs
rm -rf "$RUNS" && mkdir -p "$RUNS"
ABLATION="$RUNS/ablation.tsv" POSELESS="$RUNS/poseless.tsv" SUBSET="$RUNS/subset.tsv"
STITCH="$RUNS/stitcher.tsv" LARGE_TSV="$RUNS/large.tsv"

# make_survey NAME SYNTH-FLAGS...: $WORK/NAME, generated once and kept while the flags and the
# soffit version stay the same. Prints the folder.
make_survey() {
  local name="$1"; shift
  local dir="$WORK/$name" stamp
  stamp="$("$SOFFIT" --version) synth $*"
  if [ -f "$dir/survey.json" ] && [ "$(cat "$dir/.bench-synth" 2>/dev/null)" = "$stamp" ]; then
    echo "bench/align: using cached survey $dir" >&2
  else
    echo "bench/align: generating $dir (soffit synth $*)" >&2
    rm -rf "$dir.tmp" "$dir"
    /usr/bin/time -v "$SOFFIT" --quiet synth "$@" -o "$dir.tmp" > "$WORK/synth-$name.log" 2> "$WORK/synth-$name.time" ||
      { echo "bench/align: synth failed:" >&2; tail -5 "$WORK/synth-$name.time" >&2; exit 1; }
    echo "$stamp" > "$dir.tmp/.bench-synth"
    mv "$dir.tmp" "$dir"
  fi
  echo "$dir"
}

# timed NAME COMMAND...: runs it under /usr/bin/time -v into $RUNS/NAME.{out,err,time};
# returns its exit status (a failure is a row in the table, not the end of the bench).
timed() {
  local name="$1"; shift
  sync
  local rc=0
  /usr/bin/time -v -o "$RUNS/$name.time" "$@" > "$RUNS/$name.out" 2> "$RUNS/$name.err" || rc=$?
  if [ "$rc" != 0 ]; then
    echo "bench/align: $name failed (exit $rc):" >&2
    grep -v '^align: [a-z]*: ' "$RUNS/$name.err" | tail -3 >&2 || true
  fi
  return "$rc"
}

# evaluate TRUTH_DIR ALIGNMENT EVAL_JSON: soffit evaluate --json (empty file on failure).
evaluate() {
  "$SOFFIT" --quiet evaluate --truth "$1" "$2" --json > "$3" 2> "$3.err" ||
    { echo "bench/align: evaluate $2 failed: $(tail -1 "$3.err")" >&2; : > "$3"; }
}

# align TSV LABEL NAME SURVEY TRUTH STORE [ALIGN FLAGS...]: one soffit align run and its row.
align() {
  local tsv="$1" label="$2" name="$3" survey="$4" truth="$5" store="$6"; shift 6
  echo "bench/align: $label" >&2
  local out="$RUNS/$name.json"
  if timed "$name" "$SOFFIT" --quiet align "$survey" -o "$out" --store "$store" --threads "$THREADS" "$@"; then
    evaluate "$truth" "$out" "$RUNS/$name.eval.json"
  else
    : > "$RUNS/$name.eval.json"
  fi
  "$PY" "$TOOLS" row "$tsv" "$label" --eval "$RUNS/$name.eval.json" --alignment "$out" \
    --time "$RUNS/$name.time" --stderr "$RUNS/$name.err" --note "soffit align $*"
  tail -1 "$tsv" | cut -f1-11 | tr '\t' ' ' >&2
}

if [ "$DEMO_RUNS" = 1 ]; then
# --- 1. the ablation -------------------------------------------------------------------------
DEMO="$(make_survey "$PRESET" --preset "$PRESET")"
STORE="$WORK/store-$PRESET"
[ "$KEEP_STORE" = 1 ] || rm -rf "$STORE"
align "$ABLATION" "hierarchy+global (default), cold store: includes matching" cold "$DEMO/survey.json" "$DEMO" "$STORE"
CONFIGS=(
  "chain-only|chain|--align-levels chain"
  "hierarchy (group,strip,plane)|hierarchy|--align-levels group,strip,plane"
  "hierarchy+global (default)|default|"
  "without lines|nolines|--no-lines"
  "without loop closures|noloop|--no-loop-closures"
)
for c in "${CONFIGS[@]}"; do
  IFS='|' read -r label name flags <<< "$c"
  # shellcheck disable=SC2086
  align "$ABLATION" "$label" "$name" "$DEMO/survey.json" "$DEMO" "$STORE" $flags
done
if [ "$SELECT" = 1 ]; then
  for c in "${CONFIGS[@]}"; do
    IFS='|' read -r label name flags <<< "$c"
    # shellcheck disable=SC2086
    align "$ABLATION" "$label, --select" "$name-select" "$DEMO/survey.json" "$DEMO" "$STORE" $flags --select
  done
fi

# --- 2. the pose-less folder form, on a distortion-free survey -------------------------------
# The folder is the synth folder itself and the layout lists images/... in survey order, so
# image i of the folder survey is image i of the truth with the same path. The layout's camera
# column names each image's rig camera, so each has a lens of its own (alignment_tools.py
# layout --merge-cameras writes the old form: one camera per image size, order = 2*order + camera).
NODIST="$(make_survey "$PRESET-nodist" --preset "$PRESET" --k1 0 --k2 0)"
NODIST_STORE="$WORK/store-$PRESET-nodist"
[ "$KEEP_STORE" = 1 ] || rm -rf "$NODIST_STORE"
"$PY" "$TOOLS" layout "$NODIST" "$WORK/layout-$PRESET-nodist.csv"
align "$POSELESS" "pose-less folder form (k1=k2=0), cold store" poseless "$NODIST" "$NODIST" "$NODIST_STORE" \
  --layout "$WORK/layout-$PRESET-nodist.csv"
# The folder form of the distorted survey itself: the solve estimates the lens and matches
# again with it (docs/alignment.md, "The lens").
[ "$KEEP_STORE" = 1 ] || rm -rf "$WORK/store-$PRESET-folder"
"$PY" "$TOOLS" layout "$DEMO" "$WORK/layout-$PRESET.csv"
align "$POSELESS" "pose-less folder form of the distorted survey, lens estimated, cold store" poseless-lens \
  "$DEMO" "$DEMO" "$WORK/store-$PRESET-folder" --layout "$WORK/layout-$PRESET.csv"
[ "$KEEP_STORE" = 1 ] || rm -rf "$WORK/store-$PRESET-nodist-posed"
align "$POSELESS" "posed survey.json of the same survey (k1=k2=0), cold store" nodist-posed "$NODIST/survey.json" "$NODIST" \
  "$WORK/store-$PRESET-nodist-posed"

# --- 3. OpenCV SCANS against soffit on one strip ----------------------------------------------
SUB="--strip $STRIP --cameras $CAMERAS"
# restricted LABEL NAME ALIGNMENT TRUTH: a full-survey alignment scored on the subset only.
restricted() {
  local out="$RUNS/$2.json"
  # shellcheck disable=SC2086
  "$PY" "$TOOLS" restrict "$3" "$4" "$out" $SUB
  evaluate "$4" "$out" "$RUNS/$2.eval.json"
  "$PY" "$TOOLS" row "$SUBSET" "$1" --eval "$RUNS/$2.eval.json" --note "full-survey run $(basename "$3"), scored on the subset"
}
# subset_align LABEL NAME SURVEY-OR-FOLDER TRUTH FLAGS...: soffit on the subset alone, with
# an empty store of its own, so that its time includes matching, as OpenCV's does.
subset_align() {
  local label="$1" name="$2" input="$3" truth="$4" store="$WORK/store-$2"; shift 4
  rm -rf "$store"
  echo "bench/align: $label" >&2
  local out="$RUNS/$name.json"
  if timed "$name" "$SOFFIT" --quiet align "$input" -o "$RUNS/$name.sub.json" --store "$store" --threads "$THREADS" "$@"; then
    "$PY" "$TOOLS" expand "$RUNS/$name.sub.json" "$truth" "$out" --reason "not in the compared subset"
    evaluate "$truth" "$out" "$RUNS/$name.eval.json"
  else
    : > "$RUNS/$name.eval.json"
  fi
  "$PY" "$TOOLS" row "$SUBSET" "$label" --eval "$RUNS/$name.eval.json" --alignment "$RUNS/$name.sub.json" \
    --time "$RUNS/$name.time" --stderr "$RUNS/$name.err" --note "soffit align on the subset alone, cold store"
}
# opencv LABEL NAME SURVEY FLAGS...: the cv2.detail SCANS registration and its row.
opencv() {
  local label="$1" name="$2" survey="$3"; shift 3
  echo "bench/align: $label" >&2
  # shellcheck disable=SC2086
  timed "$name" "$PY" "$HERE/opencv_scans.py" --survey "$survey" $SUB --out "$RUNS/$name.json" \
    --summary "$RUNS/$name.summary.json" "$@" || true
  if [ -s "$RUNS/$name.json" ]; then evaluate "$survey" "$RUNS/$name.json" "$RUNS/$name.eval.json"; else : > "$RUNS/$name.eval.json"; fi
  local note
  note="$("$PY" -c 'import json,sys; s=json.load(open(sys.argv[1])); print("%s, %s, scale %.3f, %d/%d kept, %d collapsed, %d confident pairs, canvas %dx%d" % (s["status"], s["features"], s["work_scale"], s["kept_by_leaveBiggestComponent"], s["images"], s["collapsed"], s["confident_pairs"], s["canvas"][0], s["canvas"][1]))' "$RUNS/$name.summary.json" 2>/dev/null || echo "no summary")"
  "$PY" "$TOOLS" row "$SUBSET" "$label" --eval "$RUNS/$name.eval.json" --alignment "$RUNS/$name.json" \
    --time "$RUNS/$name.time" --note "$note"
}

"$PY" "$TOOLS" subset-survey "$DEMO" "$DEMO/bench-subset.json" $SUB
"$PY" "$TOOLS" layout "$NODIST" "$WORK/layout-$PRESET-nodist-subset.csv" $SUB
restricted "soffit default, distorted survey" sub-soffit-full "$RUNS/default.json" "$DEMO"
subset_align "soffit default on the subset survey.json, distorted" sub-soffit "$DEMO/bench-subset.json" "$DEMO"
restricted "soffit pose-less folder form (k1=k2=0)" sub-poseless-full "$RUNS/poseless.json" "$NODIST"
subset_align "soffit pose-less folder form on the subset (k1=k2=0)" sub-poseless "$NODIST" "$NODIST" \
  --layout "$WORK/layout-$PRESET-nodist-subset.csv"
if [ "$OPENCV" = 1 ]; then
  opencv "OpenCV SCANS, ORB 0.6 Mpx (Stitcher defaults), distorted" ocv-orb "$DEMO"
  opencv "OpenCV SCANS, ORB 0.6 Mpx (Stitcher defaults), k1=k2=0" ocv-orb-nodist "$NODIST"
  opencv "OpenCV SCANS, SIFT 0.6 Mpx, distorted" ocv-sift "$DEMO" --features sift
  opencv "OpenCV SCANS, SIFT 0.6 Mpx, k1=k2=0" ocv-sift-nodist "$NODIST" --features sift
  opencv "OpenCV SCANS, ORB full resolution, k1=k2=0" ocv-orb-full-nodist "$NODIST" --registration-mpx 0
  printf '#\tStitcher run\tstatus\timages\tpanorama px\tstitch s\twall s\tcpu s\tpeak RSS MiB\n' > "$STITCH"
  for s in "$DEMO|distorted|stitch" "$NODIST|k1=k2=0|stitch-nodist"; do
    IFS='|' read -r dir what name <<< "$s"
    echo "bench/align: cv2.Stitcher SCANS stitch(), $what" >&2
    # shellcheck disable=SC2086
    timed "$name" "$PY" "$HERE/opencv_scans.py" --survey "$dir" $SUB --stitch \
      --summary "$RUNS/$name.summary.json" --pano "$RUNS/$name.jpg" || true
    "$PY" - "$RUNS/$name.summary.json" "$RUNS/$name.time" "$what" "$TOOLS" >> "$STITCH" <<'EOF'
import importlib.util, json, sys
spec = importlib.util.spec_from_file_location("t", sys.argv[4]); t = importlib.util.module_from_spec(spec); spec.loader.exec_module(t)
try:
    s = json.load(open(sys.argv[1]))
except (OSError, ValueError):
    s = {"status": "crashed", "images": "-", "panorama": None, "stitch_s": None}
wall, cpu, rss = t.parse_time_log(sys.argv[2])
pano = "x".join(str(v) for v in s["panorama"]) if s.get("panorama") else "-"
print("\t".join(["cv2.Stitcher_create(SCANS).stitch(), " + sys.argv[3], s["status"], str(s["images"]), pano,
                 t.fmt(s.get("stitch_s"), 1), t.fmt(wall, 1), t.fmt(cpu, 1), t.fmt(rss, 0)]))
EOF
  done
fi

fi

# --- 4. the large survey ----------------------------------------------------------------------
if [ "$LARGE" = 1 ]; then
  BIG="$(make_survey large --preset large)"
  BIG_STORE="$WORK/store-large"
  [ "$KEEP_STORE" = 1 ] || rm -rf "$BIG_STORE"
  STORE_STATE="cold store"
  [ "$KEEP_STORE" = 1 ] && STORE_STATE="store kept from earlier runs"
  align "$LARGE_TSV" "large: hierarchy+global (default), $STORE_STATE" large "$BIG/survey.json" "$BIG" "$BIG_STORE"
fi

# --- the tables --------------------------------------------------------------------------------
echo
echo "## bench/align, $(date -u '+%Y-%m-%d %H:%M UTC'), $(nproc) cores, load average $(cut -d' ' -f1-3 /proc/loadavg), $("$SOFFIT" --version)"
if [ "$DEMO_RUNS" = 1 ]; then
"$PY" "$TOOLS" table "$ABLATION" "Ablation: $PRESET survey ($DEMO), one shared match store"
"$PY" - "$ABLATION" <<'EOF'
import sys
rows = {r[0]: r for r in (l.rstrip("\n").split("\t") for l in open(sys.argv[1]))}
cold = next((r for k, r in rows.items() if k.startswith("hierarchy+global (default), cold")), None)
warm = rows.get("hierarchy+global (default)")
try:
    print("\nmatching (first run) = cold - warm default run: wall %s - %s = %.1f s, cpu %s - %s = %.1f s;"
          " ratio cold/warm wall %.2fx" % (cold[8], warm[8], float(cold[8]) - float(warm[8]), cold[9], warm[9],
                                           float(cold[9]) - float(warm[9]), float(cold[8]) / float(warm[8])))
except (TypeError, ValueError, ZeroDivisionError):
    pass
EOF
"$PY" "$TOOLS" table "$POSELESS" "Pose-less: folder form vs survey.json ($NODIST, distortion-free, and $DEMO)"
"$PY" "$TOOLS" table "$SUBSET" "One strip (strip $STRIP, cameras $CAMERAS): soffit against OpenCV SCANS"
"$PY" - "$SUBSET" <<'EOF'
import sys
rows = {r[0]: r for r in (l.rstrip("\n").split("\t") for l in open(sys.argv[1]))}
def ratio(a, b, col, name):
    try:
        print("  %s: %s / %s = %.3gx" % (name, rows[a][col], rows[b][col], float(rows[a][col]) / float(rows[b][col])))
    except (KeyError, ValueError, ZeroDivisionError):
        pass
print("\nratios (OpenCV / soffit; > 1 favours soffit), on the same subset and survey:")
for ocv, sof, what in [
        ("OpenCV SCANS, ORB 0.6 Mpx (Stitcher defaults), distorted", "soffit default on the subset survey.json, distorted", "distorted, posed soffit"),
        ("OpenCV SCANS, ORB 0.6 Mpx (Stitcher defaults), k1=k2=0", "soffit pose-less folder form on the subset (k1=k2=0)", "k1=k2=0, pose-less soffit")]:
    ratio(ocv, sof, 2, what + ", registration median")
    ratio(ocv, sof, 4, what + ", registration max")
    ratio(ocv, sof, 8, what + ", wall")
    ratio(ocv, sof, 9, what + ", cpu")
    ratio(ocv, sof, 10, what + ", peak RSS")
EOF
[ -f "$STITCH" ] && "$PY" "$TOOLS" table "$STITCH" "cv2.Stitcher SCANS on the same images (full resolution input, defaults)"
fi
[ -f "$LARGE_TSV" ] && "$PY" "$TOOLS" table "$LARGE_TSV" "Large survey ($WORK/large)"
echo
echo "raw rows and logs: $RUNS"
