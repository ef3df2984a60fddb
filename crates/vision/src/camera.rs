//! The rectified stereo camera model (SPEC §2).

use super::{Result, VisionError};

/// Largest image side accepted anywhere (also the renderer's cap).
pub const MAX_IMAGE_SIDE: u32 = 8192;

/// Intrinsics of the left camera of a rectified pair. Disparity `d` at pixel (u, v)
/// gives depth `Z = fx·b / (d + doffs)`, then `X = (u−cx)·Z/fx`, `Y = (v−cy)·Z/fy`
/// (X right, Y down, Z forward).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    /// Baseline in metres; only needed when depth comes from disparity.
    pub baseline_m: f64,
    /// Difference of the two principal points in pixels (Middlebury convention).
    pub doffs: f64,
    pub width: u32,
    pub height: u32,
}

impl Camera {
    /// Check every field; `needs_baseline` when depth will come from disparity.
    pub fn validate(&self, needs_baseline: bool) -> Result<()> {
        let positive = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(VisionError::invalid(
                    format!("camera.{name}"),
                    format!("must be a finite number > 0, got {v}"),
                ))
            }
        };
        for (name, v) in [("width", self.width), ("height", self.height)] {
            if v == 0 || v > MAX_IMAGE_SIDE {
                return Err(VisionError::invalid(
                    format!("camera.{name}"),
                    format!("must be in 1..={MAX_IMAGE_SIDE}, got {v}"),
                ));
            }
        }
        positive("fx", self.fx)?;
        positive("fy", self.fy)?;
        for (name, v, side) in [("cx", self.cx, self.width), ("cy", self.cy, self.height)] {
            let side = f64::from(side);
            if !v.is_finite() || v < -side || v > 2.0 * side {
                return Err(VisionError::invalid(
                    format!("camera.{name}"),
                    format!("must be finite and near the image (within one image size), got {v}"),
                ));
            }
        }
        if needs_baseline {
            positive("baseline_m", self.baseline_m)?;
        } else if !self.baseline_m.is_finite() || self.baseline_m < 0.0 {
            return Err(VisionError::invalid(
                "camera.baseline_m",
                "must be a finite number ≥ 0",
            ));
        }
        if !self.doffs.is_finite() {
            return Err(VisionError::invalid("camera.doffs", "must be finite"));
        }
        Ok(())
    }

    /// Depth of a disparity, or `None` where it is undefined (0, negative after the
    /// offset, or not finite: matchers mark invalid pixels with 0, NaN or ±inf).
    #[inline]
    pub fn depth_of_disparity(&self, d: f32) -> Option<f64> {
        if !d.is_finite() || d == 0.0 {
            return None;
        }
        let denom = f64::from(d) + self.doffs;
        (denom > 0.0).then(|| self.fx * self.baseline_m / denom)
    }

    /// Camera-frame point of pixel (u, v) at depth `z`.
    #[inline]
    pub fn back_project(&self, u: f64, v: f64, z: f64) -> [f64; 3] {
        [(u - self.cx) * z / self.fx, (v - self.cy) * z / self.fy, z]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn camera() -> Camera {
        Camera {
            fx: 994.978,
            fy: 994.978,
            cx: 311.193,
            cy: 254.877,
            baseline_m: 0.193001,
            doffs: 31.086,
            width: 741,
            height: 500,
        }
    }

    #[test]
    fn disparity_to_depth_follows_the_middlebury_convention() {
        let c = camera();
        let z = c.depth_of_disparity(30.0).unwrap();
        assert!((z - 994.978 * 0.193001 / 61.086).abs() < 1e-12);
        for bad in [0.0, f32::NAN, f32::INFINITY, f32::NEG_INFINITY, -40.0] {
            assert_eq!(c.depth_of_disparity(bad), None, "{bad}");
        }
        let p = c.back_project(311.193 + 100.0, 254.877 - 50.0, 2.0);
        assert!((p[0] - 200.0 / 994.978).abs() < 1e-12 && (p[1] + 100.0 / 994.978).abs() < 1e-12);
    }

    #[test]
    fn validation_names_the_field() {
        assert!(camera().validate(true).is_ok());
        let bad = Camera {
            fx: 0.0,
            ..camera()
        };
        assert_eq!(bad.validate(true).unwrap_err().field(), Some("camera.fx"));
        let bad = Camera {
            baseline_m: 0.0,
            ..camera()
        };
        assert_eq!(
            bad.validate(true).unwrap_err().field(),
            Some("camera.baseline_m")
        );
        assert!(bad.validate(false).is_ok());
        let bad = Camera {
            width: 0,
            ..camera()
        };
        assert_eq!(
            bad.validate(false).unwrap_err().field(),
            Some("camera.width")
        );
        let bad = Camera {
            cy: f64::NAN,
            ..camera()
        };
        assert_eq!(bad.validate(false).unwrap_err().field(), Some("camera.cy"));
    }
}
