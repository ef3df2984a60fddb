//! Scene description: primitives with poses and materials, the ground plane, the
//! background, the light, and the site that bundles the non-landmark parts.
//!
//! All positions are in the landmark frame: y up, ground plane y = 0, the landmark's
//! vertical axis through the origin.

use super::error::{self, Result, SynthError};
use super::material::{Material, Rgb};
use super::math::{Mat3, Vec3};

/// A solid centred on its pose's position, described in its own frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Shape {
    /// Axis-aligned box in the object frame, `half_extents` from centre to faces.
    Box {
        half_extents: Vec3,
    },
    /// Cylinder along the object's y axis, capped at `±half_height`.
    Cylinder {
        radius: f64,
        half_height: f64,
    },
    Sphere {
        radius: f64,
    },
}

impl Shape {
    /// Half-extents of the shape's bounding box in its own frame.
    pub fn local_half_extents(&self) -> Vec3 {
        match *self {
            Shape::Box { half_extents } => half_extents,
            Shape::Cylinder {
                radius,
                half_height,
            } => Vec3::new(radius, half_height, radius),
            Shape::Sphere { radius } => Vec3::new(radius, radius, radius),
        }
    }

    fn validate(&self, field: &str) -> Result<()> {
        match *self {
            Shape::Box { half_extents: h } => {
                error::positive(&format!("{field}.half_extents.x"), h.x)?;
                error::positive(&format!("{field}.half_extents.y"), h.y)?;
                error::positive(&format!("{field}.half_extents.z"), h.z)
            }
            Shape::Cylinder {
                radius,
                half_height,
            } => {
                error::positive(&format!("{field}.radius"), radius)?;
                error::positive(&format!("{field}.half_height"), half_height)
            }
            Shape::Sphere { radius } => error::positive(&format!("{field}.radius"), radius),
        }
    }
}

/// Placement of a primitive: `p_landmark = rotation · p_object + position`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    pub position: Vec3,
    pub rotation: Mat3,
}

impl Pose {
    pub fn at(position: Vec3) -> Pose {
        Pose {
            position,
            rotation: Mat3::IDENTITY,
        }
    }

    fn validate(&self, field: &str) -> Result<()> {
        for (axis, value) in ["x", "y", "z"].iter().zip(self.position.to_array()) {
            error::finite(&format!("{field}.position.{axis}"), value)?;
        }
        if self.rotation.is_rotation(1e-6) {
            Ok(())
        } else {
            Err(SynthError::NotARotation {
                field: format!("{field}.rotation"),
            })
        }
    }
}

/// One solid of a landmark or a clutter object.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Primitive {
    pub shape: Shape,
    pub pose: Pose,
    pub material: Material,
}

impl Primitive {
    /// A box of full size `size` (x, y, z) centred at `centre`.
    pub fn cuboid(size: Vec3, centre: Vec3, material: Material) -> Primitive {
        Primitive {
            shape: Shape::Box {
                half_extents: size * 0.5,
            },
            pose: Pose::at(centre),
            material,
        }
    }

    /// A vertical cylinder centred at `centre`.
    pub fn cylinder(radius: f64, height: f64, centre: Vec3, material: Material) -> Primitive {
        Primitive {
            shape: Shape::Cylinder {
                radius,
                half_height: height * 0.5,
            },
            pose: Pose::at(centre),
            material,
        }
    }

    pub fn sphere(radius: f64, centre: Vec3, material: Material) -> Primitive {
        Primitive {
            shape: Shape::Sphere { radius },
            pose: Pose::at(centre),
            material,
        }
    }

    /// The same primitive turned by `yaw` radians about its own vertical axis.
    pub fn with_yaw(self, yaw: f64) -> Primitive {
        self.with_rotation(Mat3::rotation_y(yaw))
    }

    pub fn with_rotation(mut self, rotation: Mat3) -> Primitive {
        self.pose.rotation = rotation;
        self
    }

    /// Axis-aligned bounds `(min, max)` in the landmark frame (exact for unrotated
    /// boxes and spheres, conservative otherwise).
    pub fn bounds(&self) -> (Vec3, Vec3) {
        let half = self
            .pose
            .rotation
            .abs()
            .mul_vec(self.shape.local_half_extents());
        (self.pose.position - half, self.pose.position + half)
    }

    pub(crate) fn validate(&self, field: &str) -> Result<()> {
        self.shape.validate(&format!("{field}.shape"))?;
        self.pose.validate(&format!("{field}.pose"))?;
        self.material.validate(&format!("{field}.material"))
    }
}

/// Union of the primitives' bounds; `None` when there are none.
pub fn bounds_of(primitives: &[Primitive]) -> Option<(Vec3, Vec3)> {
    primitives
        .iter()
        .map(Primitive::bounds)
        .reduce(|(lo_a, hi_a), (lo_b, hi_b)| (lo_a.min(lo_b), hi_a.max(hi_b)))
}

fn validate_primitives(field: &str, primitives: &[Primitive]) -> Result<()> {
    primitives
        .iter()
        .enumerate()
        .try_for_each(|(i, p)| p.validate(&format!("{field}.primitives[{i}]")))
}

/// A landmark: a set of primitives standing on the ground around the origin.
/// `family` groups deliberate lookalikes (same parts, other arrangement or colour).
#[derive(Debug, Clone, PartialEq)]
pub struct LandmarkSpec {
    pub name: String,
    pub family: String,
    pub description: String,
    pub primitives: Vec<Primitive>,
}

impl LandmarkSpec {
    pub fn bounds(&self) -> Option<(Vec3, Vec3)> {
        bounds_of(&self.primitives)
    }

    /// Height of the middle of the landmark's bounds: where a camera should aim.
    pub fn aim_height(&self) -> f64 {
        self.bounds().map_or(0.0, |(lo, hi)| 0.5 * (lo.y + hi.y))
    }
}

/// A piece of clutter: a named group of primitives that is not the landmark.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneObject {
    pub name: String,
    pub primitives: Vec<Primitive>,
}

/// The infinite ground plane y = 0; its texture is evaluated at landmark-frame points.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ground {
    pub material: Material,
}

/// What rays that miss everything else see. Backgrounds are self-lit (a distant
/// scene, not shaded by the site's light) and cast no shadows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Background {
    /// A textured vertical cylinder of radius `distance` around the landmark, of
    /// unbounded height: every ray ends on it, so every pixel has finite depth.
    Wall { distance: f64, material: Material },
    /// Infinitely far sky, a vertical gradient; its pixels have no depth (NaN).
    Sky { horizon: Rgb, zenith: Rgb },
}

/// One directional light plus ambient. Radiance = albedo · (ambient + colour · max(0, n·l)).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Light {
    /// Direction from the scene toward the light (need not be unit length).
    pub direction: Vec3,
    pub colour: Rgb,
    pub ambient: Rgb,
}

impl Light {
    fn validate(&self, field: &str) -> Result<()> {
        for (axis, value) in ["x", "y", "z"].iter().zip(self.direction.to_array()) {
            error::finite(&format!("{field}.direction.{axis}"), value)?;
        }
        error::positive(
            &format!("{field}.direction.length"),
            self.direction.length(),
        )?;
        self.colour.validate(&format!("{field}.colour"), 16.0)?;
        self.ambient.validate(&format!("{field}.ambient"), 16.0)
    }
}

/// Everything about a place except the landmark: ground, background, light, clutter.
/// The same landmark rendered at two sites keeps its own appearance.
#[derive(Debug, Clone, PartialEq)]
pub struct Site {
    pub name: String,
    pub ground: Ground,
    pub background: Background,
    pub light: Light,
    pub clutter: Vec<SceneObject>,
}

/// A renderable scene: the landmark (standing at the origin of its frame) at a site.
/// Pixels whose first hit is one of `landmark.primitives` form the landmark mask.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    pub landmark: LandmarkSpec,
    pub clutter: Vec<SceneObject>,
    pub ground: Ground,
    pub background: Background,
    pub light: Light,
}

impl Scene {
    pub fn new(site: &Site, landmark: &LandmarkSpec) -> Scene {
        Scene {
            landmark: landmark.clone(),
            clutter: site.clutter.clone(),
            ground: site.ground,
            background: site.background,
            light: site.light,
        }
    }

    /// Checks every number in the scene; the error names the first bad field.
    pub fn validate(&self) -> Result<()> {
        validate_primitives("scene.landmark", &self.landmark.primitives)?;
        self.clutter.iter().enumerate().try_for_each(|(i, o)| {
            validate_primitives(&format!("scene.clutter[{i}]"), &o.primitives)
        })?;
        self.ground.material.validate("scene.ground.material")?;
        match &self.background {
            Background::Wall { distance, material } => {
                error::positive("scene.background.distance", *distance)?;
                material.validate("scene.background.material")?;
            }
            Background::Sky { horizon, zenith } => {
                horizon.validate("scene.background.horizon", 1.0)?;
                zenith.validate("scene.background.zenith", 1.0)?;
            }
        }
        self.light.validate("scene.light")
    }
}
