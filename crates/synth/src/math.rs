//! Minimal 3-D vector, rotation and rigid-transform types (f64) so the renderer
//! depends on std and rayon only.

use std::ops::{Add, AddAssign, Mul, Neg, Sub};

/// `x.floor() as i64` without the libm call that `f64::floor` becomes on baseline
/// x86-64 (no SSE4.1); texture lookups do this millions of times per frame.
/// Valid for |x| < 2⁶³.
pub(crate) fn floor_i64(x: f64) -> i64 {
    let truncated = x as i64;
    if (truncated as f64) > x {
        truncated - 1
    } else {
        truncated
    }
}

/// A 3-D vector or point, in metres when it is a position.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Vec3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

impl Vec3 {
    pub const ZERO: Vec3 = Vec3::new(0.0, 0.0, 0.0);
    pub const X: Vec3 = Vec3::new(1.0, 0.0, 0.0);
    pub const Y: Vec3 = Vec3::new(0.0, 1.0, 0.0);
    pub const Z: Vec3 = Vec3::new(0.0, 0.0, 1.0);

    pub const fn new(x: f64, y: f64, z: f64) -> Vec3 {
        Vec3 { x, y, z }
    }

    pub fn dot(self, o: Vec3) -> f64 {
        self.x * o.x + self.y * o.y + self.z * o.z
    }

    pub fn cross(self, o: Vec3) -> Vec3 {
        Vec3::new(
            self.y * o.z - self.z * o.y,
            self.z * o.x - self.x * o.z,
            self.x * o.y - self.y * o.x,
        )
    }

    pub fn length(self) -> f64 {
        self.dot(self).sqrt()
    }

    /// Unit vector in the same direction; the zero vector stays zero.
    pub fn normalized(self) -> Vec3 {
        let len = self.length();
        if len > 0.0 {
            self * (1.0 / len)
        } else {
            self
        }
    }

    pub fn abs(self) -> Vec3 {
        Vec3::new(self.x.abs(), self.y.abs(), self.z.abs())
    }

    pub fn min(self, o: Vec3) -> Vec3 {
        Vec3::new(self.x.min(o.x), self.y.min(o.y), self.z.min(o.z))
    }

    pub fn max(self, o: Vec3) -> Vec3 {
        Vec3::new(self.x.max(o.x), self.y.max(o.y), self.z.max(o.z))
    }

    pub fn is_finite(self) -> bool {
        self.x.is_finite() && self.y.is_finite() && self.z.is_finite()
    }

    pub fn to_array(self) -> [f64; 3] {
        [self.x, self.y, self.z]
    }
}

impl Add for Vec3 {
    type Output = Vec3;
    fn add(self, o: Vec3) -> Vec3 {
        Vec3::new(self.x + o.x, self.y + o.y, self.z + o.z)
    }
}

impl AddAssign for Vec3 {
    fn add_assign(&mut self, o: Vec3) {
        *self = *self + o;
    }
}

impl Sub for Vec3 {
    type Output = Vec3;
    fn sub(self, o: Vec3) -> Vec3 {
        Vec3::new(self.x - o.x, self.y - o.y, self.z - o.z)
    }
}

impl Neg for Vec3 {
    type Output = Vec3;
    fn neg(self) -> Vec3 {
        Vec3::new(-self.x, -self.y, -self.z)
    }
}

impl Mul<f64> for Vec3 {
    type Output = Vec3;
    fn mul(self, s: f64) -> Vec3 {
        Vec3::new(self.x * s, self.y * s, self.z * s)
    }
}

/// A 3×3 matrix, row-major (`rows[r][c]`); used for rotations.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mat3 {
    pub rows: [[f64; 3]; 3],
}

impl Mat3 {
    pub const IDENTITY: Mat3 = Mat3 {
        rows: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
    };

    /// The matrix whose columns are `c0`, `c1`, `c2`.
    pub fn from_columns(c0: Vec3, c1: Vec3, c2: Vec3) -> Mat3 {
        Mat3 {
            rows: [[c0.x, c1.x, c2.x], [c0.y, c1.y, c2.y], [c0.z, c1.z, c2.z]],
        }
    }

    pub fn column(&self, c: usize) -> Vec3 {
        Vec3::new(self.rows[0][c], self.rows[1][c], self.rows[2][c])
    }

    /// Right-handed rotation about x by `angle` radians.
    pub fn rotation_x(angle: f64) -> Mat3 {
        let (s, c) = angle.sin_cos();
        Mat3 {
            rows: [[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]],
        }
    }

    /// Right-handed rotation about y (the vertical in the landmark frame): `R_y(θ)`
    /// of the spec, which maps +z to (sin θ, 0, cos θ).
    pub fn rotation_y(angle: f64) -> Mat3 {
        let (s, c) = angle.sin_cos();
        Mat3 {
            rows: [[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]],
        }
    }

    /// Right-handed rotation about z by `angle` radians.
    pub fn rotation_z(angle: f64) -> Mat3 {
        let (s, c) = angle.sin_cos();
        Mat3 {
            rows: [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]],
        }
    }

    /// `R_y(yaw)·R_x(pitch)·R_z(roll)`: roll first, then pitch, then yaw about the vertical.
    pub fn from_yaw_pitch_roll(yaw: f64, pitch: f64, roll: f64) -> Mat3 {
        Mat3::rotation_y(yaw)
            .mul(&Mat3::rotation_x(pitch))
            .mul(&Mat3::rotation_z(roll))
    }

    pub fn transpose(&self) -> Mat3 {
        let r = &self.rows;
        Mat3 {
            rows: [
                [r[0][0], r[1][0], r[2][0]],
                [r[0][1], r[1][1], r[2][1]],
                [r[0][2], r[1][2], r[2][2]],
            ],
        }
    }

    pub fn mul(&self, o: &Mat3) -> Mat3 {
        let mut rows = [[0.0; 3]; 3];
        for (r, row) in rows.iter_mut().enumerate() {
            for (c, cell) in row.iter_mut().enumerate() {
                *cell = (0..3).map(|k| self.rows[r][k] * o.rows[k][c]).sum();
            }
        }
        Mat3 { rows }
    }

    pub fn mul_vec(&self, v: Vec3) -> Vec3 {
        let r = &self.rows;
        Vec3::new(
            r[0][0] * v.x + r[0][1] * v.y + r[0][2] * v.z,
            r[1][0] * v.x + r[1][1] * v.y + r[1][2] * v.z,
            r[2][0] * v.x + r[2][1] * v.y + r[2][2] * v.z,
        )
    }

    /// Element-wise absolute value; `abs(R)·h` bounds a rotated box of half-extents `h`.
    pub fn abs(&self) -> Mat3 {
        Mat3 {
            rows: self.rows.map(|row| row.map(f64::abs)),
        }
    }

    /// True when the matrix is a proper rotation (orthonormal, determinant +1) to `tol`.
    pub fn is_rotation(&self, tol: f64) -> bool {
        let rtr = self.transpose().mul(self);
        let orthonormal = (0..3).all(|r| {
            (0..3).all(|c| {
                let expected = if r == c { 1.0 } else { 0.0 };
                (rtr.rows[r][c] - expected).abs() <= tol
            })
        });
        let det = self.column(0).cross(self.column(1)).dot(self.column(2));
        orthonormal && (det - 1.0).abs() <= tol
    }
}

/// A rigid transform `p_parent = rotation · p_child + translation`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidTransform {
    pub rotation: Mat3,
    pub translation: Vec3,
}

impl RigidTransform {
    pub const IDENTITY: RigidTransform = RigidTransform {
        rotation: Mat3::IDENTITY,
        translation: Vec3::ZERO,
    };

    pub fn transform_point(&self, p: Vec3) -> Vec3 {
        self.rotation.mul_vec(p) + self.translation
    }

    pub fn transform_vector(&self, v: Vec3) -> Vec3 {
        self.rotation.mul_vec(v)
    }

    pub fn inverse(&self) -> RigidTransform {
        let rt = self.rotation.transpose();
        RigidTransform {
            rotation: rt,
            translation: -rt.mul_vec(self.translation),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: Vec3, b: Vec3) -> bool {
        (a - b).length() < 1e-12
    }

    #[test]
    fn floor_i64_matches_floor() {
        for x in [
            -2.5,
            -2.0,
            -1e-12,
            0.0,
            1e-12,
            0.999,
            3.0,
            7.25,
            -1e15 - 0.5,
        ] {
            assert_eq!(floor_i64(x), x.floor() as i64, "x = {x}");
        }
    }

    #[test]
    fn rotation_y_matches_spec_matrix() {
        let theta = 0.3_f64;
        let r = Mat3::rotation_y(theta);
        assert!(close(
            r.mul_vec(Vec3::Z),
            Vec3::new(theta.sin(), 0.0, theta.cos())
        ));
        assert!(close(
            r.mul_vec(Vec3::X),
            Vec3::new(theta.cos(), 0.0, -theta.sin())
        ));
    }

    #[test]
    fn rigid_inverse_round_trips() {
        let t = RigidTransform {
            rotation: Mat3::from_yaw_pitch_roll(0.4, -0.2, 0.1),
            translation: Vec3::new(1.0, 2.0, -3.0),
        };
        assert!(t.rotation.is_rotation(1e-12));
        let p = Vec3::new(0.5, -0.25, 4.0);
        assert!(close(t.inverse().transform_point(t.transform_point(p)), p));
    }

    #[test]
    fn scaled_matrix_is_not_a_rotation() {
        let mut m = Mat3::IDENTITY;
        m.rows[0][0] = 2.0;
        assert!(!m.is_rotation(1e-6));
        let mut mirror = Mat3::IDENTITY;
        mirror.rows[0][0] = -1.0;
        assert!(!mirror.is_rotation(1e-6));
    }
}
