//! The recognition benchmark (issue 4) at full size: renders the data set once, then
//! runs the paper's recipe, the improvements step by step, the final pipeline and
//! the final pipeline with one improvement taken out at a time, and prints each
//! report and a Markdown summary table (the source of BENCHMARKS.md).
//!
//!     cargo run --release --example recognition
//!     cargo run --release --example recognition -- --scale 0.5 --step 45 --only improved
//!
//! `--scale` renders at a fraction of the presets' resolution, `--step` sets the
//! query azimuth step in degrees (default 22.5), `--only NAME` runs the recipes
//! whose name contains NAME, `--dump` prints every query's outcome.

use std::time::Instant;

use spatiogram::{BinModel, CovarianceFloor, Measure, Scheme};
use synth::recognition::{BenchmarkConfig, Dataset, Recipe, RecognitionReport, TranslationSearch};
use vision::{CentreDepth, OriginMode};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let (mut scale, mut step) = (1.0, 22.5);
    let mut only: Option<String> = None;
    let mut dump_outcomes = false;
    let mut args = std::env::args().skip(1);
    while let Some(arg) = args.next() {
        let mut value = || args.next().ok_or(format!("{arg} needs a value"));
        match arg.as_str() {
            "--scale" => scale = value()?.parse()?,
            "--step" => step = value()?.parse()?,
            "--only" => only = Some(value()?),
            "--dump" => dump_outcomes = true,
            other => return Err(format!("unknown argument {other}").into()),
        }
    }
    let config = BenchmarkConfig::reduced(scale, step);

    let start = Instant::now();
    let data = Dataset::render(&config)?;
    println!(
        "rendered {} enrolment entries and {} queries (scale {scale}, queries every {step}°) in {:.1} s\n",
        data.entries.len(),
        data.query_count(),
        start.elapsed().as_secs_f64()
    );

    let mut recipes = steps();
    recipes.extend(leave_one_out());
    if let Some(part) = &only {
        recipes.retain(|r| r.name.contains(part.as_str()));
    }

    let mut rows = Vec::new();
    for recipe in &recipes {
        let start = Instant::now();
        let report = data.evaluate(recipe)?;
        println!("{report}  ({:.1} s)\n", start.elapsed().as_secs_f64());
        if dump_outcomes {
            dump(&report);
        }
        if recipe.name == "improved" || recipe.name == "0 paper" {
            println!(
                "per landmark ({}):\n{}",
                recipe.name,
                report.per_landmark(&report.spatiogram)
            );
        }
        rows.push(report.markdown_row());
    }
    println!("| recipe | top-1 | yaw error median / p90 (correct top-1) | histogram top-1 |");
    println!("|---|---|---|---|");
    for row in rows {
        println!("{row}");
    }
    Ok(())
}

/// The paper's recipe, then one improvement added at a time, ending at the final one.
fn steps() -> Vec<Recipe> {
    let paper = Recipe::paper();
    let mut r = paper.clone();
    let mut out = vec![r.clone().named("0 paper")];
    r.ground_clearance_m = Some(0.03);
    out.push(r.clone().named("1 + ground filter"));
    r.pipeline.centre = CentreDepth::WindowQuantile { q: 0.05 };
    out.push(r.clone().named("2 + window-quantile centre depth"));
    r.pipeline.origin = OriginMode::Axis { depth_ratio: 1.0 };
    out.push(r.clone().named("3 + origin on the estimated axis"));
    r.pipeline.build.scheme = Scheme::rgyn(32).expect("valid");
    out.push(r.clone().named("4 + relative luma (rgYn32)"));
    r.pipeline.build.scheme = Scheme::rgyn(8).expect("valid");
    out.push(r.clone().named("5 + 8 bins per channel (rgYn8)"));
    r.pipeline.build.floor = CovarianceFloor {
        sigma0: 0.05,
        ..CovarianceFloor::default()
    };
    out.push(r.clone().named("6 + covariance floor 5 cm"));
    r.enrol_origin_known = true;
    out.push(r.clone().named("7 + known enrolment axis"));
    r.translation = Some(TranslationSearch::standard());
    out.push(r.clone().named("8 + query origin search"));
    assert_eq!(
        Recipe {
            name: String::new(),
            ..r
        },
        Recipe {
            name: String::new(),
            ..Recipe::improved()
        },
        "the last step is the final recipe"
    );
    out
}

/// The final recipe with one improvement taken out (or one knob changed) at a time.
fn leave_one_out() -> Vec<Recipe> {
    let base = Recipe::improved();
    let with = |name: &str, change: &dyn Fn(&mut Recipe)| {
        let mut r = base.clone().named(name);
        change(&mut r);
        r
    };
    vec![
        base.clone().named("improved"),
        with("improved − ground filter", &|r| {
            r.ground_clearance_m = None
        }),
        with("improved − window-quantile (centre patch)", &|r| {
            r.pipeline.centre = CentreDepth::Patch
        }),
        with(
            "improved − estimated axis (front-surface query origin)",
            &|r| r.pipeline.origin = OriginMode::FrontSurface,
        ),
        with("improved − relative luma (rgY8)", &|r| {
            r.pipeline.build.scheme = Scheme::rgy(8).expect("valid")
        }),
        with("improved − coarse bins (rgYn32)", &|r| {
            r.pipeline.build.scheme = Scheme::rgyn(32).expect("valid")
        }),
        with("improved − floor (σ₀ = 1 cm)", &|r| {
            r.pipeline.build.floor = CovarianceFloor::default()
        }),
        with("improved − known enrolment axis", &|r| {
            r.enrol_origin_known = false
        }),
        with("improved − query origin search", &|r| {
            r.translation = None
        }),
        with("improved, single-Gaussian bins", &|r| {
            r.pipeline.build.model = BinModel::Single
        }),
        with("improved, raw ρ", &|r| r.similarity.measure = Measure::Raw),
        with("improved, oracle query origin (diagnostic)", &|r| {
            r.oracle_query_origin = true;
            r.translation = None;
        }),
    ]
}

fn dump(report: &RecognitionReport) {
    for o in &report.outcomes {
        let name = &report.landmark_names[o.landmark];
        let truth = o
            .ranking
            .iter()
            .position(|r| report.entries[r.entry].landmark == o.landmark);
        let top = o.ranking.first();
        println!(
            "{name:>24} az {:6.1}: top {:>28} {:.3} yaw {:6.1} offset {:?} | true entry rank {:?}",
            o.azimuth_deg,
            top.map_or("-".into(), |t| report.entries[t.entry].label.clone()),
            top.map_or(0.0, |t| t.similarity),
            top.and_then(|t| t.yaw_deg).unwrap_or(f64::NAN),
            top.map(|t| t.offset_m),
            truth,
        );
    }
}
