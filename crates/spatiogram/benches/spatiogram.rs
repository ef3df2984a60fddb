//! Criterion benchmarks of the spatiogram core (results in BENCHMARKS.md).
//!
//! `cargo bench --bench spatiogram`

use std::hint::black_box;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};
use spatiogram::{
    build_spatiogram, top_k, top_k_exhaustive, BuildParams, Prepared, SimilarityParams, TopKParams,
    YawSearch, YawSearchParams,
};
use synth::cloud::{CloudObject, ViewSampling, DEBRIS_PALETTE};
use synth::population::{fused_views, population, query_view, sampling};

/// 10k stored landmarks: 2,500 random debris objects fused from four views,
/// each stored at four "sites" as perturbed copies.
fn registry(count: usize) -> (Vec<CloudObject>, Vec<Prepared>) {
    let (objects, entries) = population(count / 4, 4);
    (objects, entries.iter().map(Prepared::new).collect())
}

fn bench_build(c: &mut Criterion) {
    // 100k points whose colours cover all 32 bins of every channel.
    let object = CloudObject::random(5, &DEBRIS_PALETTE);
    let mut view = object.view(
        0.3,
        &ViewSampling {
            samples: 300_000,
            ..ViewSampling::default()
        },
    );
    view.positions.truncate(100_000);
    view.colours.truncate(100_000);
    for (i, colour) in view.colours.iter_mut().enumerate() {
        let t = (i % 997) as f64 / 997.0;
        *colour = [
            (40.0 + 200.0 * t) as u8,
            (220.0 - 180.0 * t) as u8,
            (20.0 + 230.0 * (1.0 - t) * t * 4.0) as u8,
        ];
    }
    let values = view.rgy_values();
    let params = BuildParams::default();
    let mut group = c.benchmark_group("build");
    group
        .sample_size(20)
        .measurement_time(Duration::from_secs(8));
    group.bench_function("100k_points_3_channels_m4_2_threads", |b| {
        b.iter(|| {
            build_spatiogram(black_box(&view.positions), black_box(&values), &params).unwrap()
        })
    });
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    group.bench_function("100k_points_3_channels_m4_1_thread", |b| {
        b.iter(|| {
            one.install(|| {
                build_spatiogram(black_box(&view.positions), black_box(&values), &params).unwrap()
            })
        })
    });
    group.finish();
}

fn bench_similarity(c: &mut Criterion) {
    let object = CloudObject::random(11, &DEBRIS_PALETTE);
    let entry = Prepared::new(&fused_views(
        &object,
        &[0.0, 45.0, 90.0, 135.0, 180.0, 225.0, 270.0, 315.0],
        3,
    ));
    let query = Prepared::new(
        &object
            .view(1.0, &sampling(77))
            .spatiogram(&BuildParams::default())
            .unwrap(),
    );
    eprintln!(
        "8-aspect entry: {} components; query: {} components",
        entry.component_count(),
        query.component_count()
    );
    let p = SimilarityParams::default();
    let mut group = c.benchmark_group("similarity");
    group.bench_function("rho_mm_view_vs_8_aspect_entry", |b| {
        b.iter(|| black_box(&query).similarity(black_box(&entry), p))
    });
    group.bench_function("upper_bound_cs", |b| {
        b.iter(|| black_box(&query).upper_bound_cs(black_box(&entry), p))
    });
    group.bench_function("upper_bound_pairwise", |b| {
        b.iter(|| black_box(&query).upper_bound(black_box(&entry), p))
    });
    let grid = YawSearch::new(&query, YawSearchParams::default()).unwrap();
    group.bench_function("yaw_search_per_candidate", |b| {
        b.iter(|| grid.search(black_box(&entry), p, false))
    });
    group.finish();
}

fn bench_top_k(c: &mut Criterion) {
    let (objects, stored) = registry(10_000);
    let candidates: Vec<(u32, &Prepared)> = stored
        .iter()
        .enumerate()
        .map(|(i, p)| (i as u32, p))
        .collect();
    let comps: usize = stored.iter().map(|p| p.component_count()).sum();
    eprintln!(
        "10k registry: {:.1} components per landmark",
        comps as f64 / stored.len() as f64
    );
    // Query views of a few landmarks from unseen azimuths, another sampling and light.
    let queries: Vec<Prepared> = [17usize, 801, 1999]
        .iter()
        .map(|&i| Prepared::new(&query_view(&objects[i], 2.2f64.to_degrees(), i as u64)))
        .collect();
    let params = TopKParams {
        k: 10,
        ..TopKParams::default()
    };
    for q in &queries {
        let (fast, stats) = top_k(q, &candidates, &params).unwrap();
        let slow = top_k_exhaustive(q, &candidates, &params).unwrap();
        assert_eq!(fast, slow, "pruned search must equal exhaustive search");
        eprintln!(
            "top-10 stats: {stats:?}; best id {} sim {:.3}",
            fast[0].id, fast[0].similarity
        );
    }
    let mut group = c.benchmark_group("top_k");
    group
        .sample_size(20)
        .measurement_time(Duration::from_secs(10));
    let mut i = 0;
    group.bench_function("top10_of_10k_with_yaw", |b| {
        b.iter(|| {
            i += 1;
            top_k(&queries[i % queries.len()], black_box(&candidates), &params).unwrap()
        })
    });
    // With a similarity floor (as the registry's auto mode uses for k = 1): the
    // floor is the pruning threshold from the first candidate on.
    let floored = |k: usize, floor: f64| TopKParams {
        k,
        min_similarity: Some(floor),
        ..params
    };
    for (name, k, floor) in [
        ("top10_of_10k_with_yaw_floor_0.4", 10, 0.4),
        ("top1_of_10k_with_yaw_floor_0.5_auto_mode", 1, 0.5),
    ] {
        let p = floored(k, floor);
        let (fast, stats) = top_k(&queries[0], &candidates, &p).unwrap();
        assert_eq!(
            fast,
            top_k_exhaustive(&queries[0], &candidates, &p).unwrap()
        );
        eprintln!("{name}: {} matches; {stats:?}", fast.len());
        group.bench_function(name, |b| {
            b.iter(|| {
                i += 1;
                top_k(&queries[i % queries.len()], black_box(&candidates), &p).unwrap()
            })
        });
    }
    let no_yaw = TopKParams {
        yaw: None,
        ..params
    };
    group.bench_function("top10_of_10k_as_given_no_yaw", |b| {
        b.iter(|| top_k(&queries[0], black_box(&candidates), &no_yaw).unwrap())
    });
    group.sample_size(10);
    group.bench_function("exhaustive_top10_of_10k_with_yaw", |b| {
        b.iter(|| top_k_exhaustive(&queries[0], black_box(&candidates), &params).unwrap())
    });
    group.finish();
}

criterion_group!(benches, bench_build, bench_similarity, bench_top_k);
criterion_main!(benches);
