//! Ray–shape intersection. Ray directions are deliberately *not* normalised: camera
//! rays use `R·((u−cx)/fx, (v−cy)/fy, 1)`, so the hit parameter `t` is the camera Z
//! depth itself and ground-truth depth needs no conversion.

use super::math::{Mat3, Vec3};
use super::scene::{Primitive, Shape};

/// Hits closer than this (in units of `t`) are ignored, so a ray leaving a surface
/// does not hit that same surface again through rounding.
pub(crate) const T_MIN: f64 = 1e-9;

#[derive(Debug, Clone, Copy)]
pub(crate) struct Ray {
    pub origin: Vec3,
    pub dir: Vec3,
}

impl Ray {
    pub fn at(&self, t: f64) -> Vec3 {
        self.origin + self.dir * t
    }
}

/// A hit on a shape, in the shape's own frame.
#[derive(Debug, Clone, Copy)]
pub(crate) struct LocalHit {
    pub t: f64,
    pub normal: Vec3,
}

/// Roots of `a t² + b t + c = 0` in ascending order (a > 0), numerically stable.
fn quadratic_roots(a: f64, b: f64, c: f64) -> Option<(f64, f64)> {
    let disc = b * b - 4.0 * a * c;
    if disc < 0.0 {
        return None;
    }
    let q = -0.5 * (b + b.signum() * disc.sqrt());
    let (r0, r1) = if q == 0.0 { (0.0, 0.0) } else { (q / a, c / q) };
    Some((r0.min(r1), r0.max(r1)))
}

/// Keeps the nearer of two optional hits.
fn nearer(a: Option<LocalHit>, b: Option<LocalHit>) -> Option<LocalHit> {
    match (a, b) {
        (Some(x), Some(y)) => Some(if y.t < x.t { y } else { x }),
        (x, None) => x,
        (None, y) => y,
    }
}

fn component(v: Vec3, axis: usize) -> f64 {
    match axis {
        0 => v.x,
        1 => v.y,
        _ => v.z,
    }
}

fn unit_axis(axis: usize, sign: f64) -> Vec3 {
    match axis {
        0 => Vec3::new(sign, 0.0, 0.0),
        1 => Vec3::new(0.0, sign, 0.0),
        _ => Vec3::new(0.0, 0.0, sign),
    }
}

/// Slab test against the box `[-h, h]`; from inside, the exit face is returned.
fn intersect_box(o: Vec3, d: Vec3, h: Vec3, t_max: f64) -> Option<LocalHit> {
    let (mut t_near, mut t_far) = (f64::NEG_INFINITY, f64::INFINITY);
    let (mut near_axis, mut far_axis) = (0, 0);
    for axis in 0..3 {
        let (oc, dc, hc) = (component(o, axis), component(d, axis), component(h, axis));
        if dc == 0.0 {
            if oc.abs() > hc {
                return None;
            }
            continue;
        }
        let (t0, t1) = ((-hc - oc) / dc, (hc - oc) / dc);
        let (lo, hi) = (t0.min(t1), t0.max(t1));
        if lo > t_near {
            t_near = lo;
            near_axis = axis;
        }
        if hi < t_far {
            t_far = hi;
            far_axis = axis;
        }
    }
    if t_near > t_far {
        return None;
    }
    let (t, axis, outward) = if t_near > T_MIN {
        (t_near, near_axis, -1.0)
    } else {
        (t_far, far_axis, 1.0)
    };
    (t > T_MIN && t < t_max).then(|| LocalHit {
        t,
        normal: unit_axis(axis, outward * component(d, axis).signum()),
    })
}

fn intersect_cylinder(
    o: Vec3,
    d: Vec3,
    radius: f64,
    half_height: f64,
    t_max: f64,
) -> Option<LocalHit> {
    let in_range = |t: f64| t > T_MIN && t < t_max;
    let side = vertical_cylinder_roots(o, d, radius)
        .and_then(|(t0, t1)| {
            [t0, t1]
                .into_iter()
                .find(|&t| in_range(t) && (o.y + t * d.y).abs() <= half_height)
        })
        .map(|t| {
            let p = o + d * t;
            LocalHit {
                t,
                normal: Vec3::new(p.x / radius, 0.0, p.z / radius),
            }
        });
    let caps = if d.y != 0.0 {
        [half_height, -half_height]
            .into_iter()
            .filter_map(|cap_y| {
                let t = (cap_y - o.y) / d.y;
                let (px, pz) = (o.x + t * d.x, o.z + t * d.z);
                (in_range(t) && px * px + pz * pz <= radius * radius).then(|| LocalHit {
                    t,
                    normal: Vec3::new(0.0, cap_y.signum(), 0.0),
                })
            })
            .reduce(|x, y| if y.t < x.t { y } else { x })
    } else {
        None
    };
    nearer(side, caps)
}

fn intersect_sphere(o: Vec3, d: Vec3, radius: f64, t_max: f64) -> Option<LocalHit> {
    let (t0, t1) = quadratic_roots(d.dot(d), 2.0 * o.dot(d), o.dot(o) - radius * radius)?;
    let t = [t0, t1].into_iter().find(|&t| t > T_MIN && t < t_max)?;
    Some(LocalHit {
        t,
        normal: (o + d * t) * (1.0 / radius),
    })
}

/// Ascending ray parameters where the ray meets the infinitely tall cylinder
/// x² + z² = r²; `None` when it misses or runs parallel to the axis.
fn vertical_cylinder_roots(o: Vec3, d: Vec3, radius: f64) -> Option<(f64, f64)> {
    let a = d.x * d.x + d.z * d.z;
    if a == 0.0 {
        return None;
    }
    quadratic_roots(
        a,
        2.0 * (o.x * d.x + o.z * d.z),
        o.x * o.x + o.z * o.z - radius * radius,
    )
}

/// Nearest `t > T_MIN` where the ray meets the background wall, the infinitely tall
/// cylinder of radius `radius` around the landmark axis.
pub(crate) fn wall_hit(ray: &Ray, radius: f64) -> Option<f64> {
    let (t0, t1) = vertical_cylinder_roots(ray.origin, ray.dir, radius)?;
    [t0, t1].into_iter().find(|&t| t > T_MIN)
}

/// A primitive with the per-ray work hoisted out: inverse rotation and a bounding
/// sphere for cheap rejection.
#[derive(Debug, Clone, Copy)]
pub(crate) struct PreparedPrimitive<'a> {
    pub primitive: &'a Primitive,
    world_to_local: Mat3,
    bound_radius: f64,
    bound_radius_sq: f64,
}

/// A hit on a prepared primitive: world-frame normal and the object-frame point
/// (where textures are evaluated).
#[derive(Debug, Clone, Copy)]
pub(crate) struct PrimitiveHit {
    pub t: f64,
    pub normal: Vec3,
    pub local_point: Vec3,
}

impl<'a> PreparedPrimitive<'a> {
    pub fn new(primitive: &'a Primitive) -> PreparedPrimitive<'a> {
        let h = primitive.shape.local_half_extents();
        let bound_radius = match primitive.shape {
            Shape::Sphere { radius } => radius,
            _ => h.length(),
        };
        PreparedPrimitive {
            primitive,
            world_to_local: primitive.pose.rotation.transpose(),
            bound_radius,
            bound_radius_sq: bound_radius * bound_radius,
        }
    }

    /// Radius of a sphere about the pose position that encloses the shape.
    pub fn bound_radius(&self) -> f64 {
        self.bound_radius
    }

    /// Nearest hit with `T_MIN < t < t_max`.
    pub fn intersect(&self, ray: &Ray, t_max: f64) -> Option<PrimitiveHit> {
        let to_centre = self.primitive.pose.position - ray.origin;
        let dd = ray.dir.dot(ray.dir);
        let along = to_centre.dot(ray.dir);
        // Squared distance from the centre to the ray's line, times |d|² (no division).
        if to_centre.dot(to_centre) * dd - along * along > self.bound_radius_sq * dd {
            return None;
        }
        let o = self.world_to_local.mul_vec(-to_centre);
        let d = self.world_to_local.mul_vec(ray.dir);
        let hit = match self.primitive.shape {
            Shape::Box { half_extents } => intersect_box(o, d, half_extents, t_max),
            Shape::Cylinder {
                radius,
                half_height,
            } => intersect_cylinder(o, d, radius, half_height, t_max),
            Shape::Sphere { radius } => intersect_sphere(o, d, radius, t_max),
        }?;
        Some(PrimitiveHit {
            t: hit.t,
            normal: self.primitive.pose.rotation.mul_vec(hit.normal),
            local_point: o + d * hit.t,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::material::{Material, Rgb};

    fn ray(origin: Vec3, dir: Vec3) -> Ray {
        Ray { origin, dir }
    }

    fn grey() -> Material {
        Material::new(Rgb::grey(0.5))
    }

    #[test]
    fn box_hit_from_outside_and_inside() {
        let b = Primitive::cuboid(Vec3::new(2.0, 2.0, 2.0), Vec3::ZERO, grey());
        let p = PreparedPrimitive::new(&b);
        let hit = p
            .intersect(
                &ray(Vec3::new(0.0, 0.0, 5.0), Vec3::new(0.0, 0.0, -2.0)),
                f64::INFINITY,
            )
            .unwrap();
        assert!((hit.t - 2.0).abs() < 1e-12);
        assert_eq!(hit.normal, Vec3::Z);
        let inside = p
            .intersect(&ray(Vec3::ZERO, Vec3::X), f64::INFINITY)
            .unwrap();
        assert!((inside.t - 1.0).abs() < 1e-12);
        assert_eq!(inside.normal, Vec3::X);
    }

    #[test]
    fn rotated_box_uses_its_own_frame() {
        let b = Primitive::cuboid(Vec3::new(2.0, 1.0, 0.2), Vec3::ZERO, grey())
            .with_yaw(std::f64::consts::FRAC_PI_2);
        let p = PreparedPrimitive::new(&b);
        // After a quarter turn the long side lies along z: a ray down x meets the thin side.
        let hit = p
            .intersect(&ray(Vec3::new(5.0, 0.0, 0.0), -Vec3::X), f64::INFINITY)
            .unwrap();
        assert!((hit.t - 4.9).abs() < 1e-9, "t = {}", hit.t);
        assert!((hit.normal - Vec3::X).length() < 1e-12);
    }

    #[test]
    fn cylinder_side_and_cap() {
        let c = Primitive::cylinder(0.5, 2.0, Vec3::new(0.0, 1.0, 0.0), grey());
        let p = PreparedPrimitive::new(&c);
        let side = p
            .intersect(&ray(Vec3::new(3.0, 1.0, 0.0), -Vec3::X), f64::INFINITY)
            .unwrap();
        assert!((side.t - 2.5).abs() < 1e-12);
        assert!((side.normal - Vec3::X).length() < 1e-12);
        let cap = p
            .intersect(&ray(Vec3::new(0.1, 5.0, 0.0), -Vec3::Y), f64::INFINITY)
            .unwrap();
        assert!((cap.t - 3.0).abs() < 1e-12);
        assert_eq!(cap.normal, Vec3::Y);
        assert!(p
            .intersect(&ray(Vec3::new(3.0, 2.5, 0.0), -Vec3::X), f64::INFINITY)
            .is_none());
    }

    #[test]
    fn sphere_hit_respects_t_max() {
        let s = Primitive::sphere(1.0, Vec3::new(0.0, 0.0, -4.0), grey());
        let p = PreparedPrimitive::new(&s);
        let r = ray(Vec3::ZERO, Vec3::new(0.0, 0.0, -1.0));
        let hit = p.intersect(&r, f64::INFINITY).unwrap();
        assert!((hit.t - 3.0).abs() < 1e-12);
        assert!(p.intersect(&r, 2.5).is_none());
    }
}
