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

use rayon::prelude::*;

use super::camera::StereoRig;
use super::catalog::catalog;
use super::fleet::CameraPreset;
use super::math::{RigidTransform, Vec3};
use super::render::{render_stereo, RenderOptions, StereoFrame};
use super::scene::{LandmarkSpec, Scene, Site};
use super::SynthError;
use spatiogram::orientation::circular_distance;
use spatiogram::{
    fuse, top_k, Aspect, CovarianceFloor, FusionParams, OriginSearch, OriginSearchParams, Prepared,
    Scheme, SimilarityParams, Spatiogram, SpatiogramError, TopKParams, YawSearchParams,
};
use vision::{
    landmark_spatiogram, CentreDepth, DepthInput, FrameInput, GroundFilter, OriginMode,
    PipelineParams, RgbImage, VisionError, Window,
};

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

fn config_error(field: &str, reason: impl Into<String>) -> BenchmarkError {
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

/// One rendered view, cropped to its window (the pipeline reads nothing outside).
#[derive(Debug, Clone)]
struct Capture {
    landmark: usize,
    azimuth_deg: f64,
    camera_height_m: f64,
    rig: StereoRig,
    pitch_rad: f64,
    /// The left camera's pose in the landmark frame.
    camera_pose: RigidTransform,
    /// Window in the full image.
    window: Window,
    left: Vec<u8>,
    depth: Vec<f32>,
    mask: Vec<bool>,
}

impl Capture {
    fn new(
        frame: &StereoFrame,
        landmark: usize,
        azimuth_deg: f64,
        camera_height_m: f64,
        depth: &DepthSource,
    ) -> Option<Capture> {
        let window = frame.window?;
        let map: Vec<f32> = match depth {
            DepthSource::TrueDepth => frame.depth.clone(),
            DepthSource::TrueDisparity => frame.disparity.clone(),
            DepthSource::Disparity(matcher) => matcher(frame),
        };
        let mut left = Vec::with_capacity(3 * (window.w * window.h) as usize);
        let mut crop_depth = Vec::with_capacity((window.w * window.h) as usize);
        let mut mask = Vec::with_capacity((window.w * window.h) as usize);
        for v in window.y..window.y + window.h {
            for u in window.x..window.x + window.w {
                let i = frame.index(u, v);
                left.extend_from_slice(&frame.left.data[3 * i..3 * i + 3]);
                crop_depth.push(map.get(i).copied().unwrap_or(f32::NAN));
                mask.push(frame.landmark_mask[i]);
            }
        }
        Some(Capture {
            landmark,
            azimuth_deg,
            camera_height_m,
            rig: frame.rig,
            pitch_rad: frame.pitch_rad,
            camera_pose: frame.camera_pose,
            window,
            left,
            depth: crop_depth,
            mask,
        })
    }

    /// Full-size image and depth map again (zeros / NaN outside the window).
    fn expand(&self) -> (RgbImage, Vec<f32>) {
        let (w, h) = (self.rig.width as usize, self.rig.height as usize);
        let mut data = vec![0u8; 3 * w * h];
        let mut depth = vec![f32::NAN; w * h];
        let ww = self.window.w as usize;
        for row in 0..self.window.h as usize {
            let v = self.window.y as usize + row;
            let dst = v * w + self.window.x as usize;
            data[3 * dst..3 * (dst + ww)]
                .copy_from_slice(&self.left[3 * row * ww..3 * (row + 1) * ww]);
            depth[dst..dst + ww].copy_from_slice(&self.depth[row * ww..(row + 1) * ww]);
        }
        (
            RgbImage {
                width: self.rig.width,
                height: self.rig.height,
                data,
            },
            depth,
        )
    }

    fn on_landmark(&self, u: u32, v: u32) -> bool {
        let (x, y) = (u - self.window.x, v - self.window.y);
        self.mask[(y * self.window.w + x) as usize]
    }
}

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
    /// Diagnostic only: queries get the known axis too (an oracle no querying robot
    /// has), to measure what a perfect query origin would give.
    pub oracle_query_origin: bool,
    /// Search the query's origin over a horizontal grid as well as its yaw.
    pub translation: Option<TranslationSearch>,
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
            pipeline: PipelineParams::default(),
            ground_clearance_m: None,
            fusion: FusionParams::default(),
            similarity: SimilarityParams::default(),
            yaw: YawSearchParams::default(),
            enrol_origin_known: false,
            oracle_query_origin: false,
            translation: None,
        }
    }

    /// The improved pipeline (BENCHMARKS.md has the measurement of every step):
    /// ground filter (3 cm), slab anchored at the 5 % depth quantile of the window,
    /// O on the estimated axis (queries) or the known axis (enrolment), relative
    /// luma with 8 bins per channel (`rgYn8`), covariance floor σ₀ = 5 cm, and a
    /// search of the query origin over ±0.2 m across × ±0.4 m along the view
    /// ([`TranslationSearch::standard`]). Everything else as in [`Recipe::paper`]
    /// (m = 4 k-means mixtures, `aspects` fusion, normalized ρ̂).
    pub fn improved() -> Recipe {
        let mut pipeline = PipelineParams {
            centre: CentreDepth::WindowQuantile { q: 0.05 },
            origin: OriginMode::Axis { depth_ratio: 1.0 },
            ..PipelineParams::default()
        };
        pipeline.build.scheme = Scheme::rgyn(8).expect("8 bins is a valid scheme");
        pipeline.build.floor = CovarianceFloor {
            sigma0: 0.05,
            ..CovarianceFloor::default()
        };
        Recipe {
            name: "improved".to_owned(),
            pipeline,
            ground_clearance_m: Some(0.03),
            enrol_origin_known: true,
            translation: Some(TranslationSearch::standard()),
            ..Recipe::paper()
        }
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

    fn params_for(&self, capture: &Capture, enrol: bool) -> PipelineParams {
        let mut params = self.pipeline.clone();
        if (enrol && self.enrol_origin_known) || (!enrol && self.oracle_query_origin) {
            let axis = capture.camera_pose.inverse().transform_point(Vec3::ZERO);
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

/// Rendered views of every landmark, ready to evaluate recipes on.
#[derive(Debug, Clone)]
pub struct Dataset {
    pub landmark_names: Vec<String>,
    pub entries: Vec<EntryInfo>,
    pub query_site: String,
    /// Enrolment views: (entry index, capture).
    enrol: Vec<(usize, Capture)>,
    queries: Vec<Capture>,
    depth_is_disparity: bool,
    /// Views in which the landmark was not visible (not enrolled / not queried).
    pub invisible: usize,
}

struct Job {
    entry: Option<usize>,
    landmark: usize,
    crew: usize,
    azimuth_deg: f64,
}

impl Dataset {
    /// Render every enrolment and query view of `config`.
    pub fn render(config: &BenchmarkConfig) -> Result<Dataset, BenchmarkError> {
        config.validate()?;
        let mut crews = vec![&config.enrol, &config.query];
        let mut entries: Vec<EntryInfo> = config
            .landmarks
            .iter()
            .enumerate()
            .map(|(i, l)| EntryInfo {
                landmark: i,
                label: format!("{}@{}", l.name, config.enrol.site.name),
            })
            .collect();
        let mut jobs: Vec<Job> = Vec::new();
        for (i, _) in config.landmarks.iter().enumerate() {
            for &a in &config.enrol_azimuths_deg {
                jobs.push(Job {
                    entry: Some(i),
                    landmark: i,
                    crew: 0,
                    azimuth_deg: a,
                });
            }
        }
        if let Some((name, crew)) = &config.second_site {
            let i = config
                .landmarks
                .iter()
                .position(|l| &l.name == name)
                .expect("validated");
            crews.push(crew);
            entries.push(EntryInfo {
                landmark: i,
                label: format!("{name}@{}", crew.site.name),
            });
            for &a in &config.enrol_azimuths_deg {
                jobs.push(Job {
                    entry: Some(entries.len() - 1),
                    landmark: i,
                    crew: 2,
                    azimuth_deg: a,
                });
            }
        }
        for (i, _) in config.landmarks.iter().enumerate() {
            for &a in &config.query_azimuths_deg {
                jobs.push(Job {
                    entry: None,
                    landmark: i,
                    crew: 1,
                    azimuth_deg: a,
                });
            }
        }
        let scenes: Vec<Vec<Scene>> = crews
            .iter()
            .map(|c| {
                config
                    .landmarks
                    .iter()
                    .map(|l| Scene::new(&c.site, l))
                    .collect()
            })
            .collect();
        let rendered: Vec<Result<Option<Capture>, BenchmarkError>> = jobs
            .par_iter()
            .map(|job| {
                let crew = crews[job.crew];
                let spec = &config.landmarks[job.landmark];
                let rig = crew.preset.rig.scaled(config.scale);
                let view = crew.preset.view_of(job.azimuth_deg.to_radians(), spec);
                let options = RenderOptions {
                    supersample: config.supersample,
                    shadows: config.shadows,
                    sensor: crew.preset.sensor,
                };
                let frame = render_stereo(&scenes[job.crew][job.landmark], &rig, &view, &options)
                    .map_err(|source| BenchmarkError::Render {
                    what: format!(
                        "{} by {} at {} from {}°",
                        spec.name, crew.preset.name, crew.site.name, job.azimuth_deg
                    ),
                    source,
                })?;
                Ok(Capture::new(
                    &frame,
                    job.landmark,
                    job.azimuth_deg,
                    crew.preset.height,
                    &config.depth,
                ))
            })
            .collect();
        let mut enrol = Vec::new();
        let mut queries = Vec::new();
        let mut invisible = 0;
        for (job, capture) in jobs.iter().zip(rendered) {
            match (capture?, job.entry) {
                (None, _) => invisible += 1,
                (Some(c), Some(e)) => enrol.push((e, c)),
                (Some(c), None) => queries.push(c),
            }
        }
        Ok(Dataset {
            landmark_names: config.landmarks.iter().map(|l| l.name.clone()).collect(),
            entries,
            query_site: config.query.site.name.clone(),
            enrol,
            queries,
            depth_is_disparity: !matches!(config.depth, DepthSource::TrueDepth),
            invisible,
        })
    }

    pub fn query_count(&self) -> usize {
        self.queries.len()
    }

    /// Frame → spatiogram for one capture, with diagnostics.
    fn run_pipeline(
        &self,
        capture: &Capture,
        recipe: &Recipe,
        enrol: bool,
    ) -> Option<(Spatiogram, FrameStats)> {
        let (left, depth) = capture.expand();
        let camera = capture.rig.camera();
        let input = FrameInput {
            left: &left,
            depth: if self.depth_is_disparity {
                DepthInput::Disparity(&depth)
            } else {
                DepthInput::Depth(&depth)
            },
            camera: &camera,
            window: capture.window,
            pitch_rad: capture.pitch_rad,
            roll_rad: 0.0,
        };
        let params = recipe.params_for(capture, enrol);
        let (spatiogram, points) = landmark_spatiogram(&input, &params).ok()?;
        let on = points
            .pixels
            .iter()
            .filter(|&&(u, v)| capture.on_landmark(u, v))
            .count();
        let [x, y, z] = points.origin_camera;
        let origin = capture.camera_pose.transform_point(Vec3::new(x, y, z));
        Some((
            spatiogram,
            FrameStats {
                points: points.report.kept,
                landmark_share: on as f64 / points.report.kept as f64,
                origin_offset_m: origin.x.hypot(origin.z),
                origin_height_m: origin.y,
            },
        ))
    }

    /// Run `recipe`'s pipeline and fusion on every view: the fused entries (`None`
    /// where every enrolment view was rejected) and the query spatiograms (`None`
    /// where the pipeline rejected the frame), in [`Dataset::entries`] and query
    /// order. For analyses beyond [`Dataset::evaluate`].
    pub fn build(&self, recipe: &Recipe) -> Result<Built, BenchmarkError> {
        recipe.validate()?;
        let enrolled: Vec<Option<(Spatiogram, FrameStats)>> = self
            .enrol
            .par_iter()
            .map(|(_, c)| self.run_pipeline(c, recipe, true))
            .collect();
        let mut enrol_failures = 0;
        let mut enrol_stats = Vec::new();
        let mut aspects: Vec<Vec<(&Spatiogram, f64)>> = vec![Vec::new(); self.entries.len()];
        for ((entry, capture), outcome) in self.enrol.iter().zip(&enrolled) {
            match outcome {
                Some((s, stats)) => {
                    aspects[*entry].push((s, capture.azimuth_deg.to_radians()));
                    enrol_stats.push(*stats);
                }
                None => enrol_failures += 1,
            }
        }
        let entries = aspects
            .iter()
            .map(|list| {
                if list.is_empty() {
                    return Ok(None);
                }
                let list: Vec<Aspect<'_>> = list
                    .iter()
                    .map(|&(spatiogram, yaw)| Aspect { spatiogram, yaw })
                    .collect();
                fuse(&list, &recipe.fusion).map(Some)
            })
            .collect::<Result<Vec<_>, SpatiogramError>>()?;
        let queries = self
            .queries
            .par_iter()
            .map(|c| self.run_pipeline(c, recipe, false))
            .collect();
        Ok(Built {
            entries,
            queries,
            enrol_failures,
            enrol_stats,
        })
    }

    /// The true landmark and azimuth (degrees) of each query, in query order.
    pub fn query_truth(&self) -> Vec<(usize, f64)> {
        self.queries
            .iter()
            .map(|c| (c.landmark, c.azimuth_deg))
            .collect()
    }

    /// Run `recipe` on every view: enrol, fuse, query; with the histogram baseline
    /// computed from the same spatiograms.
    pub fn evaluate(&self, recipe: &Recipe) -> Result<RecognitionReport, BenchmarkError> {
        let built = self.build(recipe)?;
        let fused: Vec<(usize, &Spatiogram)> = built
            .entries
            .iter()
            .enumerate()
            .filter_map(|(e, s)| s.as_ref().map(|s| (e, s)))
            .collect();
        let prepared: Vec<(usize, Prepared)> =
            fused.iter().map(|(e, s)| (*e, Prepared::new(s))).collect();
        let candidates: Vec<(usize, &Prepared)> = prepared.iter().map(|(e, p)| (*e, p)).collect();
        let params = TopKParams {
            k: candidates.len(),
            similarity: recipe.similarity,
            yaw: Some(recipe.yaw),
            min_similarity: None,
        };

        let outcomes: Vec<QueryOutcome> = self
            .queries
            .par_iter()
            .zip(&built.queries)
            .map(|(capture, built)| {
                let mut outcome = QueryOutcome {
                    landmark: capture.landmark,
                    azimuth_deg: capture.azimuth_deg,
                    stats: None,
                    ranking: Vec::new(),
                    histogram_ranking: Vec::new(),
                };
                let Some((spatiogram, stats)) = built else {
                    return Ok(outcome);
                };
                let stats = *stats;
                outcome.stats = Some(stats);
                outcome.ranking = rank_with_yaw(
                    spatiogram,
                    &candidates,
                    &params,
                    recipe.translation.as_ref(),
                )?;
                let mut histogram: Vec<Ranked> = fused
                    .iter()
                    .map(|(e, s)| Ranked {
                        entry: *e,
                        similarity: histogram_similarity(spatiogram, s),
                        yaw_deg: None,
                        offset_m: [0.0, 0.0],
                    })
                    .collect();
                histogram.sort_by(|a, b| {
                    b.similarity
                        .total_cmp(&a.similarity)
                        .then(a.entry.cmp(&b.entry))
                });
                outcome.histogram_ranking = histogram;
                Ok(outcome)
            })
            .collect::<Result<_, SpatiogramError>>()?;

        let query_stats: Vec<FrameStats> = outcomes.iter().filter_map(|o| o.stats).collect();
        let (enrol_failures, enrol_stats) = (built.enrol_failures, &built.enrol_stats);
        let spatiogram = self.summarise(&outcomes, |o| &o.ranking, "spatiogram");
        let histogram = self.summarise(&outcomes, |o| &o.histogram_ranking, "histogram");
        Ok(RecognitionReport {
            recipe: recipe.name.clone(),
            landmark_names: self.landmark_names.clone(),
            entries: self.entries.clone(),
            spatiogram,
            histogram,
            enrol_views: self.enrol.len(),
            enrol_failures,
            enrol_frames: FrameSummary::of(enrol_stats),
            query_frames: FrameSummary::of(&query_stats),
            outcomes,
        })
    }

    fn summarise(
        &self,
        outcomes: &[QueryOutcome],
        ranking: impl Fn(&QueryOutcome) -> &Vec<Ranked>,
        method: &str,
    ) -> MethodReport {
        let n = self.landmark_names.len();
        let mut confusion = vec![vec![0usize; n]; n];
        let mut correct_per_landmark = vec![0usize; n];
        let mut queries_per_landmark = vec![0usize; n];
        let (mut correct, mut failed) = (0, 0);
        let mut yaw_top1 = Vec::new();
        let mut yaw_all = Vec::new();
        let mut yaw_per_landmark: Vec<Vec<f64>> = vec![Vec::new(); n];
        for o in outcomes {
            queries_per_landmark[o.landmark] += 1;
            let ranked = ranking(o);
            let Some(top) = ranked.first() else {
                failed += 1;
                continue;
            };
            let predicted = self.entries[top.entry].landmark;
            confusion[o.landmark][predicted] += 1;
            let error = |r: &Ranked| {
                r.yaw_deg.map(|y| {
                    circular_distance(y.to_radians(), o.azimuth_deg.to_radians()).to_degrees()
                })
            };
            if predicted == o.landmark {
                correct += 1;
                correct_per_landmark[o.landmark] += 1;
                yaw_top1.extend(error(top));
                yaw_per_landmark[o.landmark].extend(error(top));
            }
            if let Some(best_true) = ranked
                .iter()
                .find(|r| self.entries[r.entry].landmark == o.landmark)
            {
                yaw_all.extend(error(best_true));
            }
        }
        MethodReport {
            method: method.to_owned(),
            queries: outcomes.len(),
            failed,
            correct,
            top1_accuracy: if outcomes.is_empty() {
                0.0
            } else {
                correct as f64 / outcomes.len() as f64
            },
            yaw_error_top1: ErrorStats::of(&yaw_top1),
            yaw_within_10deg: (!yaw_top1.is_empty()).then(|| {
                yaw_top1.iter().filter(|&&e| e <= 10.0).count() as f64 / yaw_top1.len() as f64
            }),
            yaw_error_all: ErrorStats::of(&yaw_all),
            yaw_median_per_landmark: yaw_per_landmark
                .iter()
                .map(|v| ErrorStats::of(v).map(|e| e.median))
                .collect(),
            confusion,
            correct_per_landmark,
            queries_per_landmark,
        }
    }
}

/// Every candidate ranked best first (ties by entry index). Without a translation
/// search this is [`top_k`] with yaw over all candidates; with one, each candidate
/// gets the origin-and-yaw search of [`OriginSearch::search`].
fn rank_with_yaw(
    query: &Spatiogram,
    candidates: &[(usize, &Prepared)],
    params: &TopKParams,
    translation: Option<&TranslationSearch>,
) -> Result<Vec<Ranked>, SpatiogramError> {
    let mut ranked = match (translation, params.yaw) {
        (Some(t), Some(yaw)) => {
            let search = OriginSearch::new(query, *t, yaw)?;
            candidates
                .iter()
                .map(|&(id, candidate)| {
                    let m = search.search(candidate, params.similarity)?;
                    Ok(Ranked {
                        entry: id,
                        similarity: m.estimate.best.similarity,
                        yaw_deg: Some(m.estimate.best.yaw_deg()),
                        offset_m: m.offset_m,
                    })
                })
                .collect::<Result<Vec<_>, SpatiogramError>>()?
        }
        _ => {
            let (matches, _) = top_k(&Prepared::new(query), candidates, params)?;
            matches
                .into_iter()
                .map(|m| Ranked {
                    entry: m.id,
                    similarity: m.similarity,
                    yaw_deg: m.yaw.map(|y| y.best.yaw_deg()),
                    offset_m: [0.0, 0.0],
                })
                .collect()
        }
    };
    ranked.sort_by(|a, b| {
        b.similarity
            .total_cmp(&a.similarity)
            .then(a.entry.cmp(&b.entry))
    });
    Ok(ranked)
}

/// Spatiograms of one recipe on a [`Dataset`] (see [`Dataset::build`]).
#[derive(Debug, Clone)]
pub struct Built {
    pub entries: Vec<Option<Spatiogram>>,
    pub queries: Vec<Option<(Spatiogram, FrameStats)>>,
    pub enrol_failures: usize,
    pub enrol_stats: Vec<FrameStats>,
}

/// The colour-histogram-only similarity: per channel the Bhattacharyya coefficient
/// `Σ_b √(n_b n'_b)` of the bin fractions (ρ with every ψ = 1), mean over channels.
/// Rotation invariant, so it has no yaw.
pub fn histogram_similarity(a: &Spatiogram, b: &Spatiogram) -> f64 {
    let channels = a.channels().len().min(b.channels().len());
    if channels == 0 {
        return 0.0;
    }
    let mut total = 0.0;
    for (ca, cb) in a.channels().iter().zip(b.channels()) {
        let (mut i, mut j) = (0, 0);
        let (ba, bb) = (ca.bins(), cb.bins());
        while i < ba.len() && j < bb.len() {
            match ba[i].index().cmp(&bb[j].index()) {
                std::cmp::Ordering::Less => i += 1,
                std::cmp::Ordering::Greater => j += 1,
                std::cmp::Ordering::Equal => {
                    total += (ba[i].n() * bb[j].n()).sqrt();
                    i += 1;
                    j += 1;
                }
            }
        }
    }
    total / channels as f64
}

/// Per-frame diagnostics against the renderer's ground truth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameStats {
    pub points: usize,
    /// Share of the kept points that lie on the landmark (the rest: ground, background).
    pub landmark_share: f64,
    /// Horizontal distance of the origin O from the landmark's vertical axis (m).
    pub origin_offset_m: f64,
    /// Height of O above the ground (m).
    pub origin_height_m: f64,
}

/// Diagnostics over many frames.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FrameSummary {
    pub frames: usize,
    pub mean_points: f64,
    pub mean_landmark_share: f64,
    pub min_landmark_share: f64,
    pub median_origin_offset_m: f64,
    pub max_origin_offset_m: f64,
}

impl FrameSummary {
    fn of(stats: &[FrameStats]) -> FrameSummary {
        if stats.is_empty() {
            return FrameSummary::default();
        }
        let n = stats.len() as f64;
        let offsets: Vec<f64> = stats.iter().map(|s| s.origin_offset_m).collect();
        let offset = ErrorStats::of(&offsets).expect("non-empty");
        FrameSummary {
            frames: stats.len(),
            mean_points: stats.iter().map(|s| s.points as f64).sum::<f64>() / n,
            mean_landmark_share: stats.iter().map(|s| s.landmark_share).sum::<f64>() / n,
            min_landmark_share: stats
                .iter()
                .map(|s| s.landmark_share)
                .fold(f64::INFINITY, f64::min),
            median_origin_offset_m: offset.median,
            max_origin_offset_m: offset.max,
        }
    }
}

/// Median, 90th percentile and maximum of a list of errors. The median of an even
/// count is the mean of the two middle values; the 90th percentile is the
/// nearest-rank one (the smallest value at least 90 % of the values do not exceed).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ErrorStats {
    pub count: usize,
    pub median: f64,
    pub p90: f64,
    pub max: f64,
}

impl ErrorStats {
    pub fn of(values: &[f64]) -> Option<ErrorStats> {
        if values.is_empty() {
            return None;
        }
        let mut v = values.to_vec();
        v.sort_by(f64::total_cmp);
        let n = v.len();
        let median = if n % 2 == 1 {
            v[n / 2]
        } else {
            0.5 * (v[n / 2 - 1] + v[n / 2])
        };
        let rank = ((0.9 * n as f64).ceil() as usize).clamp(1, n);
        Some(ErrorStats {
            count: n,
            median,
            p90: v[rank - 1],
            max: v[n - 1],
        })
    }
}

/// One entry in a query's ranking.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ranked {
    pub entry: usize,
    pub similarity: f64,
    /// Estimated yaw of the query in the entry's frame (degrees); `None` for the
    /// histogram baseline.
    pub yaw_deg: Option<f64>,
    /// The query origin offset (view-frame x, z, metres) at which it scored best.
    pub offset_m: [f64; 2],
}

/// What happened to one query.
#[derive(Debug, Clone, PartialEq)]
pub struct QueryOutcome {
    pub landmark: usize,
    pub azimuth_deg: f64,
    /// `None` when the pipeline rejected the frame (then both rankings are empty
    /// and the query counts as wrong).
    pub stats: Option<FrameStats>,
    /// All entries, best first (spatiogram top-k with yaw).
    pub ranking: Vec<Ranked>,
    /// All entries, best first, by [`histogram_similarity`].
    pub histogram_ranking: Vec<Ranked>,
}

/// Accuracy and yaw error of one ranking method.
#[derive(Debug, Clone, PartialEq)]
pub struct MethodReport {
    pub method: String,
    pub queries: usize,
    /// Queries whose frame the pipeline rejected (counted as wrong).
    pub failed: usize,
    /// Queries whose top match is an entry of the right landmark.
    pub correct: usize,
    pub top1_accuracy: f64,
    /// Yaw error (degrees, circular) over the queries whose top match is correct.
    pub yaw_error_top1: Option<ErrorStats>,
    /// Share of the correct top-1 matches whose yaw error is at most 10°.
    pub yaw_within_10deg: Option<f64>,
    /// Yaw error (degrees) against the best-ranked entry of the right landmark, over
    /// every query with a spatiogram, whatever its rank.
    pub yaw_error_all: Option<ErrorStats>,
    /// `confusion[true][predicted]`, landmark indices; rows sum to the landmark's
    /// queries minus its failures.
    pub confusion: Vec<Vec<usize>>,
    pub correct_per_landmark: Vec<usize>,
    pub queries_per_landmark: Vec<usize>,
    /// Median yaw error (degrees) of each landmark's correct top-1 matches.
    pub yaw_median_per_landmark: Vec<Option<f64>>,
}

/// The outcome of one recipe on a [`Dataset`].
#[derive(Debug, Clone, PartialEq)]
pub struct RecognitionReport {
    pub recipe: String,
    pub landmark_names: Vec<String>,
    pub entries: Vec<EntryInfo>,
    pub spatiogram: MethodReport,
    pub histogram: MethodReport,
    pub enrol_views: usize,
    /// Enrolment views the pipeline rejected (left out of their entry).
    pub enrol_failures: usize,
    pub enrol_frames: FrameSummary,
    pub query_frames: FrameSummary,
    pub outcomes: Vec<QueryOutcome>,
}

impl RecognitionReport {
    /// One Markdown table row: recipe, top-1, median / p90 yaw error (correct
    /// top-1), histogram top-1.
    pub fn markdown_row(&self) -> String {
        let s = &self.spatiogram;
        let yaw = s.yaw_error_top1.map_or("–".to_owned(), |e| {
            format!("{:.1}° / {:.1}°", e.median, e.p90)
        });
        format!(
            "| {} | {:.1} % ({}/{}) | {} | {:.1} % |",
            self.recipe,
            100.0 * s.top1_accuracy,
            s.correct,
            s.queries,
            yaw,
            100.0 * self.histogram.top1_accuracy,
        )
    }

    /// The landmarks' most frequent wrong answers, worst first:
    /// (true, predicted, count).
    pub fn confusions(&self, method: &MethodReport) -> Vec<(String, String, usize)> {
        let mut out = Vec::new();
        for (t, row) in method.confusion.iter().enumerate() {
            for (p, &count) in row.iter().enumerate() {
                if p != t && count > 0 {
                    out.push((
                        self.landmark_names[t].clone(),
                        self.landmark_names[p].clone(),
                        count,
                    ));
                }
            }
        }
        out.sort_by(|a, b| b.2.cmp(&a.2).then_with(|| a.cmp(b)));
        out
    }
}

fn write_method(
    f: &mut fmt::Formatter<'_>,
    report: &RecognitionReport,
    m: &MethodReport,
) -> fmt::Result {
    write!(
        f,
        "  {:<10} top-1 {:5.1} % ({}/{}, {} rejected)",
        m.method,
        100.0 * m.top1_accuracy,
        m.correct,
        m.queries,
        m.failed
    )?;
    match m.yaw_error_top1 {
        Some(e) => write!(
            f,
            "; yaw error over correct top-1: median {:.2}°, p90 {:.2}°, max {:.1}°, {:.0} % within 10°",
            e.median,
            e.p90,
            e.max,
            100.0 * m.yaw_within_10deg.unwrap_or(0.0)
        )?,
        None => write!(f, "; no yaw")?,
    }
    if let Some(e) = m.yaw_error_all {
        write!(
            f,
            "; against the true entry, all queries: median {:.2}°, p90 {:.2}°",
            e.median, e.p90
        )?;
    }
    writeln!(f)?;
    let wrong = report.confusions(m);
    if !wrong.is_empty() {
        let list: Vec<String> = wrong
            .iter()
            .take(8)
            .map(|(t, p, c)| format!("{t}→{p} ×{c}"))
            .collect();
        writeln!(f, "    confusions: {}", list.join(", "))?;
    }
    Ok(())
}

impl RecognitionReport {
    /// Per landmark: correct top-1 / queries and the median yaw error, one line each.
    pub fn per_landmark(&self, method: &MethodReport) -> String {
        let mut out = String::new();
        for (i, name) in self.landmark_names.iter().enumerate() {
            let yaw =
                method.yaw_median_per_landmark[i].map_or("–".to_owned(), |m| format!("{m:.1}°"));
            out += &format!(
                "{name:>24}: {:>2}/{:<2} yaw median {yaw}\n",
                method.correct_per_landmark[i], method.queries_per_landmark[i]
            );
        }
        out
    }
}

impl fmt::Display for RecognitionReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "recipe {}: {} entries from {} views ({} rejected), {} queries",
            self.recipe,
            self.entries.len(),
            self.enrol_views,
            self.enrol_failures,
            self.spatiogram.queries
        )?;
        for (what, s) in [("enrol", &self.enrol_frames), ("query", &self.query_frames)] {
            writeln!(
                f,
                "  {what} frames: {:.0} points on average, landmark share mean {:.3} (min {:.3}), origin off the axis median {:.3} m (max {:.3} m)",
                s.mean_points,
                s.mean_landmark_share,
                s.min_landmark_share,
                s.median_origin_offset_m,
                s.max_origin_offset_m
            )?;
        }
        write_method(f, self, &self.spatiogram)?;
        write_method(f, self, &self.histogram)
    }
}
