//! Which stage of the screened top-k loses the exhaustive top-10 (BENCHMARKS.md,
//! "Fleet scale"): for each query, every candidate is scored exhaustively and by
//! each cheap stage (the screen's bound, the sweep at the zero offset on the
//! stand-in, the grid on the stand-in), and for each stage the table gives the
//! worst rank, in that stage's order, of a member of the exhaustive top-10: the
//! depth that stage must be given to keep them all.
//!
//!     cargo run --release -p spatiogram --example depth_study -- [ENTRIES] [QUERIES]

use rayon::prelude::*;
use spatiogram::screened::stand_in;
use spatiogram::{
    OriginSearch, OriginSearchParams, Prepared, Screen, ScreenParams, ScreenQuery,
    SimilarityParams, YawSearchParams,
};

mod support;

fn main() {
    let study = support::Study::from_args(10_000, 6);
    let (entries, queries) = (&study.entries, study.queries);
    let full: Vec<Prepared> = entries.par_iter().map(Prepared::new).collect();
    let stand_ins: Vec<Prepared> = entries
        .par_iter()
        .map(|e| Prepared::new(&stand_in(e)))
        .collect();
    let screen_params = ScreenParams::default();
    let set = support::screen_set(entries, &full, &screen_params);
    let sim = SimilarityParams::default();
    let k = 10;
    println!(
        "{} entries; depth each stage needs to keep the exhaustive top-{k}",
        entries.len()
    );
    println!("query | bound | sweep | grid | grid among the sweep's best 96 of the bound's best 480 | pre-grids q1 15°, q1 30°, q2 30° | grid among the pre-grid's (q1 30°) best 96 of the bound's best 480");
    for q in 0..queries {
        let (_, query) = study.nth_query(q);
        let qp = Prepared::new(&query);
        let qs = ScreenQuery::new(
            &Screen::new(&query, &qp, &screen_params),
            &screen_params,
            sim,
        );
        let search = OriginSearch::new(
            &query,
            OriginSearchParams::default(),
            YawSearchParams::default(),
        )
        .unwrap();
        let bound: Vec<f64> = (0..set.len() as u32)
            .map(|slot| set.bound(&qs, slot).unwrap_or(0.0))
            .collect();
        let sweep: Vec<f64> = stand_ins.par_iter().map(|s| search.sweep(s, sim)).collect();
        let starts: Vec<_> = stand_ins
            .par_iter()
            .map(|s| search.grid_best(s, sim))
            .collect();
        let grid: Vec<f64> = starts.iter().map(|g| g.similarity).collect();
        let exact: Vec<f64> = full
            .par_iter()
            .zip(&starts)
            .map(|(c, s)| {
                search
                    .refine(c, c, *s, sim)
                    .unwrap()
                    .estimate
                    .best
                    .similarity
            })
            .collect();
        let order = |v: &[f64], among: &[usize]| {
            let mut o = among.to_vec();
            o.sort_by(|&a, &b| v[b].total_cmp(&v[a]).then(a.cmp(&b)));
            o
        };
        let all: Vec<usize> = (0..entries.len()).collect();
        let top = order(&exact, &all)[..k].to_vec();
        let depth = |o: &[usize]| {
            top.iter()
                .map(|t| {
                    o.iter()
                        .position(|i| i == t)
                        .map_or("lost".into(), |p| (p + 1).to_string())
                })
                .max_by_key(|s| s.parse::<usize>().unwrap_or(usize::MAX))
                .unwrap()
        };
        let pre = |components: usize, step: f64| -> Vec<f64> {
            let params = OriginSearchParams {
                grid_components: components,
                grid_yaw_step_deg: step,
                ..OriginSearchParams::default()
            };
            let s = OriginSearch::new(&query, params, YawSearchParams::default()).unwrap();
            stand_ins
                .par_iter()
                .map(|c| s.grid_best(c, sim).similarity)
                .collect()
        };
        let (q1, q1c, q2c) = (pre(1, 15.0), pre(1, 30.0), pre(2, 30.0));
        let shortlist = order(&bound, &all)[..480.min(all.len())].to_vec();
        let pregridded = order(&q1c, &shortlist)[..96.min(shortlist.len())].to_vec();
        let swept = order(&sweep, &shortlist)[..96.min(shortlist.len())].to_vec();
        println!(
            "{q:>5} | {:>5} | {:>5} | {:>4} | {} | {} {} {} | {}",
            depth(&order(&bound, &all)),
            depth(&order(&sweep, &all)),
            depth(&order(&grid, &all)),
            depth(&order(&grid, &swept)),
            depth(&order(&q1, &all)),
            depth(&order(&q1c, &all)),
            depth(&order(&q2c, &all)),
            depth(&order(&grid, &pregridded)),
        );
    }
}
