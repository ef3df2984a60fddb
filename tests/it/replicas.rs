//! Several service processes on one PostgreSQL database (SPEC §9): a write
//! acknowledged by one replica reaches queries and feeds on the others, the same
//! observation sent to two replicas makes one aspect, concurrent fusions lose
//! nothing, and a replica killed under load loses nothing it acknowledged.
//!
//! They need the PostgreSQL switch (`LANDMARK_TEST_POSTGRES`, see
//! `support::test_db`): a SQLite file has one service process. So they are
//! ignored by a plain `cargo test` (reported as ignored, not as passed), and
//! `.ci/run` runs them on PostgreSQL with `--include-ignored`; run without the
//! switch they fail, saying what they need.

use std::time::{Duration, Instant};

use futures_util::StreamExt;
use landmark_registry::wire::pb;
use serde_json::{json, Value};

use crate::api::{post_json, spatiogram_json};
use crate::registry::view;
use crate::support::{on_postgres, serve_process, start_app, App};

/// How long a replica may take to see another's write before the test fails:
/// a liveness bound far above the design's (announcements within milliseconds,
/// a poll every 500 ms); the lag itself is measured in benches/replicas.rs.
const SEEN_WITHIN: Duration = Duration::from_secs(10);

/// Fails the test, naming the switch, when it is not on PostgreSQL (as the
/// tests' `ignore` reason says).
fn require_postgres() {
    assert!(
        on_postgres(),
        "needs PostgreSQL: LANDMARK_TEST_POSTGRES (replicas share a PostgreSQL database; \
         see tests/postgres/cluster.sh)"
    );
}

/// Two servers on one database.
async fn replica_pair() -> (App, App) {
    let a = start_app(tempfile::tempdir().unwrap(), |_| {})
        .await
        .unwrap();
    let db = a.db.clone();
    let b = start_app(tempfile::tempdir().unwrap(), move |c| c.db = db)
        .await
        .unwrap();
    (a, b)
}

fn landmark_body(object: u64, label: &str) -> Value {
    json!({"label": label, "spatiogram": spatiogram_json(&view(object, 0.0, 1)),
           "robot_id": "r", "sensor_id": "s"})
}

/// The top match of a query for `object`'s view on `app` (its id, if any).
async fn top_match(app: &App, object: u64) -> Option<String> {
    let (status, found) = post_json(
        app,
        "/v1/query",
        json!({"spatiogram": spatiogram_json(&view(object, 0.0, 1)), "k": 1}),
    )
    .await;
    assert_eq!(status, 200, "{found}");
    found["matches"][0]["landmark_id"]
        .as_str()
        .map(str::to_string)
}

/// Wait until `check` holds on `app`, or fail after [`SEEN_WITHIN`].
async fn eventually<F, Fut>(what: &str, mut check: F)
where
    F: FnMut() -> Fut,
    Fut: std::future::Future<Output = bool>,
{
    let start = Instant::now();
    while !check().await {
        assert!(
            start.elapsed() < SEEN_WITHIN,
            "{what}: not seen within {SEEN_WITHIN:?}"
        );
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[ignore = "needs PostgreSQL: LANDMARK_TEST_POSTGRES"]
async fn a_write_on_one_replica_reaches_queries_and_feeds_on_the_other() {
    require_postgres();
    let (a, mut b) = replica_pair().await;
    let mut watch = b
        .grpc
        .watch_landmarks(pb::WatchLandmarksRequest::default())
        .await
        .unwrap()
        .into_inner();
    let mut sse = b
        .http
        .get(format!("{}/v1/events", b.base))
        .send()
        .await
        .unwrap()
        .bytes_stream();

    let (status, made) = post_json(&a, "/v1/landmarks", landmark_body(5, "cairn")).await;
    assert_eq!(status, 201, "{made}");
    let id = made["landmark_id"].as_str().unwrap().to_string();
    eventually("A's landmark in B's query results", || async {
        top_match(&b, 5).await.as_deref() == Some(id.as_str())
    })
    .await;

    // both of B's feeds carry A's event
    let event = tokio::time::timeout(SEEN_WITHIN, watch.next())
        .await
        .expect("B's gRPC watch delivers A's write")
        .unwrap()
        .unwrap();
    assert_eq!(
        (event.kind.as_str(), event.landmark_id.as_str()),
        ("created", id.as_str())
    );
    let mut text = String::new();
    while !text.contains(&id) {
        let chunk = tokio::time::timeout(SEEN_WITHIN, sse.next())
            .await
            .expect("B's SSE feed delivers A's write")
            .unwrap()
            .unwrap();
        text.push_str(&String::from_utf8_lossy(&chunk));
    }
    assert!(text.contains("event: created"), "{text}");

    // a fusion on B reaches A's index at the new version; a delete on A leaves B's
    let (status, fused) = post_json(
        &b,
        &format!("/v1/landmarks/{id}/aspects"),
        json!({"spatiogram": spatiogram_json(&view(5, 90.0, 2)), "robot_id": "r",
               "sensor_id": "s", "view_yaw_deg": 90.0}),
    )
    .await;
    assert_eq!(status, 200, "{fused}");
    eventually("B's fusion in A's index", || async {
        a.server.registry.indexed_version(&id).await == Some(2)
    })
    .await;
    let deleted = a
        .http
        .delete(format!("{}/v1/landmarks/{id}", a.base))
        .send()
        .await
        .unwrap();
    assert_eq!(deleted.status(), 204);
    eventually("A's delete in B's query results", || async {
        top_match(&b, 5).await.as_deref() != Some(id.as_str())
    })
    .await;
    let mut kinds = Vec::new();
    for _ in 0..2 {
        let event = tokio::time::timeout(SEEN_WITHIN, watch.next())
            .await
            .unwrap();
        kinds.push(event.unwrap().unwrap().kind);
    }
    assert_eq!(kinds, ["fused", "deleted"]);
    a.server.shutdown().await.unwrap();
    b.server.shutdown().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[ignore = "needs PostgreSQL: LANDMARK_TEST_POSTGRES"]
async fn the_same_observation_sent_to_two_replicas_at_once_makes_one_aspect() {
    require_postgres();
    let (a, b) = replica_pair().await;
    // creates: the same observation to both at once is one landmark
    for n in 0..4u64 {
        let mut body = landmark_body(10 + n, "twin");
        body["observation_id"] = json!(format!("create-{n}"));
        let (ra, rb) = tokio::join!(
            post_json(&a, "/v1/landmarks", body.clone()),
            post_json(&b, "/v1/landmarks", body)
        );
        assert_eq!((ra.0, rb.0), (201, 201), "{} / {}", ra.1, rb.1);
        assert_eq!(ra.1["landmark_id"], rb.1["landmark_id"]);
        assert_eq!(ra.1["aspect_id"], rb.1["aspect_id"]);
    }
    let counts = a.server.registry.counts().await.unwrap();
    assert_eq!((counts.landmarks, counts.aspects), (4, 4));

    // fusions: the same observation to both at once is one aspect
    let (_, made) = post_json(&a, "/v1/landmarks", landmark_body(20, "pile")).await;
    let id = made["landmark_id"].as_str().unwrap().to_string();
    let path = format!("/v1/landmarks/{id}/aspects");
    for n in 0..6u64 {
        let body = json!({"spatiogram": spatiogram_json(&view(20, 30.0 * n as f64, n + 2)),
                          "robot_id": "r", "sensor_id": "s", "view_yaw_deg": 30.0 * n as f64,
                          "observation_id": format!("fuse-{n}")});
        let (ra, rb) = tokio::join!(
            post_json(&a, &path, body.clone()),
            post_json(&b, &path, body)
        );
        assert_eq!((ra.0, rb.0), (200, 200), "{} / {}", ra.1, rb.1);
        assert_eq!(ra.1["aspect_id"], rb.1["aspect_id"]);
    }
    let (_, detail) = crate::api::get_json(&b, &format!("/v1/landmarks/{id}")).await;
    assert_eq!(detail["aspects"], 7, "{detail}");
    a.server.shutdown().await.unwrap();
    b.server.shutdown().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[ignore = "needs PostgreSQL: LANDMARK_TEST_POSTGRES"]
async fn concurrent_fusions_from_two_replicas_lose_nothing() {
    require_postgres();
    let (a, b) = replica_pair().await;
    let (_, made) = post_json(&a, "/v1/landmarks", landmark_body(30, "beacon")).await;
    let id = made["landmark_id"].as_str().unwrap().to_string();
    let path = format!("/v1/landmarks/{id}/aspects");
    let mut writes = Vec::new();
    for n in 1..=12u64 {
        let on = if n % 2 == 0 { &a } else { &b };
        let body = json!({"spatiogram": spatiogram_json(&view(30, 20.0 * n as f64, n + 2)),
                          "robot_id": "r", "sensor_id": "s", "view_yaw_deg": 20.0 * n as f64});
        writes.push(tokio::spawn(post(
            on.http.clone(),
            format!("{}{path}", on.base),
            body,
        )));
    }
    let mut aspect_ids = Vec::new();
    for w in writes {
        let (status, body) = w.await.unwrap().expect("the replica answers");
        assert_eq!(status, 200, "{body}");
        aspect_ids.push(body["aspect_id"].as_str().unwrap().to_string());
    }
    let (_, detail) = crate::api::get_json(&a, &format!("/v1/landmarks/{id}")).await;
    assert_eq!(
        (&detail["aspects"], &detail["version"]),
        (&json!(13), &json!(13)),
        "aspects and version"
    );
    let (_, listed) = crate::api::get_json(&b, &format!("{path}?limit=100")).await;
    let stored: Vec<&str> = listed["aspects"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x["aspect_id"].as_str().unwrap())
        .collect();
    for aspect in &aspect_ids {
        assert!(stored.contains(&aspect.as_str()), "aspect {aspect} lost");
    }
    // the entry is the fold of all of them in the order they committed, which
    // is the order of their ids (a loser's retry makes its aspect anew), so a
    // rebuild gives it again, whichever replica fused last
    let entry = a.server.registry.get_landmark(&id).await.unwrap();
    let rebuilt = a.server.registry.rebuild(&id).await.unwrap();
    assert_eq!(entry.spatiogram, rebuilt.spatiogram);
    a.server.shutdown().await.unwrap();
    b.server.shutdown().await.unwrap();
}

async fn post(http: reqwest::Client, url: String, body: Value) -> Option<(u16, Value)> {
    let resp = http.post(url).json(&body).send().await.ok()?;
    let status = resp.status().as_u16();
    Some((status, resp.json().await.ok()?))
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[ignore = "needs PostgreSQL: LANDMARK_TEST_POSTGRES"]
async fn a_replica_killed_under_load_loses_nothing_and_the_other_keeps_serving() {
    require_postgres();
    let dir = tempfile::tempdir().unwrap();
    let db = crate::support::test_db(dir.path(), "replicas");
    let (mut a, a_url) = serve_process(&db, &[]);
    let (mut b, b_url) = serve_process(&db, &[]);
    let http = reqwest::Client::new();

    // Writers on both replicas until told to stop; each keeps what was
    // acknowledged (201), with the object its view shows.
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let writer = |url: String, first: u64| {
        let (http, stop) = (http.clone(), stop.clone());
        tokio::spawn(async move {
            let mut acked = Vec::new();
            let mut object = first;
            while !stop.load(std::sync::atomic::Ordering::Relaxed) {
                match post(
                    http.clone(),
                    format!("{url}/v1/landmarks"),
                    landmark_body(object, "load"),
                )
                .await
                {
                    Some((201, body)) => {
                        acked.push((body["landmark_id"].as_str().unwrap().to_string(), object))
                    }
                    Some((status, body)) => panic!("{status}: {body}"),
                    None => break, // the replica is gone
                }
                object += 2;
            }
            acked
        })
    };
    let on_a = writer(a_url.clone(), 1000);
    let on_b = writer(b_url.clone(), 1001);
    tokio::time::sleep(Duration::from_millis(1500)).await;
    a.kill().unwrap(); // SIGKILL, mid-write
    a.wait().unwrap();
    tokio::time::sleep(Duration::from_millis(500)).await;
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    let acked_a = on_a.await.unwrap();
    let acked_b = on_b.await.unwrap();
    assert!(
        acked_a.len() >= 3 && acked_b.len() >= 3,
        "the load ran: {} on A, {} on B",
        acked_a.len(),
        acked_b.len()
    );

    // B still serves, and has every landmark either replica acknowledged
    for (id, _) in acked_a.iter().chain(&acked_b) {
        let resp = http
            .get(format!("{b_url}/v1/landmarks/{id}"))
            .send()
            .await
            .unwrap();
        assert_eq!(resp.status(), 200, "acknowledged {id} lost");
    }
    let (last_a, object_a) = acked_a.last().unwrap();
    let (status, found) = post(
        http.clone(),
        format!("{b_url}/v1/query"),
        json!({"spatiogram": spatiogram_json(&view(*object_a, 0.0, 1)), "k": 1}),
    )
    .await
    .unwrap();
    assert_eq!(status, 200, "{found}");
    assert_eq!(
        found["matches"][0]["landmark_id"],
        last_a.as_str(),
        "A's last write in B's index"
    );

    // A restarted catches up: B's writes while it was down are in its index
    // and in its feed's replay
    let (mut a, a_url) = serve_process(&db, &[]);
    let (last_b, object_b) = acked_b.last().unwrap();
    let (status, found) = post(
        http.clone(),
        format!("{a_url}/v1/query"),
        json!({"spatiogram": spatiogram_json(&view(*object_b, 0.0, 1)), "k": 1}),
    )
    .await
    .unwrap();
    assert_eq!(status, 200, "{found}");
    assert_eq!(
        found["matches"][0]["landmark_id"],
        last_b.as_str(),
        "B's last write in restarted A's index"
    );
    let mut replay = http
        .get(format!("{a_url}/v1/events?after=0"))
        .send()
        .await
        .unwrap()
        .bytes_stream();
    let mut text = String::new();
    while !text.contains(last_b.as_str()) {
        let chunk = tokio::time::timeout(SEEN_WITHIN, replay.next())
            .await
            .expect("restarted A replays B's events")
            .unwrap()
            .unwrap();
        text.push_str(&String::from_utf8_lossy(&chunk));
    }
    a.kill().unwrap();
    b.kill().unwrap();
    let _ = (a.wait(), b.wait());
}
