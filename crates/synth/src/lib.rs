//! Synthetic scene renderer: rectified stereo pairs of landmarks with exact ground
//! truth (depth, disparity, landmark mask and window, camera pose), for tests,
//! benchmarks and the demo.
//!
//! # Layout
//! - `scene`: primitives (box, cylinder, sphere) with poses and materials, ground,
//!   background, light; `Site` bundles everything but the landmark.
//! - `material`: colours and procedural solid textures (checker, stripes, noise, grain).
//! - `camera`: `StereoRig` intrinsics and `ViewPose` placement around the landmark.
//! - `render`: the ray caster (`render_stereo`), sensor model and output types.
//! - `catalog`, `sites`, `fleet`: named landmarks, site presets, robot camera presets.
//! - [`recognition`]: the recognition benchmark (enrol, fuse, query, report) on
//!   rendered multi-view data, with a colour-histogram baseline.
//! - [`cloud`]: coloured primitive objects sampled directly as view-frame point
//!   clouds (no camera model), for exercising the spatiogram core quickly.
//! - [`population`]: many stored entries (fused, perturbed copies) for benchmarks.
//! - [`random`]: random valid spatiograms from a seed, for property tests.
//!
//! The module is pure (no I/O) and deterministic: the same inputs give the same
//! bytes, whatever the rayon thread count. Bad inputs give a [`SynthError`] naming
//! the field, never a panic.

mod camera;
mod catalog;
pub mod cloud;
pub mod encode;
mod error;
mod fleet;
mod geometry;
mod material;
mod math;
pub mod population;
pub mod random;
pub mod recognition;
mod render;
mod rng;
mod scene;
mod sites;

pub use camera::{StereoRig, ViewPose, MAX_IMAGE_SIDE};
pub use catalog::{catalog, landmark, palette};
pub use error::SynthError;
pub use fleet::{meadow_frame, CameraMix, CameraPreset};
pub use material::{Axis, Material, Rgb, Texture, DEFAULT_GRAIN, GRAIN_CELL_M};
pub use math::{Mat3, RigidTransform, Vec3};
pub use render::{render_stereo, RenderOptions, RgbImage, Sensor, StereoFrame, Window};
pub use rng::SplitMix64;
pub use scene::{
    bounds_of, Background, Ground, LandmarkSpec, Light, Pose, Primitive, Scene, SceneObject, Shape,
    Site,
};
pub use sites::{scattered_clutter, DEFAULT_CLUTTER_RADII};

#[cfg(test)]
mod tests;
