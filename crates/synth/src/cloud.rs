//! Coloured point clouds of primitive objects seen from an azimuth.
//!
//! A deliberately simple stand-in for a stereo camera: surface points are sampled
//! uniformly by area, a point is seen from azimuth θ when its outward normal faces
//! the camera direction `(sin θ, 0, cos θ)` (back-face culling; parts do not occlude
//! each other), and the survivors are expressed in the view frame
//! `p_V = R_y(−θ) p_L` (SPEC §2) about the object's vertical axis.

use spatiogram::rng::SplitMix64;
use spatiogram::{build_spatiogram, rgy_of_rgb, BuildParams, Spatiogram, SpatiogramError};

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Shape {
    /// Axis-aligned box with these half extents.
    Cuboid {
        half: [f64; 3],
    },
    /// Vertical cylinder (closed top, open bottom).
    Cylinder {
        radius: f64,
        half_height: f64,
    },
    Sphere {
        radius: f64,
    },
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Part {
    pub shape: Shape,
    /// Centre in the landmark frame (y up).
    pub centre: [f64; 3],
    pub colour: [u8; 3],
}

#[derive(Debug, Clone, PartialEq, Default)]
pub struct CloudObject {
    pub parts: Vec<Part>,
}

/// How a view is sampled.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ViewSampling {
    /// Surface samples drawn over the whole object before culling.
    pub samples: usize,
    /// Gaussian position noise (m), like stereo depth noise.
    pub position_noise: f64,
    /// Per-channel colour noise (8-bit units).
    pub colour_noise: f64,
    /// Global lighting gain on the colours.
    pub gain: f64,
    pub seed: u64,
}

impl Default for ViewSampling {
    fn default() -> Self {
        Self {
            samples: 8000,
            position_noise: 0.005,
            colour_noise: 4.0,
            gain: 1.0,
            seed: 1,
        }
    }
}

/// A view's points (view frame) and their 8-bit colours.
#[derive(Debug, Clone, Default)]
pub struct ViewCloud {
    pub positions: Vec<[f64; 3]>,
    pub colours: Vec<[u8; 3]>,
}

impl ViewCloud {
    /// Point-major rgY values for [`build_spatiogram`].
    pub fn rgy_values(&self) -> Vec<f64> {
        self.colours
            .iter()
            .flat_map(|&[r, g, b]| rgy_of_rgb(r, g, b))
            .collect()
    }

    /// The view's spatiogram; a relative-luma scheme gets Y / median Y, as the
    /// pipeline gives it.
    pub fn spatiogram(&self, params: &BuildParams) -> Result<Spatiogram, SpatiogramError> {
        let mut values = self.rgy_values();
        if params.scheme.luma() == spatiogram::Luma::Relative {
            vision::relative_luma(&mut values, spatiogram::RELATIVE_LUMA_MAX);
        }
        build_spatiogram(&self.positions, &values, params)
    }
}

impl Shape {
    fn area(&self) -> f64 {
        match *self {
            Shape::Cuboid { half: [a, b, c] } => 8.0 * (a * b + b * c + a * c),
            Shape::Cylinder {
                radius,
                half_height,
            } => {
                std::f64::consts::TAU * radius * 2.0 * half_height
                    + std::f64::consts::PI * radius * radius
            }
            Shape::Sphere { radius } => 4.0 * std::f64::consts::PI * radius * radius,
        }
    }

    /// A uniform surface point (relative to the centre) and its outward normal.
    fn sample(&self, rng: &mut SplitMix64) -> ([f64; 3], [f64; 3]) {
        match *self {
            Shape::Cuboid { half } => {
                let areas = [half[1] * half[2], half[0] * half[2], half[0] * half[1]];
                let pick = rng.next_f64() * (areas[0] + areas[1] + areas[2]);
                let axis = if pick < areas[0] {
                    0
                } else if pick < areas[0] + areas[1] {
                    1
                } else {
                    2
                };
                let sign = if rng.next_f64() < 0.5 { -1.0 } else { 1.0 };
                let mut p = [0.0; 3];
                let mut n = [0.0; 3];
                for (i, (pi, ni)) in p.iter_mut().zip(n.iter_mut()).enumerate() {
                    if i == axis {
                        *pi = sign * half[i];
                        *ni = sign;
                    } else {
                        *pi = rng.range(-half[i], half[i]);
                    }
                }
                (p, n)
            }
            Shape::Cylinder {
                radius,
                half_height,
            } => {
                let side = std::f64::consts::TAU * radius * 2.0 * half_height;
                let top = std::f64::consts::PI * radius * radius;
                if rng.next_f64() * (side + top) < side {
                    let a = rng.range(0.0, std::f64::consts::TAU);
                    let (s, c) = a.sin_cos();
                    (
                        [radius * c, rng.range(-half_height, half_height), radius * s],
                        [c, 0.0, s],
                    )
                } else {
                    let r = radius * rng.next_f64().sqrt();
                    let a = rng.range(0.0, std::f64::consts::TAU);
                    ([r * a.cos(), half_height, r * a.sin()], [0.0, 1.0, 0.0])
                }
            }
            Shape::Sphere { radius } => {
                let z = rng.range(-1.0, 1.0);
                let a = rng.range(0.0, std::f64::consts::TAU);
                let r = (1.0 - z * z).sqrt();
                let n = [r * a.cos(), z, r * a.sin()];
                ([radius * n[0], radius * n[1], radius * n[2]], n)
            }
        }
    }
}

impl CloudObject {
    /// The points seen from `azimuth` (radians), in that view's frame.
    pub fn view(&self, azimuth: f64, sampling: &ViewSampling) -> ViewCloud {
        let mut rng = SplitMix64::new(sampling.seed);
        let total_area: f64 = self.parts.iter().map(|p| p.shape.area()).sum();
        let (s, c) = azimuth.sin_cos();
        let towards_camera = [s, 0.0, c];
        let mut out = ViewCloud::default();
        if total_area <= 0.0 {
            return out;
        }
        for part in &self.parts {
            let count = (sampling.samples as f64 * part.shape.area() / total_area).round() as usize;
            for _ in 0..count {
                let (p, n) = part.shape.sample(&mut rng);
                let facing =
                    n[0] * towards_camera[0] + n[1] * towards_camera[1] + n[2] * towards_camera[2];
                if facing <= 0.0 && n[1] <= 0.5 {
                    continue;
                }
                let world = [
                    part.centre[0] + p[0] + sampling.position_noise * rng.next_normal(),
                    part.centre[1] + p[1] + sampling.position_noise * rng.next_normal(),
                    part.centre[2] + p[2] + sampling.position_noise * rng.next_normal(),
                ];
                // p_V = R_y(−θ) p_L
                let view = [
                    c * world[0] - s * world[2],
                    world[1],
                    s * world[0] + c * world[2],
                ];
                let colour = part.colour.map(|v| {
                    (f64::from(v) * sampling.gain + sampling.colour_noise * rng.next_normal())
                        .round()
                        .clamp(0.0, 255.0) as u8
                });
                out.positions.push(view);
                out.colours.push(colour);
            }
        }
        out
    }

    /// A random stack of 2–5 parts coloured from `palette`: the kind of debris
    /// landmark the paper used. Deterministic in `seed`.
    pub fn random(seed: u64, palette: &[[u8; 3]]) -> Self {
        let mut rng = SplitMix64::new(SplitMix64::mix(seed));
        let parts_count = 2 + (rng.next_f64() * 4.0) as usize;
        let mut parts = Vec::with_capacity(parts_count);
        let mut base = 0.0;
        for _ in 0..parts_count {
            let colour = palette[(rng.next_f64() * palette.len() as f64) as usize % palette.len()];
            let offset = [rng.range(-0.4, 0.4), 0.0, rng.range(-0.3, 0.3)];
            let shape = match (rng.next_f64() * 3.0) as u32 {
                0 => Shape::Cuboid {
                    half: [
                        rng.range(0.1, 0.5),
                        rng.range(0.1, 0.35),
                        rng.range(0.1, 0.4),
                    ],
                },
                1 => Shape::Cylinder {
                    radius: rng.range(0.1, 0.35),
                    half_height: rng.range(0.1, 0.4),
                },
                _ => Shape::Sphere {
                    radius: rng.range(0.1, 0.3),
                },
            };
            let half_height = match shape {
                Shape::Cuboid { half } => half[1],
                Shape::Cylinder { half_height, .. } => half_height,
                Shape::Sphere { radius } => radius,
            };
            parts.push(Part {
                shape,
                centre: [offset[0], base + half_height, offset[2]],
                colour,
            });
            base += 2.0 * half_height * 0.8;
        }
        Self { parts }
    }
}

/// A palette of the colours construction debris and robots tend to have.
pub const DEBRIS_PALETTE: [[u8; 3]; 12] = [
    [200, 40, 30],
    [230, 200, 40],
    [40, 90, 200],
    [60, 150, 60],
    [120, 120, 120],
    [200, 120, 40],
    [150, 90, 60],
    [230, 230, 220],
    [40, 40, 40],
    [160, 60, 160],
    [80, 180, 190],
    [190, 170, 130],
];
