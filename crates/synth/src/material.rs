//! Colours, procedural solid textures and materials.
//!
//! Textures are evaluated in the primitive's own frame, so an object looks the same
//! wherever and however it is placed (the same landmark at two sites keeps its
//! appearance). Every material also carries fine "grain" noise because stereo
//! matching cannot lock onto a uniform surface.

use super::error::{self, Result};
use super::math::{floor_i64, Vec3};
use super::rng::fractal_noise;

/// Linear RGB reflectance or radiance, nominally in 0..1 per channel.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Rgb {
    pub r: f32,
    pub g: f32,
    pub b: f32,
}

impl Rgb {
    pub const BLACK: Rgb = Rgb::new(0.0, 0.0, 0.0);
    pub const WHITE: Rgb = Rgb::new(1.0, 1.0, 1.0);

    pub const fn new(r: f32, g: f32, b: f32) -> Rgb {
        Rgb { r, g, b }
    }

    pub const fn grey(v: f32) -> Rgb {
        Rgb::new(v, v, v)
    }

    pub fn scale(self, s: f32) -> Rgb {
        Rgb::new(self.r * s, self.g * s, self.b * s)
    }

    /// Channel-wise product (reflectance × irradiance, colour cast, ...).
    pub fn modulate(self, o: Rgb) -> Rgb {
        Rgb::new(self.r * o.r, self.g * o.g, self.b * o.b)
    }

    pub fn to_array(self) -> [f32; 3] {
        [self.r, self.g, self.b]
    }

    pub(crate) fn validate(&self, field: &str, max: f64) -> Result<()> {
        for (channel, value) in ["r", "g", "b"].iter().zip(self.to_array()) {
            error::within(
                &format!("{field}.{channel}"),
                f64::from(value),
                0.0,
                max,
                "a channel value in range",
            )?;
        }
        Ok(())
    }
}

impl std::ops::Add for Rgb {
    type Output = Rgb;
    fn add(self, o: Rgb) -> Rgb {
        Rgb::new(self.r + o.r, self.g + o.g, self.b + o.b)
    }
}

/// An axis of a primitive's own frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Axis {
    X,
    Y,
    Z,
}

/// A brightness pattern multiplied onto the base colour: `1 + contrast · p(x)` with
/// `p` in [−1, 1]. Sizes are in metres; `contrast` is in 0..1.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Texture {
    Plain,
    /// 3-D checkerboard of cubes with edge `cell`.
    Checker {
        cell: f64,
        contrast: f32,
    },
    /// Alternating bands across `axis`, one light and one dark band per `period`.
    Stripes {
        period: f64,
        axis: Axis,
        contrast: f32,
    },
    /// Fractal value noise whose coarsest features are about `cell` across.
    Noise {
        cell: f64,
        contrast: f32,
    },
}

/// Feature size of the grain every material carries: about 4 px at the fleet's
/// working distances (3–4 m at 500–700 px focal length), so it survives sampling.
pub const GRAIN_CELL_M: f64 = 0.025;
/// Default grain amplitude. The brightness factor stays within 1 ± grain, with a
/// standard deviation of about 0.37 × grain (value noise rarely reaches its peaks),
/// so the default varies brightness by ~9 % (1σ).
pub const DEFAULT_GRAIN: f32 = 0.25;

// Pattern lattices are shifted a quarter cell so that box faces, which usually lie on
// multiples of half a cell, never sit on a checker/stripe boundary (that would flicker).
const LATTICE_PHASE: f64 = 0.25;
const GRAIN_SALT: u64 = 0x6772_6169_6e00_0000;
// Octaves per noise texture and for grain: texture noise is the largest single cost
// of a frame, so each is kept to two.
const NOISE_OCTAVES: u32 = 2;
const GRAIN_OCTAVES: u32 = 2;

/// Surface appearance: Lambertian reflectance `colour`, modulated by `texture` and
/// by grain noise of relative amplitude `grain`; `seed` picks the noise pattern.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Material {
    pub colour: Rgb,
    pub texture: Texture,
    pub grain: f32,
    pub seed: u64,
}

impl Material {
    /// `colour` with no pattern but the default grain.
    pub fn new(colour: Rgb) -> Material {
        Material {
            colour,
            texture: Texture::Plain,
            grain: DEFAULT_GRAIN,
            seed: 0,
        }
    }

    pub fn with_texture(self, texture: Texture) -> Material {
        Material { texture, ..self }
    }

    pub fn with_grain(self, grain: f32) -> Material {
        Material { grain, ..self }
    }

    pub fn with_seed(self, seed: u64) -> Material {
        Material { seed, ..self }
    }

    /// Reflectance at `p`, a point in the surface's own frame, seen by a pixel that
    /// covers `footprint` metres of the surface (0: unlimited detail). Noise detail
    /// finer than the footprint is left out, as the pixel would average it away.
    pub fn albedo_at(&self, p: Vec3, footprint: f64) -> Rgb {
        let pattern = match self.texture {
            Texture::Plain => 1.0,
            Texture::Checker { cell, contrast } => {
                let parity = [p.x, p.y, p.z]
                    .iter()
                    .map(|c| floor_i64(c / cell + LATTICE_PHASE))
                    .sum::<i64>()
                    .rem_euclid(2);
                1.0 + contrast * if parity == 0 { 1.0 } else { -1.0 }
            }
            Texture::Stripes {
                period,
                axis,
                contrast,
            } => {
                let along = match axis {
                    Axis::X => p.x,
                    Axis::Y => p.y,
                    Axis::Z => p.z,
                };
                let band = floor_i64(2.0 * along / period + LATTICE_PHASE);
                1.0 + contrast * if band.rem_euclid(2) == 0 { 1.0 } else { -1.0 }
            }
            Texture::Noise { cell, contrast } => {
                1.0 + contrast * fractal_noise(p, cell, NOISE_OCTAVES, self.seed, footprint) as f32
            }
        };
        let grain = if self.grain > 0.0 {
            1.0 + self.grain
                * fractal_noise(
                    p,
                    GRAIN_CELL_M,
                    GRAIN_OCTAVES,
                    self.seed ^ GRAIN_SALT,
                    footprint,
                ) as f32
        } else {
            1.0
        };
        self.colour.scale((pattern * grain).max(0.0))
    }

    pub(crate) fn validate(&self, field: &str) -> Result<()> {
        self.colour.validate(&format!("{field}.colour"), 1.0)?;
        error::within(
            &format!("{field}.grain"),
            f64::from(self.grain),
            0.0,
            1.0,
            "a grain amplitude in 0..=1",
        )?;
        let (size_name, size, contrast) = match self.texture {
            Texture::Plain => return Ok(()),
            Texture::Checker { cell, contrast } => ("cell", cell, contrast),
            Texture::Stripes {
                period, contrast, ..
            } => ("period", period, contrast),
            Texture::Noise { cell, contrast } => ("cell", cell, contrast),
        };
        error::positive(&format!("{field}.texture.{size_name}"), size)?;
        error::within(
            &format!("{field}.texture.contrast"),
            f64::from(contrast),
            0.0,
            1.0,
            "a contrast in 0..=1",
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_grain_varies_brightness_by_five_to_fifteen_percent() {
        let m = Material::new(Rgb::grey(0.5));
        let samples: Vec<f64> = (0..4000)
            .map(|i| {
                let p = Vec3::new(i as f64 * 0.0137, (i % 7) as f64 * 0.05, -0.2);
                f64::from(m.albedo_at(p, 0.0).g) / 0.5
            })
            .collect();
        let mean = samples.iter().sum::<f64>() / samples.len() as f64;
        let std =
            (samples.iter().map(|s| (s - mean).powi(2)).sum::<f64>() / samples.len() as f64).sqrt();
        assert!((0.05..=0.15).contains(&std), "grain std {std}");
        let grain = f64::from(DEFAULT_GRAIN);
        assert!(samples
            .iter()
            .all(|s| (1.0 - grain - 1e-6..=1.0 + grain + 1e-6).contains(s)));
    }

    #[test]
    fn checker_alternates_between_neighbouring_cells() {
        let m = Material::new(Rgb::grey(0.5))
            .with_grain(0.0)
            .with_texture(Texture::Checker {
                cell: 0.1,
                contrast: 0.5,
            });
        let a = m.albedo_at(Vec3::new(0.01, 0.01, 0.01), 0.0).r;
        let b = m.albedo_at(Vec3::new(0.11, 0.01, 0.01), 0.0).r;
        assert!((a - 0.75).abs() < 1e-6 || (a - 0.25).abs() < 1e-6);
        assert!(
            (a + b - 1.0).abs() < 1e-6,
            "cells {a} and {b} should be opposite"
        );
    }

    #[test]
    fn validation_names_the_bad_field() {
        let m = Material::new(Rgb::new(0.2, f32::NAN, 0.1));
        match m.validate("mat") {
            Err(crate::SynthError::InvalidParameter { field, .. }) => {
                assert_eq!(field, "mat.colour.g")
            }
            other => panic!("unexpected {other:?}"),
        }
        let m = Material::new(Rgb::grey(0.5)).with_texture(Texture::Noise {
            cell: -1.0,
            contrast: 0.2,
        });
        assert!(
            matches!(m.validate("m"), Err(crate::SynthError::InvalidParameter { field, .. }) if field == "m.texture.cell")
        );
    }
}
