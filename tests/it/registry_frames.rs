//! Frames through the registry: encoded images and disparity, map poses, auto mode.

use std::io::Cursor;

use landmark_registry::domain::{Pose, YawSource};
use landmark_registry::registry::{
    DepthSource, Frame, IngestFrameRequest, ParamOverrides, Probe, ProvenanceInput, QueryFilter,
    QueryRequest, RegistryError,
};

use crate::registry::open;
use synth::{meadow_frame, Sensor, StereoFrame};

fn png_rgb(frame: &StereoFrame) -> Vec<u8> {
    let img =
        image::RgbImage::from_raw(frame.left.width, frame.left.height, frame.left.data.clone())
            .unwrap();
    let mut out = Vec::new();
    img.write_to(&mut Cursor::new(&mut out), image::ImageFormat::Png)
        .unwrap();
    out
}

/// Disparity as a KITTI 16-bit PNG (d·256, 0 = invalid).
fn png_disparity(frame: &StereoFrame) -> Vec<u8> {
    let values: Vec<u16> = frame
        .disparity
        .iter()
        .map(|&d| {
            if d.is_finite() && d > 0.0 {
                (d * 256.0).round().min(65535.0) as u16
            } else {
                0
            }
        })
        .collect();
    let img: image::ImageBuffer<image::Luma<u16>, Vec<u16>> =
        image::ImageBuffer::from_raw(frame.left.width, frame.left.height, values).unwrap();
    let mut out = Vec::new();
    image::DynamicImage::ImageLuma16(img)
        .write_to(&mut Cursor::new(&mut out), image::ImageFormat::Png)
        .unwrap();
    out
}

/// The landmark stands at map (10, 5); the map→landmark frame is x_L = x, z_L = −y.
fn pose_at(azimuth_deg: f64, distance: f64) -> Pose {
    let a = azimuth_deg.to_radians();
    let (x, y) = (10.0 + distance * a.sin(), 5.0 - distance * a.cos());
    let heading = (5.0 - y).atan2(10.0 - x).to_degrees();
    Pose {
        x,
        y,
        z: 0.0,
        yaw_deg: Some(heading),
        quaternion: None,
    }
}

pub fn frame_request(
    name: &str,
    azimuth_deg: f64,
    mode: &str,
    with_pose: bool,
) -> IngestFrameRequest {
    let (frame, preset) = meadow_frame(name, azimuth_deg, Sensor::default()).unwrap();
    IngestFrameRequest {
        frame: Frame {
            left: png_rgb(&frame),
            depth: DepthSource::Disparity(png_disparity(&frame)),
            camera: Some(frame.rig.camera()),
            sensor_id: None,
            window: frame.window.unwrap(),
            pitch_deg: frame.pitch_rad.to_degrees(),
            roll_deg: 0.0,
            params: ParamOverrides::default(),
        },
        provenance: ProvenanceInput {
            robot_id: "robot-a".into(),
            sensor_id: "robot-a-stereo".into(),
            pose: with_pose.then(|| pose_at(azimuth_deg, preset.distance)),
            captured_at: None,
        },
        mode: Some(mode.into()),
        landmark_id: None,
        label: Some(name.into()),
        view_yaw_deg: None,
        observation_id: None,
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn frames_create_locate_and_auto_fuse() {
    let dir = tempfile::tempdir().unwrap();
    let reg = open(&dir).await;
    let first = reg
        .ingest_frame(frame_request("kiosk", 0.0, "create", true))
        .await
        .unwrap();
    assert!(first.created && first.points > 1000);
    assert_eq!(first.yaw_source, YawSource::Pose);
    let detail = reg.get_landmark(&first.landmark_id).await.unwrap();
    // the window centre is the front surface's, a little off the axis
    assert!(first.view_yaw_deg.abs() < 5.0 || (first.view_yaw_deg - 360.0).abs() < 5.0);
    let [x, y, _] = detail.position.unwrap();
    // located on its camera-facing surface, within the landmark's size of (10, 5)
    assert!(
        (x - 10.0).abs() < 1.0 && (y - 5.0).abs() < 1.0,
        "({x}, {y})"
    );

    // Another view with a pose: auto mode finds the landmark, the pose gives the yaw.
    let second = reg
        .ingest_frame(frame_request("kiosk", 30.0, "auto", true))
        .await
        .unwrap();
    assert_eq!(
        second.landmark_id, first.landmark_id,
        "auto fused into the same landmark"
    );
    assert_eq!(second.yaw_source, YawSource::Pose);
    assert!(
        (second.view_yaw_deg - 30.0).abs() < 10.0,
        "{}",
        second.view_yaw_deg
    );

    // Without a pose the yaw is estimated; a different landmark becomes a new entry.
    let third = reg
        .ingest_frame(frame_request("kiosk", 20.0, "auto", false))
        .await
        .unwrap();
    assert_eq!(third.landmark_id, first.landmark_id);
    assert_eq!(third.yaw_source, YawSource::Estimated);
    assert!(third.similarity.unwrap() > 0.5);
    let other = reg
        .ingest_frame(frame_request("snowman", 0.0, "auto", false))
        .await
        .unwrap();
    assert!(other.created);
    assert_ne!(other.landmark_id, first.landmark_id);

    // A frame as a query probe.
    let probe = frame_request("snowman", 10.0, "auto", false).frame;
    let found = reg
        .query(QueryRequest {
            estimate_yaw: Some(true),
            ..QueryRequest::top(Probe::Frame(Box::new(probe)), 2)
        })
        .await
        .unwrap();
    assert_eq!(found.matches[0].landmark_id, other.landmark_id);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_frames_are_rejected_by_field() {
    let dir = tempfile::tempdir().unwrap();
    let reg = open(&dir).await;
    let good = frame_request("cairn", 0.0, "create", false);

    let mut corrupt = good.clone();
    corrupt.frame.left.truncate(100);
    let err = reg.ingest_frame(corrupt).await.unwrap_err();
    assert_eq!(err.field(), Some("frame.left"), "{err}");

    let mut wrong_size = good.clone();
    wrong_size.frame.camera.as_mut().unwrap().width += 2;
    assert_eq!(
        reg.ingest_frame(wrong_size).await.unwrap_err().field(),
        Some("frame.left")
    );

    let mut no_depth = good.clone();
    let camera = good.frame.camera.unwrap();
    let (w, h) = (camera.width, camera.height);
    no_depth.frame.depth = DepthSource::Disparity(vec![0u8; (w * h * 4) as usize]);
    let err = reg.ingest_frame(no_depth).await.unwrap_err();
    assert!(
        matches!(err, RegistryError::Unprocessable { ref field, .. } if field == "frame.window"),
        "{err:?}"
    );

    let mut bad_fx = good.clone();
    bad_fx.frame.camera.as_mut().unwrap().fx = f64::NAN;
    assert_eq!(
        reg.ingest_frame(bad_fx).await.unwrap_err().field(),
        Some("frame.camera.fx")
    );

    let mut bad_param = good.clone();
    bad_param.frame.params.statistic = Some("mode".into());
    assert_eq!(
        reg.ingest_frame(bad_param).await.unwrap_err().field(),
        Some("frame.params.statistic")
    );

    let mut outside = good.clone();
    outside.frame.window.x = 10_000;
    assert_eq!(
        reg.ingest_frame(outside).await.unwrap_err().field(),
        Some("frame.window")
    );

    let mut fuse_without_id = good.clone();
    fuse_without_id.mode = Some("fuse".into());
    assert_eq!(
        reg.ingest_frame(fuse_without_id).await.unwrap_err().field(),
        Some("landmark_id")
    );

    assert_eq!(reg.counts().await.unwrap().aspects, 0);
    assert!(reg.ingest_frame(good).await.unwrap().created);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_raw_stereo_pair_is_matched_by_the_service() {
    let dir = tempfile::tempdir().unwrap();
    let reg = open(&dir).await;
    let mut req = frame_request("barrels", 0.0, "create", false);
    let (frame, _) = meadow_frame("barrels", 0.0, Sensor::default()).unwrap();
    let img = image::RgbImage::from_raw(
        frame.right.width,
        frame.right.height,
        frame.right.data.clone(),
    )
    .unwrap();
    let mut right = Vec::new();
    img.write_to(&mut Cursor::new(&mut right), image::ImageFormat::Png)
        .unwrap();
    req.frame.depth = DepthSource::Right(right);
    let made = reg.ingest_frame(req).await.unwrap();
    assert!(made.created && made.points > 1000, "{made:?}");
    // the same view with true disparity is recognised as that landmark
    let probe = frame_request("barrels", 0.0, "auto", false).frame;
    let found = reg
        .query(QueryRequest {
            probe: Probe::Frame(Box::new(probe)),
            k: Some(1),
            estimate_yaw: Some(false),
            measure: None,
            filter: QueryFilter::default(),
            origin_search: None,
            min_similarity: None,
            exact: None,
        })
        .await
        .unwrap();
    assert_eq!(found.matches[0].landmark_id, made.landmark_id);
    assert!(found.matches[0].similarity > 0.75);
}

/// Frames share a memory budget (96 B per pixel of the left image): a frame that
/// could never fit is refused naming the image, and frames beyond the room left
/// wait their turn instead of all decoding at once.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn frames_share_a_memory_budget() {
    use landmark_registry::registry::{Registry, RegistryConfig, FRAME_BYTES_PER_PIXEL};
    let good = frame_request("cairn", 0.0, "create", false);
    let camera = good.frame.camera.unwrap();
    let need_mib = (u64::from(camera.width) * u64::from(camera.height) * FRAME_BYTES_PER_PIXEL)
        .div_ceil(1 << 20);
    let open_with = |mib: u64, dir: &tempfile::TempDir| {
        let path = crate::support::test_db(dir.path(), "landmarks.db");
        let config = RegistryConfig {
            frame_memory_mib: mib as u32,
            ..RegistryConfig::default()
        };
        async move { Registry::open_path(&path, config).await.unwrap() }
    };

    let dir = tempfile::tempdir().unwrap();
    let small = open_with(need_mib - 1, &dir).await;
    let err = small.ingest_frame(good.clone()).await.unwrap_err();
    assert!(
        matches!(err, RegistryError::TooLarge { ref field, ref message } if field == "frame.left" && message.contains("frame budget")),
        "{err:?}"
    );
    assert_eq!(small.counts().await.unwrap().aspects, 0);
    small.shutdown().await.unwrap();
    drop(small);

    // Room for one frame at a time: three at once are all processed, in turn.
    let dir = tempfile::tempdir().unwrap();
    let one = std::sync::Arc::new(open_with(need_mib + need_mib / 2, &dir).await);
    let tasks: Vec<_> = ["cairn", "kiosk", "snowman"]
        .into_iter()
        .map(|name| {
            let reg = one.clone();
            tokio::spawn(async move {
                reg.ingest_frame(frame_request(name, 0.0, "create", false))
                    .await
            })
        })
        .collect();
    for t in tasks {
        assert!(t.await.unwrap().unwrap().created);
    }
    assert_eq!(one.counts().await.unwrap().aspects, 3);
}

/// A left image with no colour (a greyscale camera, a converted file) is built,
/// with a warning naming `left`: the method bins colour (issue 32, item 4).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_colourless_left_image_is_warned_of() {
    let dir = tempfile::tempdir().unwrap();
    let reg = open(&dir).await;
    let colour = frame_request("kiosk", 0.0, "create", false).frame;
    let (_, _, warnings) = reg.build_spatiogram(colour.clone()).await.unwrap();
    assert!(warnings.iter().all(|w| w.field != "left"), "{warnings:?}");
    let decoded = image::load_from_memory(&colour.left).unwrap().to_luma8();
    let mut grey = Vec::new();
    image::DynamicImage::ImageLuma8(decoded)
        .to_rgb8()
        .write_to(&mut Cursor::new(&mut grey), image::ImageFormat::Png)
        .unwrap();
    let (_, _, warnings) = reg
        .build_spatiogram(Frame {
            left: grey,
            ..colour
        })
        .await
        .unwrap();
    let left: Vec<_> = warnings.iter().filter(|w| w.field == "left").collect();
    assert_eq!(left.len(), 1, "{warnings:?}");
    assert!(left[0].message.contains("no colour"), "{}", left[0].message);
}
