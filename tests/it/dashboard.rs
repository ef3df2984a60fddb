//! The dashboard's server side: the built-in page and files, `whoami` on both
//! transports, the listing's filters, sorts and cursors, the per-aspect view.
//! (The page itself is driven in a real browser by tests/browser/.)

use landmark_registry::auth::Role;
use landmark_registry::wire::pb;
use landmark_registry::wire::pb::landmark_admin_client::LandmarkAdminClient;
use serde_json::Value;

use crate::api::{send, spawn_app, spawn_keyed, App};

async fn get_raw(app: &App, path: &str, headers: &[(&str, &str)]) -> reqwest::Response {
    let mut req = app.http.get(format!("{}{path}", app.base));
    for (k, v) in headers {
        req = req.header(*k, *v);
    }
    req.send().await.unwrap()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_page_and_its_files_come_from_the_binary_with_their_types() {
    let (app, keys) = spawn_keyed(&[("viewer", Role::Viewer, None)], |_| {}).await;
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
    let (status, _) = send(&app, "GET", "/v1/landmarks", None, None).await;
    assert_eq!(status, 401);
    let (status, _) = send(&app, "GET", "/v1/landmarks", Some(&keys[0]), None).await;
    assert_eq!(status, 200);
    app.server.shutdown().await.unwrap();
}

async fn admin_client(
    app: &App,
    key: Option<&str>,
) -> LandmarkAdminClient<
    tonic::service::interceptor::InterceptedService<
        tonic::transport::Channel,
        landmark_registry::cli::ApiKey,
    >,
> {
    let args = landmark_registry::cli::ClientArgs {
        server: format!("http://{}", app.server.grpc_addr),
        api_key: key.map(str::to_string),
        timeout_secs: 30,
        ..Default::default()
    };
    args.connect().await.unwrap().admin
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn whoami_tells_the_role_on_both_transports() {
    // Without keys: a loopback caller is admin and auth is off.
    let open = spawn_app().await;
    let (status, me) = send(&open, "GET", "/v1/auth/whoami", None, None).await;
    assert_eq!(status, 200, "{me}");
    assert_eq!(me["role"], "admin");
    assert!(me["key_id"].is_null() && me["robot_id"].is_null());
    assert_eq!(me["auth_required"], false);
    let grpc = admin_client(&open, None)
        .await
        .who_am_i(pb::WhoAmIRequest {})
        .await
        .unwrap()
        .into_inner();
    assert_eq!((grpc.role.as_str(), grpc.auth_required), ("admin", false));
    open.server.shutdown().await.unwrap();

    let (app, keys) = spawn_keyed(
        &[
            ("dash", Role::Viewer, None),
            ("rover", Role::Robot, Some("rover-1")),
        ],
        |_| {},
    )
    .await;
    let (status, me) = send(&app, "GET", "/v1/auth/whoami", None, None).await;
    assert_eq!(status, 401, "{me}");
    let (status, me) = send(&app, "GET", "/v1/auth/whoami", Some(&keys[0]), None).await;
    assert_eq!(status, 200);
    assert_eq!(me["role"], "viewer");
    assert_eq!(me["auth_required"], true);
    let key_id = keys[0].split('_').nth(1).unwrap();
    assert_eq!(me["key_id"], key_id);
    let (_, me) = send(&app, "GET", "/v1/auth/whoami", Some(&keys[1]), None).await;
    assert_eq!(
        (me["role"].as_str(), me["robot_id"].as_str()),
        (Some("robot"), Some("rover-1"))
    );
    let grpc = admin_client(&app, Some(&keys[1]))
        .await
        .who_am_i(pb::WhoAmIRequest {})
        .await
        .unwrap()
        .into_inner();
    assert_eq!(
        grpc,
        pb::WhoAmIResponse {
            role: "robot".into(),
            key_id: me["key_id"].as_str().unwrap().into(),
            robot_id: "rover-1".into(),
            auth_required: true,
        }
    );
    let refused = admin_client(&app, None)
        .await
        .who_am_i(pb::WhoAmIRequest {})
        .await
        .unwrap_err();
    assert_eq!(refused.code(), tonic::Code::Unauthenticated);
    app.server.shutdown().await.unwrap();
}
