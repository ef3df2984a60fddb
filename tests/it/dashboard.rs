//! The dashboard's server side: the built-in page and files, `whoami` on both
//! transports, the listing's filters, sorts and cursors, the per-aspect view.
//! (The page itself is driven in a real browser by tests/browser/.)

use landmark_registry::wire::pb;
use serde_json::Value;

use crate::support::{spawn_app, spawn_secured_app, App};

async fn get_raw(app: &App, path: &str, headers: &[(&str, &str)]) -> reqwest::Response {
    let mut req = app.http.get(format!("{}{path}", app.base));
    for (k, v) in headers {
        req = req.header(*k, *v);
    }
    req.send().await.unwrap()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_page_and_its_files_come_from_the_binary_with_their_types() {
    let app = spawn_secured_app().await;
    let viewer = app.keys().viewer.clone();
    // No key needed for the assets, even with auth on; they carry no data.
    let page = get_raw(&app, "/", &[]).await;
    assert_eq!(page.status(), 200);
    let h = page.headers().clone();
    assert_eq!(h["content-type"], "text/html; charset=utf-8");
    let csp = h["content-security-policy"].to_str().unwrap();
    assert!(
        csp.contains("default-src 'self'") && csp.contains("img-src 'self' blob:"),
        "{csp}"
    );
    assert_eq!(h["x-content-type-options"], "nosniff");
    let html = page.text().await.unwrap();
    assert!(html.contains(r#"<script type="module" src="/dashboard/app.js">"#));
    for (file, kind) in [
        ("app.js", "text/javascript; charset=utf-8"),
        ("plots.js", "text/javascript; charset=utf-8"),
        ("style.css", "text/css; charset=utf-8"),
        ("favicon.svg", "image/svg+xml"),
    ] {
        let r = get_raw(&app, &format!("/dashboard/{file}"), &[]).await;
        assert_eq!(r.status(), 200, "{file}");
        assert_eq!(r.headers()["content-type"], kind, "{file}");
        let tag = r.headers()["etag"].to_str().unwrap().to_string();
        assert!(!r.bytes().await.unwrap().is_empty());
        // a reload costs a 304
        let again = get_raw(
            &app,
            &format!("/dashboard/{file}"),
            &[("if-none-match", &tag)],
        )
        .await;
        assert_eq!(again.status(), 304, "{file}");
    }
    for missing in [
        "/dashboard/nope.js",
        "/dashboard/..%2FCargo.toml",
        "/dashboard/",
    ] {
        let r = get_raw(&app, missing, &[]).await;
        assert_eq!(r.status(), 404, "{missing}");
    }
    let r = get_raw(&app, "/dashboard/nope.js", &[]).await;
    let body: Value = r.json().await.unwrap();
    assert_eq!(body["error"]["code"], "not_found");
    // …while the API the page calls needs the key.
    let (status, _) = app.rest("GET", "/v1/landmarks", None, None).await;
    assert_eq!(status, 401);
    let (status, _) = app.rest("GET", "/v1/landmarks", Some(&viewer), None).await;
    assert_eq!(status, 200);
    app.server.shutdown().await.unwrap();
}

/// The interactive API page: Swagger UI from the binary over this server's own
/// document, served without a key like the dashboard, its licence with it.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_api_page_and_its_files_come_from_the_binary() {
    let app = spawn_secured_app().await;
    let page = get_raw(&app, "/docs", &[]).await;
    assert_eq!(page.status(), 200);
    let h = page.headers().clone();
    assert_eq!(h["content-type"], "text/html; charset=utf-8");
    let csp = h["content-security-policy"].to_str().unwrap();
    assert!(
        csp.contains("default-src 'self'") && csp.contains("script-src 'self';"),
        "nothing from elsewhere: {csp}"
    );
    let html = page.text().await.unwrap();
    for script in ["/docs/swagger-ui-bundle.js", "/docs/init.js"] {
        assert!(
            html.contains(&format!(r#"<script src="{script}">"#)),
            "{html}"
        );
    }
    assert!(html.contains(r#"href="/docs/swagger-ui.css""#));
    let init = get_raw(&app, "/docs/init.js", &[])
        .await
        .text()
        .await
        .unwrap();
    assert!(init.contains(r#"url: "/openapi.json""#), "{init}");
    assert!(
        init.contains("validatorUrl: null"),
        "no online validator: {init}"
    );
    for (file, kind, needle) in [
        (
            "swagger-ui-bundle.js",
            "text/javascript; charset=utf-8",
            "SwaggerUIBundle",
        ),
        ("swagger-ui.css", "text/css; charset=utf-8", ".swagger-ui"),
        ("LICENSE", "text/plain; charset=utf-8", "Apache License"),
        ("NOTICE", "text/plain; charset=utf-8", "swagger-ui"),
    ] {
        let r = get_raw(&app, &format!("/docs/{file}"), &[]).await;
        assert_eq!(r.status(), 200, "{file}");
        assert_eq!(r.headers()["content-type"], kind, "{file}");
        assert!(r.text().await.unwrap().contains(needle), "{file}");
    }
    // the document it shows is served without a key too
    assert_eq!(get_raw(&app, "/openapi.json", &[]).await.status(), 200);
    let r = get_raw(&app, "/docs/nope.js", &[]).await;
    assert_eq!(r.status(), 404);
    let body: Value = r.json().await.unwrap();
    assert_eq!(body["error"]["code"], "not_found");
    app.server.shutdown().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn whoami_tells_the_role_on_both_transports() {
    // Without keys: a loopback caller is admin and auth is off.
    let open = spawn_app().await;
    let (status, me) = open.rest("GET", "/v1/auth/whoami", None, None).await;
    assert_eq!(status, 200, "{me}");
    assert_eq!(me["role"], "admin");
    assert!(me["key_id"].is_null() && me["robot_id"].is_null());
    assert_eq!(me["auth_required"], false);
    let grpc = open
        .grpc_as(None)
        .await
        .1
        .who_am_i(pb::WhoAmIRequest {})
        .await
        .unwrap()
        .into_inner();
    assert_eq!((grpc.role.as_str(), grpc.auth_required), ("admin", false));
    open.server.shutdown().await.unwrap();

    let app = spawn_secured_app().await;
    let keys = [app.keys().viewer.clone(), app.keys().robot.clone()];
    let (status, me) = app.rest("GET", "/v1/auth/whoami", None, None).await;
    assert_eq!(status, 401, "{me}");
    let (status, me) = app
        .rest("GET", "/v1/auth/whoami", Some(&keys[0]), None)
        .await;
    assert_eq!(status, 200);
    assert_eq!(me["role"], "viewer");
    assert_eq!(me["auth_required"], true);
    let key_id = keys[0].split('_').nth(1).unwrap();
    assert_eq!(me["key_id"], key_id);
    let (_, me) = app
        .rest("GET", "/v1/auth/whoami", Some(&keys[1]), None)
        .await;
    assert_eq!(
        (me["role"].as_str(), me["robot_id"].as_str()),
        (Some("robot"), Some("robot_a"))
    );
    let grpc = app
        .grpc_as(Some(&keys[1]))
        .await
        .1
        .who_am_i(pb::WhoAmIRequest {})
        .await
        .unwrap()
        .into_inner();
    assert_eq!(
        grpc,
        pb::WhoAmIResponse {
            role: "robot".into(),
            key_id: me["key_id"].as_str().unwrap().into(),
            robot_id: "robot_a".into(),
            auth_required: true,
        }
    );
    let refused = app
        .grpc_as(None)
        .await
        .1
        .who_am_i(pb::WhoAmIRequest {})
        .await
        .unwrap_err();
    assert_eq!(refused.code(), tonic::Code::Unauthenticated);
    app.server.shutdown().await.unwrap();
}

fn landmark_body(label: &str, robot: &str, sensor: &str, seed: u64) -> Value {
    serde_json::json!({
        "label": label,
        "spatiogram": crate::api::spatiogram_json(&synth::random::single_gaussian(seed, 8)),
        "robot_id": robot, "sensor_id": sensor,
    })
}

/// Every id of a listing, page by page (`limit` per page), and the summaries.
async fn walk(app: &App, query: &str, limit: u32) -> Vec<Value> {
    let mut out = Vec::new();
    let mut cursor: Option<String> = None;
    loop {
        let mut path = format!("/v1/landmarks?limit={limit}&{query}");
        if let Some(c) = &cursor {
            path.push_str(&format!("&cursor={c}"));
        }
        let (status, page) = app.rest("GET", &path, None, None).await;
        assert_eq!(status, 200, "{path}: {page}");
        out.extend(page["landmarks"].as_array().unwrap().iter().cloned());
        match page["next_cursor"].as_str() {
            Some(c) => cursor = Some(c.to_string()),
            None => return out,
        }
    }
}

fn ms(t: &Value) -> i64 {
    landmark_registry::domain::parse_time(t.as_str().unwrap()).unwrap()
}

fn ids(rows: &[Value]) -> Vec<String> {
    rows.iter()
        .map(|r| r["landmark_id"].as_str().unwrap().to_string())
        .collect()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn listing_filters_sorts_and_pages_on_both_transports() {
    let mut app = spawn_app().await;
    let labels = [
        "Beacon", "bench", "cairn", "Kiosk", "kiosk b", "signpost", "",
    ];
    let mut made = Vec::new();
    for (i, label) in labels.iter().enumerate() {
        let robot = if i % 2 == 0 { "robot_a" } else { "robot_b" };
        let body = landmark_body(label, robot, &format!("{robot}-stereo"), i as u64);
        let (status, r) = app.rest("POST", "/v1/landmarks", None, Some(body)).await;
        assert_eq!(status, 201, "{r}");
        made.push(r["landmark_id"].as_str().unwrap().to_string());
    }
    // more aspects, from another robot and sensor, on some of them
    for (k, id) in made.iter().enumerate().filter(|(k, _)| k % 3 == 0) {
        for extra in 0..(k % 2 + 1) {
            let mut body = landmark_body("", "robot_c", "robot_c-mono", 100 + k as u64);
            body.as_object_mut().unwrap().remove("label");
            body["view_yaw_deg"] = (90.0 * (extra + 1) as f64).into();
            let (status, r) = app
                .rest(
                    "POST",
                    &format!("/v1/landmarks/{id}/aspects"),
                    None,
                    Some(body),
                )
                .await;
            assert_eq!(status, 200, "{r}");
        }
    }
    let all = walk(&app, "", 100).await;
    assert_eq!(ids(&all), made, "the default order is creation order");
    let first = &all[0];
    assert_eq!(first["robots"], serde_json::json!(["robot_a", "robot_c"]));
    assert_eq!(
        first["sensors"],
        serde_json::json!(["robot_a-stereo", "robot_c-mono"])
    );
    assert!(first["created_at"].as_str().unwrap().ends_with('Z'));
    let (_, one) = app
        .rest("GET", &format!("/v1/landmarks/{}", made[0]), None, None)
        .await;
    assert_eq!(one["robots"], first["robots"]);

    // Every sort, both directions, paged by 2: the same rows in the order the
    // sort key (then the id) gives.
    for sort in ["updated_at", "created_at", "label", "aspects"] {
        for order in ["asc", "desc"] {
            let key = |r: &Value| -> (String, String) {
                let k = match sort {
                    "label" => r["label"].as_str().unwrap().to_ascii_lowercase(),
                    "aspects" => format!("{:08}", r["aspects"].as_u64().unwrap()),
                    other => format!("{:020}", ms(&r[other])),
                };
                (k, r["landmark_id"].as_str().unwrap().to_string())
            };
            let mut want = all.clone();
            want.sort_by_key(key);
            if order == "desc" {
                want.reverse();
            }
            let got = walk(&app, &format!("sort={sort}&order={order}"), 2).await;
            assert_eq!(ids(&got), ids(&want), "sort={sort} order={order}");
        }
    }

    // A change while paging: rows that did not change appear exactly once.
    let (_, page) = app
        .rest(
            "GET",
            "/v1/landmarks?limit=3&sort=updated_at&order=desc",
            None,
            None,
        )
        .await;
    let seen_first = ids(page["landmarks"].as_array().unwrap());
    let moved = all
        .iter()
        .map(|r| r["landmark_id"].as_str().unwrap())
        .find(|id| !seen_first.iter().any(|s| s == id))
        .unwrap()
        .to_string();
    let mut body = landmark_body("", "robot_a", "robot_a-stereo", 77);
    body.as_object_mut().unwrap().remove("label");
    let (status, _) = app
        .rest(
            "POST",
            &format!("/v1/landmarks/{moved}/aspects"),
            None,
            Some(body),
        )
        .await;
    assert_eq!(status, 200);
    let mut rest = Vec::new();
    let mut cursor = page["next_cursor"].as_str().map(str::to_string);
    while let Some(c) = cursor {
        let (_, p) = app
            .rest(
                "GET",
                &format!("/v1/landmarks?limit=3&sort=updated_at&order=desc&cursor={c}"),
                None,
                None,
            )
            .await;
        rest.extend(ids(p["landmarks"].as_array().unwrap()));
        cursor = p["next_cursor"].as_str().map(str::to_string);
    }
    let mut seen: Vec<String> = seen_first.iter().chain(&rest).cloned().collect();
    seen.sort();
    seen.dedup();
    assert_eq!(seen.len(), seen_first.len() + rest.len(), "no row twice");
    for id in made.iter().filter(|id| **id != moved) {
        assert!(seen.contains(id), "{id} was skipped");
    }

    // Filters.
    let with = |robot: &str| -> Vec<String> {
        all.iter()
            .filter(|r| r["robots"].as_array().unwrap().iter().any(|x| x == robot))
            .map(|r| r["landmark_id"].as_str().unwrap().to_string())
            .collect()
    };
    assert_eq!(
        ids(&walk(&app, "robot_id=robot_c", 2).await),
        with("robot_c")
    );
    assert_eq!(
        ids(&walk(&app, "sensor_id=robot_b-stereo", 2).await),
        with("robot_b")
    );
    // robot and sensor must match in the same aspect
    assert!(walk(&app, "robot_id=robot_a&sensor_id=robot_c-mono", 2)
        .await
        .is_empty());
    assert_eq!(
        walk(&app, "robot_id=robot_c&sensor_id=robot_c-mono", 2)
            .await
            .len(),
        with("robot_c").len()
    );
    let kiosks = walk(&app, "label=KIOSK&sort=label", 5).await;
    let names: Vec<&str> = kiosks
        .iter()
        .map(|r| r["label"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["Kiosk", "kiosk b"]);
    assert_eq!(walk(&app, "label=kiosk%20b", 5).await.len(), 1, "decoded");
    let latest = walk(&app, "sort=updated_at&order=desc", 100).await;
    let cut = latest[2]["updated_at"].as_str().unwrap().to_string();
    let cut_ms = ms(&latest[2]["updated_at"]);
    let enc = |t: &str| t.replace(':', "%3A").replace('+', "%2B");
    let newer = walk(&app, &format!("since={}", enc(&cut)), 100).await;
    assert!(newer.iter().all(|r| ms(&r["updated_at"]) >= cut_ms));
    assert!(
        newer.len() >= 3 && newer.len() < latest.len(),
        "{}",
        newer.len()
    );
    let older = walk(&app, &format!("until={}", enc(&cut)), 100).await;
    assert!(older.iter().all(|r| ms(&r["updated_at"]) <= cut_ms));

    // Bad parameters are named.
    let (_, sorted) = app
        .rest("GET", "/v1/landmarks?limit=2&sort=label", None, None)
        .await;
    let label_cursor = sorted["next_cursor"].as_str().unwrap().to_string();
    for (query, field) in [
        ("sort=size", "sort"),
        ("order=up", "order"),
        ("since=yesterday", "since"),
        (
            "since=2026-12-02T00:00:00Z&until=2026-12-01T00:00:00Z",
            "until",
        ),
        ("robot_id=no%20spaces", "robot_id"),
        ("cursor=zz", "cursor"),
        ("cursor=6869", "cursor"),
        (
            &format!("cursor={label_cursor}&sort=aspects") as &str,
            "cursor",
        ),
        ("colour=red", "colour"),
        ("limit=0", "limit"),
    ] {
        let (status, e) = app
            .rest("GET", &format!("/v1/landmarks?{query}"), None, None)
            .await;
        assert_eq!(status, 400, "{query}: {e}");
        assert_eq!(e["error"]["details"]["field"], field, "{query}: {e}");
    }

    // gRPC: the same filters and sort, the same rows, the new summary fields.
    let request = |cursor: String| pb::ListLandmarksRequest {
        limit: 2,
        cursor,
        robot_id: "robot_c".into(),
        sort: "label".into(),
        order: "desc".into(),
        ..Default::default()
    };
    let mut grpc_ids = Vec::new();
    let mut cursor = String::new();
    loop {
        let page = app
            .grpc
            .list_landmarks(request(cursor))
            .await
            .unwrap()
            .into_inner();
        for l in &page.landmarks {
            assert!(l.robots.contains(&"robot_c".to_string()) && !l.created_at.is_empty());
        }
        grpc_ids.extend(page.landmarks.into_iter().map(|l| l.landmark_id));
        if page.next_cursor.is_empty() {
            break;
        }
        cursor = page.next_cursor;
    }
    assert_eq!(
        grpc_ids,
        ids(&walk(&app, "robot_id=robot_c&sort=label&order=desc", 3).await)
    );
    let bad = app
        .grpc
        .list_landmarks(pb::ListLandmarksRequest {
            sort: "size".into(),
            ..Default::default()
        })
        .await
        .unwrap_err();
    assert_eq!(bad.code(), tonic::Code::InvalidArgument);
    assert!(bad.message().starts_with("sort:"), "{}", bad.message());
    app.server.shutdown().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn one_aspect_with_its_spatiogram_and_pictures_on_both_transports() {
    let mut app = spawn_app().await;
    let (_, made) = app
        .rest(
            "POST",
            "/v1/landmarks",
            None,
            Some(landmark_body("cairn", "robot_a", "cam", 1)),
        )
        .await;
    let id = made["landmark_id"].as_str().unwrap().to_string();
    let mut second = landmark_body("", "robot_b", "cam2", 2);
    second.as_object_mut().unwrap().remove("label");
    second["view_yaw_deg"] = 90.0.into();
    let (_, added) = app
        .rest(
            "POST",
            &format!("/v1/landmarks/{id}/aspects"),
            None,
            Some(second.clone()),
        )
        .await;
    let aspect_id = added["aspect_id"].as_str().unwrap().to_string();

    let (status, a) = app
        .rest(
            "GET",
            &format!("/v1/landmarks/{id}/aspects/{aspect_id}"),
            None,
            None,
        )
        .await;
    assert_eq!(status, 200, "{a}");
    assert_eq!(a["aspect_id"], aspect_id.as_str());
    assert_eq!(
        (a["robot_id"].as_str(), a["view_yaw_deg"].as_f64()),
        (Some("robot_b"), Some(90.0))
    );
    // its own spatiogram, as it was sent (not the fused entry)
    assert_eq!(a["spatiogram"], second["spatiogram"]);
    let (_, listed) = app
        .rest("GET", &format!("/v1/landmarks/{id}/aspects"), None, None)
        .await;
    let row = listed["aspects"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["aspect_id"] == aspect_id.as_str())
        .unwrap()
        .clone();
    let mut without = a.clone();
    without.as_object_mut().unwrap().remove("spatiogram");
    assert_eq!(
        without, row,
        "the detail is the listing's row plus the spatiogram"
    );

    let svg = app
        .http
        .get(format!(
            "{}/v1/landmarks/{id}/aspects/{aspect_id}/spatiogram.svg?plane=xz",
            app.base
        ))
        .send()
        .await
        .unwrap();
    assert_eq!(svg.status(), 200);
    assert_eq!(svg.headers()["content-type"], "image/svg+xml");
    let text = svg.text().await.unwrap();
    assert!(
        text.contains("cairn: aspect of robot_b at 90"),
        "{}",
        &text[..400.min(text.len())]
    );
    assert!(text.contains("<ellipse"));

    for (path, status, field) in [
        (format!("/v1/landmarks/{id}/aspects/nope"), 404, None),
        (format!("/v1/landmarks/nope/aspects/{aspect_id}"), 404, None),
        (
            format!("/v1/landmarks/{id}/aspects/bad%20id"),
            400,
            Some("aspect_id"),
        ),
        (
            format!("/v1/landmarks/{id}/aspects/{aspect_id}/spatiogram.svg?plane=up"),
            400,
            Some("plane"),
        ),
    ] {
        let (got, e) = app.rest("GET", &path, None, None).await;
        assert_eq!(got, status, "{path}: {e}");
        if let Some(f) = field {
            assert_eq!(e["error"]["details"]["field"], f, "{path}");
        }
    }
    // An aspect of another landmark is not found under this one.
    let (_, other) = app
        .rest(
            "POST",
            "/v1/landmarks",
            None,
            Some(landmark_body("other", "robot_a", "cam", 3)),
        )
        .await;
    let (got, _) = app
        .rest(
            "GET",
            &format!(
                "/v1/landmarks/{}/aspects/{aspect_id}",
                other["landmark_id"].as_str().unwrap()
            ),
            None,
            None,
        )
        .await;
    assert_eq!(got, 404);

    let g = app
        .grpc
        .get_aspect(pb::GetAspectRequest {
            landmark_id: id.clone(),
            aspect_id: aspect_id.clone(),
        })
        .await
        .unwrap()
        .into_inner();
    assert_eq!(g.robot_id, "robot_b");
    assert_eq!(
        serde_json::to_value(g.spatiogram.unwrap()).unwrap(),
        second["spatiogram"]
    );
    let missing = app
        .grpc
        .get_aspect(pb::GetAspectRequest {
            landmark_id: id,
            aspect_id: "nope".into(),
        })
        .await
        .unwrap_err();
    assert_eq!(missing.code(), tonic::Code::NotFound);
    app.server.shutdown().await.unwrap();
}
