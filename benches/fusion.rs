//! Fusion over an entry's life (issue 27; results in BENCHMARKS.md, "Fusion
//! over a fleet's life"):
//! - `history`: the latency of one more prebuilt aspect into one entry as its
//!   history grows to `--aspects` (1, 10, 100, 1,000, 10,000), in process;
//! - `clients`: `--clients` gRPC clients adding `--aspects` prebuilt aspects to
//!   one entry through a real server on loopback; every answer counted, the
//!   first and last 100 fusions' p50 compared, the aspects counted again after
//!   a restart.
//!
//! `cargo bench --bench fusion -- history --aspects 10000 [--unknown-yaw]`
//! `cargo bench --bench fusion -- clients --clients 8 --aspects 1000 [--unknown-yaw]`

use std::sync::Arc;
use std::time::{Duration, Instant};

use landmark_registry::api::server::{Server, ServerConfig};
use landmark_registry::registry::{
    AddAspectRequest, CreateLandmarkRequest, Registry, RegistryConfig,
};
use landmark_registry::spatiogram::Spatiogram;
use landmark_registry::wire::pb::landmark_registry_client::LandmarkRegistryClient;
use landmark_registry::wire::{pb, spatiogram_to_pb};
use synth::cloud::{CloudObject, ViewSampling, DEBRIS_PALETTE};

mod support;
use support::{percentile, provenance};

fn arg(name: &str, default: usize) -> usize {
    let args: Vec<String> = std::env::args().collect();
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1))
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn flag(name: &str) -> bool {
    std::env::args().any(|a| a == name)
}

/// Views of one object all round (a pool the fusions cycle through), with
/// their true yaws.
fn views(count: usize) -> Vec<(Spatiogram, f64)> {
    let object = CloudObject::random(11, &DEBRIS_PALETTE);
    (0..count)
        .map(|i| {
            let yaw = (i as f64 * 137.5) % 360.0;
            let s = object
                .view(
                    yaw.to_radians(),
                    &ViewSampling {
                        samples: 3000,
                        seed: i as u64,
                        ..ViewSampling::default()
                    },
                )
                .spatiogram(&Default::default())
                .unwrap();
            (s, yaw)
        })
        .collect()
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

/// p50 of `latencies` (unsorted) in ms.
fn p50(latencies: &[Duration]) -> f64 {
    let mut sorted = latencies.to_vec();
    sorted.sort();
    ms(percentile(&sorted, 0.5))
}

async fn history(aspects: usize, unknown_yaw: bool) {
    let dir = tempfile::tempdir().unwrap();
    let reg = Registry::open_path(&dir.path().join("fusion.db"), RegistryConfig::default())
        .await
        .unwrap();
    let pool = views(64);
    let id = reg
        .create_landmark(CreateLandmarkRequest {
            label: Some("depot".into()),
            spatiogram: pool[0].0.clone(),
            provenance: provenance("surveyor"),
            view_yaw_deg: Some(pool[0].1),
            observation_id: None,
        })
        .await
        .unwrap()
        .landmark_id;
    println!(
        "| aspects in the entry | p50 of the next 10 fusions | max | ({} yaw) |",
        if unknown_yaw { "unknown" } else { "known" }
    );
    println!("|---|---|---|---|");
    let checkpoints = [1usize, 10, 100, 1_000, 10_000];
    let mut held = 0usize;
    let mut around = Vec::new();
    let started = Instant::now();
    for n in 1..aspects + 10 {
        let (s, yaw) = &pool[n % pool.len()];
        let t = Instant::now();
        let r = reg
            .add_aspect(AddAspectRequest {
                landmark_id: id.clone(),
                spatiogram: s.clone(),
                provenance: provenance("robot"),
                // the first 8 known, so the entry has a frame to estimate against
                view_yaw_deg: (!unknown_yaw || n < 8).then_some(*yaw),
                observation_id: None,
            })
            .await
            .unwrap();
        let took = t.elapsed();
        held += usize::from(!r.in_entry);
        if let Some(&c) = checkpoints.iter().find(|&&c| n >= c && n < c + 10) {
            around.push(took);
            if n == c + 9 {
                let max = around.iter().max().copied().unwrap_or_default();
                println!("| {c} | {:.1} ms | {:.1} ms | |", p50(&around), ms(max));
                around.clear();
            }
        }
        if n % 1000 == 0 {
            eprintln!("{n} aspects, {:.0} s", started.elapsed().as_secs_f64());
        }
    }
    println!(
        "{} fusions in {:.1} s; {held} held out",
        aspects + 8,
        started.elapsed().as_secs_f64()
    );
}

async fn start(db: &std::path::Path) -> Server {
    Server::start(ServerConfig {
        db: db.to_path_buf(),
        http_addr: "127.0.0.1:0".parse().unwrap(),
        grpc_addr: "127.0.0.1:0".parse().unwrap(),
        ..ServerConfig::default()
    })
    .await
    .unwrap()
}

async fn clients(clients: usize, aspects: usize, unknown_yaw: bool) {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("fusion.db");
    let server = start(&db).await;
    let pool: Arc<Vec<(pb::Spatiogram, f64)>> = Arc::new(
        views(64)
            .into_iter()
            .map(|(s, y)| (spatiogram_to_pb(&s), y))
            .collect(),
    );
    let url = format!("http://{}", server.grpc_addr);
    let mut first = LandmarkRegistryClient::connect(url.clone()).await.unwrap();
    let provenance = |robot: String| pb::Provenance {
        robot_id: robot.clone(),
        sensor_id: format!("{robot}-stereo"),
        ..Default::default()
    };
    let id = first
        .create_landmark(pb::CreateLandmarkRequest {
            label: "depot".into(),
            spatiogram: Some(pool[0].0.clone()),
            provenance: Some(provenance("surveyor".into())),
            view_yaw_deg: Some(pool[0].1),
            ..Default::default()
        })
        .await
        .unwrap()
        .into_inner()
        .landmark_id;
    // the entry's frame: its first views with known yaws
    for (s, yaw) in pool.iter().take(8).skip(1) {
        first
            .add_aspect(pb::AddAspectRequest {
                landmark_id: id.clone(),
                spatiogram: Some(s.clone()),
                provenance: Some(provenance("surveyor".into())),
                view_yaw_deg: Some(*yaw),
                ..Default::default()
            })
            .await
            .unwrap();
    }
    let per_client = aspects / clients;
    let started = Instant::now();
    let mut tasks = Vec::new();
    for c in 0..clients {
        let (url, id, pool) = (url.clone(), id.clone(), pool.clone());
        tasks.push(tokio::spawn(async move {
            let mut client = LandmarkRegistryClient::connect(url).await.unwrap();
            let mut done = Vec::new();
            for i in 0..per_client {
                let (s, yaw) = &pool[(c * per_client + i) % pool.len()];
                let t = Instant::now();
                let answer = client
                    .add_aspect(pb::AddAspectRequest {
                        landmark_id: id.clone(),
                        spatiogram: Some(s.clone()),
                        provenance: Some(provenance(format!("robot-{c}"))),
                        view_yaw_deg: (!unknown_yaw).then_some(*yaw),
                        observation_id: format!("robot-{c}-{i}"),
                    })
                    .await;
                done.push((t, t.elapsed(), answer.is_ok()));
            }
            done
        }));
    }
    let mut all = Vec::new();
    for t in tasks {
        all.extend(t.await.unwrap());
    }
    let wall = started.elapsed();
    // in the order they were answered
    all.sort_by_key(|(t, took, _)| *t + *took);
    let answered = all.iter().filter(|(_, _, ok)| *ok).count();
    let latencies: Vec<Duration> = all.iter().map(|(_, took, _)| *took).collect();
    let head = p50(&latencies[..100.min(latencies.len())]);
    let tail = p50(&latencies[latencies.len().saturating_sub(100)..]);
    let mut sorted = latencies.clone();
    sorted.sort();
    println!(
        "| {clients} clients, {} aspects ({} yaw) | {answered}/{} answered | {:.1} aspects/s | p50 {:.0} ms | p99 {:.0} ms | first 100 p50 {head:.0} ms | last 100 p50 {tail:.0} ms ({:.2}×) |",
        all.len(),
        if unknown_yaw { "unknown" } else { "known" },
        all.len(),
        answered as f64 / wall.as_secs_f64(),
        ms(percentile(&sorted, 0.5)),
        ms(percentile(&sorted, 0.99)),
        tail / head,
    );
    server.shutdown().await.unwrap();
    let again = start(&db).await;
    let kept = again
        .registry
        .get_landmark(&id)
        .await
        .unwrap()
        .summary
        .aspects;
    println!(
        "after a restart: {kept} aspects in the entry's landmark (expected {})",
        8 + answered
    );
    again.shutdown().await.unwrap();
}

fn main() {
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .unwrap();
    let unknown_yaw = flag("--unknown-yaw");
    if flag("clients") {
        rt.block_on(clients(
            arg("--clients", 8),
            arg("--aspects", 1000),
            unknown_yaw,
        ));
    } else {
        rt.block_on(history(arg("--aspects", 1000), unknown_yaw));
    }
}
