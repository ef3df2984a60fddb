//! PostgreSQL against SQLite, and replication lag between replicas (results in
//! BENCHMARKS.md, "PostgreSQL and replicas"): ingest throughput of prebuilt
//! spatiograms, query latency at 1k landmarks on each engine, and how long a
//! write acknowledged by one registry takes to reach another's index and feed.
//!
//! Needs a PostgreSQL server: `LANDMARK_BENCH_POSTGRES` is the URL of a
//! database it may create others from, e.g.
//!
//! ```text
//! bash tests/postgres/cluster.sh start /tmp/pg-bench 54330
//! LANDMARK_BENCH_POSTGRES=postgres://postgres@127.0.0.1:54330/postgres \
//!     cargo bench --bench replicas
//! ```

use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};

use landmark_registry::registry::{
    CreateLandmarkRequest, Probe, QueryRequest, Registry, RegistryConfig,
};
use landmark_registry::spatiogram::Spatiogram;
use synth::population::{population, query_view};

mod support;
use support::{percentile, provenance};

fn create(s: &Spatiogram, robot: &str) -> CreateLandmarkRequest {
    CreateLandmarkRequest {
        label: Some("bench".into()),
        spatiogram: s.clone(),
        provenance: provenance(robot),
        view_yaw_deg: None,
        observation_id: None,
    }
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

/// A fresh database on the server `server` (a URL ending in a database name).
fn fresh_database(server: &str, name: &str) -> PathBuf {
    let database = format!("bench_{}_{name}", std::process::id());
    let status = std::process::Command::new("psql")
        .args([server, "-v", "ON_ERROR_STOP=1", "-qc"])
        .arg(format!("CREATE DATABASE {database}"))
        .status()
        .expect("psql runs");
    assert!(status.success(), "creating {database}");
    let (base, _) = server.rsplit_once('/').expect("a URL ending in a database");
    PathBuf::from(format!("{base}/{database}"))
}

/// Landmarks/s of `n` creates one after another, and of `clients` at once.
async fn ingest(db: &std::path::Path, entries: &[Spatiogram], clients: usize) -> (f64, f64) {
    let reg = Arc::new(
        Registry::open_path(db, RegistryConfig::default())
            .await
            .unwrap(),
    );
    let half = entries.len() / 2;
    let t = Instant::now();
    for s in &entries[..half] {
        reg.create_landmark(create(s, "r1")).await.unwrap();
    }
    let sequential = half as f64 / t.elapsed().as_secs_f64();
    let t = Instant::now();
    let mut tasks = Vec::new();
    for w in 0..clients {
        let reg = reg.clone();
        let chunk: Vec<Spatiogram> = entries[half..]
            .iter()
            .skip(w)
            .step_by(clients)
            .cloned()
            .collect();
        tasks.push(tokio::spawn(async move {
            for s in chunk {
                reg.create_landmark(create(&s, &format!("r{w}")))
                    .await
                    .unwrap();
            }
        }));
    }
    for t in tasks {
        t.await.unwrap();
    }
    let concurrent = (entries.len() - half) as f64 / t.elapsed().as_secs_f64();
    reg.shutdown().await.unwrap();
    (sequential, concurrent)
}

/// Median and p99 of 20 top-10 queries (service defaults) over `size` landmarks.
async fn query(db: &std::path::Path, size: usize) -> (Duration, Duration) {
    let (objects, entries) = population(size / 4, 4);
    let reg = Registry::open_path(db, RegistryConfig::default())
        .await
        .unwrap();
    for chunk in entries.chunks(256) {
        let mut tasks = Vec::new();
        for s in chunk {
            tasks.push(reg.create_landmark(create(s, "surveyor")));
        }
        for t in futures_util::future::join_all(tasks).await {
            t.unwrap();
        }
    }
    let mut latencies = Vec::new();
    for q in 0..20u64 {
        let object = (q as usize * 7919) % objects.len();
        let s = query_view(&objects[object], (q * 47 % 360) as f64, q);
        let t = Instant::now();
        reg.query(QueryRequest::top(Probe::Spatiogram(s), 10))
            .await
            .unwrap();
        latencies.push(t.elapsed());
    }
    reg.shutdown().await.unwrap();
    latencies.sort();
    (percentile(&latencies, 0.5), percentile(&latencies, 0.99))
}

/// From a write acknowledged by one registry to the other's index having it
/// and the other's feed carrying it, for `n` writes one after another.
async fn replication_lag(db: &std::path::Path, entries: &[Spatiogram]) {
    let a = Registry::open_path(db, RegistryConfig::default())
        .await
        .unwrap();
    let b = Registry::open_path(db, RegistryConfig::default())
        .await
        .unwrap();
    let mut feed = b.subscribe();
    let (mut to_index, mut to_feed) = (Vec::new(), Vec::new());
    for s in entries {
        let made = a.create_landmark(create(s, "r1")).await.unwrap();
        let acked = Instant::now();
        while b.indexed_version(&made.landmark_id).await.is_none() {
            tokio::time::sleep(Duration::from_micros(200)).await;
        }
        to_index.push(acked.elapsed());
        loop {
            let event = tokio::time::timeout(Duration::from_secs(10), feed.recv())
                .await
                .expect("B's feed carries A's write")
                .unwrap();
            if event.landmark_id == made.landmark_id {
                break;
            }
        }
        to_feed.push(acked.elapsed());
    }
    to_index.sort();
    to_feed.sort();
    for (what, lags) in [("index", &to_index), ("change feed", &to_feed)] {
        println!(
            "| replication lag, A's ack → B's {what} | p50 {:.1} ms, p99 {:.1} ms, max {:.1} ms | {} writes one after another |",
            ms(percentile(lags, 0.5)),
            ms(percentile(lags, 0.99)),
            ms(*lags.last().unwrap()),
            lags.len(),
        );
    }
    a.shutdown().await.unwrap();
    b.shutdown().await.unwrap();
}

fn main() {
    let Some(server) = std::env::var("LANDMARK_BENCH_POSTGRES")
        .ok()
        .filter(|s| !s.is_empty())
    else {
        eprintln!(
            "replicas bench: set LANDMARK_BENCH_POSTGRES to a PostgreSQL URL \
             (e.g. `bash tests/postgres/cluster.sh start /tmp/pg-bench 54330`, then \
             LANDMARK_BENCH_POSTGRES=postgres://postgres@127.0.0.1:54330/postgres); not run"
        );
        return;
    };
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .unwrap();
    rt.block_on(async {
        let (_, entries) = population(150, 4);
        let dir = tempfile::tempdir().unwrap();
        println!("| measurement | result | notes |\n|---|---|---|");

        let sqlite = ingest(&dir.path().join("ingest.db"), &entries, 8).await;
        let postgres = ingest(&fresh_database(&server, "ingest"), &entries, 8).await;
        for (what, s, p) in [
            ("sequential", sqlite.0, postgres.0),
            ("8 concurrent clients", sqlite.1, postgres.1),
        ] {
            println!(
                "| ingest prebuilt, {what}, PostgreSQL | {p:.0} landmarks/s | {:.2} of SQLite's {s:.0}/s in the same run |",
                p / s
            );
        }

        let size = 1000;
        let sqlite = query(&dir.path().join("query.db"), size).await;
        let postgres = query(&fresh_database(&server, "query"), size).await;
        println!(
            "| query top-10, {size} landmarks, PostgreSQL | p50 {:.1} ms, p99 {:.1} ms | SQLite in the same run: p50 {:.1} ms, p99 {:.1} ms |",
            ms(postgres.0),
            ms(postgres.1),
            ms(sqlite.0),
            ms(sqlite.1)
        );

        replication_lag(&fresh_database(&server, "lag"), &entries[..200]).await;
    });
}
