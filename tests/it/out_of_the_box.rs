//! Recognition out of the box (SPEC §3): the defaults are the recognising recipe,
//! raw pairs get the disparity range their frame needs, a range that misses the
//! landmark is reported, the paper's recipe is one key away, and a registered
//! sensor stands in for the camera a frame leaves out.

use landmark_registry::registry::{
    DepthSource, Frame, IngestFrameRequest, ParamOverrides, Probe, ProvenanceInput, QueryRequest,
    QueryResult, RegisterSensorRequest, Registry, RegistryConfig,
};
use landmark_registry::spatiogram::Measure;
use landmark_registry::vision::{
    landmark_spatiogram, DepthInput, FrameInput, PipelineParams, RangePolicy, Recipe,
};
use synth::encode::{png_disparity, png_rgb};
use synth::{
    landmark, meadow_frame, render_stereo, CameraMix, CameraPreset, RenderOptions, Scene, Sensor,
    Site, StereoFrame, StereoRig,
};

/// A rig whose fx·b puts a landmark a metre away far beyond 64 disparities.
fn close_camera(name: &str) -> CameraPreset {
    let mix = CameraMix {
        preset: CameraPreset {
            name: "close",
            rig: StereoRig::centred(500.0, 0.20, 640, 480),
            sensor: Sensor::default(),
            distance: 0.0,
            height: 0.0,
        },
        distances_m: (1.0, 1.0),
    };
    mix.placed(&landmark(name).unwrap(), 0.0, 0.6)
}

fn render(name: &str, preset: &CameraPreset, azimuth_deg: f64) -> StereoFrame {
    let spec = landmark(name).unwrap();
    let scene = Scene::new(&Site::meadow(), &spec);
    let view = preset.view_of(azimuth_deg.to_radians(), &spec);
    render_stereo(&scene, &preset.rig, &view, &RenderOptions::default()).unwrap()
}

fn raw_pair(frame: &StereoFrame) -> Frame {
    Frame {
        left: png_rgb(&frame.left),
        depth: DepthSource::Right(png_rgb(&frame.right)),
        camera: Some(frame.rig.camera()),
        sensor_id: None,
        window: frame.window.unwrap(),
        pitch_deg: frame.pitch_rad.to_degrees(),
        roll_deg: 0.0,
        params: ParamOverrides::default(),
    }
}

fn with_disparity(frame: &StereoFrame) -> Frame {
    Frame {
        depth: DepthSource::Disparity(png_disparity(
            &frame.disparity,
            frame.left.width,
            frame.left.height,
        )),
        ..raw_pair(frame)
    }
}

fn ingest(frame: Frame, mode: &str, landmark_id: Option<String>, yaw: f64) -> IngestFrameRequest {
    IngestFrameRequest {
        frame,
        provenance: ProvenanceInput {
            robot_id: "rover".into(),
            sensor_id: "rover-stereo".into(),
            pose: None,
            captured_at: None,
        },
        mode: Some(mode.into()),
        landmark_id,
        label: Some("close".into()),
        view_yaw_deg: Some(yaw),
        observation_id: None,
    }
}

async fn open_with(dir: &tempfile::TempDir, config: RegistryConfig) -> Registry {
    Registry::open_path(&crate::support::test_db(dir.path(), "registry.db"), config)
        .await
        .unwrap()
}

/// The median ground-truth disparity on the landmark: the test's premise.
fn median_disparity(frame: &StereoFrame) -> f32 {
    let mut d: Vec<f32> = frame
        .disparity
        .iter()
        .zip(&frame.landmark_mask)
        .filter(|(d, &m)| m && d.is_finite())
        .map(|(d, _)| *d)
        .collect();
    d.sort_by(f32::total_cmp);
    d[d.len() / 2]
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_landmark_nearer_than_64_disparities_is_recognised_with_the_defaults() {
    let camera = close_camera("barrels");
    let views: Vec<StereoFrame> = [0.0, 90.0, 180.0, 270.0, 45.0]
        .iter()
        .map(|&a| render("barrels", &camera, a))
        .collect();
    assert!(
        median_disparity(&views[0]) > 64.0,
        "the test needs a landmark beyond a fixed 64-pixel range ({} px)",
        median_disparity(&views[0])
    );
    let dir = tempfile::tempdir().unwrap();
    let reg = open_with(&dir, RegistryConfig::default()).await;
    // Other landmarks to tell it from, enrolled as a robot would (disparity maps).
    for other in ["kiosk", "signpost", "bench"] {
        let (frame, _) = meadow_frame(other, 0.0, Sensor::default()).unwrap();
        reg.ingest_frame(ingest(with_disparity(&frame), "create", None, 0.0))
            .await
            .unwrap();
    }
    let first = reg
        .ingest_frame(ingest(raw_pair(&views[0]), "create", None, 0.0))
        .await
        .unwrap();
    assert!(first.warnings.is_empty(), "{:?}", first.warnings);
    for (view, yaw) in views[1..4].iter().zip([90.0, 180.0, 270.0]) {
        let fused = reg
            .ingest_frame(ingest(
                raw_pair(view),
                "fuse",
                Some(first.landmark_id.clone()),
                yaw,
            ))
            .await
            .unwrap();
        assert!(fused.warnings.is_empty(), "{:?}", fused.warnings);
    }
    let found = reg
        .query(QueryRequest::top(
            Probe::Frame(Box::new(raw_pair(&views[4]))),
            3,
        ))
        .await
        .unwrap();
    assert!(found.warnings.is_empty(), "{:?}", found.warnings);
    assert_eq!(found.matches[0].landmark_id, first.landmark_id, "{found:?}");

    // The SPEC's old fixed range searches 0..63 only: the same frame is reported.
    let fixed = RegistryConfig {
        stereo_range: RangePolicy::Fixed,
        ..RegistryConfig::default()
    };
    let dir = tempfile::tempdir().unwrap();
    let reg = open_with(&dir, fixed).await;
    // The frame still gives depth (a wrong one) and is stored, with the warning.
    let warned = reg
        .ingest_frame(ingest(raw_pair(&views[0]), "create", None, 0.0))
        .await
        .unwrap();
    assert_eq!(warned.warnings.len(), 1, "{:?}", warned.warnings);
    assert_eq!(warned.warnings[0].field, "stereo.disparity_range");
    assert!(
        warned.warnings[0]
            .message
            .contains("disparity 67 px), outside the searched 1.59–inf m (disparities 0..63)"),
        "{:?}",
        warned.warnings
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_depth_range_that_misses_the_landmark_is_reported() {
    let camera = close_camera("barrels");
    let view = render("barrels", &camera, 0.0);
    let dir = tempfile::tempdir().unwrap();
    let reg = open_with(&dir, RegistryConfig::default()).await;
    // The robot says landmarks are 3–10 m away; this one is a metre away.
    let mut frame = raw_pair(&view);
    frame.params.depth_range_m = Some([3.0, 10.0]);
    // The frame is built (with the wrong depth) and the miss reported.
    let (_, _, warnings) = reg.build_spatiogram(frame).await.unwrap();
    assert_eq!(warnings.len(), 1, "{warnings:?}");
    assert_eq!(warnings[0].field, "stereo.disparity_range");
    assert!(
        warnings[0]
            .message
            .contains("disparity 67 px), outside the searched 2.86–11.11 m (disparities 9..35)"),
        "{warnings:?}"
    );
    let mut bad = raw_pair(&view);
    bad.params.depth_range_m = Some([2.0, 1.0]);
    let err = reg.build_spatiogram(bad).await.unwrap_err();
    assert_eq!(err.field(), Some("frame.params.depth_range_m"), "{err}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_paper_recipe_is_exactly_the_papers_pipeline() {
    let (frame, _) = meadow_frame("kiosk", 30.0, Sensor::default()).unwrap();
    let camera = frame.rig.camera();
    let input = FrameInput {
        left: &frame.left,
        depth: DepthInput::Disparity(&frame.disparity),
        camera: &camera,
        window: frame.window.unwrap(),
        pitch_rad: frame.pitch_rad,
        roll_rad: 0.0,
    };
    // The disparity PNG stores d·256: compare against what the service decodes.
    let decoded: Vec<f32> = frame
        .disparity
        .iter()
        .map(|&d| {
            if d.is_finite() && d > 0.0 {
                (d * 256.0).round().min(65535.0) / 256.0
            } else {
                f32::NAN
            }
        })
        .collect();
    let input = FrameInput {
        depth: DepthInput::Disparity(&decoded),
        ..input
    };
    let (paper, _) = landmark_spatiogram(&input, &PipelineParams::paper()).unwrap();
    let (recognition, _) = landmark_spatiogram(&input, &PipelineParams::default()).unwrap();
    assert_eq!(paper.scheme().name(), "rgY32");
    assert_eq!(recognition.scheme().name(), "rgYn8");

    let dir = tempfile::tempdir().unwrap();
    let reg = open_with(&dir, RegistryConfig::default()).await;
    let (default_built, _, _) = reg.build_spatiogram(with_disparity(&frame)).await.unwrap();
    assert_eq!(default_built, recognition, "the service's default recipe");
    let mut per_frame = with_disparity(&frame);
    per_frame.params.recipe = Some("paper".into());
    let (built, _, _) = reg.build_spatiogram(per_frame).await.unwrap();
    assert_eq!(built, paper, "params.recipe = paper on a default server");

    // Ranking: colour-weighted ρ̂ by default, the paper's ρ̂ for a paper frame, and
    // a measure the request names wins over both.
    reg.ingest_frame(ingest(with_disparity(&frame), "create", None, 0.0))
        .await
        .unwrap();
    let query = |recipe: Option<&str>, measure: Option<&str>| {
        let mut probe = with_disparity(&frame);
        probe.params.recipe = recipe.map(str::to_owned);
        let mut request = QueryRequest::top(Probe::Frame(Box::new(probe)), 1);
        request.measure = measure.map(str::to_owned);
        reg.query(request)
    };
    // (a paper frame is rgY32: it reports its measure and matches no rgYn8 entry)
    let measured =
        |found: QueryResult| (found.measure, found.matches.first().map(|m| m.similarity));
    let (measure, weighted) = measured(query(None, None).await.unwrap());
    assert_eq!(measure, Measure::ColourWeighted);
    let (measure, _) = measured(query(Some("paper"), None).await.unwrap());
    assert_eq!(measure, Measure::Normalized);
    let (measure, normalized) = measured(query(None, Some("normalized")).await.unwrap());
    assert_eq!(measure, Measure::Normalized);
    let (weighted, normalized) = (weighted.unwrap(), normalized.unwrap());
    assert!(weighted <= normalized, "{weighted} > {normalized}");
    let (measure, _) = measured(query(Some("paper"), Some("raw")).await.unwrap());
    assert_eq!(measure, Measure::Raw);
    let err = query(None, Some("cosine")).await.unwrap_err();
    assert_eq!(err.field(), Some("measure"), "{err}");

    let dir = tempfile::tempdir().unwrap();
    let paper_server = open_with(&dir, RegistryConfig::for_recipe(Recipe::Paper)).await;
    let (built, _, _) = paper_server
        .build_spatiogram(with_disparity(&frame))
        .await
        .unwrap();
    assert_eq!(built, paper, "a server configured with recipe = paper");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_frame_naming_a_registered_sensor_equals_the_frame_with_its_camera_inline() {
    let (frame, preset) = meadow_frame("bench", 60.0, Sensor::default()).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let reg = open_with(&dir, RegistryConfig::default()).await;
    let registered = reg
        .register_sensor(RegisterSensorRequest {
            sensor_id: "rover-stereo".into(),
            robot_id: "rover".into(),
            camera: frame.rig.camera(),
            mount_height_m: Some(preset.height),
            depth_range_m: None,
        })
        .await
        .unwrap();
    assert!(registered.registered_at_ms.is_some());
    assert_eq!(reg.get_sensor("rover-stereo").await.unwrap(), registered);

    // Inline: the camera and its height in the frame.
    let mut inline = raw_pair(&frame);
    inline.params.camera_height_m = Some(preset.height);
    // Named: neither; the sensor has both.
    let mut named = raw_pair(&frame);
    named.camera = None;
    named.sensor_id = Some("rover-stereo".into());
    let (a, report_a, _) = reg.build_spatiogram(inline).await.unwrap();
    let (b, report_b, _) = reg.build_spatiogram(named.clone()).await.unwrap();
    assert_eq!(a, b);
    assert_eq!(report_a, report_b);
    assert!(
        report_a.near_ground > 0,
        "the mount height turns the ground filter on"
    );
    // Ingest finds the sensor through the provenance too.
    let mut by_provenance = named;
    by_provenance.sensor_id = None;
    let result = reg
        .ingest_frame(ingest(by_provenance, "create", None, 0.0))
        .await
        .unwrap();
    assert_eq!(result.points, a.points());

    // Without a camera and without a registered sensor: refused, naming the field.
    let mut orphan = raw_pair(&frame);
    orphan.camera = None;
    orphan.sensor_id = Some("nobody-stereo".into());
    let err = reg.build_spatiogram(orphan).await.unwrap_err();
    assert_eq!(err.field(), Some("frame.camera"), "{err}");
    // A sensor another robot registered cannot be taken over.
    let err = reg
        .register_sensor(RegisterSensorRequest {
            sensor_id: "rover-stereo".into(),
            robot_id: "intruder".into(),
            camera: frame.rig.camera(),
            mount_height_m: None,
            depth_range_m: None,
        })
        .await
        .unwrap_err();
    assert_eq!(err.field(), Some("robot_id"), "{err}");
    let bad = reg
        .register_sensor(RegisterSensorRequest {
            sensor_id: "other".into(),
            robot_id: "rover".into(),
            camera: frame.rig.camera(),
            mount_height_m: Some(-1.0),
            depth_range_m: None,
        })
        .await
        .unwrap_err();
    assert_eq!(bad.field(), Some("mount_height_m"), "{bad}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn sensors_are_registered_and_read_on_both_transports() {
    use landmark_registry::wire::pb;
    use serde_json::json;
    let app = crate::support::spawn_secured_app().await;
    let keys = app.keys().clone();
    let camera = json!({"fx": 500.0, "fy": 500.0, "cx": 319.5, "cy": 239.5, "baseline_m": 0.12,
                        "width": 640, "height": 480});
    let body = json!({"camera": camera, "mount_height_m": 0.8, "depth_range_m": [0.5, 8.0]});
    // A robot key registers its own sensor (robot_id filled in from the key)...
    let (status, made) = app
        .rest(
            "PUT",
            "/v1/sensors/robot_a-stereo",
            Some(&keys.robot),
            Some(body.clone()),
        )
        .await;
    assert_eq!(status, 200, "{made}");
    assert_eq!(made["robot_id"], "robot_a");
    assert_eq!(made["mount_height_m"], 0.8);
    // ...but not as another robot, and a viewer not at all.
    let mut other = body.clone();
    other["robot_id"] = json!("robot_b");
    let (status, _) = app
        .rest(
            "PUT",
            "/v1/sensors/b-stereo",
            Some(&keys.robot),
            Some(other),
        )
        .await;
    assert_eq!(status, 403);
    let (status, _) = app
        .rest(
            "PUT",
            "/v1/sensors/v-stereo",
            Some(&keys.viewer),
            Some(body.clone()),
        )
        .await;
    assert_eq!(status, 403);
    let mut bad = body;
    bad["depth_range_m"] = json!([5.0, 1.0]);
    let (status, err) = app
        .rest(
            "PUT",
            "/v1/sensors/robot_a-stereo",
            Some(&keys.robot),
            Some(bad),
        )
        .await;
    assert_eq!(status, 400);
    assert_eq!(err["error"]["details"]["field"], "depth_range_m");

    // gRPC reads what REST wrote, field for field.
    let (mut registry, _) = app.grpc_as(Some(&keys.viewer)).await;
    let sensor = registry
        .get_sensor(pb::GetSensorRequest {
            sensor_id: "robot_a-stereo".into(),
        })
        .await
        .unwrap()
        .into_inner();
    assert_eq!(sensor.robot_id, "robot_a");
    assert_eq!(sensor.camera.unwrap().fx, 500.0);
    assert_eq!(sensor.depth_range_m, vec![0.5, 8.0]);
    assert_eq!(sensor.mount_height_m, Some(0.8));
    let listed = registry
        .list_sensors(pb::ListSensorsRequest::default())
        .await
        .unwrap()
        .into_inner();
    assert_eq!(listed.sensors.len(), 1);
    let (status, listed) = app
        .rest("GET", "/v1/sensors", Some(&keys.viewer), None)
        .await;
    assert_eq!(status, 200);
    assert_eq!(listed["sensors"][0]["sensor_id"], "robot_a-stereo");
    let (status, _) = app
        .rest("GET", "/v1/sensors/nobody", Some(&keys.viewer), None)
        .await;
    assert_eq!(status, 404);
    app.server.shutdown().await.unwrap();
}
