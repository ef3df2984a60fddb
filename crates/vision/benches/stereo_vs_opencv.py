#!/usr/bin/env python3
"""Compare the crate's SGM matcher with OpenCV StereoSGBM (MODE_SGBM_3WAY) on Middlebury
Motorcycle, as shipped in scikit-image's data directory (741x500, GT invalid = +inf).

Needs: numpy, opencv-python-headless, scikit-image (`benches/stereo_vs_opencv.sh` installs
them into .venv and runs this). Builds `crates/vision/examples/stereo_bench.rs` with `cargo build --release`
(under `flock /tmp/cargo.lock`) unless --no-build is given.

Metrics over pixels with finite ground truth (GT):
  bad-T    = share of pixels with a valid output whose |d - GT| > T
  MAE      = mean |d - GT| over the same pixels
  coverage = valid outputs / pixels with finite GT
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

import cv2
import numpy as np
import skimage

# the workspace root (crates/vision/benches/ is three levels below it)
CRATE = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", "..", ".."))


def load_motorcycle():
    data = os.path.join(os.path.dirname(skimage.__file__), "data")
    left_path = os.path.join(data, "motorcycle_left.png")
    right_path = os.path.join(data, "motorcycle_right.png")
    gt = np.load(os.path.join(data, "motorcycle_disp.npz"))["arr_0"].astype(np.float32)
    return left_path, right_path, gt


def metrics(disparity, gt):
    has_gt = np.isfinite(gt)
    valid = np.isfinite(disparity) & has_gt
    error = np.abs(disparity[valid] - gt[valid])
    return {
        "bad2": 100.0 * np.mean(error > 2.0),
        "bad1": 100.0 * np.mean(error > 1.0),
        "mae": float(np.mean(error)),
        "coverage": 100.0 * valid.sum() / has_gt.sum(),
    }


def opencv_sgbm(left_path, right_path, **overrides):
    """StereoSGBM 3-way with the parameters of OpenCV's stereo_match sample (blockSize 5).
    Returns a function running one timed batch: runs -> (disparity, list of ms)."""
    cv2.setNumThreads(2)
    left, right = cv2.imread(left_path), cv2.imread(right_path)  # 3-channel, as in the sample
    block = 5
    params = dict(
        minDisparity=0,
        numDisparities=64,
        blockSize=block,
        P1=8 * 3 * block * block,
        P2=32 * 3 * block * block,
        disp12MaxDiff=1,
        uniquenessRatio=10,
        speckleWindowSize=100,
        speckleRange=32,
        mode=cv2.STEREO_SGBM_MODE_SGBM_3WAY,
    )
    params.update(overrides)
    matcher = cv2.StereoSGBM_create(**params)
    matcher.compute(left, right)  # warm-up

    def batch(runs):
        times = []
        for _ in range(runs):
            start = time.perf_counter()
            raw = matcher.compute(left, right)
            times.append((time.perf_counter() - start) * 1e3)
        # Fixed point with 4 fractional bits; anything below minDisparity is invalid.
        disparity = raw.astype(np.float32) / 16.0
        disparity[raw < params["minDisparity"] * 16] = np.nan
        return disparity, times

    return batch


def target_dir():
    return os.environ.get("CARGO_TARGET_DIR", os.path.join(CRATE, "target"))


def build_example():
    env = dict(os.environ, CARGO_TARGET_DIR=target_dir())
    subprocess.run(
        ["flock", "/tmp/cargo.lock", "cargo", "build", "--release", "-p", "vision", "--example", "stereo_bench"],
        cwd=CRATE,
        env=env,
        check=True,
    )
    return os.path.join(env["CARGO_TARGET_DIR"], "release", "examples", "stereo_bench")


def ours(binary, left_path, right_path, shape, extra_args):
    """Returns a function running one batch of the example binary (which warms up first)."""

    def batch(runs):
        with tempfile.TemporaryDirectory() as tmp:
            out = os.path.join(tmp, "disparity.f32")
            cmd = [binary, left_path, right_path, out, "--runs", str(runs), "--threads", "2",
                   "--disparities", "64", *extra_args]
            line = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout.strip()
            timing = json.loads(line.splitlines()[-1])
            disparity = np.fromfile(out, dtype="<f4").reshape(shape)
        return disparity, [timing["median_ms"]] * runs  # the batch median stands for its runs

    return batch


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", type=int, default=50, help="timed runs per method (after warm-up)")
    parser.add_argument("--rounds", type=int, default=5,
                        help="the runs are split into this many interleaved rounds, so that load from "
                             "other processes on a shared machine hits every method alike")
    parser.add_argument("--no-build", action="store_true", help="use the already built example")
    parser.add_argument("--tuned-opencv", action="store_true",
                        help="also run OpenCV with P1=8*bs^2, P2=32*bs^2, uniquenessRatio=15 (its best "
                             "setting in a small sweep on this pair)")
    parser.add_argument("ours_args", nargs="*", help="extra flags for stereo_bench (after --)")
    args = parser.parse_args()
    if args.runs < 20:
        sys.exit("use at least 20 runs")

    left_path, right_path, gt = load_motorcycle()
    binary = (os.path.join(target_dir(), "release", "examples", "stereo_bench")
              if args.no_build else build_example())

    methods = [("OpenCV SGBM_3WAY", opencv_sgbm(left_path, right_path))]
    if args.tuned_opencv:
        methods.append(("OpenCV SGBM_3WAY tuned",
                        opencv_sgbm(left_path, right_path, P1=8 * 25, P2=32 * 25, uniquenessRatio=15)))
    methods.append(("ours (SGM census)", ours(binary, left_path, right_path, gt.shape, args.ours_args)))

    per_round = -(-args.runs // args.rounds)
    times = {name: [] for name, _ in methods}
    disparities = {}
    for _ in range(args.rounds):
        for name, batch in methods:
            disparities[name], batch_times = batch(per_round)
            times[name].extend(batch_times)

    total = per_round * args.rounds
    print(f"Middlebury Motorcycle {gt.shape[1]}x{gt.shape[0]}, 64 disparities, 2 threads; median of "
          f"{total} runs per method in {args.rounds} interleaved rounds; OpenCV {cv2.__version__}")
    header = f"{'method':<24} {'bad-2.0 %':>9} {'bad-1.0 %':>9} {'MAE px':>7} {'cover %':>8} {'median ms':>9}"
    print(header)
    print("-" * len(header))
    rows = [(name, metrics(disparities[name], gt), statistics.median(times[name])) for name, _ in methods]
    for name, m, ms in rows:
        print(f"{name:<24} {m['bad2']:>9.2f} {m['bad1']:>9.2f} {m['mae']:>7.3f} {m['coverage']:>8.2f} {ms:>9.2f}")
    reference, our = rows[0], rows[-1]
    print(f"{'ratio ours/opencv':<24} {our[1]['bad2'] / reference[1]['bad2']:>9.3f} "
          f"{our[1]['bad1'] / reference[1]['bad1']:>9.3f} {our[1]['mae'] / reference[1]['mae']:>7.3f} "
          f"{our[1]['coverage'] / reference[1]['coverage']:>8.3f} {our[2] / reference[2]:>9.3f}")


if __name__ == "__main__":
    main()
