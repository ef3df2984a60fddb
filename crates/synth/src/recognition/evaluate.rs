//! Evaluation: every query ranked against every entry (top-k with yaw, and the
//! origin search when the recipe has one) and against the colour-histogram
//! baseline, summarised into a report.

use rayon::prelude::*;

use super::dataset::{Dataset, FrameStats};
use super::recipe::{Recipe, TranslationSearch};
use super::report::{
    ErrorStats, FrameSummary, MethodReport, QueryOutcome, Ranked, RecognitionReport,
};
use super::BenchmarkError;
use spatiogram::orientation::circular_distance;
use spatiogram::{Combine, Entries, Prepared, Spatiogram, SpatiogramError, TopKParams};

impl Dataset {
    /// Run `recipe` on every view: enrol, fuse, query; with the histogram baseline
    /// computed from the same spatiograms.
    pub fn evaluate(&self, recipe: &Recipe) -> Result<RecognitionReport, BenchmarkError> {
        let built = self.build(recipe)?;
        let fused: Vec<(usize, &Spatiogram)> = built
            .entries
            .iter()
            .enumerate()
            .filter_map(|(e, s)| s.as_ref().map(|s| (e, s)))
            .collect();
        let entries = Entries::new(&fused);
        let params = TopKParams {
            k: entries.len(),
            similarity: recipe.similarity,
            yaw: Some(recipe.yaw),
            min_similarity: None,
        };

        let outcomes: Vec<QueryOutcome> = self
            .queries
            .par_iter()
            .zip(&built.queries)
            .map(|(capture, built)| {
                let mut outcome = QueryOutcome {
                    landmark: capture.landmark,
                    azimuth_deg: capture.azimuth_deg,
                    stats: None,
                    ranking: Vec::new(),
                    histogram_ranking: Vec::new(),
                };
                let Some((spatiogram, stats)) = built else {
                    return Ok(outcome);
                };
                let stats = *stats;
                outcome.stats = Some(stats);
                outcome.ranking =
                    rank_with_yaw(spatiogram, &entries, &params, recipe.translation.as_ref())?;
                let keep = recipe.yaw_cue.channels(spatiogram.scheme());
                if let (Some(keep), Some(top)) = (&keep, outcome.ranking.first_mut()) {
                    let entry = entries
                        .full(top.entry)
                        .expect("ranked entries are stored ones");
                    let y = spatiogram::yaw_on_channels(
                        spatiogram,
                        top.offset_m,
                        entry,
                        keep,
                        recipe.yaw,
                        recipe.similarity,
                    )?;
                    top.yaw_deg = Some(y.best.yaw_deg());
                    top.yaw_confidence = Some(y.confidence);
                    top.runner_up_deg = y.runner_up.map(|p| p.yaw_deg());
                }
                let mut histogram: Vec<Ranked> = fused
                    .iter()
                    .map(|(e, s)| Ranked {
                        entry: *e,
                        similarity: histogram_similarity(spatiogram, s),
                        yaw_deg: None,
                        offset_m: [0.0, 0.0],
                        yaw_confidence: None,
                        runner_up_deg: None,
                    })
                    .collect();
                histogram.sort_by(|a, b| {
                    b.similarity
                        .total_cmp(&a.similarity)
                        .then(a.entry.cmp(&b.entry))
                });
                outcome.histogram_ranking = histogram;
                Ok(outcome)
            })
            .collect::<Result<_, SpatiogramError>>()?;

        let query_stats: Vec<FrameStats> = outcomes.iter().filter_map(|o| o.stats).collect();
        let (enrol_failures, enrol_stats) = (built.enrol_failures, &built.enrol_stats);
        let spatiogram = self.summarise(&outcomes, |o| &o.ranking, "spatiogram");
        let histogram = self.summarise(&outcomes, |o| &o.histogram_ranking, "histogram");
        Ok(RecognitionReport {
            recipe: recipe.name.clone(),
            landmark_names: self.landmark_names.clone(),
            entries: self.entries.clone(),
            spatiogram,
            histogram,
            enrol_views: self.enrol.len(),
            enrol_failures,
            enrol_frames: FrameSummary::of(enrol_stats),
            query_frames: FrameSummary::of(&query_stats),
            outcomes,
        })
    }

    fn summarise(
        &self,
        outcomes: &[QueryOutcome],
        ranking: impl Fn(&QueryOutcome) -> &Vec<Ranked>,
        method: &str,
    ) -> MethodReport {
        let n = self.landmark_names.len();
        let mut confusion = vec![vec![0usize; n]; n];
        let mut correct_per_landmark = vec![0usize; n];
        let mut queries_per_landmark = vec![0usize; n];
        let (mut correct, mut failed) = (0, 0);
        let mut yaw_top1 = Vec::new();
        let mut yaw_all = Vec::new();
        let mut yaw_per_landmark: Vec<Vec<f64>> = vec![Vec::new(); n];
        for o in outcomes {
            queries_per_landmark[o.landmark] += 1;
            let ranked = ranking(o);
            let Some(top) = ranked.first() else {
                failed += 1;
                continue;
            };
            let predicted = self.entries[top.entry].landmark;
            confusion[o.landmark][predicted] += 1;
            let error = |r: &Ranked| {
                r.yaw_deg.map(|y| {
                    circular_distance(y.to_radians(), o.azimuth_deg.to_radians()).to_degrees()
                })
            };
            if predicted == o.landmark {
                correct += 1;
                correct_per_landmark[o.landmark] += 1;
                yaw_top1.extend(error(top));
                yaw_per_landmark[o.landmark].extend(error(top));
            }
            if let Some(best_true) = ranked
                .iter()
                .find(|r| self.entries[r.entry].landmark == o.landmark)
            {
                yaw_all.extend(error(best_true));
            }
        }
        MethodReport {
            method: method.to_owned(),
            queries: outcomes.len(),
            failed,
            correct,
            top1_accuracy: if outcomes.is_empty() {
                0.0
            } else {
                correct as f64 / outcomes.len() as f64
            },
            yaw_error_top1: ErrorStats::of(&yaw_top1),
            yaw_within_10deg: (!yaw_top1.is_empty()).then(|| {
                yaw_top1.iter().filter(|&&e| e <= 10.0).count() as f64 / yaw_top1.len() as f64
            }),
            yaw_error_all: ErrorStats::of(&yaw_all),
            yaw_median_per_landmark: yaw_per_landmark
                .iter()
                .map(|v| ErrorStats::of(v).map(|e| e.median))
                .collect(),
            confusion,
            correct_per_landmark,
            queries_per_landmark,
        }
    }
}

/// Every entry ranked best first (ties by entry index), by the core's
/// [`Entries::rank`] with k = every entry.
fn rank_with_yaw(
    query: &Spatiogram,
    entries: &Entries<usize>,
    params: &TopKParams,
    translation: Option<&TranslationSearch>,
) -> Result<Vec<Ranked>, SpatiogramError> {
    let ranked = entries.rank(query, params, translation.copied())?;
    Ok(ranked
        .into_iter()
        .map(|found| (found.found, found.offset_m))
        .map(|(m, offset_m)| Ranked {
            entry: m.id,
            similarity: m.similarity,
            yaw_deg: m.yaw.as_ref().map(|y| y.best.yaw_deg()),
            yaw_confidence: m.yaw.as_ref().map(|y| y.confidence),
            runner_up_deg: m
                .yaw
                .as_ref()
                .and_then(|y| y.runner_up.map(|p| p.yaw_deg())),
            offset_m,
        })
        .collect())
}

/// The colour-histogram-only similarity: per channel the Bhattacharyya coefficient
/// `Σ_b √(n_b n'_b)` of the bin fractions (ρ with every ψ = 1), mean over channels.
/// Rotation invariant, so it has no yaw.
pub fn histogram_similarity(a: &Spatiogram, b: &Spatiogram) -> f64 {
    Prepared::without_bounds(a).histogram_similarity(&Prepared::without_bounds(b), Combine::Mean)
}
