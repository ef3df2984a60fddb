//! End to end: the real server on port 0 with a temp-file database, a real tonic
//! client and a real HTTP client; every operation, the error paths, the feeds, and
//! the parity of the two transports.

use std::io::Cursor;
use std::time::Duration;

use futures_util::StreamExt;
use landmark_registry::api::http::HttpConfig;
use landmark_registry::spatiogram::Spatiogram;
use landmark_registry::wire::{pb, spatiogram_to_pb};
use serde_json::{json, Value};
use tonic::transport::Channel;

use crate::registry::view;
use synth::{meadow_frame, Sensor, StereoFrame};

pub use crate::support::{spawn_app, spawn_app_with, App};

pub fn spatiogram_json(s: &Spatiogram) -> Value {
    serde_json::to_value(spatiogram_to_pb(s)).unwrap()
}

pub fn png(width: u32, height: u32, rgb: &[u8]) -> Vec<u8> {
    let img = image::RgbImage::from_raw(width, height, rgb.to_vec()).unwrap();
    let mut out = Vec::new();
    img.write_to(&mut Cursor::new(&mut out), image::ImageFormat::Png)
        .unwrap();
    out
}

pub fn disparity_f32(frame: &StereoFrame) -> Vec<u8> {
    frame
        .disparity
        .iter()
        .flat_map(|d| d.to_le_bytes())
        .collect()
}

pub fn frame_meta(frame: &StereoFrame, extra: Value) -> Value {
    let c = frame.rig.camera();
    let w = frame.window.unwrap();
    let mut meta = json!({
        "camera": {"fx": c.fx, "fy": c.fy, "cx": c.cx, "cy": c.cy, "baseline_m": c.baseline_m, "doffs": 0.0,
                   "width": c.width, "height": c.height},
        "window": {"x": w.x, "y": w.y, "w": w.w, "h": w.h},
        "pitch_deg": frame.pitch_rad.to_degrees(),
        "robot_id": "robot-a", "sensor_id": "robot-a-stereo",
    });
    meta.as_object_mut()
        .unwrap()
        .extend(extra.as_object().unwrap().clone());
    meta
}

pub fn frame_form(frame: &StereoFrame, meta: Value) -> reqwest::multipart::Form {
    use reqwest::multipart::{Form, Part};
    Form::new()
        .part(
            "left",
            Part::bytes(png(frame.left.width, frame.left.height, &frame.left.data)),
        )
        .part("disparity", Part::bytes(disparity_f32(frame)))
        .text("meta", meta.to_string())
}

pub fn pb_frame(frame: &StereoFrame) -> pb::Frame {
    let c = frame.rig.camera();
    let w = frame.window.unwrap();
    pb::Frame {
        left: png(frame.left.width, frame.left.height, &frame.left.data),
        depth_source: Some(pb::frame::DepthSource::Disparity(disparity_f32(frame))),
        camera: Some(pb::Camera {
            fx: c.fx,
            fy: c.fy,
            cx: c.cx,
            cy: c.cy,
            baseline_m: c.baseline_m,
            doffs: 0.0,
            width: c.width,
            height: c.height,
        }),
        window: Some(pb::Window {
            x: w.x,
            y: w.y,
            w: w.w,
            h: w.h,
        }),
        pitch_deg: frame.pitch_rad.to_degrees(),
        roll_deg: 0.0,
        params: None,
        sensor_id: String::new(),
    }
}

pub async fn post_json(app: &App, path: &str, body: Value) -> (u16, Value) {
    app.rest("POST", path, None, Some(body)).await
}

pub async fn get_json(app: &App, path: &str) -> (u16, Value) {
    app.rest("GET", path, None, None).await
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_rest_operation() {
    let app = spawn_app().await;
    // create, add, get, list, aspects
    let (status, made) = post_json(&app, "/v1/landmarks", json!({
        "label": "pile", "spatiogram": spatiogram_json(&view(4, 0.0, 1)), "robot_id": "r1", "sensor_id": "s1",
        "captured_at": "2026-12-13T10:00:00Z", "pose": {"x": 1.0, "y": 2.0, "yaw_deg": 90.0}
    }))
    .await;
    assert_eq!(status, 201, "{made}");
    let id = made["landmark_id"].as_str().unwrap().to_string();
    let (status, added) = post_json(&app, &format!("/v1/landmarks/{id}/aspects"), json!({
        "spatiogram": spatiogram_json(&view(4, 90.0, 2)), "robot_id": "r2", "sensor_id": "s2", "view_yaw_deg": 90.0
    }))
    .await;
    assert_eq!(status, 200, "{added}");
    assert_eq!(added["yaw_source"], "given");
    let (status, got) = get_json(&app, &format!("/v1/landmarks/{id}")).await;
    assert_eq!(status, 200);
    assert_eq!(got["aspects"], 2);
    assert_eq!(got["spatiogram"]["scheme"], "rgY32");
    assert!(
        got["spatiogram"]["channels"][0]["bins"][0]["components"][0]["cov"]
            .as_array()
            .unwrap()
            .len()
            == 6
    );
    let (_, list) = get_json(&app, "/v1/landmarks?limit=10").await;
    assert_eq!(list["landmarks"][0]["landmark_id"], id.as_str());
    assert!(list["next_cursor"].is_null());
    let (_, aspects) = get_json(&app, &format!("/v1/landmarks/{id}/aspects?limit=1")).await;
    assert_eq!(aspects["aspects"].as_array().unwrap().len(), 1);
    assert_eq!(aspects["aspects"][0]["pose"]["yaw_deg"], 90.0);
    let cursor = aspects["next_cursor"].as_str().unwrap();
    let (_, rest) = get_json(
        &app,
        &format!("/v1/landmarks/{id}/aspects?limit=1&cursor={cursor}"),
    )
    .await;
    assert_eq!(rest["aspects"][0]["robot_id"], "r2");

    // query and compare
    let (status, found) = post_json(
        &app,
        "/v1/query",
        json!({"spatiogram": spatiogram_json(&view(4, 45.0, 3)), "k": 3}),
    )
    .await;
    assert_eq!(status, 200, "{found}");
    assert_eq!(found["measure"], "colour_weighted");
    assert_eq!(found["matches"][0]["landmark_id"], id.as_str());
    assert!(found["matches"][0]["yaw_deg"].is_number());
    let (status, cmp) = post_json(
        &app,
        "/v1/compare",
        json!({
            "a": spatiogram_json(&view(4, 0.0, 1).rotated_yaw(0.5)), "b": {"landmark_id": id}
        }),
    )
    .await;
    assert_eq!(status, 200, "{cmp}");
    assert_eq!(cmp["curve"].as_array().unwrap().len(), 36);
    // the curve is in the server's measure; every measure at the best yaw
    assert_eq!(cmp["measure"], "colour_weighted");
    let at = |c: &Value, field: &str| c[field].as_f64().unwrap();
    assert!(at(&cmp, "colour_weighted_similarity") <= at(&cmp, "normalized_similarity") + 1e-12);
    let (_, plain) = post_json(&app, "/v1/compare", json!({
        "a": spatiogram_json(&view(4, 0.0, 1)), "b": spatiogram_json(&view(4, 0.0, 1)), "estimate_yaw": false
    }))
    .await;
    assert!((at(&plain, "normalized_similarity") - 1.0).abs() < 1e-9);
    assert!((at(&plain, "colour_weighted_similarity") - 1.0).abs() < 1e-9);
    assert_eq!(plain["curve"].as_array().unwrap().len(), 0);

    // frames: build, ingest (multipart), query by frame
    let (frame, _) = meadow_frame("kiosk", 0.0, Sensor::default()).unwrap();
    let r = app
        .http
        .post(format!("{}/v1/spatiograms", app.base))
        .multipart(frame_form(&frame, frame_meta(&frame, json!({}))))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 200);
    let built: Value = r.json().await.unwrap();
    assert_eq!(built["spatiogram"]["channels"].as_array().unwrap().len(), 3);
    assert!(
        built.get("warnings").is_none(),
        "no warnings, no key: {built}"
    );
    let r = app
        .http
        .post(format!("{}/v1/frames", app.base))
        .multipart(frame_form(
            &frame,
            frame_meta(
                &frame,
                json!({"mode": "create", "label": "kiosk", "observation_id": "f1"}),
            ),
        ))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 200);
    let ingested: Value = r.json().await.unwrap();
    assert_eq!(ingested["created"], true);
    assert!(ingested["points"].as_u64().unwrap() > 1000);
    let r = app
        .http
        .post(format!("{}/v1/query", app.base))
        .multipart(frame_form(&frame, frame_meta(&frame, json!({"k": 1}))))
        .send()
        .await
        .unwrap();
    let by_frame: Value = r.json().await.unwrap();
    assert_eq!(
        by_frame["matches"][0]["landmark_id"],
        ingested["landmark_id"]
    );

    // delete
    let r = app
        .http
        .delete(format!("{}/v1/landmarks/{id}", app.base))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 204);
    assert_eq!(get_json(&app, &format!("/v1/landmarks/{id}")).await.0, 404);

    // operations endpoints
    assert_eq!(get_json(&app, "/healthz").await.1["status"], "ok");
    assert_eq!(get_json(&app, "/readyz").await.0, 200);
    let metrics = app
        .http
        .get(format!("{}/metrics", app.base))
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    for series in [
        "landmark_requests_total",
        "landmark_request_duration_seconds",
        "landmark_landmarks_stored",
        "landmark_index_bytes",
    ] {
        assert!(metrics.contains(series), "{series} missing from /metrics");
    }
    let (_, doc) = get_json(&app, "/openapi.json").await;
    assert!(doc["openapi"].as_str().unwrap().starts_with("3."));
    // The document lists exactly the routes the router serves.
    let documented: std::collections::BTreeSet<(String, String)> = doc["paths"]
        .as_object()
        .unwrap()
        .iter()
        .flat_map(|(path, ops)| {
            ops.as_object()
                .unwrap()
                .keys()
                .map(move |method| (method.clone(), path.clone()))
        })
        .collect();
    let served: std::collections::BTreeSet<(String, String)> =
        landmark_registry::api::http::route_table()
            .into_iter()
            .map(|(method, path)| (method.to_string(), path.to_string()))
            .collect();
    // The dashboard's and the API page's files are served but are not API operations: the one
    // explicit exception list, which must name served routes only.
    let assets: std::collections::BTreeSet<(String, String)> =
        landmark_registry::api::http::NOT_IN_OPENAPI
            .iter()
            .map(|(method, path, _)| (method.to_string(), path.to_string()))
            .collect();
    assert!(assets.is_subset(&served), "{assets:?}");
    assert!(assets.is_disjoint(&documented), "{assets:?}");
    let api: std::collections::BTreeSet<_> = served.difference(&assets).cloned().collect();
    let undocumented: Vec<_> = api.difference(&documented).collect();
    let unserved: Vec<_> = documented.difference(&api).collect();
    assert!(
        undocumented.is_empty() && unserved.is_empty(),
        "served but not in /openapi.json: {undocumented:?}; documented but not served: {unserved:?}"
    );
    // …and the table is the router's: every entry answers (an unrouted request gets
    // axum's empty 404 or a 405; a routed one gets its handler's answer).
    for (method, path) in &served {
        if path == "/v1/events" {
            continue; // a stream: answers 200 and stays open
        }
        let concrete = path
            .replace("{id}", "no-such-id")
            .replace("{aspect_id}", "no-such-aspect")
            .replace("{file}", "no-such-file");
        let url = format!("{}{concrete}", app.base);
        let method = reqwest::Method::from_bytes(method.to_uppercase().as_bytes()).unwrap();
        let r = app.http.request(method.clone(), &url).send().await.unwrap();
        let status = r.status().as_u16();
        let body = r.bytes().await.unwrap();
        assert!(
            status != 405 && !(status == 404 && body.is_empty()),
            "{method} {path} is in the route table but not routed ({status})"
        );
    }
    assert!(doc["components"]["schemas"]["Spatiogram"].is_object());
    app.server.shutdown().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn rest_error_paths_use_the_error_shape() {
    let app = spawn_app_with(HttpConfig {
        max_request_bytes: 256 * 1024,
        ..HttpConfig::default()
    })
    .await;
    let mut bad = spatiogram_json(&view(1, 0.0, 1));
    bad["channels"][0]["bins"][0]["components"][0]["cov"] = json!([1.0, 2.0, 0.0, 1.0, 0.0, 1.0]);
    let (status, err) = post_json(
        &app,
        "/v1/landmarks",
        json!({"spatiogram": bad, "robot_id": "r", "sensor_id": "s"}),
    )
    .await;
    assert_eq!(status, 400, "{err}");
    assert_eq!(err["error"]["code"], "invalid_argument");
    assert_eq!(
        err["error"]["details"]["field"],
        "spatiogram.channels[0].bins[0].components[0].cov"
    );
    let (status, err) = post_json(&app, "/v1/landmarks", json!({"spatiogram": {"scheme": "rgY32", "points": "many"}, "robot_id": "r", "sensor_id": "s"})).await;
    assert_eq!(status, 400);
    assert_eq!(
        err["error"]["details"]["field"], "spatiogram.points",
        "{err}"
    );
    let (status, err) = get_json(&app, "/v1/landmarks/00000000-0000-7000-8000-000000000000").await;
    assert_eq!(status, 404);
    assert_eq!(err["error"]["code"], "not_found");
    assert_eq!(get_json(&app, "/v1/landmarks?limit=0").await.0, 400);
    assert_eq!(
        get_json(&app, "/v1/landmarks?limit=x").await.1["error"]["details"]["field"],
        "limit"
    );

    // no route: 404 in the error shape; a route asked with the wrong method: 405
    // in the error shape, with the methods it takes in Allow
    let (status, err) = get_json(&app, "/v1/no-such-thing").await;
    assert_eq!(status, 404);
    assert_eq!(err["error"]["code"], "not_found", "{err}");
    assert_eq!(
        err["error"]["message"],
        "route GET /v1/no-such-thing not found"
    );
    let r = app
        .http
        .delete(format!("{}/v1/query", app.base))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 405);
    assert_eq!(r.headers()["allow"], "POST");
    let err: Value = r.json().await.unwrap();
    assert_eq!(err["error"]["code"], "method_not_allowed", "{err}");
    assert_eq!(err["error"]["details"]["field"], "method");
    assert!(err["error"]["message"].as_str().unwrap().contains("DELETE"));

    let body = json!({"spatiogram": spatiogram_json(&view(1, 0.0, 1)), "robot_id": "r", "sensor_id": "s", "observation_id": "o1"});
    assert_eq!(post_json(&app, "/v1/landmarks", body.clone()).await.0, 201);
    assert_eq!(
        post_json(&app, "/v1/landmarks", body.clone()).await.0,
        201,
        "a retry answers like the first time"
    );
    let mut other = body.clone();
    other["label"] = json!("different");
    let (status, err) = post_json(&app, "/v1/landmarks", other).await;
    assert_eq!(status, 409, "{err}");
    assert_eq!(err["error"]["details"]["field"], "observation_id");

    // too large: a frame over the 256 KiB limit
    let (frame, _) = meadow_frame("kiosk", 0.0, Sensor::default()).unwrap();
    let r = app
        .http
        .post(format!("{}/v1/frames", app.base))
        .multipart(frame_form(&frame, frame_meta(&frame, json!({}))))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 413);
    // the body was not read to its end: the connection is not reused
    assert_eq!(r.headers()["connection"], "close");
    let err: Value = r.json().await.unwrap();
    assert_eq!(err["error"]["code"], "too_large");
    // unprocessable: no valid depth at all
    use reqwest::multipart::{Form, Part};
    let (w, h) = (40u32, 30u32);
    let form = Form::new()
        .part("left", Part::bytes(png(w, h, &vec![120u8; (w * h * 3) as usize])))
        .part("depth", Part::bytes(vec![0u8; (w * h * 4) as usize]))
        .text("meta", json!({"camera": {"fx": 50.0, "fy": 50.0, "cx": 20.0, "cy": 15.0, "width": w, "height": h},
                            "window": {"x": 5, "y": 5, "w": 20, "h": 20}, "robot_id": "r", "sensor_id": "s"}).to_string());
    let r = app
        .http
        .post(format!("{}/v1/frames", app.base))
        .multipart(form)
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 422);
    let err: Value = r.json().await.unwrap();
    assert_eq!(err["error"]["details"]["field"], "frame.window", "{err}");
    // malformed multipart: a missing part
    let form = Form::new().text("meta", "{}");
    let r = app
        .http
        .post(format!("{}/v1/frames", app.base))
        .multipart(form)
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 400);
    let counts = app.server.registry.counts().await.unwrap();
    assert_eq!(
        (counts.landmarks, counts.aspects),
        (1, 1),
        "rejected requests stored nothing"
    );
    app.server.shutdown().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_grpc_operation_and_its_errors() {
    let mut app = spawn_app().await;
    let g = &mut app.grpc;
    let made = g
        .create_landmark(pb::CreateLandmarkRequest {
            label: "pile".into(),
            spatiogram: Some(spatiogram_to_pb(&view(5, 0.0, 1))),
            provenance: Some(pb::Provenance {
                robot_id: "r1".into(),
                sensor_id: "s1".into(),
                ..Default::default()
            }),
            observation_id: "g1".into(),
            ..Default::default()
        })
        .await
        .unwrap()
        .into_inner();
    let added = g
        .add_aspect(pb::AddAspectRequest {
            landmark_id: made.landmark_id.clone(),
            spatiogram: Some(spatiogram_to_pb(&view(5, 120.0, 2))),
            provenance: Some(pb::Provenance {
                robot_id: "r2".into(),
                sensor_id: "s2".into(),
                ..Default::default()
            }),
            ..Default::default()
        })
        .await
        .unwrap()
        .into_inner();
    assert_eq!(added.yaw_source, "estimated");
    let got = g
        .get_landmark(pb::GetLandmarkRequest {
            landmark_id: made.landmark_id.clone(),
        })
        .await
        .unwrap()
        .into_inner();
    assert_eq!(got.aspects, 2);
    let list = g
        .list_landmarks(pb::ListLandmarksRequest {
            limit: 5,
            ..Default::default()
        })
        .await
        .unwrap()
        .into_inner();
    assert_eq!(list.landmarks.len(), 1);
    let aspects = g
        .list_aspects(pb::ListAspectsRequest {
            landmark_id: made.landmark_id.clone(),
            limit: 10,
            cursor: String::new(),
        })
        .await
        .unwrap()
        .into_inner();
    assert_eq!(aspects.aspects.len(), 2);
    let found = g
        .query(pb::QueryRequest {
            probe: Some(pb::query_request::Probe::Spatiogram(spatiogram_to_pb(
                &view(5, 60.0, 3),
            ))),
            k: 2,
            ..Default::default()
        })
        .await
        .unwrap()
        .into_inner();
    assert_eq!(found.matches[0].landmark_id, made.landmark_id);
    let cmp = g
        .compare(pb::CompareRequest {
            a: Some(pb::SpatiogramRef {
                target: Some(pb::spatiogram_ref::Target::LandmarkId(
                    made.landmark_id.clone(),
                )),
            }),
            b: Some(pb::SpatiogramRef {
                target: Some(pb::spatiogram_ref::Target::LandmarkId(
                    made.landmark_id.clone(),
                )),
            }),
            estimate_yaw: Some(true),
        })
        .await
        .unwrap()
        .into_inner();
    assert!((cmp.normalized_similarity - 1.0).abs() < 1e-9);
    assert!((cmp.colour_weighted_similarity - 1.0).abs() < 1e-9);
    assert_eq!(cmp.measure, "colour_weighted");

    // frames: build, unary ingest, client-streamed burst
    let (frame, _) = meadow_frame("snowman", 0.0, Sensor::default()).unwrap();
    let built = g
        .build_spatiogram(pb::BuildSpatiogramRequest {
            frame: Some(pb_frame(&frame)),
        })
        .await
        .unwrap()
        .into_inner();
    assert_eq!(built.spatiogram.unwrap().channels.len(), 3);
    assert!(built.warnings.is_empty(), "{:?}", built.warnings);
    let ingest = |mode: &str| pb::IngestFrameRequest {
        frame: Some(pb_frame(&frame)),
        provenance: Some(pb::Provenance {
            robot_id: "robot-a".into(),
            sensor_id: "robot-a-stereo".into(),
            ..Default::default()
        }),
        mode: mode.into(),
        ..Default::default()
    };
    let first = g.ingest_frame(ingest("create")).await.unwrap().into_inner();
    assert!(first.created);
    let mut burst = vec![ingest("auto"), ingest("auto")];
    burst.push(pb::IngestFrameRequest {
        frame: None,
        ..ingest("auto")
    });
    let results = g
        .ingest_frames(tokio_stream::iter(burst))
        .await
        .unwrap()
        .into_inner()
        .results;
    assert_eq!(results.len(), 3);
    for r in &results[..2] {
        match r.outcome.as_ref().unwrap() {
            pb::ingest_frame_result::Outcome::Ok(ok) => {
                assert_eq!(ok.landmark_id, first.landmark_id)
            }
            other => panic!("{other:?}"),
        }
    }
    // a frame's error in the stream says what the unary call says: code, message, field
    let Some(pb::ingest_frame_result::Outcome::Error(streamed)) = &results[2].outcome else {
        panic!("{:?}", results[2]);
    };
    let unary = g
        .ingest_frame(pb::IngestFrameRequest {
            frame: None,
            ..ingest("auto")
        })
        .await
        .unwrap_err();
    assert_eq!(unary.code(), tonic::Code::InvalidArgument);
    assert_eq!(streamed.code, "INVALID_ARGUMENT");
    assert_eq!(streamed.message, unary.message());
    assert_eq!(streamed.details["field"], "frame");
    {
        use tonic_types::StatusExt;
        let violations = unary.get_details_bad_request().unwrap().field_violations;
        assert_eq!(violations[0].field, streamed.details["field"]);
    }
    let mut unknown = ingest("fuse");
    unknown.landmark_id = "00000000-0000-7000-8000-000000000000".into();
    let results = g
        .ingest_frames(tokio_stream::iter(vec![unknown]))
        .await
        .unwrap()
        .into_inner()
        .results;
    let Some(pb::ingest_frame_result::Outcome::Error(missing)) = &results[0].outcome else {
        panic!("{:?}", results[0]);
    };
    assert_eq!(missing.code, "NOT_FOUND", "{missing:?}");
    assert!(
        missing.details.is_empty(),
        "no field is at fault: {missing:?}"
    );

    // errors
    let mut bad = spatiogram_to_pb(&view(1, 0.0, 1));
    bad.channels[1].bins[0].components[0].weight = -1.0;
    let err = g
        .create_landmark(pb::CreateLandmarkRequest {
            spatiogram: Some(bad),
            provenance: Some(pb::Provenance {
                robot_id: "r".into(),
                sensor_id: "s".into(),
                ..Default::default()
            }),
            ..Default::default()
        })
        .await
        .unwrap_err();
    assert_eq!(err.code(), tonic::Code::InvalidArgument);
    use tonic_types::StatusExt;
    let violations = err.get_details_bad_request().unwrap().field_violations;
    assert_eq!(
        violations[0].field,
        "spatiogram.channels[1].bins[0].components[0].weight"
    );
    let err = g
        .get_landmark(pb::GetLandmarkRequest {
            landmark_id: "00000000-0000-7000-8000-000000000000".into(),
        })
        .await
        .unwrap_err();
    assert_eq!(err.code(), tonic::Code::NotFound);
    let err = g
        .create_landmark(pb::CreateLandmarkRequest {
            label: "other".into(),
            spatiogram: Some(spatiogram_to_pb(&view(5, 0.0, 1))),
            provenance: Some(pb::Provenance {
                robot_id: "r1".into(),
                sensor_id: "s1".into(),
                ..Default::default()
            }),
            observation_id: "g1".into(),
            ..Default::default()
        })
        .await
        .unwrap_err();
    assert_eq!(err.code(), tonic::Code::AlreadyExists);
    let err = g
        .query(pb::QueryRequest {
            k: 5,
            ..Default::default()
        })
        .await
        .unwrap_err();
    assert_eq!(err.code(), tonic::Code::InvalidArgument);
    g.delete_landmark(pb::DeleteLandmarkRequest {
        landmark_id: made.landmark_id.clone(),
    })
    .await
    .unwrap();
    assert_eq!(
        g.delete_landmark(pb::DeleteLandmarkRequest {
            landmark_id: made.landmark_id
        })
        .await
        .unwrap_err()
        .code(),
        tonic::Code::NotFound
    );

    // health and reflection are served
    let channel = Channel::from_shared(format!("http://{}", app.server.grpc_addr))
        .unwrap()
        .connect()
        .await
        .unwrap();
    let mut health = tonic_health::pb::health_client::HealthClient::new(channel);
    let status = health
        .check(tonic_health::pb::HealthCheckRequest {
            service: "landmark.v1.LandmarkRegistry".into(),
        })
        .await
        .unwrap()
        .into_inner()
        .status;
    assert_eq!(
        status,
        tonic_health::pb::health_check_response::ServingStatus::Serving as i32
    );
    app.server.shutdown().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn feeds_deliver_events_on_both_transports() {
    let mut app = spawn_app().await;
    let mut stream = app
        .grpc
        .watch_landmarks(pb::WatchLandmarksRequest::default())
        .await
        .unwrap()
        .into_inner();
    let sse = app
        .http
        .get(format!("{}/v1/events", app.base))
        .send()
        .await
        .unwrap();
    assert_eq!(sse.headers()["content-type"], "text/event-stream");
    let mut sse = sse.bytes_stream();
    let (_, made) = post_json(
        &app,
        "/v1/landmarks",
        json!({"spatiogram": spatiogram_json(&view(2, 0.0, 1)), "robot_id": "r", "sensor_id": "s"}),
    )
    .await;
    let id = made["landmark_id"].as_str().unwrap().to_string();
    post_json(&app, &format!("/v1/landmarks/{id}/aspects"), json!({"spatiogram": spatiogram_json(&view(2, 90.0, 2)), "robot_id": "r", "sensor_id": "s", "view_yaw_deg": 90.0})).await;
    app.http
        .delete(format!("{}/v1/landmarks/{id}", app.base))
        .send()
        .await
        .unwrap();

    let mut kinds = Vec::new();
    while kinds.len() < 3 {
        let e = tokio::time::timeout(Duration::from_secs(10), stream.next())
            .await
            .unwrap()
            .unwrap()
            .unwrap();
        assert_eq!(e.landmark_id, id);
        kinds.push(e.kind);
    }
    assert_eq!(kinds, ["created", "fused", "deleted"]);
    let mut text = String::new();
    while !text.contains("event: deleted") {
        let chunk = tokio::time::timeout(Duration::from_secs(10), sse.next())
            .await
            .unwrap()
            .unwrap()
            .unwrap();
        text.push_str(&String::from_utf8_lossy(&chunk));
    }
    let order: Vec<&str> = text
        .lines()
        .filter_map(|l| l.strip_prefix("event: "))
        .collect();
    assert_eq!(order, ["created", "fused", "deleted"]);
    assert!(text.contains(&format!("\"landmark_id\":\"{id}\"")));
    app.server.shutdown().await.unwrap();
}

/// The same data and the same query through both transports: same ids, scores, yaws.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn rest_and_grpc_answer_the_same() {
    let mut app = spawn_app().await;
    for object in 0..5u64 {
        let (_, made) = post_json(&app, "/v1/landmarks", json!({"label": format!("p{object}"), "spatiogram": spatiogram_json(&view(object, 0.0, 1)), "robot_id": "r", "sensor_id": "s"})).await;
        let id = made["landmark_id"].as_str().unwrap().to_string();
        app.grpc
            .add_aspect(pb::AddAspectRequest {
                landmark_id: id,
                spatiogram: Some(spatiogram_to_pb(&view(object, 180.0, 2))),
                provenance: Some(pb::Provenance {
                    robot_id: "r".into(),
                    sensor_id: "s".into(),
                    ..Default::default()
                }),
                view_yaw_deg: Some(180.0),
                ..Default::default()
            })
            .await
            .unwrap();
    }
    let probe = view(2, 75.0, 9);
    let (_, rest) = post_json(
        &app,
        "/v1/query",
        json!({"spatiogram": spatiogram_json(&probe), "k": 4}),
    )
    .await;
    let grpc = app
        .grpc
        .query(pb::QueryRequest {
            probe: Some(pb::query_request::Probe::Spatiogram(spatiogram_to_pb(
                &probe,
            ))),
            k: 4,
            ..Default::default()
        })
        .await
        .unwrap()
        .into_inner();
    let rest_matches = rest["matches"].as_array().unwrap();
    assert_eq!(rest_matches.len(), grpc.matches.len());
    for (r, g) in rest_matches.iter().zip(&grpc.matches) {
        assert_eq!(r["landmark_id"], g.landmark_id.as_str());
        assert_eq!(r["similarity"].as_f64().unwrap(), g.similarity);
        assert_eq!(r["yaw_deg"].as_f64(), g.yaw_deg);
        assert_eq!(r["yaw_confidence"].as_f64(), g.yaw_confidence);
    }
    assert_eq!(rest["measure"], grpc.measure.as_str());
    assert_eq!(rest["exact"].as_bool(), Some(grpc.exact));

    // `exact` on request is proven on both transports, and a default result that
    // says it is exact has the same matches.
    let (_, rest_exact) = post_json(
        &app,
        "/v1/query",
        json!({"spatiogram": spatiogram_json(&probe), "k": 4, "exact": true}),
    )
    .await;
    assert_eq!(rest_exact["exact"], true);
    let grpc_exact = app
        .grpc
        .query(pb::QueryRequest {
            probe: Some(pb::query_request::Probe::Spatiogram(spatiogram_to_pb(
                &probe,
            ))),
            k: 4,
            exact: Some(true),
            ..Default::default()
        })
        .await
        .unwrap()
        .into_inner();
    assert!(grpc_exact.exact);

    // A map region filters on both transports: these landmarks came without a
    // pose, so have no map position, and no region admits them.
    let (_, rest_region) = post_json(
        &app,
        "/v1/query",
        json!({"spatiogram": spatiogram_json(&probe), "k": 4,
               "filter": {"region": [-100.0, -100.0, 100.0, 100.0]}}),
    )
    .await;
    assert_eq!(
        rest_region["matches"].as_array().unwrap().len(),
        0,
        "{rest_region}"
    );
    let grpc_region = app
        .grpc
        .query(pb::QueryRequest {
            probe: Some(pb::query_request::Probe::Spatiogram(spatiogram_to_pb(
                &probe,
            ))),
            k: 4,
            filter: Some(pb::QueryFilter {
                region: Some(pb::MapRegion {
                    min_x: -100.0,
                    min_y: -100.0,
                    max_x: 100.0,
                    max_y: 100.0,
                }),
                ..Default::default()
            }),
            ..Default::default()
        })
        .await
        .unwrap()
        .into_inner();
    assert!(grpc_region.matches.is_empty());
    assert_eq!(
        rest_exact["matches"], rest["matches"],
        "a small registry is searched whole"
    );
    assert_eq!(grpc_exact.matches, grpc.matches);

    // A similarity floor between the best two keeps exactly the matches above it,
    // on both transports; one outside [0, 1] is refused naming the field.
    let all: Vec<f64> = grpc.matches.iter().map(|m| m.similarity).collect();
    assert!(all[0] > all[1], "{all:?}");
    let floor = 0.5 * (all[0] + all[1]);
    let kept = all.iter().filter(|&&s| s >= floor).count();
    let (_, rest) = post_json(
        &app,
        "/v1/query",
        json!({"spatiogram": spatiogram_json(&probe), "k": 4, "min_similarity": floor}),
    )
    .await;
    let floored = |min_similarity: f64| pb::QueryRequest {
        probe: Some(pb::query_request::Probe::Spatiogram(spatiogram_to_pb(
            &probe,
        ))),
        k: 4,
        min_similarity: Some(min_similarity),
        ..Default::default()
    };
    let grpc_floored = app.grpc.query(floored(floor)).await.unwrap().into_inner();
    assert_eq!(rest["matches"].as_array().unwrap().len(), kept);
    assert_eq!(grpc_floored.matches, grpc.matches[..kept]);
    let (status, body) = post_json(
        &app,
        "/v1/query",
        json!({"spatiogram": spatiogram_json(&probe), "min_similarity": 1.5}),
    )
    .await;
    assert_eq!(status, 400);
    assert_eq!(body["error"]["details"]["field"], "min_similarity");
    let refused = app.grpc.query(floored(-0.1)).await.unwrap_err();
    assert_eq!(refused.code(), tonic::Code::InvalidArgument);
    use tonic_types::StatusExt;
    let violations = refused.get_details_bad_request().unwrap().field_violations;
    assert_eq!(violations[0].field, "min_similarity");

    // A landmark read on both transports: every field of REST's landmark, including
    // the map position a posed frame gives, before and after a rebuild.
    let (frame, _) = meadow_frame("snowman", 0.0, Sensor::default()).unwrap();
    let meta = frame_meta(
        &frame,
        json!({"pose": {"x": 3.0, "y": -2.0, "z": 0.0, "yaw_deg": 30.0}, "label": "posed", "mode": "create"}),
    );
    let r = app
        .http
        .post(format!("{}/v1/frames", app.base))
        .multipart(frame_form(&frame, meta))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 200);
    let ingested: Value = r.json().await.unwrap();
    assert_eq!(ingested["created"], true, "{ingested}");
    let id = ingested["landmark_id"].as_str().unwrap().to_string();
    let (_, rest) = get_json(&app, &format!("/v1/landmarks/{id}")).await;
    assert_eq!(rest["position"].as_array().map(Vec::len), Some(3), "{rest}");
    let grpc = app
        .grpc
        .get_landmark(pb::GetLandmarkRequest {
            landmark_id: id.clone(),
        })
        .await
        .unwrap()
        .into_inner();
    assert_same_landmark(&rest, &grpc);
    let (_, rebuilt) = post_json(&app, &format!("/v1/landmarks/{id}/rebuild"), json!(null)).await;
    let (_, mut admin) = app.grpc_as(None).await;
    let grpc_rebuilt = admin
        .rebuild_landmark(pb::RebuildLandmarkRequest {
            landmark_id: id.clone(),
        })
        .await
        .unwrap()
        .into_inner();
    assert_eq!(rebuilt["version"], 2);
    assert_eq!(grpc_rebuilt.version, 3, "each rebuild is a new version");
    let (_, rest) = get_json(&app, &format!("/v1/landmarks/{id}")).await;
    assert_same_landmark(&rest, &grpc_rebuilt);
    app.server.shutdown().await.unwrap();
}

/// REST's landmark JSON and gRPC's `Landmark`, field by field.
fn assert_same_landmark(rest: &Value, grpc: &pb::Landmark) {
    assert_eq!(rest["landmark_id"], grpc.landmark_id.as_str());
    assert_eq!(rest["label"], grpc.label.as_str());
    assert_eq!(rest["aspects"], grpc.aspects);
    assert_eq!(rest["updated_at"], grpc.updated_at.as_str());
    assert_eq!(rest["created_at"], grpc.created_at.as_str());
    assert_eq!(rest["version"].as_u64(), Some(grpc.version));
    let position: Vec<f64> = rest["position"]
        .as_array()
        .map(|p| p.iter().map(|v| v.as_f64().unwrap()).collect())
        .unwrap_or_default();
    assert_eq!(position, grpc.position);
    assert_eq!(rest["robots"], json!(grpc.robots));
    assert_eq!(rest["sensors"], json!(grpc.sensors));
    assert_eq!(
        rest["spatiogram"],
        serde_json::to_value(grpc.spatiogram.as_ref().unwrap()).unwrap()
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn visual_endpoints_draw_spatiograms_and_matrices() {
    let app = spawn_app().await;
    let mut ids = Vec::new();
    for object in 0..3u64 {
        let (_, made) = post_json(&app, "/v1/landmarks", json!({"label": format!("pile <{object}>"), "spatiogram": spatiogram_json(&view(object, 0.0, 1)), "robot_id": "r", "sensor_id": "s"})).await;
        ids.push(made["landmark_id"].as_str().unwrap().to_string());
    }
    for plane in ["xy", "xz", "yz"] {
        let r = app
            .http
            .get(format!(
                "{}/v1/landmarks/{}/spatiogram.svg?plane={plane}",
                app.base, ids[0]
            ))
            .send()
            .await
            .unwrap();
        assert_eq!(r.status(), 200);
        assert_eq!(r.headers()["content-type"], "image/svg+xml");
        let svg = r.text().await.unwrap();
        assert!(
            svg.contains("<svg") && svg.matches("<ellipse").count() > 10,
            "{plane}"
        );
        assert!(svg.contains("pile &lt;0&gt;"), "the label is escaped");
    }
    let r = app
        .http
        .get(format!(
            "{}/v1/landmarks/{}/spatiogram.svg?plane=up",
            app.base, ids[0]
        ))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 400);

    let (status, m) = post_json(&app, "/v1/similarity-matrix", json!({"landmark_ids": ids})).await;
    assert_eq!(status, 200, "{m}");
    let values = m["values"].as_array().unwrap();
    assert_eq!(values.len(), 3);
    for (i, row) in values.iter().enumerate() {
        let row = row.as_array().unwrap();
        assert!(
            (row[i].as_f64().unwrap() - 1.0).abs() < 1e-6,
            "an entry is identical to itself"
        );
        for (j, v) in row.iter().enumerate() {
            if i != j {
                assert!(v.as_f64().unwrap() < 0.99);
            }
        }
    }
    // The matrix is in the server's measure, as compare at the same yaw says.
    assert_eq!(m["measure"], "colour_weighted");
    let (_, cmp) = post_json(
        &app,
        "/v1/compare",
        json!({
            "a": {"landmark_id": ids[0]}, "b": {"landmark_id": ids[1]}
        }),
    )
    .await;
    assert_eq!(cmp["measure"], m["measure"]);
    let (cell, compared) = (
        values[0][1].as_f64().unwrap(),
        cmp["colour_weighted_similarity"].as_f64().unwrap(),
    );
    assert!(
        (cell - compared).abs() < 1e-6,
        "matrix {cell} vs compare {compared}"
    );
    let r = app
        .http
        .get(format!(
            "{}/v1/similarity-matrix.svg?ids={}",
            app.base,
            ids.join(",")
        ))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 200);
    let svg = r.text().await.unwrap();
    assert!(svg.contains("pile &lt;2&gt;") && svg.contains("1.00"));
    assert!(svg.contains("landmark similarity (colour_weighted)"));
    let (status, _) = post_json(&app, "/v1/similarity-matrix", json!({"landmark_ids": []})).await;
    assert_eq!(status, 400);
    app.server.shutdown().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn grpc_deadlines_are_honoured() {
    let mut app = spawn_app().await;
    let (frame, _) = meadow_frame("kiosk", 0.0, Sensor::default()).unwrap();
    let mut req = tonic::Request::new(pb::BuildSpatiogramRequest {
        frame: Some(pb_frame(&frame)),
    });
    req.set_timeout(Duration::from_micros(200));
    let err = app.grpc.build_spatiogram(req).await.unwrap_err();
    assert!(
        matches!(
            err.code(),
            tonic::Code::DeadlineExceeded | tonic::Code::Cancelled
        ),
        "{err:?}"
    );
    // with time to spare the same request succeeds
    let mut req = tonic::Request::new(pb::BuildSpatiogramRequest {
        frame: Some(pb_frame(&frame)),
    });
    req.set_timeout(Duration::from_secs(30));
    assert_eq!(
        app.grpc
            .build_spatiogram(req)
            .await
            .unwrap()
            .into_inner()
            .spatiogram
            .unwrap()
            .channels
            .len(),
        3
    );
    app.server.shutdown().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn admin_operations_on_both_transports() {
    use landmark_registry::wire::pb::landmark_admin_client::LandmarkAdminClient;
    let app = spawn_app().await;
    let (_, made) = post_json(
        &app,
        "/v1/landmarks",
        json!({"spatiogram": spatiogram_json(&view(3, 0.0, 1)), "robot_id": "r", "sensor_id": "s"}),
    )
    .await;
    let id = made["landmark_id"].as_str().unwrap().to_string();
    let (status, rebuilt) =
        post_json(&app, &format!("/v1/landmarks/{id}/rebuild"), json!(null)).await;
    assert_eq!(status, 200, "{rebuilt}");
    assert_eq!(rebuilt["version"], 2);
    let backup_name = format!("api-test-{}.db", std::process::id());
    let (status, b) = post_json(&app, "/v1/admin/backup", json!({"name": backup_name})).await;
    if crate::support::on_postgres() {
        // backup files are SQLite's: the answer points at pg_dump
        assert_eq!(status, 422, "{b}");
        assert_eq!(b["error"]["details"]["field"], "database", "{b}");
        assert!(
            b["error"]["message"].as_str().unwrap().contains("pg_dump"),
            "{b}"
        );
    } else {
        assert_eq!(status, 200, "{b}");
        let path = std::path::PathBuf::from(b["path"].as_str().unwrap());
        assert!(path.exists());
        assert_eq!(
            post_json(&app, "/v1/admin/backup", json!({"name": backup_name}))
                .await
                .0,
            409,
            "never overwrites"
        );
        std::fs::remove_file(&path).unwrap();
    }
    assert_eq!(
        post_json(&app, "/v1/admin/backup", json!({"name": "../escape.db"}))
            .await
            .0,
        400
    );
    let (status, doc) = get_json(&app, "/v1/admin/export").await;
    assert_eq!(status, 200);
    assert_eq!(doc["landmarks"][0]["landmark_id"], id.as_str());

    // the document imports into another server over gRPC
    let other = spawn_app().await;
    let mut admin = LandmarkAdminClient::connect(format!("http://{}", other.server.grpc_addr))
        .await
        .unwrap();
    let report = admin
        .import(pb::ImportRequest {
            document_json: doc.to_string(),
        })
        .await
        .unwrap()
        .into_inner();
    assert_eq!(report.imported, vec![id.clone()]);
    let exported = admin
        .export(pb::ExportRequest {})
        .await
        .unwrap()
        .into_inner()
        .document_json;
    let again: Value = serde_json::from_str(&exported).unwrap();
    assert_eq!(
        again["landmarks"][0]["aspects"],
        doc["landmarks"][0]["aspects"]
    );
    let err = admin
        .import(pb::ImportRequest {
            document_json: "{\"format\": 1}".into(),
        })
        .await
        .unwrap_err();
    assert_eq!(err.code(), tonic::Code::InvalidArgument);
    other.server.shutdown().await.unwrap();
    app.server.shutdown().await.unwrap();
}

/// `query` without `-k` asks for the server's `default_k` (10), not a number of
/// its own.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn cli_query_defaults_to_the_servers_k() {
    let mut app = spawn_app().await;
    let mut ids = Vec::new();
    for object in 0..12u64 {
        let made = app
            .grpc
            .create_landmark(pb::CreateLandmarkRequest {
                spatiogram: Some(spatiogram_to_pb(&view(object, 0.0, 1))),
                provenance: Some(pb::Provenance {
                    robot_id: "r".into(),
                    sensor_id: "s".into(),
                    ..Default::default()
                }),
                ..Default::default()
            })
            .await
            .unwrap()
            .into_inner();
        ids.push(made.landmark_id);
    }
    let probe = app.dir.path().join("probe.json");
    std::fs::write(&probe, spatiogram_json(&view(3, 20.0, 2)).to_string()).unwrap();
    let server = format!("http://{}", app.server.grpc_addr);
    let rows = |extra: &[&str]| {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_landmark-registry"))
            .args(["query", "--server", &server])
            .args(extra)
            .arg(&probe)
            .env_remove("LANDMARK_API_KEY")
            .output()
            .unwrap();
        let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
        assert!(
            out.status.success(),
            "{stdout}{}",
            String::from_utf8_lossy(&out.stderr)
        );
        stdout
            .lines()
            .filter(|l| ids.iter().any(|id| l.contains(id.as_str())))
            .count()
    };
    assert_eq!(rows(&[]), 10, "the server's default_k");
    assert_eq!(rows(&["-k", "3"]), 3);
    app.server.shutdown().await.unwrap();
}

/// `ingest` run twice on the same frame directory adds nothing the second time
/// (the CLI derives the observation id from the frame's content); `--force`
/// sends it again.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn cli_ingest_twice_adds_nothing_the_second_time() {
    let app = spawn_app().await;
    let (frame, _) = meadow_frame("kiosk", 0.0, Sensor::default()).unwrap();
    let dir = app.dir.path().join("frames").join("kiosk-0");
    std::fs::create_dir_all(&dir).unwrap();
    let meta = frame_meta(&frame, json!({"mode": "create", "label": "kiosk"}));
    std::fs::write(dir.join("meta.json"), meta.to_string()).unwrap();
    std::fs::write(
        dir.join("left.png"),
        png(frame.left.width, frame.left.height, &frame.left.data),
    )
    .unwrap();
    std::fs::write(dir.join("disparity.f32"), disparity_f32(&frame)).unwrap();
    let server = format!("http://{}", app.server.grpc_addr);
    let ingest = |extra: &[&str]| {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_landmark-registry"))
            .args(["ingest", "--server", &server])
            .args(extra)
            .arg(&dir)
            .env_remove("LANDMARK_API_KEY")
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
    };
    let counts = || async { app.server.registry.counts().await.unwrap() };
    ingest(&[]);
    let first = counts().await;
    assert_eq!((first.landmarks, first.aspects), (1, 1));
    ingest(&[]);
    assert_eq!(counts().await, first, "the rerun is a retry: nothing added");
    ingest(&["--force"]);
    let forced = counts().await;
    assert_eq!(
        (forced.landmarks, forced.aspects),
        (2, 2),
        "--force sends it again"
    );
    app.server.shutdown().await.unwrap();
}

/// The API document declares bearer keys, and each operation the role it needs,
/// so the Swagger page can authorise (issue 32, item 3).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_api_document_declares_keys_and_roles() {
    let app = spawn_app().await;
    let (status, doc) = get_json(&app, "/openapi.json").await;
    assert_eq!(status, 200);
    let scheme = &doc["components"]["securitySchemes"]["api_key"];
    assert_eq!(
        (&scheme["type"], &scheme["scheme"]),
        (&json!("http"), &json!("bearer")),
        "{scheme}"
    );
    let merge = &doc["paths"]["/v1/landmarks/{id}/merge"]["post"];
    assert_eq!(merge["security"], json!([{"api_key": []}]), "{merge}");
    assert!(
        merge["description"]
            .as_str()
            .unwrap()
            .contains("role `admin`"),
        "{merge}"
    );
    let query = &doc["paths"]["/v1/query"]["post"];
    assert!(
        query["description"]
            .as_str()
            .unwrap()
            .contains("role `viewer`"),
        "{query}"
    );
    let health = &doc["paths"]["/healthz"]["get"];
    assert!(
        health.get("security").is_none(),
        "open operations need no key: {health}"
    );
    app.server.shutdown().await.unwrap();
}

/// The newest stored events, oldest first, for a page to show before its live
/// feed (issue 32, item 11).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn recent_events_are_the_newest_stored_ones() {
    let app = spawn_app().await;
    for obj in 0..3u64 {
        let (status, _) = post_json(
            &app,
            "/v1/landmarks",
            json!({
            "label": format!("p{obj}"), "spatiogram": spatiogram_json(&view(obj, 0.0, 1)),
            "robot_id": "r1", "sensor_id": "s1"}),
        )
        .await;
        assert_eq!(status, 201);
    }
    let (status, all) = get_json(&app, "/v1/events/recent").await;
    assert_eq!(status, 200, "{all}");
    let (_, two) = get_json(&app, "/v1/events/recent?limit=2").await;
    let seq = |v: &Value| -> Vec<u64> {
        v["events"]
            .as_array()
            .unwrap()
            .iter()
            .map(|e| e["sequence"].as_u64().unwrap())
            .collect()
    };
    let (all, two) = (seq(&all), seq(&two));
    assert_eq!(all.len(), 3);
    assert!(all.windows(2).all(|w| w[0] < w[1]), "oldest first: {all:?}");
    assert_eq!(two, all[1..], "the newest two");
    let (status, e) = get_json(&app, "/v1/events/recent?limit=0").await;
    assert_eq!(
        (status, &e["error"]["details"]["field"]),
        (400, &json!("limit")),
        "{e}"
    );
    app.server.shutdown().await.unwrap();
}
