#!/usr/bin/env bash
# One phase of a sharded run (submit.sh submits it): PHASE P1..P6 runs as an array task (the
# shard is SLURM_ARRAY_TASK_ID of HS_SHARDS), M1..M6 as the merge job after the array.
# Environment (from submit.sh): HS_EXP, HS_SHARDS, HS_WORK, HS_BIN; HS_LOCAL_DIR.
#SBATCH --cpus-per-task=1
set -euo pipefail
phase=${1:?usage: phase.sh P1..P6|M1..M6}
: "${HS_EXP:?}" "${HS_SHARDS:?}" "${HS_WORK:?}" "${HS_BIN:?}"
x="experiments/$HS_EXP/experiment.pbtxt"
bin=$HS_BIN
has() { grep -q "^$1 *{" "$x"; }
scratch=${HS_LOCAL_DIR:-${TMPDIR:-/tmp}}
local_dir=$(mktemp -d "$scratch/hs-$HS_EXP-$phase.XXXXXX")
trap 'rm -rf "$local_dir"' EXIT
store="$local_dir/store"
HS=(--experiment "$x" --cache "$store" -q)
say() { echo "phase.sh $phase${shard:+ shard $shard}: $*"; }
run() { say "$*"; "$@"; }
have_merged() { compgen -G "$HS_WORK/merged/*.hsb" > /dev/null; }

crf_count() { has crf && "$bin/hs-train-crf" --experiment "$x" -q --list | wc -l || echo 0; }

case "$phase" in
  P[1-6])
    shard="${SLURM_ARRAY_TASK_ID:?P phases run as array tasks}/$HS_SHARDS"
    S=(--shard "$shard")
    if have_merged; then run "$bin/hs-cache" --cache "$store" import "$HS_WORK/merged" --shard "$shard"; fi
    case "$phase" in
      P1) run "$bin/hs-import" "${HS[@]}" "${S[@]}"
          run "$bin/hs-extract" layout "${HS[@]}" "${S[@]}"
          has gt_cuboids && run "$bin/hs-extract" gt-cuboids "${HS[@]}" "${S[@]}"
          has boundaries && run "$bin/hs-extract" boundaries "${HS[@]}" "${S[@]}" ;;
      P2) has boundaries && run "$bin/hs-extract" boundaries "${HS[@]}" "${S[@]}"
          has superpixels && run "$bin/hs-extract" superpixels "${HS[@]}" "${S[@]}"
          has proposals && run "$bin/hs-extract" proposals "${HS[@]}" "${S[@]}" ;;
      P3) has proposals && run "$bin/hs-extract" proposals "${HS[@]}" "${S[@]}"
          has descriptors && run "$bin/hs-extract" descriptors "${HS[@]}" "${S[@]}" ;;
      P4) has candidates && run "$bin/hs-extract" candidates "${HS[@]}" "${S[@]}" ;;
      P5) has features && run "$bin/hs-extract" features "${HS[@]}" "${S[@]}" ;;
      P6) for i in $(seq 1 "$(crf_count)"); do run "$bin/hs-score" "${HS[@]}" "${S[@]}" --index "$i"; done ;;
    esac
    i=${SLURM_ARRAY_TASK_ID}
    out="$HS_WORK/shards/$phase/$i"
    rm -rf "$out.tmp" && mkdir -p "$out.tmp"
    run "$bin/hs-cache" --cache "$store" export --to "$out.tmp" --skip-in "$HS_WORK/merged"
    rm -rf "$out" && mv "$out.tmp" "$out"
    ;;
  M[1-6])
    p="P${phase#M}"
    inputs=()
    have_merged && inputs+=("$HS_WORK/merged")
    for i in $(seq 0 $((HS_SHARDS - 1))); do
      [ -d "$HS_WORK/shards/$p/$i" ] || { say "no bundles of shard $i in $HS_WORK/shards/$p (did its task fail?)"; exit 1; }
      compgen -G "$HS_WORK/shards/$p/$i/*.hsb" > /dev/null && inputs+=("$HS_WORK/shards/$p/$i")
    done
    run "$bin/hs-cache" --cache "$store" import "${inputs[@]}"
    case "$phase" in
      M1) has boundaries && run "$bin/hs-extract" boundaries "${HS[@]}" --learn-only ;;
      M2) has proposals && run "$bin/hs-extract" proposals "${HS[@]}" --learn-only
          has descriptors && run "$bin/hs-extract" descriptors "${HS[@]}" --learn-only ;;
      M3) has ranker && run "$bin/hs-train-ranker" "${HS[@]}" ;;
      M4) has unary_models && run "$bin/hs-train-svm" "${HS[@]}" ;;
      M5) for i in $(seq 1 "$(crf_count)"); do run "$bin/hs-train-crf" "${HS[@]}" --index "$i"; done ;;
      M6) out=${HS_OUT:-out/$HS_EXP}
          mkdir -p "$out"
          for e in $("$bin/hs-eval" list --experiment "$x"); do
            run "$bin/hs-eval" "$e" "${HS[@]}" --json > "$out/$e.json.tmp" && mv "$out/$e.json.tmp" "$out/$e.json"
          done
          run "$bin/hs-report" --experiment "$x" --cache "$store" --out "$out" ;;
    esac
    run "$bin/hs-cache" --cache "$store" export --to "$HS_WORK/merged" --skip-in "$HS_WORK/merged"
    ;;
  *) echo "phase.sh: unknown phase '$phase' (P1..P6, M1..M6)" >&2; exit 2 ;;
esac
say "done"
