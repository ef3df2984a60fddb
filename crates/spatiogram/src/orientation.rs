//! Orientation search (SPEC §6): `yaw(h_q, h_L) = argmax_θ ρ(R_y(θ) h_q, h_L)`.
//!
//! A coarse grid over [0, 360°) finds the peaks; the best few are refined by
//! zooming, two peaks per batch of eight yaws: samples at ±h/3 and ±2h/3 around each
//! current best, then h/3 becomes the new h, until the spacing pins the peak to the
//! tolerance (10° → 3.3° → 1.1° → 0.37°: three batches for two peaks). Samples are
//! evaluated eight yaws at a time by the vectorised kernel, so a zoom stage costs
//! about one scalar evaluation. The grid batches are built once per query
//! ([`YawSearch`]) and shared by every candidate of a top-k search.

use std::f64::consts::TAU;

use super::error::{Result, SpatiogramError};
use super::kernel::{YawBatch, LANES};
use super::similarity::{Precision, Prepared, SimilarityParams};

/// Orientation search parameters (SPEC §6 defaults).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct YawSearchParams {
    /// Coarse grid step in degrees (*default* 10); rounded so the grid closes.
    pub coarse_step_deg: f64,
    /// The refined peak is pinned to within this many degrees (*default* 0.5).
    pub tolerance_deg: f64,
    /// A second peak must be at least this far from the best (*default* 30°).
    pub min_separation_deg: f64,
    /// How many of the highest grid peaks are refined (*default* 2: the best and
    /// a runner-up candidate).
    pub peaks_to_refine: usize,
}

/// Which channels a match's yaw is estimated from (its similarity always uses all).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum YawCue {
    /// Every channel (the paper's SPEC §6 search).
    All,
    /// The chromaticity channels only (`r`, `g`), leaving out luma, which follows
    /// the light's direction: a near-symmetric landmark lit from the other side
    /// otherwise matches best turned to put its lit side where the enrolment's was
    /// (*default*; BENCHMARKS.md, "Recognition").
    #[default]
    Chroma,
}

crate::named_enum!(YawCue { All => "all", Chroma => "chroma" });

impl YawCue {
    /// The channels of `scheme` the yaw is estimated from (`r`, `g` for chroma;
    /// luma is `Y` or, relative, `Yn`); `None`: all of them.
    pub fn channels(self, scheme: &crate::Scheme) -> Option<Vec<usize>> {
        match self {
            YawCue::All => None,
            YawCue::Chroma => Some(
                scheme
                    .channels()
                    .iter()
                    .enumerate()
                    .filter(|(_, c)| c.name == "r" || c.name == "g")
                    .map(|(i, _)| i)
                    .collect(),
            ),
        }
    }
}

impl Default for YawSearchParams {
    fn default() -> Self {
        Self {
            coarse_step_deg: 10.0,
            tolerance_deg: 0.5,
            min_separation_deg: 30.0,
            peaks_to_refine: 2,
        }
    }
}

impl YawSearchParams {
    pub fn validate(&self) -> Result<()> {
        let bad =
            |field: &str, why: &str| Err(SpatiogramError::invalid(format!("yaw.{field}"), why));
        if !(self.coarse_step_deg.is_finite()
            && self.coarse_step_deg > 0.0
            && self.coarse_step_deg <= 90.0)
        {
            return bad("coarse_step_deg", "must be in (0, 90]");
        }
        if !(self.tolerance_deg.is_finite()
            && self.tolerance_deg > 0.0
            && self.tolerance_deg <= self.coarse_step_deg)
        {
            return bad("tolerance_deg", "must be in (0, coarse_step_deg]");
        }
        if !(self.min_separation_deg.is_finite()
            && (0.0..=180.0).contains(&self.min_separation_deg))
        {
            return bad("min_separation_deg", "must be in [0, 180]");
        }
        if self.peaks_to_refine == 0 || self.peaks_to_refine > 36 {
            return bad("peaks_to_refine", "must be in 1..=36");
        }
        Ok(())
    }

    /// Points of the coarse grid over [0, 2π).
    pub(crate) fn grid_len(&self) -> usize {
        (360.0 / self.coarse_step_deg).round().max(4.0) as usize
    }
}

/// Peaks refined together in one batch of [`LANES`] yaws.
const PEAKS_PER_BATCH: usize = 2;

/// A yaw (radians, in [0, 2π)) and the similarity there.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Peak {
    pub yaw: f64,
    pub similarity: f64,
}

impl Peak {
    pub fn yaw_deg(&self) -> f64 {
        self.yaw.to_degrees()
    }
}

/// Similarities equal up to rounding (relative 1e-12): a tie.
fn tied(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-12 * a.abs().max(b.abs())
}

/// `b` is a better estimate than `a`: more similar, or tied and nearer yaw 0 (so a
/// flat curve, or a plateau where the similarity saturates, answers the smallest
/// |yaw|).
fn beats(b: &Peak, a: &Peak) -> bool {
    if tied(a.similarity, b.similarity) {
        circular_distance(b.yaw, 0.0) < circular_distance(a.yaw, 0.0)
    } else {
        b.similarity > a.similarity
    }
}

/// The outcome of an orientation search.
#[derive(Debug, Clone, PartialEq)]
pub struct YawEstimate {
    pub best: Peak,
    /// The best other peak at least `min_separation_deg` away (symmetric landmarks).
    pub runner_up: Option<Peak>,
    /// `1 − s₂/s₁`, where s₁ is the best similarity and s₂ the highest similarity
    /// found at least `min_separation_deg` from it: 0 = ambiguous, 1 = unique.
    pub confidence: f64,
    /// The coarse similarity-versus-yaw curve, when requested.
    pub curve: Vec<Peak>,
}

/// A query ready for orientation search against many targets.
#[derive(Debug, Clone)]
pub struct YawSearch {
    query: Prepared,
    params: YawSearchParams,
    yaws: Vec<f64>,
    batches: Vec<YawBatch>,
    grid_precision: Precision,
}

impl YawSearch {
    pub fn new(query: &Prepared, params: YawSearchParams) -> Result<Self> {
        params.validate()?;
        let n = params.grid_len();
        let yaws: Vec<f64> = (0..n).map(|i| TAU * i as f64 / n as f64).collect();
        let batches = yaws.chunks(LANES).map(YawBatch::new).collect();
        Ok(Self {
            query: query.clone(),
            params,
            yaws,
            batches,
            grid_precision: Precision::Full,
        })
    }

    /// The coarse grid in f32 terms (it only picks the peaks to refine; the
    /// refinement, and so the estimate's yaw and similarity, stays f64; the
    /// confidence, which compares the best with the grid's far values, carries
    /// their error of about 1e-5). For searches whose curve nobody sees: the
    /// screened search's scores.
    pub fn with_coarse_grid(mut self) -> Self {
        self.grid_precision = Precision::Coarse;
        self
    }

    pub fn query(&self) -> &Prepared {
        &self.query
    }

    /// The coarse similarity-versus-yaw curve against `target`.
    fn grid(&self, target: &Prepared, similarity: SimilarityParams) -> Vec<f64> {
        let mut grid = Vec::with_capacity(self.yaws.len());
        for batch in &self.batches {
            let values =
                self.query
                    .similarity_lanes(target, batch, similarity, self.grid_precision);
            grid.extend_from_slice(&values[..batch.len]);
        }
        grid
    }

    /// Zoom in on grid peaks until each position is known to the tolerance. The
    /// peaks share batches (up to [`PEAKS_PER_BATCH`] at a time, `LANES / g` samples
    /// each): a stage samples ±k·H/(m+1), k = 1..m, around each current best, where H
    /// is the half-width still in doubt, and the spacing H/(m+1) becomes the next H.
    /// A peak's true position is within one spacing of its best sample, so the zoom
    /// stops once the spacing is within the tolerance.
    fn refine(
        &self,
        target: &Prepared,
        similarity: SimilarityParams,
        starts: &[Peak],
        step: f64,
    ) -> Vec<Peak> {
        let tolerance = self.params.tolerance_deg.to_radians();
        let mut refined = Vec::with_capacity(starts.len());
        for group in starts.chunks(PEAKS_PER_BATCH) {
            let per_peak = LANES / group.len();
            let m = per_peak / 2;
            // lane l samples peak l / per_peak (spare lanes repeat the last peak)
            let peak_of = |l: usize| (l / per_peak).min(group.len() - 1);
            let mut best = group.to_vec();
            let mut half = step;
            loop {
                let spacing = half / (m + 1) as f64;
                let yaws: [f64; LANES] = std::array::from_fn(|l| {
                    let slot = l % per_peak;
                    let k = (slot / 2 + 1) as f64;
                    let offset = if slot.is_multiple_of(2) { -k } else { k } * spacing;
                    best[peak_of(l)].yaw + offset
                });
                let values = self.query.similarity_lanes(
                    target,
                    &YawBatch::new(&yaws),
                    similarity,
                    Precision::Full,
                );
                for (l, (&yaw, &s)) in yaws.iter().zip(&values).enumerate() {
                    let peak = &mut best[peak_of(l)];
                    let sample = Peak { yaw, similarity: s };
                    if beats(&sample, peak) {
                        *peak = sample;
                    }
                }
                if spacing <= tolerance {
                    break;
                }
                half = spacing;
            }
            refined.extend(best.into_iter().map(|mut p| {
                p.yaw = p.yaw.rem_euclid(TAU);
                p
            }));
        }
        refined
    }

    /// Orientation of the query against `target`. Deterministic: the same inputs
    /// give the same estimate whatever else is being searched.
    pub fn search(
        &self,
        target: &Prepared,
        similarity: SimilarityParams,
        want_curve: bool,
    ) -> YawEstimate {
        let grid = self.grid(target, similarity);
        let n = grid.len();
        let step = TAU / n as f64;

        let mut peaks: Vec<usize> = (0..n)
            .filter(|&i| grid[i] > grid[(i + n - 1) % n] && grid[i] >= grid[(i + 1) % n])
            .collect();
        if peaks.is_empty() {
            // A flat curve (e.g. no shared bins): any yaw is as good as another.
            peaks.push(0);
        }
        peaks.sort_by(|&a, &b| grid[b].total_cmp(&grid[a]).then(a.cmp(&b)));
        // Of the grid yaws tied with the highest (a plateau, or equal peaks), the
        // one nearest 0 is refined first.
        let top = grid[peaks[0]];
        let lead = (0..n)
            .filter(|&i| tied(grid[i], top))
            .min_by(|&a, &b| {
                circular_distance(self.yaws[a], 0.0)
                    .total_cmp(&circular_distance(self.yaws[b], 0.0))
            })
            .unwrap_or(peaks[0]);
        if lead != peaks[0] {
            peaks.retain(|&i| i != lead);
            peaks.insert(0, lead);
        }

        let at = |i: usize| Peak {
            yaw: self.yaws[i],
            similarity: grid[i],
        };
        let starts: Vec<Peak> = peaks
            .iter()
            .take(self.params.peaks_to_refine)
            .map(|&i| at(i))
            .collect();
        let refined = self.refine(target, similarity, &starts, step);
        let best = *refined
            .iter()
            .reduce(|a, b| if beats(b, a) { b } else { a })
            .expect("at least one peak is refined");

        let separation = self.params.min_separation_deg.to_radians();
        let far = |yaw: f64| circular_distance(yaw, best.yaw) >= separation;
        let unrefined = peaks
            .iter()
            .skip(self.params.peaks_to_refine)
            .map(|&i| at(i));
        let runner_up = refined
            .iter()
            .copied()
            .chain(unrefined)
            .filter(|p| far(p.yaw))
            .reduce(|a, b| if b.similarity > a.similarity { b } else { a });
        let second = (0..n)
            .filter(|&i| far(self.yaws[i]))
            .map(|i| grid[i])
            .chain(runner_up.map(|p| p.similarity))
            .fold(0.0, f64::max);
        let confidence = if best.similarity > 0.0 {
            (1.0 - second / best.similarity).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let curve = if want_curve {
            (0..n).map(at).collect()
        } else {
            Vec::new()
        };
        YawEstimate {
            best,
            runner_up,
            confidence,
            curve,
        }
    }
}

/// Angular distance on the circle, in [0, π].
pub fn circular_distance(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(TAU);
    d.min(TAU - d)
}

/// Orientation of `query` against `target` (both as spatiograms of one scheme).
pub fn estimate_yaw(
    query: &super::Spatiogram,
    target: &super::Spatiogram,
    similarity: SimilarityParams,
    params: YawSearchParams,
    want_curve: bool,
) -> Result<YawEstimate> {
    query.scheme().ensure_same(target.scheme())?;
    let search = YawSearch::new(&Prepared::new(query), params)?;
    Ok(search.search(&Prepared::new(target), similarity, want_curve))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::origin::tests::spatiogram_of;
    use crate::Spatiogram;

    /// Blobs `eps` off the yaw axis, round about it: with `eps` 0 every yaw gives
    /// the same similarity.
    fn near_axis(eps: f64) -> Spatiogram {
        let blobs: Vec<_> = [0.213, 0.7137, 1.3311]
            .iter()
            .enumerate()
            .map(|(i, &y)| {
                let a = 0.0317 + 0.0123 * i as f64;
                ([eps, y, 0.0], [a, 0.0, 0.0, 0.05, 0.0, a])
            })
            .collect();
        spatiogram_of(&blobs)
    }

    fn self_compare(s: &Spatiogram) -> YawEstimate {
        let (sim, yaw) = (SimilarityParams::default(), YawSearchParams::default());
        estimate_yaw(s, s, sim, yaw, true).unwrap()
    }

    /// Ties resolve to the smallest |yaw|: a flat curve, or one that saturates at 1
    /// on a plateau around 0 (10 and 30 nm off the axis: 310° and 350° before).
    #[test]
    fn ties_resolve_to_the_smallest_yaw() {
        let flat = self_compare(&near_axis(0.0));
        assert!(flat
            .curve
            .iter()
            .all(|p| p.similarity == flat.curve[0].similarity));
        assert_eq!(flat.best.yaw_deg(), 0.0, "{flat:?}");
        for eps in [1e-8, 3e-8] {
            let e = self_compare(&near_axis(eps));
            let saturated = e.curve.iter().filter(|p| p.similarity == 1.0).count();
            assert!(
                saturated > 1 && saturated < e.curve.len(),
                "a plateau: {e:?}"
            );
            assert_eq!(e.best.yaw_deg(), 0.0, "{eps}: {e:?}");
        }
    }
}
