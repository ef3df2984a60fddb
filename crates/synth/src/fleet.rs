//! Camera presets for a two-robot fleet: different optics, baselines, working
//! distances and sensor responses, so a landmark seen by both looks different.

use super::camera::{StereoRig, ViewPose};
use super::catalog::landmark;
use super::error::SynthError;
use super::material::Rgb;
use super::render::{render_stereo, RenderOptions, Sensor, StereoFrame};
use super::scene::{LandmarkSpec, Scene, Site};

/// A robot's stereo head and how it usually stands relative to a landmark.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraPreset {
    pub name: &'static str,
    pub rig: StereoRig,
    pub sensor: Sensor,
    /// Horizontal distance from the landmark axis, metres.
    pub distance: f64,
    /// Camera height above the ground, metres.
    pub height: f64,
}

impl CameraPreset {
    /// Robot A: 500 px focal length, 640×480, 12 cm baseline, 3 m away, low camera.
    pub fn robot_a() -> CameraPreset {
        CameraPreset {
            name: "robot_a",
            rig: StereoRig::centred(500.0, 0.12, 640, 480),
            sensor: Sensor {
                gain: 1.0,
                colour_cast: Rgb::WHITE,
                noise_sigma: 2.0,
                seed: 0xA,
            },
            distance: 3.0,
            height: 0.8,
        }
    }

    /// Robot B: 700 px focal length, 640×480, 10 cm baseline, 4 m away, taller mast,
    /// a slightly darker and warmer sensor.
    pub fn robot_b() -> CameraPreset {
        CameraPreset {
            name: "robot_b",
            rig: StereoRig::centred(700.0, 0.10, 640, 480),
            sensor: Sensor {
                gain: 0.9,
                colour_cast: Rgb::new(1.06, 1.0, 0.9),
                noise_sigma: 3.0,
                seed: 0xB,
            },
            distance: 4.0,
            height: 1.2,
        }
    }

    /// Standing at `azimuth` (radians), aimed at `target_height` on the landmark axis.
    pub fn view(&self, azimuth: f64, target_height: f64) -> ViewPose {
        ViewPose::aimed_at(azimuth, self.distance, self.height, target_height)
    }

    /// Standing at `azimuth` (radians), aimed at the middle of `landmark`.
    pub fn view_of(&self, azimuth: f64, landmark: &LandmarkSpec) -> ViewPose {
        self.view(azimuth, landmark.aim_height())
    }
}

/// Robot A at half resolution (fast in debug builds) looking at catalogue landmark
/// `name` at the meadow from `azimuth_deg`, with `sensor` (noiseless by default):
/// the frame most tests need.
pub fn meadow_frame(
    name: &str,
    azimuth_deg: f64,
    sensor: Sensor,
) -> Result<(StereoFrame, CameraPreset), SynthError> {
    let mut preset = CameraPreset::robot_a();
    preset.rig = preset.rig.scaled(0.5);
    let spec = landmark(name).ok_or_else(|| SynthError::UnknownLandmark {
        name: name.to_string(),
    })?;
    let scene = Scene::new(&Site::meadow(), &spec);
    let view = preset.view_of(azimuth_deg.to_radians(), &spec);
    let options = RenderOptions {
        sensor,
        ..RenderOptions::default()
    };
    Ok((render_stereo(&scene, &preset.rig, &view, &options)?, preset))
}
