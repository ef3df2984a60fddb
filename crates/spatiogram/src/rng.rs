//! A tiny seeded generator (SplitMix64, Steele, Lea & Flood 2014), so builds and
//! synthetic data are reproducible everywhere without a dependency.

const GOLDEN_GAMMA: u64 = 0x9E37_79B9_7F4A_7C15;

#[derive(Debug, Clone)]
pub struct SplitMix64 {
    state: u64,
}

impl SplitMix64 {
    pub fn new(seed: u64) -> Self {
        Self { state: seed }
    }

    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(GOLDEN_GAMMA);
        Self::mix(self.state)
    }

    /// The SplitMix64 finaliser: a fast, well-mixing bijection on u64.
    pub fn mix(mut z: u64) -> u64 {
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    pub fn next_f64(&mut self) -> f64 {
        unit_f64(self.next_u64())
    }

    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next_f64()
    }

    /// Uniform index in 0..n (n > 0); the modulo bias is irrelevant here.
    pub fn index(&mut self, n: usize) -> usize {
        (self.next_u64() % n.max(1) as u64) as usize
    }

    /// An approximately standard normal sample (see [`approx_normal`]).
    pub fn next_normal(&mut self) -> f64 {
        approx_normal(self.next_u64())
    }
}

/// The top 53 bits as a float in [0, 1). (Via i64: x86-64 converts signed integers
/// in one instruction but needs a branchy sequence for u64.)
pub fn unit_f64(bits: u64) -> f64 {
    ((bits >> 11) as i64) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// An approximately standard normal number from 64 random bits: the sum of four
/// 16-bit uniforms (Irwin–Hall), rescaled to unit variance. Tails stop at ±3.46σ,
/// which is fine for noise models, and it costs no logarithm or sine.
pub fn approx_normal(bits: u64) -> f64 {
    let sum: f64 = (0..4)
        .map(|k| (((bits >> (16 * k)) & 0xFFFF) as f64 + 0.5) * (1.0 / 65536.0))
        .sum();
    (sum - 2.0) * 3f64.sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn splitmix_is_reproducible_and_seed_dependent() {
        let run = |seed| {
            let mut rng = SplitMix64::new(seed);
            (0..4).map(|_| rng.next_u64()).collect::<Vec<_>>()
        };
        assert_eq!(run(7), run(7));
        assert_ne!(run(7), run(8));
    }

    #[test]
    fn normals_have_zero_mean_and_unit_variance() {
        let mut rng = SplitMix64::new(42);
        let n = 20_000;
        let (mut sum, mut sum_sq) = (0.0, 0.0);
        for _ in 0..n {
            let a = rng.next_normal();
            sum += a;
            sum_sq += a * a;
        }
        let mean = sum / n as f64;
        let var = sum_sq / n as f64 - mean * mean;
        assert!(mean.abs() < 0.02, "mean {mean}");
        assert!((var - 1.0).abs() < 0.03, "variance {var}");
    }
}
