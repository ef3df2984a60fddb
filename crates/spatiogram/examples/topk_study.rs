//! Why the exact top-10-of-10k query with yaw cannot be made much faster by bounds,
//! and what an approximate first stage would give instead (BENCHMARKS.md,
//! "Spatiogram core"). Uses the benchmark's 10k population.
//!
//!     cargo run --release --example topk_study
//!
//! Part A, for the benchmark's three queries: the k-th best exact score, how many
//! candidates an upper bound that is within a factor 1/f of every candidate's exact
//! score would still have to search (those with exact ≥ f·kth), and how many the
//! two rotation-free bounds of the crate keep (bound ≥ kth).
//!
//! Part B, for 24 queries: an approximate screen (not in the crate) that ranks all
//! candidates by a rotation-invariant coarse histogram of (bin, height, distance
//! from the yaw axis) and runs the exact search on the best M only; recall of the
//! exact top-10 and how often the lists are identical.

use std::collections::BTreeMap;
use std::time::Instant;

use rayon::prelude::*;
use spatiogram::{
    top_k, Prepared, SimilarityParams, Spatiogram, TopKParams, YawSearch, YawSearchParams,
};
use synth::population::{population, query_view};

fn main() {
    let start = Instant::now();
    let (objects, entries) = population(2500, 4);
    let stored: Vec<Prepared> = entries.iter().map(Prepared::new).collect();
    let candidates: Vec<(u32, &Prepared)> = stored
        .iter()
        .enumerate()
        .map(|(i, p)| (i as u32, p))
        .collect();
    println!(
        "population of {} built in {:.1} s",
        stored.len(),
        start.elapsed().as_secs_f64()
    );
    part_a(&objects, &stored);
    part_b(&objects, &entries, &stored, &candidates);
}

fn part_a(objects: &[synth::cloud::CloudObject], stored: &[Prepared]) {
    let p = SimilarityParams::default();
    let fractions = [1.0, 0.9, 0.8, 0.7, 0.6, 0.5];
    println!("\nPart A: candidates an exact method must still search");
    println!("query | kth | exact ≥ f·kth for f = {fractions:?} | CS ≥ kth | pair ≥ kth");
    for &qi in &[17usize, 801, 1999] {
        let q = Prepared::new(&query_view(&objects[qi], 2.2f64.to_degrees(), qi as u64));
        let search = YawSearch::new(&q, YawSearchParams::default()).expect("default params");
        let rows: Vec<(f64, f64, f64)> = stored
            .par_iter()
            .map(|c| {
                (
                    search.search(c, p, false).best.similarity,
                    q.upper_bound_cs(c, p),
                    q.upper_bound(c, p),
                )
            })
            .collect();
        let mut exact: Vec<f64> = rows.iter().map(|r| r.0).collect();
        exact.sort_by(|a, b| b.total_cmp(a));
        let kth = exact[9];
        let within: Vec<usize> = fractions
            .iter()
            .map(|f| exact.iter().filter(|&&v| v >= kth * f).count())
            .collect();
        let cs = rows.iter().filter(|r| r.1 >= kth).count();
        let pair = rows.iter().filter(|r| r.2 >= kth).count();
        println!(
            "{qi} | {kth:.3} (best {:.3}) | {within:?} | {cs} | {pair}",
            exact[0]
        );
    }
}

fn part_b(
    objects: &[synth::cloud::CloudObject],
    entries: &[Spatiogram],
    stored: &[Prepared],
    candidates: &[(u32, &Prepared)],
) {
    let screens: Vec<Screen> = entries.par_iter().map(Screen::new).collect();
    let params = TopKParams {
        k: 10,
        ..TopKParams::default()
    };
    let sizes = [25usize, 50, 100, 200, 400];
    let (mut recall, mut identical, mut top4) = ([0usize; 5], [0usize; 5], [0usize; 5]);
    let queries: Vec<usize> = (0..24).map(|i| i * 101 + 17).collect();
    let (mut screen_secs, mut exact_secs) = (0.0, 0.0);
    for (n, &qi) in queries.iter().enumerate() {
        let spatiogram = query_view(&objects[qi], (37.0 + 53.0 * n as f64) % 360.0, qi as u64);
        let q = Prepared::new(&spatiogram);
        let t = Instant::now();
        let exact = top_k(&q, candidates, &params).expect("valid query").0;
        exact_secs += t.elapsed().as_secs_f64();
        let t = Instant::now();
        let qs = Screen::new(&spatiogram);
        let mut ranked: Vec<(f64, u32)> = screens
            .par_iter()
            .enumerate()
            .map(|(i, s)| (qs.score(s), i as u32))
            .collect();
        ranked.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
        screen_secs += t.elapsed().as_secs_f64();
        let truth: Vec<u32> = (0..4).map(|k| (qi * 4 + k) as u32).collect();
        for (s, &m) in sizes.iter().enumerate() {
            let subset: Vec<(u32, &Prepared)> = ranked[..m]
                .iter()
                .map(|&(_, id)| (id, &stored[id as usize]))
                .collect();
            let approx = top_k(&q, &subset, &params).expect("valid query").0;
            recall[s] += approx
                .iter()
                .filter(|a| exact.iter().any(|e| e.id == a.id))
                .count();
            identical[s] += usize::from(approx == exact);
            top4[s] += usize::from(approx[..4].iter().all(|a| truth.contains(&a.id)));
        }
    }
    let n = queries.len();
    println!("\nPart B: approximate screen, then the exact search on the best M ({n} queries)");
    println!(
        "exact pruned search {:.0} ms per query; screen (unoptimised, 2 threads) {:.1} ms",
        1e3 * exact_secs / n as f64,
        1e3 * screen_secs / n as f64
    );
    println!("M | recall of the exact top-10 | identical lists | top-4 = the 4 stored copies");
    for (s, m) in sizes.iter().enumerate() {
        println!(
            "{m} | {:.1}% | {}/{n} | {}/{n}",
            100.0 * recall[s] as f64 / (10 * n) as f64,
            identical[s],
            top4[s]
        );
    }
}

/// A rotation-invariant coarse histogram per channel: mass per (bin, 10 cm height
/// slab, 10 cm shell of distance from the yaw axis), each component spread over the
/// cells by its marginal spreads; scored by the Bhattacharyya coefficient.
struct Screen {
    channels: Vec<Vec<(u32, f64)>>,
}

impl Screen {
    const CELL: f64 = 0.1;

    fn new(h: &Spatiogram) -> Self {
        let channels = h
            .channels()
            .iter()
            .map(|channel| {
                let mut cells: BTreeMap<u32, f64> = BTreeMap::new();
                for bin in channel.bins() {
                    for c in bin.mixture().components() {
                        let (m, cov) = (c.gaussian.mean_array(), c.gaussian.cov_upper());
                        let weight = bin.n() * c.weight;
                        let height = (m[1], cov[3].sqrt());
                        let radius = (m[0].hypot(m[2]), (0.5 * (cov[0] + cov[5])).sqrt());
                        for (yi, fy) in spread(height, f64::NEG_INFINITY) {
                            for (ri, fr) in spread(radius, 0.0) {
                                let key = (u32::from(bin.index()) << 16)
                                    | ((((yi + 128) as u32) & 0xff) << 8)
                                    | ((ri as u32) & 0xff);
                                *cells.entry(key).or_default() += weight * fy * fr;
                            }
                        }
                    }
                }
                cells
                    .into_iter()
                    .filter(|&(_, v)| v > 1e-9)
                    .map(|(k, v)| (k, v.sqrt()))
                    .collect()
            })
            .collect();
        Self { channels }
    }

    fn score(&self, other: &Screen) -> f64 {
        let mut total = 0.0;
        for (a, b) in self.channels.iter().zip(&other.channels) {
            let (mut i, mut j) = (0, 0);
            while i < a.len() && j < b.len() {
                match a[i].0.cmp(&b[j].0) {
                    std::cmp::Ordering::Less => i += 1,
                    std::cmp::Ordering::Greater => j += 1,
                    std::cmp::Ordering::Equal => {
                        total += a[i].1 * b[j].1;
                        i += 1;
                        j += 1;
                    }
                }
            }
        }
        total / self.channels.len() as f64
    }
}

/// Cells of width `Screen::CELL` within ±3σ of `mean` (and above `floor`), with the
/// normal mass in each.
fn spread((mean, sigma): (f64, f64), floor: f64) -> impl Iterator<Item = (i32, f64)> {
    let cell = Screen::CELL;
    let lo = ((mean - 3.0 * sigma).max(floor) / cell).floor() as i32;
    let hi = ((mean + 3.0 * sigma) / cell).floor() as i32;
    (lo..=hi).map(move |i| {
        let at = |x: f64| normal_cdf((x - mean) / sigma);
        (i, at(f64::from(i + 1) * cell) - at(f64::from(i) * cell))
    })
}

/// Φ(x) by Abramowitz–Stegun 7.1.26 (|error| < 1.5e-7): plenty for a screen.
fn normal_cdf(x: f64) -> f64 {
    let z = x / std::f64::consts::SQRT_2;
    let t = 1.0 / (1.0 + 0.327_591_1 * z.abs());
    let poly = ((((1.061_405_429 * t - 1.453_152_027) * t + 1.421_413_741) * t - 0.284_496_736)
        * t
        + 0.254_829_592)
        * t;
    let erf = 1.0 - poly * (-z * z).exp();
    0.5 * (1.0 + if z >= 0.0 { erf } else { -erf })
}
