//! Orientation search (SPEC §6): `yaw(h_q, h_L) = argmax_θ ρ(R_y(θ) h_q, h_L)`.
//!
//! A coarse grid over [0, 360°) finds the peaks; golden-section search refines the
//! best few to the requested tolerance. The query's grid rotations are computed once
//! ([`RotatedQuery`]) and shared by every candidate of a top-k search.

use std::f64::consts::TAU;

use super::error::{Result, SpatiogramError};
use super::similarity::{Prepared, SimilarityParams};

/// Orientation search parameters (SPEC §6 defaults).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct YawSearchParams {
    /// Coarse grid step in degrees (*default* 10); rounded so the grid closes.
    pub coarse_step_deg: f64,
    /// Width of the final refinement bracket in degrees (*default* 0.5).
    pub tolerance_deg: f64,
    /// A second peak must be at least this far from the best (*default* 30°).
    pub min_separation_deg: f64,
    /// How many of the highest grid peaks are refined (*default* 2: the best and
    /// a runner-up candidate).
    pub peaks_to_refine: usize,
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

    fn grid_len(&self) -> usize {
        (360.0 / self.coarse_step_deg).round().max(4.0) as usize
    }
}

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

/// The query rotated to every coarse grid yaw, computed once per query.
#[derive(Debug, Clone)]
pub struct RotatedQuery {
    base: Prepared,
    params: YawSearchParams,
    yaws: Vec<f64>,
    rotations: Vec<Prepared>,
}

impl RotatedQuery {
    pub fn new(query: &Prepared, params: YawSearchParams) -> Result<Self> {
        params.validate()?;
        let n = params.grid_len();
        let yaws: Vec<f64> = (0..n).map(|i| TAU * i as f64 / n as f64).collect();
        let rotations = yaws.iter().map(|&y| query.rotated(y)).collect();
        Ok(Self {
            base: query.clone(),
            params,
            yaws,
            rotations,
        })
    }

    pub fn base(&self) -> &Prepared {
        &self.base
    }

    /// A buffer with the query's layout for [`RotatedQuery::search`].
    pub fn scratch(&self) -> Prepared {
        self.base.clone()
    }

    /// Orientation of the query against `target`. Deterministic: the same inputs
    /// give the same estimate whatever else is being searched.
    pub fn search(
        &self,
        target: &Prepared,
        similarity: SimilarityParams,
        want_curve: bool,
        scratch: &mut Prepared,
    ) -> YawEstimate {
        let grid: Vec<f64> = self
            .rotations
            .iter()
            .map(|q| q.similarity(target, similarity))
            .collect();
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

        let mut evaluate = |yaw: f64| {
            self.base.rotate_into(yaw, scratch);
            scratch.similarity(target, similarity)
        };
        let tolerance = self.params.tolerance_deg.to_radians();
        let refined: Vec<Peak> = peaks
            .iter()
            .take(self.params.peaks_to_refine)
            .map(|&i| golden_max(&mut evaluate, self.yaws[i], grid[i], step, tolerance))
            .collect();
        let best = *refined
            .iter()
            .reduce(|a, b| if b.similarity > a.similarity { b } else { a })
            .expect("at least one peak is refined");

        let separation = self.params.min_separation_deg.to_radians();
        let far = |yaw: f64| circular_distance(yaw, best.yaw) >= separation;
        let unrefined = peaks
            .iter()
            .skip(self.params.peaks_to_refine)
            .map(|&i| Peak {
                yaw: self.yaws[i],
                similarity: grid[i],
            });
        let runner_up = refined
            .iter()
            .copied()
            .chain(unrefined)
            .filter(|p| far(p.yaw))
            .reduce(|a, b| if b.similarity > a.similarity { b } else { a });
        let second = self
            .yaws
            .iter()
            .zip(&grid)
            .filter(|(y, _)| far(**y))
            .map(|(_, s)| *s)
            .chain(runner_up.map(|p| p.similarity))
            .fold(0.0, f64::max);
        let confidence = if best.similarity > 0.0 {
            (1.0 - second / best.similarity).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let curve = if want_curve {
            self.yaws
                .iter()
                .zip(&grid)
                .map(|(&yaw, &similarity)| Peak { yaw, similarity })
                .collect()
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

/// Golden-section maximisation of `f` on `[centre − half, centre + half]` until the
/// bracket is at most `tolerance` wide; returns the best point evaluated (never
/// worse than the grid point it started from).
fn golden_max(
    f: &mut impl FnMut(f64) -> f64,
    centre: f64,
    centre_value: f64,
    half: f64,
    tolerance: f64,
) -> Peak {
    const INV_PHI: f64 = 0.618_033_988_749_894_9;
    let (mut a, mut b) = (centre - half, centre + half);
    let mut c = b - INV_PHI * (b - a);
    let mut d = a + INV_PHI * (b - a);
    let (mut fc, mut fd) = (f(c), f(d));
    let mut best = Peak {
        yaw: centre,
        similarity: centre_value,
    };
    let consider = |yaw: f64, s: f64, best: &mut Peak| {
        if s > best.similarity {
            *best = Peak { yaw, similarity: s };
        }
    };
    consider(c, fc, &mut best);
    consider(d, fd, &mut best);
    while b - a > tolerance {
        if fc >= fd {
            b = d;
            d = c;
            fd = fc;
            c = b - INV_PHI * (b - a);
            fc = f(c);
            consider(c, fc, &mut best);
        } else {
            a = c;
            c = d;
            fc = fd;
            d = a + INV_PHI * (b - a);
            fd = f(d);
            consider(d, fd, &mut best);
        }
    }
    best.yaw = best.yaw.rem_euclid(TAU);
    best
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
    let grid = RotatedQuery::new(&Prepared::new(query), params)?;
    let mut scratch = grid.scratch();
    Ok(grid.search(&Prepared::new(target), similarity, want_curve, &mut scratch))
}
