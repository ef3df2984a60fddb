//! Fusion of aspects into one landmark entry (SPEC §7, paper §IV.B and §V.C–D).
//!
//! Both strategies start the same way: each aspect's Gaussians are rotated into
//! the landmark frame by the aspect's yaw and pooled per bin, weighted by how many
//! of the aspect's points they stand for.
//!
//! - `Aspects` (the paper's fusion): the pooled Gaussians are the entry's mixture.
//! - `Cluster` (the paper's multi-view clustering): the pool is re-clustered into
//!   `m` components by the paper's k-means run over the pooled Gaussians instead of
//!   over raw points. A cluster of whole components is then merged with its moments
//!   preserved, which gives exactly the mean and covariance the raw points of those
//!   components would have had. We chose this form because the entry can then be
//!   rebuilt from stored aspects alone (prebuilt aspects carry no points, and frame
//!   aspects would otherwise need every 3-D point kept).
//!
//! Bounded growth: a bin never holds more than `max_components_per_bin`; beyond
//! that the pair whose merge loses least (Runnalls' KL-divergence bound) is merged,
//! moments preserved, until it fits.
//!
//! Order independence: aspects are sorted into a canonical order (by yaw and
//! content fingerprint) before anything else, so fusing the same aspects in any
//! order gives bit-for-bit the same entry.

use std::collections::BTreeMap;
use std::f64::consts::TAU;

use super::builder::KMeansParams;
use super::error::{Result, SpatiogramError};
use super::model::{Bin, Channel, Component, Gaussian, Mixture, Spatiogram};
use super::registration::{register_set, RegistrationParams};
use super::rng::SplitMix64;
use super::sym3::{self, Vec3};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FusionStrategy {
    /// Each aspect's rotated bins become mixture members (*default*).
    #[default]
    Aspects,
    /// Re-cluster each bin's pooled, rotated Gaussians into `cluster_components`.
    Cluster,
}

crate::named_enum!(FusionStrategy { Aspects => "aspects", Cluster => "cluster" });

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FusionParams {
    pub strategy: FusionStrategy,
    /// Cap on components per bin of a fused entry (*default* 16).
    pub max_components_per_bin: usize,
    /// m of the `Cluster` strategy (*default* 4).
    pub cluster_components: usize,
    /// Stopping rule and seed of the `Cluster` strategy's k-means.
    pub kmeans: KMeansParams,
    /// Register the aspects to each other before fusing (their origins are
    /// estimates from single views: see [`super::registration`]); `None` fuses
    /// them about their own origins, as the paper does.
    pub registration: Option<RegistrationParams>,
}

impl Default for FusionParams {
    fn default() -> Self {
        Self {
            strategy: FusionStrategy::Aspects,
            max_components_per_bin: 16,
            cluster_components: 4,
            kmeans: KMeansParams::default(),
            registration: None,
        }
    }
}

impl FusionParams {
    pub fn validate(&self) -> Result<()> {
        if self.max_components_per_bin == 0 || self.max_components_per_bin > 256 {
            return Err(SpatiogramError::invalid(
                "fusion.max_components_per_bin",
                "must be in 1..=256",
            ));
        }
        if self.cluster_components == 0 || self.cluster_components > self.max_components_per_bin {
            return Err(SpatiogramError::invalid(
                "fusion.cluster_components",
                "must be in 1..=max_components_per_bin",
            ));
        }
        if let Some(r) = &self.registration {
            r.validate()?;
        }
        Ok(())
    }
}

/// One view of a landmark: its spatiogram and the yaw that maps it into the
/// landmark frame (`p_L = R_y(yaw) p_V`, radians).
#[derive(Debug, Clone, Copy)]
pub struct Aspect<'a> {
    pub spatiogram: &'a Spatiogram,
    pub yaw: f64,
    /// The view's origin is on the landmark's axis (known, not estimated):
    /// registration leaves it where it is.
    pub anchored: bool,
}

/// Fuse aspects into one entry. The result depends only on the set of aspects.
pub fn fuse(aspects: &[Aspect<'_>], params: &FusionParams) -> Result<Spatiogram> {
    Ok(fuse_registered(aspects, params)?.0)
}

/// [`fuse`], with the registration offset it gave each aspect (landmark-frame x,
/// z, metres; in the order of `aspects`; zero without registration).
pub fn fuse_registered(
    aspects: &[Aspect<'_>],
    params: &FusionParams,
) -> Result<(Spatiogram, Vec<[f64; 2]>)> {
    params.validate()?;
    let first = aspects
        .first()
        .ok_or_else(|| SpatiogramError::invalid("aspects", "at least one aspect is required"))?;
    for (i, a) in aspects.iter().enumerate() {
        first
            .spatiogram
            .scheme()
            .ensure_same(a.spatiogram.scheme())?;
        if !a.yaw.is_finite() {
            return Err(SpatiogramError::invalid(
                format!("aspects[{i}].yaw"),
                "must be finite",
            ));
        }
    }

    let offsets = match &params.registration {
        Some(r) => register_set(aspects, r)?,
        None => vec![[0.0, 0.0]; aspects.len()],
    };
    let mut placed: Vec<Placed<'_>> = aspects
        .iter()
        .zip(&offsets)
        .map(|(a, offset)| Placed {
            spatiogram: a.spatiogram,
            yaw: a.yaw.rem_euclid(TAU),
            offset_m: *offset,
        })
        .collect();
    placed.sort_by(|x, y| {
        x.yaw
            .total_cmp(&y.yaw)
            .then(x.spatiogram.fingerprint().cmp(&y.spatiogram.fingerprint()))
    });
    let scheme = first.spatiogram.scheme().clone();
    let mut pool = Pool::new(&scheme);
    for p in &placed {
        pool.add_aspect(p);
    }
    Ok((pool.finish(scheme, params), offsets))
}

/// An aspect as fusion places it in the landmark frame: turned by its yaw
/// (radians), then moved by its registration offset (landmark-frame x, z, metres).
#[derive(Debug, Clone, Copy)]
pub struct Placed<'a> {
    pub spatiogram: &'a Spatiogram,
    pub yaw: f64,
    pub offset_m: [f64; 2],
}

/// `entry` with one more aspect fused in (`None`: the aspect is the entry's
/// first): the entry's components, weighted by the points they stand for, pooled
/// with the placed aspect's and reduced to the entry's bound again. The cost
/// depends on the bound and the aspect, not on how many aspects the entry
/// already holds (SPEC §7); folding the aspects one by one in the same order
/// always gives the same entry, which is how an entry is rebuilt.
///
/// The same as [`fuse`] while no bin exceeds `max_components_per_bin` (up to
/// rounding and the members' order); beyond it the greedy merges see the pool
/// one aspect at a time, so the entry depends on the order aspects arrived in.
pub fn fold(
    entry: Option<&Spatiogram>,
    aspect: Placed<'_>,
    params: &FusionParams,
) -> Result<Spatiogram> {
    params.validate()?;
    if !aspect.yaw.is_finite() || aspect.offset_m.iter().any(|v| !v.is_finite()) {
        return Err(SpatiogramError::invalid(
            "aspect",
            "yaw and offset must be finite",
        ));
    }
    let scheme = aspect.spatiogram.scheme().clone();
    let mut pool = Pool::new(&scheme);
    if let Some(entry) = entry {
        entry.scheme().ensure_same(&scheme)?;
        pool.add_entry(entry);
    }
    pool.add_aspect(&aspect);
    Ok(pool.finish(scheme, params))
}

/// [`fold`] over `aspects` in their order, from the first: an entry rebuilt
/// from its stored aspects (in the order they were fused).
pub fn fold_all(aspects: &[Placed<'_>], params: &FusionParams) -> Result<Spatiogram> {
    let (first, rest) = aspects
        .split_first()
        .ok_or_else(|| SpatiogramError::invalid("aspects", "at least one aspect is required"))?;
    let mut entry = fold(None, *first, params)?;
    for a in rest {
        entry = fold(Some(&entry), *a, params)?;
    }
    Ok(entry)
}

/// One bin of a pool: the mass its members stand for (points · n) and the
/// members, weighted Gaussians in the landmark frame.
type PooledBin = (f64, Vec<(f64, Gaussian)>);

/// Per channel, by bin index, what the aspects put in each bin.
struct Pool {
    channels: Vec<BTreeMap<u16, PooledBin>>,
    points: u64,
}

impl Pool {
    fn new(scheme: &super::Scheme) -> Self {
        Self {
            channels: vec![BTreeMap::new(); scheme.channels().len()],
            points: 0,
        }
    }

    /// A fused entry's components as they are (already in the landmark frame).
    fn add_entry(&mut self, entry: &Spatiogram) {
        self.add(entry, None);
    }

    fn add_aspect(&mut self, a: &Placed<'_>) {
        self.add(
            a.spatiogram,
            Some((a.yaw, [a.offset_m[0], 0.0, a.offset_m[1]])),
        );
    }

    /// `s`'s members, turned and moved by `placement` (yaw, shift) if given.
    fn add(&mut self, s: &Spatiogram, placement: Option<(f64, [f64; 3])>) {
        let points = s.points() as f64;
        self.points += s.points();
        for (pooled, channel) in self.channels.iter_mut().zip(s.channels()) {
            for bin in channel.bins() {
                let entry = pooled.entry(bin.index()).or_default();
                let mass = points * bin.n();
                entry.0 += mass;
                for comp in bin.mixture().components() {
                    let g = match placement {
                        Some((yaw, shift)) => comp.gaussian.rotated_yaw(yaw).shifted(shift),
                        None => comp.gaussian,
                    };
                    entry.1.push((mass * comp.weight, g));
                }
            }
        }
    }

    /// Each bin reduced to the bound (or re-clustered), renormalised.
    fn finish(self, scheme: super::Scheme, params: &FusionParams) -> Spatiogram {
        let channels = self
            .channels
            .into_iter()
            .enumerate()
            .map(|(c, pooled)| {
                let bins = pooled
                    .into_iter()
                    .map(|(index, (mass, members))| {
                        let seed = SplitMix64::mix(
                            params.kmeans.seed ^ ((c as u64) << 32 | u64::from(index)),
                        );
                        let reduced = match params.strategy {
                            FusionStrategy::Aspects => {
                                reduce_runnalls(members, params.max_components_per_bin)
                            }
                            FusionStrategy::Cluster => cluster_gaussians(
                                members,
                                params.cluster_components,
                                &params.kmeans,
                                seed,
                            ),
                        };
                        let components = reduced
                            .into_iter()
                            .map(|(weight, gaussian)| Component { weight, gaussian })
                            .collect();
                        Bin::from_parts(index, mass, Mixture::renormalised(components))
                    })
                    .collect();
                // Aspects with an empty channel (all-black views) simply do not count in it.
                Channel::renormalised(bins)
            })
            .collect();
        Spatiogram::from_parts(scheme, self.points, channels)
    }
}

/// `s` with every bin's mixture merged (moments preserved, Runnalls' order) down to
/// at most `max_components_per_bin` components: a cheaper stand-in for the
/// coarse stages of a search. Bin masses are unchanged.
pub fn reduced(s: &Spatiogram, max_components_per_bin: usize) -> Spatiogram {
    let max = max_components_per_bin.max(1);
    let channels = s
        .channels()
        .iter()
        .map(|channel| {
            let bins = channel
                .bins()
                .iter()
                .map(|bin| {
                    let members = bin
                        .mixture()
                        .components()
                        .iter()
                        .map(|c| (c.weight, c.gaussian))
                        .collect();
                    let components = reduce_runnalls(members, max)
                        .into_iter()
                        .map(|(weight, gaussian)| Component { weight, gaussian })
                        .collect();
                    Bin::from_parts(bin.index(), bin.n(), Mixture::renormalised(components))
                })
                .collect();
            Channel::renormalised(bins)
        })
        .collect();
    Spatiogram::from_parts(s.scheme().clone(), s.points(), channels)
}

fn ln_det(g: &Gaussian) -> f64 {
    sym3::det(&g.cov_upper()).ln()
}

/// Runnalls' upper bound on the KL divergence caused by merging two components.
fn merge_cost(a: (f64, &Gaussian, f64), b: (f64, &Gaussian, f64)) -> f64 {
    let (_, merged) = Gaussian::merge(&[(a.0, a.1), (b.0, b.1)]);
    0.5 * ((a.0 + b.0) * ln_det(&merged) - a.0 * a.2 - b.0 * b.2)
}

/// Greedily merge the cheapest pair until at most `max` components remain.
/// Deterministic: ties go to the lowest index pair of the canonical order.
fn reduce_runnalls(mut comps: Vec<(f64, Gaussian)>, max: usize) -> Vec<(f64, Gaussian)> {
    if comps.len() <= max {
        return comps;
    }
    let total: f64 = comps.iter().map(|c| c.0).sum();
    for c in &mut comps {
        c.0 /= total;
    }
    let n = comps.len();
    let mut logdet: Vec<f64> = comps.iter().map(|c| ln_det(&c.1)).collect();
    let mut alive = vec![true; n];
    let mut cost = vec![f64::INFINITY; n * n];
    for i in 0..n {
        for j in i + 1..n {
            cost[i * n + j] = merge_cost(
                (comps[i].0, &comps[i].1, logdet[i]),
                (comps[j].0, &comps[j].1, logdet[j]),
            );
        }
    }
    for _ in 0..n - max {
        let mut best = (usize::MAX, usize::MAX, f64::INFINITY);
        for i in (0..n).filter(|&i| alive[i]) {
            for j in (i + 1..n).filter(|&j| alive[j]) {
                if cost[i * n + j] < best.2 {
                    best = (i, j, cost[i * n + j]);
                }
            }
        }
        let (i, j, _) = best;
        let merged = Gaussian::merge(&[(comps[i].0, &comps[i].1), (comps[j].0, &comps[j].1)]);
        comps[i] = merged;
        logdet[i] = ln_det(&comps[i].1);
        alive[j] = false;
        for k in (0..n).filter(|&k| alive[k] && k != i) {
            let (lo, hi) = (k.min(i), k.max(i));
            cost[lo * n + hi] = merge_cost(
                (comps[lo].0, &comps[lo].1, logdet[lo]),
                (comps[hi].0, &comps[hi].1, logdet[hi]),
            );
        }
    }
    comps
        .into_iter()
        .zip(alive)
        .filter_map(|(c, keep)| keep.then_some(c))
        .collect()
}

/// The paper's k-means over weighted Gaussians (their means stand for their points,
/// their weights for how many), then a moment-preserving merge of each cluster.
fn cluster_gaussians(
    comps: Vec<(f64, Gaussian)>,
    m: usize,
    params: &KMeansParams,
    seed: u64,
) -> Vec<(f64, Gaussian)> {
    if comps.len() <= m {
        return comps;
    }
    let means: Vec<Vec3> = comps.iter().map(|c| c.1.mean_array()).collect();
    let weights: Vec<f64> = comps.iter().map(|c| c.0).collect();
    let (assignment, k) = super::builder::kmeans(&means, Some(&weights), m, params, seed);
    (0..k)
        .filter_map(|j| {
            let members: Vec<(f64, &Gaussian)> = comps
                .iter()
                .zip(&assignment)
                .filter(|(_, &a)| a == j)
                .map(|((w, g), _)| (*w, g))
                .collect();
            (!members.is_empty()).then(|| Gaussian::merge(&members))
        })
        .collect()
}
