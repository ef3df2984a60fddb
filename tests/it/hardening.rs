//! Hardening: the caller is checked before the body is read, browsers on other
//! sites are kept out, and the smaller items of the outside probe (issue 14).

use std::time::Duration;

use serde_json::{json, Value};
use tokio::io::{AsyncReadExt, AsyncWriteExt};

use crate::support::{spawn_app, spawn_app_configured, spawn_secured_app, App};

/// A route's path with its parameters filled in.
fn concrete(path: &str) -> String {
    path.replace("{id}", "no-such-id")
        .replace("{aspect_id}", "no-such-aspect")
        .replace("{file}", "app.js")
}

async fn raw(
    app: &App,
    method: &str,
    path: &str,
    headers: &[(&str, &str)],
    body: Vec<u8>,
) -> (u16, Value) {
    let method = reqwest::Method::from_bytes(method.as_bytes()).unwrap();
    let mut req = app
        .http
        .request(method, format!("{}{path}", app.base))
        .body(body);
    for (k, v) in headers {
        req = req.header(*k, *v);
    }
    let r = req.send().await.unwrap();
    let status = r.status().as_u16();
    let text = r.text().await.unwrap();
    (
        status,
        serde_json::from_str(&text).unwrap_or(Value::String(text)),
    )
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_rest_route_checks_the_caller_before_the_body() {
    let app = spawn_secured_app().await;
    let viewer = app.keys().viewer.clone();
    let junk = json!({"x": 1});
    let mut checked = 0;
    for (method, path, operation) in landmark_registry::api::http::operations() {
        let Some(needed) = operation.required_role() else {
            continue;
        };
        let path = concrete(path);
        let m = method.to_uppercase();
        // no key: 401, whatever the body says
        let (status, e) = app.rest(&m, &path, None, Some(junk.clone())).await;
        assert_eq!(status, 401, "{m} {path}: {e}");
        assert_eq!(e["error"]["code"], "unauthenticated", "{m} {path}");
        // a viewer on a robot or admin operation: 403 before the body
        // (the status only: the feed's body never ends)
        let status = app
            .http
            .request(
                reqwest::Method::from_bytes(m.as_bytes()).unwrap(),
                format!("{}{path}", app.base),
            )
            .bearer_auth(&viewer)
            .json(&junk)
            .send()
            .await
            .unwrap()
            .status()
            .as_u16();
        if needed > landmark_registry::auth::Role::Viewer {
            assert_eq!(status, 403, "{m} {path}");
        } else {
            assert!(status != 401 && status != 403, "{m} {path}: {status}");
        }
        checked += 1;
    }
    assert!(checked >= 24, "{checked} routes");
    // The issue's case: an import with junk.
    let (status, _) = app
        .rest("POST", "/v1/admin/import", None, Some(junk.clone()))
        .await;
    assert_eq!(status, 401);
    let (status, _) = app
        .rest("POST", "/v1/admin/import", Some(&viewer), Some(junk))
        .await;
    assert_eq!(status, 403);

    // A 30 MiB import announced but not sent: refused from the headers alone.
    let mut tcp = tokio::net::TcpStream::connect(app.server.http_addr)
        .await
        .unwrap();
    let head = format!(
        "POST /v1/admin/import HTTP/1.1\r\nhost: 127.0.0.1\r\ncontent-type: application/json\r\n\
         authorization: Bearer {viewer}\r\ncontent-length: {}\r\n\r\n",
        30 << 20
    );
    tcp.write_all(head.as_bytes()).await.unwrap();
    let mut answer = vec![0u8; 4096];
    let n = tokio::time::timeout(Duration::from_secs(30), tcp.read(&mut answer))
        .await
        .expect("an answer without the body")
        .unwrap();
    let text = String::from_utf8_lossy(&answer[..n]);
    assert!(text.starts_with("HTTP/1.1 403"), "{text}");
    drop(tcp);
    app.server.shutdown().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn json_routes_take_json_only() {
    let app = spawn_app().await;
    let body = json!({"label": "x", "robot_id": "r", "sensor_id": "s",
        "spatiogram": crate::api::spatiogram_json(&synth::random::single_gaussian(1, 8))})
    .to_string()
    .into_bytes();
    for ctype in [
        Some("text/plain"),
        Some("application/x-www-form-urlencoded"),
        Some("multipart/form-data; boundary=x"),
        None,
    ] {
        let headers: Vec<(&str, &str)> = ctype.iter().map(|c| ("content-type", *c)).collect();
        let (status, e) = raw(&app, "POST", "/v1/landmarks", &headers, body.clone()).await;
        assert_eq!(status, 415, "{ctype:?}: {e}");
        assert_eq!(e["error"]["details"]["field"], "content-type");
    }
    let (status, e) = raw(
        &app,
        "POST",
        "/v1/landmarks",
        &[("content-type", "application/json; charset=utf-8")],
        body.clone(),
    )
    .await;
    assert_eq!(status, 201, "{e}");
    // a frame route takes multipart only
    let (status, e) = raw(
        &app,
        "POST",
        "/v1/frames",
        &[("content-type", "application/json")],
        b"{}".to_vec(),
    )
    .await;
    assert_eq!(status, 415, "{e}");
    // a query is JSON or multipart
    let (status, _) = raw(
        &app,
        "POST",
        "/v1/query",
        &[("content-type", "text/plain")],
        b"{}".to_vec(),
    )
    .await;
    assert_eq!(status, 415);
    app.server.shutdown().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn browsers_on_other_sites_are_kept_out() {
    // The issue's case: a keyless loopback server, a page on evil.example posting
    // an admin key as text/plain.
    let app = spawn_app().await;
    let key = json!({"name": "x", "role": "admin"})
        .to_string()
        .into_bytes();
    let evil = [
        ("content-type", "text/plain"),
        ("origin", "http://evil.example"),
    ];
    let (status, e) = raw(&app, "POST", "/v1/admin/keys", &evil, key.clone()).await;
    assert_eq!(status, 403, "{e}");
    assert!(
        e["error"]["message"]
            .as_str()
            .unwrap()
            .starts_with("origin:"),
        "{e}"
    );
    assert_eq!(e["error"]["details"]["field"], "origin", "{e}");
    let evil_json = [
        ("content-type", "application/json"),
        ("origin", "http://evil.example"),
    ];
    let (status, _) = raw(&app, "POST", "/v1/admin/keys", &evil_json, key.clone()).await;
    assert_eq!(status, 403);
    let (status, _) = raw(
        &app,
        "DELETE",
        "/v1/landmarks/x",
        &[("origin", "null")],
        Vec::new(),
    )
    .await;
    assert_eq!(status, 403, "a sandboxed page");
    // reading is CORS's business: answered, without an allow-origin header
    let r = app
        .http
        .get(format!("{}/v1/landmarks", app.base))
        .header("origin", "http://evil.example")
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 200);
    assert!(r.headers().get("access-control-allow-origin").is_none());
    // the server's own page (the dashboard) may
    let own = format!("http://{}", app.server.http_addr);
    let headers = [
        ("content-type", "application/json"),
        ("origin", own.as_str()),
    ];
    let (status, e) = raw(
        &app,
        "POST",
        "/v1/compare",
        &headers,
        json!({"a": {"landmark_id": "x"}, "b": {"landmark_id": "y"}})
            .to_string()
            .into_bytes(),
    )
    .await;
    assert_eq!(status, 404, "passes the origin check: {e}");
    // a name that is not this server's (DNS rebinding): refused; IPs and localhost pass
    let (status, e) = raw(
        &app,
        "GET",
        "/v1/landmarks",
        &[("host", "evil.example:8080")],
        Vec::new(),
    )
    .await;
    assert_eq!(status, 400, "{e}");
    assert_eq!(e["error"]["details"]["field"], "host");
    for host in [
        "localhost",
        "localhost:1234",
        "dash.localhost",
        "127.0.0.1:9",
        "[::1]:8080",
    ] {
        let (status, e) = raw(&app, "GET", "/healthz", &[("host", host)], Vec::new()).await;
        assert_eq!(status, 200, "{host}: {e}");
    }
    // …and no key is made by any of this
    let (_, keys) = app.rest("GET", "/v1/admin/keys", None, None).await;
    assert_eq!(keys["keys"], json!([]));
    app.server.shutdown().await.unwrap();

    // Configured: the names and origins of a deployment.
    let app = spawn_app_configured(|c| {
        c.http.allowed_hosts = vec!["basestation.lan".into()];
        c.http.cors_origins = vec!["https://ops.example".into()];
    })
    .await;
    let (status, _) = raw(
        &app,
        "GET",
        "/healthz",
        &[("host", "basestation.lan:8080")],
        Vec::new(),
    )
    .await;
    assert_eq!(status, 200);
    let (status, _) = raw(
        &app,
        "GET",
        "/healthz",
        &[("host", "localhost")],
        Vec::new(),
    )
    .await;
    assert_eq!(status, 400, "the list replaces the default");
    let headers = [
        ("content-type", "application/json"),
        ("origin", "https://ops.example"),
    ];
    let (status, e) = raw(&app, "POST", "/v1/admin/keys", &headers, key).await;
    assert_eq!(status, 201, "a configured CORS origin may: {e}");
    app.server.shutdown().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bearer_in_any_case_on_both_transports_and_no_bare_keys_in_authorization() {
    let app = spawn_secured_app().await;
    let viewer = app.keys().viewer.clone();
    for scheme in ["Bearer", "bearer", "BEARER"] {
        let (status, e) = raw(
            &app,
            "GET",
            "/v1/landmarks",
            &[("authorization", &format!("{scheme} {viewer}"))],
            Vec::new(),
        )
        .await;
        assert_eq!(status, 200, "{scheme}: {e}");
        let mut req =
            tonic::Request::new(landmark_registry::wire::pb::ListLandmarksRequest::default());
        req.metadata_mut().insert(
            "authorization",
            format!("{scheme} {viewer}").parse().unwrap(),
        );
        app.grpc.clone().list_landmarks(req).await.unwrap();
    }
    // a bare key where a scheme belongs: refused, saying what to send
    let (status, e) = raw(
        &app,
        "GET",
        "/v1/landmarks",
        &[("authorization", &viewer)],
        Vec::new(),
    )
    .await;
    assert_eq!(status, 401);
    assert!(
        e["error"]["message"].as_str().unwrap().contains("Bearer"),
        "{e}"
    );
    let mut req = tonic::Request::new(landmark_registry::wire::pb::ListLandmarksRequest::default());
    req.metadata_mut()
        .insert("authorization", viewer.parse().unwrap());
    let refused = app.grpc.clone().list_landmarks(req).await.unwrap_err();
    assert_eq!(refused.code(), tonic::Code::Unauthenticated);
    // …and x-api-key carries it bare
    let (status, _) = raw(
        &app,
        "GET",
        "/v1/landmarks",
        &[("x-api-key", &viewer)],
        Vec::new(),
    )
    .await;
    assert_eq!(status, 200);
    app.server.shutdown().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_robot_key_supplies_the_robot_id_on_rest_writes() {
    let app = spawn_secured_app().await;
    let (robot, admin) = (app.keys().robot.clone(), app.keys().admin.clone());
    let sp = crate::api::spatiogram_json(&synth::random::single_gaussian(5, 8));
    let (status, made) = app
        .rest(
            "POST",
            "/v1/landmarks",
            Some(&robot),
            Some(json!({"label": "cairn", "sensor_id": "s", "spatiogram": sp})),
        )
        .await;
    assert_eq!(status, 201, "{made}");
    let id = made["landmark_id"].as_str().unwrap().to_string();
    let (status, added) = app
        .rest(
            "POST",
            &format!("/v1/landmarks/{id}/aspects"),
            Some(&robot),
            Some(json!({"sensor_id": "s", "spatiogram": sp, "view_yaw_deg": 90.0})),
        )
        .await;
    assert_eq!(status, 200, "{added}");
    let (_, aspects) = app
        .rest(
            "GET",
            &format!("/v1/landmarks/{id}/aspects"),
            Some(&robot),
            None,
        )
        .await;
    let robots: Vec<&str> = aspects["aspects"]
        .as_array()
        .unwrap()
        .iter()
        .map(|a| a["robot_id"].as_str().unwrap())
        .collect();
    assert_eq!(robots, ["robot_a", "robot_a"]);
    // a key that is no robot's must say whose observation it is
    let (status, e) = app
        .rest(
            "POST",
            "/v1/landmarks",
            Some(&admin),
            Some(json!({"sensor_id": "s", "spatiogram": sp})),
        )
        .await;
    assert_eq!(status, 400, "{e}");
    assert_eq!(e["error"]["details"]["field"], "robot_id");
    app.server.shutdown().await.unwrap();
}

#[test]
fn certs_keep_private_keys_private_and_expire() {
    use std::os::unix::fs::PermissionsExt;
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("certs");
    let made =
        landmark_registry::api::tls::generate(&out, &["localhost".into()], &["rover-1".into()], 30)
            .unwrap();
    for key in [made.server_key.clone(), made.client_certs[0].1.clone()] {
        let mode = std::fs::metadata(&key).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode, 0o600, "{}", key.display());
    }
    let mode = std::fs::metadata(&made.ca_cert)
        .unwrap()
        .permissions()
        .mode()
        & 0o777;
    assert_eq!(mode & 0o600, 0o600, "certificates stay readable");
    let days_left = |path: &std::path::Path| {
        let pem = std::fs::read(path).unwrap();
        let (_, pem) = x509_parser::pem::parse_x509_pem(&pem).unwrap();
        let cert = pem.parse_x509().unwrap();
        let v = cert.validity();
        let now = x509_parser::time::ASN1Time::now();
        (
            (v.not_after.timestamp() - now.timestamp()) / 86_400,
            (now.timestamp() - v.not_before.timestamp()) / 3_600,
        )
    };
    let (left, since_h) = days_left(&made.server_cert);
    assert!((29..=30).contains(&left), "server: {left} days");
    assert!(
        (23..=25).contains(&since_h),
        "valid from a day ago: {since_h} h"
    );
    assert!((29..=30).contains(&days_left(&made.client_certs[0].0).0));
    let (ca_left, _) = days_left(&made.ca_cert);
    assert!(
        (5 * 365 - 1..=5 * 365).contains(&ca_left),
        "CA: {ca_left} days"
    );
    // a second run over the same directory narrows what it overwrites too
    std::fs::set_permissions(&made.server_key, std::fs::Permissions::from_mode(0o644)).unwrap();
    landmark_registry::api::tls::generate(&out, &["localhost".into()], &[], 30).unwrap();
    assert_eq!(
        std::fs::metadata(&made.server_key)
            .unwrap()
            .permissions()
            .mode()
            & 0o777,
        0o600
    );
    assert!(landmark_registry::api::tls::generate(&out, &[], &[], 0).is_err());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_oversized_message_is_resource_exhausted_on_grpc_like_413_on_rest() {
    let app = crate::support::spawn_app_configured(|c| c.http.max_request_bytes = 1 << 20).await;
    let big = vec![7u8; 2 << 20];
    // The server answers 413 and closes while the client may still be uploading:
    // the client then sometimes sees the reset before the answer. Ask again.
    let mut answered = None;
    for _ in 0..5 {
        let form = reqwest::multipart::Form::new()
            .part("left", reqwest::multipart::Part::bytes(big.clone()))
            .text("meta", "{}");
        let sent = app
            .http
            .post(format!("{}/v1/spatiograms", app.base))
            .multipart(form)
            .send()
            .await;
        if let Ok(r) = sent {
            answered = Some(r.status());
            break;
        }
    }
    assert_eq!(answered, Some(reqwest::StatusCode::PAYLOAD_TOO_LARGE));
    let e = app
        .grpc
        .clone()
        .build_spatiogram(landmark_registry::wire::pb::BuildSpatiogramRequest {
            frame: Some(landmark_registry::wire::pb::Frame {
                left: big,
                ..Default::default()
            }),
        })
        .await
        .unwrap_err();
    assert_eq!(e.code(), tonic::Code::ResourceExhausted, "{e:?}");
    assert!(e.message().contains("too large"), "{}", e.message());
    app.server.shutdown().await.unwrap();
}

/// Everything an SSE response sends until it ends (within `limit`).
async fn read_to_end(resp: reqwest::Response, limit: Duration) -> String {
    use futures_util::StreamExt;
    let mut body = resp.bytes_stream();
    let mut text = String::new();
    let deadline = tokio::time::Instant::now() + limit;
    loop {
        match tokio::time::timeout_at(deadline, body.next()).await {
            Ok(Some(Ok(chunk))) => text.push_str(&String::from_utf8_lossy(&chunk)),
            Ok(Some(Err(_))) | Ok(None) => return text,
            Err(_) => panic!("the feed did not end within {limit:?}; so far: {text}"),
        }
    }
}

async fn open_sse(app: &App, key: &str) -> reqwest::Response {
    let r = app
        .http
        .get(format!("{}/v1/events", app.base))
        .bearer_auth(key)
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 200);
    r
}

/// A key revoked behind the server's back (another replica, `keys revoke --db`)
/// gets no event written after the revocation: the feed re-reads the keys as of
/// each event's write before delivering it (issue 32, item 2).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_key_revoked_on_the_database_gets_no_later_event() {
    let app = spawn_secured_app().await;
    let (admin, viewer) = (app.keys().admin.clone(), app.keys().viewer.clone());
    let viewer_id = viewer.split('_').nth(1).unwrap().to_string();
    let sse = open_sse(&app, &viewer).await;
    let pool = crate::support::raw_pool(&app.db).await;
    sqlx::query("UPDATE api_keys SET revoked_at = $1 WHERE key_id = $2")
        .bind(landmark_registry::domain::now_ms() - 1)
        .bind(&viewer_id)
        .execute(&pool)
        .await
        .unwrap();
    let body = json!({"robot_id": "robot_a", "sensor_id": "s",
        "spatiogram": crate::api::spatiogram_json(&synth::random::single_gaussian(3, 8))});
    let (status, _) = app
        .rest("POST", "/v1/landmarks", Some(&admin), Some(body))
        .await;
    assert_eq!(status, 201);
    let text = read_to_end(sse, Duration::from_secs(10)).await;
    assert!(!text.contains("event: created"), "{text}");
    assert!(
        text.contains("event: error") && text.contains("revoked"),
        "{text}"
    );
    app.server.shutdown().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn feeds_end_when_their_key_is_revoked_or_expires() {
    use futures_util::StreamExt;
    let app = spawn_secured_app().await;
    let (admin, viewer, robot) = (
        app.keys().admin.clone(),
        app.keys().viewer.clone(),
        app.keys().robot.clone(),
    );
    let viewer_id = viewer.split('_').nth(1).unwrap().to_string();
    let sse = open_sse(&app, &viewer).await;
    let robot_sse = open_sse(&app, &robot).await;
    let (mut grpc, _) = app.grpc_as(Some(&viewer)).await;
    let mut watch = grpc
        .watch_landmarks(landmark_registry::wire::pb::WatchLandmarksRequest::default())
        .await
        .unwrap()
        .into_inner();
    let body = |seed| {
        json!({"robot_id": "robot_a", "sensor_id": "s",
        "spatiogram": crate::api::spatiogram_json(&synth::random::single_gaussian(seed, 8))})
    };
    let (status, _) = app
        .rest("POST", "/v1/landmarks", Some(&admin), Some(body(1)))
        .await;
    assert_eq!(status, 201);
    let first = tokio::time::timeout(Duration::from_secs(10), watch.next())
        .await
        .unwrap()
        .unwrap()
        .unwrap();
    assert_eq!(first.kind, "created");

    let (status, e) = app
        .rest(
            "DELETE",
            &format!("/v1/admin/keys/{viewer_id}"),
            Some(&admin),
            None,
        )
        .await;
    assert_eq!(status, 200, "{e}");
    // Both of the viewer's feeds end at once, saying why.
    let text = read_to_end(sse, Duration::from_secs(10)).await;
    assert!(text.contains("event: created"), "{text}");
    let last = text.trim_end().rsplit("\n\n").next().unwrap();
    assert!(
        last.contains("event: error") && last.contains("was revoked"),
        "{last}"
    );
    let ended = tokio::time::timeout(Duration::from_secs(10), watch.next())
        .await
        .unwrap()
        .unwrap();
    let status = ended.unwrap_err();
    assert_eq!(status.code(), tonic::Code::Unauthenticated);
    assert!(status.message().contains("revoked"), "{}", status.message());
    assert!(tokio::time::timeout(Duration::from_secs(10), watch.next())
        .await
        .unwrap()
        .is_none());
    // …while a feed whose key still works goes on.
    let (status, _) = app
        .rest("POST", "/v1/landmarks", Some(&admin), Some(body(2)))
        .await;
    assert_eq!(status, 201);
    let mut robot_body = robot_sse.bytes_stream();
    let mut seen = String::new();
    while seen.matches("event: created").count() < 2 {
        let chunk = tokio::time::timeout(Duration::from_secs(10), robot_body.next())
            .await
            .unwrap()
            .unwrap()
            .unwrap();
        seen.push_str(&String::from_utf8_lossy(&chunk));
    }
    drop(robot_body);

    // A key that expires: its feed ends at the expiry, no request needed.
    let expires =
        landmark_registry::domain::format_time(landmark_registry::domain::now_ms() + 1500);
    let (status, made) = app
        .rest(
            "POST",
            "/v1/admin/keys",
            Some(&admin),
            Some(json!({"name": "brief", "role": "viewer", "expires_at": expires})),
        )
        .await;
    assert_eq!(status, 201, "{made}");
    let brief = made["secret"].as_str().unwrap().to_string();
    let text = read_to_end(open_sse(&app, &brief).await, Duration::from_secs(15)).await;
    assert!(
        text.contains("event: error") && text.contains("has expired"),
        "{text}"
    );
    let (mut grpc, _) = app.grpc_as(Some(&brief)).await;
    let refused = grpc
        .watch_landmarks(landmark_registry::wire::pb::WatchLandmarksRequest::default())
        .await
        .unwrap_err();
    assert_eq!(
        refused.code(),
        tonic::Code::Unauthenticated,
        "and it cannot reopen one"
    );
    app.server.shutdown().await.unwrap();
}

/// Bytes until the server closes the connection, or `None` if it is still open
/// after `within`.
async fn closed_within(stream: &mut tokio::net::TcpStream, within: Duration) -> Option<String> {
    let mut got = Vec::new();
    let mut buf = [0u8; 4096];
    let deadline = tokio::time::Instant::now() + within;
    loop {
        match tokio::time::timeout_at(deadline, stream.read(&mut buf)).await {
            Ok(Ok(0)) | Ok(Err(_)) => return Some(String::from_utf8_lossy(&got).into_owned()),
            Ok(Ok(n)) => got.extend_from_slice(&buf[..n]),
            Err(_) => return None,
        }
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn plain_http_connections_time_out() {
    let app = spawn_app_configured(|c| {
        c.connections.header_timeout = Duration::from_secs(1);
        c.connections.idle_timeout = Duration::from_secs(2);
    })
    .await;
    let addr = app.base.trim_start_matches("http://").to_string();
    let connect = || tokio::net::TcpStream::connect(addr.clone());

    // Headers sent in part and never finished: cut at the header deadline.
    let mut partial = connect().await.unwrap();
    partial
        .write_all(b"GET /healthz HTTP/1.1\r\nHost: localhost\r\n")
        .await
        .unwrap();
    // Nothing sent at all: cut too.
    let mut silent = connect().await.unwrap();
    // A request answered on a keep-alive connection that then stays idle.
    let mut idle = connect().await.unwrap();
    idle.write_all(b"GET /healthz HTTP/1.1\r\nHost: localhost\r\n\r\n")
        .await
        .unwrap();
    // A body announced and never sent: the idle timeout ends it.
    let mut slow_body = connect().await.unwrap();
    slow_body
        .write_all(
            b"POST /v1/compare HTTP/1.1\r\nHost: localhost\r\ncontent-type: application/json\r\ncontent-length: 100\r\n\r\n{",
        )
        .await
        .unwrap();

    // Meanwhile the server answers others.
    let health = app
        .http
        .get(format!("{}/healthz", app.base))
        .send()
        .await
        .unwrap();
    assert_eq!(health.status(), 200);

    let limit = Duration::from_secs(8);
    assert!(
        closed_within(&mut partial, limit).await.is_some(),
        "partial headers"
    );
    assert!(
        closed_within(&mut silent, limit).await.is_some(),
        "silent connection"
    );
    let answered = closed_within(&mut idle, limit)
        .await
        .expect("idle keep-alive");
    assert!(answered.starts_with("HTTP/1.1 200"), "{answered}");
    assert!(
        closed_within(&mut slow_body, limit).await.is_some(),
        "stalled body"
    );
    app.server.shutdown().await.unwrap();
}

/// A reconnecting watcher gives the last sequence number it saw and gets what it
/// missed first, then live events, with none twice — on both transports.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn feeds_replay_what_a_reconnecting_watcher_missed() {
    use futures_util::StreamExt;
    let app = spawn_app().await;
    let body = |seed| {
        json!({"robot_id": "robot_a", "sensor_id": "s",
        "spatiogram": crate::api::spatiogram_json(&synth::random::single_gaussian(seed, 8))})
    };
    for seed in 1..=3 {
        let (status, _) = app
            .rest("POST", "/v1/landmarks", None, Some(body(seed)))
            .await;
        assert_eq!(status, 201);
    }
    // Events 1..=3 are stored; a watcher that saw 1 reconnects.
    let sse = app
        .http
        .get(format!("{}/v1/events", app.base))
        .header("last-event-id", "1")
        .send()
        .await
        .unwrap();
    assert_eq!(sse.status(), 200);
    let (mut grpc, _) = app.grpc_as(None).await;
    let mut watch = grpc
        .watch_landmarks(landmark_registry::wire::pb::WatchLandmarksRequest { after: Some(1) })
        .await
        .unwrap()
        .into_inner();
    let (status, _) = app.rest("POST", "/v1/landmarks", None, Some(body(4))).await;
    assert_eq!(status, 201);

    let mut seen = Vec::new();
    while seen.len() < 3 {
        let e = tokio::time::timeout(Duration::from_secs(10), watch.next())
            .await
            .unwrap()
            .unwrap()
            .unwrap();
        seen.push(e.sequence);
    }
    assert_eq!(seen, [2, 3, 4], "replayed, then live, none twice");

    let mut text = String::new();
    let mut body_stream = sse.bytes_stream();
    while text.matches("event: created").count() < 3 {
        let chunk = tokio::time::timeout(Duration::from_secs(10), body_stream.next())
            .await
            .unwrap()
            .unwrap()
            .unwrap();
        text.push_str(&String::from_utf8_lossy(&chunk));
    }
    let ids: Vec<&str> = text
        .lines()
        .filter_map(|l| l.strip_prefix("id: "))
        .collect();
    assert_eq!(ids, ["2", "3", "4"], "{text}");

    let (status, e) = app.rest("GET", "/v1/events?after=x", None, None).await;
    assert_eq!(status, 400);
    assert_eq!(e["error"]["details"]["field"], "after");
    app.server.shutdown().await.unwrap();
}

/// A query past its deadline is stopped in its search and answered 503 /
/// DEADLINE_EXCEEDED on both transports, with the setting to change; the same
/// query under the default deadline answers.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_query_past_its_deadline_is_stopped_on_both_transports() {
    use crate::api::{post_json, spatiogram_json};
    use crate::registry::view;
    use landmark_registry::wire::{pb, spatiogram_to_pb};
    let mut app = spawn_app_configured(|c| c.registry.query_deadline = Duration::ZERO).await;
    for object in 0..3u64 {
        let (status, made) = post_json(
            &app,
            "/v1/landmarks",
            json!({"spatiogram": spatiogram_json(&view(object, 0.0, 1)), "robot_id": "r", "sensor_id": "s"}),
        )
        .await;
        assert_eq!(status, 201, "{made}");
    }
    let probe = view(1, 30.0, 2);
    let (status, err) = post_json(
        &app,
        "/v1/query",
        json!({"spatiogram": spatiogram_json(&probe), "k": 2}),
    )
    .await;
    assert_eq!(status, 503, "{err}");
    assert_eq!(err["error"]["code"], "deadline_exceeded");
    assert!(
        err["error"]["message"]
            .as_str()
            .unwrap()
            .contains("limits.query_deadline_secs"),
        "{err}"
    );
    let status = app
        .grpc
        .query(pb::QueryRequest {
            probe: Some(pb::query_request::Probe::Spatiogram(spatiogram_to_pb(
                &probe,
            ))),
            k: 2,
            ..Default::default()
        })
        .await
        .unwrap_err();
    assert_eq!(status.code(), tonic::Code::DeadlineExceeded, "{status:?}");
    app.server.shutdown().await.unwrap();

    let app = spawn_app().await;
    for object in 0..3u64 {
        post_json(
            &app,
            "/v1/landmarks",
            json!({"spatiogram": spatiogram_json(&view(object, 0.0, 1)), "robot_id": "r", "sensor_id": "s"}),
        )
        .await;
    }
    let (status, found) = post_json(
        &app,
        "/v1/query",
        json!({"spatiogram": spatiogram_json(&probe), "k": 2}),
    )
    .await;
    assert_eq!(status, 200, "{found}");
    app.server.shutdown().await.unwrap();
}

/// Peak resident memory (VmHWM) of a process, in bytes.
fn peak_memory(pid: u32) -> u64 {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap();
    let kib: u64 = status
        .lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        .expect("VmHWM in /proc/PID/status");
    kib * 1024
}

/// A textured raw stereo pair, `width` × `height`: seeded blocks on the left, the
/// same shifted by `shift` pixels on the right (a fronto-parallel plane), as PNGs.
fn noise_pair(width: u32, height: u32, shift: u32, seed: u64) -> (Vec<u8>, Vec<u8>) {
    let mut state = seed | 1;
    let mut next = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 24) as u8
    };
    // 4 × 4 blocks of 8 levels per channel: texture for the matcher, yet a PNG a
    // few times smaller than noise, so request bodies stay a small part of memory
    let (bw, bh) = (width.div_ceil(4), height.div_ceil(4));
    let blocks: Vec<u8> = (0..bw * bh * 3).map(|_| next() & 0xe0).collect();
    let left: Vec<u8> = (0..width * height * 3)
        .map(|i| {
            let (p, c) = (i / 3, i % 3);
            let (x, y) = (p % width / 4, p / width / 4);
            blocks[((y * bw + x) * 3 + c) as usize]
        })
        .collect();
    let mut right = vec![0u8; left.len()];
    for y in 0..height {
        for x in 0..width {
            let from = (x + shift).min(width - 1);
            let (d, s) = (
                ((y * width + x) * 3) as usize,
                ((y * width + from) * 3) as usize,
            );
            right[d..d + 3].copy_from_slice(&left[s..s + 3]);
        }
    }
    (
        crate::api::png(width, height, &left),
        crate::api::png(width, height, &right),
    )
}

/// Many large raw pairs at once: the server's peak memory stays within the
/// frame budget (plus the request bodies it holds while frames wait, and a fixed
/// allowance for the allocator), every frame is answered, and `/healthz` keeps
/// answering meanwhile. Read from the server process's own VmHWM.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn many_large_frames_at_once_stay_within_the_frame_budget() {
    use landmark_registry::registry::FRAME_BYTES_PER_PIXEL;
    use landmark_registry::vision::{matcher_volume_bound, Camera, RangePolicy, SgmParams, Window};
    let budget_mib: u64 = 160;
    // Growth besides the frames' working sets: ≈ 30 MiB one-off when a process
    // starts processing frames (blocking threads, the matcher's pool). Before the
    // binary fixed glibc's mmap threshold (main.rs), freed frame buffers stayed in
    // the heap and peaks under CPU contention rose by up to ≈ 100 MiB more (growth
    // 186–259 MiB in the full suite, 138–147 MiB with the threshold fixed). The
    // two leaks this test found were 100 MiB and more.
    const ALLOCATOR_ALLOWANCE: u64 = 48 << 20;
    let (width, height, frames) = (1024u32, 768u32, 6usize);
    let camera = Camera {
        fx: 800.0,
        fy: 800.0,
        cx: f64::from(width) / 2.0,
        cy: f64::from(height) / 2.0,
        baseline_m: 0.1,
        doffs: 0.0,
        width,
        height,
    };
    let window = Window {
        x: 0,
        y: 0,
        w: width,
        h: height,
    };
    // The plane is at 2 m (40 px); the frames say so, which fixes the range the
    // matcher searches (27–54 px) and so what the server reserves per frame: the
    // base per pixel and the matcher's cost volume for that range.
    let depth_range = RangePolicy::Depth {
        near_m: 1.5,
        far_m: 3.0,
    };
    let per_frame = u64::from(width * height) * FRAME_BYTES_PER_PIXEL
        + matcher_volume_bound(&camera, window, depth_range, &SgmParams::default());
    assert!(
        per_frame * 2 <= budget_mib << 20 && per_frame * 3 > budget_mib << 20,
        "the premise: two frames fit the budget at once, three do not"
    );
    let dir = tempfile::tempdir().unwrap();
    let (mut server, base) = crate::support::serve_process(
        &crate::support::test_db(dir.path(), "memory.db"),
        &[
            ("LANDMARK_LIMITS_FRAME_MEMORY_MIB", budget_mib.to_string()),
            (
                "LANDMARK_LIMITS_MAX_REQUEST_BYTES",
                (64u64 << 20).to_string(),
            ),
        ],
    );
    let http = reqwest::Client::new();
    assert_eq!(
        http.get(format!("{base}/healthz"))
            .send()
            .await
            .unwrap()
            .status(),
        200
    );
    let idle = peak_memory(server.id());

    let meta = json!({
        "camera": {"fx": 800.0, "fy": 800.0, "cx": width as f64 / 2.0, "cy": height as f64 / 2.0,
                   "baseline_m": 0.1, "doffs": 0.0, "width": width, "height": height},
        "window": {"x": 0, "y": 0, "w": width, "h": height},
        "robot_id": "r", "sensor_id": "s", "mode": "create",
        "params": {"depth_range_m": [1.5, 3.0]},
    });
    let mut uploads = Vec::new();
    let mut body_bytes = 0u64;
    for f in 0..frames {
        let (left, right) = noise_pair(width, height, 40, f as u64 + 1);
        body_bytes += (left.len() + right.len()) as u64;
        let (http, url, meta) = (http.clone(), format!("{base}/v1/frames"), meta.to_string());
        uploads.push(tokio::spawn(async move {
            // A frame that finds no room within the server's wait gets 503 and is
            // sent again, as its message asks (a loaded machine can take longer
            // than that wait to process the frames ahead of it).
            for _attempt in 0..20 {
                let form = reqwest::multipart::Form::new()
                    .part("left", reqwest::multipart::Part::bytes(left.clone()))
                    .part("right", reqwest::multipart::Part::bytes(right.clone()))
                    .text("meta", meta.clone());
                let resp = http.post(&url).multipart(form).send().await.unwrap();
                let status = resp.status().as_u16();
                let body = resp.text().await.unwrap();
                if status != 503 {
                    return (status, body);
                }
                tokio::time::sleep(Duration::from_secs(1)).await;
            }
            (503, "still no room after 20 attempts".to_string())
        }));
    }
    // /healthz answers while the frames are processed
    let mut health_checks = 0;
    while uploads.iter().any(|u| !u.is_finished()) {
        let answer = tokio::time::timeout(
            Duration::from_secs(5),
            http.get(format!("{base}/healthz")).send(),
        )
        .await
        .expect("/healthz answers within 5 s under frame load")
        .unwrap();
        assert_eq!(answer.status(), 200);
        health_checks += 1;
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
    for u in uploads {
        let (status, body) = u.await.unwrap();
        assert!(status == 201 || status == 200, "{status}: {body}");
    }
    let peak = peak_memory(server.id());
    server.kill().unwrap();
    server.wait().unwrap();
    let allowed = (budget_mib << 20) + body_bytes + ALLOCATOR_ALLOWANCE;
    eprintln!(
        "frames at once: idle {} MiB, peak {} MiB, growth {} MiB, allowed {} MiB \
         (budget {budget_mib} + bodies {} + allowance {}); {health_checks} health checks",
        idle >> 20,
        peak >> 20,
        (peak - idle) >> 20,
        allowed >> 20,
        body_bytes >> 20,
        ALLOCATOR_ALLOWANCE >> 20
    );
    assert!(health_checks > 0);
    assert!(
        peak - idle <= allowed,
        "peak grew {} MiB over idle, more than the {} MiB the budget allows",
        (peak - idle) >> 20,
        allowed >> 20
    );
}
