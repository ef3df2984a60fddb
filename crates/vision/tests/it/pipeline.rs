//! The landmark pipeline on rendered frames with ground-truth depth.

use spatiogram::{rho_channels, Scheme, Spatiogram, RELATIVE_LUMA_MAX};
use synth::{meadow_frame, CameraPreset, Sensor, StereoFrame, Vec3};

use vision::{
    landmark_points, landmark_spatiogram, Camera, CentreDepth, DepthInput, FrameInput,
    GroundFilter, LandmarkPoints, OriginMode, PipelineParams,
};

/// Robot A at half resolution at the meadow, noiseless unless asked.
pub fn render(name: &str, azimuth_deg: f64, sensor: Sensor) -> (StereoFrame, CameraPreset) {
    meadow_frame(name, azimuth_deg, sensor).unwrap()
}

fn input<'a>(frame: &'a StereoFrame, camera: &'a Camera) -> FrameInput<'a> {
    FrameInput {
        left: &frame.left,
        depth: DepthInput::Depth(&frame.depth),
        camera,
        window: frame.window.unwrap(),
        pitch_rad: frame.pitch_rad,
        roll_rad: 0.0,
    }
}

pub fn points(frame: &StereoFrame, params: &PipelineParams) -> LandmarkPoints {
    landmark_points(&input(frame, &frame.rig.camera()), params).unwrap()
}

fn spatiogram(frame: &StereoFrame, params: &PipelineParams) -> Spatiogram {
    landmark_spatiogram(&input(frame, &frame.rig.camera()), params)
        .unwrap()
        .0
}

fn on_landmark(frame: &StereoFrame, pts: &LandmarkPoints) -> f64 {
    let hits = pts
        .pixels
        .iter()
        .filter(|&&(u, v)| frame.landmark_mask[frame.index(u, v)])
        .count();
    hits as f64 / pts.pixels.len() as f64
}

#[test]
fn origin_is_on_the_front_surface_and_only_landmark_points_are_kept() {
    let (frame, preset) = render("beacon_tower", 30.0, Sensor::default());
    let window = frame.window.unwrap();
    let paper = points(&frame, &PipelineParams::paper());

    // The origin is the window centre at the centre patch's depth: on the landmark's
    // camera-facing surface, i.e. at the ground-truth depth of the centre pixel.
    let (uc, vc) = window.centre();
    let (u, v) = (uc.round() as u32, vc.round() as u32);
    assert!(
        frame.landmark_mask[frame.index(u, v)],
        "window centre is on the landmark"
    );
    let true_depth = f64::from(frame.depth[frame.index(u, v)]);
    assert!(
        (paper.centre_depth_m - true_depth).abs() < 0.03,
        "{} vs {true_depth}",
        paper.centre_depth_m
    );
    let origin = frame.camera_pose.transform_point(Vec3::new(
        paper.origin_camera[0],
        paper.origin_camera[1],
        paper.origin_camera[2],
    ));
    let surface = frame.landmark_point(u, v).unwrap();
    assert!(
        (origin - surface).length() < 0.05,
        "origin {origin:?} surface {surface:?}"
    );

    // The paper's depth slab alone keeps the ground at the landmark's foot ...
    let paper_share = on_landmark(&frame, &paper);
    // ... the ground filter (camera height known from the mount) removes it.
    let params = PipelineParams {
        ground: Some(GroundFilter {
            camera_height_m: preset.height,
            clearance_m: 0.03,
        }),
        ..PipelineParams::paper()
    };
    let filtered = points(&frame, &params);
    let share = on_landmark(&frame, &filtered);
    eprintln!(
        "landmark share of kept points: paper {paper_share:.3}, with ground filter {share:.3}; report {:?}",
        filtered.report
    );
    assert!(share > 0.995, "only landmark points are kept: {share}");
    assert!(filtered.report.near_ground > 0 && paper_share < share);
    let r = filtered.report;
    assert_eq!(
        r.window_pixels,
        r.no_depth + r.outside_depth_slab + r.near_ground + r.kept
    );
    assert_eq!(r.window_pixels, (window.w * window.h) as usize);
}

#[test]
fn chromaticity_is_invariant_to_a_global_gain() {
    let bright = Sensor {
        gain: 0.9,
        ..Sensor::default()
    };
    let dim = Sensor {
        gain: 0.6,
        ..Sensor::default()
    };
    let params = PipelineParams::paper();
    let a = spatiogram(&render("kiosk", 0.0, bright).0, &params);
    let b = spatiogram(&render("kiosk", 0.0, dim).0, &params);
    // per-channel ρ̂: raw ρ_c of mixture bins is below 1 even for identical inputs
    let (ab, aa, bb) = (
        rho_channels(&a, &b).unwrap(),
        rho_channels(&a, &a).unwrap(),
        rho_channels(&b, &b).unwrap(),
    );
    let rho: Vec<f64> = (0..3).map(|c| ab[c] / (aa[c] * bb[c]).sqrt()).collect();
    eprintln!(
        "gain 0.9 vs 0.6: ρ_r {:.4} ρ_g {:.4} ρ_Y {:.4}",
        rho[0], rho[1], rho[2]
    );
    // rounding to 8 bits moves a few pixels across chromaticity bin edges
    assert!(rho[0] > 0.95 && rho[1] > 0.95, "{rho:?}");
    assert!(rho[2] < 0.5, "luma is not invariant: {rho:?}");
}

/// Fig. 6 qualitatively: a view from 20° further round, rotated by those 20°, is
/// much more like the first view of the same landmark than like any other landmark.
#[test]
fn another_view_of_the_same_landmark_matches_and_others_do_not() {
    use spatiogram::{similarity, SimilarityParams};
    let names = [
        "beacon_tower",
        "cairn",
        "kiosk",
        "snowman",
        "barrels",
        "totem_red_white",
        "signpost",
    ];
    let view = |name: &str, azimuth_deg: f64| {
        let (frame, preset) = render(name, azimuth_deg, Sensor::default());
        let params = PipelineParams {
            ground: Some(GroundFilter {
                camera_height_m: preset.height,
                clearance_m: 0.03,
            }),
            ..PipelineParams::paper()
        };
        spatiogram(&frame, &params).rotated_yaw(azimuth_deg.to_radians())
    };
    let enrolled: Vec<Spatiogram> = names.iter().map(|n| view(n, 0.0)).collect();
    for (i, name) in names.iter().enumerate().take(3) {
        let query = view(name, 20.0);
        let scores: Vec<f64> = enrolled
            .iter()
            .map(|e| similarity(&query, e, SimilarityParams::default()).unwrap())
            .collect();
        let best_other = scores
            .iter()
            .enumerate()
            .filter(|(j, _)| *j != i)
            .map(|(_, s)| *s)
            .fold(0.0, f64::max);
        eprintln!("{name}: same {:.3}, best other {best_other:.3}", scores[i]);
        assert!(scores[i] > 0.6, "{name}: {scores:?}");
        assert!(scores[i] > 2.0 * best_other, "{name}: {scores:?}");
    }
}

fn ground(preset: &CameraPreset) -> Option<GroundFilter> {
    Some(GroundFilter {
        camera_height_m: preset.height,
        clearance_m: 0.03,
    })
}

/// `bench` seen end-on: the window centre falls between the green block and the
/// ball, on the background 10 m away, so the paper's centre patch anchors the slab
/// there. The window's 5 % depth quantile anchors it on the landmark's front.
#[test]
fn window_quantile_finds_the_front_when_the_window_centre_misses() {
    let (frame, preset) = render("bench", 0.0, Sensor::default());
    let window = frame.window.unwrap();
    let (uc, vc) = window.centre();
    assert!(
        !frame.landmark_mask[frame.index(uc.round() as u32, vc.round() as u32)],
        "the window centre misses the bench"
    );
    let paper = points(&frame, &PipelineParams::paper());
    assert!(paper.centre_depth_m > 5.0, "{}", paper.centre_depth_m);
    assert!(on_landmark(&frame, &paper) < 0.05);

    let params = PipelineParams {
        centre: CentreDepth::WindowQuantile { q: 0.05 },
        ground: ground(&preset),
        ..PipelineParams::paper()
    };
    let robust = points(&frame, &params);
    let mut front: Vec<f32> = (0..frame.depth.len())
        .filter(|&i| frame.landmark_mask[i])
        .map(|i| frame.depth[i])
        .collect();
    front.sort_by(f32::total_cmp);
    let nearest = f64::from(front[0]);
    // The 5 % quantile lands on the plank's front face, a little behind the ball.
    assert!(
        (robust.centre_depth_m - nearest).abs() < 0.25,
        "slab anchored at {} m, the bench's nearest point is at {nearest} m",
        robust.centre_depth_m
    );
    assert!(on_landmark(&frame, &robust) > 0.995);
    assert!(robust.report.kept > 1000);
}

/// Horizontal distance of the origin from the landmark's vertical axis.
fn axis_offset(frame: &StereoFrame, pts: &LandmarkPoints) -> f64 {
    let [x, y, z] = pts.origin_camera;
    let o = frame.camera_pose.transform_point(Vec3::new(x, y, z));
    o.x.hypot(o.z)
}

#[test]
fn axis_and_known_origins_sit_on_the_vertical_axis() {
    let (mut front_total, mut axis_total, mut n) = (0.0, 0.0, 0.0);
    for name in ["beacon_tower", "snowman", "cairn", "totem_red_white"] {
        for azimuth in [0.0, 60.0, 135.0] {
            let (frame, preset) = render(name, azimuth, Sensor::default());
            let with = |origin| PipelineParams {
                origin,
                ground: ground(&preset),
                ..PipelineParams::paper()
            };
            let front = points(&frame, &with(OriginMode::FrontSurface));
            let axis = points(&frame, &with(OriginMode::Axis { depth_ratio: 1.0 }));
            let known_axis = frame.camera_pose.inverse().transform_point(Vec3::ZERO);
            let known = points(
                &frame,
                &with(OriginMode::Known {
                    axis_camera: known_axis.to_array(),
                }),
            );
            let (f, a, k) = (
                axis_offset(&frame, &front),
                axis_offset(&frame, &axis),
                axis_offset(&frame, &known),
            );
            eprintln!("{name} at {azimuth}°: origin off the axis: front {f:.3} m, estimated axis {a:.3} m, known {k:.1e} m");
            front_total += f;
            axis_total += a;
            n += 1.0;
            assert!(k < 1e-9, "{k}");
            // Only the horizontal position moves: same height, same points.
            assert_eq!(known.pixels, front.pixels);
            let shift = |p: &LandmarkPoints, i: usize| {
                [0, 1, 2].map(|c| known.positions[i][c] - p.positions[i][c])
            };
            let (d0, d1) = (shift(&front, 0), shift(&front, front.positions.len() - 1));
            assert!(d0.iter().zip(d1).all(|(a, b)| (a - b).abs() < 1e-9));
            assert!(d0[1].abs() < 1e-9, "the height of O does not change");
        }
    }
    let (front_mean, axis_mean) = (front_total / n, axis_total / n);
    eprintln!("mean offset from the axis: front surface {front_mean:.3} m, estimated axis {axis_mean:.3} m");
    assert!(front_mean > 0.15, "{front_mean}");
    assert!(axis_mean < 0.6 * front_mean, "{axis_mean} vs {front_mean}");
}

#[test]
fn relative_luma_is_invariant_to_a_global_gain() {
    let sensor = |gain| Sensor {
        gain,
        ..Sensor::default()
    };
    let mut params = PipelineParams::paper();
    params.build.scheme = Scheme::rgyn(32).unwrap();
    let a = spatiogram(&render("kiosk", 0.0, sensor(0.9)).0, &params);
    let b = spatiogram(&render("kiosk", 0.0, sensor(0.6)).0, &params);
    assert_eq!(a.scheme().name(), "rgYn32");
    let (ab, aa, bb) = (
        rho_channels(&a, &b).unwrap(),
        rho_channels(&a, &a).unwrap(),
        rho_channels(&b, &b).unwrap(),
    );
    let luma = ab[2] / (aa[2] * bb[2]).sqrt();
    eprintln!("gain 0.9 vs 0.6: ρ_Yn {luma:.4}");
    // (the absolute-luma test above measures ρ_Y < 0.5 for the same pair)
    assert!(luma > 0.9, "{luma}");
    // The relative luma lies in [0, RELATIVE_LUMA_MAX] with the median at 1.
    let pts = points(&render("kiosk", 0.0, sensor(0.9)).0, &params);
    let mut y: Vec<f64> = pts.values.iter().skip(2).step_by(3).copied().collect();
    assert!(y.iter().all(|v| (0.0..=RELATIVE_LUMA_MAX).contains(v)));
    y.sort_by(f64::total_cmp);
    assert!((y[y.len() / 2] - 1.0).abs() < 1e-12);
}

#[test]
fn new_parameters_default_to_the_paper_and_are_validated_by_name() {
    let d = PipelineParams::paper();
    assert_eq!(d.centre, CentreDepth::Patch);
    assert_eq!(d.origin, OriginMode::FrontSurface);
    assert_eq!(d.build.scheme.name(), "rgY32");
    let bad = [
        (
            PipelineParams {
                centre: CentreDepth::WindowQuantile { q: 0.7 },
                ..PipelineParams::paper()
            },
            "params.centre_quantile",
        ),
        (
            PipelineParams {
                origin: OriginMode::Axis { depth_ratio: -1.0 },
                ..PipelineParams::paper()
            },
            "params.origin_depth_ratio",
        ),
        (
            PipelineParams {
                origin: OriginMode::Known {
                    axis_camera: [0.0, f64::INFINITY, 3.0],
                },
                ..PipelineParams::paper()
            },
            "params.origin_axis",
        ),
    ];
    for (params, field) in bad {
        assert_eq!(params.validate().unwrap_err().field(), Some(field));
    }
}
