//! What the origin search's grid stage may run on: the full spatiograms (the
//! reference) or stand-ins with their mixtures merged (`spatiogram::reduced`),
//! and at which yaw spacing. For each variant, on the benchmarks' population
//! built with the service's recipe: CPU per candidate of each stage, how the
//! scores compare with the reference's, and the top-10 and top-1 they give.
//!
//!     cargo run --release -p spatiogram --example origin_study -- [ENTRIES] [QUERIES]

use std::time::Instant;

use rayon::prelude::*;
use spatiogram::{
    reduced, OriginSearch, OriginSearchParams, Prepared, SimilarityParams, YawSearchParams,
};

mod support;

/// A screened top-k: the best `m1` by the screen's bound get the grid stage on
/// stand-ins, the best `m2` of those by the grid's score get refined. Prints the
/// recall of this variant's exhaustive top-k and whether the truth survived.
#[allow(clippy::too_many_arguments)]
fn pipeline(
    query: &spatiogram::Spatiogram,
    entries: &[spatiogram::Spatiogram],
    full: &[Prepared],
    starts: &[spatiogram::origin::GridBest],
    exhaustive: &[f64],
    k: usize,
    object: usize,
    name: &str,
) {
    use spatiogram::{Screen, ScreenParams, ScreenQuery, ScreenSet};
    let params = ScreenParams::default();
    let mut set = ScreenSet::default();
    for (e, p) in entries.iter().zip(full) {
        set.push(&Screen::new(e, p, &params));
    }
    let qs = ScreenQuery::new(
        &Screen::new(query, &Prepared::new(query), &params),
        &params,
        SimilarityParams::default(),
    );
    let bounds: Vec<f64> = (0..set.len() as u32)
        .map(|s| set.bound(&qs, s).unwrap_or(0.0))
        .collect();
    let mut by_bound: Vec<usize> = (0..bounds.len()).collect();
    by_bound.sort_by(|&a, &b| bounds[b].total_cmp(&bounds[a]));
    let mut by_exhaustive: Vec<usize> = (0..exhaustive.len()).collect();
    by_exhaustive.sort_by(|&a, &b| exhaustive[b].total_cmp(&exhaustive[a]));
    let truth = by_exhaustive[0] / 4 == object;
    // how deep each ordering must go to hold the exhaustive top-k
    let depth = |key: &dyn Fn(usize) -> f64| {
        let mut order: Vec<usize> = (0..exhaustive.len()).collect();
        order.sort_by(|&a, &b| key(b).total_cmp(&key(a)));
        by_exhaustive[..k]
            .iter()
            .map(|i| order.iter().position(|j| j == i).unwrap())
            .max()
            .unwrap()
    };
    let singles: Vec<Prepared> = entries
        .par_iter()
        .map(|e| Prepared::new(&reduced(e, 1)))
        .collect();
    let key_of = |across_m: f64, along_m: f64, step_m: f64, yaw_step: f64| -> Vec<f64> {
        let search = spatiogram::OriginSearch::new(
            query,
            OriginSearchParams {
                across_m,
                along_m,
                step_m,
                grid_components: 1,
                grid_yaw_step_deg: yaw_step,
                ..OriginSearchParams::default()
            },
            YawSearchParams::default(),
        )
        .unwrap();
        singles
            .par_iter()
            .map(|c| search.grid_best(c, SimilarityParams::default()).similarity)
            .collect()
    };
    let t = std::time::Instant::now();
    let zero_key = key_of(0.0, 0.0, 0.2, 15.0);
    let t_zero = t.elapsed().as_secs_f64() * 1e6 / entries.len() as f64;
    let t = std::time::Instant::now();
    let five_key = key_of(0.2, 0.4, 0.4, 15.0);
    let t_five = t.elapsed().as_secs_f64() * 1e6 / entries.len() as f64;
    let t = std::time::Instant::now();
    let c1_key = key_of(0.2, 0.4, 0.2, 15.0);
    let t_c1 = t.elapsed().as_secs_f64() * 1e6 / entries.len() as f64;
    let t = std::time::Instant::now();
    let coarse_key = key_of(0.2, 0.4, 0.2, 30.0);
    let t_coarse = t.elapsed().as_secs_f64() * 1e6 / entries.len() as f64;
    println!(
        "  key µs/cand: zero {t_zero:.1}, 3x1 {t_five:.1}, c1 15 offsets {t_c1:.1}, c1 30° {t_coarse:.1}; depths zero {}, 3x1 {}, c1 {}, c1 30° {}",
        depth(&|i| zero_key[i]),
        depth(&|i| five_key[i]),
        depth(&|i| c1_key[i]),
        depth(&|i| coarse_key[i]),
    );
    let mut line = format!(
        "  {name}: truth top-1 exhaustively {truth}; top-{k} depth by screen {}, by grid {};",
        depth(&|i| bounds[i]),
        depth(&|i| starts[i].similarity),
    );
    for m1 in [100, 160, 400] {
        for m2 in [20, 32, 40] {
            let mut picked: Vec<usize> = by_bound[..m1.min(by_bound.len())].to_vec();
            picked.sort_by(|&a, &b| starts[b].similarity.total_cmp(&starts[a].similarity));
            picked.truncate(m2);
            picked.sort_by(|&a, &b| exhaustive[b].total_cmp(&exhaustive[a]));
            picked.truncate(k);
            let recall = picked
                .iter()
                .filter(|i| by_exhaustive[..k].contains(i))
                .count();
            let kept_truth = picked.first() == by_exhaustive.first();
            line += &format!(" {m1}/{m2}: {recall}{}", if kept_truth { "" } else { "!" });
        }
    }
    println!("{line}");
}

struct Variant {
    name: String,
    params: OriginSearchParams,
    /// Components per bin of the candidates' stand-ins (0: the full candidates).
    candidate_components: usize,
    /// The refinement's levels on the stand-ins too (only its last yaw search on
    /// the full candidates).
    levels_on_stand_in: bool,
}

fn main() {
    let study = support::Study::from_args(2000, 8);
    let (objects, entries, queries) = (&study.objects, &study.entries, study.queries);
    let full: Vec<Prepared> = entries.par_iter().map(Prepared::new).collect();
    let comps = |p: &[Prepared]| {
        p.iter().map(Prepared::component_count).sum::<usize>() as f64 / p.len() as f64
    };
    println!(
        "{} entries, {:.0} components each",
        entries.len(),
        comps(&full)
    );
    let mut variants = vec![Variant {
        name: "full grid, 10°".into(),
        params: OriginSearchParams::default(),
        candidate_components: 0,
        levels_on_stand_in: false,
    }];
    for (g, c, step, levels_on_stand_in) in
        [(1, 2, 15.0, false), (1, 2, 15.0, true), (2, 4, 15.0, true)]
    {
        variants.push(Variant {
            levels_on_stand_in,
            name: format!(
                "grid q{g}/c{c}, {step}°{}",
                if levels_on_stand_in {
                    ", levels on c"
                } else {
                    ""
                }
            ),
            params: OriginSearchParams {
                grid_components: g,
                grid_yaw_step_deg: step,
                ..OriginSearchParams::default()
            },
            candidate_components: c,
        });
    }
    let stand_ins: Vec<Option<Vec<Prepared>>> = variants
        .iter()
        .map(|v| {
            (v.candidate_components > 0).then(|| {
                entries
                    .par_iter()
                    .map(|e| Prepared::new(&reduced(e, v.candidate_components)))
                    .collect()
            })
        })
        .collect();
    let sim = SimilarityParams::default();
    let k = 10;
    // per variant: grid s, refine s, Σ(score − reference), candidates 0.01 below, recall, top-1
    let mut totals = vec![(0.0f64, 0.0f64, 0.0f64, 0usize, 0.0f64, 0usize); variants.len()];
    let mut reference: Vec<f64> = Vec::new();
    for q in 0..queries {
        let object = (q * 977 + 13) % objects.len();
        let azimuth = (q as f64 * 47.0 + 20.0) % 360.0;
        let query = study.query(object, azimuth, q as u64);
        for (v, variant) in variants.iter().enumerate() {
            let search =
                OriginSearch::new(&query, variant.params, YawSearchParams::default()).unwrap();
            let grid_on = stand_ins[v].as_ref().unwrap_or(&full);
            let t = Instant::now();
            let starts: Vec<_> = grid_on
                .par_iter()
                .map(|c| search.grid_best(c, sim))
                .collect();
            let grid_s = t.elapsed().as_secs_f64();
            let t = Instant::now();
            let levels_on = if variant.levels_on_stand_in {
                grid_on
            } else {
                &full
            };
            let scores: Vec<f64> = full
                .par_iter()
                .zip(levels_on)
                .zip(&starts)
                .map(|((c, l), s)| {
                    search
                        .refine(l, c, *s, sim)
                        .unwrap()
                        .estimate
                        .best
                        .similarity
                })
                .collect();
            let refine_s = t.elapsed().as_secs_f64();
            if v == 0 {
                reference = scores.clone();
            }
            let top = |s: &[f64]| {
                let mut order: Vec<usize> = (0..s.len()).collect();
                order.sort_by(|&a, &b| s[b].total_cmp(&s[a]));
                order.truncate(k);
                order
            };
            let (mine, theirs) = (top(&scores), top(&reference));
            if v > 0 && std::env::var("PIPELINE").is_ok() {
                pipeline(
                    &query,
                    entries,
                    &full,
                    &starts,
                    &scores,
                    k,
                    object,
                    &variant.name,
                );
            }
            let t = &mut totals[v];
            t.0 += grid_s;
            t.1 += refine_s;
            t.2 += scores
                .iter()
                .zip(&reference)
                .map(|(a, b)| a - b)
                .sum::<f64>();
            t.3 += scores
                .iter()
                .zip(&reference)
                .filter(|(a, b)| **a < **b - 0.01)
                .count();
            t.4 += mine.iter().filter(|i| theirs.contains(i)).count() as f64 / k as f64;
            t.5 += usize::from(mine[0] / 4 == object);
        }
    }
    let n = (entries.len() * queries) as f64;
    println!("variant | grid µs/cand (2 threads) | refine µs/cand | mean Δscore | share 0.01 below | recall@{k} vs full | top-1");
    for (v, t) in variants.iter().zip(&totals) {
        println!(
            "{} | {:.0} | {:.0} | {:+.4} | {:.3} | {:.3} | {}/{queries}",
            v.name,
            t.0 * 1e6 / n,
            t.1 * 1e6 / n,
            t.2 / n,
            t.3 as f64 / n,
            t.4 / queries as f64,
            t.5
        );
    }
}
