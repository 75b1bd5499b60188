#!/usr/bin/env bash
# make demo: the main job on the built-in synthetic data, as far as the pipeline is built:
# hs-synth (configs/synth/demo.pbtxt), hs-import, layout, ground-truth cuboids, boundaries,
# CPMC-RGBD proposals, the ranker and the candidates, the unaries (superpixels, descriptors,
# hs-train-svm, features), the CRF (hs-train-crf, hs-score: the paper's Table 1 and 2
# configurations), their evaluation against the synthetic truth (with the base-recall curve, the
# unaries' accuracies, Table 1, the detections' Tables 2-3 and AP), and pictures of three frames.
# Usage: experiments/demo/run.sh BUILD_DIR
set -euo pipefail
build=${1:-build}
SYNTH=configs/synth/demo.pbtxt SHOW="${SHOW:-000001 000040 000100}" experiments/run.sh demo "$build"
echo
echo "Built so far: synthetic data, import (NYUv2 .mat, SUN RGB-D, frame folders), room layout,"
echo "ground-truth cuboids, boundaries, proposals, their ranker and candidates, the unaries"
echo "(superpixels, kernel and scene descriptors, hs-train-svm, features), the CRF (hs-train-crf,"
echo "hs-score), hs-eval layout / gt-fit / boundaries / proposals / recall / unaries / table1 /"
echo "detect / per-class / ap and hs-show."
echo "Not built yet: make rules per stage and the report (hs-report)."
