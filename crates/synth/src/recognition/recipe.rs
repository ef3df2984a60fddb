//! Recipes: every choice from frame to ranking, with the paper's and the best
//! measured one as presets.

use super::dataset::Capture;
use super::{config_error, BenchmarkError};
use crate::math::Vec3;
use crate::SplitMix64;
use spatiogram::{
    FusionParams, OriginSearchParams, SimilarityParams, SpatiogramError, YawCue, YawSearchParams,
};
use vision::{GroundFilter, OriginMode, PipelineParams};

/// A pipeline recipe: everything from frame to ranking.
#[derive(Debug, Clone, PartialEq)]
pub struct Recipe {
    pub name: String,
    pub pipeline: PipelineParams,
    /// Drop points within this height of the ground, using each capture's camera
    /// height (the fleet presets know it); overrides `pipeline.ground`.
    pub ground_clearance_m: Option<f64>,
    pub fusion: FusionParams,
    pub similarity: SimilarityParams,
    pub yaw: YawSearchParams,
    /// Enrolment views put O on the landmark's axis as the enrolling robot knows it
    /// from its stations around the landmark (the same knowledge that gives the
    /// known azimuths): [`OriginMode::Known`] with the renderer's camera pose.
    /// Overrides `pipeline.origin` for enrolment views.
    pub enrol_origin_known: bool,
    /// With `enrol_origin_known`, the known axis is off by this much (σ of a
    /// Gaussian, metres, each horizontal axis of the camera frame, its own draw
    /// per view): the axis as a robot's map pose would place it, within its
    /// localisation error.
    pub enrol_axis_noise_m: f64,
    /// Diagnostic only: queries get the known axis too (an oracle no querying robot
    /// has), to measure what a perfect query origin would give.
    pub oracle_query_origin: bool,
    /// Search the query's origin over a horizontal grid as well as its yaw.
    pub translation: Option<TranslationSearch>,
    /// The channels the top match's yaw is estimated from (ranking uses all).
    pub yaw_cue: YawCue,
}

/// The search of the query's origin with its yaw (the core's
/// [`OriginSearchParams`]: a grid of horizontal offsets of the query's origin in
/// its view frame, each entry scoring its best over all of them).
pub type TranslationSearch = OriginSearchParams;

impl Recipe {
    /// The paper's recipe with the SPEC's defaults: window centre patch (median),
    /// origin on the front surface, 1 m slab, rgY32, m = 4 mixtures, `aspects`
    /// fusion, normalized ρ̂, mean over channels.
    pub fn paper() -> Recipe {
        Recipe {
            name: "paper".to_owned(),
            pipeline: PipelineParams::paper(),
            ground_clearance_m: None,
            fusion: FusionParams::default(),
            similarity: SimilarityParams::default(),
            yaw: YawSearchParams::default(),
            enrol_origin_known: false,
            enrol_axis_noise_m: 0.0,
            oracle_query_origin: false,
            translation: None,
            yaw_cue: YawCue::All,
        }
    }

    /// The improved pipeline (BENCHMARKS.md has the measurement of every step):
    /// ground filter (3 cm), slab anchored at the 5 % depth quantile of the window,
    /// O on the estimated axis (queries) or the known axis (enrolment), relative
    /// luma with 8 bins per channel (`rgYn8`), covariance floor σ₀ = 5 cm, and a
    /// search of the query origin over ±0.2 m across × ±0.4 m along the view
    /// ([`TranslationSearch::standard`]), ranked by the colour-weighted ρ̂
    /// ([`spatiogram::Measure::ColourWeighted`]). Everything else as in
    /// [`Recipe::paper`] (m = 4 k-means mixtures, `aspects` fusion).
    pub fn improved() -> Recipe {
        let service = vision::Recipe::Recognition;
        Recipe {
            name: "improved".to_owned(),
            pipeline: service.pipeline(),
            ground_clearance_m: service.ground_clearance_m(),
            enrol_origin_known: true,
            translation: service
                .query_origin_search()
                .then(TranslationSearch::standard),
            similarity: SimilarityParams {
                measure: service.measure(),
                ..SimilarityParams::default()
            },
            ..Recipe::paper()
        }
    }

    /// What the service does out of the box ([`vision::Recipe::Recognition`]):
    /// the improved pipeline without a known enrolment axis — the aspects are
    /// registered to each other instead — and the yaw from the chromaticity.
    pub fn service() -> Recipe {
        let service = vision::Recipe::Recognition;
        let mut r = Recipe::improved().named("service defaults");
        r.enrol_origin_known = false;
        r.fusion.registration = service.registration();
        r.yaw_cue = service.yaw_cue();
        r
    }

    /// The same recipe under another name.
    pub fn named(mut self, name: &str) -> Recipe {
        self.name = name.to_owned();
        self
    }

    pub fn validate(&self) -> Result<(), BenchmarkError> {
        self.pipeline.validate()?;
        self.fusion.validate()?;
        self.yaw.validate()?;
        if let Some(t) = &self.translation {
            t.validate().map_err(|e| match e {
                SpatiogramError::Invalid { field, reason } => {
                    config_error(&field.replacen("origin_search", "translation", 1), reason)
                }
                other => BenchmarkError::from(other),
            })?;
        }
        if let Some(c) = self.ground_clearance_m {
            if !(c.is_finite() && c >= 0.0) {
                return Err(config_error(
                    "ground_clearance_m",
                    "must be a finite number ≥ 0",
                ));
            }
        }
        Ok(())
    }

    pub(super) fn params_for(&self, capture: &Capture, enrol: bool) -> PipelineParams {
        let mut params = self.pipeline.clone();
        if (enrol && self.enrol_origin_known) || (!enrol && self.oracle_query_origin) {
            let mut axis = capture.camera_pose.inverse().transform_point(Vec3::ZERO);
            if enrol && self.enrol_axis_noise_m > 0.0 {
                // one deterministic draw per view, from where the view stands
                let seed = axis
                    .to_array()
                    .iter()
                    .fold(0u64, |h, v| SplitMix64::mix(h ^ v.to_bits()));
                let mut rng = SplitMix64::new(seed);
                axis.x += self.enrol_axis_noise_m * rng.next_normal();
                axis.z += self.enrol_axis_noise_m * rng.next_normal();
            }
            params.origin = OriginMode::Known {
                axis_camera: axis.to_array(),
            };
        }
        if let Some(clearance_m) = self.ground_clearance_m {
            params.ground = Some(GroundFilter {
                camera_height_m: capture.camera_height_m,
                clearance_m,
            });
        }
        params
    }
}
