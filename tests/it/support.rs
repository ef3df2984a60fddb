//! Generators shared by the tests: random valid spatiograms from a seed.

use landmark_registry::spatiogram::{
    Bin, Channel, Component, Gaussian, Mixture, Scheme, Spatiogram,
};

/// SplitMix64, so generated data depends only on the seed.
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Self(seed ^ 0xA076_1D64_78BD_642F)
    }

    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }

    pub fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n as u64) as usize
    }
}

/// A random SPD covariance `A Aᵀ + s² I`.
pub fn random_cov(rng: &mut Rng, spread: f64, floor: f64) -> [f64; 6] {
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

pub fn random_spatiogram(seed: u64, shape: &Shape) -> Spatiogram {
    let mut rng = Rng::new(seed);
    let scheme = Scheme::rgy(shape.bins).unwrap();
    let mut channels = Vec::new();
    for c in 0..3 {
        if c > 0 && rng.uniform() < shape.empty_channel {
            channels.push(Channel::new(vec![]).unwrap());
            continue;
        }
        let count = 1 + rng.below(shape.max_bins_per_channel.min(usize::from(shape.bins)));
        let mut indices: Vec<u16> = (0..shape.bins).collect();
        for i in 0..indices.len() {
            let j = i + rng.below(indices.len() - i);
            indices.swap(i, j);
        }
        let raw: Vec<f64> = (0..count).map(|_| rng.range(0.05, 1.0)).collect();
        let total: f64 = raw.iter().sum();
        let bins = indices[..count]
            .iter()
            .zip(&raw)
            .map(|(&index, n)| {
                let m = 1 + rng.below(shape.max_components);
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
                        .unwrap(),
                    })
                    .collect();
                Bin::new(index, n / total, Mixture::new(comps).unwrap()).unwrap()
            })
            .collect();
        channels.push(Channel::new(bins).unwrap());
    }
    Spatiogram::new(scheme, 100 + rng.below(10_000) as u64, channels).unwrap()
}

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
