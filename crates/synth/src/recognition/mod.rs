//! Recognition benchmark on rendered multi-view data (issue 4).
//!
//! Hard on purpose: every catalogue landmark (lookalike families included) is
//! enrolled from four views (0°, 90°, 180°, 270°) by one robot at one site, fused
//! with [`fuse`] using the known azimuths as yaws, and queried from all round
//! (including the azimuths between enrolled views) by *another* robot — other focal
//! length, distance, mast height, sensor gain and colour cast — at *another* site
//! under other light. One object is also enrolled a second time at a third site as
//! its own entry (a registry that has not merged them yet): a query of that object
//! counts as correct when either of its entries is the top match.
//!
//! Each query runs as a top-k search with yaw ([`top_k`] over [`Prepared`]
//! entries, k = all entries) or, when the recipe has a [`TranslationSearch`], as a
//! search of yaw and query origin against every entry (the SPEC §6 yaw search at
//! the best origin offset); and, for the colour-histogram-only baseline, as a
//! ranking by the Bhattacharyya coefficient of the bin fractions (ρ with every
//! ψ = 1, mean over channels; it cannot give a yaw). Yaw errors are circular, in
//! degrees, against the query's true azimuth, over the queries whose top-1 match
//! is correct (and, separately, against the best-ranked correct entry for all).
//!
//! Frames are rendered once ([`Dataset::render`]) and any number of pipeline
//! recipes ([`Recipe`]) are evaluated on them ([`Dataset::evaluate`]). Depth comes
//! from a [`DepthSource`]: the renderer's ground truth for now, a stereo matcher
//! later. Pure: no I/O, deterministic.

use std::fmt;
use std::sync::Arc;

use super::fleet::CameraPreset;
use super::render::StereoFrame;
use super::scene::{LandmarkSpec, Site};
use super::{catalog, SynthError};
use spatiogram::SpatiogramError;
use vision::VisionError;

mod dataset;
mod evaluate;
mod recipe;
mod report;

pub use dataset::{Built, Dataset, FrameStats};
pub use evaluate::histogram_similarity;
pub use recipe::{Recipe, TranslationSearch};
pub use report::{ErrorStats, FrameSummary, MethodReport, QueryOutcome, Ranked, RecognitionReport};

/// Why a benchmark could not be built or run (a bad configuration, not a bad frame:
/// frames the pipeline rejects are counted as failures in the report).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BenchmarkError {
    #[error("{field}: {reason}")]
    Config { field: String, reason: String },
    #[error("rendering {what}: {source}")]
    Render { what: String, source: SynthError },
    #[error(transparent)]
    Vision(#[from] VisionError),
    #[error(transparent)]
    Spatiogram(#[from] SpatiogramError),
}

pub(crate) fn config_error(field: &str, reason: impl Into<String>) -> BenchmarkError {
    BenchmarkError::Config {
        field: field.to_owned(),
        reason: reason.into(),
    }
}

/// A stereo matcher (or any other depth estimator): left-image disparity in pixels
/// for a rendered frame, NaN or 0 where it has none.
pub type DisparityFn = Arc<dyn Fn(&StereoFrame) -> Vec<f32> + Send + Sync>;

/// Where the pipeline's depth comes from.
#[derive(Clone, Default)]
pub enum DepthSource {
    /// The renderer's ground-truth depth map (*default*).
    #[default]
    TrueDepth,
    /// The renderer's ground-truth disparity, through the pipeline's disparity path.
    TrueDisparity,
    /// Disparity computed from the rendered pair (e.g. the stereo matcher).
    Disparity(DisparityFn),
}

impl fmt::Debug for DepthSource {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            DepthSource::TrueDepth => "TrueDepth",
            DepthSource::TrueDisparity => "TrueDisparity",
            DepthSource::Disparity(_) => "Disparity(<fn>)",
        })
    }
}

/// A robot (camera preset) working at a site.
#[derive(Debug, Clone, PartialEq)]
pub struct Crew {
    pub preset: CameraPreset,
    pub site: Site,
}

/// The data set: who enrols, who queries, from where.
#[derive(Debug, Clone)]
pub struct BenchmarkConfig {
    pub landmarks: Vec<LandmarkSpec>,
    pub enrol: Crew,
    /// Azimuths of the enrolment views (degrees); also the fusion yaws.
    pub enrol_azimuths_deg: Vec<f64>,
    /// Enrol this landmark (by name) a second time, by this crew, as its own entry.
    pub second_site: Option<(String, Crew)>,
    pub query: Crew,
    /// Azimuths of the query views (degrees); the true yaw of each query.
    pub query_azimuths_deg: Vec<f64>,
    /// Render resolution relative to the presets' rigs ([`StereoRig::scaled`]).
    pub scale: f64,
    pub supersample: bool,
    pub shadows: bool,
    pub depth: DepthSource,
}

impl BenchmarkConfig {
    /// The full-size benchmark: all 16 catalogue landmarks enrolled by robot A at the
    /// meadow, `beacon_tower` also enrolled by robot A at the yard, queried by
    /// robot B at the quarry every 22.5° (16 views per landmark, half of them
    /// between enrolled views), full resolution, shadows on, ground-truth depth.
    pub fn standard() -> BenchmarkConfig {
        BenchmarkConfig {
            landmarks: catalog(),
            enrol: Crew {
                preset: CameraPreset::robot_a(),
                site: Site::meadow(),
            },
            enrol_azimuths_deg: vec![0.0, 90.0, 180.0, 270.0],
            second_site: Some((
                "beacon_tower".to_owned(),
                Crew {
                    preset: CameraPreset::robot_a(),
                    site: Site::yard(),
                },
            )),
            query: Crew {
                preset: CameraPreset::robot_b(),
                site: Site::quarry(),
            },
            query_azimuths_deg: (0..16).map(|i| 22.5 * f64::from(i)).collect(),
            scale: 1.0,
            supersample: false,
            shadows: true,
            depth: DepthSource::TrueDepth,
        }
    }

    /// The same data set at reduced size: `scale` resolution and queries every
    /// `query_step_deg` (for tests).
    pub fn reduced(scale: f64, query_step_deg: f64) -> BenchmarkConfig {
        let n = (360.0 / query_step_deg).round().max(1.0) as usize;
        BenchmarkConfig {
            scale,
            query_azimuths_deg: (0..n).map(|i| 360.0 * i as f64 / n as f64).collect(),
            ..BenchmarkConfig::standard()
        }
    }

    pub fn validate(&self) -> Result<(), BenchmarkError> {
        if self.landmarks.is_empty() {
            return Err(config_error("landmarks", "at least one landmark is needed"));
        }
        for (i, l) in self.landmarks.iter().enumerate() {
            if self.landmarks[..i].iter().any(|o| o.name == l.name) {
                return Err(config_error(
                    &format!("landmarks[{i}].name"),
                    format!("{:?} appears twice", l.name),
                ));
            }
        }
        for (field, azimuths) in [
            ("enrol_azimuths_deg", &self.enrol_azimuths_deg),
            ("query_azimuths_deg", &self.query_azimuths_deg),
        ] {
            if azimuths.is_empty() || azimuths.iter().any(|a| !a.is_finite()) {
                return Err(config_error(
                    field,
                    "must be a non-empty list of finite angles",
                ));
            }
        }
        if let Some((name, _)) = &self.second_site {
            if !self.landmarks.iter().any(|l| &l.name == name) {
                return Err(config_error(
                    "second_site",
                    format!("{name:?} is not one of the benchmark's landmarks"),
                ));
            }
        }
        if !(self.scale.is_finite() && self.scale > 0.0 && self.scale <= 4.0) {
            return Err(config_error("scale", "must be in (0, 4]"));
        }
        Ok(())
    }
}

/// One entry of the registry under test.
#[derive(Debug, Clone, PartialEq)]
pub struct EntryInfo {
    /// Index into the benchmark's landmarks.
    pub landmark: usize,
    /// `name@site`.
    pub label: String,
}
