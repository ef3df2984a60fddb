//! A catalogue of named landmarks, hard to tell apart on purpose.
//!
//! Families of lookalikes share `LandmarkSpec::family`: the same parts re-stacked,
//! one part recoloured, or mirror images. Mirror pairs are built to be chiral (no
//! yaw turns one into the other), so a recogniser must really see the arrangement.
//! Every landmark is asymmetric about its vertical axis so its yaw is recoverable.

use super::material::{Axis, Material, Rgb, Texture};
use super::math::{Mat3, Vec3};
use super::scene::{LandmarkSpec, Primitive};

/// Linear reflectances of the catalogue's palette.
pub mod palette {
    use super::Rgb;
    pub const RED: Rgb = Rgb::new(0.72, 0.10, 0.08);
    pub const ORANGE: Rgb = Rgb::new(0.88, 0.42, 0.08);
    pub const YELLOW: Rgb = Rgb::new(0.86, 0.74, 0.16);
    pub const GREEN: Rgb = Rgb::new(0.16, 0.52, 0.20);
    pub const BLUE: Rgb = Rgb::new(0.12, 0.24, 0.72);
    pub const TEAL: Rgb = Rgb::new(0.10, 0.52, 0.55);
    pub const PURPLE: Rgb = Rgb::new(0.45, 0.16, 0.56);
    pub const WHITE: Rgb = Rgb::new(0.86, 0.86, 0.83);
    pub const GREY: Rgb = Rgb::new(0.46, 0.46, 0.47);
    pub const CHARCOAL: Rgb = Rgb::new(0.10, 0.10, 0.11);
    pub const BROWN: Rgb = Rgb::new(0.46, 0.28, 0.14);
    pub const STONE: Rgb = Rgb::new(0.56, 0.52, 0.46);
}
use palette::*;

fn painted(colour: Rgb) -> Material {
    Material::new(colour).with_grain(0.2)
}

fn wood(colour: Rgb) -> Material {
    Material::new(colour).with_texture(Texture::Stripes {
        period: 0.07,
        axis: Axis::Y,
        contrast: 0.12,
    })
}

fn stone(colour: Rgb, seed: u64) -> Material {
    Material::new(colour)
        .with_texture(Texture::Noise {
            cell: 0.09,
            contrast: 0.25,
        })
        .with_seed(seed)
}

fn banded(colour: Rgb) -> Material {
    Material::new(colour).with_texture(Texture::Stripes {
        period: 0.16,
        axis: Axis::Y,
        contrast: 0.18,
    })
}

fn tiled(colour: Rgb) -> Material {
    Material::new(colour).with_texture(Texture::Checker {
        cell: 0.12,
        contrast: 0.22,
    })
}

/// A box of size (sx, sy, sz) whose base centre is at (x, base_y, z).
fn block(size: (f64, f64, f64), base: (f64, f64, f64), material: Material) -> Primitive {
    let (sx, sy, sz) = size;
    let (x, y, z) = base;
    Primitive::cuboid(
        Vec3::new(sx, sy, sz),
        Vec3::new(x, y + sy * 0.5, z),
        material,
    )
}

/// A vertical cylinder whose base centre is at (x, base_y, z).
fn drum(radius: f64, height: f64, base: (f64, f64, f64), material: Material) -> Primitive {
    let (x, y, z) = base;
    Primitive::cylinder(radius, height, Vec3::new(x, y + height * 0.5, z), material)
}

/// A sphere resting on the surface at `base_y`, sunk 10 % of its radius so that it
/// touches that surface over a small area rather than a single point.
fn ball(radius: f64, base: (f64, f64, f64), material: Material) -> Primitive {
    let (x, y, z) = base;
    Primitive::sphere(radius, Vec3::new(x, y + 0.9 * radius, z), material)
}

/// Mirror image through the plane x = 0. For M = diag(−1, 1, 1) the reflected pose is
/// `M·R·M`, a proper rotation, since the shapes themselves are mirror-symmetric.
fn mirrored(parts: &[Primitive]) -> Vec<Primitive> {
    let m = Mat3 {
        rows: [[-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
    };
    parts
        .iter()
        .map(|p| {
            let mut q = *p;
            q.pose.position.x = -q.pose.position.x;
            q.pose.rotation = m.mul(&p.pose.rotation).mul(&m);
            q
        })
        .collect()
}

fn spec(name: &str, family: &str, description: &str, primitives: Vec<Primitive>) -> LandmarkSpec {
    LandmarkSpec {
        name: name.to_owned(),
        family: family.to_owned(),
        description: description.to_owned(),
        primitives,
    }
}

/// Beacon: stone plinth, post and ball, with a flag on the post's +x side.
fn beacon(post_colour: Rgb, post_first: bool) -> Vec<Primitive> {
    let (plinth_h, post_h) = (0.35, 0.6);
    let (plinth_y, post_y) = if post_first {
        (post_h, 0.0)
    } else {
        (0.0, plinth_h)
    };
    let top = plinth_h + post_h;
    vec![
        block((0.5, plinth_h, 0.5), (0.0, plinth_y, 0.0), stone(STONE, 1)),
        drum(0.15, post_h, (0.0, post_y, 0.0), banded(post_colour)),
        ball(0.16, (0.0, top, 0.0), painted(YELLOW)),
        block((0.22, 0.14, 0.04), (0.26, top - 0.24, 0.0), painted(ORANGE)),
    ]
}

/// Bench: plank, tall block at −x with a handle toward +z, ball at +x toward +z.
fn bench() -> Vec<Primitive> {
    vec![
        block((1.2, 0.35, 0.4), (0.0, 0.0, 0.0), wood(BROWN)),
        block((0.35, 0.8, 0.4), (-0.425, 0.35, 0.0), painted(GREEN)),
        block((0.12, 0.1, 0.18), (-0.425, 0.85, 0.29), painted(BLUE)),
        ball(0.14, (0.38, 0.35, 0.08), painted(YELLOW)),
    ]
}

/// Pillars: slab, short pillar with a ball at −x, tall pillar of `tall_colour` at +x.
fn pillars(tall_colour: Rgb) -> Vec<Primitive> {
    vec![
        block((0.9, 0.15, 0.45), (0.0, 0.0, 0.0), stone(GREY, 2)),
        drum(0.12, 1.0, (-0.25, 0.15, 0.0), banded(BLUE)),
        ball(0.13, (-0.25, 1.15, 0.0), painted(WHITE)),
        drum(0.12, 1.5, (0.25, 0.15, 0.05), banded(tall_colour)),
    ]
}

/// Totem: four drums alternating two colours bottom-up, a beak toward +z on top, a
/// side fin toward +x on the second drum.
fn totem(first: Rgb, second: Rgb) -> Vec<Primitive> {
    let (radius, h) = (0.2, 0.3);
    let mut parts: Vec<Primitive> = (0..4)
        .map(|i| {
            let colour = if i % 2 == 0 { first } else { second };
            drum(radius, h, (0.0, i as f64 * h, 0.0), painted(colour))
        })
        .collect();
    parts.push(block(
        (0.1, 0.08, 0.22),
        (0.0, 3.5 * h, 0.25),
        painted(CHARCOAL),
    ));
    parts.push(block(
        (0.16, 0.2, 0.05),
        (0.26, 1.25 * h, 0.0),
        painted(CHARCOAL),
    ));
    parts
}

/// Cairn: three stone slabs stacked in the given order (by index into the set
/// large/medium/small), then a capstone ball.
fn cairn(order: [usize; 3]) -> Vec<Primitive> {
    let slabs = [
        ((0.7, 0.3, 0.6), 0.2, (0.0, 0.0)),
        ((0.5, 0.28, 0.42), -0.45, (0.06, -0.04)),
        ((0.32, 0.24, 0.3), 0.75, (-0.07, 0.05)),
    ];
    let mut parts = Vec::new();
    let mut top = 0.0;
    for (level, &i) in order.iter().enumerate() {
        let (size, yaw, (x, z)) = slabs[i];
        let material = stone(if i == 1 { BROWN } else { STONE }, 10 + i as u64);
        parts.push(block(size, (x, top, z), material).with_yaw(yaw));
        top += size.1;
        if level == 2 {
            parts.push(ball(0.12, (x + 0.04, top, z - 0.03), stone(GREY, 13)));
        }
    }
    parts
}

/// Signpost: pole on a base, upper sign toward +x, lower sign toward −x turned 30°.
fn signpost() -> Vec<Primitive> {
    vec![
        block((0.35, 0.12, 0.35), (0.0, 0.0, 0.0), stone(GREY, 3)),
        drum(0.05, 1.8, (0.0, 0.12, 0.0), painted(CHARCOAL)),
        block((0.6, 0.25, 0.04), (0.3, 1.45, 0.06), painted(WHITE)),
        block((0.45, 0.2, 0.04), (-0.2, 1.1, 0.1), painted(ORANGE)).with_yaw(0.52),
    ]
}

fn snowman() -> Vec<Primitive> {
    let (r1, r2, r3) = (0.32, 0.24, 0.17);
    let (y2, y3) = (1.8 * r1, 1.8 * r1 + 1.8 * r2);
    let snow = Material::new(WHITE).with_grain(0.3);
    let arm_rotation = Mat3::rotation_z(0.5);
    vec![
        ball(r1, (0.0, 0.0, 0.0), snow),
        ball(r2, (0.0, y2, 0.0), snow),
        ball(r3, (0.0, y3, 0.0), snow),
        Primitive::sphere(
            0.045,
            Vec3::new(0.0, y3 + 0.9 * r3, r3 * 0.95),
            painted(ORANGE),
        ),
        drum(0.13, 0.16, (0.0, y3 + 1.65 * r3, 0.0), painted(CHARCOAL)),
        Primitive::cuboid(
            Vec3::new(0.4, 0.03, 0.03),
            Vec3::new(r2 + 0.12, y2 + r2 * 1.05, 0.0),
            wood(BROWN),
        )
        .with_rotation(arm_rotation),
    ]
}

fn kiosk() -> Vec<Primitive> {
    vec![
        block((0.9, 1.6, 0.7), (0.0, 0.0, 0.0), tiled(YELLOW)),
        block((1.0, 0.08, 0.35), (0.0, 1.3, 0.5), painted(BLUE)),
        drum(0.18, 0.6, (0.72, 0.0, 0.15), banded(RED)),
    ]
}

fn barrels() -> Vec<Primitive> {
    let (radius, length) = (0.26, 0.8);
    // A quarter turn about z lays the cylinder's axis along x.
    let lying = Primitive::cylinder(radius, length, Vec3::new(0.1, radius, 0.45), banded(PURPLE))
        .with_rotation(Mat3::rotation_z(std::f64::consts::FRAC_PI_2));
    vec![
        drum(radius, length, (-0.3, 0.0, -0.1), banded(GREEN)),
        drum(radius, length, (0.28, 0.0, -0.15), banded(GREEN)),
        lying,
    ]
}

/// All catalogue landmarks (16), in a fixed order.
pub fn catalog() -> Vec<LandmarkSpec> {
    vec![
        spec(
            "beacon_tower",
            "beacon",
            "stone plinth, red post, yellow ball, orange flag",
            beacon(RED, false),
        ),
        spec(
            "beacon_tower_restacked",
            "beacon",
            "beacon_tower's parts with the post under the plinth",
            beacon(RED, true),
        ),
        spec(
            "beacon_tower_blue",
            "beacon",
            "beacon_tower with a blue post",
            beacon(BLUE, false),
        ),
        spec(
            "bench",
            "bench",
            "wooden plank, green block at one end, yellow ball at the other",
            bench(),
        ),
        spec(
            "bench_mirrored",
            "bench",
            "mirror image of bench (chiral: no turn maps one onto the other)",
            mirrored(&bench()),
        ),
        spec(
            "twin_pillars",
            "pillars",
            "slab with a short blue pillar and ball and a tall blue pillar",
            pillars(BLUE),
        ),
        spec(
            "twin_pillars_teal",
            "pillars",
            "twin_pillars with the tall pillar teal",
            pillars(TEAL),
        ),
        spec(
            "totem_red_white",
            "totem",
            "four drums red/white/red/white from the ground, black beak and fin",
            totem(RED, WHITE),
        ),
        spec(
            "totem_white_red",
            "totem",
            "totem_red_white with the colour order swapped",
            totem(WHITE, RED),
        ),
        spec(
            "cairn",
            "cairn",
            "three turned stone slabs large/medium/small and a capstone",
            cairn([0, 1, 2]),
        ),
        spec(
            "cairn_restacked",
            "cairn",
            "cairn's slabs stacked large/small/medium",
            cairn([0, 2, 1]),
        ),
        spec(
            "signpost",
            "signpost",
            "pole with a white sign to one side and a turned orange sign to the other",
            signpost(),
        ),
        spec(
            "signpost_mirrored",
            "signpost",
            "mirror image of signpost (chiral)",
            mirrored(&signpost()),
        ),
        spec(
            "snowman",
            "snowman",
            "three white balls, orange nose, black hat, one stick arm",
            snowman(),
        ),
        spec(
            "kiosk",
            "kiosk",
            "tall yellow tiled booth with a blue awning and a red bin beside it",
            kiosk(),
        ),
        spec(
            "barrels",
            "barrels",
            "two upright green barrels and a purple one lying in front",
            barrels(),
        ),
    ]
}

/// The catalogue landmark called `name`.
pub fn landmark(name: &str) -> Option<LandmarkSpec> {
    catalog().into_iter().find(|l| l.name == name)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashSet;

    #[test]
    fn catalog_has_unique_valid_grounded_landmarks_of_the_right_size() {
        let all = catalog();
        assert!(all.len() >= 12);
        let names: HashSet<_> = all.iter().map(|l| l.name.as_str()).collect();
        assert_eq!(names.len(), all.len(), "names must be unique");
        for l in &all {
            for (i, p) in l.primitives.iter().enumerate() {
                p.validate(&format!("{}[{i}]", l.name))
                    .unwrap_or_else(|e| panic!("{e}"));
            }
            let (lo, hi) = l.bounds().expect("landmark has parts");
            assert!(
                lo.y.abs() < 0.05,
                "{} should stand on the ground: {lo:?}",
                l.name
            );
            let extent = hi - lo;
            let largest = extent.x.max(extent.y).max(extent.z);
            assert!((0.5..=2.0).contains(&largest), "{}: size {largest}", l.name);
            // Centred on the vertical axis, so cameras aimed at the axis frame it.
            assert!(
                (lo.x + hi.x).abs() < 0.5 && (lo.z + hi.z).abs() < 0.5,
                "{}",
                l.name
            );
        }
    }

    #[test]
    fn every_family_has_lookalikes_except_the_singletons() {
        let all = catalog();
        let families: HashSet<_> = all.iter().map(|l| l.family.as_str()).collect();
        let with_lookalikes = families
            .iter()
            .filter(|f| all.iter().filter(|l| l.family == **f).count() > 1)
            .count();
        assert!(with_lookalikes >= 6);
    }

    #[test]
    fn mirror_images_are_not_yaw_turns_of_each_other() {
        // Compare sorted part centres under every yaw in 1° steps: some part must
        // always be at least 5 cm away from its counterpart.
        for (a, b) in [
            ("bench", "bench_mirrored"),
            ("signpost", "signpost_mirrored"),
        ] {
            let (a, b) = (landmark(a).unwrap(), landmark(b).unwrap());
            for deg in 0..360 {
                let r = Mat3::rotation_y(f64::from(deg).to_radians());
                let worst = a
                    .primitives
                    .iter()
                    .zip(&b.primitives)
                    .map(|(p, q)| (r.mul_vec(p.pose.position) - q.pose.position).length())
                    .fold(0.0, f64::max);
                assert!(
                    worst > 0.05,
                    "{} equals {} turned by {deg}°",
                    a.name,
                    b.name
                );
            }
        }
    }
}
