//! The rectified stereo rig and where it stands relative to the landmark.

use super::error::{self, Result};
use super::math::{Mat3, RigidTransform, Vec3};

pub use vision::MAX_IMAGE_SIDE;

/// A rectified stereo pair with identical pinhole intrinsics; the right camera is the
/// left one moved by `baseline` metres along its +X axis. Pixel centres sit at integer
/// (u, v), so a camera-frame point projects to `u = fx·X/Z + cx`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StereoRig {
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    pub baseline: f64,
    pub width: u32,
    pub height: u32,
}

impl StereoRig {
    /// The vision pipeline's camera model for this rig (renders have no doffs).
    pub fn camera(&self) -> vision::Camera {
        vision::Camera {
            fx: self.fx,
            fy: self.fy,
            cx: self.cx,
            cy: self.cy,
            baseline_m: self.baseline,
            doffs: 0.0,
            width: self.width,
            height: self.height,
        }
    }

    /// Square pixels (fx = fy = `focal`) and the principal point at the image centre.
    pub fn centred(focal: f64, baseline: f64, width: u32, height: u32) -> StereoRig {
        StereoRig {
            fx: focal,
            fy: focal,
            cx: (f64::from(width) - 1.0) * 0.5,
            cy: (f64::from(height) - 1.0) * 0.5,
            baseline,
            width,
            height,
        }
    }

    /// The same optics at another resolution (e.g. 0.25 for fast tests): the field of
    /// view is kept, so the landmark occupies the same fraction of the image.
    pub fn scaled(&self, factor: f64) -> StereoRig {
        let side = |n: u32| {
            ((f64::from(n) * factor)
                .round()
                .clamp(1.0, f64::from(MAX_IMAGE_SIDE))) as u32
        };
        let (width, height) = (side(self.width), side(self.height));
        let sx = f64::from(width) / f64::from(self.width);
        let sy = f64::from(height) / f64::from(self.height);
        StereoRig {
            fx: self.fx * sx,
            fy: self.fy * sy,
            // Pixel centres are at integers, so scale about the image's corner at −0.5.
            cx: (self.cx + 0.5) * sx - 0.5,
            cy: (self.cy + 0.5) * sy - 0.5,
            baseline: self.baseline,
            width,
            height,
        }
    }

    /// Left-image disparity of a point at camera depth `z`: `fx·b / Z`.
    pub fn disparity_at_depth(&self, z: f64) -> f64 {
        self.fx * self.baseline / z
    }

    /// Back-projects left pixel (u, v) at depth `z` into the left camera frame.
    pub fn back_project(&self, u: f64, v: f64, z: f64) -> Vec3 {
        Vec3::new((u - self.cx) * z / self.fx, (v - self.cy) * z / self.fy, z)
    }

    pub fn validate(&self) -> Result<()> {
        error::positive("rig.fx", self.fx)?;
        error::positive("rig.fy", self.fy)?;
        error::finite("rig.cx", self.cx)?;
        error::finite("rig.cy", self.cy)?;
        error::positive("rig.baseline", self.baseline)?;
        let side_range = "an image side in 1..=8192";
        let max = f64::from(MAX_IMAGE_SIDE);
        error::within("rig.width", f64::from(self.width), 1.0, max, side_range)?;
        error::within("rig.height", f64::from(self.height), 1.0, max, side_range)
    }
}

/// Where the left camera stands: on the circle of radius `distance` around the
/// landmark's vertical axis at `azimuth` (position `(d sin θ, height, d cos θ)`),
/// facing the axis, pitched down by `pitch` (radians, > 0 looks down), no roll.
/// Azimuth 0 puts the camera on the +z side with its X axis along the landmark's +x.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ViewPose {
    pub azimuth: f64,
    pub distance: f64,
    pub height: f64,
    pub pitch: f64,
}

impl ViewPose {
    pub fn new(azimuth: f64, distance: f64, height: f64, pitch: f64) -> ViewPose {
        ViewPose {
            azimuth,
            distance,
            height,
            pitch,
        }
    }

    pub fn new_deg(azimuth_deg: f64, distance: f64, height: f64, pitch_deg: f64) -> ViewPose {
        ViewPose::new(
            azimuth_deg.to_radians(),
            distance,
            height,
            pitch_deg.to_radians(),
        )
    }

    /// Pitch chosen so the optical axis passes through the landmark's axis at
    /// `target_height`.
    pub fn aimed_at(azimuth: f64, distance: f64, height: f64, target_height: f64) -> ViewPose {
        ViewPose::new(
            azimuth,
            distance,
            height,
            (height - target_height).atan2(distance),
        )
    }

    pub fn aimed_at_deg(
        azimuth_deg: f64,
        distance: f64,
        height: f64,
        target_height: f64,
    ) -> ViewPose {
        ViewPose::aimed_at(azimuth_deg.to_radians(), distance, height, target_height)
    }

    /// The left camera's pose in the landmark frame: `p_landmark = R·p_camera + t`.
    /// Columns of R are the camera's X (right), Y (down) and Z (optical axis).
    pub fn camera_pose(&self) -> RigidTransform {
        let (sin_az, cos_az) = self.azimuth.sin_cos();
        let (sin_p, cos_p) = self.pitch.sin_cos();
        let right = Vec3::new(cos_az, 0.0, -sin_az);
        let toward_axis = Vec3::new(-sin_az, 0.0, -cos_az);
        let forward = toward_axis * cos_p - Vec3::Y * sin_p;
        let down = forward.cross(right);
        RigidTransform {
            rotation: Mat3::from_columns(right, down, forward),
            translation: Vec3::new(self.distance * sin_az, self.height, self.distance * cos_az),
        }
    }

    pub fn validate(&self) -> Result<()> {
        error::finite("view.azimuth", self.azimuth)?;
        error::positive("view.distance", self.distance)?;
        // The camera must be above the ground plane, or it would see its underside.
        error::positive("view.height", self.height)?;
        let half_pi = std::f64::consts::FRAC_PI_2;
        error::strictly_within(
            "view.pitch",
            self.pitch,
            -half_pi,
            half_pi,
            "a pitch strictly between -pi/2 and pi/2",
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: Vec3, b: Vec3) -> bool {
        (a - b).length() < 1e-12
    }

    #[test]
    fn azimuth_zero_faces_minus_z_with_right_along_plus_x() {
        let pose = ViewPose::new(0.0, 3.0, 1.0, 0.0).camera_pose();
        assert!(close(pose.translation, Vec3::new(0.0, 1.0, 3.0)));
        assert!(close(pose.rotation.column(0), Vec3::X));
        assert!(close(pose.rotation.column(1), -Vec3::Y));
        assert!(close(pose.rotation.column(2), -Vec3::Z));
        assert!(pose.rotation.is_rotation(1e-12));
    }

    #[test]
    fn view_axes_agree_with_spec_rotation() {
        // The spec maps view-frame points (x right, y up, z toward camera) into the
        // landmark frame with R_y(θ): so camera right = R_y(θ)·x, toward-camera = R_y(θ)·z.
        let theta = 1.1;
        let pose = ViewPose::new(theta, 2.0, 0.5, 0.0).camera_pose();
        let r = Mat3::rotation_y(theta);
        assert!(close(pose.rotation.column(0), r.mul_vec(Vec3::X)));
        assert!(close(-pose.rotation.column(2), r.mul_vec(Vec3::Z)));
    }

    #[test]
    fn aimed_view_looks_through_target() {
        let view = ViewPose::aimed_at_deg(37.0, 3.0, 1.2, 0.6);
        assert!(view.pitch > 0.0, "looking down means positive pitch");
        let pose = view.camera_pose();
        // The optical axis meets the vertical axis (x = z = 0) at the target height.
        let axis = pose.rotation.column(2);
        let t = 3.0 / axis.x.hypot(axis.z);
        let p = pose.translation + axis * t;
        assert!(p.x.abs() < 1e-9 && p.z.abs() < 1e-9);
        assert!((p.y - 0.6).abs() < 1e-9);
    }

    #[test]
    fn scaling_keeps_the_field_of_view() {
        let rig = StereoRig::centred(500.0, 0.12, 640, 480);
        let small = rig.scaled(0.25);
        assert_eq!((small.width, small.height), (160, 120));
        assert!((small.cx - 79.5).abs() < 1e-12 && (small.fx - 125.0).abs() < 1e-12);
    }

    #[test]
    fn validation_names_the_bad_field() {
        let mut rig = StereoRig::centred(500.0, 0.12, 640, 480);
        rig.fy = 0.0;
        let err = rig.validate().unwrap_err();
        assert!(err.to_string().contains("rig.fy"), "{err}");
        let view = ViewPose::new(0.0, 3.0, 1.0, 2.0);
        assert!(view
            .validate()
            .unwrap_err()
            .to_string()
            .contains("view.pitch"));
    }
}
