//! Fusion over a fleet's life (issue 27): an entry fused one aspect at a time is
//! the entry its rebuild gives, views of unknown yaw are estimated and the
//! ambiguous ones held out, auto mode keeps landmarks apart and says why, and
//! curation (delete, move, merge) on the registry and both transports.

use landmark_registry::domain::{EventKind, Pose, YawSource};
use landmark_registry::registry::{
    AddAspectRequest, CreateLandmarkRequest, IngestFrameRequest, ProvenanceInput, Registry,
    RegistryConfig, RegistryError,
};
use landmark_registry::spatiogram::Spatiogram;
use landmark_registry::wire::pb;
use serde_json::json;

use crate::api::{get_json, post_json, spatiogram_json};
use crate::registry::{open, provenance, view};
use crate::support::spawn_app;
use synth::{meadow_frame, Sensor};

fn create(label: &str, s: Spatiogram, yaw: Option<f64>) -> CreateLandmarkRequest {
    CreateLandmarkRequest {
        label: Some(label.into()),
        spatiogram: s,
        provenance: provenance("r1"),
        view_yaw_deg: yaw,
        observation_id: None,
    }
}

fn add(id: &str, s: Spatiogram, yaw: Option<f64>) -> AddAspectRequest {
    AddAspectRequest {
        landmark_id: id.into(),
        spatiogram: s,
        provenance: provenance("r2"),
        view_yaw_deg: yaw,
        observation_id: None,
    }
}

/// Degrees between two yaws, the short way round.
fn yaw_error(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(360.0);
    d.min(360.0 - d)
}

/// The middle value (NaN for none).
fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
}

/// A landmark of `object` enrolled at 0, 45, …, 315° with known yaws (its
/// joint registration), as the robots that mapped it would send it.
async fn enrolled(reg: &Registry, object: u64) -> String {
    let id = reg
        .create_landmark(create("pile", view(object, 0.0, 1), Some(0.0)))
        .await
        .unwrap()
        .landmark_id;
    for k in 1..8 {
        let yaw = 45.0 * k as f64;
        reg.add_aspect(add(&id, view(object, yaw, 1 + k), Some(yaw)))
            .await
            .unwrap();
    }
    id
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_entry_fused_one_aspect_at_a_time_is_its_rebuild() {
    let dir = tempfile::tempdir().unwrap();
    let reg = open(&dir).await;
    // past the joint registration: the later ones are folded in one by one
    let id = enrolled(&reg, 3).await;
    for k in 0..6 {
        let yaw = 22.5 + 60.0 * k as f64;
        reg.add_aspect(add(&id, view(3, yaw, 20 + k), Some(yaw)))
            .await
            .unwrap();
    }
    let fused = reg.get_landmark(&id).await.unwrap();
    assert_eq!((fused.summary.aspects, fused.entry_aspects), (14, 14));
    let rebuilt = reg.rebuild(&id).await.unwrap();
    assert_eq!(rebuilt.version, fused.version + 1);
    assert_eq!(
        rebuilt.spatiogram, fused.spatiogram,
        "a rebuild replays the fusions"
    );
    // the entry stays within its bound
    let bound = RegistryConfig::default().fusion.max_components_per_bin;
    for channel in rebuilt.spatiogram.channels() {
        for bin in channel.bins() {
            assert!(bin.mixture().components().len() <= bound);
        }
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn views_of_unknown_yaw_are_estimated_and_ambiguous_ones_held_out() {
    let dir = tempfile::tempdir().unwrap();
    let reg = open(&dir).await;
    let threshold = RegistryConfig::default().hold_yaw_below;
    let mut report = Vec::new();
    for name in ["kiosk", "snowman", "beacon_tower"] {
        // enrolled from 0, 45, … with known yaws
        let mut id = None::<String>;
        for k in 0..8 {
            let yaw = 45.0 * k as f64;
            let mut request = frame_request(name, yaw, None, "robot-a");
            request.mode = Some(if id.is_some() { "fuse" } else { "create" }.into());
            request.landmark_id = id.clone();
            request.view_yaw_deg = Some(yaw);
            id = Some(reg.ingest_frame(request).await.unwrap().landmark_id);
        }
        let id = id.unwrap();
        // then the views in between, yaw unknown
        let (mut errors, mut held) = (Vec::new(), 0);
        for k in 0..8 {
            let truth = 22.5 + 45.0 * k as f64;
            let mut request = frame_request(name, truth, None, "robot-b");
            request.mode = Some("fuse".into());
            request.landmark_id = Some(id.clone());
            let r = reg.ingest_frame(request).await.unwrap();
            assert_eq!(r.yaw_source, YawSource::Estimated);
            let confidence = r.yaw_confidence.expect("an estimate says how sure it is");
            assert_eq!(r.in_entry, confidence >= threshold, "{confidence}");
            match r.in_entry {
                true => errors.push(yaw_error(r.view_yaw_deg, truth)),
                false => held += 1,
            }
        }
        let detail = reg.get_landmark(&id).await.unwrap();
        let listed = reg.list_aspects(&id, None, None).await.unwrap().items;
        assert_eq!(detail.summary.aspects, 16);
        assert_eq!(
            detail.entry_aspects as usize,
            listed.iter().filter(|a| a.placement.in_entry).count()
        );
        report.push((name, errors.len(), held, median(errors.clone())));
        eprintln!("{name}: {held} held out, stored yaw errors {errors:.1?}");
    }
    // deterministic (seeded renders): the kiosk's yaws are told apart, the two
    // near-symmetric landmarks' are not and stay out of their entries
    assert_eq!(
        report.iter().map(|r| (r.0, r.1, r.2)).collect::<Vec<_>>(),
        [("kiosk", 6, 2), ("snowman", 0, 8), ("beacon_tower", 0, 8)]
    );
    assert!((report[0].3 - 9.7).abs() < 0.05, "{report:?}");
}

/// A meadow frame of `name` from `azimuth_deg` in `mode: auto`, sent by `robot`
/// with `pose` (or none).
fn frame_request(
    name: &str,
    azimuth_deg: f64,
    pose: Option<Pose>,
    robot: &str,
) -> IngestFrameRequest {
    let mut request = crate::registry_frames::frame_request(name, azimuth_deg, "auto", false);
    request.provenance = ProvenanceInput {
        robot_id: robot.into(),
        sensor_id: format!("{robot}-stereo"),
        pose,
        captured_at: None,
    };
    request
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn auto_mode_keeps_landmarks_apart_and_says_why() {
    let dir = tempfile::tempdir().unwrap();
    let reg = open(&dir).await;
    let mut entry_of = std::collections::BTreeMap::<String, Vec<String>>::new();
    let views = [
        ("kiosk", 0.0),
        ("snowman", 0.0),
        ("kiosk", 30.0),
        ("snowman", 30.0),
        ("kiosk", 60.0),
        ("snowman", 60.0),
    ];
    for (i, (name, azimuth)) in views.into_iter().enumerate() {
        let r = reg
            .ingest_frame(frame_request(name, azimuth, None, "robot-a"))
            .await
            .unwrap();
        let d = r.decision.as_ref().expect("auto mode says why");
        eprintln!("{name}@{azimuth}: {}", d.reason);
        assert_eq!(d.joined, !r.created);
        assert_eq!(d.max_distance_m, None, "no pose, no distance gate");
        match i {
            0 => {
                assert!(d.best.is_none() && r.created);
                assert_eq!(d.reason, "no landmark to compare with");
            }
            _ => {
                let best = d.best.as_ref().unwrap();
                if d.joined {
                    assert_eq!(best.landmark_id, r.landmark_id);
                    assert!(best.similarity >= d.threshold);
                }
            }
        }
        entry_of
            .entry(r.landmark_id.clone())
            .or_default()
            .push(name.to_string());
        let aspect = reg.get_aspect(&r.landmark_id, &r.aspect_id).await.unwrap();
        assert_eq!(aspect.info.join_reason.as_deref(), Some(d.reason.as_str()));
    }
    // no entry mixes the two landmarks
    for names in entry_of.values() {
        assert!(names.iter().all(|n| n == &names[0]), "{entry_of:?}");
    }
    // the kiosk's view at 60° (0.694 against its entry) is below the threshold:
    // a second kiosk entry, not a mixed one
    assert_eq!(entry_of.len(), 3, "{entry_of:?}");
}

/// A robot pose `distance` m from a landmark standing at map (`cx`, `cy`) at
/// `azimuth_deg` around it, facing it (the map→landmark frame: x_L = x, z_L = −y).
fn pose_around(cx: f64, cy: f64, azimuth_deg: f64, distance: f64) -> Pose {
    let a = azimuth_deg.to_radians();
    let (x, y) = (cx + distance * a.sin(), cy - distance * a.cos());
    Pose {
        x,
        y,
        z: 0.0,
        yaw_deg: Some((cy - y).atan2(cx - x).to_degrees()),
        quaternion: None,
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_lookalike_far_away_on_the_map_is_another_landmark() {
    let dir = tempfile::tempdir().unwrap();
    let reg = open(&dir).await;
    let distance = meadow_frame("kiosk", 0.0, Sensor::default())
        .unwrap()
        .1
        .distance;
    let here = |azimuth| Some(pose_around(10.0, 5.0, azimuth, distance));
    let first = reg
        .ingest_frame(frame_request("kiosk", 0.0, here(0.0), "robot-a"))
        .await
        .unwrap();
    // the same kiosk model, 20 m further along the map's x axis
    let far = reg
        .ingest_frame(frame_request(
            "kiosk",
            30.0,
            Some(pose_around(30.0, 5.0, 30.0, distance)),
            "robot-b",
        ))
        .await
        .unwrap();
    let d = far.decision.as_ref().unwrap();
    assert!(far.created, "{}", d.reason);
    assert!(
        d.best.is_none(),
        "no candidate within the gate: {:?}",
        d.best
    );
    assert_eq!(d.max_distance_m, Some(3.0));
    // seen again where it stands: joins it, at the lower threshold for near ones
    let near = reg
        .ingest_frame(frame_request("kiosk", 60.0, here(60.0), "robot-b"))
        .await
        .unwrap();
    let d = near.decision.as_ref().unwrap();
    assert_eq!(near.landmark_id, first.landmark_id, "{}", d.reason);
    let best = d.best.as_ref().unwrap();
    assert!(best.distance_m.unwrap() < 1.0, "{best:?}");
    assert_eq!(d.threshold, 0.35);
    assert_eq!(near.yaw_source, YawSource::Pose);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn curation_deletes_moves_and_merges_and_a_retry_changes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let reg = open(&dir).await;
    let mut feed = reg.subscribe();
    // A: object 1 from three sides; one view of object 2 joined it by mistake
    let a = reg
        .create_landmark(create("pile", view(1, 0.0, 1), Some(0.0)))
        .await
        .unwrap()
        .landmark_id;
    for (yaw, seed) in [(90.0, 2), (180.0, 3)] {
        reg.add_aspect(add(&a, view(1, yaw, seed), Some(yaw)))
            .await
            .unwrap();
    }
    let stray = reg
        .add_aspect(add(&a, view(2, 90.0, 4), Some(90.0)))
        .await
        .unwrap()
        .aspect_id;
    // B: object 2 from two sides
    let b = reg
        .create_landmark(create("crate", view(2, 0.0, 5), Some(0.0)))
        .await
        .unwrap()
        .landmark_id;
    reg.add_aspect(add(&b, view(2, 180.0, 6), Some(180.0)))
        .await
        .unwrap();

    // move the stray view where it belongs: its yaw is estimated in B's frame
    let moved = reg.move_aspect(&a, &stray, Some(&b), None).await.unwrap();
    let (to_b, from_a) = (&moved.landmarks[0], &moved.landmarks[1]);
    assert_eq!(
        (to_b.summary.landmark_id.as_str(), to_b.summary.aspects),
        (b.as_str(), 3)
    );
    assert_eq!(
        (from_a.summary.landmark_id.as_str(), from_a.summary.aspects),
        (a.as_str(), 3)
    );
    assert!(moved.deleted_landmark_ids.is_empty());
    let yaw = moved.yaw_deg.unwrap();
    assert!(yaw_error(yaw, 90.0) < 15.0, "{yaw}");
    let stored = reg.get_aspect(&b, &stray).await.unwrap();
    assert_eq!(stored.info.yaw_source, YawSource::Estimated);
    assert_eq!(stored.info.view_yaw_deg, yaw);
    // a retry finds it done and changes nothing
    let again = reg.move_aspect(&a, &stray, Some(&b), None).await.unwrap();
    assert_eq!(again.landmarks.len(), 1);
    assert_eq!(again.landmarks[0].version, to_b.version);

    // delete one aspect of A; again; an unknown one
    let aspects = reg.list_aspects(&a, None, None).await.unwrap().items;
    let gone = aspects[2].id.clone();
    let deleted = reg.delete_aspect(&a, &gone).await.unwrap();
    assert_eq!(deleted.landmarks[0].summary.aspects, 2);
    assert_eq!(deleted.landmarks[0].version, from_a.version + 1);
    let again = reg.delete_aspect(&a, &gone).await.unwrap();
    assert_eq!(again.landmarks[0].version, deleted.landmarks[0].version);
    match reg.delete_aspect(&a, "no-such-aspect").await {
        Err(RegistryError::NotFound { what: "aspect", .. }) => {}
        other => panic!("{other:?}"),
    }

    // a duplicate of A, enrolled with its own frame: its yaw 0 is A's 90°
    let c = reg
        .create_landmark(create("pile again", view(1, 90.0, 7), Some(0.0)))
        .await
        .unwrap()
        .landmark_id;
    reg.add_aspect(add(&c, view(1, 180.0, 8), Some(90.0)))
        .await
        .unwrap();
    let merged = reg.merge_landmarks(&a, &c).await.unwrap();
    assert_eq!(merged.deleted_landmark_ids, vec![c.clone()]);
    assert_eq!(merged.landmarks[0].summary.aspects, 4);
    let turn = merged.yaw_deg.unwrap();
    assert!(yaw_error(turn, 90.0) < 15.0, "C's frame in A's: {turn}");
    let mut yaws: Vec<f64> = reg
        .list_aspects(&a, None, None)
        .await
        .unwrap()
        .items
        .iter()
        .map(|a| a.view_yaw_deg)
        .collect();
    yaws.sort_by(f64::total_cmp);
    // A's own 0 and 90, C's 0 and 90 turned to about 90 and 180
    assert_eq!(yaws.len(), 4);
    assert!(yaw_error(yaws[3], 180.0) < 15.0, "{yaws:?}");
    let again = reg.merge_landmarks(&a, &c).await.unwrap();
    assert_eq!(again.landmarks[0].version, merged.landmarks[0].version);
    assert!(matches!(
        reg.get_landmark(&c).await,
        Err(RegistryError::NotFound { .. })
    ));

    // out to a new landmark, then its only aspect deleted: the landmark goes
    let lone = reg.list_aspects(&a, None, None).await.unwrap().items[0]
        .id
        .clone();
    let split = reg
        .move_aspect(&a, &lone, None, Some("split off"))
        .await
        .unwrap();
    let new = split.landmarks[0].clone();
    assert_eq!(
        (new.summary.label.as_str(), new.summary.aspects),
        ("split off", 1)
    );
    assert_eq!(split.yaw_deg, Some(0.0), "the first view defines a frame");
    let removed = reg
        .delete_aspect(&new.summary.landmark_id, &lone)
        .await
        .unwrap();
    assert_eq!(
        removed.deleted_landmark_ids,
        vec![new.summary.landmark_id.clone()]
    );
    let again = reg
        .delete_aspect(&new.summary.landmark_id, &lone)
        .await
        .unwrap();
    assert_eq!(again.deleted_landmark_ids, removed.deleted_landmark_ids);

    // the feed told watchers each change, in order (on PostgreSQL the follower
    // publishes them from the log, a moment after the commit)
    let mut kinds = Vec::new();
    while kinds.len() < 16 {
        match tokio::time::timeout(std::time::Duration::from_secs(10), feed.recv()).await {
            Ok(Ok(e)) => kinds.push(e.kind),
            _ => break,
        }
    }
    // after the six writes that made A and B
    let after_writes = &kinds[6..];
    assert_eq!(
        after_writes,
        &[
            EventKind::Fused,   // the stray into B
            EventKind::Rebuilt, // A without it
            EventKind::Rebuilt, // A without the deleted one
            EventKind::Created, // C
            EventKind::Fused,   // C's second view
            EventKind::Rebuilt, // A with C's aspects
            EventKind::Deleted, // C
            EventKind::Created, // the split
            EventKind::Rebuilt, // A without it
            EventKind::Deleted, // the split, emptied
        ]
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn curation_on_both_transports() {
    let app = spawn_app().await;
    let created = |label: &str, yaw: f64, object: u64| {
        json!({
            "label": label, "spatiogram": spatiogram_json(&view(object, yaw, 1)),
            "robot_id": "r1", "sensor_id": "s1", "view_yaw_deg": yaw,
        })
    };
    let (_, a) = post_json(&app, "/v1/landmarks", created("a", 0.0, 1)).await;
    let a = a["landmark_id"].as_str().unwrap().to_string();
    let (_, second) = post_json(
        &app,
        &format!("/v1/landmarks/{a}/aspects"),
        json!({"spatiogram": spatiogram_json(&view(1, 90.0, 2)), "robot_id": "r1", "sensor_id": "s1", "view_yaw_deg": 90.0}),
    )
    .await;
    let second = second["aspect_id"].as_str().unwrap().to_string();
    let (_, b) = post_json(&app, "/v1/landmarks", created("b", 0.0, 2)).await;
    let b = b["landmark_id"].as_str().unwrap().to_string();

    // REST: move, then the errors name their field
    let (status, moved) = post_json(
        &app,
        &format!("/v1/landmarks/{a}/aspects/{second}/move"),
        json!({}),
    )
    .await;
    assert_eq!(status, 200, "{moved}");
    assert_eq!(moved["landmarks"][0]["aspects"], 1, "{moved}");
    assert_eq!(
        moved["landmarks"][0]["label"], "a",
        "a new one keeps the label"
    );
    let (status, body) = post_json(&app, &format!("/v1/landmarks/{a}/merge"), json!({})).await;
    assert_eq!(status, 400, "{body}");
    assert!(body.to_string().contains("from_landmark_id"), "{body}");
    let (status, body) = app
        .rest(
            "DELETE",
            &format!("/v1/landmarks/{a}/aspects/nope"),
            None,
            None,
        )
        .await;
    assert_eq!(status, 404, "{body}");

    // gRPC: merge B into A, answered like REST would
    let (_, mut admin) = app.grpc_as(None).await;
    let merged = admin
        .merge_landmarks(pb::MergeLandmarksRequest {
            landmark_id: a.clone(),
            from_landmark_id: b.clone(),
        })
        .await
        .unwrap()
        .into_inner();
    assert_eq!(merged.deleted_landmark_ids, vec![b.clone()]);
    assert_eq!(merged.landmarks[0].aspects, 2);
    assert!(merged.yaw_confidence.is_some());
    let (status, _) = get_json(&app, &format!("/v1/landmarks/{b}")).await;
    assert_eq!(status, 404);
    let status = admin
        .delete_aspect(pb::DeleteAspectRequest {
            landmark_id: a.clone(),
            aspect_id: "nope".into(),
        })
        .await
        .unwrap_err();
    assert_eq!(status.code(), tonic::Code::NotFound);
    app.server.shutdown().await.unwrap();
}
