#!/usr/bin/env bash
# make demo: the main job on the built-in synthetic data, as far as the pipeline is built:
# hs-synth (configs/synth/demo.pbtxt), hs-import, layout, ground-truth cuboids, boundaries,
# CPMC-RGBD proposals, the ranker and the candidates, the unaries (superpixels, descriptors,
# hs-train-svm, features), their evaluation against the synthetic truth (with the base-recall
# curve and the unaries' accuracies), and pictures of three frames.
# Usage: experiments/demo/run.sh BUILD_DIR
set -euo pipefail
build=${1:-build}
SYNTH=configs/synth/demo.pbtxt SHOW="${SHOW:-000001 000040 000100}" experiments/run.sh demo "$build"
echo
echo "Built so far: synthetic data, import (NYUv2 .mat, SUN RGB-D, frame folders), room layout,"
echo "ground-truth cuboids, boundaries, proposals, their ranker and candidates, the unaries"
echo "(superpixels, kernel and scene descriptors, hs-train-svm, features), hs-eval layout /"
echo "gt-fit / boundaries / proposals / recall / unaries and hs-show."
echo "Not built yet: the CRF (learning and inference), detection evaluation and the reports."
