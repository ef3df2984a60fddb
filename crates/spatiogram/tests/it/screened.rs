//! The screened top-k (SPEC §8): `exact` gives exactly what scoring every entry
//! gives, a default result claims `exact` only when it is, and the screen bounds
//! every score the search can report.

use proptest::prelude::*;
use spatiogram::screened::scoring;
use spatiogram::{
    screen_of, Entries, Measure, OriginSearchParams, ScreenParams, ScreenSet, ScreenedParams,
    SimilarityParams, Spatiogram, YawSearchParams,
};
use synth::population::{population, query_view};
use synth::random::{random_spatiogram, Shape};

const MEASURES: [Measure; 3] = [Measure::Normalized, Measure::ColourWeighted, Measure::Raw];

fn scoring_of(which: u8) -> spatiogram::Scoring {
    match which % 3 {
        0 => scoring(None, None),
        1 => scoring(Some(YawSearchParams::default()), None),
        _ => scoring(
            Some(YawSearchParams::default()),
            Some(OriginSearchParams::default()),
        ),
    }
}

/// `stored` as search entries, numbered in order.
fn numbered(stored: &[Spatiogram]) -> Entries<u32> {
    let named: Vec<(u32, &Spatiogram)> = stored
        .iter()
        .enumerate()
        .map(|(i, s)| (i as u32, s))
        .collect();
    Entries::new(&named)
}

/// `found` equals the exhaustive top-k: same ids, scores, yaws and offsets.
fn assert_same(
    entries: &Entries<u32>,
    plan: &spatiogram::QueryPlan,
    found: &spatiogram::Screened<u32>,
    k: usize,
    floor: Option<f64>,
) {
    let expected = entries.exhaustive(plan, k, floor).unwrap();
    assert_eq!(
        found.matches.len(),
        expected.len(),
        "k = {k}, floor {floor:?}"
    );
    for (m, (e, offset)) in found.matches.iter().zip(&expected) {
        assert_eq!(m.found.id, e.id);
        assert_eq!(m.found.similarity, e.similarity);
        assert_eq!(m.found.yaw, e.yaw);
        assert_eq!(m.offset_m, *offset);
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(10))]

    /// Random mixtures, random k, floors and scorings, registries from 1 to 150
    /// (past every stage's size): `exact: true` is the exhaustive result.
    #[test]
    fn exact_screened_search_equals_exhaustive(
        seed in any::<u64>(),
        count in 1usize..150,
        k in 1usize..12,
        which in 0u8..3,
        floor in proptest::option::of(0.0f64..0.6),
        measure in 0usize..3,
    ) {
        let shape = Shape { bins: 8, ..Shape::default() };
        let stored: Vec<Spatiogram> = (0..count as u64)
            .map(|i| random_spatiogram(seed ^ i.wrapping_mul(0x9E37), &shape))
            .collect();
        let entries = numbered(&stored);
        let query = stored[count / 2].rotated_yaw(1.0).translated([0.1, 0.0, -0.2]).unwrap();
        let similarity = SimilarityParams { measure: MEASURES[measure], ..Default::default() };
        let plan = entries.plan(&query, scoring_of(which), similarity).unwrap();
        // stages far smaller than the registry, so certification does the work
        let params = ScreenedParams {
            k,
            min_similarity: floor,
            exact: true,
            shortlist: 8,
            shortlist_share: 0.0,
            grid: 4,
            levels: 3,
            refine: 2,
            certify: 0,
        };
        let found = entries.search(&plan, &params).unwrap();
        prop_assert!(found.exact);
        assert_same(&entries, &plan, &found, k, floor);
    }
}

/// On the benchmarks' population (fused four-view piles stored as perturbed
/// copies), default queries with small stages: whenever a result says `exact`
/// it is the exhaustive one; when it does not, every match still carries its
/// exhaustive score, best first. Both outcomes occur.
#[test]
fn a_default_result_claims_exact_only_when_it_is() {
    let (objects, stored) = population(40, 3);
    let entries = numbered(&stored);
    let (mut certified, mut uncertified) = (0, 0);
    for (q, which) in [(3usize, 2u8), (17, 2), (29, 1), (36, 0), (8, 1), (21, 2)] {
        let query = query_view(&objects[q], 30.0 + 50.0 * q as f64, q as u64);
        let plan = entries
            .plan(&query, scoring_of(which), SimilarityParams::default())
            .unwrap();
        let everyone = entries.exhaustive(&plan, stored.len(), None).unwrap();
        for (k, floor, certify, levels) in [
            (5, None, 0, 8),
            (5, None, 0, 0),
            (5, None, 200, 8),
            (3, Some(0.6), 4, 6),
        ] {
            let params = ScreenedParams {
                k,
                min_similarity: floor,
                exact: false,
                shortlist: 24,
                shortlist_share: 0.0,
                grid: 12,
                levels,
                refine: 3,
                certify,
            };
            let found = entries.search(&plan, &params).unwrap();
            if found.exact {
                certified += 1;
                assert_same(&entries, &plan, &found, k, floor);
            } else {
                uncertified += 1;
                for m in &found.matches {
                    let e = everyone.iter().find(|(e, _)| e.id == m.found.id).unwrap();
                    assert_eq!(m.found.similarity, e.0.similarity);
                }
                assert!(found
                    .matches
                    .windows(2)
                    .all(|w| w[0].found.similarity >= w[1].found.similarity));
            }
        }
    }
    assert!(
        certified > 0 && uncertified > 0,
        "{certified} certified, {uncertified} not"
    );
}

/// The screen's bound is at or above every score any scoring reports, for every
/// stored entry: the premise of certification.
#[test]
fn the_screen_bounds_every_score() {
    let (objects, stored) = population(30, 2);
    let entries = numbered(&stored);
    let screens: Vec<_> = stored
        .iter()
        .map(|s| screen_of(s, &ScreenParams::default()))
        .collect();
    let mut set = ScreenSet::default();
    let slots: Vec<_> = screens.iter().map(|s| set.push(s)).collect();
    for ((q, which), measure) in [(4usize, 2u8), (11, 1), (25, 0)]
        .into_iter()
        .flat_map(|q| MEASURES.map(|m| (q, m)))
    {
        let query = query_view(&objects[q], 100.0, q as u64)
            .translated([0.15, 0.0, 0.3])
            .unwrap();
        let similarity = SimilarityParams {
            measure,
            ..Default::default()
        };
        let plan = entries.plan(&query, scoring_of(which), similarity).unwrap();
        for (m, _) in entries.exhaustive(&plan, stored.len(), None).unwrap() {
            let bound = plan.screen().bound(&screens[m.id as usize]).unwrap();
            assert!(
                bound >= m.similarity,
                "{measure:?}, entry {}: bound {bound} below score {}",
                m.id,
                m.similarity
            );
            // the packed set bounds as the screen does
            let packed = set.bound(plan.screen(), slots[m.id as usize]).unwrap();
            assert!(
                (packed - bound).abs() <= 1e-6 * bound.max(1e-6),
                "{packed} vs {bound}"
            );
        }
    }
}

/// A registry no larger than the full-search stage is always searched whole,
/// so its default results are exact.
#[test]
fn small_registries_are_always_exact() {
    let (objects, stored) = population(8, 2);
    let entries = numbered(&stored);
    let query = query_view(&objects[5], 210.0, 9);
    let plan = entries
        .plan(&query, scoring_of(2), SimilarityParams::default())
        .unwrap();
    let found = entries.search(&plan, &ScreenedParams::default()).unwrap();
    assert!(found.exact);
    assert_same(&entries, &plan, &found, 10, None);
}

/// The shortlist grows with the candidates: at least `shortlist_share` of them
/// reach the sweep, whatever `shortlist` says.
#[test]
fn the_shortlist_is_at_least_its_share_of_the_candidates() {
    let (objects, stored) = population(25, 4);
    let entries = numbered(&stored);
    let query = query_view(&objects[7], 40.0, 7);
    let plan = entries
        .plan(&query, scoring_of(2), SimilarityParams::default())
        .unwrap();
    let swept = |shortlist_share: f64| {
        let params = ScreenedParams {
            k: 2,
            shortlist: 12,
            shortlist_share,
            grid: 8,
            levels: 4,
            refine: 4,
            ..ScreenedParams::default()
        };
        entries.search(&plan, &params).unwrap().stats.swept
    };
    // the sweep takes the shortlist less the grid's half by bound (4)
    assert_eq!(swept(0.0), 12 - 4);
    assert_eq!(swept(0.5), stored.len() / 2 - 4);
    assert_eq!(swept(1.0), stored.len() - 4);
}

/// The recall of the default screened search against `exact`, with the service's
/// defaults (yaw and origin search, the colour-weighted measure,
/// `ScreenedParams::default()`), on a fixed population larger than the shortlist
/// (600 entries, 480 swept), so every stage chooses. Seeded and deterministic:
/// the count is what the search does, not a sample; a change that moves it must
/// update it knowingly (and BENCHMARKS.md's recall figures with it).
#[test]
fn the_default_search_recalls_what_exact_finds() {
    let (objects, stored) = population(150, 4);
    let entries = numbered(&stored);
    let similarity = SimilarityParams {
        measure: Measure::ColourWeighted,
        ..Default::default()
    };
    let (mut recalled, mut proven) = (0, 0);
    for q in 0..8usize {
        let object = q * 37 % objects.len();
        let query = query_view(&objects[object], (q * 47 % 360) as f64, q as u64);
        let plan = entries.plan(&query, scoring_of(2), similarity).unwrap();
        let default = entries.search(&plan, &ScreenedParams::default()).unwrap();
        assert_eq!(default.stats.candidates, 600);
        let exact = entries
            .search(
                &plan,
                &ScreenedParams {
                    exact: true,
                    ..ScreenedParams::default()
                },
            )
            .unwrap();
        assert!(exact.exact);
        assert_eq!(exact.matches.len(), 10);
        proven += exact.matches.len();
        recalled += exact
            .matches
            .iter()
            .filter(|e| default.matches.iter().any(|d| d.found.id == e.found.id))
            .count();
    }
    // Measured: 77 of the 80 exact matches (recall@10 0.9625); the three it
    // misses fall out of the top 10 by the screen's stages, not by their scores.
    assert_eq!(
        (recalled, proven),
        (77, 80),
        "recall@10 {recalled}/{proven}"
    );
}
