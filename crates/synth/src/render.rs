//! Ray-cast stereo rendering with exact ground truth.
//!
//! Both images are ray cast from their own camera (true parallax and occlusion, no
//! warping). Ground-truth depth, disparity and the landmark mask come from the left
//! image's pixel-centre ray, the very ray that gives the colour unless supersampling
//! is on (then the colour averages four sub-pixel rays and the centre ray is traced
//! for geometry only).

use rayon::prelude::*;

use super::camera::{StereoRig, ViewPose};
use super::error::{self, Result};
use super::geometry::{wall_hit, PreparedPrimitive, Ray, T_MIN};
use super::material::{Material, Rgb};
use super::math::{RigidTransform, Vec3};
use super::rng::pixel_normals;
use super::scene::{Background, Primitive, Scene};
pub use vision::{RgbImage, Window};

/// What the camera's sensor does to scene radiance before quantisation:
/// `value = 255 · radiance · gain · colour_cast + N(0, noise_sigma²)`, rounded and
/// clamped to 0..=255. Noise is a pure function of (seed, image, pixel).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sensor {
    pub gain: f32,
    pub colour_cast: Rgb,
    /// Standard deviation of additive Gaussian noise, in 8-bit units.
    pub noise_sigma: f32,
    pub seed: u64,
}

impl Default for Sensor {
    /// Unit gain, neutral colour, no noise.
    fn default() -> Sensor {
        Sensor {
            gain: 1.0,
            colour_cast: Rgb::WHITE,
            noise_sigma: 0.0,
            seed: 0,
        }
    }
}

impl Sensor {
    fn validate(&self) -> Result<()> {
        error::within(
            "options.sensor.gain",
            f64::from(self.gain),
            0.0,
            64.0,
            "a gain in 0..=64",
        )?;
        self.colour_cast
            .validate("options.sensor.colour_cast", 64.0)?;
        error::within(
            "options.sensor.noise_sigma",
            f64::from(self.noise_sigma),
            0.0,
            255.0,
            "a noise sigma in 0..=255",
        )
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RenderOptions {
    /// Average a 2×2 grid of sub-pixel rays per pixel (anti-aliasing, ~4× cost).
    pub supersample: bool,
    /// Trace a shadow ray toward the light from every shaded point.
    pub shadows: bool,
    pub sensor: Sensor,
}

impl Default for RenderOptions {
    fn default() -> RenderOptions {
        RenderOptions {
            supersample: false,
            shadows: true,
            sensor: Sensor::default(),
        }
    }
}

/// A rendered stereo pair with the left image's ground truth. Per-pixel vectors are
/// row-major, `width·height` long, indexed by [`StereoFrame::index`].
#[derive(Debug, Clone, PartialEq)]
pub struct StereoFrame {
    pub left: RgbImage,
    pub right: RgbImage,
    /// Left-image disparity in pixels, `fx·b / Z`; NaN where the ray hit nothing or
    /// only the infinitely far sky.
    pub disparity: Vec<f32>,
    /// Left camera Z in metres; NaN where `disparity` is NaN.
    pub depth: Vec<f32>,
    /// Left pixels whose centre ray first hits a landmark primitive.
    pub landmark_mask: Vec<bool>,
    /// Tight bounding box of `landmark_mask`; `None` when the landmark is not visible.
    pub window: Option<Window>,
    /// Left camera pose in the landmark frame: `p_landmark = R·p_camera + t`.
    pub camera_pose: RigidTransform,
    pub pitch_rad: f64,
    pub rig: StereoRig,
}

impl StereoFrame {
    pub fn index(&self, u: u32, v: u32) -> usize {
        v as usize * self.rig.width as usize + u as usize
    }

    /// The left-camera-frame point seen at pixel (u, v), if it has depth.
    pub fn camera_point(&self, u: u32, v: u32) -> Option<Vec3> {
        if u >= self.rig.width || v >= self.rig.height {
            return None;
        }
        let z = f64::from(self.depth[self.index(u, v)]);
        z.is_finite()
            .then(|| self.rig.back_project(f64::from(u), f64::from(v), z))
    }

    /// The landmark-frame point seen at pixel (u, v), if it has depth.
    pub fn landmark_point(&self, u: u32, v: u32) -> Option<Vec3> {
        self.camera_point(u, v)
            .map(|p| self.camera_pose.transform_point(p))
    }
}

/// Renders the stereo pair seen by `rig` from `view`. Fails, naming the field, when
/// any input number is out of range; never panics.
pub fn render_stereo(
    scene: &Scene,
    rig: &StereoRig,
    view: &ViewPose,
    options: &RenderOptions,
) -> Result<StereoFrame> {
    scene.validate()?;
    rig.validate()?;
    view.validate()?;
    options.sensor.validate()?;
    if let Background::Wall { distance, .. } = scene.background {
        // The right camera stands `baseline` sideways, a little farther from the axis.
        if view.distance.hypot(rig.baseline) >= distance {
            return Err(error::SynthError::InvalidParameter {
                field: "view.distance".to_owned(),
                value: view.distance,
                expected: "a camera distance inside the background wall",
            });
        }
    }

    let tracer = Tracer::new(scene, rig, options.shadows);
    let left_pose = view.camera_pose();
    let right_pose = RigidTransform {
        rotation: left_pose.rotation,
        translation: left_pose.translation + left_pose.rotation.column(0) * rig.baseline,
    };
    let left = tracer.render_view(&left_pose, rig, options, ImageStream::Left);
    let right = tracer.render_view(&right_pose, rig, options, ImageStream::Right);

    let depth: Vec<f32> = left.iter().map(|p| p.depth).collect();
    let disparity = depth
        .iter()
        .map(|&z| (rig.disparity_at_depth(f64::from(z))) as f32)
        .collect();
    let landmark_mask: Vec<bool> = left.iter().map(|p| p.landmark).collect();
    let window = Window::bounding(&landmark_mask, rig.width);
    Ok(StereoFrame {
        left: to_image(&left, rig),
        right: to_image(&right, rig),
        disparity,
        depth,
        landmark_mask,
        window,
        camera_pose: left_pose,
        pitch_rad: view.pitch,
        rig: *rig,
    })
}

fn to_image(pixels: &[PixelOut], rig: &StereoRig) -> RgbImage {
    RgbImage {
        width: rig.width,
        height: rig.height,
        data: pixels.iter().flat_map(|p| p.rgb).collect(),
    }
}

/// Which image a pixel belongs to; keeps the two images' sensor noise independent.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum ImageStream {
    Left = 0,
    Right = 1,
}

#[derive(Debug, Clone, Copy, Default)]
struct PixelOut {
    rgb: [u8; 3],
    depth: f32,
    landmark: bool,
}

/// Sub-pixel offsets of the 2×2 supersampling grid.
const SUBSAMPLE_OFFSETS: [(f64, f64); 4] =
    [(-0.25, -0.25), (0.25, -0.25), (-0.25, 0.25), (0.25, 0.25)];
/// How far a shadow ray starts off its surface, in metres.
const SHADOW_BIAS: f64 = 1e-6;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum SurfaceKind {
    Landmark,
    Clutter,
    Ground,
    Background,
}

/// The first surface along a ray; `None` from `trace` means the infinitely far sky.
#[derive(Debug, Clone, Copy)]
struct Hit<'a> {
    /// Ray parameter; for camera rays this is the camera-frame depth Z.
    t: f64,
    kind: SurfaceKind,
    normal: Vec3,
    material: &'a Material,
    /// Where the material's solid texture is evaluated (object frame for primitives).
    texture_point: Vec3,
}

struct Part<'a> {
    primitive: PreparedPrimitive<'a>,
    kind: SurfaceKind,
}

struct Tracer<'a> {
    scene: &'a Scene,
    parts: Vec<Part<'a>>,
    to_light: Vec3,
    shadows: bool,
    shadow_culler: ShadowCuller,
    /// A pixel's width on a fronto-parallel surface per metre of depth (1 / fx). The
    /// texture level of detail uses depth, not ray length, because a point has the
    /// same Z in both cameras of a rectified rig: left and right then see the very
    /// same colour at corresponding pixels.
    footprint_per_depth: f64,
}

impl<'a> Tracer<'a> {
    fn new(scene: &'a Scene, rig: &StereoRig, shadows: bool) -> Tracer<'a> {
        let tag = |kind| {
            move |p: &'a Primitive| Part {
                primitive: PreparedPrimitive::new(p),
                kind,
            }
        };
        let landmark = scene
            .landmark
            .primitives
            .iter()
            .map(tag(SurfaceKind::Landmark));
        let clutter = scene
            .clutter
            .iter()
            .flat_map(|o| o.primitives.iter())
            .map(tag(SurfaceKind::Clutter));
        let parts: Vec<Part<'a>> = landmark.chain(clutter).collect();
        let to_light = scene.light.direction.normalized();
        Tracer {
            scene,
            shadow_culler: ShadowCuller::new(&parts, to_light),
            parts,
            to_light,
            shadows,
            footprint_per_depth: 1.0 / rig.fx,
        }
    }

    /// First hit along `ray` among `parts` (plus ground and background).
    fn trace<'p>(&self, ray: &Ray, parts: impl Iterator<Item = &'p Part<'a>>) -> Option<Hit<'a>>
    where
        'a: 'p,
    {
        let mut best: Option<Hit<'a>> = None;
        let mut t_max = f64::INFINITY;
        for part in parts {
            if let Some(h) = part.primitive.intersect(ray, t_max) {
                t_max = h.t;
                best = Some(Hit {
                    t: h.t,
                    kind: part.kind,
                    normal: h.normal,
                    material: &part.primitive.primitive.material,
                    texture_point: h.local_point,
                });
            }
        }
        if ray.dir.y < 0.0 {
            let t = -ray.origin.y / ray.dir.y;
            if t > T_MIN && t < t_max {
                t_max = t;
                best = Some(Hit {
                    t,
                    kind: SurfaceKind::Ground,
                    normal: Vec3::Y,
                    material: &self.scene.ground.material,
                    texture_point: ray.at(t),
                });
            }
        }
        if let Background::Wall { distance, material } = &self.scene.background {
            if let Some(t) = wall_hit(ray, *distance).filter(|&t| t < t_max) {
                best = Some(Hit {
                    t,
                    kind: SurfaceKind::Background,
                    normal: Vec3::ZERO,
                    material,
                    texture_point: ray.at(t),
                });
            }
        }
        best
    }

    fn in_shadow(&self, point: Vec3) -> bool {
        let ray = Ray {
            origin: point,
            dir: self.to_light,
        };
        self.shadow_culler
            .candidates(&self.parts, point)
            .any(|part| part.primitive.intersect(&ray, f64::INFINITY).is_some())
    }

    /// Radiance seen along a camera ray (`hit.t` is the depth Z).
    fn radiance(&self, ray: &Ray, hit: Option<Hit<'a>>) -> Rgb {
        let Some(hit) = hit else {
            return self.sky(ray);
        };
        let albedo = hit
            .material
            .albedo_at(hit.texture_point, hit.t * self.footprint_per_depth);
        if hit.kind == SurfaceKind::Background {
            return albedo;
        }
        // Seen from behind (camera inside a solid): shade the side facing the camera.
        let normal = if hit.normal.dot(ray.dir) > 0.0 {
            -hit.normal
        } else {
            hit.normal
        };
        let light = &self.scene.light;
        let mut cosine = normal.dot(self.to_light).max(0.0) as f32;
        if cosine > 0.0 && self.shadows && self.in_shadow(ray.at(hit.t) + normal * SHADOW_BIAS) {
            cosine = 0.0;
        }
        albedo.modulate(light.ambient + light.colour.scale(cosine))
    }

    fn sky(&self, ray: &Ray) -> Rgb {
        match self.scene.background {
            Background::Sky { horizon, zenith } => {
                let up = ray.dir.normalized().y.clamp(0.0, 1.0) as f32;
                horizon.scale(1.0 - up) + zenith.scale(up)
            }
            // Only a ray parallel to the wall misses it; give it the wall's colour.
            Background::Wall { material, .. } => material.colour,
        }
    }

    fn render_view(
        &self,
        camera: &RigidTransform,
        rig: &StereoRig,
        options: &RenderOptions,
        stream: ImageStream,
    ) -> Vec<PixelOut> {
        let width = rig.width as usize;
        let mut pixels = vec![PixelOut::default(); width * rig.height as usize];
        let camera_ray = |u: f64, v: f64| Ray {
            origin: camera.translation,
            dir: camera.rotation.mul_vec(Vec3::new(
                (u - rig.cx) / rig.fx,
                (v - rig.cy) / rig.fy,
                1.0,
            )),
        };
        let want_truth = stream == ImageStream::Left;
        let culler = ScreenCuller::new(&self.parts, camera, rig);
        pixels
            .par_chunks_mut(width)
            .enumerate()
            .for_each(|(v, row)| {
                let vf = v as f64;
                let row_parts = culler.row(vf);
                for (u, out) in row.iter_mut().enumerate() {
                    let uf = u as f64;
                    let trace =
                        |ray: &Ray| self.trace(ray, ScreenCuller::at_column(&row_parts, uf));
                    let centre_ray = camera_ray(uf, vf);
                    let centre_hit = (want_truth || !options.supersample)
                        .then(|| trace(&centre_ray))
                        .flatten();
                    let colour = if options.supersample {
                        let sum = SUBSAMPLE_OFFSETS.iter().fold(Rgb::BLACK, |acc, (du, dv)| {
                            let ray = camera_ray(uf + du, vf + dv);
                            acc + self.radiance(&ray, trace(&ray))
                        });
                        sum.scale(0.25)
                    } else {
                        self.radiance(&centre_ray, centre_hit)
                    };
                    let index = (v * width + u) as u64;
                    *out = PixelOut {
                        rgb: expose(colour, &options.sensor, stream, index),
                        depth: centre_hit.map_or(f32::NAN, |h| h.t as f32),
                        landmark: centre_hit.is_some_and(|h| h.kind == SurfaceKind::Landmark),
                    };
                }
            });
        pixels
    }
}

/// Culling for shadow rays, which all run parallel to the light: in coordinates
/// (a, b) across the light and `along` toward it, a part's bounding sphere is a disc,
/// and a ray from a point can only hit the part if the point lies inside that disc
/// and not beyond the sphere on the light's side. Two dot products per ray then
/// replace a 3-D distance test per part.
struct ShadowCuller {
    across_a: Vec3,
    across_b: Vec3,
    to_light: Vec3,
    /// Per part, in `parts` order: (a, b, along, radius).
    discs: Vec<(f64, f64, f64, f64)>,
}

impl ShadowCuller {
    fn new(parts: &[Part<'_>], to_light: Vec3) -> ShadowCuller {
        let helper = if to_light.y.abs() < 0.9 {
            Vec3::Y
        } else {
            Vec3::X
        };
        let across_a = helper.cross(to_light).normalized();
        let across_b = to_light.cross(across_a);
        let discs = parts
            .iter()
            .map(|part| {
                let c = part.primitive.primitive.pose.position;
                let radius = part.primitive.bound_radius();
                (c.dot(across_a), c.dot(across_b), c.dot(to_light), radius)
            })
            .collect();
        ShadowCuller {
            across_a,
            across_b,
            to_light,
            discs,
        }
    }

    /// Parts that a shadow ray from `point` might hit.
    fn candidates<'p, 'a>(
        &'p self,
        parts: &'p [Part<'a>],
        point: Vec3,
    ) -> impl Iterator<Item = &'p Part<'a>> + 'p {
        let (a, b, along) = (
            point.dot(self.across_a),
            point.dot(self.across_b),
            point.dot(self.to_light),
        );
        parts
            .iter()
            .zip(&self.discs)
            .filter(move |(_, &(da, db, d_along, r))| {
                let (ea, eb) = (a - da, b - db);
                ea * ea + eb * eb <= r * r && d_along + r >= along
            })
            .map(|(part, _)| part)
    }
}

/// A conservative pixel rectangle (inclusive bounds) outside which no camera ray of
/// this pixel grid can hit a part.
#[derive(Debug, Clone, Copy)]
struct ScreenRect {
    u0: f64,
    u1: f64,
    v0: f64,
    v1: f64,
}

/// Screen-space culling for camera rays: each part's bounding sphere is projected
/// once per image, so a pixel tests only the few parts that can cover it instead of
/// every part in the scene (most pixels see ground or background and test none).
struct ScreenCuller<'p, 'a> {
    rects: Vec<(&'p Part<'a>, ScreenRect)>,
}

impl<'p, 'a> ScreenCuller<'p, 'a> {
    /// Margin in pixels, covering the ±0.25 px supersampling offsets with room to spare.
    const MARGIN_PX: f64 = 1.0;

    fn new(
        parts: &'p [Part<'a>],
        camera: &RigidTransform,
        rig: &StereoRig,
    ) -> ScreenCuller<'p, 'a> {
        let to_camera = camera.inverse();
        let rects = parts
            .iter()
            .filter_map(|part| {
                let centre = to_camera.transform_point(part.primitive.primitive.pose.position);
                Self::project_sphere(centre, part.primitive.bound_radius(), rig).map(|r| (part, r))
            })
            .collect();
        ScreenCuller { rects }
    }

    /// The sphere lies inside the camera-frame box `centre ± r`; over a box with
    /// z > 0, x/z and y/z are extreme at its corners. `None`: wholly behind the camera.
    fn project_sphere(centre: Vec3, radius: f64, rig: &StereoRig) -> Option<ScreenRect> {
        let (z_near, z_far) = (centre.z - radius, centre.z + radius);
        if z_far <= 0.0 {
            return None;
        }
        if z_near <= 1e-6 {
            // Straddles the camera plane: may cover any pixel.
            return Some(ScreenRect {
                u0: f64::NEG_INFINITY,
                u1: f64::INFINITY,
                v0: f64::NEG_INFINITY,
                v1: f64::INFINITY,
            });
        }
        let extremes = |lo: f64, hi: f64, focal: f64, principal: f64| {
            let candidates = [lo / z_near, lo / z_far, hi / z_near, hi / z_far];
            let min = candidates.iter().copied().fold(f64::INFINITY, f64::min);
            let max = candidates.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            (
                principal + focal * min - Self::MARGIN_PX,
                principal + focal * max + Self::MARGIN_PX,
            )
        };
        let (u0, u1) = extremes(centre.x - radius, centre.x + radius, rig.fx, rig.cx);
        let (v0, v1) = extremes(centre.y - radius, centre.y + radius, rig.fy, rig.cy);
        Some(ScreenRect { u0, u1, v0, v1 })
    }

    /// Parts that may cover row `v`.
    fn row(&self, v: f64) -> Vec<(&'p Part<'a>, ScreenRect)> {
        self.rects
            .iter()
            .filter(|(_, r)| r.v0 <= v && v <= r.v1)
            .copied()
            .collect()
    }

    /// Of a row's parts, those that may cover column `u`.
    fn at_column<'r>(
        row_parts: &'r [(&'p Part<'a>, ScreenRect)],
        u: f64,
    ) -> impl Iterator<Item = &'p Part<'a>> + 'r {
        row_parts
            .iter()
            .filter(move |(_, r)| r.u0 <= u && u <= r.u1)
            .map(|(part, _)| *part)
    }
}

fn expose(radiance: Rgb, sensor: &Sensor, stream: ImageStream, index: u64) -> [u8; 3] {
    let signal = radiance
        .modulate(sensor.colour_cast)
        .scale(sensor.gain * 255.0)
        .to_array();
    let noise = if sensor.noise_sigma > 0.0 {
        pixel_normals(sensor.seed, stream as u64, index).map(|n| n as f32 * sensor.noise_sigma)
    } else {
        [0.0; 3]
    };
    // Adding 0.5 then truncating rounds the clamped, non-negative value (no libm call).
    std::array::from_fn(|c| ((signal[c] + noise[c]).clamp(0.0, 255.0) + 0.5) as u8)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{landmark, Site};

    #[test]
    fn screen_culling_never_drops_a_hit() {
        let scene = Scene::new(&Site::quarry(), &landmark("signpost").unwrap());
        let rig = StereoRig::centred(100.0, 0.1, 128, 96);
        let tracer = Tracer::new(&scene, &rig, false);
        for azimuth_deg in [0.0, 100.0, 200.0, 300.0] {
            // Close and low, so parts straddle the image border and clutter shows.
            let camera = ViewPose::new_deg(azimuth_deg, 1.2, 0.6, -5.0).camera_pose();
            let culler = ScreenCuller::new(&tracer.parts, &camera, &rig);
            for v in 0..rig.height {
                let row_parts = culler.row(f64::from(v));
                for u in 0..rig.width {
                    for (du, dv) in [(0.0, 0.0), (0.25, -0.25)] {
                        let (uf, vf) = (f64::from(u) + du, f64::from(v) + dv);
                        let ray = Ray {
                            origin: camera.translation,
                            dir: camera.rotation.mul_vec(Vec3::new(
                                (uf - rig.cx) / rig.fx,
                                (vf - rig.cy) / rig.fy,
                                1.0,
                            )),
                        };
                        let all = tracer
                            .trace(&ray, tracer.parts.iter())
                            .map(|h| (h.t, h.kind));
                        let culled = tracer
                            .trace(&ray, ScreenCuller::at_column(&row_parts, f64::from(u)))
                            .map(|h| (h.t, h.kind));
                        assert_eq!(all, culled, "pixel ({u}, {v}) at {azimuth_deg}°");
                    }
                }
            }
        }
    }

    #[test]
    fn shadow_culling_never_drops_an_occluder() {
        for site in [Site::meadow(), Site::quarry()] {
            let scene = Scene::new(&site, &landmark("kiosk").unwrap());
            let rig = StereoRig::centred(100.0, 0.1, 64, 48);
            let tracer = Tracer::new(&scene, &rig, true);
            let mut shadowed = 0;
            for i in -60..60 {
                for j in -60..60 {
                    for y in [0.0, 0.5, 1.2] {
                        let origin = Vec3::new(f64::from(i) * 0.05, y, f64::from(j) * 0.05);
                        let ray = Ray {
                            origin,
                            dir: tracer.to_light,
                        };
                        let brute = tracer
                            .parts
                            .iter()
                            .any(|p| p.primitive.intersect(&ray, f64::INFINITY).is_some());
                        assert_eq!(
                            brute,
                            tracer.in_shadow(origin),
                            "{} at {origin:?}",
                            site.name
                        );
                        shadowed += usize::from(brute);
                    }
                }
            }
            assert!(shadowed > 500, "test points should include shadowed ones");
        }
    }
}
