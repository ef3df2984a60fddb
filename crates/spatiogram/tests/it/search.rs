//! Top-k search: pruning is exact, in parallel and sequential paths.

use proptest::prelude::*;
use spatiogram::{
    top_k, top_k_exhaustive, BuildParams, Entries, OriginSearchParams, Prepared, SimilarityParams,
    Spatiogram, TopKParams, YawSearchParams,
};
use synth::cloud::{CloudObject, DEBRIS_PALETTE};
use synth::population::{fused_views, population, query_view, sampling};

use synth::random::{random_spatiogram, Shape};

fn check_same(
    query: &Spatiogram,
    stored: &[Spatiogram],
    params: &TopKParams,
) -> spatiogram::SearchStats {
    let prepared: Vec<Prepared> = stored.iter().map(Prepared::new).collect();
    let candidates: Vec<(u32, &Prepared)> = prepared
        .iter()
        .enumerate()
        .map(|(i, p)| (i as u32, p))
        .collect();
    let q = Prepared::new(query);
    let (fast, stats) = top_k(&q, &candidates, params).unwrap();
    let slow = top_k_exhaustive(&q, &candidates, params).unwrap();
    assert_eq!(fast, slow, "pruned top-k differs from exhaustive search");
    // The floor means: the k best of those at or above it.
    let everyone = TopKParams {
        k: stored.len(),
        min_similarity: None,
        ..*params
    };
    let mut expected = top_k_exhaustive(&q, &candidates, &everyone).unwrap();
    expected.retain(|m| params.min_similarity.is_none_or(|f| m.similarity >= f));
    expected.truncate(params.k);
    assert_eq!(
        fast, expected,
        "the similarity floor is applied as documented"
    );
    assert_eq!(
        stats.evaluated + stats.pruned_by_order + stats.pruned_by_pair_bound,
        stored.len()
    );
    stats
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(12))]

    #[test]
    fn pruned_top_k_equals_brute_force(seed in any::<u64>(), count in 1usize..150, k in 1usize..12, yaw in any::<bool>(), floor in proptest::option::of(0.0f64..0.6)) {
        let shape = Shape { bins: 8, ..Shape::default() };
        let stored: Vec<Spatiogram> = (0..count as u64).map(|i| random_spatiogram(seed ^ i.wrapping_mul(0x9E37), &shape)).collect();
        let query = stored[count / 2].rotated_yaw(1.0);
        let params = TopKParams { k, yaw: yaw.then(YawSearchParams::default), min_similarity: floor, ..TopKParams::default() };
        check_same(&query, &stored, &params);
    }
}

/// Realistic entries: many landmarks fused from four views; a query view from
/// an unseen azimuth. The true landmark wins with its azimuth, most candidates
/// are pruned, and the answer is the exhaustive one.
#[test]
fn fused_landmarks_are_found_with_their_yaw_and_most_are_pruned() {
    let enrolled: Vec<Spatiogram> = (0..120u64)
        .map(|id| {
            let object = CloudObject::random(id, &DEBRIS_PALETTE);
            fused_views(&object, &[0.0, 90.0, 180.0, 270.0], id)
        })
        .collect();
    let target = 37u64;
    let object = CloudObject::random(target, &DEBRIS_PALETTE);
    let query = object
        .view(120f64.to_radians(), &sampling(999))
        .spatiogram(&BuildParams::default())
        .unwrap();
    let params = TopKParams {
        k: 5,
        ..TopKParams::default()
    };
    let stats = check_same(&query, &enrolled, &params);
    assert!(stats.evaluated < enrolled.len() / 2, "{stats:?}");
    // A floor above the k-th score prunes from the start: fewer full searches.
    let floored = TopKParams {
        min_similarity: Some(0.5),
        ..params
    };
    let floored_stats = check_same(&query, &enrolled, &floored);
    assert!(
        floored_stats.evaluated < stats.evaluated,
        "{floored_stats:?} vs {stats:?}"
    );

    let prepared: Vec<Prepared> = enrolled.iter().map(Prepared::new).collect();
    let candidates: Vec<(u64, &Prepared)> = prepared
        .iter()
        .enumerate()
        .map(|(i, p)| (i as u64, p))
        .collect();
    let (matches, _) = top_k(&Prepared::new(&query), &candidates, &params).unwrap();
    assert_eq!(matches[0].id, target);
    let yaw = matches[0].yaw.as_ref().unwrap().best.yaw_deg();
    let err = (yaw - 120.0).abs().min(360.0 - (yaw - 120.0).abs());
    assert!(err < 10.0, "estimated {yaw}");
}

#[test]
fn k_zero_and_other_schemes_are_handled() {
    let shape = Shape {
        bins: 8,
        ..Shape::default()
    };
    let a = random_spatiogram(1, &shape);
    let b = random_spatiogram(
        2,
        &Shape {
            bins: 16,
            ..Shape::default()
        },
    );
    let (pa, pb) = (Prepared::new(&a), Prepared::new(&b));
    let candidates = [(1u8, &pa), (2u8, &pb)];
    let (m, stats) = top_k(
        &pa,
        &candidates,
        &TopKParams {
            k: 0,
            ..TopKParams::default()
        },
    )
    .unwrap();
    assert!(m.is_empty());
    assert_eq!(stats.other_scheme, 1);
    let (m, stats) = top_k(&pa, &candidates, &TopKParams::default()).unwrap();
    assert_eq!(m.len(), 1);
    assert_eq!(m[0].id, 1);
    assert!((m[0].similarity - 1.0).abs() < 1e-9);
    assert_eq!(stats.other_scheme, 1);
    let bad = TopKParams {
        yaw: Some(YawSearchParams {
            coarse_step_deg: 0.0,
            ..YawSearchParams::default()
        }),
        ..TopKParams::default()
    };
    let err = top_k(&pa, &candidates, &bad).unwrap_err();
    assert_eq!(err.field(), Some("yaw.coarse_step_deg"));
    let nan_floor = TopKParams {
        min_similarity: Some(f64::NAN),
        ..TopKParams::default()
    };
    let err = top_k(&pa, &candidates, &nan_floor).unwrap_err();
    assert_eq!(err.field(), Some("min_similarity"));
    let _ = SimilarityParams::default();
}

#[test]
fn batched_similarities_equal_single_yaw_evaluations_bit_for_bit() {
    let a = Prepared::new(&random_spatiogram(11, &Shape::default()));
    let b = Prepared::new(&random_spatiogram(12, &Shape::default()));
    let params = SimilarityParams::default();
    // 19 yaws: two full batches of eight and a partial one.
    let yaws: Vec<f64> = (0..19).map(|i| 0.37 * f64::from(i) - 2.0).collect();
    let batched = a.similarities_at(&b, &yaws, params);
    assert_eq!(batched.len(), yaws.len());
    for (yaw, value) in yaws.iter().zip(&batched) {
        assert_eq!(value.to_bits(), a.similarity_at(&b, *yaw, params).to_bits());
    }
    assert!(a.similarities_at(&b, &[], params).is_empty());

    // Translating both spatiograms alike changes nothing; translating one does.
    let (sa, sb) = (
        random_spatiogram(11, &Shape::default()),
        random_spatiogram(12, &Shape::default()),
    );
    let t = [0.3, -0.2, 0.1];
    let (ta, tb) = (
        Prepared::new(&sa.translated(t).unwrap()),
        Prepared::new(&sb.translated(t).unwrap()),
    );
    let same = ta.similarity(&tb, params);
    assert!((same - a.similarity(&b, params)).abs() < 1e-12);
    let self_sim = a.similarity(&a, params);
    assert!(ta.similarity(&a, params) < self_sim);
}

/// The benchmarks' population (fused four-view piles, each stored as perturbed
/// copies at several sites): the pruned top-k with yaw is the exhaustive one, on
/// both the parallel and the floor paths.
#[test]
fn pruned_top_k_equals_exhaustive_on_the_benchmark_population() {
    let (objects, stored) = population(60, 3);
    for (q, &(object, azimuth)) in [(7usize, 40.0), (31, 200.0), (52, 310.0)]
        .iter()
        .enumerate()
    {
        let query = query_view(&objects[object], azimuth, q as u64);
        for floor in [None, Some(0.3)] {
            let params = TopKParams {
                k: 10,
                min_similarity: floor,
                ..TopKParams::default()
            };
            check_same(&query, &stored, &params);
        }
    }
}

/// A probe whose origin is off its landmark's axis (as a single view's estimate
/// is) scores higher with the origin search than with the yaw search alone, and at
/// least as high as the true offset and yaw would give.
#[test]
fn origin_search_lifts_a_probe_seen_off_its_axis() {
    let object = CloudObject::random(5, &DEBRIS_PALETTE);
    let entry = fused_views(&object, &[0.0, 90.0, 180.0, 270.0], 5);
    let view = object
        .view(60f64.to_radians(), &sampling(77))
        .spatiogram(&BuildParams::default())
        .unwrap();
    // The probe's origin 0.1 m right of and 0.25 m in front of the axis.
    let probe = view.translated([-0.1, 0.0, -0.25]).unwrap();
    let entries = Entries::new(&[(0u32, &entry)]);
    let params = TopKParams {
        k: 1,
        ..TopKParams::default()
    };
    let plain = entries.rank(&probe, &params, None).unwrap()[0]
        .found
        .similarity;
    let searched = entries
        .rank(&probe, &params, Some(OriginSearchParams::standard()))
        .unwrap()[0]
        .found
        .similarity;
    let truth = Prepared::new(&view).similarities_at(
        &Prepared::new(&entry),
        &[60f64.to_radians()],
        SimilarityParams::default(),
    )[0];
    assert!(
        searched > plain + 0.05,
        "with the origin search {searched} vs {plain} without"
    );
    // A local search, so not always the global optimum; but it must not do worse
    // than the true configuration by more than the grid's resolution costs.
    assert!(
        searched >= 0.95 * truth,
        "{searched} vs {truth} at the truth"
    );
}

#[test]
fn a_translated_prepared_form_scores_as_the_translated_spatiogram_prepared() {
    let shape = Shape::default();
    let a = random_spatiogram(11, &shape);
    let b = random_spatiogram(12, &shape);
    let params = SimilarityParams::default();
    let target = Prepared::new(&b);
    for offset in [[0.0, 0.0, 0.0], [0.15, 0.0, -0.35], [-0.4, 0.0, 0.05]] {
        let moved = Prepared::new(&a).translated(offset).unwrap();
        let reference = Prepared::new(&a.translated(offset).unwrap());
        for yaw in [0.0, 0.7, 3.0] {
            let (x, y) = (
                moved.similarity_at(&target, yaw, params),
                reference.similarity_at(&target, yaw, params),
            );
            // only ρ(h, h) may differ, in its last bits (it is translation-invariant)
            assert!((x - y).abs() <= 1e-12 * y.abs().max(1e-300), "{x} vs {y}");
        }
        assert_eq!(moved.points(), reference.points());
    }
    assert!(Prepared::new(&a).translated([f64::NAN, 0.0, 0.0]).is_err());
}
