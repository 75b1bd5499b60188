#!/usr/bin/env bash
# make bench: writes out/bench/bench.md and out/bench/bench.json (raw files in out/bench/raw):
#   1. micro-benchmarks (Google Benchmark, one core);
#   2. the stage runner alone, and every stage on BENCH_FRAMES synthetic 640x480 nyu-like frames,
#      whole processes with peak memory, once with 1 thread on one core and once with 2 threads
#      on two (each on a fresh store), with each stage's bytes in the store;
#   3. frame reads at the start, middle and end of a 1449-frame NYUv2 file (hs_bench_nyu_read);
#      the CRF's learning time on nyu-like (when `make nyu-like` has filled the cache);
#   4. comparisons from the same run: our max-flow against Boost.Graph's BK on CPMC's graphs,
#      CHOLMOD against Eigen's Cholesky on the spectral cue's matrices, libsvm against liblinear
#      for the superpixel classifier, our boundary maps against the peer gPb port's.
# The budgets beside the figures are DESIGN.md's. Timings are only clean on a quiet machine: the
# report says when the load average shows other work (BENCH_NOTE adds a note of your own).
# Usage: bench/run.sh BUILD_DIR
# Environment: BENCH_FRAMES (default 40), BENCH_OUT (out/bench), BENCH_MICRO=0 (skip the
#   micro-benchmarks), BENCH_COMPARE=0 (skip the comparisons), BENCH_SVM_ROWS (20000: the
#   unary-models stage's segmentation_samples), BENCH_MAXFLOW_FRAMES (3), HS_CACHE (the store
#   with nyu-like's features, default ./cache; only read), PEER_DIR (../shared/data/peer),
#   BENCH_NYU_FRAMES (1449: the frames of the file whose reads at start, middle and end are timed).
set -euo pipefail
build=${1:-build}
bin="$build/bin"
out=${BENCH_OUT:-out/bench}
raw="$out/raw"
frames=${BENCH_FRAMES:-40}
nyu_cache=${HS_CACHE:-cache}
peer_dir=${PEER_DIR:-../shared/data/peer}
mkdir -p "$raw"
rm -f "$raw"/*.tsv "$raw"/*.json "$raw"/*.log

tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

load1() { cut -d' ' -f1 /proc/loadavg; }
{
  printf 'date\t%s\n' "$(date -u '+%Y-%m-%d %H:%M UTC')"
  printf 'commit\t%s\n' "$(git rev-parse --short HEAD 2>/dev/null || echo '?')$(git diff --quiet HEAD 2>/dev/null || echo ' (with uncommitted changes)')"
  printf 'cores\t%s\n' "$(nproc)"
  printf 'frames\t%s\n' "$frames"
  printf 'load_start\t%s\n' "$(load1)"
  printf 'blas\t%s\n' "$(readlink -f /usr/lib/x86_64-linux-gnu/libblas.so.3 2>/dev/null || echo '?')"
  printf 'note\t%s\n' "${BENCH_NOTE:-}"
} > "$raw/env.tsv"
echo "bench: load average at the start $(load1) on $(nproc) cores (clean figures need a quiet machine)"

if [ "${BENCH_MICRO:-1}" != 0 ]; then
  echo "== micro-benchmarks (one core) =="
  taskset -c 0 "$build/bench/hs_bench" --benchmark_out="$raw/micro.json" \
    --benchmark_out_format=json --benchmark_min_time=0.5 2>&1 | grep -v '^\*\*\*'
fi

# timed ID LABEL THREADS ITEMS CORES STORES CMD...: runs CMD under /usr/bin/time, appends a row
# to stages.tsv (STORES: the store stages whose bytes the row counts, comma-separated) and prints it.
timed() {
  local id=$1 label=$2 threads=$3 items=$4 cores=$5 stores=$6
  shift 6
  /usr/bin/time -f '%e %M' -o "$tmp/time" taskset -c "$cores" "$@" > "$tmp/stdout" 2> "$tmp/stderr" || {
    echo "bench: $label failed:" >&2
    tail -n 20 "$tmp/stderr" >&2
    return 1
  }
  read -r wall rss < "$tmp/time"
  printf '%s\t%s\t%s\t%s\t%s\t%s\t%s\n' "$id" "$label" "$threads" "$items" "$wall" "$rss" "$stores" \
    >> "$raw/stages.tsv"
  awk -v n="$label" -v w="$wall" -v r="$rss" -v i="$items" -v t="$threads" 'BEGIN {
    if (w <= 0) w = 0.005;
    printf "%-48s %3d %8.2f %10.1f %11.1f\n", n, t, w, 1000 * w / i, r / 1024 }'
}
header() { printf '%-48s %3s %8s %10s %11s\n' "$1" "thr" "wall_s" "ms/item" "peak_rss_MB"; }

echo
echo "== whole process: the per-frame stage runner (fixture items) =="
header "run"
for spec in "500 300000 1 0" "500 300000 2 0,1" "20000 1000 2 0,1"; do
  read -r n bytes threads cores <<< "$spec"
  rm -rf "$tmp/store"
  timed "runner-$n-$bytes" "runner: $n items x $bytes B" "$threads" "$n" "$cores" "" \
    "$build/tests/fixtures/hs_test_stage_child" "$tmp/store" bench "$n" "$bytes" 0 "$threads" 16
done

data=data/bench-synth
exp=experiments/bench/experiment.pbtxt
rm -rf "$data"
echo
echo "== stages on $frames synthetic 640x480 frames =="
header "stage"
timed synth "hs-synth (generate + write .mat, zlib)" 1 "$frames" 0 "" \
  "$bin/hs-synth" --config configs/synth/nyu-like.pbtxt --out "$data" --frames "$frames" --threads 1

# One chain of every stage on a fresh store, with THREADS threads on CORES.
chain() {
  local threads=$1 cores=$2 cache="$tmp/cache-$1" log="$raw/chain-$1.log"
  local t=(--threads "$threads")
  : > "$log"
  run() {  # run ID LABEL STORES CMD...: timed, with the chain's threads; keeps stderr in the log
    local id=$1 label=$2 stores=$3
    shift 3
    timed "$id" "$label" "$threads" "$frames" "$cores" "$stores" "$@"
    cat "$tmp/stderr" >> "$log"
  }
  run import "hs-import (NYUv2 .mat -> store)" dataset \
    "$bin/hs-import" --experiment "$exp" --cache "$cache" "${t[@]}" -q
  run layout "hs-extract layout" layout \
    "$bin/hs-extract" layout --experiment "$exp" --cache "$cache" "${t[@]}" -q
  run gt-cuboids "hs-extract gt-cuboids" gt-cuboids \
    "$bin/hs-extract" gt-cuboids --experiment "$exp" --cache "$cache" "${t[@]}" -q
  run boundaries "hs-extract boundaries (built-in weights)" boundaries,boundary-samples,boundary-model \
    "$bin/hs-extract" boundaries --experiment "$exp" --cache "$cache" "${t[@]}" -q
  run proposals "hs-extract proposals (CPMC-RGBD + cuboids, pre-ranker)" proposals,prerank-samples,prerank-model \
    "$bin/hs-extract" proposals --experiment "$exp" --cache "$cache" "${t[@]}"
  run ranker "hs-train-ranker (per training frame)" ranker \
    "$bin/hs-train-ranker" --experiment "$exp" --cache "$cache" -q
  run candidates "hs-extract candidates (score, NMS, top 50)" candidates \
    "$bin/hs-extract" candidates --experiment "$exp" --cache "$cache" "${t[@]}" -q
  run superpixels "hs-extract superpixels" superpixels \
    "$bin/hs-extract" superpixels --experiment "$exp" --cache "$cache" "${t[@]}" -q
  run descriptors "hs-extract descriptors (model + per frame)" descriptors,descriptor-model \
    "$bin/hs-extract" descriptors --experiment "$exp" --cache "$cache" "${t[@]}"
  run unary-models "hs-train-svm (every unary model)" unary-models \
    "$bin/hs-train-svm" --experiment "$exp" --cache "$cache" "${t[@]}" -q
  run features "hs-extract features" features \
    "$bin/hs-extract" features --experiment "$exp" --cache "$cache" "${t[@]}"
  run crf "hs-train-crf (tables + 19 models)" crf-tables,crf-model \
    "$bin/hs-train-crf" --experiment "$exp" --cache "$cache" "${t[@]}" -q
  run score "hs-score (19 configurations)" crf-scores \
    "$bin/hs-score" --experiment "$exp" --cache "$cache" "${t[@]}" -q
  run layout-hit "hs-extract layout (second run: cache hit)" "" \
    "$bin/hs-extract" layout --experiment "$exp" --cache "$cache" "${t[@]}" -q
  "$build/bench/hs_bench_store_bytes" "$cache" > "$raw/store-$threads.tsv"
}
chain 1 0
chain 2 0,1
grep -ho 'proposals: per frame.*\|descriptors: per frame.*\|features: per frame.*' "$raw/chain-1.log" \
  | sed 's/^/  (1 thread) /' || true

echo
nyu_frames=${BENCH_NYU_FRAMES:-1449}
echo "== reading a $nyu_frames-frame NYUv2 .mat: frames at its start, middle and end (one core) =="
if taskset -c 0 "$build/bench/hs_bench_nyu_read" --frames "$nyu_frames" --dir "$tmp" \
    > "$raw/nyu_read.json" 2> "$raw/nyu_read.log"; then
  sed 's/^/  /' "$raw/nyu_read.json"
else
  echo "  FAILED: $raw/nyu_read.log"
  rm -f "$raw/nyu_read.json"
fi

echo
echo "== CRF learning on nyu-like (2 cores) =="
if [ -d "$nyu_cache" ] && /usr/bin/time -f '%e %M' -o "$tmp/time" taskset -c 0,1 \
    "$bin/hs-train-crf" --experiment experiments/nyu-like/experiment.pbtxt --cache "$nyu_cache" \
    --threads 2 --configuration all --configuration "all combined" --measure -q \
    > "$tmp/nyu-crf" 2> "$tmp/nyu-crf.err"; then
  read -r wall rss < "$tmp/time"
  sed 's/^/  /' "$tmp/nyu-crf"
  printf '%s\t%s\n' "$wall" "$rss" > "$raw/crf_nyu.tsv"
  echo "  whole process: ${wall} s, peak RSS $((rss / 1024)) MB"
else
  echo "  (no nyu-like features in $nyu_cache: run make nyu-like first)"
fi

if [ "${BENCH_COMPARE:-1}" != 0 ]; then
  echo
  echo "== comparisons =="
  if [ -x "$build/bench/hs_bench_maxflow" ]; then
    echo "-- max-flow: ours against Boost.Graph BK on CPMC's graphs (one core)"
    taskset -c 0 "$build/bench/hs_bench_maxflow" --frames "${BENCH_MAXFLOW_FRAMES:-3}" \
      > "$raw/maxflow.json" 2> "$raw/maxflow.log" || echo "  FAILED (or flows disagree): $raw/maxflow.log"
  else
    echo "-- max-flow: hs_bench_maxflow not built (libboost-graph-dev: make bench-deps)"
  fi
  if [ -x "$build/bench/hs_bench_cholesky" ]; then
    echo "-- sparse Cholesky: CHOLMOD against Eigen on the spectral cue's matrices (one core)"
    OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1 taskset -c 0 "$build/bench/hs_bench_cholesky" \
      > "$raw/cholesky.json" 2> "$raw/cholesky.log" || echo "  FAILED: $raw/cholesky.log"
  else
    echo "-- sparse Cholesky: hs_bench_cholesky not built (libsuitesparse-dev: make bench-deps)"
  fi

  # The superpixel classifier: on nyu-like's own rows when its unary inputs are in the cache,
  # else on this run's synthetic frames.
  svm_rows=${BENCH_SVM_ROWS:-20000}
  svm_exp=experiments/nyu-like/experiment.pbtxt svm_cache=$nyu_cache
  svm_source="nyu-like (795 training frames, the store in $nyu_cache)"
  if ! [ -d "$nyu_cache" ] || ! "$bin/hs-cache" status --experiment "$svm_exp" --cache "$nyu_cache" 2>/dev/null \
      | awk '$1 == "descriptors" || $1 == "candidates" || $1 == "gt-cuboids" { if ($3 != "complete") bad = 1; n++ }
             END { exit (bad || n < 3) }'; then
    svm_exp=$exp svm_cache="$tmp/cache-1"
    svm_source="this run's $frames synthetic frames (nyu-like's features are not in $nyu_cache)"
  fi
  echo "-- superpixel classifier: libsvm against liblinear, $svm_rows rows of $svm_source"
  if taskset -c 0 "$bin/hs-train-svm" --experiment "$svm_exp" --cache "$svm_cache" -q \
      --compare-learners "$svm_rows" > "$tmp/svm" 2> "$raw/svm.log"; then
    sed 's/^/  /' "$tmp/svm"
    awk -v rows="$svm_rows" -v src="$svm_source" '
      /training and/ { train = $3; test = $6; dims = $10 }
      /liblinear/ { match($0, /\(linear, [a-z]*\)/); solver = substr($0, RSTART + 9, RLENGTH - 10)
                    for (i = 1; i <= NF; i++) { if ($i == "in") ls = $(i + 1); if ($i == "accuracy") la = $(i + 1); if ($i == "ms") lp = $(i - 1) } }
      /libsvm/ { for (i = 1; i <= NF; i++) { if ($i == "in") ss = $(i + 1); if ($i == "accuracy") sa = $(i + 1); if ($i == "ms") sp = $(i - 1) } }
      END { gsub(",", "", la); gsub(",", "", sa)
            printf "{\"rows\": %d, \"source\": \"%s\", \"train_rows\": %d, \"test_rows\": %d, \"dims\": %d, ", rows, src, train, test, dims
            printf "\"liblinear_solver\": \"%s\", \"liblinear_s\": %s, \"liblinear_accuracy\": %s, \"liblinear_predict_ms\": %s, ", solver, ls, la, lp
            printf "\"libsvm_s\": %s, \"libsvm_accuracy\": %s, \"libsvm_predict_ms\": %s}\n", ss, sa, sp }' \
      "$tmp/svm" > "$raw/svm.json"
  else
    echo "  FAILED: $raw/svm.log"
  fi

  # Boundary quality: the real NYU frames' maps (built-in weights, timed here) and the peer's.
  echo "-- boundaries on the real NYU frames beside the peer gPb ($peer_dir)"
  real_exp=bench/real-frames.pbtxt real_cache="$tmp/cache-real"
  if [ -d "$peer_dir" ] &&
     "$bin/hs-import" --experiment "$real_exp" --cache "$real_cache" --threads 1 -q > /dev/null 2> "$raw/boundary_peer.log" &&
     /usr/bin/time -f '%e %M' -o "$tmp/time" taskset -c 0 \
       "$bin/hs-extract" boundaries --experiment "$real_exp" --cache "$real_cache" --threads 1 -q \
       > /dev/null 2>> "$raw/boundary_peer.log" &&
     "$build/bench/hs_bench_boundary_peer" --experiment "$real_exp" --cache "$real_cache" \
       --peer "$peer_dir" -q > "$tmp/peer.json" 2>> "$raw/boundary_peer.log"; then
    read -r wall rss < "$tmp/time"
    n_real=$(ls ../shared/data/real/nyuv2-frames/*-rgb.png 2>/dev/null | wc -l)
    [ "$n_real" -gt 0 ] || n_real=5
    # The JSON with our timing and the weights added (one object; no jq needed).
    sed '$ d' "$tmp/peer.json" > "$raw/boundary_peer.json"
    printf '  ,"weights": "the built-in cue weights (bench/real-frames.pbtxt)"\n  ,"ours_ms_per_frame": %s\n}\n' \
      "$(awk -v w="$wall" -v n="$n_real" 'BEGIN { printf "%.1f", 1000 * w / n }')" >> "$raw/boundary_peer.json"
    echo "  ours: $wall s for $n_real frames (whole process, one core)"
  else
    echo "  FAILED or no peer maps: $raw/boundary_peer.log"
  fi
  # real-frames' own maps (nyu-like's learned weights), when a store has them: read only.
  if [ -d "$nyu_cache" ] && "$build/bench/hs_bench_boundary_peer" --experiment experiments/real-frames/experiment.pbtxt \
       --cache "$nyu_cache" --peer "$peer_dir" -q > "$tmp/peer2.json" 2>> "$raw/boundary_peer.log"; then
    sed '$ d' "$tmp/peer2.json" > "$raw/boundary_peer_learned.json"
    printf '  ,"weights": "nyu-like'"'"'s learned cue weights (experiments/real-frames, maps read from %s; same cost per frame as the built-in weights)"\n}\n' \
      "$nyu_cache" >> "$raw/boundary_peer_learned.json"
  fi
fi

printf 'load_end\t%s\n' "$(load1)" >> "$raw/env.tsv"
printf 'wall_s\t%s\n' "$SECONDS" >> "$raw/env.tsv"  # the whole bench up to the report
echo
"$build/bench/hs_bench_report" "$raw" "$out"
echo
echo "bench: wrote $out/bench.md and $out/bench.json"
