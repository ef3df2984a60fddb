//! Random valid spatiograms from a seed, for property tests and benchmarks: the
//! same seed gives the same spatiogram everywhere.

use spatiogram::rng::SplitMix64;
use spatiogram::{Bin, Channel, Component, Gaussian, Mixture, Scheme, Spatiogram};

/// The generator the tests draw from (SplitMix64 on a scrambled seed, so seeds 0,
/// 1, 2, … do not start from nearby states).
pub fn rng(seed: u64) -> SplitMix64 {
    SplitMix64::new(seed ^ 0xA076_1D64_78BD_642F)
}

/// A random SPD covariance `A Aᵀ + s² I`, upper triangle `[xx, xy, xz, yy, yz, zz]`.
pub fn random_cov(rng: &mut SplitMix64, spread: f64, floor: f64) -> [f64; 6] {
    let a: Vec<f64> = (0..9).map(|_| rng.range(-spread, spread)).collect();
    let m = |i: usize, j: usize| (0..3).map(|k| a[i * 3 + k] * a[j * 3 + k]).sum::<f64>();
    let f = floor * floor;
    [
        m(0, 0) + f,
        m(0, 1),
        m(0, 2),
        m(1, 1) + f,
        m(1, 2),
        m(2, 2) + f,
    ]
}

/// How big a random spatiogram may be.
pub struct Shape {
    pub bins: u16,
    pub max_bins_per_channel: usize,
    pub max_components: usize,
    /// Probability that a channel is left empty (only if another channel has bins).
    pub empty_channel: f64,
}

impl Default for Shape {
    fn default() -> Self {
        Self {
            bins: 8,
            max_bins_per_channel: 5,
            max_components: 4,
            empty_channel: 0.0,
        }
    }
}

/// A random valid `rgY<bins>` spatiogram: means within ±0.8 m across, 0–1.5 m up.
pub fn random_spatiogram(seed: u64, shape: &Shape) -> Spatiogram {
    let mut rng = rng(seed);
    let scheme = Scheme::rgy(shape.bins).expect("the test shapes use valid bin counts");
    let mut channels = Vec::new();
    for c in 0..3 {
        if c > 0 && rng.next_f64() < shape.empty_channel {
            channels.push(Channel::new(vec![]).expect("an empty channel is valid"));
            continue;
        }
        let count = 1 + rng.index(shape.max_bins_per_channel.min(usize::from(shape.bins)));
        let mut indices: Vec<u16> = (0..shape.bins).collect();
        for i in 0..indices.len() {
            let j = i + rng.index(indices.len() - i);
            indices.swap(i, j);
        }
        let raw: Vec<f64> = (0..count).map(|_| rng.range(0.05, 1.0)).collect();
        let total: f64 = raw.iter().sum();
        let bins = indices[..count]
            .iter()
            .zip(&raw)
            .map(|(&index, n)| {
                let m = 1 + rng.index(shape.max_components);
                let w: Vec<f64> = (0..m).map(|_| rng.range(0.1, 1.0)).collect();
                let wt: f64 = w.iter().sum();
                let comps = w
                    .iter()
                    .map(|wi| Component {
                        weight: wi / wt,
                        gaussian: Gaussian::new(
                            [
                                rng.range(-0.8, 0.8),
                                rng.range(0.0, 1.5),
                                rng.range(-0.8, 0.8),
                            ],
                            random_cov(&mut rng, 0.3, 0.01),
                        )
                        .expect("A Aᵀ + s² I is positive definite"),
                    })
                    .collect();
                Bin::new(
                    index,
                    n / total,
                    Mixture::new(comps).expect("weights sum to 1"),
                )
                .expect("bin fractions are positive")
            })
            .collect();
        channels.push(Channel::new(bins).expect("fractions sum to 1, indices unique"));
    }
    Spatiogram::new(scheme, 100 + rng.index(10_000) as u64, channels)
        .expect("every part was validated")
}

/// A random spatiogram with one Gaussian per bin (ρ(h, h) = 1).
pub fn single_gaussian(seed: u64, bins: u16) -> Spatiogram {
    random_spatiogram(
        seed,
        &Shape {
            bins,
            max_components: 1,
            ..Shape::default()
        },
    )
}
