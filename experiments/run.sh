#!/usr/bin/env bash
# Runs an experiment's built stages in order, then its evaluations and a few pictures.
# Usage: experiments/run.sh NAME [BUILD_DIR]   (from the repository root)
#   SYNTH=configs/synth/X.pbtxt  first make the synthetic data the experiment reads
#   SHOW="000001 000002"         frames to draw (default: 000001 000002 000003)
set -euo pipefail
name=$1
build=${2:-build}
bin="$build/bin"
cache=${HS_CACHE:-cache}
exp="experiments/$name/experiment.pbtxt"
out="out/$name"
mkdir -p "$out"

if [ -n "${SYNTH:-}" ]; then
  echo "== hs-synth $SYNTH -> data/synth/$name =="
  "$bin/hs-synth" --config "$SYNTH" --out "data/synth/$name"
fi
echo "== hs-import =="
"$bin/hs-import" --experiment "$exp" --cache "$cache"
echo "== hs-extract layout =="
"$bin/hs-extract" layout --experiment "$exp" --cache "$cache"
if grep -q '^gt_cuboids' "$exp"; then
  echo "== hs-extract gt-cuboids =="
  "$bin/hs-extract" gt-cuboids --experiment "$exp" --cache "$cache"
fi
if grep -q '^boundaries' "$exp"; then
  echo "== hs-extract boundaries =="
  "$bin/hs-extract" boundaries --experiment "$exp" --cache "$cache"
fi
if grep -q '^proposals' "$exp"; then
  echo "== hs-extract proposals =="
  "$bin/hs-extract" proposals --experiment "$exp" --cache "$cache"
  echo "== hs-train-ranker =="
  # A ranker taken from another experiment (ranker.model_from) needs that one run first; without
  # it the candidates and the recall are skipped, the rest still runs.
  ranked=1
  "$bin/hs-train-ranker" --experiment "$exp" --cache "$cache" > "$out/ranker.txt" || ranked=0
  cat "$out/ranker.txt"
  if [ "$ranked" = 1 ]; then
    echo "== hs-extract candidates =="
    "$bin/hs-extract" candidates --experiment "$exp" --cache "$cache"
  else
    echo "(no ranker: candidates and recall skipped)"
  fi
fi
# The unaries: superpixels, descriptors, the unary models (hs-train-svm) and every candidate's
# and ground-truth cuboid's unaries. Models taken from another experiment (model_from) need that
# one run first; without them the models, features and their evaluation are skipped.
unaries=0
if grep -q '^features' "$exp" && [ "$ranked" = 1 ]; then
  echo "== hs-extract superpixels =="
  "$bin/hs-extract" superpixels --experiment "$exp" --cache "$cache"
  described=1
  echo "== hs-extract descriptors =="
  "$bin/hs-extract" descriptors --experiment "$exp" --cache "$cache" || described=0
  if [ "$described" = 1 ]; then
    echo "== hs-train-svm =="
    unaries=1
    "$bin/hs-train-svm" --experiment "$exp" --cache "$cache" > "$out/unary-models.txt" || unaries=0
    tail -n 1 "$out/unary-models.txt"
  fi
  if [ "$unaries" = 1 ]; then
    echo "== hs-extract features =="
    "$bin/hs-extract" features --experiment "$exp" --cache "$cache"
  else
    echo "(no descriptor or unary models: features skipped)"
  fi
fi
# The CRF: the context tables and the weights of every configuration (hs-train-crf), then the MAP
# labels (hs-score). A CRF taken from another experiment (crf.model_from) needs that one run first.
crf=0
if [ "$unaries" = 1 ] && grep -q '^crf' "$exp"; then
  echo "== hs-train-crf =="
  crf=1
  "$bin/hs-train-crf" --experiment "$exp" --cache "$cache" > "$out/crf-models.txt" || crf=0
  cat "$out/crf-models.txt"
  if [ "$crf" = 1 ]; then
    echo "== hs-score =="
    "$bin/hs-score" --experiment "$exp" --cache "$cache" -q
  else
    echo "(no CRF models: scores skipped)"
  fi
fi
echo "== hs-eval layout =="
"$bin/hs-eval" layout --experiment "$exp" --cache "$cache" --json | tee "$out/layout.json"
if grep -q 'synth_truth' "$exp"; then
  echo "== hs-eval gt-fit =="
  "$bin/hs-eval" gt-fit --experiment "$exp" --cache "$cache" --json | tee "$out/gt-fit.json"
fi
if grep -q '^boundaries' "$exp"; then
  echo "== hs-eval boundaries =="
  "$bin/hs-eval" boundaries --experiment "$exp" --cache "$cache" --json | tee "$out/boundaries.json"
fi
if grep -q '^proposals' "$exp"; then
  echo "== hs-eval proposals =="
  "$bin/hs-eval" proposals --experiment "$exp" --cache "$cache" --json | tee "$out/proposals.json"
  if [ "$ranked" = 1 ]; then
    echo "== hs-eval recall =="
    "$bin/hs-eval" recall --experiment "$exp" --cache "$cache" --json --svg "$out/recall.svg" \
      | tee "$out/recall.json"
  fi
fi
if [ "$unaries" = 1 ]; then
  echo "== hs-eval unaries =="
  "$bin/hs-eval" unaries --experiment "$exp" --cache "$cache" --json > "$out/unaries.json"
  "$bin/hs-eval" unaries --experiment "$exp" --cache "$cache"
fi
if [ "$crf" = 1 ]; then
  echo "== hs-eval table1 =="
  "$bin/hs-eval" table1 --experiment "$exp" --cache "$cache" --json > "$out/table1.json"
  "$bin/hs-eval" table1 --experiment "$exp" --cache "$cache"
  echo "== hs-eval detect / per-class / ap =="
  for e in detect per-class ap; do
    "$bin/hs-eval" $e --experiment "$exp" --cache "$cache" --json > "$out/$e.json"
  done
  "$bin/hs-eval" detect --experiment "$exp" --cache "$cache"
  "$bin/hs-eval" ap --experiment "$exp" --cache "$cache"
fi
echo "== hs-show =="
for f in ${SHOW:-000001 000002 000003}; do
  "$bin/hs-show" --experiment "$exp" --cache "$cache" --frame "$f" --out "$out/frame-$f.png"
  if grep -q '^boundaries' "$exp"; then
    "$bin/hs-show" --experiment "$exp" --cache "$cache" --frame "$f" --boundaries \
      --out "$out/boundaries-$f.png"
  fi
  if grep -q '^proposals' "$exp" && [ "$ranked" = 1 ]; then
    "$bin/hs-show" --experiment "$exp" --cache "$cache" --frame "$f" --candidates 8 \
      --out "$out/candidates-$f.png"
  fi
done
echo "Figures and pictures are in $out/"
