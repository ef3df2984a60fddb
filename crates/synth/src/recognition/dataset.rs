//! The data set: every enrolment and query view rendered once (cropped to its
//! window), and a recipe's spatiograms built from them.

use rayon::prelude::*;

use super::recipe::Recipe;
use super::{BenchmarkConfig, BenchmarkError, Crew, DepthSource, EntryInfo};
use crate::camera::StereoRig;
use crate::math::{RigidTransform, Vec3};
use crate::render::{render_stereo, RenderOptions, StereoFrame};
use crate::scene::Scene;
use spatiogram::{fuse, Aspect, Spatiogram, SpatiogramError};
use vision::{landmark_spatiogram, DepthInput, FrameInput, RgbImage, Window};

/// One rendered view, cropped to its window (the pipeline reads nothing outside).
#[derive(Debug, Clone)]
pub(super) struct Capture {
    pub(super) landmark: usize,
    pub(super) azimuth_deg: f64,
    pub(super) camera_height_m: f64,
    rig: StereoRig,
    pitch_rad: f64,
    /// The left camera's pose in the landmark frame.
    pub(super) camera_pose: RigidTransform,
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

/// Rendered views of every landmark, ready to evaluate recipes on.
#[derive(Debug, Clone)]
pub struct Dataset {
    pub landmark_names: Vec<String>,
    pub entries: Vec<EntryInfo>,
    pub query_site: String,
    /// Enrolment views: (entry index, capture).
    pub(super) enrol: Vec<(usize, Capture)>,
    pub(super) queries: Vec<Capture>,
    depth_is_disparity: bool,
    /// Views in which the landmark was not visible (not enrolled / not queried).
    pub invisible: usize,
}

struct Job<'c> {
    entry: Option<usize>,
    landmark: usize,
    crew: &'c Crew,
    azimuth_deg: f64,
}

impl Dataset {
    /// Render every enrolment and query view of `config`.
    pub fn render(config: &BenchmarkConfig) -> Result<Dataset, BenchmarkError> {
        config.validate()?;
        let mut entries: Vec<EntryInfo> = Vec::new();
        let mut jobs: Vec<Job> = Vec::new();
        for (i, l) in config.landmarks.iter().enumerate() {
            let (enrol, _, azimuths) = config.plan(i);
            entries.push(EntryInfo {
                landmark: i,
                label: format!("{}@{}", l.name, enrol.site.name),
            });
            for &a in azimuths {
                jobs.push(Job {
                    entry: Some(i),
                    landmark: i,
                    crew: enrol,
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
            entries.push(EntryInfo {
                landmark: i,
                label: format!("{name}@{}", crew.site.name),
            });
            for &a in config.plan(i).2 {
                jobs.push(Job {
                    entry: Some(entries.len() - 1),
                    landmark: i,
                    crew,
                    azimuth_deg: a,
                });
            }
        }
        for i in 0..config.landmarks.len() {
            let query = config.plan(i).1;
            for &a in &config.query_azimuths_deg {
                jobs.push(Job {
                    entry: None,
                    landmark: i,
                    crew: query,
                    azimuth_deg: a,
                });
            }
        }
        let rendered: Vec<Result<Option<Capture>, BenchmarkError>> = jobs
            .par_iter()
            .map(|job| {
                let crew = job.crew;
                let spec = &config.landmarks[job.landmark];
                let rig = crew.preset.rig.scaled(config.scale);
                let view = crew.preset.view_of(job.azimuth_deg.to_radians(), spec);
                let options = RenderOptions {
                    supersample: config.supersample,
                    shadows: config.shadows,
                    sensor: crew.preset.sensor,
                };
                let scene = Scene::new(&crew.site, spec);
                let frame = render_stereo(&scene, &rig, &view, &options).map_err(|source| {
                    BenchmarkError::Render {
                        what: format!(
                            "{} by {} at {} from {}°",
                            spec.name, crew.preset.name, crew.site.name, job.azimuth_deg
                        ),
                        source,
                    }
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
            query_site: if config.per_landmark.is_empty() {
                config.query.site.name.clone()
            } else {
                "each landmark's own, later in the day".to_owned()
            },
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
                origin_landmark_xz: [origin.x, origin.z],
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
                    .map(|&(spatiogram, yaw)| Aspect {
                        spatiogram,
                        yaw,
                        anchored: recipe.enrol_origin_known,
                    })
                    .collect();
                fuse(&list, &recipe.fusion).map(Some)
            })
            .collect::<Result<Vec<_>, SpatiogramError>>()?;
        let queries = self
            .queries
            .par_iter()
            .map(|c| self.run_pipeline(c, recipe, false))
            .collect();
        let aspects_out = self
            .enrol
            .iter()
            .zip(&enrolled)
            .filter_map(|((entry, capture), outcome)| {
                outcome
                    .as_ref()
                    .map(|(s, stats)| (*entry, capture.azimuth_deg.to_radians(), s.clone(), *stats))
            })
            .collect();
        Ok(Built {
            entries,
            aspects: aspects_out,
            queries,
            enrol_failures,
            enrol_stats,
        })
    }
}

impl Dataset {
    /// The true landmark and azimuth (degrees) of each query, in query order
    /// (what `examples/fleet_study.rs` replays as arrivals).
    pub fn query_truth(&self) -> Vec<(usize, f64)> {
        self.queries
            .iter()
            .map(|c| (c.landmark, c.azimuth_deg))
            .collect()
    }
}

/// Spatiograms of one recipe on a [`Dataset`] (see [`Dataset::build`]).
#[derive(Debug, Clone)]
pub struct Built {
    pub entries: Vec<Option<Spatiogram>>,
    /// Every enrolment view that passed the pipeline: (entry, yaw in radians,
    /// spatiogram, diagnostics), in enrolment order.
    pub aspects: Vec<(usize, f64, Spatiogram, FrameStats)>,
    pub queries: Vec<Option<(Spatiogram, FrameStats)>>,
    pub enrol_failures: usize,
    pub enrol_stats: Vec<FrameStats>,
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
    /// O's horizontal position (x, z) in the landmark frame (m): where the view's
    /// origin really is, for checking registration.
    pub origin_landmark_xz: [f64; 2],
}
