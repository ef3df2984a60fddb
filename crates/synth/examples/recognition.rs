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
//!
//! `--mixed` runs the fleet mix instead ([`BenchmarkConfig::mixed`]: 4 sites,
//! focal lengths 400–1600 px, baselines 6–20 cm, 0.8–6 m, queries under another
//! light); `--stereo` takes depth from the rendered pairs through the service's
//! matcher with the per-frame disparity range (`vision::window_disparity`,
//! `RangePolicy::Auto`) instead of the renderer's ground truth.
//! `--axis-noise σ` moves every known enrolment axis by Gaussian noise of σ metres
//! per horizontal axis (the axis as a robot's map pose would place it);
//! `--registration` prints how far registration puts each view's origin.

use std::time::Instant;

use std::sync::Arc;

use spatiogram::{BinModel, CovarianceFloor, Measure, Scheme};
use synth::recognition::{
    BenchmarkConfig, Dataset, DepthSource, Recipe, RecognitionReport, TranslationSearch,
};
use vision::{window_disparity, CentreDepth, OriginMode, RangePolicy, SgmParams};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let (mut scale, mut step) = (1.0, 22.5);
    let mut only: Option<String> = None;
    let mut dump_outcomes = false;
    let mut axis_noise_m = 0.0;
    let (mut mixed, mut stereo, mut registration_check) = (false, false, false);
    let mut args = std::env::args().skip(1);
    while let Some(arg) = args.next() {
        let mut value = || args.next().ok_or(format!("{arg} needs a value"));
        match arg.as_str() {
            "--scale" => scale = value()?.parse()?,
            "--step" => step = value()?.parse()?,
            "--only" => only = Some(value()?),
            "--dump" => dump_outcomes = true,
            "--mixed" => mixed = true,
            "--stereo" => stereo = true,
            "--registration" => registration_check = true,
            "--axis-noise" => axis_noise_m = value()?.parse()?,
            other => return Err(format!("unknown argument {other}").into()),
        }
    }
    let mut config = if mixed {
        BenchmarkConfig {
            scale,
            ..BenchmarkConfig::mixed()
        }
    } else {
        BenchmarkConfig::reduced(scale, step)
    };
    if stereo {
        config.depth = DepthSource::Disparity(Arc::new(|frame| {
            let window = frame.window.expect("captured frames show their landmark");
            window_disparity(
                &frame.left,
                &frame.right,
                &frame.rig.camera(),
                window,
                &SgmParams::default(),
                RangePolicy::Auto,
            )
            .map(|(d, _)| d)
            .unwrap_or_else(|_| vec![f32::NAN; frame.disparity.len()])
        }));
    }

    let start = Instant::now();
    let data = Dataset::render(&config)?;
    println!(
        "rendered {} enrolment entries and {} queries (scale {scale}, queries every {step}°) in {:.1} s\n",
        data.entries.len(),
        data.query_count(),
        start.elapsed().as_secs_f64()
    );

    let mut recipes = if mixed {
        let no_axis = |name: &str| {
            let mut r = Recipe::improved().named(name);
            r.enrol_origin_known = false;
            r
        };
        let mut registered = no_axis("improved − known axis + registration");
        registered.fusion.registration = Some(spatiogram::RegistrationParams::default());
        let mut known_chroma = Recipe::improved().named("improved + yaw from chroma");
        known_chroma.yaw_cue = spatiogram::YawCue::Chroma;
        vec![
            Recipe::paper().named("0 paper"),
            Recipe::improved(),
            known_chroma,
            no_axis("improved − known enrolment axis"),
            registered,
            Recipe::service(),
        ]
    } else {
        let mut all = steps();
        all.extend(leave_one_out());
        all
    };
    if let Some(part) = &only {
        recipes.retain(|r| r.name.contains(part.as_str()));
    }
    for r in &mut recipes {
        r.enrol_axis_noise_m = axis_noise_m;
    }

    if registration_check {
        check_registration(&data)?;
    }
    let mut rows = Vec::new();
    for recipe in &recipes {
        let start = Instant::now();
        let report = data.evaluate(recipe)?;
        println!("{report}  ({:.1} s)\n", start.elapsed().as_secs_f64());
        if dump_outcomes {
            dump(&report);
        }
        ambiguity(&report);
        if recipe.name.starts_with("improved")
            || recipe.name == "0 paper"
            || recipe.name == "service defaults"
        {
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
    r.similarity.measure = Measure::ColourWeighted;
    out.push(r.clone().named("9 + colour-weighted ranking"));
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
        with("improved − colour weighting (ρ̂)", &|r| {
            r.similarity.measure = Measure::Normalized
        }),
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
        let true_score = truth.map_or(f64::NAN, |r| o.ranking[r].similarity);
        let second = o.ranking.get(1).map_or(String::from("-"), |r| {
            format!("{} {:.3}", report.entries[r.entry].label, r.similarity)
        });
        println!(
            "{name:>24} az {:6.1}: top {:>28} {:.3} yaw {:6.1} offset {:?} | true entry rank {:?} ({true_score:.3}) | second {second}",
            o.azimuth_deg,
            top.map_or("-".into(), |t| report.entries[t.entry].label.clone()),
            top.map_or(0.0, |t| t.similarity),
            top.and_then(|t| t.yaw_deg).unwrap_or(f64::NAN),
            top.map(|t| t.offset_m),
            truth,
        );
    }
}

/// How far registration puts each enrolment view's origin from where it really is
/// (relative to the entry's common origin, so a shift of all views together does
/// not count), against leaving every view at its own estimate.
fn check_registration(data: &Dataset) -> Result<(), Box<dyn std::error::Error>> {
    let mut recipe = Recipe::improved();
    recipe.enrol_origin_known = false;
    let built = data.build(&recipe)?;
    let params = spatiogram::RegistrationParams::default();
    let (mut before, mut after) = (Vec::new(), Vec::new());
    for (e, info) in data.entries.iter().enumerate() {
        let views: Vec<_> = built.aspects.iter().filter(|a| a.0 == e).collect();
        let aspects: Vec<spatiogram::Aspect> = views
            .iter()
            .map(|(_, yaw, s, _)| spatiogram::Aspect {
                spatiogram: s,
                yaw: *yaw,
                anchored: false,
            })
            .collect();
        let found = spatiogram::register(&aspects, &params)?;
        let truth: Vec<[f64; 2]> = views.iter().map(|v| v.3.origin_landmark_xz).collect();
        let centre = |v: &[[f64; 2]]| {
            let n = v.len() as f64;
            v.iter()
                .fold([0.0, 0.0], |m, p| [m[0] + p[0] / n, m[1] + p[1] / n])
        };
        let (ct, cf) = (centre(&truth), centre(&found));
        let mut line = format!("{:>32}:", info.label);
        for (t, f) in truth.iter().zip(&found) {
            let t = [t[0] - ct[0], t[1] - ct[1]];
            let f = [f[0] - cf[0], f[1] - cf[1]];
            let err = (t[0] - f[0]).hypot(t[1] - f[1]);
            before.push(t[0].hypot(t[1]));
            after.push(err);
            line.push_str(&format!(" {:.2}→{:.2}", t[0].hypot(t[1]), err));
        }
        println!("{line}");
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    println!(
        "registration: origin error median {:.3} m unregistered, {:.3} m registered ({} views)\n",
        median(&mut before),
        median(&mut after),
        after.len()
    );
    Ok(())
}

/// How the yaw confidence of correct top-1 matches splits the right yaws from the
/// wrong ones, and how often a wrong yaw's runner-up is the right one.
fn ambiguity(report: &RecognitionReport) {
    let mut rows = Vec::new();
    for o in &report.outcomes {
        let Some(top) = o.ranking.first() else {
            continue;
        };
        if report.entries[top.entry].landmark != o.landmark {
            continue;
        }
        let err = |y: f64| {
            let d = (y - o.azimuth_deg).rem_euclid(360.0);
            d.min(360.0 - d)
        };
        let (Some(yaw), Some(conf)) = (top.yaw_deg, top.yaw_confidence) else {
            continue;
        };
        rows.push((conf, err(yaw), top.runner_up_deg.map(err)));
    }
    if rows.is_empty() {
        return;
    }
    for threshold in [0.01, 0.02, 0.03, 0.05, 0.08] {
        let flagged: Vec<_> = rows.iter().filter(|r| r.0 < threshold).collect();
        let wrong = rows.iter().filter(|r| r.1 > 15.0).count();
        let wrong_flagged = flagged.iter().filter(|r| r.1 > 15.0).count();
        let rescued = flagged
            .iter()
            .filter(|r| r.1 > 15.0 && r.2.is_some_and(|e| e <= 15.0))
            .count();
        let unflagged: Vec<f64> = rows
            .iter()
            .filter(|r| r.0 >= threshold)
            .map(|r| r.1)
            .collect();
        let stats = |errors: &[f64]| {
            synth::recognition::ErrorStats::of(errors)
                .map_or((f64::NAN, f64::NAN), |e| (e.median, e.p90))
        };
        let (median, p90) = stats(&unflagged);
        // Every match counted, a flagged one by the better of its two peaks: what a
        // robot that tries the runner-up of an ambiguous answer gets.
        let either: Vec<f64> = rows
            .iter()
            .map(|r| match (r.0 < threshold, r.2) {
                (true, Some(runner_up)) => r.1.min(runner_up),
                _ => r.1,
            })
            .collect();
        let (either_median, either_p90) = stats(&either);
        println!(
            "  confidence < {threshold}: {} of {} flagged ambiguous; {wrong_flagged} of {wrong} wrong yaws (> 15°) flagged, {rescued} with the right runner-up; unflagged median {median:.1}° p90 {p90:.1}°; all, flagged by the better peak: median {either_median:.1}° p90 {either_p90:.1}°",
            flagged.len(),
            rows.len()
        );
    }
}
