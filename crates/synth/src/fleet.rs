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

    /// The camera mix of a lab's fleet, each with the working distances it is used
    /// at (metres): focal lengths 400–1600 px, baselines 6–20 cm, 640×480 and
    /// 1280×960 sensors with their own gain, colour cast and noise.
    pub fn mix() -> Vec<CameraMix> {
        let sensor = |gain: f32, cast: Rgb, noise_sigma: f32, seed: u64| Sensor {
            gain,
            colour_cast: cast,
            noise_sigma,
            seed,
        };
        let preset = |name, rig, sensor| CameraPreset {
            name,
            rig,
            sensor,
            distance: 0.0,
            height: 0.0,
        };
        vec![
            CameraMix {
                preset: preset(
                    "wide_400",
                    StereoRig::centred(400.0, 0.06, 640, 480),
                    sensor(1.05, Rgb::new(0.97, 1.0, 1.04), 2.5, 0x40),
                ),
                distances_m: (0.8, 2.0),
            },
            CameraMix {
                preset: preset(
                    "robot_a_500",
                    StereoRig::centred(500.0, 0.12, 640, 480),
                    sensor(1.0, Rgb::WHITE, 2.0, 0x50),
                ),
                distances_m: (1.5, 3.5),
            },
            CameraMix {
                preset: preset(
                    "robot_b_700",
                    StereoRig::centred(700.0, 0.10, 640, 480),
                    sensor(0.9, Rgb::new(1.06, 1.0, 0.9), 3.0, 0x70),
                ),
                distances_m: (2.5, 5.0),
            },
            CameraMix {
                preset: preset(
                    "hd_1000",
                    StereoRig::centred(1000.0, 0.09, 1280, 960),
                    sensor(0.95, Rgb::new(1.0, 1.02, 0.96), 2.0, 0x100),
                ),
                distances_m: (1.2, 3.0),
            },
            CameraMix {
                preset: preset(
                    "tele_1600",
                    StereoRig::centred(1600.0, 0.20, 1280, 960),
                    sensor(1.1, Rgb::new(0.95, 1.0, 1.05), 2.5, 0x160),
                ),
                distances_m: (3.0, 6.0),
            },
        ]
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

/// A camera of the fleet's mix and the distances it works at.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraMix {
    pub preset: CameraPreset,
    pub distances_m: (f64, f64),
}

impl CameraMix {
    /// The preset placed for `landmark`: at the fraction `t` ∈ [0, 1] of its working
    /// distances, but no nearer than keeps the whole landmark in view with a
    /// margin; the camera `height_m` above the ground.
    pub fn placed(&self, landmark: &LandmarkSpec, t: f64, height_m: f64) -> CameraPreset {
        let rig = self.preset.rig;
        let (lo, hi) = landmark
            .bounds()
            .unwrap_or((super::math::Vec3::ZERO, super::math::Vec3::ZERO));
        let radius = [lo.x, hi.x, lo.z, hi.z]
            .iter()
            .fold(0.0f64, |r, v| r.max(v.abs()));
        let half_height = 0.5 * (hi.y - lo.y) + (height_m - landmark.aim_height()).abs() * 0.2;
        let fit = radius
            + 1.25
                * f64::max(
                    radius * rig.fx / (0.5 * f64::from(rig.width)),
                    half_height * rig.fy / (0.5 * f64::from(rig.height)),
                );
        let (near, far) = self.distances_m;
        CameraPreset {
            distance: (near + t.clamp(0.0, 1.0) * (far - near)).max(fit),
            height: height_m,
            ..self.preset
        }
    }
}
