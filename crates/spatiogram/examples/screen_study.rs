//! How well the height-slab screen (`spatiogram::screen`) bounds and ranks the
//! origin-and-yaw search on the benchmarks' population, built with the service's
//! recipe (rgYn8, σ₀ = 5 cm): for each query, the true landmark's rank by the
//! bound, how many candidates a best-first search must fully search before the
//! bound certifies its top-10, and the recall of the exact top-10 when only the
//! best M by the bound are searched.
//!
//!     cargo run --release -p spatiogram --example screen_study -- [ENTRIES] [QUERIES]

use std::time::Instant;

use rayon::prelude::*;
use spatiogram::{
    OriginSearch, OriginSearchParams, Prepared, ScreenParams, ScreenQuery, SimilarityParams,
    YawSearchParams,
};

mod support;

fn main() {
    let t = Instant::now();
    let study = support::Study::from_args(2000, 8);
    let (entries, queries) = (&study.entries, study.queries);
    let prepared: Vec<Prepared> = entries.par_iter().map(Prepared::new).collect();
    let screen_params = ScreenParams {
        slab_m: std::env::var("SLAB_M")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(ScreenParams::default().slab_m),
        ..ScreenParams::default()
    };
    let screens: Vec<_> = entries
        .par_iter()
        .zip(&prepared)
        .map(|(s, p)| spatiogram::Screen::new(s, p, &screen_params))
        .collect();
    let cells: usize = screens.iter().map(|s| s.parts().3.len()).sum();
    println!(
        "{} entries built in {:.1} s; screen {:.0} cells ({:.1} KiB) per entry",
        entries.len(),
        t.elapsed().as_secs_f64(),
        cells as f64 / screens.len() as f64,
        screens.iter().map(|s| s.heap_bytes()).sum::<usize>() as f64
            / screens.len() as f64
            / 1024.0
    );
    let mut set = spatiogram::ScreenSet::default();
    for s in &screens {
        set.push(s);
    }
    println!(
        "screen set {:.2} KiB per entry",
        set.heap_bytes() as f64 / set.len() as f64 / 1024.0
    );
    let sim = SimilarityParams::default();
    let k = 10;
    println!("query | true rank by bound | searched to certify top-{k} | recall@{k} for M = 10, 20, 50, 100 | bound of 10th / exact 10th | screen ms");
    for q in 0..queries {
        let (object, query) = study.nth_query(q);
        let qp = Prepared::new(&query);
        let qs = ScreenQuery::new(
            &spatiogram::Screen::new(&query, &qp, &screen_params),
            &screen_params,
            sim,
        );
        let t = Instant::now();
        let bounds: Vec<f64> = (0..set.len() as u32)
            .map(|slot| set.bound(&qs, slot).unwrap_or(0.0))
            .collect();
        let screen_ms = t.elapsed().as_secs_f64() * 1e3;
        for (slot, s) in screens.iter().enumerate() {
            let (a, b) = (set.bound(&qs, slot as u32).unwrap(), qs.bound(s).unwrap());
            assert!(
                a >= b && a - b < 1e-6,
                "the set bounds like the screens: {a} vs {b}"
            );
        }
        let search = OriginSearch::new(
            &query,
            OriginSearchParams::default(),
            YawSearchParams::default(),
        )
        .unwrap();
        let t = Instant::now();
        let exact: Vec<f64> = prepared
            .par_iter()
            .map(|c| search.search(c, sim).unwrap().estimate.best.similarity)
            .collect();
        if q == 0 {
            println!(
                "(origin search: {:.0} µs of CPU per candidate)",
                t.elapsed().as_secs_f64() * 2e6 / prepared.len() as f64
            );
        }
        let violations = bounds
            .iter()
            .zip(&exact)
            .filter(|(b, e)| **b < **e - 1e-12)
            .count();
        assert_eq!(violations, 0, "the screen must bound every exact score");
        let mut by_exact: Vec<usize> = (0..exact.len()).collect();
        by_exact.sort_by(|&a, &b| exact[b].total_cmp(&exact[a]));
        let top: Vec<usize> = by_exact[..k].to_vec();
        let mut by_bound: Vec<usize> = (0..bounds.len()).collect();
        by_bound.sort_by(|&a, &b| bounds[b].total_cmp(&bounds[a]));
        let truth_rank = by_bound
            .iter()
            .position(|&i| i / 4 == object)
            .unwrap_or(usize::MAX);
        // Best-first: search in bound order until the k-th best so far beats the
        // next bound.
        let mut found: Vec<f64> = Vec::new();
        let mut certified_after = None;
        for (n, &i) in by_bound.iter().enumerate() {
            if found.len() >= k && found[k - 1] >= bounds[i] {
                certified_after = Some(n);
                break;
            }
            found.push(exact[i]);
            found.sort_by(|a, b| b.total_cmp(a));
        }
        let recall = |m: usize| {
            let searched: Vec<usize> = by_bound[..m.min(by_bound.len())].to_vec();
            let mut best: Vec<usize> = searched;
            best.sort_by(|&a, &b| exact[b].total_cmp(&exact[a]));
            best.truncate(k);
            best.iter().filter(|i| top.contains(i)).count() as f64 / k as f64
        };
        println!(
            "{q:>5} | {truth_rank:>4} | {:>6} | {:.2} {:.2} {:.2} {:.2} | {:.3} / {:.3} | {screen_ms:.2}",
            certified_after.map_or("never".to_string(), |n| n.to_string()),
            recall(10),
            recall(20),
            recall(50),
            recall(100),
            bounds[by_bound[k - 1]],
            exact[top[k - 1]],
        );
    }
}
