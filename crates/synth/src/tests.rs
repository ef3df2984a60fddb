//! End-to-end checks of the renderer's geometry, photometry and determinism.

use super::*;

/// Robot A's pixel scale (500 px focal length) on a smaller sensor, to keep tests fast.
fn test_rig() -> StereoRig {
    StereoRig::centred(500.0, 0.12, 320, 240)
}

fn noiseless() -> RenderOptions {
    RenderOptions::default()
}

fn single(name: &str, primitive: Primitive) -> LandmarkSpec {
    LandmarkSpec {
        name: name.to_owned(),
        family: name.to_owned(),
        description: String::new(),
        primitives: vec![primitive],
    }
}

fn textured(colour: Rgb) -> Material {
    Material::new(colour).with_texture(Texture::Noise {
        cell: 0.08,
        contrast: 0.3,
    })
}

fn front_view() -> ViewPose {
    ViewPose::aimed_at(0.0, 3.0, 0.9, 0.5)
}

fn render(scene: &Scene, view: &ViewPose, options: &RenderOptions) -> StereoFrame {
    render_stereo(scene, &test_rig(), view, options).expect("valid render")
}

fn pixels(frame: &StereoFrame) -> impl Iterator<Item = (u32, u32, usize)> + '_ {
    let (w, h) = (frame.rig.width, frame.rig.height);
    (0..h).flat_map(move |v| (0..w).map(move |u| (u, v, frame.index(u, v))))
}

/// Mean column of the landmark mask.
fn mask_centroid_u(frame: &StereoFrame) -> f64 {
    let us: Vec<f64> = pixels(frame)
        .filter(|&(_, _, i)| frame.landmark_mask[i])
        .map(|(u, _, _)| f64::from(u))
        .collect();
    assert!(!us.is_empty(), "landmark not visible");
    us.iter().sum::<f64>() / us.len() as f64
}

/// Bilinear sample of channel `c` at column `u` (fractional) of row `v`.
fn sample_row(image: &RgbImage, u: f64, v: u32, c: usize) -> Option<f64> {
    let u0 = u.floor();
    if u0 < 0.0 || u0 + 1.0 >= f64::from(image.width) {
        return None;
    }
    let t = u - u0;
    let a = image.pixel(u0 as u32, v)?[c];
    let b = image.pixel(u0 as u32 + 1, v)?[c];
    Some(f64::from(a) * (1.0 - t) + f64::from(b) * t)
}

#[test]
fn disparity_is_fx_baseline_over_depth_at_every_pixel() {
    for site in [Site::meadow(), Site::yard()] {
        let scene = Scene::new(&site, &landmark("beacon_tower").unwrap());
        let frame = render(&scene, &front_view(), &noiseless());
        let rig = frame.rig;
        let mut valid = 0;
        for (_, _, i) in pixels(&frame) {
            let (d, z) = (frame.disparity[i], frame.depth[i]);
            assert_eq!(
                d.is_nan(),
                z.is_nan(),
                "disparity and depth validity differ"
            );
            if z.is_finite() {
                valid += 1;
                let expected = rig.fx * rig.baseline / f64::from(z);
                assert!((f64::from(d) - expected).abs() <= 1e-5 * expected);
                assert!(z > 0.0);
            }
        }
        let total = frame.depth.len();
        match site.background {
            // The wall closes the scene: every pixel has depth.
            Background::Wall { .. } => assert_eq!(valid, total),
            // Under the sky, the upper rows are infinitely far.
            Background::Sky { .. } => assert!(valid > total / 4 && valid < total),
        }
    }
}

#[test]
fn ground_pixels_back_project_onto_the_ground_plane() {
    let ball = Primitive::sphere(0.3, Vec3::new(0.0, 0.3, 0.0), textured(palette::RED));
    let scene = Scene::new(&Site::yard(), &single("ball", ball));
    let view = ViewPose::new_deg(30.0, 3.0, 1.1, 20.0);
    let frame = render(&scene, &view, &noiseless());
    let mut ground = 0;
    for (u, v, i) in pixels(&frame) {
        if frame.landmark_mask[i] {
            continue;
        }
        // The yard has nothing but the ground and the landmark at finite depth.
        if let Some(p) = frame.landmark_point(u, v) {
            ground += 1;
            assert!(
                p.y.abs() < 1e-3,
                "ground pixel ({u}, {v}) maps to y = {}",
                p.y
            );
        }
    }
    assert!(ground > 1000, "only {ground} ground pixels");
}

/// How far `p` is from the surface of `primitive` (exact on and near the surface for
/// points off edges; good enough to check hits to 1 mm).
fn distance_to_surface(primitive: &Primitive, p: Vec3) -> f64 {
    let q = primitive
        .pose
        .rotation
        .transpose()
        .mul_vec(p - primitive.pose.position);
    match primitive.shape {
        Shape::Sphere { radius } => (q.length() - radius).abs(),
        Shape::Box { half_extents: h } => {
            let a = q.abs();
            (a.x - h.x).max(a.y - h.y).max(a.z - h.z).abs()
        }
        Shape::Cylinder {
            radius,
            half_height,
        } => (q.x.hypot(q.z) - radius).max(q.y.abs() - half_height).abs(),
    }
}

#[test]
fn landmark_pixels_back_project_onto_the_surface_they_hit() {
    let cases = [
        (
            "ball",
            Primitive::sphere(0.45, Vec3::new(0.2, 0.45, -0.1), textured(palette::BLUE)),
        ),
        (
            "turned_box",
            Primitive::cuboid(
                Vec3::new(0.8, 0.6, 0.4),
                Vec3::new(0.0, 0.3, 0.0),
                textured(palette::ORANGE),
            )
            .with_yaw(0.6),
        ),
        (
            "tilted_drum",
            Primitive::cylinder(0.3, 0.8, Vec3::new(0.0, 0.5, 0.0), textured(palette::GREEN))
                .with_rotation(Mat3::from_yaw_pitch_roll(0.3, 0.4, 0.2)),
        ),
    ];
    for (name, primitive) in cases {
        let scene = Scene::new(&Site::meadow(), &single(name, primitive));
        for azimuth_deg in [0.0, 135.0, 250.0] {
            let frame = render(
                &scene,
                &ViewPose::aimed_at_deg(azimuth_deg, 2.5, 1.0, 0.4),
                &noiseless(),
            );
            let mut hits = 0;
            for (u, v, i) in pixels(&frame) {
                if frame.landmark_mask[i] {
                    hits += 1;
                    let p = frame
                        .landmark_point(u, v)
                        .expect("landmark pixels have depth");
                    let error = distance_to_surface(&primitive, p);
                    assert!(
                        error < 1e-3,
                        "{name} at {azimuth_deg}°: pixel ({u}, {v}) is {error} m off"
                    );
                }
            }
            assert!(hits > 2000, "{name}: only {hits} pixels");
        }
    }
}

#[test]
fn right_image_matches_left_at_the_ground_truth_disparity() {
    let scene = Scene::new(&Site::quarry(), &landmark("cairn").unwrap());
    let frame = render(&scene, &front_view(), &noiseless());
    // Mean absolute difference over landmark pixels when the right image is sampled
    // at u − d + shift (shift 0 is the ground truth).
    let mean_error = |shift: f64| {
        let (mut sum, mut count) = (0.0, 0);
        for (u, v, i) in pixels(&frame) {
            if !frame.landmark_mask[i] {
                continue;
            }
            let u_right = f64::from(u) - f64::from(frame.disparity[i]) + shift;
            for c in 0..3 {
                if let Some(right) = sample_row(&frame.right, u_right, v, c) {
                    sum += (right - f64::from(frame.left.pixel(u, v).unwrap()[c])).abs();
                    count += 1;
                }
            }
        }
        assert!(count > 10_000);
        sum / f64::from(count)
    };
    let at_truth = mean_error(0.0);
    assert!(
        at_truth < 1.5,
        "mean |left − right| = {at_truth} at the true disparity"
    );
    for wrong in [-3.0, 3.0] {
        let off = mean_error(wrong);
        assert!(
            off > 2.0 * at_truth,
            "a {wrong} px error should be visible: {off} vs {at_truth}"
        );
    }
}

#[test]
fn window_is_the_tight_box_of_the_landmark_mask() {
    let scene = Scene::new(&Site::meadow(), &landmark("signpost").unwrap());
    let frame = render(
        &scene,
        &ViewPose::aimed_at_deg(70.0, 3.0, 0.9, 0.9),
        &noiseless(),
    );
    let window = frame.window.expect("landmark visible");
    let masked: Vec<(u32, u32)> = pixels(&frame)
        .filter(|&(_, _, i)| frame.landmark_mask[i])
        .map(|(u, v, _)| (u, v))
        .collect();
    assert!(masked.iter().all(|&(u, v)| window.contains(u, v)));
    // Tight: each edge of the window is touched by a mask pixel.
    let (right, bottom) = (window.x + window.w - 1, window.y + window.h - 1);
    assert!(masked.iter().any(|&(u, _)| u == window.x));
    assert!(masked.iter().any(|&(u, _)| u == right));
    assert!(masked.iter().any(|&(_, v)| v == window.y));
    assert!(masked.iter().any(|&(_, v)| v == bottom));

    // Looking away from the landmark: nothing in the mask, no window.
    let away = ViewPose::new(0.0, 3.0, 0.9, -1.2);
    let frame = render(&scene, &away, &noiseless());
    assert!(frame.window.is_none());
    assert!(!frame.landmark_mask.iter().any(|&m| m));
}

#[test]
fn azimuth_follows_the_landmark_frame_convention() {
    // A ball on the landmark frame's +x axis, and another behind on +z for 90°.
    let ball =
        |x: f64, z: f64| Primitive::sphere(0.2, Vec3::new(x, 0.2, z), textured(palette::YELLOW));
    let cx = test_rig().cx;
    let on_plus_x = Scene::new(&Site::yard(), &single("x", ball(0.8, 0.0)));
    let u0 = mask_centroid_u(&render(
        &on_plus_x,
        &ViewPose::new_deg(0.0, 3.0, 0.5, 5.0),
        &noiseless(),
    ));
    let u180 = mask_centroid_u(&render(
        &on_plus_x,
        &ViewPose::new_deg(180.0, 3.0, 0.5, 5.0),
        &noiseless(),
    ));
    assert!(u0 > cx + 50.0, "at azimuth 0, +x is to the right: u = {u0}");
    assert!(
        u180 < cx - 50.0,
        "at azimuth 180, +x is to the left: u = {u180}"
    );

    // From azimuth 90° the camera is on +x looking toward −x, so +z is on its left.
    let on_plus_z = Scene::new(&Site::yard(), &single("z", ball(0.0, 0.8)));
    let u90 = mask_centroid_u(&render(
        &on_plus_z,
        &ViewPose::new_deg(90.0, 3.0, 0.5, 5.0),
        &noiseless(),
    ));
    assert!(
        u90 < cx - 50.0,
        "at azimuth 90, +z is to the left: u = {u90}"
    );
}

#[test]
fn camera_pose_matches_the_view() {
    let view = ViewPose::new_deg(125.0, 3.5, 1.3, 15.0);
    let scene = Scene::new(&Site::yard(), &landmark("kiosk").unwrap());
    let frame = render(&scene, &view, &noiseless());
    let az = view.azimuth;
    let expected = Vec3::new(3.5 * az.sin(), 1.3, 3.5 * az.cos());
    assert!((frame.camera_pose.translation - expected).length() < 1e-12);
    assert_eq!(frame.pitch_rad, view.pitch);
    // The optical axis is pitched down by 15°.
    let axis = frame.camera_pose.transform_vector(Vec3::Z);
    assert!((axis.y + 15f64.to_radians().sin()).abs() < 1e-12);
}

#[test]
fn gain_and_colour_cast_scale_pixel_values() {
    let scene = Scene::new(&Site::meadow(), &landmark("totem_red_white").unwrap());
    let base = render(&scene, &front_view(), &noiseless());
    let factors = [0.5_f32, 0.8 * 0.5, 0.6 * 0.5];
    let mut options = noiseless();
    options.sensor.gain = 0.5;
    options.sensor.colour_cast = Rgb::new(1.0, 0.8, 0.6);
    let dimmed = render(&scene, &front_view(), &options);
    for (image_base, image_dim) in [(&base.left, &dimmed.left), (&base.right, &dimmed.right)] {
        for (i, (&b, &d)) in image_base.data.iter().zip(&image_dim.data).enumerate() {
            if b == 255 {
                continue; // clipped: the true value is unknown
            }
            // Both values are rounded, so they may differ by up to 0.5 + 0.5·k.
            let predicted = f32::from(b) * factors[i % 3];
            assert!(
                (f32::from(d) - predicted).abs() <= 1.0,
                "byte {i}: {d} vs {predicted}"
            );
        }
    }
}

#[test]
fn sensor_noise_has_the_requested_sigma_and_is_seeded() {
    let scene = Scene::new(&Site::quarry(), &landmark("barrels").unwrap());
    let mut options = noiseless();
    options.sensor.noise_sigma = 4.0;
    options.sensor.seed = 77;
    let clean = render(&scene, &front_view(), &noiseless());
    let noisy = render(&scene, &front_view(), &options);
    let again = render(&scene, &front_view(), &options);
    assert_eq!(noisy, again, "same seed, same images");
    options.sensor.seed = 78;
    let other = render(&scene, &front_view(), &options);
    assert_ne!(noisy.left, other.left);
    assert_ne!(noisy.right, other.right);
    assert_eq!(noisy.depth.len(), other.depth.len());

    let diffs: Vec<f64> = clean
        .left
        .data
        .iter()
        .zip(&noisy.left.data)
        .filter(|(&c, _)| (12..=243).contains(&c)) // away from clipping
        .map(|(&c, &n)| f64::from(n) - f64::from(c))
        .collect();
    let mean = diffs.iter().sum::<f64>() / diffs.len() as f64;
    let sigma = (diffs.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / diffs.len() as f64).sqrt();
    // Rounding adds variance 1/12 on top of σ² = 16.
    assert!(
        mean.abs() < 0.1 && (sigma - 4.0).abs() < 0.2,
        "mean {mean}, sigma {sigma}"
    );
    // Left and right noise are independent streams.
    let left_noise = &diffs[..1000];
    let right_noise: Vec<f64> = clean
        .right
        .data
        .iter()
        .zip(&noisy.right.data)
        .take(1000)
        .map(|(&c, &n)| f64::from(n) - f64::from(c))
        .collect();
    assert_ne!(left_noise, &right_noise[..]);
}

#[test]
fn thread_count_does_not_change_the_result() {
    let scene = Scene::new(&Site::meadow(), &landmark("snowman").unwrap());
    let options = RenderOptions {
        supersample: true,
        shadows: true,
        sensor: Sensor {
            noise_sigma: 3.0,
            seed: 5,
            ..Sensor::default()
        },
    };
    let with_threads = |n| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .unwrap()
            .install(|| render(&scene, &front_view(), &options))
    };
    assert_eq!(with_threads(1), with_threads(2));
}

#[test]
fn supersampling_changes_colour_but_not_ground_truth() {
    let scene = Scene::new(&Site::quarry(), &landmark("kiosk").unwrap());
    let plain = render(&scene, &front_view(), &noiseless());
    let smooth = render(
        &scene,
        &front_view(),
        &RenderOptions {
            supersample: true,
            ..noiseless()
        },
    );
    let same_bits = |a: &[f32], b: &[f32]| a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits());
    assert!(same_bits(&plain.depth, &smooth.depth));
    assert!(same_bits(&plain.disparity, &smooth.disparity));
    assert_eq!(plain.landmark_mask, smooth.landmark_mask);
    assert_ne!(plain.left, smooth.left);
}

#[test]
fn shadows_darken_the_ground_behind_the_landmark() {
    let scene = Scene::new(&Site::yard(), &landmark("kiosk").unwrap());
    let lit = RenderOptions {
        shadows: false,
        ..noiseless()
    };
    // The yard's light comes from +x, +z: the shadow falls toward −x, −z.
    let view = ViewPose::aimed_at_deg(200.0, 3.0, 1.5, 0.3);
    let without = render(&scene, &view, &lit);
    let with = render(&scene, &view, &noiseless());
    let darker = without
        .left
        .data
        .iter()
        .zip(&with.left.data)
        .filter(|(a, b)| b < a)
        .count();
    let brighter = without
        .left
        .data
        .iter()
        .zip(&with.left.data)
        .filter(|(a, b)| b > a)
        .count();
    assert_eq!(brighter, 0, "a shadow can only remove light");
    assert!(darker > 3000, "shadow too small: {darker} bytes darker");
}

#[test]
fn same_landmark_at_two_sites_has_the_same_geometry_and_colours() {
    let spec = landmark("twin_pillars").unwrap();
    let at_meadow = render(
        &Scene::new(&Site::meadow(), &spec),
        &front_view(),
        &noiseless(),
    );
    let at_quarry = render(
        &Scene::new(&Site::quarry(), &spec),
        &front_view(),
        &noiseless(),
    );
    // Clutter never stands between camera and landmark, so the mask is identical...
    assert_eq!(at_meadow.landmark_mask, at_quarry.landmark_mask);
    // ...while the surroundings differ.
    let background_differs = pixels(&at_meadow)
        .filter(|&(_, _, i)| !at_meadow.landmark_mask[i])
        .filter(|&(u, v, _)| at_meadow.left.pixel(u, v) != at_quarry.left.pixel(u, v))
        .count();
    assert!(background_differs > 10_000);
}

#[test]
fn every_catalog_landmark_is_framed_by_both_fleet_cameras() {
    let site = Site::meadow();
    let options = RenderOptions {
        shadows: false,
        ..noiseless()
    };
    for spec in catalog() {
        let scene = Scene::new(&site, &spec);
        for preset in [CameraPreset::robot_a(), CameraPreset::robot_b()] {
            let rig = preset.rig.scaled(0.25);
            for azimuth_deg in [0.0_f64, 90.0, 180.0, 270.0] {
                let view = preset.view_of(azimuth_deg.to_radians(), &spec);
                let frame = render_stereo(&scene, &rig, &view, &options).unwrap();
                let w = frame
                    .window
                    .unwrap_or_else(|| panic!("{} invisible", spec.name));
                let inside = w.x > 0 && w.y > 0 && w.x + w.w < rig.width && w.y + w.h < rig.height;
                assert!(
                    inside,
                    "{} at {azimuth_deg}° by {}: window {w:?} touches the border",
                    spec.name, preset.name
                );
                assert!(w.h >= rig.height / 6, "{} too small: {w:?}", spec.name);
            }
        }
    }
}

#[test]
fn invalid_inputs_are_rejected_with_the_field_named() {
    let good_scene = Scene::new(&Site::meadow(), &landmark("bench").unwrap());
    let field_of = |result: Result<StereoFrame, SynthError>| match result {
        Err(SynthError::InvalidParameter { field, .. })
        | Err(SynthError::NotARotation { field }) => field,
        Err(other) => panic!("unexpected error {other}"),
        Ok(_) => panic!("accepted bad input"),
    };
    let rig = test_rig();
    let view = front_view();
    let options = noiseless();

    let bad_rig = StereoRig {
        fx: f64::NAN,
        ..rig
    };
    assert_eq!(
        field_of(render_stereo(&good_scene, &bad_rig, &view, &options)),
        "rig.fx"
    );
    let empty = StereoRig { width: 0, ..rig };
    assert_eq!(
        field_of(render_stereo(&good_scene, &empty, &view, &options)),
        "rig.width"
    );

    let mut scene = good_scene.clone();
    scene.landmark.primitives[3].shape = Shape::Sphere { radius: -1.0 };
    assert_eq!(
        field_of(render_stereo(&scene, &rig, &view, &options)),
        "scene.landmark.primitives[3].shape.radius"
    );
    let mut scene = good_scene.clone();
    scene.clutter[1].primitives[0].pose.rotation.rows[0][0] = 3.0;
    assert_eq!(
        field_of(render_stereo(&scene, &rig, &view, &options)),
        "scene.clutter[1].primitives[0].pose.rotation"
    );
    let mut scene = good_scene.clone();
    scene.light.direction = Vec3::ZERO;
    assert_eq!(
        field_of(render_stereo(&scene, &rig, &view, &options)),
        "scene.light.direction.length"
    );

    let far = ViewPose {
        distance: 20.0,
        ..view
    };
    assert_eq!(
        field_of(render_stereo(&good_scene, &rig, &far, &options)),
        "view.distance"
    );
    let mut noisy = options;
    noisy.sensor.noise_sigma = f32::INFINITY;
    assert_eq!(
        field_of(render_stereo(&good_scene, &rig, &view, &noisy)),
        "options.sensor.noise_sigma"
    );
}
