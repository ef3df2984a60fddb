//! Property tests of the invariants of SPEC §5, rotation recovery and fusion.

use proptest::prelude::*;
use spatiogram::{
    estimate_yaw, fuse, similarity, upper_bound, Aspect, Bin, Channel, Combine, FusionParams,
    FusionStrategy, Gaussian, Measure, Mixture, Prepared, Scheme, SimilarityParams, Spatiogram,
    YawSearchParams,
};
use synth::cloud::{CloudObject, ViewSampling, DEBRIS_PALETTE};

use synth::random::{random_spatiogram, single_gaussian, Shape};

const ALL_PARAMS: [SimilarityParams; 6] = [
    SimilarityParams {
        measure: Measure::Raw,
        combine: Combine::Mean,
    },
    SimilarityParams {
        measure: Measure::Raw,
        combine: Combine::Product,
    },
    SimilarityParams {
        measure: Measure::Normalized,
        combine: Combine::Mean,
    },
    SimilarityParams {
        measure: Measure::Normalized,
        combine: Combine::Product,
    },
    SimilarityParams {
        measure: Measure::ColourWeighted,
        combine: Combine::Mean,
    },
    SimilarityParams {
        measure: Measure::ColourWeighted,
        combine: Combine::Product,
    },
];

fn mixed(seed: u64) -> Spatiogram {
    random_spatiogram(
        seed,
        &Shape {
            empty_channel: 0.2,
            ..Shape::default()
        },
    )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(96))]

    #[test]
    fn similarity_is_symmetric(a in any::<u64>(), b in any::<u64>()) {
        let (h, h2) = (mixed(a), mixed(b));
        for p in ALL_PARAMS {
            let x = similarity(&h, &h2, p).unwrap();
            let y = similarity(&h2, &h, p).unwrap();
            prop_assert!((x - y).abs() <= 1e-12 * x.abs().max(1.0), "{p:?}: {x} vs {y}");
        }
    }

    #[test]
    fn single_gaussian_self_similarity_is_one(a in any::<u64>()) {
        let h = single_gaussian(a, 32);
        for p in ALL_PARAMS {
            let s = similarity(&h, &h, p).unwrap();
            prop_assert!((s - 1.0).abs() < 1e-9, "{p:?}: {s}");
        }
    }

    #[test]
    fn similarities_are_in_the_unit_interval(a in any::<u64>(), b in any::<u64>()) {
        let (h, h2) = (mixed(a), mixed(b));
        for p in ALL_PARAMS {
            let s = similarity(&h, &h2, p).unwrap();
            prop_assert!((0.0..=1.0).contains(&s), "{p:?}: {s}");
        }
        // Raw ρ of single-Gaussian spatiograms is also ≤ 1.
        let (g, g2) = (single_gaussian(a, 8), single_gaussian(b, 8));
        let raw = similarity(&g, &g2, ALL_PARAMS[0]).unwrap();
        prop_assert!((0.0..=1.0 + 1e-12).contains(&raw));
    }

    #[test]
    fn colour_weighting_is_the_normalized_similarity_times_the_root_of_the_histograms_agreement(a in any::<u64>(), b in any::<u64>(), yaw in 0.0f64..6.3) {
        let (h, h2) = (mixed(a).rotated_yaw(yaw), mixed(b));
        let (ph, ph2) = (Prepared::new(&h), Prepared::new(&h2));
        for combine in [Combine::Mean, Combine::Product] {
            let at = |measure| ph.similarity(&ph2, SimilarityParams { measure, combine });
            let (normalized, weighted) = (at(Measure::Normalized), at(Measure::ColourWeighted));
            let histogram = ph.histogram_similarity(&ph2, combine);
            prop_assert!((0.0..=1.0).contains(&histogram), "{histogram}");
            prop_assert!((weighted - normalized * histogram.sqrt()).abs() <= 1e-12);
            prop_assert!(weighted <= normalized);
            // turning the query moves no point between colour bins
            prop_assert_eq!(histogram, Prepared::new(&h.rotated_yaw(1.0)).histogram_similarity(&ph2, combine));
        }
    }

    #[test]
    fn a_common_yaw_changes_nothing(a in any::<u64>(), b in any::<u64>(), yaw in -10.0f64..10.0) {
        let (h, h2) = (mixed(a), mixed(b));
        for p in ALL_PARAMS {
            let before = similarity(&h, &h2, p).unwrap();
            let after = similarity(&h.rotated_yaw(yaw), &h2.rotated_yaw(yaw), p).unwrap();
            prop_assert!((before - after).abs() < 1e-9, "{p:?}: {before} vs {after}");
        }
    }

    #[test]
    fn bounds_are_never_below_the_exact_value(a in any::<u64>(), b in any::<u64>(), yaw in 0.0f64..6.3) {
        let (h, h2) = (mixed(a), mixed(b));
        let (ph, ph2) = (Prepared::new(&h), Prepared::new(&h2));
        for p in ALL_PARAMS {
            let exact = similarity(&h.rotated_yaw(yaw), &h2, p).unwrap();
            let tight = upper_bound(&h, &h2, p).unwrap();
            let cs = ph.upper_bound_cs(&ph2, p);
            prop_assert!(tight >= exact, "{p:?}: tight {tight} < exact {exact}");
            prop_assert!(cs >= exact, "{p:?}: cs {cs} < exact {exact}");
            prop_assert!(tight <= cs * (1.0 + 1e-12), "tight bound looser than CS");
        }
        let best = estimate_yaw(&h, &h2, SimilarityParams::default(), YawSearchParams::default(), false).unwrap();
        prop_assert!(upper_bound(&h, &h2, SimilarityParams::default()).unwrap() >= best.best.similarity);
    }

    #[test]
    fn a_descriptor_prepared_without_bounds_scores_the_same(a in any::<u64>(), b in any::<u64>(), yaw in 0.0f64..6.3) {
        let (h, h2) = (mixed(a), mixed(b));
        let turned = h.rotated_yaw(yaw);
        let (with, without) = (Prepared::new(&h2), Prepared::without_bounds(&h2));
        let (q, q_turned) = (Prepared::new(&h), Prepared::new(&turned));
        for p in ALL_PARAMS {
            let exact = q_turned.similarity(&with, p);
            prop_assert_eq!(exact, q_turned.similarity(&without, p));
            // no pairwise terms: the bound is Cauchy–Schwarz's, still above every yaw
            let cs = q.upper_bound_cs(&with, p);
            prop_assert_eq!(q.upper_bound(&without, p), cs);
            prop_assert!(q.upper_bound(&without, p) >= exact);
        }
        let offset = [0.1, -0.2, 0.3];
        let moved = Prepared::new(&h2.translated(offset).unwrap());
        let moved_without = without.translated(offset).unwrap();
        prop_assert!((q.similarity(&moved, SimilarityParams::default())
            - q.similarity(&moved_without, SimilarityParams::default())).abs() < 1e-12);
    }

    #[test]
    fn fusion_is_order_independent(seeds in prop::collection::vec(any::<u64>(), 2..7), yaws in prop::collection::vec(0.0f64..6.3, 7), shuffle in any::<u64>(), cluster in any::<bool>()) {
        let views: Vec<Spatiogram> = seeds.iter().map(|&s| mixed(s)).collect();
        let aspects: Vec<Aspect> = views.iter().zip(&yaws).map(|(s, &yaw)| Aspect { spatiogram: s, yaw, anchored: false }).collect();
        let mut shuffled = aspects.clone();
        let mut state = shuffle;
        for i in (1..shuffled.len()).rev() {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            shuffled.swap(i, (state >> 33) as usize % (i + 1));
        }
        let params = FusionParams {
            strategy: if cluster { FusionStrategy::Cluster } else { FusionStrategy::Aspects },
            max_components_per_bin: 6,
            cluster_components: 3,
            ..FusionParams::default()
        };
        let one = fuse(&aspects, &params).unwrap();
        let other = fuse(&shuffled, &params).unwrap();
        prop_assert_eq!(&one, &other);
        prop_assert!(one.max_components_per_bin() <= params.max_components_per_bin);
        let points: u64 = views.iter().map(|v| v.points()).sum();
        prop_assert_eq!(one.points(), points);
    }

    #[test]
    fn rotation_is_recovered_within_one_degree(seed in 0u64..10_000, yaw_deg in 0.0f64..360.0) {
        let object = CloudObject::random(seed, &DEBRIS_PALETTE);
        let view = object.view(0.7, &ViewSampling { samples: 4000, seed, ..ViewSampling::default() });
        let h = view.spatiogram(&Default::default()).unwrap();
        let rotated = h.rotated_yaw(yaw_deg.to_radians());
        let est = estimate_yaw(&h, &rotated, SimilarityParams::default(), YawSearchParams::default(), false).unwrap();
        let err = (est.best.yaw_deg() - yaw_deg).rem_euclid(360.0);
        let err = err.min(360.0 - err);
        prop_assert!(err <= 1.0, "true {yaw_deg}, estimated {}, error {err}", est.best.yaw_deg());
        prop_assert!((est.best.similarity - 1.0).abs() < 1e-3);
        // and the other way round: the original against the rotated copy gives −θ
        let back = estimate_yaw(&rotated, &h, SimilarityParams::default(), YawSearchParams::default(), false).unwrap();
        let err = (back.best.yaw_deg() + yaw_deg).rem_euclid(360.0);
        prop_assert!(err.min(360.0 - err) <= 1.0);
    }
}

/// Degenerate inputs: covariances at the smallest allowed eigenvalue, means far
/// apart, empty channels, one-point clouds. Nothing may come out NaN.
#[test]
fn degenerate_and_empty_bins_never_give_nan() {
    let s = Scheme::default();
    let tiny = Gaussian::new([0.0; 3], [1e-12, 0.0, 0.0, 1e-12, 0.0, 1e-12]).unwrap();
    let flat = Gaussian::new([1e3, -1e3, 1e3], [1e4, 0.0, 0.0, 1e-12, 0.0, 1e4]).unwrap();
    let needle = Gaussian::new([0.0; 3], [1.0, 0.999_999, 0.0, 1.0, 0.0, 1e-6]).unwrap();
    let make = |g: Gaussian, empty_rg: bool| {
        let full = Channel::new(vec![Bin::new(4, 1.0, Mixture::single(g)).unwrap()]).unwrap();
        let rg = if empty_rg {
            Channel::default()
        } else {
            full.clone()
        };
        Spatiogram::new(s.clone(), 1, vec![rg.clone(), rg, full]).unwrap()
    };
    let cases: Vec<Spatiogram> = [tiny, flat, needle]
        .into_iter()
        .flat_map(|g| [make(g, false), make(g, true)])
        .collect();
    for a in &cases {
        for b in &cases {
            for p in ALL_PARAMS {
                let v = similarity(a, b, p).unwrap();
                assert!(v.is_finite() && (0.0..=1.0).contains(&v), "{p:?} gave {v}");
                let u = upper_bound(a, b, p).unwrap();
                assert!(u.is_finite() && u >= v);
                let e = estimate_yaw(a, b, p, YawSearchParams::default(), true).unwrap();
                assert!(e.best.similarity.is_finite() && e.confidence.is_finite());
                assert!(e.curve.iter().all(|pt| pt.similarity.is_finite()));
            }
        }
    }
    // A one-point view still builds (the covariance floor makes it SPD).
    let one =
        spatiogram::build_spatiogram(&[[0.1, 0.2, 0.3]], &[0.3, 0.3, 100.0], &Default::default())
            .unwrap();
    assert_eq!(one.points(), 1);
    assert!((similarity(&one, &one, ALL_PARAMS[0]).unwrap() - 1.0).abs() < 1e-12);
}

#[test]
fn comparing_different_schemes_is_an_error() {
    let a = single_gaussian(1, 8);
    let b = single_gaussian(1, 32);
    assert!(similarity(&a, &b, SimilarityParams::default()).is_err());
    assert!(upper_bound(&a, &b, SimilarityParams::default()).is_err());
    assert!(estimate_yaw(
        &a,
        &b,
        SimilarityParams::default(),
        YawSearchParams::default(),
        false
    )
    .is_err());
    let err = fuse(
        &[
            Aspect {
                spatiogram: &a,
                yaw: 0.0,
                anchored: false,
            },
            Aspect {
                spatiogram: &b,
                yaw: 0.0,
                anchored: false,
            },
        ],
        &FusionParams::default(),
    )
    .unwrap_err();
    assert_eq!(err.field(), Some("scheme"));
}
