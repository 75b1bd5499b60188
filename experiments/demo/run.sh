#!/usr/bin/env bash
# make demo: the main job on the built-in data, as far as the pipeline is built.
# Usage: experiments/demo/run.sh BUILD_DIR
set -euo pipefail
build=${1:-build}
bin="$build/bin"
cache=${HS_CACHE:-cache}
experiment=experiments/demo/experiment.pbtxt

echo "== hs-import: frames into the store ($cache) =="
"$bin/hs-import" --experiment "$experiment" --cache "$cache"
echo
echo "== hs-cache ls =="
"$bin/hs-cache" --cache "$cache" ls
echo
echo "== hs-cache verify =="
"$bin/hs-cache" --cache "$cache" verify
echo
echo "Built so far: the store, the stage runner and hs-import for frame folders."
echo "Not built yet: hs-synth (the built-in synthetic data), layout, cuboids, boundaries,"
echo "proposals, the CRF and the reports; until hs-synth lands the demo imports the real NYUv2"
echo "frames in ../shared/data/real/nyuv2-frames."
