#!/usr/bin/env bash
# make bench: micro-benchmarks (Google Benchmark), then whole-process stage timings with peak
# memory. Usage: bench/run.sh BUILD_DIR
set -euo pipefail
build=${1:-build}
out=${BENCH_OUT:-$build/bench-results}
mkdir -p "$out"

echo "== micro-benchmarks (one core) =="
taskset -c 0 "$build/bench/hs_bench" --benchmark_out="$out/micro.json" \
  --benchmark_out_format=json --benchmark_min_time=0.5 2>&1 | grep -v '^\*\*\*'

echo
echo "== whole process: the per-frame stage runner =="
printf '%-52s %9s %10s %10s %11s\n' "run" "wall_s" "items/s" "MB/s" "peak_rss_MB"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
row() {  # name items payload threads cores
  local name=$1 items=$2 payload=$3 threads=$4 cores=$5
  rm -rf "$tmp/store"
  /usr/bin/time -f '%e %M' -o "$tmp/time" taskset -c "$cores" \
    "$build/tests/fixtures/hs_test_stage_child" "$tmp/store" bench "$items" "$payload" 0 \
    "$threads" 16 > /dev/null
  read -r wall rss < "$tmp/time"
  awk -v n="$name" -v w="$wall" -v r="$rss" -v i="$items" -v p="$payload" 'BEGIN {
    if (w <= 0) w = 0.005;
    printf "%-52s %9.2f %10.1f %10.1f %11.1f\n", n, w, i / w, i * p / w / 1e6, r / 1024 }'
}
row "500 items x 300 KB, 1 thread, 1 core" 500 300000 1 0
row "500 items x 300 KB, 2 threads, 2 cores" 500 300000 2 0,1
row "20000 items x 1 KB, 2 threads, 2 cores" 20000 1000 2 0,1
