//! Query throughput and latency of both transports under concurrent load on
//! loopback, at 10k landmarks (results in BENCHMARKS.md).
//!
//! `cargo bench --bench load` (`-- --landmarks N --clients C --requests R`)

use std::sync::Arc;
use std::time::{Duration, Instant};

use landmark_registry::api::server::{Server, ServerConfig};
use landmark_registry::domain::format_time;
use landmark_registry::wire::json::{ExportDocument, ExportedLandmark, EXPORT_FORMAT};
use landmark_registry::wire::pb::landmark_registry_client::LandmarkRegistryClient;
use landmark_registry::wire::{pb, spatiogram_to_pb};
use synth::population::{population, query_view};

fn arg(name: &str, default: usize) -> usize {
    let args: Vec<String> = std::env::args().collect();
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1))
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn summarise(name: &str, mut latencies: Vec<Duration>, wall: Duration) {
    latencies.sort();
    let pct =
        |p: f64| latencies[((latencies.len() - 1) as f64 * p).round() as usize].as_secs_f64() * 1e3;
    println!(
        "| {name} | {:.2} req/s | p50 {:.0} ms | p99 {:.0} ms | {} requests |",
        latencies.len() as f64 / wall.as_secs_f64(),
        pct(0.5),
        pct(0.99),
        latencies.len()
    );
}

fn main() {
    let landmarks = arg("--landmarks", 10_000);
    let clients = arg("--clients", 4);
    let requests = arg("--requests", 48);
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .unwrap();
    rt.block_on(async move {
        let dir = tempfile::tempdir().unwrap();
        let server = Server::start(ServerConfig {
            db: dir.path().join("load.db"),
            http_addr: "127.0.0.1:0".parse().unwrap(),
            grpc_addr: "127.0.0.1:0".parse().unwrap(),
            ..ServerConfig::default()
        })
        .await
        .unwrap();
        let (objects, entries) = population(landmarks / 4, 4);
        let now = format_time(0);
        let doc = ExportDocument {
            format: EXPORT_FORMAT.into(),
            exported_at: now.clone(),
            landmarks: entries
                .iter()
                .enumerate()
                .map(|(i, s)| {
                    ExportedLandmark::single_view(
                        format!("load-{i:07}"),
                        format!("pile-{}", i / 4),
                        "surveyor",
                        "surveyor-stereo",
                        &now,
                        spatiogram_to_pb(s),
                    )
                })
                .collect(),
        };
        server.registry.import(doc).await.unwrap();
        let probes: Arc<Vec<pb::Spatiogram>> = Arc::new(
            (0..32u64)
                .map(|q| spatiogram_to_pb(&query_view(&objects[(q as usize * 7919) % objects.len()], (q * 47 % 360) as f64, q)))
                .collect(),
        );
        // One untimed pass over the probes first, so that neither transport's
        // figures carry the cold start (the cache, the import's last writes):
        // measured first, gRPC used to pay it.
        let mut warm = LandmarkRegistryClient::connect(format!("http://{}", server.grpc_addr))
            .await
            .unwrap();
        for probe in probes.iter() {
            warm
                .query(pb::QueryRequest {
                    probe: Some(pb::query_request::Probe::Spatiogram(probe.clone())),
                    k: 10,
                    ..Default::default()
                })
                .await
                .unwrap();
        }
        println!(
            "{landmarks} landmarks, {clients} concurrent clients, {requests} top-10 queries with yaw per transport (after one untimed pass over the {} probes)\n",
            probes.len()
        );
        println!("| transport | throughput | p50 | p99 | n |\n|---|---|---|---|---|");

        // gRPC: one channel per client (HTTP/2 multiplexes anyway).
        let start = Instant::now();
        let mut tasks = Vec::new();
        for c in 0..clients {
            let addr = format!("http://{}", server.grpc_addr);
            let probes = probes.clone();
            tasks.push(tokio::spawn(async move {
                let mut client = LandmarkRegistryClient::connect(addr).await.unwrap();
                let mut lat = Vec::new();
                for r in (c..requests).step_by(clients) {
                    let t = Instant::now();
                    client
                        .query(pb::QueryRequest {
                            probe: Some(pb::query_request::Probe::Spatiogram(probes[r % probes.len()].clone())),
                            k: 10,
                            ..Default::default()
                        })
                        .await
                        .unwrap();
                    lat.push(t.elapsed());
                }
                lat
            }));
        }
        let mut all = Vec::new();
        for t in tasks {
            all.extend(t.await.unwrap());
        }
        summarise("gRPC Query", all, start.elapsed());

        let start = Instant::now();
        let mut tasks = Vec::new();
        for c in 0..clients {
            let url = format!("http://{}/v1/query", server.http_addr);
            let probes = probes.clone();
            tasks.push(tokio::spawn(async move {
                let http = reqwest::Client::new();
                let mut lat = Vec::new();
                for r in (c..requests).step_by(clients) {
                    let body = serde_json::json!({"spatiogram": probes[r % probes.len()], "k": 10});
                    let t = Instant::now();
                    let resp = http.post(&url).json(&body).send().await.unwrap();
                    assert!(resp.status().is_success());
                    resp.bytes().await.unwrap();
                    lat.push(t.elapsed());
                }
                lat
            }));
        }
        let mut all = Vec::new();
        for t in tasks {
            all.extend(t.await.unwrap());
        }
        summarise("REST POST /v1/query", all, start.elapsed());
        server.shutdown().await.unwrap();
    });
}
