#!/usr/bin/env bash
# Runs an experiment on a Slurm cluster, its frames split into SHARDS shards:
#   experiments/slurm/submit.sh EXP SHARDS WORK
# from the repository root, on a login node that sees the same repository, build and WORK
# (a shared filesystem) as the compute nodes. Submits, and prints the job ids:
#   P1..P6  job arrays, one task per shard: each task fills a store of its own on the node's
#           local disk (LMDB does not live on NFS), from WORK/merged's bundles and its frames;
#           it writes the new stages as bundles to WORK/shards/Pk/I;
#   M1..M6  one job each, after the array (--dependency=afterok): a fresh local store from
#           WORK/merged and the array's bundles (hs-cache import: every value verified, a stage
#           complete only when every shard is), the steps that learn from every frame, and the
#           new stages back to WORK/merged.
# The phases (experiments/slurm/phase.sh): P1 import, layout, gt-cuboids, boundary samples;
# M1 the boundary model; P2 boundary maps, superpixels, prerank samples; M2 the prerank and
# kernel-descriptor models; P3 proposals, descriptors; M3 the ranker; P4 candidates; M4 the
# unary models; P5 features; M5 every CRF configuration's weights; P6 their MAP labels; M6 the
# evaluations and the report (out/EXP). A stage the experiment does not have is skipped.
# When every job is done, WORK/merged holds the whole run: `hs-cache import WORK/merged` into
# an empty store gives the store a local `make` of the experiment would have made.
# Environment:
#   BIN=build/bin          the holiscene executables (on the shared filesystem)
#   SYNTH=configs/synth/X  make the synthetic dataset first (here, before submitting)
#   SBATCH_ARGS="..."      options for every job (--partition, --time, --account, --mem ...)
#   HS_OUT=out/EXP         where M6 writes the evaluations and the report
#   HS_LOCAL_DIR=/tmp      node-local scratch for the stores (default: $TMPDIR, else /tmp)
# Rerunning with the same WORK resumes: a phase whose bundles are there is quick, as every
# stage's key is complete in the store it imports.
set -euo pipefail
usage="usage: experiments/slurm/submit.sh EXP SHARDS WORK"
exp=${1:?$usage}
shards=${2:?$usage}
work=${3:?$usage}
bin=${BIN:-build/bin}
here=$(cd "$(dirname "$0")" && pwd)
x="experiments/$exp/experiment.pbtxt"
[ -f "$x" ] || { echo "submit.sh: $x: no such experiment file (run from the repository root)" >&2; exit 2; }
[[ "$shards" =~ ^[1-9][0-9]*$ ]] || { echo "submit.sh: SHARDS '$shards': expected a positive integer" >&2; exit 2; }
[ -x "$bin/hs-extract" ] || { echo "submit.sh: $bin/hs-extract: not built (make build, or set BIN)" >&2; exit 2; }
command -v sbatch >/dev/null || { echo "submit.sh: sbatch: not found (not a Slurm login node?)" >&2; exit 2; }
if [ -n "${SYNTH:-}" ]; then "$bin/hs-synth" --config "$SYNTH" --out "data/synth/$exp"; fi
mkdir -p "$work/logs" "$work/merged" "$work/shards"
work=$(cd "$work" && pwd)
bin=$(cd "$bin" && pwd)

# shellcheck disable=SC2206
extra=(${SBATCH_ARGS:-})
env="ALL,HS_EXP=$exp,HS_SHARDS=$shards,HS_WORK=$work,HS_BIN=$bin,HS_OUT=${HS_OUT:-out/$exp}"
submit() {  # submit NAME DEPENDENCY [ARRAY]: prints the job id
  local name=$1 dep=$2 array=${3:-}
  local args=(--parsable --job-name="hs-$exp-$name" --chdir="$PWD" --export="$env"
              --output="$work/logs/%x-%A_%a.out" "${extra[@]}")
  [ -n "$dep" ] && args+=(--dependency="afterok:$dep")
  if [ -n "$array" ]; then args+=(--array="$array"); else args+=(--output="$work/logs/%x-%j.out"); fi
  sbatch "${args[@]}" "$here/phase.sh" "$name" | cut -d';' -f1
}

dep=""
: > "$work/jobs.txt"
for k in 1 2 3 4 5 6; do
  a=$(submit "P$k" "$dep" "0-$((shards - 1))")
  m=$(submit "M$k" "$a")
  printf 'P%s %s\nM%s %s\n' "$k" "$a" "$k" "$m" >> "$work/jobs.txt"
  echo "submit.sh: P$k array job $a ($shards tasks), then M$k job $m"
  dep=$m
done
echo "submit.sh: the last job is $dep; logs in $work/logs, job ids in $work/jobs.txt"
echo "$dep" > "$work/last-job"
