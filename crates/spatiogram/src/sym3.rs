//! Closed-form arithmetic on symmetric 3×3 matrices stored as their upper triangle
//! `[xx, xy, xz, yy, yz, zz]` (the wire order of SPEC §8).
//!
//! The similarity kernel runs millions of times per query; these helpers avoid
//! nalgebra's general-purpose decompositions there. nalgebra stays at the API.

use crate::kernel::Real;

pub type Sym3 = [f64; 6];
pub type Vec3 = [f64; 3];

pub const XX: usize = 0;
pub const XY: usize = 1;
pub const XZ: usize = 2;
pub const YY: usize = 3;
pub const YZ: usize = 4;
pub const ZZ: usize = 5;

#[inline]
pub fn add(a: &Sym3, b: &Sym3) -> Sym3 {
    std::array::from_fn(|i| a[i] + b[i])
}

#[inline]
pub fn scale(a: &Sym3, k: f64) -> Sym3 {
    std::array::from_fn(|i| a[i] * k)
}

#[inline]
pub fn outer(d: &Vec3) -> Sym3 {
    [
        d[0] * d[0],
        d[0] * d[1],
        d[0] * d[2],
        d[1] * d[1],
        d[1] * d[2],
        d[2] * d[2],
    ]
}

/// Cofactors (the adjugate, symmetric) and the determinant.
///
/// Fused multiply-adds are exactly rounded everywhere (hardware or libm), so the
/// vectorised kernel and scalar callers agree to the bit.
#[inline(always)]
pub fn adjugate_det<T: Real>(s: &[T; 6]) -> ([T; 6], T) {
    let [xx, xy, xz, yy, yz, zz] = *s;
    let c_xx = yy.mul_add(zz, -(yz * yz));
    let c_xy = xz.mul_add(yz, -(xy * zz));
    let c_xz = xy.mul_add(yz, -(xz * yy));
    let c_yy = xx.mul_add(zz, -(xz * xz));
    let c_yz = xy.mul_add(xz, -(xx * yz));
    let c_zz = xx.mul_add(yy, -(xy * xy));
    let det = xx.mul_add(c_xx, xy.mul_add(c_xy, xz * c_xz));
    ([c_xx, c_xy, c_xz, c_yy, c_yz, c_zz], det)
}

#[inline]
pub fn det(s: &Sym3) -> f64 {
    adjugate_det(s).1
}

/// `dᵀ A d` for symmetric `A`.
#[inline(always)]
pub fn quadratic_form<T: Real>(a: &[T; 6], d: &[T; 3]) -> T {
    let two = T::of(2.0);
    let x = a[XX].mul_add(d[0], two * a[XY].mul_add(d[1], a[XZ] * d[2]));
    let y = a[YY].mul_add(d[1], two * a[YZ] * d[2]);
    let z = a[ZZ] * d[2];
    x.mul_add(d[0], y.mul_add(d[1], z * d[2]))
}

/// `R_y(θ) Σ R_y(θ)ᵀ` with `(cos θ, sin θ) = (c, s)`, expanded by hand (SPEC §2).
#[inline(always)]
pub fn rotate_yaw(a: &Sym3, c: f64, s: f64) -> Sym3 {
    let [xx, xy, xz, yy, yz, zz] = *a;
    [
        c * c * xx + 2.0 * c * s * xz + s * s * zz,
        c * xy + s * yz,
        c * s * (zz - xx) + (c * c - s * s) * xz,
        yy,
        c * yz - s * xy,
        s * s * xx - 2.0 * c * s * xz + c * c * zz,
    ]
}

/// `R_y(θ) μ`.
#[inline(always)]
pub fn rotate_yaw_vec(v: &Vec3, c: f64, s: f64) -> Vec3 {
    [c * v[0] + s * v[2], v[1], c * v[2] - s * v[0]]
}

/// `a − s·I` is positive definite for s a little above `floor` (twice it, plus a
/// round-off margin of the trace), so the smallest eigenvalue of `a` is surely
/// above `floor` (a NaN anywhere answers no). A 3×3 Cholesky without
/// trigonometry: the cheap accept of validation, which falls back to
/// [`eigenvalues`] when this says no.
pub fn clearly_above(a: &Sym3, floor: f64) -> bool {
    let [xx, xy, xz, yy, yz, zz] = *a;
    let s = 2.0 * floor + 1e-9 * (xx.abs() + yy.abs() + zz.abs());
    let d0 = xx - s;
    if d0 <= 0.0 {
        return false;
    }
    let r0 = d0.sqrt();
    let (l1, l2) = (xy / r0, xz / r0);
    let d1 = yy - s - l1 * l1;
    if d1 <= 0.0 {
        return false;
    }
    let l21 = (yz - l1 * l2) / d1.sqrt();
    zz - s - l2 * l2 - l21 * l21 > 0.0
}

/// Eigenvalues, largest first (trigonometric method for symmetric 3×3).
pub fn eigenvalues(a: &Sym3) -> [f64; 3] {
    let [xx, xy, xz, yy, yz, zz] = *a;
    let off = xy * xy + xz * xz + yz * yz;
    let q = (xx + yy + zz) / 3.0;
    let p2 = (xx - q).powi(2) + (yy - q).powi(2) + (zz - q).powi(2) + 2.0 * off;
    if p2 <= f64::MIN_POSITIVE {
        return [q, q, q];
    }
    let p = (p2 / 6.0).sqrt();
    let b: Sym3 = [
        (xx - q) / p,
        xy / p,
        xz / p,
        (yy - q) / p,
        yz / p,
        (zz - q) / p,
    ];
    let r = (det(&b) / 2.0).clamp(-1.0, 1.0);
    let phi = r.acos() / 3.0;
    let largest = q + 2.0 * p * phi.cos();
    let smallest = q + 2.0 * p * (phi + 2.0 * std::f64::consts::FRAC_PI_3).cos();
    [largest, 3.0 * q - largest - smallest, smallest]
}

pub fn to_matrix(a: &Sym3) -> nalgebra::Matrix3<f64> {
    nalgebra::Matrix3::new(
        a[XX], a[XY], a[XZ], a[XY], a[YY], a[YZ], a[XZ], a[YZ], a[ZZ],
    )
}

pub fn from_matrix(m: &nalgebra::Matrix3<f64>) -> Sym3 {
    [
        m[(0, 0)],
        m[(0, 1)],
        m[(0, 2)],
        m[(1, 1)],
        m[(1, 2)],
        m[(2, 2)],
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix3, Rotation3, Vector3};

    const A: Sym3 = [2.0, 0.3, -0.4, 1.5, 0.2, 0.9];

    #[test]
    fn adjugate_and_det_agree_with_nalgebra() {
        let m = to_matrix(&A);
        let (adj, d) = adjugate_det(&A);
        assert!((d - m.determinant()).abs() < 1e-12);
        let inv = m.try_inverse().unwrap();
        let adj_m = to_matrix(&adj);
        assert!((adj_m / d - inv).norm() < 1e-12);
    }

    #[test]
    fn yaw_rotation_matches_the_matrix_product() {
        let theta: f64 = 0.7;
        let r = Rotation3::from_axis_angle(&Vector3::y_axis(), theta);
        let m = to_matrix(&A);
        let expect: Matrix3<f64> = r.matrix() * m * r.matrix().transpose();
        let got = to_matrix(&rotate_yaw(&A, theta.cos(), theta.sin()));
        assert!((got - expect).norm() < 1e-12);
        let v = [0.3, -1.0, 2.0];
        let rv = r * Vector3::from(v);
        let got = rotate_yaw_vec(&v, theta.cos(), theta.sin());
        assert!((Vector3::from(got) - rv).norm() < 1e-12);
        // SPEC §2: the view z axis seen from azimuth θ points to (sin θ, 0, cos θ).
        let z = rotate_yaw_vec(&[0.0, 0.0, 1.0], theta.cos(), theta.sin());
        assert!((z[0] - theta.sin()).abs() < 1e-12 && (z[2] - theta.cos()).abs() < 1e-12);
    }

    #[test]
    fn eigenvalues_match_nalgebra() {
        for a in [
            A,
            [1.0, 0.0, 0.0, 1.0, 0.0, 1.0],
            [1e-4, 0.0, 0.0, 4.0, 0.0, 9.0],
        ] {
            let mut expect: Vec<f64> = to_matrix(&a)
                .symmetric_eigenvalues()
                .iter()
                .copied()
                .collect();
            expect.sort_by(|x, y| y.total_cmp(x));
            let got = eigenvalues(&a);
            for (g, e) in got.iter().zip(&expect) {
                assert!(
                    (g - e).abs() < 1e-9 * e.abs().max(1.0),
                    "{got:?} vs {expect:?}"
                );
            }
        }
    }

    #[test]
    fn clearly_above_never_accepts_what_the_eigenvalue_test_refuses() {
        let mut rng = crate::rng::SplitMix64::new(7);
        let floor = 1e-12;
        let (mut accepted, mut tried) = (0, 0);
        for _ in 0..20_000 {
            // random symmetric matrices at scales from 1e-8 to 1, many indefinite
            // or nearly singular
            let scale = 10f64.powf(rng.range(-8.0, 0.0));
            let m: Vec<f64> = (0..9).map(|_| rng.range(-1.0, 1.0) * scale).collect();
            let b = Matrix3::from_row_slice(&m);
            let mut a = from_matrix(&(b * b.transpose()));
            let shift = rng.range(-0.1, 0.1) * scale * scale;
            for d in [XX, YY, ZZ] {
                a[d] += shift;
            }
            tried += 1;
            if clearly_above(&a, floor) {
                accepted += 1;
                assert!(eigenvalues(&a)[2] >= floor, "{a:?}");
                assert!(nalgebra::Cholesky::new(to_matrix(&a)).is_some(), "{a:?}");
            }
        }
        // most of them are positive definite and must take the cheap path
        assert!(accepted > tried / 3, "{accepted} of {tried}");
        assert!(clearly_above(&A, floor));
        assert!(!clearly_above(&[1.0, 0.0, 0.0, 1.0, 0.0, 0.0], floor));
        assert!(!clearly_above(&[1.0, 2.0, 0.0, 1.0, 0.0, 1.0], floor));
    }
}
