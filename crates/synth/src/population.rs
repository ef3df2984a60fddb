//! A population of stored landmarks for benchmarks: random debris piles fused from
//! four views, each stored at several "sites" as perturbed copies — realistic
//! entries (overlapping palettes, lookalike copies), not uniform noise.

use rayon::prelude::*;

use super::cloud::{CloudObject, ViewSampling, DEBRIS_PALETTE};
use spatiogram::rng::SplitMix64;
use spatiogram::{
    fuse, Aspect, Bin, BuildParams, Channel, Component, FusionParams, Gaussian, Mixture, Spatiogram,
};

pub fn sampling(seed: u64) -> ViewSampling {
    ViewSampling {
        samples: 4000,
        seed,
        ..ViewSampling::default()
    }
}

/// A landmark fused from views at the given azimuths (degrees).
pub fn fused_views(object: &CloudObject, azimuths_deg: &[f64], seed: u64) -> Spatiogram {
    fused_views_with(object, azimuths_deg, seed, &BuildParams::default())
}

/// [`fused_views`] built with `build` (e.g. the service's recipe).
pub fn fused_views_with(
    object: &CloudObject,
    azimuths_deg: &[f64],
    seed: u64,
    build: &BuildParams,
) -> Spatiogram {
    let views: Vec<(Spatiogram, f64)> = azimuths_deg
        .iter()
        .enumerate()
        .map(|(i, &deg)| {
            let view = object.view(deg.to_radians(), &sampling(seed * 31 + i as u64));
            (
                view.spatiogram(build).expect("synthetic views are valid"),
                deg.to_radians(),
            )
        })
        .collect();
    let aspects: Vec<Aspect> = views
        .iter()
        .map(|(s, y)| Aspect {
            spatiogram: s,
            yaw: *y,
            anchored: false,
        })
        .collect();
    fuse(&aspects, &FusionParams::default()).expect("views of one scheme fuse")
}

/// The same landmark stored at another site: means moved by up to ±3 cm, spreads
/// scaled by 0.8–1.25, bin fractions by 0.7–1.3.
pub fn perturbed(base: &Spatiogram, seed: u64) -> Spatiogram {
    let mut rng = SplitMix64::new(SplitMix64::mix(seed));
    let channels = base
        .channels()
        .iter()
        .map(|c| {
            let bins: Vec<(u16, f64, Mixture)> = c
                .bins()
                .iter()
                .map(|b| {
                    let comps = b
                        .mixture()
                        .components()
                        .iter()
                        .map(|comp| {
                            let k = rng.range(0.8, 1.25);
                            let cov = comp.gaussian.cov_upper().map(|v| v * k);
                            let mean = comp
                                .gaussian
                                .mean_array()
                                .map(|v| v + rng.range(-0.03, 0.03));
                            Component {
                                weight: comp.weight,
                                gaussian: Gaussian::new(mean, cov)
                                    .expect("a scaled SPD matrix is SPD"),
                            }
                        })
                        .collect();
                    (
                        b.index(),
                        b.n() * rng.range(0.7, 1.3),
                        Mixture::new(comps).expect("weights unchanged"),
                    )
                })
                .collect();
            let total: f64 = bins.iter().map(|b| b.1).sum();
            Channel::new(
                bins.into_iter()
                    .map(|(i, n, m)| Bin::new(i, n / total, m).expect("valid bin"))
                    .collect(),
            )
            .expect("fractions renormalised")
        })
        .collect();
    Spatiogram::new(base.scheme().clone(), base.points(), channels)
        .expect("same structure as the base")
}

/// `bases` random objects and `copies` perturbed stored entries of each
/// (entry `b * copies + k` is copy `k` of object `b`).
pub fn population(bases: usize, copies: usize) -> (Vec<CloudObject>, Vec<Spatiogram>) {
    population_with(bases, copies, &BuildParams::default())
}

/// [`population`] built with `build` (e.g. the service's recipe).
pub fn population_with(
    bases: usize,
    copies: usize,
    build: &BuildParams,
) -> (Vec<CloudObject>, Vec<Spatiogram>) {
    let objects: Vec<CloudObject> = (0..bases as u64)
        .map(|i| CloudObject::random(i, &DEBRIS_PALETTE))
        .collect();
    let entries = objects
        .par_iter()
        .enumerate()
        .flat_map_iter(|(i, o)| {
            let base = fused_views_with(o, &[0.0, 90.0, 180.0, 270.0], i as u64, build);
            (0..copies).map(move |k| perturbed(&base, (i * copies + k) as u64))
        })
        .collect();
    (objects, entries)
}

/// A query: a new view of `object` from `azimuth_deg`, sampled differently and
/// under dimmer light than the enrolment.
pub fn query_view(object: &CloudObject, azimuth_deg: f64, seed: u64) -> Spatiogram {
    query_view_with(object, azimuth_deg, seed, &BuildParams::default())
}

/// [`query_view`] built with `build`.
pub fn query_view_with(
    object: &CloudObject,
    azimuth_deg: f64,
    seed: u64,
    build: &BuildParams,
) -> Spatiogram {
    let s = ViewSampling {
        gain: 0.8,
        ..sampling(4242 + seed)
    };
    object
        .view(azimuth_deg.to_radians(), &s)
        .spatiogram(build)
        .expect("synthetic views are valid")
}
