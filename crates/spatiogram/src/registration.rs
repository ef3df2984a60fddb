//! Registration of a landmark's aspects to each other, so that an entry can be
//! fused without knowing where the landmark's axis is.
//!
//! Each aspect's origin is an estimate made from one view (the pipeline's axis
//! estimate), off the true axis by up to the landmark's depth radius, differently
//! for every view: rotating the aspects about their own origins smears the entry
//! and spoils every later yaw. The yaws are known (given, or from the pose); the
//! horizontal offsets are not. Views from nearby azimuths see shared surfaces, so
//! the offset between two aspects is where their spatiograms, both turned into the
//! landmark's orientation, agree best (a search over horizontal translations of
//! coarse, one-Gaussian-per-bin summaries). The pairwise offsets then give every
//! aspect's offset by least squares, the gauge fixed by the aspects whose origin
//! is known (anchored) or, when none is, by putting the common origin at the
//! centroid of the aspects' own estimates — where a query's estimate would put it.

use std::f64::consts::{PI, TAU};

use super::error::{Result, SpatiogramError};
use super::fusion::Aspect;
use super::model::{Bin, Channel, Component, Gaussian, Mixture, Spatiogram};
use super::similarity::{Combine, Measure, Prepared, SimilarityParams};

/// How aspects are registered to each other.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RegistrationParams {
    /// Offsets searched between two aspects: [−reach, reach]² metres.
    pub reach_m: f64,
    /// Grid spacing of the first pass (then refined `refine_levels` times on 3×3
    /// neighbourhoods at half the spacing).
    pub step_m: f64,
    pub refine_levels: u32,
    /// Aspects further apart in azimuth share too little surface to register.
    pub max_pair_angle_deg: f64,
    /// A pair counts only when its best agreement reaches this (normalized ρ̂).
    pub min_similarity: f64,
    /// Where a view's visible surface sits, as a share of the landmark's radius
    /// in front of its axis: two views agree best with their fronts pulled
    /// together, so each pairwise offset is corrected by this much.
    pub front_share: f64,
}

impl Default for RegistrationParams {
    /// ±0.5 m in 10 cm steps refined three times (to 1.25 cm); pairs up to 120°
    /// apart.
    fn default() -> Self {
        Self {
            reach_m: 0.5,
            step_m: 0.1,
            refine_levels: 3,
            max_pair_angle_deg: 120.0,
            min_similarity: 0.05,
            front_share: 0.64,
        }
    }
}

impl RegistrationParams {
    pub fn validate(&self) -> Result<()> {
        let bad = |field: &str, reason: &str| {
            Err(SpatiogramError::invalid(
                format!("fusion.registration.{field}"),
                reason,
            ))
        };
        if !(self.step_m.is_finite() && self.step_m > 0.0) {
            return bad("step_m", "must be a number > 0");
        }
        if !(self.reach_m.is_finite() && (0.0..=3.0).contains(&self.reach_m)) {
            return bad("reach_m", "must be a number in [0, 3]");
        }
        if self.reach_m / self.step_m > 30.0 {
            return bad("reach_m", "more than 30 steps each way");
        }
        if self.refine_levels > 8 {
            return bad("refine_levels", "must be at most 8");
        }
        if !(self.max_pair_angle_deg.is_finite()
            && (0.0..=180.0).contains(&self.max_pair_angle_deg))
        {
            return bad("max_pair_angle_deg", "must be in [0, 180]");
        }
        if !(self.min_similarity.is_finite() && (0.0..=1.0).contains(&self.min_similarity)) {
            return bad("min_similarity", "must be in [0, 1]");
        }
        Ok(())
    }
}

/// Every bin's mixture merged into one Gaussian (moments preserved), turned by
/// `yaw`: cheap to compare, and as good as the full mixture for placing a view.
fn coarse(s: &Spatiogram, yaw: f64) -> Result<Spatiogram> {
    let channels = s
        .channels()
        .iter()
        .map(|c| {
            let bins = c
                .bins()
                .iter()
                .map(|b| {
                    let parts: Vec<(f64, &Gaussian)> = b
                        .mixture()
                        .components()
                        .iter()
                        .map(|k| (k.weight, &k.gaussian))
                        .collect();
                    let (_, merged) = Gaussian::merge(&parts);
                    Bin::new(
                        b.index(),
                        b.n(),
                        Mixture::new(vec![Component {
                            weight: 1.0,
                            gaussian: merged.rotated_yaw(yaw),
                        }])?,
                    )
                })
                .collect::<Result<Vec<_>>>()?;
            Channel::new(bins)
        })
        .collect::<Result<Vec<_>>>()?;
    Spatiogram::new(s.scheme().clone(), s.points(), channels)
}

/// The translation `t` (landmark-frame x, z) that makes `moving + t` agree best
/// with `fixed`, and that agreement.
fn best_offset(
    moving: &Spatiogram,
    fixed: &Prepared,
    params: &RegistrationParams,
) -> Result<([f64; 2], f64)> {
    let measure = SimilarityParams {
        measure: Measure::Normalized,
        combine: Combine::Mean,
    };
    let score = |t: [f64; 2]| -> Result<f64> {
        let moved = Prepared::new(&moving.translated([t[0], 0.0, t[1]])?);
        Ok(moved.similarity(fixed, measure))
    };
    let n = (params.reach_m / params.step_m + 1e-9).floor() as i32;
    let mut best = ([0.0, 0.0], score([0.0, 0.0])?);
    for i in -n..=n {
        for j in -n..=n {
            let t = [f64::from(i) * params.step_m, f64::from(j) * params.step_m];
            let s = score(t)?;
            if s > best.1 {
                best = (t, s);
            }
        }
    }
    let mut spacing = params.step_m;
    for _ in 0..params.refine_levels {
        spacing *= 0.5;
        let centre = best.0;
        for i in -1..=1 {
            for j in -1..=1 {
                if (i, j) == (0, 0) {
                    continue;
                }
                let t = [
                    centre[0] + f64::from(i) * spacing,
                    centre[1] + f64::from(j) * spacing,
                ];
                let s = score(t)?;
                if s > best.1 {
                    best = (t, s);
                }
            }
        }
    }
    Ok(best)
}

/// Horizontal direction from the landmark toward a camera at azimuth `yaw`
/// (landmark-frame x, z).
fn toward(yaw: f64) -> [f64; 2] {
    [yaw.sin(), yaw.cos()]
}

/// The landmark's radius as one view sees it: from the spread of all its points
/// across the view (the luma channel holds every point), `r = √(2·var)` as for
/// points spread over the visible half of a circle.
fn across_radius(s: &Spatiogram) -> f64 {
    let Some(channel) = s.channels().last() else {
        return 0.0;
    };
    let (mut m1, mut m2) = (0.0, 0.0);
    for b in channel.bins() {
        for k in b.mixture().components() {
            let w = b.n() * k.weight;
            let x = k.gaussian.mean_array()[0];
            m1 += w * x;
            m2 += w * (k.gaussian.cov_upper()[0] + x * x);
        }
    }
    (2.0 * (m2 - m1 * m1).max(0.0)).sqrt()
}

fn azimuth_gap(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(TAU);
    d.min(TAU - d)
}

/// Each aspect's horizontal offset (landmark-frame x, z, metres): where its origin
/// lies relative to the entry's common origin. Fusing aspect `i` turned by its yaw
/// and moved by `offsets[i]` puts every view in one frame. Anchored aspects keep
/// offset 0; aspects registered to none of the others keep their own origin.
pub fn register(aspects: &[Aspect<'_>], params: &RegistrationParams) -> Result<Vec<[f64; 2]>> {
    params.validate()?;
    let n = aspects.len();
    if n < 2 || aspects.iter().all(|a| a.anchored) {
        return Ok(vec![[0.0, 0.0]; n]);
    }
    let views: Vec<Registered> = aspects.iter().map(Registered::new).collect::<Result<_>>()?;
    let mut pairs = Vec::new();
    for i in 0..n {
        for j in i + 1..n {
            if aspects[i].anchored && aspects[j].anchored {
                continue;
            }
            if let Some((t, agreement)) = views[i].offset_to(&views[j], params)? {
                pairs.push((i, j, t, agreement));
            }
        }
    }
    Ok(solve(aspects, &pairs))
}

/// [`register`] over the set of `aspects`, whatever their order: they are
/// registered in a canonical order (yaw, then content fingerprint), and the
/// offsets come back in the order given.
pub fn register_set(aspects: &[Aspect<'_>], params: &RegistrationParams) -> Result<Vec<[f64; 2]>> {
    let mut order: Vec<usize> = (0..aspects.len()).collect();
    let key = |a: &Aspect<'_>| (a.yaw.rem_euclid(TAU), a.spatiogram.fingerprint());
    order.sort_by(|&i, &j| {
        let (a, b) = (key(&aspects[i]), key(&aspects[j]));
        a.0.total_cmp(&b.0).then(a.1.cmp(&b.1))
    });
    let canonical: Vec<Aspect<'_>> = order.iter().map(|&i| aspects[i]).collect();
    let offsets = register(&canonical, params)?;
    let mut in_order = vec![[0.0, 0.0]; aspects.len()];
    for (&i, offset) in order.iter().zip(offsets) {
        in_order[i] = offset;
    }
    Ok(in_order)
}

/// The offset of one more aspect against aspects already registered (their
/// offsets fixed, e.g. an entry's nearest views by yaw): the least-squares
/// placement of `new` alone, `Σ w (c_new − c_i − t_i,new)²`, so the cost does not
/// grow with the entry's history. `None` when it registers to none of them (it
/// then keeps its own origin) or is anchored.
pub fn register_one(
    new: &Aspect<'_>,
    placed: &[(Aspect<'_>, [f64; 2])],
    params: &RegistrationParams,
) -> Result<Option<[f64; 2]>> {
    params.validate()?;
    if new.anchored {
        return Ok(None);
    }
    let view = Registered::new(new)?;
    let (mut sum, mut weight) = ([0.0f64; 2], 0.0f64);
    for (other, offset) in placed {
        if let Some((t, agreement)) = Registered::new(other)?.offset_to(&view, params)? {
            let w = agreement * agreement;
            sum[0] += w * (offset[0] + t[0]);
            sum[1] += w * (offset[1] + t[1]);
            weight += w;
        }
    }
    Ok((weight > 0.0).then(|| [sum[0] / weight, sum[1] / weight]))
}

/// One aspect ready for pairwise registration: its coarse summary turned into
/// the landmark's orientation, and the radius its view sees.
struct Registered<'a> {
    aspect: &'a Aspect<'a>,
    turned: Spatiogram,
    prepared: Prepared,
    radius: f64,
}

impl<'a> Registered<'a> {
    fn new(aspect: &'a Aspect<'a>) -> Result<Self> {
        let turned = coarse(aspect.spatiogram, aspect.yaw)?;
        let prepared = Prepared::new(&turned);
        Ok(Self {
            aspect,
            turned,
            prepared,
            radius: across_radius(aspect.spatiogram),
        })
    }

    /// `t ≈ c_other − c_self` and the agreement it was found at, or `None` when
    /// the two are too far apart in azimuth or agree too little.
    fn offset_to(
        &self,
        other: &Registered<'_>,
        params: &RegistrationParams,
    ) -> Result<Option<([f64; 2], f64)>> {
        let max_gap = params.max_pair_angle_deg.to_radians().min(PI);
        if azimuth_gap(self.aspect.yaw, other.aspect.yaw) > max_gap + 1e-9 {
            return Ok(None);
        }
        let (t, agreement) = best_offset(&other.turned, &self.prepared, params)?;
        if agreement < params.min_similarity {
            return Ok(None);
        }
        // The fronts seen from i and j sit k·r toward their cameras:
        // t = c_j − c_i + k·r·(d_i − d_j).
        let r = 0.5 * (self.radius + other.radius) * params.front_share;
        let (di, dj) = (toward(self.aspect.yaw), toward(other.aspect.yaw));
        Ok(Some((
            [t[0] - r * (di[0] - dj[0]), t[1] - r * (di[1] - dj[1])],
            agreement,
        )))
    }
}

/// Least squares for the offsets c: Σ w (c_j − c_i − t_ij)² with anchored c = 0,
/// or Σ c = 0 when nothing is anchored; aspects in no pair stay at 0. Solved by
/// Gauss–Seidel sweeps on the (tiny, diagonally dominant) normal equations.
fn solve(aspects: &[Aspect<'_>], pairs: &[(usize, usize, [f64; 2], f64)]) -> Vec<[f64; 2]> {
    let n = aspects.len();
    let mut c = vec![[0.0f64; 2]; n];
    let connected: Vec<bool> = (0..n)
        .map(|k| pairs.iter().any(|&(i, j, _, _)| i == k || j == k))
        .collect();
    let anchored = aspects.iter().any(|a| a.anchored);
    for _ in 0..200 {
        for k in 0..n {
            if aspects[k].anchored || !connected[k] {
                continue;
            }
            let (mut sum, mut weight) = ([0.0f64; 2], 0.0f64);
            for &(i, j, t, w) in pairs {
                let w = w * w;
                if i == k {
                    // c_k = c_j − t
                    sum[0] += w * (c[j][0] - t[0]);
                    sum[1] += w * (c[j][1] - t[1]);
                    weight += w;
                } else if j == k {
                    // c_k = c_i + t
                    sum[0] += w * (c[i][0] + t[0]);
                    sum[1] += w * (c[i][1] + t[1]);
                    weight += w;
                }
            }
            if weight > 0.0 {
                c[k] = [sum[0] / weight, sum[1] / weight];
            }
        }
        if !anchored {
            // The gauge: the common origin at the centroid of the registered
            // aspects' own origin estimates.
            let members: Vec<usize> = (0..n).filter(|&k| connected[k]).collect();
            let count = members.len().max(1) as f64;
            let mean = members.iter().fold([0.0, 0.0], |m, &k| {
                [m[0] + c[k][0] / count, m[1] + c[k][1] / count]
            });
            for &k in &members {
                c[k] = [c[k][0] - mean[0], c[k][1] - mean[1]];
            }
        }
    }
    c
}
