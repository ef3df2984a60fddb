//! How well cheap estimates predict the full search's score, and what a stage
//! between the grid and the full search buys (BENCHMARKS.md, "Fleet scale").
//! Part 1: per estimate, the depth in its order (among the grid's best 300) that
//! keeps the exhaustive top-10, and its cost per candidate. Part 2: the screened
//! pipeline (bound → shortlist → sweep → grid on G → a middle stage on N → the
//! full search on M) simulated for several depths: recall@10 and the CPU it costs.
//!
//!     cargo run --release -p spatiogram --example estimate_study -- [ENTRIES] [QUERIES]

use std::time::Instant;

use rayon::prelude::*;
use spatiogram::{
    reduced, GridBest, OriginSearch, OriginSearchParams, Precision, Prepared, Screen, ScreenParams,
    ScreenQuery, SimilarityParams, YawSearchParams,
};

mod support;

/// Values of `est` for `among`, and the CPU µs per candidate it took.
fn timed(among: &[usize], est: &(dyn Fn(usize) -> f64 + Sync)) -> (Vec<f64>, f64) {
    let t0 = Instant::now();
    let values: Vec<f64> = among.par_iter().map(|&i| est(i)).collect();
    let threads = rayon::current_num_threads() as f64;
    (
        values,
        t0.elapsed().as_secs_f64() * 1e6 * threads / among.len() as f64,
    )
}

fn order(v: &[f64], among: &[usize]) -> Vec<usize> {
    let mut o = among.to_vec();
    o.sort_by(|&a, &b| v[b].total_cmp(&v[a]).then(a.cmp(&b)));
    o
}

fn main() {
    let study = support::Study::from_args(10_000, 6);
    let (entries, queries) = (&study.entries, study.queries);
    let n = entries.len();
    // each way of preparing every entry: CPU µs per entry, mean heap bytes
    let prepare_all = |prepare: fn(&spatiogram::Spatiogram) -> Prepared| {
        let t0 = Instant::now();
        let all: Vec<Prepared> = entries.par_iter().map(prepare).collect();
        let cpu = t0.elapsed().as_secs_f64() * 1e6 * rayon::current_num_threads() as f64;
        let bytes = all.iter().map(|p| p.heap_bytes()).sum::<usize>() as f64 / n as f64;
        (all, cpu / n as f64, bytes)
    };
    let (full, full_us, full_bytes) = prepare_all(Prepared::new);
    let (_, scored_us, scored_bytes) = prepare_all(Prepared::without_bounds);
    println!(
        "Prepared::new of a full entry: {full_us:.1} µs CPU, {full_bytes:.0} heap bytes; {:.0} components on average",
        full.iter().map(|p| p.component_count()).sum::<usize>() as f64 / n as f64
    );
    println!(
        "Prepared::without_bounds (what the registry's index holds): {scored_us:.1} µs CPU, {scored_bytes:.0} heap bytes"
    );
    let stand = |m: usize| -> Vec<Prepared> {
        entries
            .par_iter()
            .map(|e| Prepared::new(&reduced(e, m)))
            .collect()
    };
    let s2 = stand(2);
    let screen_params = ScreenParams::default();
    let set = support::screen_set(entries, &full, &screen_params);
    let sim = SimilarityParams::default();
    let k = 10;
    let pool = 400;
    println!("{n} entries, top-{k}");
    let mut recalls: std::collections::BTreeMap<String, (f64, f64)> = Default::default();
    for q in 0..queries {
        let (_, query) = study.nth_query(q);
        let search = OriginSearch::new(
            &query,
            OriginSearchParams::default(),
            YawSearchParams::default(),
        )
        .unwrap();
        let qp = Prepared::new(&query);
        let qs = ScreenQuery::new(
            &Screen::new(&query, &qp, &screen_params),
            &screen_params,
            sim,
        );
        let all: Vec<usize> = (0..n).collect();
        let bound_all = || -> Vec<f64> {
            (0..n as u32)
                .map(|slot| set.bound(&qs, slot).unwrap_or(0.0))
                .collect()
        };
        let fastest = (0..10)
            .map(|_| {
                let t0 = Instant::now();
                std::hint::black_box(bound_all());
                t0.elapsed().as_secs_f64() * 1e3
            })
            .fold(f64::INFINITY, f64::min);
        println!("  bound of every entry, one thread: {fastest:.2} ms (fastest of 10)");
        let bound = bound_all();
        // sweeps: the grid's yaws at a few offsets (x across, z along the view)
        let grid_query = Prepared::new(&reduced(&query, 2));
        let sweep_at = |offsets: &[[f64; 2]], step_deg: f64| -> (Vec<f64>, f64) {
            let n = (360.0 / step_deg).round() as usize;
            let yaws: Vec<f64> = (0..n)
                .map(|i| i as f64 * std::f64::consts::TAU / n as f64)
                .collect();
            let t0 = Instant::now();
            let v: Vec<f64> = s2
                .par_iter()
                .map(|s| {
                    grid_query
                        .similarities_at_offsets(s, &yaws, offsets, sim, Precision::Coarse)
                        .into_iter()
                        .flatten()
                        .fold(f64::NEG_INFINITY, f64::max)
                })
                .collect();
            let us =
                t0.elapsed().as_secs_f64() * 1e6 * rayon::current_num_threads() as f64 / n as f64;
            (v, us / s2.len() as f64 * n as f64)
        };
        let sweeps = [
            ("sweep 0, 15°", sweep_at(&[[0.0, 0.0]], 15.0)),
            (
                "sweep 0 ±z0.2, 15°",
                sweep_at(&[[0.0, 0.0], [0.0, -0.2], [0.0, 0.2]], 15.0),
            ),
            (
                "sweep 0 ±z0.2 ±z0.4, 15°",
                sweep_at(
                    &[[0.0, 0.0], [0.0, -0.2], [0.0, 0.2], [0.0, -0.4], [0.0, 0.4]],
                    15.0,
                ),
            ),
            (
                "sweep 0 ±z0.2, 30°",
                sweep_at(&[[0.0, 0.0], [0.0, -0.2], [0.0, 0.2]], 30.0),
            ),
            (
                "sweep 0 ±x0.2 ±z0.2, 30°",
                sweep_at(
                    &[[0.0, 0.0], [0.0, -0.2], [0.0, 0.2], [-0.2, 0.0], [0.2, 0.0]],
                    30.0,
                ),
            ),
        ];
        let sweep = sweeps[4].1 .0.clone();
        let starts: Vec<GridBest> = s2.par_iter().map(|s| search.grid_best(s, sim)).collect();
        let grid: Vec<f64> = starts.iter().map(|g| g.similarity).collect();
        let (exact, full_us) = timed(&all, &|i| {
            search
                .refine(&full[i], &full[i], starts[i], sim)
                .unwrap()
                .estimate
                .best
                .similarity
        });
        let top = order(&exact, &all)[..k].to_vec();
        let among = order(&grid, &all)[..pool].to_vec();
        let depth_in = |v: &[f64]| {
            let o = order(v, &all);
            top.iter()
                .map(|t| o.iter().position(|i| i == t).unwrap() + 1)
                .max()
                .unwrap()
        };
        println!(
            "query {q}: s_1 {:.4}, s_k {:.4}, full search {full_us:.0} µs; depth by bound {}, sweep {}, grid {}",
            exact[top[0]],
            exact[top[k - 1]],
            depth_in(&bound),
            depth_in(&sweep),
            depth_in(&grid),
        );
        for (name, (v, us)) in &sweeps {
            let by_bound = order(&bound, &all);
            let rest = order(v, &by_bound[64..480]);
            let mut kept: Vec<usize> = by_bound[..64].to_vec();
            kept.extend(&rest[..64]);
            let lost = top.iter().filter(|t| !kept.contains(t)).count();
            println!(
                "  {name:<26} depth {:>5}, {us:>5.1} µs; lost from a grid set of 128: {lost}",
                depth_in(v)
            );
            let e = recalls.entry(format!("kept with {name}")).or_default();
            e.0 += (k - lost) as f64 / k as f64;
            e.1 += 1.0;
        }
        let mut mids: Vec<(&str, Vec<f64>)> = vec![("grid", grid.clone())];
        let estimates: [(&str, &(dyn Fn(usize) -> f64 + Sync)); 2] = [
            ("levels on stand-in 2", &|i| {
                search
                    .refine_levels(&s2[i], starts[i], sim, Precision::Coarse)
                    .similarity
            }),
            ("levels on full", &|i| {
                search
                    .refine_levels(&full[i], starts[i], sim, Precision::Full)
                    .similarity
            }),
        ];
        for (name, est) in estimates {
            let (values, us) = timed(&among, est);
            let mut v = vec![f64::NEG_INFINITY; n];
            for (&i, &x) in among.iter().zip(&values) {
                v[i] = x;
            }
            let o = order(&v, &among);
            let depth = top
                .iter()
                .map(|t| o.iter().position(|i| i == t).map_or(9999, |p| p + 1))
                .max()
                .unwrap();
            println!("  {name:<28} depth {depth:>4}, {us:>6.1} µs");
            mids.push((name, v));
        }
        // the pipeline: a shortlist by bound; of it, a share of G by bound, the
        // rest by the sweep; the grid on those G; a middle stage on the grid's best
        // N; the full search on the middle stage's best M
        let by_bound = order(&bound, &all);
        for shortlist in [480usize, 960] {
            for g in [96usize, 128, 192, 256] {
                for share in [2usize, 4] {
                    let b = g / share;
                    let mut to_grid: Vec<usize> = by_bound[..b].to_vec();
                    let rest = order(&sweep, &by_bound[b..shortlist]);
                    to_grid.extend(&rest[..g - b]);
                    let gridded = order(&grid, &to_grid);
                    let lost_before = top.iter().filter(|t| !to_grid.contains(t)).count();
                    let e = recalls
                        .entry(format!(
                            "S {shortlist:>3} G {g:>3} 1/{share} by bound: kept by the grid set"
                        ))
                        .or_default();
                    e.0 += (k - lost_before) as f64 / k as f64;
                    e.1 += 1.0;
                    // adaptive depth: the full search in the middle stage's order
                    // while its estimate reaches the running k-th score less δ
                    if let Some((_, v)) = mids.iter().find(|(n, _)| *n == "levels on stand-in 2") {
                        let mid = order(v, &gridded[..64.min(g)]);
                        for delta in [0.0, 0.01, 0.02, 0.04] {
                            for cap in [32usize, 48, 64] {
                                let mut found: Vec<f64> = Vec::new();
                                let mut chosen = Vec::new();
                                for &i in mid.iter().take(cap) {
                                    let t = if found.len() >= k {
                                        found[k - 1]
                                    } else {
                                        f64::NEG_INFINITY
                                    };
                                    if chosen.len() >= 2 * k && v[i] < t - delta {
                                        break;
                                    }
                                    chosen.push(i);
                                    found.push(exact[i]);
                                    found.sort_by(|a, b| b.total_cmp(a));
                                }
                                let hit = top.iter().filter(|t| chosen.contains(t)).count();
                                let key = format!(
                                    "S {shortlist:>3} G {g:>3} 1/{share} by bound | adaptive δ {delta:.2} cap {cap:>2}"
                                );
                                let e = recalls.entry(key.clone()).or_default();
                                e.0 += hit as f64 / k as f64;
                                e.1 += 1.0;
                                let e = recalls.entry(format!("{key} searched")).or_default();
                                e.0 += chosen.len() as f64;
                                e.1 += 1.0;
                            }
                        }
                    }
                    for (name, v) in &mids {
                        for nmid in [64usize, 96, 128] {
                            if nmid > g || (*name == "grid" && nmid != g) {
                                continue;
                            }
                            let mid = order(v, &gridded[..nmid.min(pool)]);
                            for m in [16usize, 20, 24, 32] {
                                let chosen = &mid[..m];
                                let hit = top.iter().filter(|t| chosen.contains(t)).count();
                                let key = format!(
                                    "S {shortlist:>3} G {g:>3} 1/{share} by bound | {name:<22} N {nmid:>3} | M {m:>2}"
                                );
                                let e = recalls.entry(key).or_default();
                                e.0 += hit as f64 / k as f64;
                                e.1 += 1.0;
                            }
                        }
                    }
                }
            }
        }
    }
    println!("\npipeline | mean recall@{k}");
    for (key, (sum, count)) in &recalls {
        println!("{key} | {:.3}", sum / count);
    }
}
