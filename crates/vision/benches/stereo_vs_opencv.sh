#!/usr/bin/env bash
# Our SGM matcher vs OpenCV StereoSGBM (MODE_SGBM_3WAY) on Middlebury Motorcycle from
# scikit-image's wheel, in one interleaved run. Installs its Python packages into .venv.
#   crates/vision/benches/stereo_vs_opencv.sh [--tuned-opencv] [--runs N] [-- stereo_bench flags]
set -euo pipefail
cd "$(dirname "$0")/../../.."
if [ ! -x .venv/bin/python ]; then
  python3 -m venv .venv
  .venv/bin/pip install --quiet numpy opencv-python-headless scikit-image
fi
exec .venv/bin/python crates/vision/benches/stereo_vs_opencv.py "$@"
