#!/usr/bin/env bash
# Our SGM matcher vs OpenCV StereoSGBM (MODE_SGBM_3WAY) on Middlebury Motorcycle from
# scikit-image's wheel or a rendered close landmark, at 64 and 128 disparities, in one interleaved
# run. Installs its Python packages into .venv.
#   crates/vision/benches/stereo_vs_opencv.sh [--scene motorcycle|close] [--disparities 64,128]
#       [--tuned-opencv] [--runs N] [-- stereo_bench flags]
set -euo pipefail
cd "$(dirname "$0")/../../.."
if [ ! -x .venv/bin/python ]; then
  python3 -m venv .venv
  .venv/bin/pip install --quiet numpy opencv-python-headless scikit-image
fi
exec .venv/bin/python crates/vision/benches/stereo_vs_opencv.py "$@"
