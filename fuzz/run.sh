#!/usr/bin/env bash
# Runs the libFuzzer targets of a fuzz build one after the other, each for SECONDS, and prints
# one line a target: executions, executions/s, coverage (edges, features), corpus size, result.
#   fuzz/run.sh BUILD_DIR SECONDS [NAME...]      (NAME: nyu_mat73, png, ...; default: all)
# FUZZ_SEED=N fixes libFuzzer's seed (the same mutations in the same order on every run, so a
# failure repeats); unset or 0, each run draws its own.
# Corpus: BUILD_DIR/fuzz/corpus/NAME (kept, grows across runs), read with the seeds of
# BUILD_DIR/fuzz/seeds/NAME and the committed regression inputs of fuzz/corpus/NAME. A crash,
# timeout or OOM leaves its input in BUILD_DIR/fuzz/crashes/NAME/ and makes the exit status 1.
# Each target's full log: BUILD_DIR/fuzz/logs/NAME.log.
set -uo pipefail

build=${1:?usage: fuzz/run.sh BUILD_DIR SECONDS [NAME...]}
seconds=${2:?usage: fuzz/run.sh BUILD_DIR SECONDS [NAME...]}
shift 2
here=$(cd "$(dirname "$0")" && pwd)
bin="$build/fuzz"
if [ $# -gt 0 ]; then
  names=("$@")
else
  names=()
  for exe in "$bin"/fuzz_*; do [ -x "$exe" ] && names+=("${exe##*/fuzz_}"); done
fi
if [ ${#names[@]} -eq 0 ]; then
  echo "fuzz/run.sh: no fuzz_* executables in $bin (build them first: make fuzz)" >&2
  exit 2
fi

# Leaks are checked, less those HDF5 and matio make on their own error paths (fuzz/lsan.supp);
# sanitizer reports are fatal. A malloc of more than 512 MiB returns NULL, as on a machine without
# overcommit: matio and HDF5 allocate the sizes a corrupt header claims (lazily committed, so
# harmless in a normal build) and must then fail cleanly; our own code caps sizes first, and a
# failed `new` there is still reported (operator new does not return NULL).
export ASAN_OPTIONS="${ASAN_OPTIONS:-halt_on_error=1:detect_leaks=1:allocator_may_return_null=1:max_allocation_size_mb=512}"
export LSAN_OPTIONS="${LSAN_OPTIONS:-suppressions=$here/lsan.supp:print_suppressions=0}"
export UBSAN_OPTIONS="${UBSAN_OPTIONS:-halt_on_error=1:print_stacktrace=1}"

failed=0
printf '%-16s %10s %8s %7s %7s %7s  %s\n' target runs exec/s cov ft corpus result
for name in "${names[@]}"; do
  exe="$bin/fuzz_$name"
  if [ ! -x "$exe" ]; then
    echo "fuzz/run.sh: $exe: no such target" >&2
    failed=1
    continue
  fi
  corpus="$bin/corpus/$name"
  crashes="$bin/crashes/$name"
  log="$bin/logs/$name.log"
  mkdir -p "$corpus" "$crashes" "$(dirname "$log")"
  dirs=("$corpus")
  [ -d "$bin/seeds/$name" ] && dirs+=("$bin/seeds/$name")
  [ -d "$here/corpus/$name" ] && dirs+=("$here/corpus/$name")
  opts=(-max_total_time="$seconds" -timeout=20 -rss_limit_mb=2560 -malloc_limit_mb=2048
        -max_len=65536 -print_final_stats=1 -artifact_prefix="$crashes/")
  [ -f "$bin/seeds/$name.dict" ] && opts+=(-dict="$bin/seeds/$name.dict")
  [ "${FUZZ_SEED:-0}" != 0 ] && opts+=(-seed="$FUZZ_SEED")
  "$exe" "${opts[@]}" "${dirs[@]}" >"$log" 2>&1
  rc=$?
  runs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)
  rate=$(sed -n 's/^stat::average_exec_per_sec: *//p' "$log" | tail -1)
  status_line=$(grep -E '^#[0-9]+' "$log" | tail -1)
  cov=$(sed -n 's/.* cov: \([0-9]*\).*/\1/p' <<<"$status_line")
  ft=$(sed -n 's/.* ft: \([0-9]*\).*/\1/p' <<<"$status_line")
  units=$(find "$corpus" -type f | wc -l)
  if [ $rc -eq 0 ]; then
    result=ok
  else
    failed=1
    artifact=$(sed -n 's/.*Test unit written to \(.*\)/\1/p' "$log" | tail -1)
    what=$(grep -m1 -E '^(==[0-9]+==ERROR|SUMMARY|.*runtime error:|==[0-9]+== ERROR: libFuzzer)' "$log")
    result="FAILED (exit $rc): ${what:-see $log}; input: ${artifact:-none}"
  fi
  printf '%-16s %10s %8s %7s %7s %7s  %s\n' "$name" "${runs:-?}" "${rate:-?}" "${cov:-?}" \
    "${ft:-?}" "$units" "$result"
done
exit $failed
