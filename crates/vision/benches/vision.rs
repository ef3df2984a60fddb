//! Criterion benchmarks of frames → spatiograms (results in BENCHMARKS.md).
//!
//! `cargo bench --bench vision`

use std::hint::black_box;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};
use synth::{landmark, render_stereo, CameraPreset, RenderOptions, Scene, Site};
use vision::{
    landmark_spatiogram, rgb_to_gray, DepthInput, FrameInput, GrayImage, PipelineParams,
    SgmMatcher, SgmParams,
};

fn bench_frames(c: &mut Criterion) {
    let preset = CameraPreset::robot_a();
    let spec = landmark("kiosk").unwrap();
    let scene = Scene::new(&Site::meadow(), &spec);
    let view = preset.view_of(30f64.to_radians(), &spec);
    let options = RenderOptions {
        sensor: preset.sensor,
        ..RenderOptions::default()
    };
    let frame = render_stereo(&scene, &preset.rig, &view, &options).unwrap();
    let window = frame.window.unwrap();
    let camera = frame.rig.camera();
    eprintln!(
        "640x480 frame, window {}x{} ({} px)",
        window.w,
        window.h,
        window.w * window.h
    );
    let params = PipelineParams::paper();
    let input = |depth| FrameInput {
        left: &frame.left,
        depth,
        camera: &camera,
        window,
        pitch_rad: frame.pitch_rad,
        roll_rad: 0.0,
    };

    let mut group = c.benchmark_group("frame");
    group
        .sample_size(30)
        .measurement_time(Duration::from_secs(8));
    group.bench_function("640x480_with_disparity_to_m4_spatiogram", |b| {
        b.iter(|| {
            landmark_spatiogram(
                &input(DepthInput::Disparity(black_box(&frame.disparity))),
                &params,
            )
            .unwrap()
        })
    });
    // The two halves of the line above: frame → points, points → spatiogram.
    group.bench_function("640x480_with_disparity_points_only", |b| {
        b.iter(|| {
            vision::landmark_points(
                &input(DepthInput::Disparity(black_box(&frame.disparity))),
                &params,
            )
            .unwrap()
        })
    });
    let points =
        vision::landmark_points(&input(DepthInput::Disparity(&frame.disparity)), &params).unwrap();
    eprintln!("{} points kept", points.positions.len());
    group.bench_function("points_to_m4_spatiogram", |b| {
        b.iter(|| {
            spatiogram::build_spatiogram(
                black_box(&points.positions),
                &points.values,
                &params.build,
            )
            .unwrap()
        })
    });
    let (w, h) = (frame.left.width as usize, frame.left.height as usize);
    let mut matcher = SgmMatcher::new(SgmParams {
        num_disparities: 64,
        ..SgmParams::default()
    })
    .unwrap();
    group.bench_function("640x480_raw_pair_to_m4_spatiogram", |b| {
        b.iter(|| {
            let l = rgb_to_gray(black_box(&frame.left.data), w, h).unwrap();
            let r = rgb_to_gray(black_box(&frame.right.data), w, h).unwrap();
            let disparity = matcher
                .compute(
                    &GrayImage::new(w, h, &l).unwrap(),
                    &GrayImage::new(w, h, &r).unwrap(),
                )
                .unwrap();
            let raw = FrameInput {
                left: &frame.left,
                depth: DepthInput::Disparity(&disparity.data),
                camera: &camera,
                window,
                pitch_rad: frame.pitch_rad,
                roll_rad: 0.0,
            };
            landmark_spatiogram(&raw, &params).unwrap().0
        })
    });
    group.finish();
}

criterion_group!(benches, bench_frames);
criterion_main!(benches);
