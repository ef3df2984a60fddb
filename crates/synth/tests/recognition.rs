//! The recognition benchmark of issue 4 at test size: all 16 catalogue landmarks
//! (lookalike families included) plus `beacon_tower` enrolled again at a second
//! site, enrolled by robot A at the meadow from 0/90/180/270°, queried by robot B at
//! the quarry every 45° (half of the queries between enrolled views), rendered at
//! half resolution. BENCHMARKS.md has the full-size numbers (`cargo run --release
//! --example recognition`). The run is deterministic, so this size's counts are
//! asserted exactly and its yaw medians to a hundredth of a degree: a change that
//! moves them must update them here knowingly.

use spatiogram::BuildParams;
use std::sync::Arc;
use synth::cloud::{CloudObject, ViewSampling};

use synth::recognition::{
    histogram_similarity, BenchmarkConfig, Dataset, DepthSource, ErrorStats, MethodReport, Recipe,
    TranslationSearch,
};
use synth::StereoFrame;

fn yaw_median(m: &MethodReport) -> f64 {
    m.yaw_error_top1
        .expect("some queries are recognised")
        .median
}

#[test]
fn improved_pipeline_recognises_and_orients_far_better_than_the_paper_and_the_histogram() {
    let config = BenchmarkConfig::reduced(0.5, 45.0);
    let data = Dataset::render(&config).unwrap();
    assert_eq!(
        data.query_count(),
        16 * 8,
        "every query view shows its landmark"
    );
    assert_eq!(data.entries.len(), 17);

    let paper = data.evaluate(&Recipe::paper()).unwrap();
    let improved = data.evaluate(&Recipe::improved()).unwrap();
    eprintln!("{paper}\n{improved}");

    let (s, h) = (&improved.spatiogram, &improved.histogram);
    let p = &paper.spatiogram;
    assert_eq!(s.failed, 0, "no query frame is rejected");
    assert_eq!(improved.enrol_failures, 0);
    // Measured (2026-12-25): top-1 123/128 (96.1 %, above the 95 % goal of issue
    // 4), median yaw error 3.33°; the histogram 81/128; the paper's recipe 84/128
    // with a median yaw error of 32.22°.
    assert_eq!(
        (s.correct, h.correct, p.correct, s.queries),
        (123, 81, 84, 128),
        "top-1 of the improved recipe, the histogram, the paper's recipe"
    );
    assert!(
        (yaw_median(s) - 3.33).abs() < 0.01,
        "median yaw error {:.3}° (measured 3.33)",
        yaw_median(s)
    );
    assert!(
        (yaw_median(p) - 32.22).abs() < 0.01,
        "the paper's median yaw error {:.3}° (measured 32.22)",
        yaw_median(p)
    );
    // Well ahead of the colour-histogram-only baseline and of the paper's recipe.
    assert!(
        s.top1_accuracy >= h.top1_accuracy + 0.2,
        "spatiogram {:.3} vs histogram {:.3}",
        s.top1_accuracy,
        h.top1_accuracy
    );
    assert!(
        s.top1_accuracy >= p.top1_accuracy + 0.2,
        "improved {:.3} vs paper {:.3}",
        s.top1_accuracy,
        p.top1_accuracy
    );
    assert!(
        yaw_median(p) >= 4.0 * yaw_median(s),
        "paper {:.1}° vs improved {:.1}°",
        yaw_median(p),
        yaw_median(s)
    );

    // The report is consistent with itself.
    for m in [s, h, p] {
        let rows: usize = m.confusion.iter().flatten().sum();
        assert_eq!(rows + m.failed, m.queries);
        let diagonal: usize = (0..m.confusion.len()).map(|i| m.confusion[i][i]).sum();
        assert_eq!(diagonal, m.correct);
        assert_eq!(m.correct_per_landmark.iter().sum::<usize>(), m.correct);
    }
    assert!(h.yaw_error_top1.is_none(), "the histogram has no yaw");
    // Ground and background are gone from the improved pipeline's points.
    assert!(improved.query_frames.min_landmark_share > 0.99);
    assert!(paper.query_frames.mean_landmark_share < 0.8);
}

#[test]
fn the_second_site_entry_counts_as_the_same_object() {
    // Two sites, one object: a query of beacon_tower is right when either entry wins.
    let mut config = BenchmarkConfig::reduced(0.25, 90.0);
    let names = ["beacon_tower", "beacon_tower_blue", "kiosk"];
    config
        .landmarks
        .retain(|l| names.contains(&l.name.as_str()));
    let data = Dataset::render(&config).unwrap();
    let labels: Vec<&str> = data.entries.iter().map(|e| e.label.as_str()).collect();
    assert_eq!(
        labels,
        [
            "beacon_tower@meadow",
            "beacon_tower_blue@meadow",
            "kiosk@meadow",
            "beacon_tower@yard"
        ]
    );
    assert_eq!(data.entries[3].landmark, data.entries[0].landmark);
    let recipe = Recipe {
        translation: Some(TranslationSearch {
            refine_levels: 0,
            ..TranslationSearch::standard()
        }),
        ..Recipe::improved()
    };
    let report = data.evaluate(&recipe).unwrap();
    for o in report.outcomes.iter().filter(|o| o.landmark == 0) {
        let top = report.entries[o.ranking[0].entry].landmark;
        assert_eq!(top, 0, "beacon_tower from {}°", o.azimuth_deg);
        assert_eq!(o.ranking.len(), 4, "every entry is ranked");
    }
}

#[test]
fn bad_configurations_are_rejected_by_name() {
    let mut config = BenchmarkConfig::reduced(0.25, 90.0);
    config.second_site.as_mut().unwrap().0 = "no_such_landmark".to_owned();
    let err = Dataset::render(&config).unwrap_err();
    assert!(err.to_string().starts_with("second_site"), "{err}");

    let mut config = BenchmarkConfig::reduced(0.25, 90.0);
    config.query_azimuths_deg.push(f64::NAN);
    assert!(Dataset::render(&config)
        .unwrap_err()
        .to_string()
        .starts_with("query_azimuths_deg"));

    let mut recipe = Recipe::improved();
    recipe.translation.as_mut().unwrap().step_m = 0.0;
    assert!(recipe
        .validate()
        .unwrap_err()
        .to_string()
        .starts_with("translation.step_m"));
    let recipe = Recipe {
        ground_clearance_m: Some(-0.1),
        ..Recipe::improved()
    };
    assert!(recipe
        .validate()
        .unwrap_err()
        .to_string()
        .starts_with("ground_clearance_m"));
    let mut recipe = Recipe::improved();
    recipe.pipeline.z_threshold_m = 0.0;
    assert_eq!(
        recipe.validate().unwrap_err().to_string(),
        "params.z_threshold_m: must be a finite number > 0"
    );
}

#[test]
fn histogram_similarity_and_error_stats_follow_their_definitions() {
    let palette = [[200, 40, 30], [40, 160, 60], [50, 70, 200], [220, 200, 60]];
    let pile = |seed| {
        CloudObject::random(seed, &palette)
            .view(0.3, &ViewSampling::default())
            .spatiogram(&BuildParams::default())
            .unwrap()
    };
    let a = pile(1);
    assert!((histogram_similarity(&a, &a) - 1.0).abs() < 1e-12);
    let b = pile(2);
    let ab = histogram_similarity(&a, &b);
    assert!((0.0..1.0).contains(&ab));
    assert!((ab - histogram_similarity(&b, &a)).abs() < 1e-12);

    let e = ErrorStats::of(&[5.0, 1.0, 3.0, 2.0]).unwrap();
    assert_eq!((e.count, e.median, e.max), (4, 2.5, 5.0));
    assert_eq!(e.p90, 5.0, "nearest rank: ceil(0.9 · 4) = 4th value");
    let e = ErrorStats::of(&(1..=20).map(f64::from).collect::<Vec<_>>()).unwrap();
    assert_eq!((e.median, e.p90), (10.5, 18.0));
    assert!(ErrorStats::of(&[]).is_none());
}

#[test]
fn depth_source_is_a_parameter() {
    let mut config = BenchmarkConfig::reduced(0.25, 90.0);
    config.landmarks.truncate(3);
    config.second_site = None;
    let recipe = Recipe {
        translation: None,
        ..Recipe::improved()
    };
    let run = |depth: DepthSource| {
        let data = Dataset::render(&BenchmarkConfig {
            depth,
            ..config.clone()
        })
        .unwrap();
        data.evaluate(&recipe).unwrap()
    };
    let depth = run(DepthSource::TrueDepth);
    let disparity = run(DepthSource::TrueDisparity);
    // A matcher is any function of the rendered frame; this one returns the truth.
    let matcher = run(DepthSource::Disparity(Arc::new(|frame: &StereoFrame| {
        frame.disparity.clone()
    })));
    assert_eq!(disparity, matcher);
    assert_eq!(depth.spatiogram.correct, disparity.spatiogram.correct);
    assert_eq!(depth.spatiogram.queries, 12);
    // Depth through disparity differs only by f32 rounding.
    let (a, b) = (depth.query_frames, disparity.query_frames);
    assert!((a.mean_points - b.mean_points).abs() <= 0.01 * a.mean_points);
}
