//! The stereo matcher on rendered pairs with exact ground truth.

use spatiogram::{similarity, SimilarityParams};
use synth::{Sensor, StereoFrame};
use vision::{
    landmark_spatiogram, match_pair, rgb_to_gray, DepthInput, FrameInput, GrayImage,
    PipelineParams, SgmParams,
};

use crate::pipeline::render;

fn disparity(frame: &StereoFrame, params: &SgmParams) -> Vec<f32> {
    let (w, h) = (frame.left.width as usize, frame.left.height as usize);
    let l = rgb_to_gray(&frame.left.data, w, h).unwrap();
    let r = rgb_to_gray(&frame.right.data, w, h).unwrap();
    match_pair(
        &GrayImage::new(w, h, &l).unwrap(),
        &GrayImage::new(w, h, &r).unwrap(),
        params,
    )
    .unwrap()
    .data
}

/// (bad-2 %, coverage %) over pixels with finite ground truth (sky has none).
fn score(estimate: &[f32], truth: &[f32]) -> (f64, f64) {
    let (mut with_truth, mut valid, mut bad) = (0usize, 0usize, 0usize);
    for (&e, &t) in estimate.iter().zip(truth) {
        if !t.is_finite() {
            continue;
        }
        with_truth += 1;
        if e.is_finite() {
            valid += 1;
            bad += usize::from((e - t).abs() > 2.0);
        }
    }
    (
        100.0 * bad as f64 / valid as f64,
        100.0 * valid as f64 / with_truth as f64,
    )
}

#[test]
fn matcher_recovers_rendered_ground_truth() {
    let params = SgmParams {
        num_disparities: 32,
        ..SgmParams::default()
    };
    let mut rates = Vec::new();
    for (name, az) in [("beacon_tower", 30.0), ("kiosk", 200.0), ("barrels", 90.0)] {
        let noisy = Sensor {
            noise_sigma: 2.0,
            seed: 7,
            ..Sensor::default()
        };
        let (frame, _) = render(name, az, noisy);
        let (bad2, coverage) = score(&disparity(&frame, &params), &frame.disparity);
        eprintln!("{name} @ {az}°: bad-2 {bad2:.2} %, coverage {coverage:.1} %");
        rates.push((bad2, coverage));
    }
    for (bad2, coverage) in rates {
        // Measured 1.0–1.5 % (BENCHMARKS.md); rendering and matching are
        // deterministic, so the bound only leaves room for the frames' spread.
        assert!(bad2 < 2.0, "bad-2 {bad2}");
        assert!(coverage > 90.0, "coverage {coverage}");
    }
}

/// A raw pair through the pipeline gives a spatiogram close to the one from the
/// true depth, and far from those of other landmarks seen from the same side.
#[test]
fn a_raw_pair_gives_the_spatiogram_of_its_true_depth() {
    let build = |name: &str, use_stereo: bool| {
        let (frame, _) = render(name, 45.0, Sensor::default());
        let camera = frame.rig.camera();
        let estimated = disparity(
            &frame,
            &SgmParams {
                num_disparities: 32,
                ..SgmParams::default()
            },
        );
        let input = FrameInput {
            left: &frame.left,
            depth: if use_stereo {
                DepthInput::Disparity(&estimated)
            } else {
                DepthInput::Depth(&frame.depth)
            },
            camera: &camera,
            window: frame.window.unwrap(),
            pitch_rad: frame.pitch_rad,
            roll_rad: 0.0,
        };
        landmark_spatiogram(&input, &PipelineParams::paper())
            .unwrap()
            .0
    };
    let from_stereo = build("cairn", true);
    let s = similarity(
        &from_stereo,
        &build("cairn", false),
        SimilarityParams::default(),
    )
    .unwrap();
    let others: Vec<f64> = ["cairn_restacked", "beacon_tower", "snowman"]
        .iter()
        .map(|n| similarity(&from_stereo, &build(n, false), SimilarityParams::default()).unwrap())
        .collect();
    eprintln!("stereo vs true depth: ρ̂ = {s:.3}; vs other landmarks {others:.3?}");
    assert!(s > 0.75, "{s}");
    assert!(others.iter().all(|&o| s > 2.0 * o), "{others:?}");
}

/// The matcher's memory bound follows the range searched and the pixels a match
/// of the window can reach: a fixed range is its count times the crop, a depth
/// range narrows the automatic one, and a window outside the image bounds nothing.
#[test]
fn the_matcher_volume_bound_follows_range_and_window() {
    use vision::{matcher_volume_bound, Camera, RangePolicy, Window};
    let camera = Camera {
        fx: 800.0,
        fy: 800.0,
        cx: 320.0,
        cy: 240.0,
        baseline_m: 0.1,
        doffs: 0.0,
        width: 640,
        height: 480,
    };
    let sgm = SgmParams::default();
    let window = Window {
        x: 200,
        y: 100,
        w: 100,
        h: 200,
    };
    let fixed = matcher_volume_bound(&camera, window, RangePolicy::Fixed, &sgm);
    let count = u64::from(sgm.num_disparities);
    assert!(
        fixed >= count * 100 * 200,
        "at least the window times the range: {fixed}"
    );
    assert!(
        fixed <= count * 640 * 480,
        "at most the image times the range: {fixed}"
    );
    assert_eq!(fixed % count, 0, "whole rows of disparities");
    // 2–3 m is 27–40 px here: far fewer than the automatic range's every depth
    // from 0.25 m (up to 320 px)
    let near = RangePolicy::Depth {
        near_m: 2.0,
        far_m: 3.0,
    };
    let narrow = matcher_volume_bound(&camera, window, near, &sgm);
    let auto = matcher_volume_bound(&camera, window, RangePolicy::Auto, &sgm);
    assert!(narrow > 0 && narrow * 4 < auto, "{narrow} vs {auto}");
    // a wider window costs more at the same range
    let wide = Window {
        x: 100,
        y: 50,
        w: 400,
        h: 400,
    };
    assert!(matcher_volume_bound(&camera, wide, near, &sgm) > narrow);
    let outside = Window {
        x: 600,
        y: 0,
        w: 100,
        h: 10,
    };
    assert_eq!(
        matcher_volume_bound(&camera, outside, RangePolicy::Auto, &sgm),
        0
    );
}
