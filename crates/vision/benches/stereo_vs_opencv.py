#!/usr/bin/env python3
"""Compare the crate's SGM matcher with OpenCV StereoSGBM (MODE_SGBM_3WAY) at each disparity
range of --disparities (default 64 and 128), on one of two scenes:

  motorcycle  Middlebury Motorcycle, as shipped in scikit-image's data directory
              (741x500, GT invalid = +inf);
  close       a landmark rendered close to a wide-baseline rig (synth's close_pair example,
              1024x768, disparities about 60-116 on the landmark), scored on the landmark
              only; here our matcher also runs as the service does on a raw pair: the range
              found from the frame for the landmark's window ("per-frame range").

Needs: numpy, opencv-python-headless, scikit-image (`benches/stereo_vs_opencv.sh` installs
them into .venv and runs this). Builds `crates/vision/examples/stereo_bench.rs` (and for the
close scene `crates/synth/examples/close_pair.rs`) with `cargo build --release` (under
`flock /tmp/cargo.lock`) unless --no-build is given.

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


def load_close(binary):
    """Renders the close landmark into a temporary directory: (left, right, GT, meta)."""
    out = tempfile.mkdtemp(prefix="close_pair_")
    meta = json.loads(subprocess.run([binary, out], check=True, capture_output=True,
                                     text=True).stdout)
    gt = np.fromfile(os.path.join(out, "gt.f32"), dtype="<f4").reshape(meta["height"], meta["width"])
    return os.path.join(out, "left.png"), os.path.join(out, "right.png"), gt, meta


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


def opencv_sgbm(left_path, right_path, disparities, **overrides):
    """StereoSGBM 3-way with the parameters of OpenCV's stereo_match sample (blockSize 5).
    Returns a function running one timed batch: runs -> (disparity, list of ms)."""
    cv2.setNumThreads(2)
    left, right = cv2.imread(left_path), cv2.imread(right_path)  # 3-channel, as in the sample
    block = 5
    params = dict(
        minDisparity=0,
        numDisparities=disparities,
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


def example(package, name, build):
    path = os.path.join(target_dir(), "release", "examples", name)
    if build:
        env = dict(os.environ, CARGO_TARGET_DIR=target_dir())
        subprocess.run(
            ["flock", "/tmp/cargo.lock", "cargo", "build", "--release", "-p", package, "--example", name],
            cwd=CRATE,
            env=env,
            check=True,
        )
    return path


def ours(binary, left_path, right_path, shape, range_args, extra_args):
    """`range_args`: `--disparities D`, or `--auto-range ...` for the per-frame range."""
    """Returns a function running one batch of the example binary (which warms up first)."""

    def batch(runs):
        with tempfile.TemporaryDirectory() as tmp:
            out = os.path.join(tmp, "disparity.f32")
            cmd = [binary, left_path, right_path, out, "--runs", str(runs), "--threads", "2",
                   *range_args, *extra_args]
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
    parser.add_argument("--scene", choices=["motorcycle", "close"], default="motorcycle")
    parser.add_argument("--disparities", default="64,128",
                        help="comma-separated disparity ranges (multiples of 16)")
    parser.add_argument("ours_args", nargs="*", help="extra flags for stereo_bench (after --)")
    args = parser.parse_args()
    if args.runs < 20:
        sys.exit("use at least 20 runs")
    ranges = [int(d) for d in args.disparities.split(",")]
    if any(d <= 0 or d % 16 for d in ranges):
        sys.exit("--disparities: each range must be a positive multiple of 16 (OpenCV's rule)")

    binary = example("vision", "stereo_bench", not args.no_build)
    if args.scene == "close":
        left_path, right_path, gt, meta = load_close(example("synth", "close_pair", not args.no_build))
        title = (f"rendered {meta['landmark']} at {meta['distance_m']:.2f} m, {gt.shape[1]}x{gt.shape[0]}, "
                 f"fx {meta['fx']} px, baseline {meta['baseline_m']} m, landmark disparities "
                 f"{meta['disparity']['min']:.0f}-{meta['disparity']['max']:.0f} px (scored on the landmark)")
    else:
        left_path, right_path, gt = load_motorcycle()
        meta = None
        title = f"Middlebury Motorcycle {gt.shape[1]}x{gt.shape[0]}"

    methods = []
    for d in ranges:
        methods.append((f"OpenCV SGBM_3WAY, {d}", opencv_sgbm(left_path, right_path, d)))
        if args.tuned_opencv:
            methods.append((f"OpenCV tuned, {d}",
                            opencv_sgbm(left_path, right_path, d, P1=8 * 25, P2=32 * 25, uniquenessRatio=15)))
        methods.append((f"ours, {d}", ours(binary, left_path, right_path, gt.shape,
                                           ["--disparities", str(d)], args.ours_args)))
    if meta is not None:
        window = ",".join(str(v) for v in meta["window"])
        auto = ["--auto-range", window, "--fx", str(meta["fx"]), "--baseline", str(meta["baseline_m"])]
        methods.append(("ours, per-frame range", ours(binary, left_path, right_path, gt.shape, auto,
                                                      args.ours_args)))

    per_round = -(-args.runs // args.rounds)
    times = {name: [] for name, _ in methods}
    disparities = {}
    for _ in range(args.rounds):
        for name, batch in methods:
            disparities[name], batch_times = batch(per_round)
            times[name].extend(batch_times)

    total = per_round * args.rounds
    print(f"{title}; 2 threads; median of {total} runs per method in {args.rounds} interleaved "
          f"rounds; OpenCV {cv2.__version__}")
    header = f"{'method':<26} {'bad-2.0 %':>9} {'bad-1.0 %':>9} {'MAE px':>7} {'cover %':>8} {'median ms':>9}"
    print(header)
    print("-" * len(header))
    rows = {name: (metrics(disparities[name], gt), statistics.median(times[name])) for name, _ in methods}
    for name, (m, ms) in rows.items():
        print(f"{name:<26} {m['bad2']:>9.2f} {m['bad1']:>9.2f} {m['mae']:>7.3f} {m['coverage']:>8.2f} {ms:>9.2f}")
    # Ratios against OpenCV's standard settings at the same range (bad-2 where OpenCV has any).
    for d in ranges:
        ours_names = [f"ours, {d}"] + (["ours, per-frame range"] if meta is not None and d == max(ranges) else [])
        reference = rows[f"OpenCV SGBM_3WAY, {d}"]
        for name in ours_names:
            m, ms = rows[name]
            bad2 = (f"{m['bad2'] / reference[0]['bad2']:>9.3f}" if reference[0]["bad2"] > 0 else f"{'-':>9}")
            print(f"{'ratio ' + name.removeprefix('ours, ') + ' / OpenCV ' + str(d):<26} {bad2} {'':>9} {'':>7} "
                  f"{m['coverage'] / max(reference[0]['coverage'], 1e-9):>8.3f} {ms / reference[1]:>9.3f}")


if __name__ == "__main__":
    main()
