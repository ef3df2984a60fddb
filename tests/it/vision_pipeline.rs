//! The landmark pipeline on rendered frames with ground-truth depth.

use landmark_registry::spatiogram::{rho_channels, Spatiogram};
use landmark_registry::synth::{
    landmark, render_stereo, CameraPreset, RenderOptions, Scene, Sensor, Site, StereoFrame, Vec3,
};
use landmark_registry::vision::{
    landmark_points, landmark_spatiogram, Camera, DepthInput, FrameInput, GroundFilter,
    LandmarkPoints, PipelineParams,
};

/// Robot A at half resolution (fast in debug builds), noiseless unless asked.
pub fn render(name: &str, azimuth_deg: f64, sensor: Sensor) -> (StereoFrame, CameraPreset) {
    let mut preset = CameraPreset::robot_a();
    preset.rig = preset.rig.scaled(0.5);
    let spec = landmark(name).unwrap();
    let scene = Scene::new(&Site::meadow(), &spec);
    let view = preset.view_of(azimuth_deg.to_radians(), &spec);
    let options = RenderOptions {
        sensor,
        ..RenderOptions::default()
    };
    (
        render_stereo(&scene, &preset.rig, &view, &options).unwrap(),
        preset,
    )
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
    let paper = points(&frame, &PipelineParams::default());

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
        ..PipelineParams::default()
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
    let params = PipelineParams::default();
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
    use landmark_registry::spatiogram::{similarity, SimilarityParams};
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
            ..PipelineParams::default()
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
