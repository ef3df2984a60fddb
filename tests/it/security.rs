//! Deployment: API keys and roles on both transports, the loopback rule, TLS
//! with client certificates, request ids, graceful shutdown, the binary's
//! configuration printing.

use landmark_registry::api::server::{ServeError, TlsFiles};
use landmark_registry::auth::Role;
use landmark_registry::cli::keys::create_key_on;
use landmark_registry::cli::{http_status_line, TlsClient};
use landmark_registry::wire::pb::landmark_registry_client::LandmarkRegistryClient;
use landmark_registry::wire::{pb, spatiogram_to_pb};
use serde_json::{json, Value};
use tonic::transport::{Certificate, Channel, ClientTlsConfig, Identity};
use tonic::Code;

use synth::random::single_gaussian;

use crate::support::{spawn_app, spawn_secured_app, start_app};

fn landmark_body(robot_id: &str, seed: u64) -> Value {
    json!({
        "label": format!("cairn {seed}"),
        "spatiogram": serde_json::to_value(spatiogram_to_pb(&single_gaussian(seed, 8))).unwrap(),
        "robot_id": robot_id, "sensor_id": "stereo"
    })
}

fn create_request(robot_id: &str, seed: u64) -> pb::CreateLandmarkRequest {
    pb::CreateLandmarkRequest {
        label: format!("cairn {seed}"),
        spatiogram: Some(spatiogram_to_pb(&single_gaussian(seed, 8))),
        provenance: Some(pb::Provenance {
            robot_id: robot_id.into(),
            sensor_id: "stereo".into(),
            ..Default::default()
        }),
        ..Default::default()
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn rest_roles_are_enforced() {
    let s = spawn_secured_app().await;
    // Health and metrics stay open for probes and scrapers.
    assert_eq!(s.rest("GET", "/healthz", None, None).await.0, 200);
    // No key, a malformed key, a wrong secret for a real key id.
    let (status, body) = s.rest("GET", "/v1/landmarks", None, None).await;
    assert_eq!(status, 401, "{body}");
    assert_eq!(body["error"]["code"], "unauthenticated");
    assert_eq!(
        s.rest("GET", "/v1/landmarks", Some("nonsense"), None)
            .await
            .0,
        401
    );
    let key_id = s.keys().viewer.split('_').nth(1).unwrap();
    let forged = format!("lmk_{key_id}_{}", "0".repeat(64));
    assert_eq!(
        s.rest("GET", "/v1/landmarks", Some(&forged), None).await.0,
        401
    );

    // Viewer: reads, never writes.
    assert_eq!(
        s.rest("GET", "/v1/landmarks", Some(&s.keys().viewer), None)
            .await
            .0,
        200
    );
    let (status, body) = s
        .rest(
            "POST",
            "/v1/landmarks",
            Some(&s.keys().viewer),
            Some(landmark_body("robot_a", 1)),
        )
        .await;
    assert_eq!(status, 403, "{body}");
    assert_eq!(body["error"]["code"], "permission_denied");
    assert_eq!(body["error"]["details"]["field"], "role", "{body}");

    // Robot: writes as itself (or with the robot id left out), never as another robot.
    let (status, made) = s
        .rest(
            "POST",
            "/v1/landmarks",
            Some(&s.keys().robot),
            Some(landmark_body("robot_a", 2)),
        )
        .await;
    assert_eq!(status, 201, "{made}");
    let id = made["landmark_id"].as_str().unwrap().to_string();
    let (status, _) = s
        .rest(
            "POST",
            "/v1/landmarks",
            Some(&s.keys().robot),
            Some(landmark_body("", 3)),
        )
        .await;
    assert_eq!(status, 201);
    let (status, body) = s
        .rest(
            "POST",
            "/v1/landmarks",
            Some(&s.keys().robot),
            Some(landmark_body("robot_b", 4)),
        )
        .await;
    assert_eq!(status, 403, "{body}");
    assert!(body["error"]["message"]
        .as_str()
        .unwrap()
        .contains("robot_b"));
    assert_eq!(body["error"]["details"]["field"], "robot_id", "{body}");
    let (status, aspects) = s
        .rest(
            "GET",
            &format!("/v1/landmarks/{id}/aspects"),
            Some(&s.keys().robot),
            None,
        )
        .await;
    assert_eq!(status, 200);
    assert_eq!(aspects["aspects"][0]["robot_id"], "robot_a");
    // Robot and viewer cannot delete, back up or manage keys; admin can.
    for key in [&s.keys().robot, &s.keys().viewer] {
        assert_eq!(
            s.rest("DELETE", &format!("/v1/landmarks/{id}"), Some(key), None)
                .await
                .0,
            403
        );
        assert_eq!(
            s.rest("GET", "/v1/admin/keys", Some(key), None).await.0,
            403
        );
        assert_eq!(
            s.rest(
                "POST",
                "/v1/admin/backup",
                Some(key),
                Some(json!({"name": "b.db"}))
            )
            .await
            .0,
            403
        );
    }
    let count_before = s.server.registry.store().counts().await.unwrap();
    assert_eq!(count_before.landmarks, 2, "refused writes stored nothing");
    assert_eq!(
        s.rest(
            "DELETE",
            &format!("/v1/landmarks/{id}"),
            Some(&s.keys().admin),
            None
        )
        .await
        .0,
        204
    );

    // Key management over REST: create, use, revoke, refused after.
    let (status, made) = s
        .rest(
            "POST",
            "/v1/admin/keys",
            Some(&s.keys().admin),
            Some(json!({"name": "rover b", "role": "robot", "robot_id": "robot_b"})),
        )
        .await;
    assert_eq!(status, 201, "{made}");
    let secret = made["secret"].as_str().unwrap().to_string();
    let key_id = made["key"]["key_id"].as_str().unwrap().to_string();
    let (status, listed) = s
        .rest("GET", "/v1/admin/keys", Some(&s.keys().admin), None)
        .await;
    assert_eq!(status, 200);
    assert_eq!(listed["keys"].as_array().unwrap().len(), 4);
    assert!(
        !listed.to_string().contains(&secret[secret.len() - 20..]),
        "secrets are never listed"
    );
    assert_eq!(
        s.rest(
            "POST",
            "/v1/landmarks",
            Some(&secret),
            Some(landmark_body("robot_b", 5))
        )
        .await
        .0,
        201
    );
    let (status, revoked) = s
        .rest(
            "DELETE",
            &format!("/v1/admin/keys/{key_id}"),
            Some(&s.keys().admin),
            None,
        )
        .await;
    assert_eq!(status, 200, "{revoked}");
    assert!(revoked["revoked_at"].is_string());
    let (status, body) = s.rest("GET", "/v1/landmarks", Some(&secret), None).await;
    assert_eq!(status, 401);
    assert!(body["error"]["message"]
        .as_str()
        .unwrap()
        .contains("revoked"));
    // A robot key needs its robot id; a bad role is named.
    let (status, body) = s
        .rest(
            "POST",
            "/v1/admin/keys",
            Some(&s.keys().admin),
            Some(json!({"name": "x", "role": "robot"})),
        )
        .await;
    assert_eq!(
        (status, body["error"]["details"]["field"].as_str()),
        (400, Some("robot_id"))
    );
    let (status, body) = s
        .rest(
            "POST",
            "/v1/admin/keys",
            Some(&s.keys().admin),
            Some(json!({"name": "x", "role": "root"})),
        )
        .await;
    assert_eq!(
        (status, body["error"]["details"]["field"].as_str()),
        (400, Some("role"))
    );
    s.server.shutdown().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn grpc_roles_are_enforced() {
    let s = spawn_secured_app().await;
    let (mut anonymous, _) = s.grpc_as(None).await;
    let err = anonymous
        .list_landmarks(pb::ListLandmarksRequest::default())
        .await
        .unwrap_err();
    assert_eq!(err.code(), Code::Unauthenticated);
    let (mut wrong, _) = s.grpc_as(Some("lmk_0000_1111")).await;
    assert_eq!(
        wrong
            .list_landmarks(pb::ListLandmarksRequest::default())
            .await
            .unwrap_err()
            .code(),
        Code::Unauthenticated
    );
    // The health service answers without a key.
    let channel = Channel::from_shared(format!("http://{}", s.server.grpc_addr))
        .unwrap()
        .connect()
        .await
        .unwrap();
    let health = tonic_health::pb::health_client::HealthClient::new(channel)
        .check(tonic_health::pb::HealthCheckRequest {
            service: String::new(),
        })
        .await
        .unwrap();
    assert_eq!(health.into_inner().status, 1, "SERVING");

    let (mut viewer, mut viewer_admin) = s.grpc_as(Some(&s.keys().viewer)).await;
    viewer
        .list_landmarks(pb::ListLandmarksRequest::default())
        .await
        .unwrap();
    assert_eq!(
        viewer
            .create_landmark(create_request("robot_a", 1))
            .await
            .unwrap_err()
            .code(),
        Code::PermissionDenied
    );
    assert_eq!(
        viewer_admin
            .list_api_keys(pb::ListApiKeysRequest {})
            .await
            .unwrap_err()
            .code(),
        Code::PermissionDenied
    );
    // A viewer may watch; the stream opens.
    viewer
        .watch_landmarks(pb::WatchLandmarksRequest::default())
        .await
        .unwrap();

    let (mut robot, mut robot_admin) = s.grpc_as(Some(&s.keys().robot)).await;
    let made = robot
        .create_landmark(create_request("robot_a", 2))
        .await
        .unwrap()
        .into_inner();
    let spoof = robot
        .create_landmark(create_request("robot_b", 3))
        .await
        .unwrap_err();
    assert_eq!(spoof.code(), Code::PermissionDenied);
    assert!(spoof.message().contains("robot_b"), "{}", spoof.message());
    let fuse_as_other = robot
        .add_aspect(pb::AddAspectRequest {
            landmark_id: made.landmark_id.clone(),
            spatiogram: Some(spatiogram_to_pb(&single_gaussian(9, 8))),
            provenance: Some(pb::Provenance {
                robot_id: "robot_b".into(),
                ..Default::default()
            }),
            view_yaw_deg: Some(10.0),
            ..Default::default()
        })
        .await
        .unwrap_err();
    assert_eq!(fuse_as_other.code(), Code::PermissionDenied);
    assert_eq!(
        robot
            .delete_landmark(pb::DeleteLandmarkRequest {
                landmark_id: made.landmark_id.clone()
            })
            .await
            .unwrap_err()
            .code(),
        Code::PermissionDenied
    );
    assert_eq!(
        robot_admin
            .backup(pb::BackupRequest {
                name: "x.db".into()
            })
            .await
            .unwrap_err()
            .code(),
        Code::PermissionDenied
    );

    let (mut admin, mut admin_admin) = s.grpc_as(Some(&s.keys().admin)).await;
    // Expired keys: a key works until its expiry and is refused after it. Rather
    // than racing a short expiry against the clock, the key's expiry is moved into
    // the past in the database (as if time had passed) and the keys reloaded.
    let later =
        landmark_registry::domain::format_time(landmark_registry::domain::now_ms() + 3_600_000);
    let temp = admin_admin
        .create_api_key(pb::CreateApiKeyRequest {
            name: "temporary".into(),
            role: "viewer".into(),
            expires_at: later,
            ..Default::default()
        })
        .await
        .unwrap()
        .into_inner();
    let (mut temporary, _) = s.grpc_as(Some(&temp.secret)).await;
    temporary
        .list_landmarks(pb::ListLandmarksRequest::default())
        .await
        .unwrap();
    let pool = crate::support::raw_pool(&s.db).await;
    sqlx::query("UPDATE api_keys SET expires_at = $1 WHERE key_id = $2")
        .bind(landmark_registry::domain::now_ms() - 1_000)
        .bind(&temp.key.as_ref().unwrap().key_id)
        .execute(&pool)
        .await
        .unwrap();
    pool.close().await;
    s.server.auth.reload().await.unwrap();
    let expired = temporary
        .list_landmarks(pb::ListLandmarksRequest::default())
        .await
        .unwrap_err();
    assert_eq!(expired.code(), Code::Unauthenticated);
    assert!(
        expired.message().contains("expired"),
        "{}",
        expired.message()
    );
    let keys = admin_admin
        .list_api_keys(pb::ListApiKeysRequest {})
        .await
        .unwrap()
        .into_inner();
    assert_eq!(keys.keys.len(), 4);
    assert!(keys
        .keys
        .iter()
        .any(|k| k.role == "robot" && k.robot_id == "robot_a"));
    // Admin writes as any robot and deletes.
    admin
        .create_landmark(create_request("robot_b", 4))
        .await
        .unwrap();
    admin
        .delete_landmark(pb::DeleteLandmarkRequest {
            landmark_id: made.landmark_id,
        })
        .await
        .unwrap();
    s.server.shutdown().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn without_keys_only_loopback_is_allowed() {
    let public: std::net::SocketAddr = "0.0.0.0:0".parse().unwrap();
    match start_app(tempfile::tempdir().unwrap(), |c| c.http_addr = public).await {
        Err(ServeError::Insecure { addr }) => assert!(addr.ip().is_unspecified()),
        Err(e) => panic!("unexpected error {e}"),
        Ok(_) => panic!("listened beyond loopback with no keys"),
    }
    // On loopback with no keys, local callers are trusted (development).
    let app = spawn_app().await;
    assert_eq!(app.rest("GET", "/v1/landmarks", None, None).await.0, 200);
    // A key created by another process (the CLI on the file) switches auth on
    // within the reload period, and it stays on.
    create_key_on(&app.db, "late", Role::Viewer, None)
        .await
        .unwrap();
    app.server.auth.reload().await.unwrap();
    assert_eq!(app.rest("GET", "/v1/landmarks", None, None).await.0, 401);
    // With a key in the database, a public address is fine.
    let app = start_app(app.stop().await, |c| c.http_addr = public)
        .await
        .unwrap();
    assert!(app.server.auth.required());
    app.server.shutdown().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn tls_with_client_certificates_on_both_transports() {
    let dir = tempfile::tempdir().unwrap();
    let certs = landmark_registry::api::tls::generate(
        &dir.path().join("certs"),
        &["localhost".to_string(), "127.0.0.1".to_string()],
        &["robot_a".to_string()],
        landmark_registry::api::tls::LEAF_DAYS,
    )
    .unwrap();
    let (client_cert, client_key) = certs.client_certs[0].clone();
    let tls = TlsFiles {
        cert: certs.server_cert.clone(),
        key: certs.server_key.clone(),
        client_ca: Some(certs.ca_cert.clone()),
    };
    let app = start_app(dir, |c| c.tls = Some(tls)).await.unwrap();
    let server = &app.server;
    assert!(server.tls);

    // REST: the handshake with our CA and a client certificate succeeds...
    let healthz = format!("https://localhost:{}/healthz", server.http_addr.port());
    let with_identity = TlsClient {
        ca: certs.ca_cert.clone(),
        identity: Some((client_cert.clone(), client_key.clone())),
    };
    let status = http_status_line(&healthz, Some(&with_identity))
        .await
        .unwrap();
    assert!(status.starts_with("HTTP/1.1 200"), "{status}");
    // The container health check speaks TLS too.
    let tls_args = landmark_registry::cli::TlsArgs {
        ca: Some(certs.ca_cert.clone()),
        client_cert: Some(client_cert.clone()),
        client_key: Some(client_key.clone()),
    };
    landmark_registry::cli::healthcheck(landmark_registry::cli::HealthcheckArgs {
        url: healthz.clone(),
        timeout_secs: 5,
        tls: tls_args.clone(),
    })
    .await
    .unwrap();
    // ...without a client certificate it does not, and plain HTTP gets nothing.
    let without_identity = TlsClient {
        ca: certs.ca_cert.clone(),
        identity: None,
    };
    let refused = http_status_line(&healthz, Some(&without_identity)).await;
    assert!(
        refused.is_err() || !refused.as_ref().unwrap().contains("200"),
        "{refused:?}"
    );
    assert!(reqwest::get(format!("http://{}/healthz", server.http_addr))
        .await
        .is_err());

    // gRPC: plaintext to the TLS port is told to use https:// and --ca
    let plain = landmark_registry::cli::ClientArgs {
        server: format!("http://localhost:{}", server.grpc_addr.port()),
        timeout_secs: 10,
        ..Default::default()
    };
    let e = match plain.connect().await {
        Err(e) => e.to_string(),
        Ok(mut c) => landmark_registry::cli::status_line(
            &c.registry
                .list_landmarks(pb::ListLandmarksRequest::default())
                .await
                .unwrap_err(),
        ),
    };
    assert!(e.contains("https:// and --ca"), "{e}");
    // The CLI's client with CA and identity works; without identity it does not.
    let mut args = landmark_registry::cli::ClientArgs {
        server: format!("https://localhost:{}", server.grpc_addr.port()),
        tls: tls_args,
        timeout_secs: 10,
        ..Default::default()
    };
    let mut c = args.connect().await.unwrap();
    c.registry
        .list_landmarks(pb::ListLandmarksRequest::default())
        .await
        .unwrap();
    args.tls.client_cert = None;
    args.tls.client_key = None;
    let without = match args.connect().await {
        Err(_) => true,
        Ok(mut c) => c
            .registry
            .list_landmarks(pb::ListLandmarksRequest::default())
            .await
            .is_err(),
    };
    assert!(without, "a client without a certificate got through");
    // And the server certificate is checked: another CA's client refuses it.
    let other = landmark_registry::api::tls::generate(
        &app.dir.path().join("other"),
        &["localhost".into()],
        &[],
        landmark_registry::api::tls::LEAF_DAYS,
    )
    .unwrap();
    let tls = ClientTlsConfig::new()
        .ca_certificate(Certificate::from_pem(
            std::fs::read(&other.ca_cert).unwrap(),
        ))
        .identity(Identity::from_pem(
            std::fs::read(&client_cert).unwrap(),
            std::fs::read(&client_key).unwrap(),
        ))
        .domain_name("localhost");
    let channel = Channel::from_shared(format!("https://localhost:{}", server.grpc_addr.port()))
        .unwrap()
        .tls_config(tls)
        .unwrap()
        .connect()
        .await;
    assert!(
        channel.is_err(),
        "trusted a server certificate from another CA"
    );
    app.server.shutdown().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn requests_carry_ids_and_refusals_are_counted() {
    let s = spawn_secured_app().await;
    let r = s
        .http
        .get(format!("{}/v1/landmarks", s.base))
        .bearer_auth(&s.keys().viewer)
        .header("x-request-id", "robot-a-0042")
        .send()
        .await
        .unwrap();
    assert_eq!(
        r.headers()["x-request-id"],
        "robot-a-0042",
        "a client's id is echoed"
    );
    let r = s
        .http
        .get(format!("{}/healthz", s.base))
        .send()
        .await
        .unwrap();
    let generated = r.headers()["x-request-id"].to_str().unwrap().to_string();
    assert_eq!(
        generated.len(),
        36,
        "a UUID when the client sends none: {generated}"
    );
    let (mut robot, _) = s.grpc_as(Some(&s.keys().robot)).await;
    let reply = robot
        .create_landmark(create_request("robot_a", 7))
        .await
        .unwrap();
    assert!(
        reply.metadata().get("x-request-id").is_some(),
        "gRPC replies carry the id too"
    );
    // Refusals are counted per operation with their outcome (the named series
    // themselves are checked in api::every_rest_operation).
    assert_eq!(s.rest("GET", "/v1/landmarks", None, None).await.0, 401);
    let metrics = s
        .http
        .get(format!("{}/metrics", s.base))
        .send()
        .await
        .unwrap();
    let metrics = metrics.text().await.unwrap();
    assert!(
        metrics.contains("outcome=\"unauthenticated\""),
        "refusals are counted"
    );
    s.server.shutdown().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn graceful_shutdown_keeps_every_acknowledged_ingest() {
    let app = spawn_app().await;
    let url = format!("http://{}", app.server.grpc_addr);
    let mut writers = Vec::new();
    for w in 0..8u64 {
        let url = url.clone();
        writers.push(tokio::spawn(async move {
            let mut client = LandmarkRegistryClient::connect(url).await.unwrap();
            let mut acknowledged = Vec::new();
            for i in 0..1000u64 {
                match client
                    .create_landmark(create_request("robot_a", w * 1000 + i))
                    .await
                {
                    Ok(r) => acknowledged.push(r.into_inner().landmark_id),
                    Err(_) => break,
                }
            }
            acknowledged
        }));
    }
    tokio::time::sleep(std::time::Duration::from_millis(700)).await;
    app.server.shutdown().await.unwrap();
    let mut acknowledged = Vec::new();
    for w in writers {
        acknowledged.extend(w.await.unwrap());
    }
    assert!(
        acknowledged.len() > 8,
        "the load ran: {} acknowledged",
        acknowledged.len()
    );
    // Checkpointed: the WAL was folded into the main file (SQLite's).
    let wal = app.db.with_extension("db-wal");
    assert!(
        crate::support::on_postgres()
            || !wal.exists()
            || std::fs::metadata(&wal).unwrap().len() == 0,
        "WAL not checkpointed"
    );
    let store = landmark_registry::store::Store::open(&app.db)
        .await
        .unwrap();
    for id in &acknowledged {
        assert!(
            store.landmark(id).await.unwrap().is_some(),
            "acknowledged {id} lost"
        );
    }
    store.close().await;
}

#[test]
fn serve_print_config_shows_the_effective_values() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("registry.toml");
    std::fs::write(
        &file,
        "grpc = \"127.0.0.1:6000\"\n[pipeline]\nz_threshold_m = 0.6\n",
    )
    .unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_landmark-registry"))
        .args([
            "serve",
            "--print-config",
            "--db",
            "flag.db",
            "--set",
            "fusion.strategy=cluster",
        ])
        .arg("--config")
        .arg(&file)
        .env("LANDMARK_HTTP", "127.0.0.1:7000")
        .env("LANDMARK_PIPELINE_Z_THRESHOLD_M", "0.8")
        .env_remove("LANDMARK_DB")
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let printed = String::from_utf8(out.stdout).unwrap();
    let config: toml::Table = toml::from_str(&printed).unwrap();
    assert_eq!(config["db"].as_str(), Some("flag.db"), "flag");
    assert_eq!(config["http"].as_str(), Some("127.0.0.1:7000"), "env");
    assert_eq!(config["grpc"].as_str(), Some("127.0.0.1:6000"), "file");
    assert_eq!(
        config["pipeline"]["z_threshold_m"].as_float(),
        Some(0.8),
        "env beats file"
    );
    assert_eq!(config["fusion"]["strategy"].as_str(), Some("cluster"));
    assert_eq!(
        config["pipeline"]["patch_px"].as_integer(),
        Some(20),
        "default"
    );
    // A wrong key is refused with its name.
    let bad = std::process::Command::new(env!("CARGO_BIN_EXE_landmark-registry"))
        .args(["serve", "--print-config", "--set", "pipeline.z_thresh=1"])
        .output()
        .unwrap();
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("pipeline.z_thresh"));
    // So is a misspelt variable, with the name meant; the client commands' are not.
    let bad = std::process::Command::new(env!("CARGO_BIN_EXE_landmark-registry"))
        .args(["serve", "--print-config"])
        .env("LANDMARK_PIPELINE_Z_TRESHOLD_M", "0.8")
        .env("LANDMARK_API_KEY", "lmk_not_for_serve")
        .output()
        .unwrap();
    assert!(!bad.status.success());
    let stderr = String::from_utf8_lossy(&bad.stderr);
    assert!(
        stderr.contains("LANDMARK_PIPELINE_Z_TRESHOLD_M")
            && stderr.contains("did you mean LANDMARK_PIPELINE_Z_THRESHOLD_M?"),
        "{stderr}"
    );
    assert!(!stderr.contains("LANDMARK_API_KEY"), "{stderr}");
    // A flag's error names the flag.
    let bad = std::process::Command::new(env!("CARGO_BIN_EXE_landmark-registry"))
        .args(["serve", "--print-config", "--http", "nowhere"])
        .output()
        .unwrap();
    assert!(!bad.status.success());
    let stderr = String::from_utf8_lossy(&bad.stderr);
    assert!(stderr.contains("http (from --http)"), "{stderr}");
}

/// The client commands' connection errors say what to check, not only
/// "transport error".
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn connection_errors_say_what_to_check() {
    let closed = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = closed.local_addr().unwrap().port();
    drop(closed);
    // the error of connecting to `server`
    let refused = |server: String| async move {
        let args = landmark_registry::cli::ClientArgs {
            server,
            timeout_secs: 5,
            ..Default::default()
        };
        args.connect().await.err().unwrap().to_string()
    };
    let e = refused(format!("http://127.0.0.1:{port}")).await;
    assert!(
        e.starts_with(&format!("cannot reach http://127.0.0.1:{port}: ")),
        "{e}"
    );
    assert!(
        e.contains("is `landmark-registry serve` running there?"),
        "{e}"
    );
    assert!(e.contains("grpc listening on"), "{e}");
    assert!(
        e.contains("https://"),
        "the scheme is among the checks: {e}"
    );
    // without a scheme: plaintext, as the Python client takes it (issue 32, item 9)
    let e = refused(format!("127.0.0.1:{port}")).await;
    assert!(
        e.starts_with(&format!("cannot reach http://127.0.0.1:{port}: ")),
        "{e}"
    );
}
