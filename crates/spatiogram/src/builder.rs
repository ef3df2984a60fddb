//! Building spatiograms from view-frame points (SPEC §4, paper §IV.A).
//!
//! Points are bucketed per channel and bin; each occupied bin gets either one
//! Gaussian (the moments of its points) or a mixture from the paper's k-means:
//! a seeded first centre, farthest-point initialisation, Lloyd iterations until the
//! mean point-to-centre distance changes by at most ε, then full covariances
//! (floored) and weights equal to each cluster's share of the bin.

use rayon::prelude::*;

use super::error::{Result, SpatiogramError};
use super::model::{Bin, Channel, Component, CovarianceFloor, Gaussian, Mixture, Spatiogram};
use super::rng::SplitMix64;
use super::scheme::Scheme;
use super::sym3::{Sym3, Vec3};

/// What each occupied bin holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BinModel {
    /// One Gaussian per bin (the original terrain spatiogram).
    Single,
    /// Up to `m` components per bin by k-means (*default* m = 4).
    Mixture { m: usize },
}

impl Default for BinModel {
    fn default() -> Self {
        Self::Mixture { m: 4 }
    }
}

/// K-means parameters (SPEC §4).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KMeansParams {
    /// Stop when the mean point-to-centre distance changes by at most this (m, *default* 0.001).
    pub epsilon: f64,
    /// Bound on Lloyd iterations (*default* 100).
    pub max_iterations: usize,
    /// Seed of the first-centre choice; the same input and seed give the same result.
    pub seed: u64,
}

impl Default for KMeansParams {
    fn default() -> Self {
        Self {
            epsilon: 0.001,
            max_iterations: 100,
            seed: 0x5EED_5EED,
        }
    }
}

/// Largest number of components per bin a builder may be asked for.
pub const MAX_MIXTURE_COMPONENTS: usize = 64;

#[derive(Debug, Clone, PartialEq, Default)]
pub struct BuildParams {
    pub scheme: Scheme,
    pub model: BinModel,
    pub kmeans: KMeansParams,
    pub floor: CovarianceFloor,
}

impl BuildParams {
    pub fn validate(&self) -> Result<()> {
        if let BinModel::Mixture { m } = self.model {
            if m == 0 || m > MAX_MIXTURE_COMPONENTS {
                return Err(SpatiogramError::invalid(
                    "params.m",
                    format!("must be in 1..={MAX_MIXTURE_COMPONENTS}, got {m}"),
                ));
            }
        }
        if !(self.kmeans.epsilon.is_finite() && self.kmeans.epsilon >= 0.0) {
            return Err(SpatiogramError::invalid(
                "params.epsilon",
                "must be a finite number ≥ 0",
            ));
        }
        if self.kmeans.max_iterations == 0 {
            return Err(SpatiogramError::invalid(
                "params.max_iterations",
                "must be ≥ 1",
            ));
        }
        if !(self.floor.sigma0.is_finite() && self.floor.sigma0 > 0.0) {
            return Err(SpatiogramError::invalid(
                "params.sigma0",
                "must be a finite number > 0",
            ));
        }
        Ok(())
    }
}

/// Above this many points the bins are built in parallel (the result is identical).
const PARALLEL_POINTS: usize = 20_000;

/// Build a spatiogram from view-frame `positions` (metres) and per-point channel
/// `values`, laid out point-major: `values[i * channels + c]`. A non-finite value
/// means the point is absent from that channel (e.g. chromaticity of black pixels).
pub fn build_spatiogram(
    positions: &[[f64; 3]],
    values: &[f64],
    params: &BuildParams,
) -> Result<Spatiogram> {
    params.validate()?;
    let specs = params.scheme.channels();
    let nc = specs.len();
    if values.len() != positions.len() * nc {
        return Err(SpatiogramError::invalid(
            "values",
            format!(
                "expected {} values ({} points × {} channels), got {}",
                positions.len() * nc,
                positions.len(),
                nc,
                values.len()
            ),
        ));
    }
    if let Some(i) = positions
        .iter()
        .position(|p| !p.iter().all(|v| v.is_finite()))
    {
        return Err(SpatiogramError::invalid(
            format!("positions[{i}]"),
            "must be finite numbers",
        ));
    }

    // Bucket points by (channel, bin) with a counting sort: one pass, no hashing.
    let mut bin_of = vec![u16::MAX; values.len()];
    let mut counts: Vec<Vec<usize>> = specs.iter().map(|s| vec![0; usize::from(s.bins)]).collect();
    let mut present = vec![false; positions.len()];
    for (i, row) in values.chunks_exact(nc).enumerate() {
        for (c, (&v, spec)) in row.iter().zip(specs).enumerate() {
            if !v.is_finite() {
                continue;
            }
            let b = spec.bin_of(v).ok_or_else(|| {
                SpatiogramError::invalid(
                    format!("values[{i}][{c}]"),
                    format!(
                        "{v} is outside channel {} range [{}, {}]",
                        spec.name, spec.lo, spec.hi
                    ),
                )
            })?;
            bin_of[i * nc + c] = b;
            counts[c][usize::from(b)] += 1;
            present[i] = true;
        }
    }
    let points = present.iter().filter(|&&p| p).count();
    if points == 0 {
        return Err(SpatiogramError::invalid(
            "positions",
            "no point has a value in any channel",
        ));
    }

    // Offsets of each (channel, bin) run in one flat index array.
    let mut tasks = Vec::new();
    let mut offset = 0;
    for (c, per_bin) in counts.iter().enumerate() {
        for (b, &count) in per_bin.iter().enumerate() {
            if count > 0 {
                tasks.push((c, b as u16, offset, count));
                offset += count;
            }
        }
    }
    let mut cursor: Vec<Vec<usize>> = vec![Vec::new(); nc];
    for &(c, b, start, _) in &tasks {
        if cursor[c].is_empty() {
            cursor[c] = vec![0; usize::from(specs[c].bins)];
        }
        cursor[c][usize::from(b)] = start;
    }
    let mut grouped = vec![0u32; offset];
    for (i, bins) in bin_of.chunks_exact(nc).enumerate() {
        for (c, &b) in bins.iter().enumerate() {
            if b != u16::MAX {
                let slot = &mut cursor[c][usize::from(b)];
                grouped[*slot] = i as u32;
                *slot += 1;
            }
        }
    }

    let build_bin = |&(c, b, start, count): &(usize, u16, usize, usize)| {
        let pts: Vec<Vec3> = grouped[start..start + count]
            .iter()
            .map(|&i| positions[i as usize])
            .collect();
        let seed = SplitMix64::mix(params.kmeans.seed ^ ((c as u64) << 32 | u64::from(b)));
        (c, b, count, bin_mixture(&pts, params, seed))
    };
    let built: Vec<(usize, u16, usize, Mixture)> = if positions.len() >= PARALLEL_POINTS {
        tasks.par_iter().map(build_bin).collect()
    } else {
        tasks.iter().map(build_bin).collect()
    };

    let mut channels: Vec<Vec<Bin>> = vec![Vec::new(); nc];
    for (c, b, count, mixture) in built {
        channels[c].push(Bin::from_parts(b, count as f64, mixture));
    }
    let channels = channels.into_iter().map(Channel::renormalised).collect();
    Ok(Spatiogram::from_parts(
        params.scheme.clone(),
        points as u64,
        channels,
    ))
}

fn bin_mixture(points: &[Vec3], params: &BuildParams, seed: u64) -> Mixture {
    match params.model {
        BinModel::Single => {
            let (mean, cov) = moments(points.iter());
            Mixture::single(Gaussian::from_moments(
                mean,
                cov,
                points.len(),
                &params.floor,
            ))
        }
        BinModel::Mixture { m } => {
            let (assignment, k) = kmeans(points, None, m, &params.kmeans, seed);
            let components = moments_by_cluster(points, &assignment, k)
                .into_iter()
                .filter(|&(count, _, _)| count > 0)
                .map(|(count, mean, cov)| Component {
                    weight: count as f64,
                    gaussian: Gaussian::from_moments(mean, cov, count, &params.floor),
                })
                .collect();
            Mixture::renormalised(components)
        }
    }
}

/// [`moments`] of each cluster's members without gathering them: the same sums
/// in the same point order, so the same bits.
fn moments_by_cluster(points: &[Vec3], assignment: &[usize], k: usize) -> Vec<(usize, Vec3, Sym3)> {
    let mut n = vec![0.0f64; k];
    let mut mean = vec![[0.0f64; 3]; k];
    for (p, &a) in points.iter().zip(assignment) {
        n[a] += 1.0;
        for (m, v) in mean[a].iter_mut().zip(p) {
            *m += v;
        }
    }
    for (m, &count) in mean.iter_mut().zip(&n) {
        for v in m.iter_mut() {
            *v /= count;
        }
    }
    let mut cov = vec![[0.0f64; 6]; k];
    for (p, &a) in points.iter().zip(assignment) {
        let mu = mean[a];
        let d = [p[0] - mu[0], p[1] - mu[1], p[2] - mu[2]];
        let c = &mut cov[a];
        c[0] += d[0] * d[0];
        c[1] += d[0] * d[1];
        c[2] += d[0] * d[2];
        c[3] += d[1] * d[1];
        c[4] += d[1] * d[2];
        c[5] += d[2] * d[2];
    }
    (0..k)
        .map(|j| {
            let mut c = cov[j];
            for v in &mut c {
                *v /= n[j];
            }
            (n[j] as usize, mean[j], c)
        })
        .collect()
}

/// Mean and (population) covariance, two-pass for accuracy far from the origin.
pub(crate) fn moments<'a>(points: impl Iterator<Item = &'a Vec3> + Clone) -> (Vec3, Sym3) {
    let mut n = 0.0;
    let mut mean = [0.0; 3];
    for p in points.clone() {
        n += 1.0;
        for (m, v) in mean.iter_mut().zip(p) {
            *m += v;
        }
    }
    for m in &mut mean {
        *m /= n;
    }
    let mut cov = [0.0; 6];
    for p in points {
        let d = [p[0] - mean[0], p[1] - mean[1], p[2] - mean[2]];
        cov[0] += d[0] * d[0];
        cov[1] += d[0] * d[1];
        cov[2] += d[0] * d[2];
        cov[3] += d[1] * d[1];
        cov[4] += d[1] * d[2];
        cov[5] += d[2] * d[2];
    }
    for c in &mut cov {
        *c /= n;
    }
    (mean, cov)
}

#[inline]
fn dist2(a: &Vec3, b: &Vec3) -> f64 {
    (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)
}

/// Farthest-point initialisation from a seeded first centre; stops early when the
/// remaining points coincide with chosen centres (fewer distinct points than `m`).
pub(crate) fn farthest_point_centres(points: &[Vec3], m: usize, seed: u64) -> Vec<Vec3> {
    let first = (SplitMix64::new(seed).next_u64() % points.len() as u64) as usize;
    let mut centres = vec![points[first]];
    let mut nearest: Vec<f64> = points.iter().map(|p| dist2(p, &points[first])).collect();
    while centres.len() < m {
        let (far, &d) = nearest
            .iter()
            .enumerate()
            .reduce(|a, b| if b.1 > a.1 { b } else { a })
            .expect("points is not empty");
        if d <= 0.0 {
            break;
        }
        let c = points[far];
        centres.push(c);
        for (n, p) in nearest.iter_mut().zip(points) {
            *n = n.min(dist2(p, &c));
        }
    }
    centres
}

/// Index of the nearest centre (lowest index on ties) and the squared distance.
#[inline]
pub(crate) fn nearest_centre(p: &Vec3, centres: &[Vec3]) -> (usize, f64) {
    let mut best = (0, f64::INFINITY);
    for (j, c) in centres.iter().enumerate() {
        let d = dist2(p, c);
        if d < best.1 {
            best = (j, d);
        }
    }
    best
}

/// Points in structure-of-arrays form, with weights (1 for raw points).
struct Soa {
    x: Vec<f64>,
    y: Vec<f64>,
    z: Vec<f64>,
    w: Vec<f64>,
}

const KL: usize = 8;

/// One Lloyd assignment step: nearest centre of every point (lowest index on ties),
/// `Σ w·distance`, and per cluster `[Σ w·x, Σ w·y, Σ w·z, Σ w]`, for exactly `K`
/// centres. Eight points per step in fixed-size lanes (cluster indices as f64 so
/// every lane operation has one width); with `K` known the per-cluster lane sums
/// stay in registers. The tail runs the same formulas one point at a time.
#[inline(always)]
fn assign_fixed<const K: usize>(
    p: &Soa,
    centres: &[Vec3],
    assignment: &mut [u8],
    sums: &mut [[f64; 4]],
) -> f64 {
    let n = p.x.len();
    let full = n / KL * KL;
    let ctr: [Vec3; K] = std::array::from_fn(|c| centres[c]);
    let mut lane_dist = [0.0; KL];
    let mut lane_sums = [[[0.0; KL]; 4]; K];
    for base in (0..full).step_by(KL) {
        let x: [f64; KL] = std::array::from_fn(|l| p.x[base + l]);
        let y: [f64; KL] = std::array::from_fn(|l| p.y[base + l]);
        let z: [f64; KL] = std::array::from_fn(|l| p.z[base + l]);
        let w: [f64; KL] = std::array::from_fn(|l| p.w[base + l]);
        let mut best = [0.0f64; KL];
        let mut best_d2 = [f64::INFINITY; KL];
        for (c, q) in ctr.iter().enumerate() {
            for l in 0..KL {
                let d2 = (x[l] - q[0]).powi(2) + (y[l] - q[1]).powi(2) + (z[l] - q[2]).powi(2);
                let closer = d2 < best_d2[l];
                best_d2[l] = if closer { d2 } else { best_d2[l] };
                best[l] = if closer { c as f64 } else { best[l] };
            }
        }
        for l in 0..KL {
            lane_dist[l] += w[l] * best_d2[l].sqrt();
        }
        for (c, acc) in lane_sums.iter_mut().enumerate() {
            for l in 0..KL {
                let own = if best[l] == c as f64 { w[l] } else { 0.0 };
                acc[0][l] += own * x[l];
                acc[1][l] += own * y[l];
                acc[2][l] += own * z[l];
                acc[3][l] += own;
            }
        }
        for (a, b) in assignment[base..base + KL].iter_mut().zip(best) {
            *a = b as u8;
        }
    }
    let distance: f64 = lane_dist.iter().sum();
    for (s, acc) in sums.iter_mut().zip(&lane_sums) {
        for (v, lanes) in s.iter_mut().zip(acc) {
            *v = lanes.iter().sum();
        }
    }
    distance + assign_points(p, full, centres, assignment, sums)
}

/// Points `from..` one at a time, adding into `sums`; returns their `Σ w·distance`.
#[inline(always)]
fn assign_points(
    p: &Soa,
    from: usize,
    centres: &[Vec3],
    assignment: &mut [u8],
    sums: &mut [[f64; 4]],
) -> f64 {
    let mut distance = 0.0;
    for (i, a) in assignment.iter_mut().enumerate().skip(from) {
        let q = [p.x[i], p.y[i], p.z[i]];
        let (j, d2) = nearest_centre(&q, centres);
        let w = p.w[i];
        *a = j as u8;
        distance += w * d2.sqrt();
        let s = &mut sums[j];
        s[0] += w * q[0];
        s[1] += w * q[1];
        s[2] += w * q[2];
        s[3] += w;
    }
    distance
}

/// [`assign_fixed`] for any number of centres: fixed code for the common small
/// counts, point-at-a-time beyond.
#[inline(always)]
fn assign_body(p: &Soa, centres: &[Vec3], assignment: &mut [u8], sums: &mut [[f64; 4]]) -> f64 {
    match centres.len() {
        1 => assign_fixed::<1>(p, centres, assignment, sums),
        2 => assign_fixed::<2>(p, centres, assignment, sums),
        3 => assign_fixed::<3>(p, centres, assignment, sums),
        4 => assign_fixed::<4>(p, centres, assignment, sums),
        _ => {
            sums.iter_mut().for_each(|s| *s = [0.0; 4]);
            assign_points(p, 0, centres, assignment, sums)
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn assign_avx512(
    p: &Soa,
    centres: &[Vec3],
    assignment: &mut [u8],
    sums: &mut [[f64; 4]],
) -> f64 {
    assign_body(p, centres, assignment, sums)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn assign_avx2(
    p: &Soa,
    centres: &[Vec3],
    assignment: &mut [u8],
    sums: &mut [[f64; 4]],
) -> f64 {
    assign_body(p, centres, assignment, sums)
}

fn assign(p: &Soa, centres: &[Vec3], assignment: &mut [u8], sums: &mut [[f64; 4]]) -> f64 {
    use super::kernel::{kernel_path, KernelPath};
    match kernel_path() {
        // SAFETY: the feature was detected on this CPU.
        #[cfg(target_arch = "x86_64")]
        KernelPath::Avx512 => unsafe { assign_avx512(p, centres, assignment, sums) },
        #[cfg(target_arch = "x86_64")]
        KernelPath::Avx2 => unsafe { assign_avx2(p, centres, assignment, sums) },
        _ => assign_body(p, centres, assignment, sums),
    }
}

/// The paper's k-means over points with optional weights (a weight counts as
/// that many coincident points); returns each point's cluster and the number of
/// clusters. Farthest-point initialisation ignores weights, as in the paper.
pub(crate) fn kmeans(
    points: &[Vec3],
    weights: Option<&[f64]>,
    m: usize,
    params: &KMeansParams,
    seed: u64,
) -> (Vec<usize>, usize) {
    let soa = Soa {
        x: points.iter().map(|p| p[0]).collect(),
        y: points.iter().map(|p| p[1]).collect(),
        z: points.iter().map(|p| p[2]).collect(),
        w: weights.map_or_else(|| vec![1.0; points.len()], <[f64]>::to_vec),
    };
    let total: f64 = soa.w.iter().sum();
    let mut centres = farthest_point_centres(points, m.min(usize::from(u8::MAX)), seed);
    let k = centres.len();
    let mut assignment = vec![0u8; points.len()];
    let mut sums = vec![[0.0f64; 4]; k];
    let mut previous = f64::INFINITY;
    for iteration in 0.. {
        let mean_distance = assign(&soa, &centres, &mut assignment, &mut sums) / total;
        if (previous - mean_distance).abs() <= params.epsilon
            || iteration + 1 >= params.max_iterations
        {
            break;
        }
        previous = mean_distance;
        for (c, s) in centres.iter_mut().zip(&sums) {
            // An emptied cluster keeps its centre; it is dropped if still empty at the end.
            if s[3] > 0.0 {
                *c = [s[0] / s[3], s[1] / s[3], s[2] / s[3]];
            }
        }
    }
    (assignment.into_iter().map(usize::from).collect(), k)
}
