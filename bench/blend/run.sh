#!/usr/bin/env bash
# bench/blend: soffit blend against Enblend and OpenCV's MultiBandBlender on the same
# nona-style layers: cut from a known texture with per-layer brightness and tint changes
# (make_layers.py), or warped from a `soffit synth` survey (synth_layers.cpp).
# Reports wall time, CPU time, peak RSS (/usr/bin/time -v), output megapixels per second and
# the ratios, then PSNR against the truth and a seam-visibility figure (metrics.py).
#
#   bench/blend/run.sh [--sets small,large] [--peers soffit,opencv,enblend] [--bands N]
#                      [--soffit-bands N] [--soffit-runs R] [--threads T] [--memory M]
#                      [--enblend-timeout S]
#                      [--work DIR]
#
#   small: 16 layers of 2000 x 1500 on a 6980 x 5235 canvas (36.5 MP)
#   large: 100 layers of 800 x 600 (10 x 10) on a 6560 x 4920 canvas (32 MP)
#   small-same, large-same: the same layers at one exposure (no gain or tint), which a
#                       blend should give back as the truth
#   synth: a `soffit synth` survey (demo preset, 2 strips of 6 instants, 2 cameras: 24 photos
#                       of 3000 x 2000, JPEG) warped onto its true canvas (7824 x 6539, 51 MP)
#                       through the true alignment by soffit's warper, corrected by soffit's
#                       estimated photometric model (synth_layers.cpp); the truth is the
#                       synthetic surface itself
#   synth-raw: the same photos warped without photometric correction (vignetting, exposure
#                       and white-balance drift left in, as nona writes them uncorrected)
#   synth-long: as synth, from the demo preset's whole 2 strips of 25 instants: 100 photos
#                       on a 24974 x 6604 canvas (165 MP), for how soffit's figures
#                       depend on the canvas size
#   --bands N           OpenCV's bands (default 5, OpenCV's own default), and soffit's unless
#                       --soffit-bands is given; Enblend picks its own level count
#   --soffit-bands N    soffit's bands (above its 3 tile bands they are blended in a second,
#                       coarse stage, so they cost about nothing); "layer": per set, the
#                       largest with 2^N at most the layers' shorter side (10 small, 9 large,
#                       11 synth)
#   --soffit-runs R     soffit runs R times in a row and the median wall time counts
#                       (default 3; all runs are listed); the peers, whose runs take seconds
#                       to minutes, run once
#   --threads T         soffit --threads and OMP_NUM_THREADS for Enblend (default 2)
#   --memory M          soffit --memory (default 512MiB, every set)
#   --enblend-timeout S give up on Enblend after S seconds (default 1800)
#
# Needs a build (soffit), /usr/bin/time, enblend (installed with apt-get if missing) and
# Debian's python3-opencv and python3-tifffile at /usr/bin/python3 (likewise).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
HERE="$ROOT/bench/blend"
SETS=small,large PEERS=soffit,opencv,enblend BANDS=5 SOFFIT_BANDS= SOFFIT_RUNS=3 THREADS=2 MEMORY=512MiB ENBLEND_TIMEOUT=1800 WORK="$ROOT/build/bench-blend"
while [ $# -gt 0 ]; do
  case "$1" in
    --sets) SETS="$2"; shift 2 ;;
    --peers) PEERS="$2"; shift 2 ;;
    --bands) BANDS="$2"; shift 2 ;;
    --soffit-bands) SOFFIT_BANDS="$2"; shift 2 ;;
    --soffit-runs) SOFFIT_RUNS="$2"; shift 2 ;;
    --threads) THREADS="$2"; shift 2 ;;
    --memory) MEMORY="$2"; shift 2 ;;
    --enblend-timeout) ENBLEND_TIMEOUT="$2"; shift 2 ;;
    --work) WORK="$2"; shift 2 ;;
    *) echo "unknown option $1" >&2; exit 2 ;;
  esac
done
SOFFIT="$ROOT/build/tools/soffit"
SYNTH_LAYERS="$ROOT/build/bench/soffit_bench_synth_layers"
SOFFIT_BANDS="${SOFFIT_BANDS:-$BANDS}"
PY=/usr/bin/python3
[ -x "$SOFFIT" ] || { echo "bench/blend: missing $SOFFIT (build first)" >&2; exit 1; }
[ -x /usr/bin/time ] || { echo "bench/blend: /usr/bin/time missing (apt-get install time)" >&2; exit 1; }
if ! command -v enblend >/dev/null; then apt-get install -y enblend >/dev/null; fi
if ! "$PY" -c 'import cv2' 2>/dev/null; then apt-get install -y python3-opencv >/dev/null; fi
# metrics.py reads the position tags of results cropped to the layers' union (Enblend's).
if ! "$PY" -c 'import tifffile' 2>/dev/null; then apt-get install -y python3-tifffile >/dev/null; fi
mkdir -p "$WORK"
RESULTS="$WORK/results.tsv"
rm -f "$WORK/quality.txt"
printf 'set\tpeer\tpixels\twall_s\tcpu_s\trss_mib\tstatus\n' > "$RESULTS"
# Per set, the layers' pixels (what a blender reads): a canvas covered more times over costs
# more per canvas pixel, so the table gives both rates.
INPUTS="$WORK/inputs.tsv"
printf 'set\tlayer_pixels\n' > "$INPUTS"

# run SET PEER PIXELS TIMEOUT COMMAND...: times the command and appends a row.
run() {
  local set="$1" peer="$2" pixels="$3" limit="$4"; shift 4
  local log="$WORK/time.log" status=ok
  sync
  /usr/bin/time -v timeout "$limit" "$@" > "$WORK/run.log" 2> "$log" || status="failed($?)"
  awk -v set="$set" -v peer="$peer" -v px="$pixels" -v st="$status" -F': ' '
    /Elapsed \(wall clock\)/ { n = split($2, t, ":"); wall = (n == 3) ? t[1]*3600 + t[2]*60 + t[3] : t[1]*60 + t[2] }
    /User time/ { user = $2 } /System time/ { sys = $2 }
    /Maximum resident set size/ { rss = $2 / 1024 }
    END { printf "%s\t%s\t%.0f\t%.2f\t%.2f\t%.1f\t%s\n", set, peer, px, wall, user + sys, rss, st }' "$log" >> "$RESULTS"
  tail -1 "$RESULTS" >&2
}

for set in ${SETS//,/ }; do
  case "$set" in
    small) geometry="--cols 4 --rows 4 --layer-w 2000 --layer-h 1500 --overlap 0.17" ;;
    large) geometry="--cols 10 --rows 10 --layer-w 800 --layer-h 600 --overlap 0.2" ;;
    small-same) geometry="--cols 4 --rows 4 --layer-w 2000 --layer-h 1500 --overlap 0.17 --gain-spread 0 --tint-spread 0" ;;
    large-same) geometry="--cols 10 --rows 10 --layer-w 800 --layer-h 600 --overlap 0.2 --gain-spread 0 --tint-spread 0" ;;
    synth) geometry="--photometric estimate" survey=synth-survey frames=6 ;;
    synth-raw) geometry="--photometric off" survey=synth-survey frames=6 ;;
    synth-long) geometry="--photometric estimate" survey=synth-long-survey frames=25 ;;
    *) echo "unknown set $set" >&2; exit 2 ;;
  esac
  dir="$WORK/$set"
  if [ ! -f "$dir/layers.json" ]; then
    echo "making the $set layers in $dir" >&2
    if [[ "$set" == synth* ]]; then
      [ -x "$SYNTH_LAYERS" ] || { echo "bench/blend: missing $SYNTH_LAYERS (build first)" >&2; exit 1; }
      if [ ! -f "$WORK/$survey/survey.json" ]; then
        "$SOFFIT" --quiet synth --preset demo --frames "$frames" --duplicates 0 --blurred 0 \
          -o "$WORK/$survey" >&2
      fi
      # shellcheck disable=SC2086
      "$SYNTH_LAYERS" "$WORK/$survey" "$dir" $geometry >&2
    else
      # shellcheck disable=SC2086
      "$PY" "$HERE/make_layers.py" "$dir" $geometry >&2
    fi
  fi
  pixels=$("$PY" -c "import json; c = json.load(open('$dir/layers.json'))['canvas']; print(c[0] * c[1])")
  "$PY" -c "import glob, tifffile; print('$set\t%d' % sum(p.shape[0] * p.shape[1] for p in (tifffile.TiffFile(f).pages[0] for f in glob.glob('$dir/layer_*.tif'))))" >> "$INPUTS"
  bands_soffit="$SOFFIT_BANDS"
  if [ "$SOFFIT_BANDS" = layer ]; then
    bands_soffit=$("$PY" -c "import cv2, math; im = cv2.imread('$dir/layer_000.tif', cv2.IMREAD_UNCHANGED); print(int(math.floor(math.log2(min(im.shape[:2])))))")
  fi
  rm -f "$dir"/out_*.tif
  memory="$MEMORY"
  outs=()
  if [[ ",$PEERS," == *,soffit,* ]]; then
    # soffit's run is under a second, so what the machine does just before it (here: a VM
    # whose host hands back the memory the previous peer or metrics.py freed a page at a
    # time) moves it by a third; it runs SOFFIT_RUNS times in a row and the median counts.
    # Every run is a row of the raw results (soffit-run1, ...) and the table lists them all.
    for r in $(seq 1 "$SOFFIT_RUNS"); do
      rm -f "$dir/out_soffit.tif"
      run "$set" "soffit-run$r" "$pixels" 3600 "$SOFFIT" --quiet blend "$dir"/layer_*.tif -o "$dir/out_soffit.tif" \
        --flat --compression none --bands "$bands_soffit" --threads "$THREADS" --memory "$memory" --scratch "$dir"
    done
    median=$(awk -F'\t' -v set="$set" '$1 == set && $2 ~ /^soffit-run/ && $7 == "ok"' "$RESULTS" |
             sort -t$'\t' -k4,4 -g | awk '{ row[NR] = $0 } END { if (NR) print row[int((NR + 1) / 2)] }')
    if [ -n "$median" ]; then
      printf '%s\n' "$median" | awk -F'\t' -v OFS='\t' '{ $2 = "soffit"; print }' >> "$RESULTS"
      outs+=("soffit=$dir/out_soffit.tif")
    fi
  fi
  if [[ ",$PEERS," == *,opencv,* ]]; then
    run "$set" opencv "$pixels" 3600 "$PY" "$HERE/opencv_blend.py" "$dir" "$dir/out_opencv.tif" --bands "$BANDS"
    if [ "$(tail -1 "$RESULTS" | cut -f7)" = ok ]; then outs+=("opencv=$dir/out_opencv.tif"); fi
  fi
  if [[ ",$PEERS," == *,enblend,* ]]; then
    OMP_NUM_THREADS="$THREADS" run "$set" enblend "$pixels" "$ENBLEND_TIMEOUT" \
      enblend -o "$dir/out_enblend.tif" --compression=none "$dir"/layer_*.tif
    if [ "$(tail -1 "$RESULTS" | cut -f7)" = ok ]; then outs+=("enblend=$dir/out_enblend.tif"); fi
  fi
  echo "quality, $set set:" | tee -a "$WORK/quality.txt"
  "$PY" "$HERE/metrics.py" "$dir" "${outs[@]}" | tee -a "$WORK/quality.txt"
done

# Means per set and peer, megapixels per second of output and of layers, and the ratios
# against soffit.
awk -F'\t' -v threads="$THREADS" -v bands="$BANDS" -v sbands="$SOFFIT_BANDS" -v runs="$SOFFIT_RUNS" '
  FNR == 1 { next }
  FILENAME == ARGV[1] { layer_px[$1] = $2; next }
  $2 ~ /^soffit-run/ { all[$1] = all[$1] " " $4; next }
  { key = $1 "\t" $2; px[key] = $3; wall[key] = $4; cpu[key] = $5; rss[key] = $6; st[key] = $7
    if (!($1 in seen)) { seen[$1] = 1; sets[++ns] = $1 } }
  END {
    printf "\n%-10s %-8s %10s %9s %9s %10s %9s %10s %12s %12s  %s\n", "set", "peer", "megapixels", "wall s", "cpu s", "peak MiB", "MP/s", "layer MP/s", "soffit x wall", "soffit x cpu", "status"
    for (i = 1; i <= ns; i++) {
      s = sets[i]; base = s "\tsoffit"
      for (j = 1; j <= 3; j++) {
        p = (j == 1) ? "soffit" : (j == 2) ? "opencv" : "enblend"; k = s "\t" p
        if (!(k in px)) continue
        rw = (base in wall && wall[base] > 0) ? sprintf("%12.1f", wall[k] / wall[base]) : sprintf("%12s", "-")
        rc = (base in cpu && cpu[base] > 0) ? sprintf("%12.1f", cpu[k] / cpu[base]) : sprintf("%12s", "-")
        lr = (s in layer_px) ? sprintf("%10.1f", layer_px[s] / 1e6 / wall[k]) : sprintf("%10s", "-")
        printf "%-10s %-8s %10.1f %9.2f %9.2f %10.1f %9.2f %s %s %s  %s\n", s, p, px[k] / 1e6, wall[k], cpu[k], rss[k], px[k] / 1e6 / wall[k], lr, rw, rc, st[k]
      }
    }
    printf "\n(MP/s: canvas megapixels per second; layer MP/s: the layers'"'"' megapixels per second;\n"
    printf " soffit x: the peer'"'"'s time over soffit'"'"'s; soffit --bands %s --threads %s, OpenCV %s bands;\n", sbands, threads, bands
    printf " soffit: the median of %d runs in a row, all listed below)\n", runs
    for (i = 1; i <= ns; i++) if (sets[i] in all) printf "%-10s soffit runs, wall s:%s\n", sets[i], all[sets[i]]
  }' "$INPUTS" "$RESULTS" | tee "$WORK/table.txt"
echo "raw rows: $RESULTS; quality: $WORK/quality.txt"
