//! The validated spatiogram model: Gaussians, mixtures, bins, channels, spatiograms.
//!
//! Every constructor checks its invariants (SPEC §4) and returns a typed error
//! naming the offending field; a value of these types is therefore always valid
//! ("parse, don't validate"), and the maths downstream never re-checks.

use nalgebra::{Matrix3, Vector3};

use super::error::{ensure_finite, Result, SpatiogramError};
use super::scheme::Scheme;
use super::sym3::{self, Sym3, Vec3};

/// Smallest eigenvalue a stored covariance may have (m²): σ = 1 µm. Anything
/// smaller is not a measurement and makes the similarity ill-conditioned.
pub const MIN_EIGENVALUE: f64 = 1e-12;

/// Tolerance on "sums to 1" for weights and bin fractions; within it the values
/// are renormalised exactly (clients round, e.g. to 4 decimals in JSON).
pub const SUM_TOLERANCE: f64 = 1e-3;

/// Sums within round-off of 1 are left alone, so values that were normalised once
/// (e.g. read back from storage) keep their exact bits.
fn already_normalised(total: f64) -> bool {
    (total - 1.0).abs() <= 1e-12
}

/// A 3-D Gaussian with a symmetric positive-definite covariance (metres).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gaussian {
    mean: Vec3,
    cov: Sym3,
}

impl Gaussian {
    /// From a mean and the covariance's upper triangle `[xx, xy, xz, yy, yz, zz]`.
    pub fn new(mean: [f64; 3], cov: [f64; 6]) -> Result<Self> {
        ensure_finite("mean", &mean)?;
        ensure_finite("cov", &cov)?;
        // Stored descriptors are re-validated on every load: the cheap test first.
        if sym3::clearly_above(&cov, MIN_EIGENVALUE) {
            return Ok(Self { mean, cov });
        }
        let smallest = sym3::eigenvalues(&cov)[2];
        // The eigenvalue test alone can be fooled by round-off; Cholesky is the definition.
        let chol_ok = nalgebra::Cholesky::new(sym3::to_matrix(&cov)).is_some();
        if !chol_ok || smallest < MIN_EIGENVALUE {
            return Err(SpatiogramError::invalid(
                "cov",
                format!(
                    "not symmetric positive definite (smallest eigenvalue {smallest:.3e}, need ≥ {MIN_EIGENVALUE:e})"
                ),
            ));
        }
        Ok(Self { mean, cov })
    }

    /// From nalgebra types; the matrix must be symmetric.
    pub fn from_nalgebra(mean: &Vector3<f64>, cov: &Matrix3<f64>) -> Result<Self> {
        let scale = cov.abs().max().max(1.0);
        if (cov - cov.transpose()).abs().max() > 1e-9 * scale {
            return Err(SpatiogramError::invalid("cov", "not symmetric"));
        }
        Self::new([mean.x, mean.y, mean.z], sym3::from_matrix(cov))
    }

    /// Sample moments with the covariance floor applied (SPEC §4): `Σ + σ₀²I`
    /// when there are fewer than `floor.min_points` points or Σ is degenerate.
    pub(crate) fn from_moments(
        mean: Vec3,
        cov: Sym3,
        count: usize,
        floor: &CovarianceFloor,
    ) -> Self {
        let s2 = floor.sigma0 * floor.sigma0;
        let degenerate = count < floor.min_points || sym3::eigenvalues(&cov)[2] < s2;
        let cov = if degenerate {
            [
                cov[0] + s2,
                cov[1],
                cov[2],
                cov[3] + s2,
                cov[4],
                cov[5] + s2,
            ]
        } else {
            cov
        };
        Self { mean, cov }
    }

    pub fn mean(&self) -> Vector3<f64> {
        Vector3::from(self.mean)
    }

    pub fn cov(&self) -> Matrix3<f64> {
        sym3::to_matrix(&self.cov)
    }

    pub fn mean_array(&self) -> [f64; 3] {
        self.mean
    }

    /// Upper triangle `[xx, xy, xz, yy, yz, zz]`.
    pub fn cov_upper(&self) -> [f64; 6] {
        self.cov
    }

    /// `μ → R_y(θ)μ, Σ → R_y(θ) Σ R_y(θ)ᵀ`.
    pub fn rotated_yaw(&self, yaw: f64) -> Self {
        let (s, c) = yaw.sin_cos();
        Self {
            mean: sym3::rotate_yaw_vec(&self.mean, c, s),
            cov: sym3::rotate_yaw(&self.cov, c, s),
        }
    }

    /// The same Gaussian moved by `offset` (a translation keeps it valid).
    pub fn shifted(&self, offset: [f64; 3]) -> Self {
        Self {
            mean: std::array::from_fn(|i| self.mean[i] + offset[i]),
            cov: self.cov,
        }
    }

    /// The Bhattacharyya coefficient ψ of SPEC §5, in (0, 1].
    pub fn bhattacharyya(&self, other: &Gaussian) -> f64 {
        super::kernel::psi(&self.mean, &self.cov, &other.mean, &other.cov)
    }

    /// Moment-preserving merge of weighted Gaussians: the mean and covariance of
    /// the union of the points they summarise. Weights must sum to > 0.
    pub fn merge(parts: &[(f64, &Gaussian)]) -> (f64, Gaussian) {
        let total: f64 = parts.iter().map(|(w, _)| w).sum();
        let mut mean = [0.0; 3];
        for (w, g) in parts {
            for (m, gm) in mean.iter_mut().zip(g.mean) {
                *m += w / total * gm;
            }
        }
        let mut cov = [0.0; 6];
        for (w, g) in parts {
            let d = [
                g.mean[0] - mean[0],
                g.mean[1] - mean[1],
                g.mean[2] - mean[2],
            ];
            let spread = sym3::add(&g.cov, &sym3::outer(&d));
            cov = sym3::add(&cov, &sym3::scale(&spread, w / total));
        }
        // A convex combination of SPD matrices plus PSD terms stays SPD.
        (total, Gaussian { mean, cov })
    }
}

/// Covariance floor parameters (SPEC §4).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CovarianceFloor {
    /// σ₀ in metres (*default* 0.01).
    pub sigma0: f64,
    /// Fewer points than this cannot give a full-rank 3-D covariance (*default* 4).
    pub min_points: usize,
}

impl Default for CovarianceFloor {
    fn default() -> Self {
        Self {
            sigma0: 0.01,
            min_points: 4,
        }
    }
}

/// One weighted member of a mixture.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Component {
    pub weight: f64,
    pub gaussian: Gaussian,
}

/// A mixture of Gaussians with weights ≥ 0 summing to 1.
#[derive(Debug, Clone, PartialEq)]
pub struct Mixture {
    components: Vec<Component>,
}

impl Mixture {
    pub fn new(components: Vec<Component>) -> Result<Self> {
        if components.is_empty() {
            return Err(SpatiogramError::invalid(
                "components",
                "at least one component is required",
            ));
        }
        for (i, c) in components.iter().enumerate() {
            if !c.weight.is_finite() || c.weight < 0.0 {
                return Err(SpatiogramError::invalid(
                    format!("components[{i}].weight"),
                    format!("must be a finite number ≥ 0, got {}", c.weight),
                ));
            }
        }
        let total: f64 = components.iter().map(|c| c.weight).sum();
        if (total - 1.0).abs() > SUM_TOLERANCE {
            return Err(SpatiogramError::invalid(
                "components",
                format!("weights must sum to 1, got {total}"),
            ));
        }
        Ok(Self::renormalised(components))
    }

    /// Weights proportional to the given ones (which must sum to > 0).
    pub(crate) fn renormalised(mut components: Vec<Component>) -> Self {
        let total: f64 = components.iter().map(|c| c.weight).sum();
        if !already_normalised(total) {
            for c in &mut components {
                c.weight /= total;
            }
        }
        Self { components }
    }

    pub fn single(gaussian: Gaussian) -> Self {
        Self {
            components: vec![Component {
                weight: 1.0,
                gaussian,
            }],
        }
    }

    pub fn components(&self) -> &[Component] {
        &self.components
    }

    pub fn rotated_yaw(&self, yaw: f64) -> Self {
        Self {
            components: self
                .components
                .iter()
                .map(|c| Component {
                    weight: c.weight,
                    gaussian: c.gaussian.rotated_yaw(yaw),
                })
                .collect(),
        }
    }
}

/// One occupied histogram bin: its fraction `n` of the channel's points and the
/// mixture of where those points sit.
#[derive(Debug, Clone, PartialEq)]
pub struct Bin {
    index: u16,
    n: f64,
    mixture: Mixture,
}

impl Bin {
    pub fn new(index: u16, n: f64, mixture: Mixture) -> Result<Self> {
        if !n.is_finite() || n <= 0.0 || n > 1.0 + SUM_TOLERANCE {
            return Err(SpatiogramError::invalid(
                "n",
                format!("must be in (0, 1] (empty bins are not stored), got {n}"),
            ));
        }
        Ok(Self { index, n, mixture })
    }

    pub fn index(&self) -> u16 {
        self.index
    }

    pub fn n(&self) -> f64 {
        self.n
    }

    pub fn mixture(&self) -> &Mixture {
        &self.mixture
    }
}

/// The occupied bins of one channel, sorted by index, with `Σ n = 1` (or no bins).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Channel {
    bins: Vec<Bin>,
}

impl Channel {
    /// Bins in any order; duplicates are an error. An empty list is an empty channel
    /// (e.g. chromaticity of an all-black view).
    pub fn new(mut bins: Vec<Bin>) -> Result<Self> {
        let mut order: Vec<usize> = (0..bins.len()).collect();
        order.sort_by_key(|&i| bins[i].index);
        for pair in order.windows(2) {
            if bins[pair[0]].index == bins[pair[1]].index {
                return Err(SpatiogramError::invalid(
                    format!("bins[{}].index", pair[1].max(pair[0])),
                    format!("bin {} appears twice", bins[pair[0]].index),
                ));
            }
        }
        if !bins.is_empty() {
            let total: f64 = bins.iter().map(|b| b.n).sum();
            if (total - 1.0).abs() > SUM_TOLERANCE {
                return Err(SpatiogramError::invalid(
                    "bins",
                    format!("bin fractions n must sum to 1, got {total}"),
                ));
            }
            if !already_normalised(total) {
                for b in &mut bins {
                    b.n /= total;
                }
            }
        }
        bins.sort_by_key(|b| b.index);
        Ok(Self { bins })
    }

    /// Bins whose fractions are proportional to the given ones (internal builders).
    pub(crate) fn renormalised(mut bins: Vec<Bin>) -> Self {
        let total: f64 = bins.iter().map(|b| b.n).sum();
        if !already_normalised(total) {
            for b in &mut bins {
                b.n /= total;
            }
        }
        bins.sort_by_key(|b| b.index);
        Self { bins }
    }

    pub fn bins(&self) -> &[Bin] {
        &self.bins
    }
}

/// A terrain spatiogram: one channel per channel of its scheme, plus the number of
/// 3-D points it summarises (used to weight aspects when fusing).
#[derive(Debug, Clone, PartialEq)]
pub struct Spatiogram {
    scheme: Scheme,
    points: u64,
    channels: Vec<Channel>,
}

impl Spatiogram {
    pub fn new(scheme: Scheme, points: u64, channels: Vec<Channel>) -> Result<Self> {
        let specs = scheme.channels();
        if channels.len() != specs.len() {
            return Err(SpatiogramError::invalid(
                "channels",
                format!(
                    "scheme {} has {} channels, got {}",
                    scheme.name(),
                    specs.len(),
                    channels.len()
                ),
            ));
        }
        for (c, (channel, spec)) in channels.iter().zip(specs).enumerate() {
            for (b, bin) in channel.bins.iter().enumerate() {
                if bin.index >= spec.bins {
                    return Err(SpatiogramError::invalid(
                        format!("channels[{c}].bins[{b}].index"),
                        format!(
                            "bin {} is outside scheme {} (channel {} has {} bins)",
                            bin.index,
                            scheme.name(),
                            spec.name,
                            spec.bins
                        ),
                    ));
                }
            }
        }
        if channels.iter().all(|c| c.bins.is_empty()) {
            return Err(SpatiogramError::invalid(
                "channels",
                "no occupied bin in any channel",
            ));
        }
        if points == 0 {
            return Err(SpatiogramError::invalid("points", "must be ≥ 1"));
        }
        Ok(Self {
            scheme,
            points,
            channels,
        })
    }

    pub fn scheme(&self) -> &Scheme {
        &self.scheme
    }

    pub fn points(&self) -> u64 {
        self.points
    }

    pub fn channels(&self) -> &[Channel] {
        &self.channels
    }

    /// The same spatiogram with every Gaussian rotated by `R_y(yaw)`.
    pub fn rotated_yaw(&self, yaw: f64) -> Self {
        let channels = self
            .channels
            .iter()
            .map(|c| Channel {
                bins: c
                    .bins
                    .iter()
                    .map(|b| Bin {
                        index: b.index,
                        n: b.n,
                        mixture: b.mixture.rotated_yaw(yaw),
                    })
                    .collect(),
            })
            .collect();
        Self {
            scheme: self.scheme.clone(),
            points: self.points,
            channels,
        }
    }

    /// The same spatiogram with every mean moved by `offset` (metres): the view
    /// frame's origin moved by `−offset`. Covariances are unchanged. A non-finite
    /// offset is an error.
    pub fn translated(&self, offset: [f64; 3]) -> Result<Self> {
        if !offset.iter().all(|v| v.is_finite()) {
            return Err(SpatiogramError::invalid("offset", "must be finite"));
        }
        let channels = self
            .channels
            .iter()
            .map(|c| Channel {
                bins: c
                    .bins
                    .iter()
                    .map(|b| Bin {
                        index: b.index,
                        n: b.n,
                        mixture: Mixture {
                            components: b
                                .mixture
                                .components
                                .iter()
                                .map(|k| Component {
                                    weight: k.weight,
                                    gaussian: k.gaussian.shifted(offset),
                                })
                                .collect(),
                        },
                    })
                    .collect(),
            })
            .collect();
        Ok(Self {
            scheme: self.scheme.clone(),
            points: self.points,
            channels,
        })
    }

    /// Most components any bin has (1 for a single-Gaussian spatiogram).
    pub fn max_components_per_bin(&self) -> usize {
        self.channels
            .iter()
            .flat_map(|c| &c.bins)
            .map(|b| b.mixture.components.len())
            .max()
            .unwrap_or(0)
    }

    pub fn component_count(&self) -> usize {
        self.channels
            .iter()
            .flat_map(|c| &c.bins)
            .map(|b| b.mixture.components.len())
            .sum()
    }

    /// A hash of the exact content (FNV-1a over the bits); equal spatiograms have
    /// equal fingerprints. Used to order aspects canonically before fusing.
    pub fn fingerprint(&self) -> u64 {
        let mut h = Fnv::default();
        h.bytes(self.scheme.name().as_bytes());
        h.word(self.points);
        for c in &self.channels {
            h.word(c.bins.len() as u64);
            for b in &c.bins {
                h.word(u64::from(b.index));
                h.word(b.n.to_bits());
                for comp in &b.mixture.components {
                    h.word(comp.weight.to_bits());
                    for v in comp.gaussian.mean.iter().chain(&comp.gaussian.cov) {
                        h.word(v.to_bits());
                    }
                }
            }
        }
        h.0
    }

    /// Internal constructor for builders whose output is valid by construction.
    pub(crate) fn from_parts(scheme: Scheme, points: u64, channels: Vec<Channel>) -> Self {
        Self {
            scheme,
            points,
            channels,
        }
    }
}

impl Bin {
    pub(crate) fn from_parts(index: u16, n: f64, mixture: Mixture) -> Self {
        Self { index, n, mixture }
    }
}

struct Fnv(u64);

impl Default for Fnv {
    fn default() -> Self {
        Self(0xcbf2_9ce4_8422_2325)
    }
}

impl Fnv {
    fn bytes(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 ^= u64::from(b);
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }

    fn word(&mut self, w: u64) {
        self.bytes(&w.to_le_bytes());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn iso(sigma: f64) -> [f64; 6] {
        let v = sigma * sigma;
        [v, 0.0, 0.0, v, 0.0, v]
    }

    #[test]
    fn gaussian_rejects_bad_covariances_by_name() {
        let e = Gaussian::new([0.0; 3], [1.0, 2.0, 0.0, 1.0, 0.0, 1.0]).unwrap_err();
        assert_eq!(e.field(), Some("cov"));
        let e = Gaussian::new([0.0; 3], [0.0; 6]).unwrap_err();
        assert_eq!(e.field(), Some("cov"));
        let e = Gaussian::new([f64::NAN, 0.0, 0.0], iso(0.1)).unwrap_err();
        assert_eq!(e.field(), Some("mean"));
        let e = Gaussian::new([0.0; 3], [1.0, 0.0, 0.0, f64::INFINITY, 0.0, 1.0]).unwrap_err();
        assert_eq!(e.field(), Some("cov"));
        let asym = Matrix3::new(1.0, 0.5, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0);
        assert!(Gaussian::from_nalgebra(&Vector3::zeros(), &asym).is_err());
        assert!(Gaussian::new([0.0; 3], iso(0.1)).is_ok());
    }

    #[test]
    fn floor_applies_to_degenerate_or_tiny_clusters() {
        let floor = CovarianceFloor::default();
        let flat = [0.04, 0.0, 0.0, 0.04, 0.0, 0.0];
        let g = Gaussian::from_moments([0.0; 3], flat, 100, &floor);
        assert!((g.cov_upper()[5] - 1e-4).abs() < 1e-15);
        let full = iso(0.2);
        let g = Gaussian::from_moments([0.0; 3], full, 100, &floor);
        assert_eq!(g.cov_upper(), full);
        let g = Gaussian::from_moments([0.0; 3], full, 3, &floor);
        assert!((g.cov_upper()[0] - 0.0401).abs() < 1e-12);
    }

    #[test]
    fn merge_preserves_the_moments_of_the_union() {
        // Two point sets {-1, 1} and {3, 5} on x: union mean 2, variance 5.
        let a = Gaussian::new([0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 1.0, 0.0, 1.0]).unwrap();
        let b = Gaussian::new([4.0, 0.0, 0.0], [1.0, 0.0, 0.0, 1.0, 0.0, 1.0]).unwrap();
        let (w, m) = Gaussian::merge(&[(0.5, &a), (0.5, &b)]);
        assert_eq!(w, 1.0);
        assert_eq!(m.mean_array(), [2.0, 0.0, 0.0]);
        assert!((m.cov_upper()[0] - 5.0).abs() < 1e-12);
        assert!((m.cov_upper()[3] - 1.0).abs() < 1e-12);
    }

    #[test]
    fn channels_validate_fractions_and_indices() {
        let g = Gaussian::new([0.0; 3], iso(0.1)).unwrap();
        let bin = |i, n| Bin::new(i, n, Mixture::single(g)).unwrap();
        assert!(Channel::new(vec![bin(3, 0.5), bin(1, 0.5)]).is_ok());
        let e = Channel::new(vec![bin(3, 0.5), bin(3, 0.5)]).unwrap_err();
        assert_eq!(e.field(), Some("bins[1].index"));
        let e = Channel::new(vec![bin(3, 0.5), bin(4, 0.4)]).unwrap_err();
        assert_eq!(e.field(), Some("bins"));
        assert_eq!(
            Bin::new(0, 0.0, Mixture::single(g)).unwrap_err().field(),
            Some("n")
        );
        let ch = Channel::new(vec![bin(31, 1.0)]).unwrap();
        let e = Spatiogram::new(
            Scheme::rgy(16).unwrap(),
            10,
            vec![ch.clone(), ch.clone(), ch],
        )
        .unwrap_err();
        assert_eq!(e.field(), Some("channels[0].bins[0].index"));
    }

    #[test]
    fn mixture_weights_must_sum_to_one() {
        let g = Gaussian::new([0.0; 3], iso(0.1)).unwrap();
        let c = |w| Component {
            weight: w,
            gaussian: g,
        };
        assert!(Mixture::new(vec![c(0.25), c(0.75)]).is_ok());
        assert_eq!(
            Mixture::new(vec![c(0.2), c(0.2)]).unwrap_err().field(),
            Some("components")
        );
        assert_eq!(
            Mixture::new(vec![c(-0.5), c(1.5)]).unwrap_err().field(),
            Some("components[0].weight")
        );
        assert!(Mixture::new(vec![]).is_err());
    }

    #[test]
    fn translation_moves_means_only() {
        let g = Gaussian::new([0.1, 0.2, 0.3], [0.04, 0.01, 0.0, 0.09, 0.0, 0.01]).unwrap();
        let ch = Channel::new(vec![Bin::new(2, 1.0, Mixture::single(g)).unwrap()]).unwrap();
        let s =
            Spatiogram::new(Scheme::rgy(8).unwrap(), 5, vec![ch.clone(), ch.clone(), ch]).unwrap();
        let t = s.translated([1.0, -0.5, 0.25]).unwrap();
        let moved = t.channels()[1].bins()[0].mixture().components()[0].gaussian;
        assert_eq!(moved.mean_array(), [1.1, -0.3, 0.55]);
        assert_eq!(moved.cov_upper(), g.cov_upper());
        assert_eq!(
            t.translated([-1.0, 0.5, -0.25]).unwrap().channels()[0].bins()[0].n(),
            1.0
        );
        assert_eq!(
            s.translated([f64::NAN, 0.0, 0.0]).unwrap_err().field(),
            Some("offset")
        );
    }
}
