//! Stateless hash-based noise for textures and sensor noise (the seeded generator
//! for scene building is the core's [`SplitMix64`]). Everything per pixel is a pure
//! function of (seed, coordinates), so renders do not depend on thread scheduling.

use super::math::{floor_i64, Vec3};
pub use spatiogram::rng::SplitMix64;
use spatiogram::rng::{approx_normal, unit_f64};

const GOLDEN_GAMMA: u64 = 0x9E37_79B9_7F4A_7C15;

fn mix64(z: u64) -> u64 {
    SplitMix64::mix(z)
}

/// Per-axis multipliers of the lattice hash.
const LATTICE_PRIMES: [u64; 3] = [
    0x8CB9_2BA7_2F3D_8DD7,
    0xD6E8_FEB8_6659_FD93,
    0xA076_1D64_78BD_642F,
];

/// Value in [−1, 1] at a lattice point whose axis hashes were xor-ed into `h`:
/// one mixing round, because value noise needs eight lattice values per sample.
fn lattice_value(h: u64) -> f64 {
    let h = (h ^ (h >> 32)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    unit_f64(h ^ (h >> 29)) * 2.0 - 1.0
}

fn smoothstep(t: f64) -> f64 {
    t * t * (3.0 - 2.0 * t)
}

fn lerp(a: f64, b: f64, t: f64) -> f64 {
    a + (b - a) * t
}

/// Solid value noise with unit lattice spacing, in [−1, 1].
pub(crate) fn value_noise(p: Vec3, seed: u64) -> f64 {
    let (ix, iy, iz) = (floor_i64(p.x), floor_i64(p.y), floor_i64(p.z));
    let (tx, ty, tz) = (
        smoothstep(p.x - ix as f64),
        smoothstep(p.y - iy as f64),
        smoothstep(p.z - iz as f64),
    );
    // (i + 1)·P = i·P + P (wrapping), so each axis costs one multiply for both corners.
    let axis_hashes = |i: i64, prime: u64| {
        let h = (i as u64).wrapping_mul(prime);
        [h, h.wrapping_add(prime)]
    };
    let (hx, hy, hz) = (
        axis_hashes(ix, LATTICE_PRIMES[0]),
        axis_hashes(iy, LATTICE_PRIMES[1]),
        axis_hashes(iz, LATTICE_PRIMES[2]),
    );
    let corner = |dx: usize, dy: usize, dz: usize| lattice_value(seed ^ hx[dx] ^ hy[dy] ^ hz[dz]);
    // Interpolate along x, then y, then z. The ground plane has y = 0, so ty = 0
    // there and the upper layer has no weight: skipping it halves the lookups.
    let x_pair = |dy: usize| {
        (
            lerp(corner(0, dy, 0), corner(1, dy, 0), tx),
            lerp(corner(0, dy, 1), corner(1, dy, 1), tx),
        )
    };
    let (near0, near1) = x_pair(0);
    let (z0, z1) = if ty == 0.0 {
        (near0, near1)
    } else {
        let (far0, far1) = x_pair(1);
        (lerp(near0, far0, ty), lerp(near1, far1, ty))
    };
    lerp(z0, z1, tz)
}

/// Fractal sum of up to `octaves` value-noise layers (each twice the frequency and
/// half the amplitude of the last), scaled into [−1, 1]. `cell` is the coarsest
/// feature size. Layers finer than two `footprint`s (the size one pixel covers on the
/// surface; 0 = unlimited) fade out and are skipped: the pixel would average them
/// away, so they would only alias, and skipping them saves most of the cost on far
/// surfaces.
pub(crate) fn fractal_noise(p: Vec3, cell: f64, octaves: u32, seed: u64, footprint: f64) -> f64 {
    // Sum of the amplitudes 1 + 1/2 + ... over all `octaves`, skipped ones included.
    let total = 2.0 * (1.0 - 1.0 / f64::from(1u32 << octaves.min(31)));
    let mut sum = 0.0;
    let mut amplitude = 1.0;
    let mut octave_cell = cell;
    for octave in 0..octaves {
        // Full weight from two footprints per cell up, none at one footprint or less.
        let weight = (octave_cell / footprint - 1.0).clamp(0.0, 1.0);
        if weight == 0.0 {
            break;
        }
        let layer = value_noise(
            p * (1.0 / octave_cell),
            seed.wrapping_add(u64::from(octave)),
        );
        sum += weight * amplitude * layer;
        amplitude *= 0.5;
        octave_cell *= 0.5;
    }
    sum / total
}

/// Approximately standard normal samples for one pixel's three channels,
/// independent across (seed, stream, index).
pub(crate) fn pixel_normals(seed: u64, stream: u64, index: u64) -> [f64; 3] {
    let base = mix64(seed ^ mix64(index.wrapping_mul(2).wrapping_add(stream)));
    std::array::from_fn(|c| {
        approx_normal(mix64(
            base.wrapping_add((c as u64).wrapping_mul(GOLDEN_GAMMA)),
        ))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn value_noise_is_bounded_continuous_and_varied() {
        let mut min: f64 = 1.0;
        let mut max: f64 = -1.0;
        for i in 0..2000 {
            let p = Vec3::new(i as f64 * 0.137, i as f64 * -0.071, 3.3 + i as f64 * 0.05);
            let v = fractal_noise(p, 1.0, 3, 9, 0.0);
            min = min.min(v);
            max = max.max(v);
            let nearby = fractal_noise(p + Vec3::new(1e-6, 0.0, 0.0), 1.0, 3, 9, 0.0);
            assert!((v - nearby).abs() < 1e-4);
        }
        assert!(min >= -1.0 && max <= 1.0);
        assert!(max - min > 0.8, "noise range too narrow: {min}..{max}");
    }

    #[test]
    fn octaves_below_the_pixel_footprint_are_dropped() {
        let p = Vec3::new(0.37, 1.91, -2.2);
        let all = fractal_noise(p, 1.0, 3, 4, 0.0);
        // Cells 1, 0.5, 0.25 at footprint 0.2: every layer has weight > 0.
        assert_eq!(fractal_noise(p, 1.0, 3, 4, 0.1), all);
        // At footprint 0.5 only the coarsest layer is left.
        let coarse = value_noise(p, 4) / 1.75;
        assert!((fractal_noise(p, 1.0, 3, 4, 0.5) - coarse).abs() < 1e-12);
        assert_eq!(fractal_noise(p, 1.0, 3, 4, 2.0), 0.0);
    }
}
