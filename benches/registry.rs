//! Registry benchmarks (results in BENCHMARKS.md): ingest throughput of prebuilt
//! spatiograms against SQLite alone, query latency at 1k/10k/100k landmarks,
//! start-up time and memory per landmark.
//!
//! `cargo bench --bench registry` (add `-- --quick` for 1k and 10k only)

use std::sync::Arc;
use std::time::{Duration, Instant};

use landmark_registry::domain::format_time;
use landmark_registry::registry::{
    CreateLandmarkRequest, Probe, QueryFilter, QueryRequest, QueryResult, Registry, RegistryConfig,
};
use landmark_registry::spatiogram::Spatiogram;
use landmark_registry::wire::json::{ExportDocument, ExportedLandmark, EXPORT_FORMAT};
use landmark_registry::wire::{encode_spatiogram_blob, spatiogram_to_pb};
use synth::population::{population, query_view};

mod support;
use support::{percentile, provenance};

fn rss_bytes() -> u64 {
    std::fs::read_to_string("/proc/self/statm")
        .ok()
        .and_then(|s| {
            s.split_whitespace()
                .nth(1)
                .and_then(|v| v.parse::<u64>().ok())
        })
        .map_or(0, |pages| pages * 4096)
}

fn document(entries: &[Spatiogram]) -> ExportDocument {
    let now = format_time(0);
    ExportDocument {
        format: EXPORT_FORMAT.into(),
        exported_at: now.clone(),
        landmarks: entries
            .iter()
            .enumerate()
            .map(|(i, s)| {
                ExportedLandmark::single_view(
                    format!("bench-{i:07}"),
                    format!("pile-{}", i / 4),
                    "surveyor",
                    "surveyor-stereo",
                    &now,
                    spatiogram_to_pb(s),
                )
            })
            .collect(),
    }
}

async fn ingest_throughput(entries: &[Spatiogram]) {
    let n = 300.min(entries.len());
    let dir = tempfile::tempdir().unwrap();
    let reg = Arc::new(
        Registry::open_path(&dir.path().join("ingest.db"), RegistryConfig::default())
            .await
            .unwrap(),
    );
    let t = Instant::now();
    for s in &entries[..n] {
        reg.create_landmark(CreateLandmarkRequest {
            label: Some("x".into()),
            spatiogram: s.clone(),
            provenance: provenance("r1"),
            view_yaw_deg: None,
            observation_id: None,
        })
        .await
        .unwrap();
    }
    let sequential = n as f64 / t.elapsed().as_secs_f64();

    let t = Instant::now();
    let mut tasks = Vec::new();
    for w in 0..8 {
        let reg = reg.clone();
        let chunk: Vec<Spatiogram> = entries[..n].iter().skip(w).step_by(8).cloned().collect();
        tasks.push(tokio::spawn(async move {
            for s in chunk {
                reg.create_landmark(CreateLandmarkRequest {
                    label: None,
                    spatiogram: s,
                    provenance: provenance(&format!("r{w}")),
                    view_yaw_deg: None,
                    observation_id: None,
                })
                .await
                .unwrap();
            }
        }));
    }
    for t in tasks {
        t.await.unwrap();
    }
    let concurrent = n as f64 / t.elapsed().as_secs_f64();

    // The ceiling: the same rows (landmark + aspect + event, same blobs) written by
    // SQLite alone, one transaction each, with the registry's durability settings.
    use sqlx::sqlite::{SqliteConnectOptions, SqliteJournalMode, SqliteSynchronous};
    let options = SqliteConnectOptions::new()
        .filename(dir.path().join("raw.db"))
        .create_if_missing(true)
        .journal_mode(SqliteJournalMode::Wal)
        .synchronous(SqliteSynchronous::Full);
    let pool = sqlx::SqlitePool::connect_with(options).await.unwrap();
    sqlx::query("CREATE TABLE l (id TEXT PRIMARY KEY, d BLOB)")
        .execute(&pool)
        .await
        .unwrap();
    sqlx::query("CREATE TABLE a (id TEXT PRIMARY KEY, l TEXT, d BLOB)")
        .execute(&pool)
        .await
        .unwrap();
    sqlx::query("CREATE TABLE e (seq INTEGER PRIMARY KEY AUTOINCREMENT, l TEXT)")
        .execute(&pool)
        .await
        .unwrap();
    let blobs: Vec<Vec<u8>> = entries[..n].iter().map(encode_spatiogram_blob).collect();
    let t = Instant::now();
    for (i, b) in blobs.iter().enumerate() {
        let mut tx = pool.begin().await.unwrap();
        let id = format!("l{i}");
        sqlx::query("INSERT INTO l VALUES (?, ?)")
            .bind(&id)
            .bind(b)
            .execute(&mut *tx)
            .await
            .unwrap();
        sqlx::query("INSERT INTO a VALUES (?, ?, ?)")
            .bind(format!("a{i}"))
            .bind(&id)
            .bind(b)
            .execute(&mut *tx)
            .await
            .unwrap();
        sqlx::query("INSERT INTO e (l) VALUES (?)")
            .bind(&id)
            .execute(&mut *tx)
            .await
            .unwrap();
        tx.commit().await.unwrap();
    }
    let ceiling = n as f64 / t.elapsed().as_secs_f64();
    println!(
        "| ingest prebuilt, sequential | {sequential:.0} landmarks/s | {:.2} of SQLite alone |",
        sequential / ceiling
    );
    println!("| ingest prebuilt, 8 concurrent clients | {concurrent:.0} landmarks/s | {:.2} of SQLite alone |", concurrent / ceiling);
    println!(
        "| SQLite alone, same rows, one transaction each | {ceiling:.0} rows-sets/s | ceiling |"
    );
}

/// The service's defaults; `LR_DEPTH=shortlist,grid,levels,refine` overrides the
/// screened search's depths (for studies; levels 0 skips the middle stage).
fn bench_config() -> RegistryConfig {
    let mut config = RegistryConfig::default();
    if let Ok(depth) = std::env::var("LR_DEPTH") {
        let v: Vec<usize> = depth
            .split(',')
            .map(|x| x.parse().expect("LR_DEPTH=shortlist,grid,levels,refine"))
            .collect();
        let s = &mut config.screened;
        (s.shortlist, s.grid, s.levels, s.refine) = (v[0], v[1], v[2], v[3]);
    }
    config
}

/// The population object query number `q` views.
fn viewed_object(q: usize, objects: usize) -> usize {
    (q * 7919) % objects
}

/// Whether `result`'s best match is a copy of `object` (the population stores 4
/// copies of each object, numbered in order).
fn first_is(result: &QueryResult, object: usize) -> bool {
    let top: usize = result.matches[0].landmark_id[6..].parse().unwrap();
    top / 4 == object
}

/// A top-10 query with the service's defaults, or `exact`.
fn top10(s: Spatiogram, exact: bool) -> QueryRequest {
    QueryRequest {
        probe: Probe::Spatiogram(s),
        k: Some(10),
        estimate_yaw: None,
        measure: None,
        filter: QueryFilter::default(),
        origin_search: None,
        min_similarity: None,
        exact: Some(exact),
    }
}

async fn query_latency(size: usize) {
    let t = Instant::now();
    let (objects, entries) = population(size / 4, 4);
    let built = t.elapsed();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("query.db");
    let reg = Registry::open_path(&path, bench_config()).await.unwrap();
    let t = Instant::now();
    let report = reg.import(document(&entries)).await.unwrap();
    assert_eq!(report.imported.len(), size);
    let imported = t.elapsed();
    // Service defaults: yaw and query-origin search, the screened top-k. The
    // default queries run first, on their own: an `exact` query loads thousands of
    // descriptors, and run in between it evicts the cache a default query scores
    // from. Then the first of them again with `exact` (fewer at the larger sizes:
    // it searches until it has proven its answer), for the default's recall@10.
    let count: u64 = if size <= 10_000 { 100 } else { 40 };
    let queries: Vec<Spatiogram> = (0..count)
        .map(|q| {
            let object = viewed_object(q as usize, objects.len());
            query_view(&objects[object], (q * 47 % 360) as f64, q)
        })
        .collect();
    let exact_runs = if size <= 10_000 { 20 } else { 4 };
    let ask = |s: &Spatiogram, exact: bool| top10(s.clone(), exact);
    let (mut latencies, mut exact_latencies) = (Vec::new(), Vec::new());
    let (mut correct, mut certified, mut recall_hits, mut recall_of) = (0, 0, 0, 0);
    let mut defaults = Vec::new();
    for s in &queries {
        let t = Instant::now();
        let result = reg.query(ask(s, false)).await.unwrap();
        latencies.push(t.elapsed());
        certified += usize::from(result.exact);
        defaults.push(result);
    }
    // `exact` on the first queries, for recall, and on every wrong top-1: is it
    // the screen's (exact finds the true landmark first) or the score's (a copy of
    // another object outscores it)?
    let (mut missed, mut true_first_when_exact) = (0, 0);
    for (q, (s, result)) in queries.iter().zip(&defaults).enumerate() {
        let object = viewed_object(q, objects.len());
        let right = first_is(result, object);
        correct += usize::from(right);
        missed += usize::from(!right);
        if q >= exact_runs && right {
            continue;
        }
        let t = Instant::now();
        let proven = reg.query(ask(s, true)).await.unwrap();
        assert!(proven.exact);
        if !right {
            true_first_when_exact += usize::from(first_is(&proven, object));
        }
        if q < exact_runs {
            exact_latencies.push(t.elapsed());
            recall_of += proven.matches.len();
            recall_hits += proven
                .matches
                .iter()
                .filter(|m| {
                    result
                        .matches
                        .iter()
                        .any(|d| d.landmark_id == m.landmark_id)
                })
                .count();
        }
    }
    latencies.sort();
    exact_latencies.sort();
    let ms = |d: Duration| d.as_secs_f64() * 1e3;
    println!(
        "| query top-10, {size} landmarks (service defaults) | p50 {:.1} ms, p99 {:.1} ms | top-1 correct {correct}/{count}; proven exact {certified}/{count}; recall@10 against exact {:.3} ({exact_runs} queries) |",
        ms(percentile(&latencies, 0.5)),
        ms(percentile(&latencies, 0.99)),
        recall_hits as f64 / recall_of.max(1) as f64,
    );
    if missed > 0 {
        println!(
            "| wrong top-1, {size} landmarks | {missed} of {count} | with exact the true landmark is first in {true_first_when_exact} of them |"
        );
    }
    println!(
        "| query top-10 with exact, {size} landmarks | p50 {:.0} ms, max {:.0} ms | {exact_runs} queries; population built in {:.1} s, imported in {:.1} s |",
        ms(percentile(&exact_latencies, 0.5)),
        ms(*exact_latencies.last().unwrap()),
        built.as_secs_f64(),
        imported.as_secs_f64(),
    );
    reg.shutdown().await.unwrap();
    drop(reg);

    let before = rss_bytes();
    let t = Instant::now();
    let reg = Registry::open_path(&path, RegistryConfig::default())
        .await
        .unwrap();
    let startup = t.elapsed();
    let after = rss_bytes();
    let (count, bytes) = reg.index_stats().await;
    let from = reg.startup_stats();
    let cached = reg.cached_descriptor_bytes().await;
    println!(
        "| start-up with {count} landmarks | {:.2} s | {} entries from stored index records, {} compiled; index {:.1} KiB resident per landmark (+ {:.0} MiB of cached descriptors), RSS +{:.1} KiB per landmark |",
        startup.as_secs_f64(),
        from.from_records,
        from.compiled,
        (bytes - cached) as f64 / count as f64 / 1024.0,
        cached as f64 / (1 << 20) as f64,
        after.saturating_sub(before) as f64 / count as f64 / 1024.0,
    );
}

/// `--profile N DB [COUNT]`: opens (building it once if absent) a registry of N
/// population landmarks at DB and runs COUNT (100) default queries, for a profiler.
async fn profile_queries(size: usize, path: &std::path::Path, count: u64) {
    let (objects, entries) = population(size / 4, 4);
    let fresh = !path.exists();
    let reg = Registry::open_path(path, bench_config()).await.unwrap();
    if fresh {
        reg.import(document(&entries)).await.unwrap();
    }
    let queries: Vec<Spatiogram> = (0..count)
        .map(|q| {
            let object = viewed_object(q as usize, objects.len());
            query_view(&objects[object], (q * 47 % 360) as f64, q)
        })
        .collect();
    let (mut latencies, mut correct) = (Vec::new(), 0);
    let t = Instant::now();
    for (q, s) in queries.into_iter().enumerate() {
        let t = Instant::now();
        let result = reg.query(top10(s, false)).await.unwrap();
        latencies.push(t.elapsed());
        correct += usize::from(first_is(&result, viewed_object(q, objects.len())));
    }
    let wall = t.elapsed();
    latencies.sort();
    println!(
        "{size} landmarks, {count} queries in {:.1} s: p50 {:.1} ms, p99 {:.1} ms, top-1 correct {correct}",
        wall.as_secs_f64(),
        percentile(&latencies, 0.5).as_secs_f64() * 1e3,
        percentile(&latencies, 0.99).as_secs_f64() * 1e3
    );
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let quick = args.iter().any(|a| a == "--quick");
    if let Some(i) = args.iter().position(|a| a == "--profile") {
        let size: usize = args[i + 1].parse().expect("--profile N DB");
        let path = std::path::PathBuf::from(&args[i + 2]);
        let rt = tokio::runtime::Builder::new_multi_thread()
            .enable_all()
            .build()
            .unwrap();
        let count = args
            .get(i + 3)
            .map_or(100, |c| c.parse().expect("query count"));
        rt.block_on(profile_queries(size, &path, count));
        return;
    }
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .unwrap();
    rt.block_on(async {
        println!("| what | result | notes |\n|---|---|---|");
        let (_, entries) = population(100, 4);
        ingest_throughput(&entries).await;
        for size in [1_000, 10_000, 100_000] {
            if quick && size > 10_000 {
                continue;
            }
            query_latency(size).await;
        }
    });
}
