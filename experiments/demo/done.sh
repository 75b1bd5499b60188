#!/usr/bin/env bash
# What `make demo` prints at the end: where the report is, and what the pipeline has built.
set -euo pipefail
echo
echo "Report: out/demo/report.html (self-contained; open it in a browser) and out/demo/report.md"
echo "Figures as JSON: out/demo/*.json; pictures: out/demo/*.png"
echo
echo "Built: synthetic data, import (NYUv2 .mat, SUN RGB-D, frame folders), room layout,"
echo "ground-truth cuboids, boundaries, proposals, their ranker and candidates, the unaries"
echo "(superpixels, kernel and scene descriptors, hs-train-svm, features), the CRF (hs-train-crf,"
echo "hs-score), the evaluations (hs-eval: layout, gt-fit, boundaries, proposals, recall,"
echo "unaries, table1, learning, detect, per-class, ap; stored in the store), hs-show and"
echo "hs-report, each stage a make rule (experiments/experiment.mk); runs split across machines"
echo "(--shard I/N, hs-cache merge / export / import / diff / gc, experiments/slurm for Slurm)."
