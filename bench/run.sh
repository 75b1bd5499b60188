#!/usr/bin/env bash
# make bench: micro-benchmarks (Google Benchmark), then whole-process timings with peak memory:
# the stage runner alone, and each built stage on synthetic frames, one core each.
# Usage: bench/run.sh BUILD_DIR
set -euo pipefail
build=${1:-build}
bin="$build/bin"
out=${BENCH_OUT:-$build/bench-results}
frames=${BENCH_FRAMES:-40}
mkdir -p "$out"

echo "== micro-benchmarks (one core) =="
taskset -c 0 "$build/bench/hs_bench" --benchmark_out="$out/micro.json" \
  --benchmark_out_format=json --benchmark_min_time=0.5 2>&1 | grep -v '^\*\*\*'

tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
# timed NAME ITEMS CORES CMD...: one table row from /usr/bin/time.
timed() {
  local name=$1 items=$2 cores=$3
  shift 3
  /usr/bin/time -f '%e %M' -o "$tmp/time" taskset -c "$cores" "$@" > "$tmp/stdout" 2> "$tmp/stderr" || {
    cat "$tmp/stderr" >&2
    return 1
  }
  read -r wall rss < "$tmp/time"
  awk -v n="$name" -v w="$wall" -v r="$rss" -v i="$items" 'BEGIN {
    if (w <= 0) w = 0.005;
    printf "%-46s %8.2f %9.1f %10.1f %11.1f\n", n, w, i / w, 1000 * w / i, r / 1024 }'
}
header() { printf '%-46s %8s %9s %10s %11s\n' "$1" "wall_s" "items/s" "ms/item" "peak_rss_MB"; }

echo
echo "== whole process: the per-frame stage runner (fixture items) =="
header "run"
for spec in "500 300000 1 0" "500 300000 2 0,1" "20000 1000 2 0,1"; do
  read -r n bytes threads cores <<< "$spec"
  rm -rf "$tmp/store"
  timed "$n items x $bytes B, $threads thread(s)" "$n" "$cores" \
    "$build/tests/fixtures/hs_test_stage_child" "$tmp/store" bench "$n" "$bytes" 0 "$threads" 16
done

echo
echo "== stages on $frames synthetic 640x480 frames, one thread on one core =="
header "stage"
data=data/bench-synth
cache="$tmp/cache"
exp=experiments/bench/experiment.pbtxt
rm -rf "$data"
timed "hs-synth (generate + write .mat, zlib)" "$frames" 0 \
  "$bin/hs-synth" --config configs/synth/nyu-like.pbtxt --out "$data" --frames "$frames" --threads 1
grep -o 'generating [0-9.]* frames/s per thread' "$tmp/stdout" | sed 's/^/  hs-synth: /'
timed "hs-import (NYUv2 .mat -> store)" "$frames" 0 \
  "$bin/hs-import" --experiment "$exp" --cache "$cache" --threads 1 -q
timed "hs-extract layout" "$frames" 0 \
  "$bin/hs-extract" layout --experiment "$exp" --cache "$cache" --threads 1 -q
timed "hs-extract gt-cuboids" "$frames" 0 \
  "$bin/hs-extract" gt-cuboids --experiment "$exp" --cache "$cache" --threads 1 -q
timed "hs-extract boundaries (built-in weights)" "$frames" 0 \
  "$bin/hs-extract" boundaries --experiment "$exp" --cache "$cache" --threads 1 -q
timed "hs-extract proposals (CPMC-RGBD + cuboids)" "$frames" 0 \
  "$bin/hs-extract" proposals --experiment "$exp" --cache "$cache" --threads 1
grep -o 'prerank-samples/[0-9a-f]*: .*' "$tmp/stderr" | sed 's/^/  pre-ranker learning (in the row above): /'
grep -o 'prerank-model: .*' "$tmp/stderr" | sed 's/^/  /'
grep -o 'proposals: per frame.*' "$tmp/stderr" | sed 's/^/  /'
timed "hs-train-ranker (per training frame)" "$frames" 0 \
  "$bin/hs-train-ranker" --experiment "$exp" --cache "$cache" -q
timed "hs-extract candidates (score, NMS, top 50)" "$frames" 0 \
  "$bin/hs-extract" candidates --experiment "$exp" --cache "$cache" --threads 1 -q
timed "hs-extract superpixels" "$frames" 0 \
  "$bin/hs-extract" superpixels --experiment "$exp" --cache "$cache" --threads 1 -q
timed "hs-extract descriptors (model + per frame)" "$frames" 0 \
  "$bin/hs-extract" descriptors --experiment "$exp" --cache "$cache" --threads 1
grep -o 'descriptor-model: learned.*' "$tmp/stderr" | sed 's/^/  /'
grep -o 'descriptors: per frame.*' "$tmp/stderr" | sed 's/^/  /'
timed "hs-train-svm (every unary model, 2 cores)" "$frames" 0,1 \
  "$bin/hs-train-svm" --experiment "$exp" --cache "$cache" --threads 2 -q
tail -n 1 "$tmp/stdout" | sed 's/^/  /'
timed "hs-extract features" "$frames" 0 \
  "$bin/hs-extract" features --experiment "$exp" --cache "$cache" --threads 1
grep -o 'features: per frame.*' "$tmp/stderr" | sed 's/^/  /'
timed "hs-train-crf (tables + 19 models, 2 cores)" "$frames" 0,1 \
  "$bin/hs-train-crf" --experiment "$exp" --cache "$cache" --threads 2 -q
timed "hs-score (19 configurations, one core)" "$frames" 0 \
  "$bin/hs-score" --experiment "$exp" --cache "$cache" --threads 1 -q
timed "hs-extract layout (second run: cache hit)" "$frames" 0 \
  "$bin/hs-extract" layout --experiment "$exp" --cache "$cache" --threads 1 -q

# The CRF's learning time on the nyu-like training split (the design's budget: <= 30 s at K = 15
# on 2 cores), when `make nyu-like` has put its features in the cache: one learning run of the
# "all" candidates configuration (K = crf.learning.train_k = 15) with the C and epsilon its
# stored model chose, nothing stored.
nyu_cache=${HS_CACHE:-cache}
echo
echo "== CRF learning on nyu-like (2 cores) =="
if [ -d "$nyu_cache" ] && /usr/bin/time -f '%e %M' -o "$tmp/time" taskset -c 0,1 \
    "$bin/hs-train-crf" --experiment experiments/nyu-like/experiment.pbtxt --cache "$nyu_cache" \
    --threads 2 --configuration all --configuration "all combined" --measure -q \
    > "$tmp/nyu-crf" 2> "$tmp/nyu-crf.err"; then
  read -r wall rss < "$tmp/time"
  sed 's/^/  /' "$tmp/nyu-crf"
  echo "  whole process: ${wall} s, peak RSS $((rss / 1024)) MB"
else
  echo "  (no nyu-like features in $nyu_cache: run make nyu-like first)"
fi
