//! Site presets (ground, background, light, clutter) and a seeded clutter scatterer,
//! so the same landmark can be shown in different surroundings.

use super::material::{Material, Rgb, Texture};
use super::math::Vec3;
use super::rng::SplitMix64;
use super::scene::{Background, Ground, Light, Primitive, SceneObject, Site};

/// Clutter is kept outside this radius by default: the fleet's cameras stand at most
/// 4 m from the landmark, so anything beyond 5 m can appear behind or beside the
/// landmark but never between it and a camera.
pub const DEFAULT_CLUTTER_RADII: (f64, f64) = (5.2, 9.0);

/// `count` random crates, posts, barrels and boulders (0.3–1.2 m) at random azimuths
/// with centres between `radii.0` and `radii.1` metres from the landmark axis.
pub fn scattered_clutter(
    seed: u64,
    count: usize,
    radii: (f64, f64),
    colours: &[Rgb],
) -> Vec<SceneObject> {
    let mut rng = SplitMix64::new(seed);
    let fallback = [Rgb::grey(0.5)];
    let colours = if colours.is_empty() {
        &fallback[..]
    } else {
        colours
    };
    (0..count)
        .map(|i| {
            let azimuth = rng.range(0.0, std::f64::consts::TAU);
            let radius = rng.range(radii.0, radii.1);
            let (x, z) = (radius * azimuth.sin(), radius * azimuth.cos());
            let size = rng.range(0.3, 1.2);
            let material = Material::new(colours[rng.index(colours.len())])
                .with_texture(Texture::Noise {
                    cell: 0.1,
                    contrast: 0.2,
                })
                .with_seed(seed ^ i as u64);
            let (name, primitive) = match rng.index(4) {
                0 => (
                    "crate",
                    Primitive::cuboid(
                        Vec3::new(size, size * 0.8, size),
                        Vec3::new(x, size * 0.4, z),
                        material,
                    )
                    .with_yaw(rng.range(0.0, std::f64::consts::PI)),
                ),
                1 => (
                    "post",
                    Primitive::cylinder(
                        0.06 + 0.04 * size,
                        size * 1.6,
                        Vec3::new(x, size * 0.8, z),
                        material,
                    ),
                ),
                2 => (
                    "barrel",
                    Primitive::cylinder(size * 0.35, size, Vec3::new(x, size * 0.5, z), material),
                ),
                _ => (
                    "boulder",
                    Primitive::sphere(size * 0.5, Vec3::new(x, size * 0.4, z), material),
                ),
            };
            SceneObject {
                name: format!("{name}_{i}"),
                primitives: vec![primitive],
            }
        })
        .collect()
}

impl Site {
    /// Grassy field, hedge-like wall at 14 m, high warm sun from the front-left.
    pub fn meadow() -> Site {
        Site {
            name: "meadow".to_owned(),
            ground: Ground {
                material: Material::new(Rgb::new(0.26, 0.36, 0.14))
                    .with_texture(Texture::Noise {
                        cell: 0.3,
                        contrast: 0.35,
                    })
                    .with_grain(0.4)
                    .with_seed(101),
            },
            background: Background::Wall {
                distance: 14.0,
                material: Material::new(Rgb::new(0.18, 0.30, 0.20))
                    .with_texture(Texture::Noise {
                        cell: 0.8,
                        contrast: 0.45,
                    })
                    .with_grain(0.2)
                    .with_seed(102),
            },
            light: Light {
                direction: Vec3::new(-0.4, 1.0, 0.5),
                colour: Rgb::new(0.72, 0.68, 0.58),
                ambient: Rgb::new(0.32, 0.34, 0.38),
            },
            clutter: scattered_clutter(
                103,
                10,
                DEFAULT_CLUTTER_RADII,
                &[
                    Rgb::new(0.45, 0.30, 0.18),
                    Rgb::new(0.20, 0.40, 0.18),
                    Rgb::grey(0.5),
                ],
            ),
        }
    }

    /// Grey gravel pit, sandstone wall at 11 m, low cool light from the right-back,
    /// long shadows.
    pub fn quarry() -> Site {
        Site {
            name: "quarry".to_owned(),
            ground: Ground {
                material: Material::new(Rgb::new(0.44, 0.42, 0.39))
                    .with_texture(Texture::Noise {
                        cell: 0.05,
                        contrast: 0.45,
                    })
                    .with_grain(0.35)
                    .with_seed(201),
            },
            background: Background::Wall {
                distance: 11.0,
                material: Material::new(Rgb::new(0.62, 0.52, 0.38))
                    .with_texture(Texture::Noise {
                        cell: 1.2,
                        contrast: 0.5,
                    })
                    .with_grain(0.25)
                    .with_seed(202),
            },
            light: Light {
                direction: Vec3::new(0.8, 0.55, -0.6),
                colour: Rgb::new(0.70, 0.74, 0.82),
                ambient: Rgb::new(0.22, 0.22, 0.24),
            },
            clutter: scattered_clutter(
                203,
                14,
                DEFAULT_CLUTTER_RADII,
                &[
                    Rgb::new(0.55, 0.50, 0.44),
                    Rgb::grey(0.35),
                    Rgb::new(0.70, 0.55, 0.20),
                ],
            ),
        }
    }

    /// Paved yard under an open sky (infinitely far: those pixels have no depth),
    /// overcast light, no clutter.
    pub fn yard() -> Site {
        Site {
            name: "yard".to_owned(),
            ground: Ground {
                material: Material::new(Rgb::new(0.50, 0.48, 0.46))
                    .with_texture(Texture::Checker {
                        cell: 0.5,
                        contrast: 0.08,
                    })
                    .with_grain(0.3)
                    .with_seed(301),
            },
            background: Background::Sky {
                horizon: Rgb::new(0.80, 0.84, 0.88),
                zenith: Rgb::new(0.35, 0.50, 0.78),
            },
            light: Light {
                direction: Vec3::new(0.2, 1.0, 0.3),
                colour: Rgb::new(0.45, 0.45, 0.45),
                ambient: Rgb::new(0.50, 0.50, 0.52),
            },
            clutter: Vec::new(),
        }
    }

    /// Forest clearing: leaf litter, a dark tree line at 9 m, soft green-tinted
    /// light from high behind the right shoulder, fallen logs and stumps around.
    pub fn forest() -> Site {
        Site {
            name: "forest".to_owned(),
            ground: Ground {
                material: Material::new(Rgb::new(0.30, 0.24, 0.15))
                    .with_texture(Texture::Noise {
                        cell: 0.12,
                        contrast: 0.5,
                    })
                    .with_grain(0.45)
                    .with_seed(401),
            },
            background: Background::Wall {
                distance: 9.0,
                material: Material::new(Rgb::new(0.12, 0.20, 0.10))
                    .with_texture(Texture::Noise {
                        cell: 0.5,
                        contrast: 0.6,
                    })
                    .with_grain(0.3)
                    .with_seed(402),
            },
            light: Light {
                direction: Vec3::new(0.5, 1.0, 0.2),
                colour: Rgb::new(0.55, 0.60, 0.45),
                ambient: Rgb::new(0.26, 0.32, 0.24),
            },
            clutter: scattered_clutter(
                403,
                12,
                DEFAULT_CLUTTER_RADII,
                &[
                    Rgb::new(0.35, 0.24, 0.14),
                    Rgb::new(0.25, 0.30, 0.16),
                    Rgb::grey(0.3),
                ],
            ),
        }
    }

    /// The same place at another time of day: the sun `turn_deg` further round
    /// (about the vertical), `height` as high, light tinted by `tint`, ambient
    /// scaled by `ambient`.
    pub fn at_another_time(
        &self,
        name: &str,
        turn_deg: f64,
        height: f64,
        tint: Rgb,
        ambient: f32,
    ) -> Site {
        let d = self.light.direction;
        let (s, c) = turn_deg.to_radians().sin_cos();
        let mut site = self.clone();
        site.name = format!("{} ({name})", self.name);
        site.light.direction = Vec3::new(c * d.x + s * d.z, d.y * height, -s * d.x + c * d.z);
        site.light.colour = Rgb::new(
            self.light.colour.r * tint.r,
            self.light.colour.g * tint.g,
            self.light.colour.b * tint.b,
        );
        site.light.ambient = Rgb::new(
            self.light.ambient.r * ambient,
            self.light.ambient.g * ambient,
            self.light.ambient.b * ambient,
        );
        site
    }

    /// All presets.
    pub fn presets() -> Vec<Site> {
        vec![Site::meadow(), Site::quarry(), Site::yard(), Site::forest()]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clutter_stays_in_its_ring_and_is_reproducible() {
        let a = scattered_clutter(5, 30, DEFAULT_CLUTTER_RADII, &[]);
        assert_eq!(a, scattered_clutter(5, 30, DEFAULT_CLUTTER_RADII, &[]));
        assert_ne!(a, scattered_clutter(6, 30, DEFAULT_CLUTTER_RADII, &[]));
        for object in &a {
            for p in &object.primitives {
                let r = p.pose.position.x.hypot(p.pose.position.z);
                assert!((DEFAULT_CLUTTER_RADII.0..DEFAULT_CLUTTER_RADII.1).contains(&r));
                let (lo, _) = p.bounds();
                assert!(lo.y > -0.15, "{} sinks into the ground", object.name);
            }
        }
    }
}
