//! Property tests of the invariants of SPEC §5, rotation recovery and fusion.

use proptest::prelude::*;
use spatiogram::{
    estimate_yaw, fold, fold_all, fuse, fuse_registered, register, register_one, similarity,
    upper_bound, Aspect, Bin, Channel, Combine, FusionParams, FusionStrategy, Gaussian, Measure,
    Mixture, Placed, Prepared, Scheme, SimilarityParams, Spatiogram, YawSearchParams,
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

/// Random spatiograms with every channel filled: a fused entry keeps one point
/// count, not one per channel, so folding into it weighs an aspect with an
/// empty channel by all its points in the others (batch fusion by its own).
fn filled(seed: u64) -> Spatiogram {
    random_spatiogram(seed, &Shape::default())
}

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

    /// Folding aspects in one at a time keeps every bin within its bound and
    /// counts every point, however many aspects came before; the same order always
    /// gives the same entry; and while no bin overflows, the fold is the batch
    /// fusion (the same pooled members, up to rounding and their order).
    #[test]
    fn folding_is_bounded_repeatable_and_the_batch_fusion_within_the_bound(seeds in prop::collection::vec(any::<u64>(), 2..12), yaws in prop::collection::vec(0.0f64..6.3, 12), cap in 2usize..8) {
        let views: Vec<Spatiogram> = seeds.iter().map(|&s| filled(s)).collect();
        let params = FusionParams { max_components_per_bin: cap, cluster_components: 1, ..FusionParams::default() };
        let placed: Vec<Placed> = views.iter().zip(&yaws).map(|(s, &yaw)| Placed { spatiogram: s, yaw, offset_m: [0.0, 0.0] }).collect();
        let mut entry: Option<Spatiogram> = None;
        for (k, p) in placed.iter().enumerate() {
            let next = fold(entry.as_ref(), *p, &params).unwrap();
            prop_assert!(next.max_components_per_bin() <= cap);
            let points: u64 = views[..=k].iter().map(|v| v.points()).sum();
            prop_assert_eq!(next.points(), points);
            entry = Some(next);
        }
        let entry = entry.unwrap();
        prop_assert_eq!(&fold_all(&placed, &params).unwrap(), &entry);
        // with room for every member, folding and batch fusion pool the same Gaussians
        let roomy = FusionParams { max_components_per_bin: 256, ..FusionParams::default() };
        let folded = fold_all(&placed, &roomy).unwrap();
        let aspects: Vec<Aspect> = placed.iter().map(|p| Aspect { spatiogram: p.spatiogram, yaw: p.yaw, anchored: false }).collect();
        let batch = fuse(&aspects, &roomy).unwrap();
        prop_assert_eq!(folded.component_count(), batch.component_count());
        let normalized = SimilarityParams { measure: Measure::Normalized, combine: Combine::Mean };
        let agreement = similarity(&folded, &batch, normalized).unwrap();
        prop_assert!((agreement - 1.0).abs() < 1e-9, "ρ̂ {agreement}");
    }

    /// `fuse_registered` names each aspect's offset in the caller's order: placing
    /// the aspects by them and folding within the bound gives the fused entry.
    #[test]
    fn registration_offsets_place_the_aspects_as_fusion_did(seeds in prop::collection::vec(any::<u64>(), 2..5), yaws in prop::collection::vec(0.0f64..6.3, 5)) {
        let views: Vec<Spatiogram> = seeds.iter().map(|&s| filled(s)).collect();
        let params = FusionParams { max_components_per_bin: 256, registration: Some(Default::default()), ..FusionParams::default() };
        let aspects: Vec<Aspect> = views.iter().zip(&yaws).map(|(s, &yaw)| Aspect { spatiogram: s, yaw, anchored: false }).collect();
        let (entry, offsets) = fuse_registered(&aspects, &params).unwrap();
        prop_assert_eq!(offsets.len(), aspects.len());
        let placed: Vec<Placed> = aspects.iter().zip(&offsets).map(|(a, o)| Placed { spatiogram: a.spatiogram, yaw: a.yaw, offset_m: *o }).collect();
        let folded = fold_all(&placed, &params).unwrap();
        let normalized = SimilarityParams { measure: Measure::Normalized, combine: Combine::Mean };
        prop_assert!((similarity(&folded, &entry, normalized).unwrap() - 1.0).abs() < 1e-9);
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

/// A view registered on its own against views already placed is put where the
/// joint registration would put it when those are fixed (anchored): the same
/// least squares with one unknown.
#[test]
fn one_view_registers_against_placed_ones_as_the_joint_registration_does() {
    let object = CloudObject::random(7, &DEBRIS_PALETTE);
    let sampling = |seed| ViewSampling {
        samples: 6000,
        seed,
        ..ViewSampling::default()
    };
    let build = |azimuth_deg: f64, seed| {
        object
            .view(azimuth_deg.to_radians(), &sampling(seed))
            .spatiogram(&Default::default())
            .unwrap()
    };
    let (a, b) = (build(0.0, 1), build(40.0, 2));
    let c = build(80.0, 3).translated([0.08, 0.0, -0.05]).unwrap();
    let params = spatiogram::RegistrationParams::default();
    let aspect = |s, deg: f64, anchored| Aspect {
        spatiogram: s,
        yaw: deg.to_radians(),
        anchored,
    };
    let joint = register(
        &[
            aspect(&a, 0.0, true),
            aspect(&b, 40.0, true),
            aspect(&c, 80.0, false),
        ],
        &params,
    )
    .unwrap();
    let alone = register_one(
        &aspect(&c, 80.0, false),
        &[
            (aspect(&a, 0.0, true), [0.0, 0.0]),
            (aspect(&b, 40.0, true), [0.0, 0.0]),
        ],
        &params,
    )
    .unwrap()
    .expect("it overlaps the others");
    for k in 0..2 {
        assert!(
            (alone[k] - joint[2][k]).abs() < 1e-12,
            "{alone:?} against {:?}",
            joint[2]
        );
    }
    // nothing near it in azimuth: it keeps its own origin
    let far = aspect(&c, 80.0 + 150.0, false);
    assert_eq!(
        register_one(&far, &[(aspect(&a, 0.0, true), [0.0, 0.0])], &params).unwrap(),
        None
    );
}
