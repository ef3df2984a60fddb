//! From a frame to landmark points and a spatiogram (SPEC §3, paper §V.A).
//!
//! 1. Centre depth: median (or mean) of the valid depths in a square patch around
//!    the window centre. 2. Origin O: the window centre back-projected at that depth.
//! 3. Keep the window's pixels with valid depth and `|Z − Zo| ≤ z_th`.
//! 4. Level by the camera's pitch and roll, express in the view frame
//!    (x right, y up, z toward the camera, origin O). 5. rgY per point. 6. Build.
//!
//! Beyond the paper, each behind a parameter; the defaults ([`Recipe::Recognition`])
//! are the combination that recognises best, [`Recipe::Paper`] the paper's — the
//! recognition benchmark (`synth::recognition`) measures each step:
//! - [`GroundFilter`]: drop points near the ground plane when the camera's height
//!   above it is known (the depth slab alone keeps the ground at the landmark's foot).
//! - [`CentreDepth::WindowQuantile`]: anchor the slab at a low quantile of the
//!   window's depths (the landmark's front) instead of the centre patch, which
//!   misses the landmark when the window centre falls between its parts.
//! - [`OriginMode::Axis`]: put O on an estimate of the landmark's vertical axis
//!   instead of its front surface, so views from different sides (and different
//!   distances) share one origin and fusion rotates them about the same point;
//!   [`OriginMode::Known`] when the client knows where the axis is (enrolment from
//!   known stations, or the landmark's map position).
//! - A relative-luma scheme (`rgYn`, [`spatiogram::Scheme::rgyn`]): Y divided
//!   by the median Y of the kept points, invariant to sensor gain and light level.

use spatiogram::{build_spatiogram, rgy_of_rgb, BuildParams, Luma, Spatiogram};

use super::camera::Camera;
use super::image::{RgbImage, Window};
use super::{Result, VisionError};

/// How the centre patch's depths become the origin depth.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum CentreStatistic {
    /// Survives stereo outliers (*default*).
    #[default]
    Median,
    /// The paper's choice.
    Mean,
}

spatiogram::named_enum!(CentreStatistic { Median => "median", Mean => "mean" });

/// Where the depth slab is anchored: the depth of the landmark's front.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum CentreDepth {
    /// `statistic` of the valid depths in the `patch_px` square at the window
    /// centre (the paper; *default*). Fails when the patch has no valid depth.
    #[default]
    Patch,
    /// The `q`-quantile of the depths of the window's valid pixels that pass the
    /// ground filter (if one is set): the landmark's front surface also when the
    /// window centre falls between its parts or on the ground behind it. A small
    /// `q` (e.g. 0.05) ignores a few stray near outliers.
    WindowQuantile { q: f64 },
}

/// Where the view frame's origin O is put.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum OriginMode {
    /// The window centre back-projected at the centre depth: a point on the
    /// landmark's camera-facing surface (the paper; *default*).
    #[default]
    FrontSurface,
    /// An estimate of the point on the landmark's vertical axis. Horizontally
    /// (levelled camera frame): across the view, the middle of the kept points'
    /// x range (2nd–98th percentile); along the view, the front-surface origin
    /// pushed back by half that range times `depth_ratio` (the landmark's depth
    /// radius, assuming its footprint is about `depth_ratio` times as deep as it is
    /// wide; 1 for round or square footprints). The height stays the front-surface
    /// origin's, so only the horizontal position changes.
    Axis { depth_ratio: f64 },
    /// On the landmark's vertical axis where the client knows it: the axis passes
    /// through `axis_camera` (a point in the unlevelled camera frame, metres), e.g.
    /// from the robot's pose and the landmark's position in the map, or because the
    /// robot enrols the landmark from known stations around it. O is the point of
    /// that vertical line at the front-surface origin's height.
    Known { axis_camera: [f64; 3] },
}

/// Drop points whose levelled height above the ground is below `clearance_m`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GroundFilter {
    /// Height of the camera's optical centre above the ground (m).
    pub camera_height_m: f64,
    pub clearance_m: f64,
}

/// Every parameter of the pipeline; the defaults are [`Recipe::Recognition`]'s.
#[derive(Debug, Clone, PartialEq)]
pub struct PipelineParams {
    /// Side of the square centre patch in pixels (*default* 20).
    pub patch_px: u32,
    pub statistic: CentreStatistic,
    /// How the slab's depth is found (*default*: the centre patch).
    pub centre: CentreDepth,
    /// Depth slab half-width z_th in metres (*default* 1.0).
    pub z_threshold_m: f64,
    pub ground: Option<GroundFilter>,
    /// Where O goes (*default*: on the front surface, as in the paper).
    pub origin: OriginMode,
    /// Binning scheme, bin model (single or m-component mixture), k-means, floor.
    /// A relative-luma scheme (`rgYn…`) makes the pipeline divide Y by the median Y
    /// of the kept points.
    pub build: BuildParams,
}

/// A named set of pipeline choices (SPEC §3): the defaults are the recipe that
/// recognises best on the project's benchmarks; the paper's is one preset away.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Recipe {
    /// The window's 5 % depth quantile as slab anchor, the origin on an estimate of
    /// the landmark's vertical axis, relative luma `rgYn8`, σ₀ = 5 cm, the ground
    /// filter when the camera's height is known, and the query-origin search
    /// (*default*; BENCHMARKS.md, "Recognition").
    #[default]
    Recognition,
    /// SPEC §3 steps 2–5 as the paper has them: the centre patch's median depth,
    /// the origin on the front surface, `rgY32`, σ₀ = 1 cm, no ground filter, the
    /// yaw-only search.
    Paper,
}

spatiogram::named_enum!(Recipe { Recognition => "recognition", Paper => "paper" });

impl Recipe {
    pub fn pipeline(self) -> PipelineParams {
        match self {
            Recipe::Paper => PipelineParams {
                patch_px: 20,
                statistic: CentreStatistic::Median,
                centre: CentreDepth::Patch,
                z_threshold_m: 1.0,
                ground: None,
                origin: OriginMode::FrontSurface,
                build: BuildParams::default(),
            },
            Recipe::Recognition => {
                let mut p = PipelineParams {
                    centre: CentreDepth::WindowQuantile { q: 0.05 },
                    origin: OriginMode::Axis { depth_ratio: 1.0 },
                    ..Recipe::Paper.pipeline()
                };
                p.build.scheme = spatiogram::Scheme::rgyn(8).expect("8 bins is a valid scheme");
                p.build.floor.sigma0 = 0.05;
                p
            }
        }
    }

    /// Points this close to the ground are dropped when the camera's height above
    /// it is known (`None`: no ground filter).
    pub fn ground_clearance_m(self) -> Option<f64> {
        match self {
            Recipe::Recognition => Some(0.03),
            Recipe::Paper => None,
        }
    }

    /// Whether queries search their origin together with the yaw.
    pub fn query_origin_search(self) -> bool {
        matches!(self, Recipe::Recognition)
    }

    /// Whether a landmark's aspects are registered to each other before fusion
    /// (their origins are single-view estimates), and how.
    pub fn registration(self) -> Option<spatiogram::RegistrationParams> {
        matches!(self, Recipe::Recognition).then(spatiogram::RegistrationParams::default)
    }

    /// The measure that ranks matches: the colour-weighted ρ̂ in the recognising
    /// recipe (raw pairs: top-1 96.1 → 100 % on the fleet mix, BENCHMARKS.md),
    /// SPEC §5's normalized ρ̂ in the paper's.
    pub fn measure(self) -> spatiogram::Measure {
        match self {
            Recipe::Recognition => spatiogram::Measure::ColourWeighted,
            Recipe::Paper => spatiogram::Measure::Normalized,
        }
    }

    /// The channels a match's yaw is estimated from.
    pub fn yaw_cue(self) -> spatiogram::YawCue {
        match self {
            Recipe::Recognition => spatiogram::YawCue::Chroma,
            Recipe::Paper => spatiogram::YawCue::All,
        }
    }
}

impl PipelineParams {
    /// The paper's recipe ([`Recipe::Paper`]).
    pub fn paper() -> Self {
        Recipe::Paper.pipeline()
    }
}

impl Default for PipelineParams {
    /// The recognising recipe ([`Recipe::Recognition`]).
    fn default() -> Self {
        Recipe::Recognition.pipeline()
    }
}

impl PipelineParams {
    pub fn validate(&self) -> Result<()> {
        if self.patch_px == 0 || self.patch_px > 1024 {
            return Err(VisionError::invalid(
                "params.patch_px",
                "must be in 1..=1024",
            ));
        }
        if let CentreDepth::WindowQuantile { q } = self.centre {
            if !(q.is_finite() && (0.0..=0.5).contains(&q)) {
                return Err(VisionError::invalid(
                    "params.centre_quantile",
                    "must be a number in [0, 0.5]",
                ));
            }
        }
        if !(self.z_threshold_m.is_finite() && self.z_threshold_m > 0.0) {
            return Err(VisionError::invalid(
                "params.z_threshold_m",
                "must be a finite number > 0",
            ));
        }
        if let Some(g) = self.ground {
            if !(g.camera_height_m.is_finite() && g.camera_height_m > 0.0) {
                return Err(VisionError::invalid(
                    "params.camera_height_m",
                    "must be a finite number > 0",
                ));
            }
            if !(g.clearance_m.is_finite() && g.clearance_m >= 0.0) {
                return Err(VisionError::invalid(
                    "params.ground_clearance_m",
                    "must be a finite number ≥ 0",
                ));
            }
        }
        match self.origin {
            OriginMode::FrontSurface => {}
            OriginMode::Axis { depth_ratio } => {
                if !(depth_ratio.is_finite() && (0.0..=4.0).contains(&depth_ratio)) {
                    return Err(VisionError::invalid(
                        "params.origin_depth_ratio",
                        "must be a number in [0, 4]",
                    ));
                }
            }
            OriginMode::Known { axis_camera } => {
                if !axis_camera.iter().all(|v| v.is_finite()) {
                    return Err(VisionError::invalid(
                        "params.origin_axis",
                        "must be three finite numbers",
                    ));
                }
            }
        }
        self.build.validate()?;
        Ok(())
    }
}

/// Where depth comes from: a disparity map (px) or a depth map (m), both for the
/// left image, NaN (or 0, ±inf for disparity) where invalid.
#[derive(Debug, Clone, Copy)]
pub enum DepthInput<'a> {
    Disparity(&'a [f32]),
    Depth(&'a [f32]),
}

/// One frame as the pipeline sees it.
#[derive(Debug, Clone, Copy)]
pub struct FrameInput<'a> {
    pub left: &'a RgbImage,
    pub depth: DepthInput<'a>,
    pub camera: &'a Camera,
    pub window: Window,
    /// Camera pitch relative to gravity, > 0 looking down (radians).
    pub pitch_rad: f64,
    /// Camera roll relative to gravity (radians).
    pub roll_rad: f64,
}

/// How many window pixels were kept and why the others were dropped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct PointReport {
    pub window_pixels: usize,
    pub no_depth: usize,
    pub outside_depth_slab: usize,
    pub near_ground: usize,
    pub kept: usize,
}

/// The landmark's points in its view frame with their rgY values.
#[derive(Debug, Clone, PartialEq)]
pub struct LandmarkPoints {
    pub positions: Vec<[f64; 3]>,
    /// Point-major rgY (NaN chromaticity for black pixels).
    pub values: Vec<f64>,
    /// Pixel (u, v) of each point, for diagnostics and tests.
    pub pixels: Vec<(u32, u32)>,
    pub report: PointReport,
    pub centre_depth_m: f64,
    /// O in the (unlevelled) camera frame.
    pub origin_camera: [f64; 3],
}

/// Levelling rotation `R_x(−pitch)·R_z(−roll)` (SPEC §2), row-major.
fn levelling(pitch: f64, roll: f64) -> [[f64; 3]; 3] {
    let (sp, cp) = (-pitch).sin_cos();
    let (sr, cr) = (-roll).sin_cos();
    let rx = [[1.0, 0.0, 0.0], [0.0, cp, -sp], [0.0, sp, cp]];
    let rz = [[cr, -sr, 0.0], [sr, cr, 0.0], [0.0, 0.0, 1.0]];
    std::array::from_fn(|i| std::array::from_fn(|j| (0..3).map(|k| rx[i][k] * rz[k][j]).sum()))
}

fn apply(r: &[[f64; 3]; 3], p: &[f64; 3]) -> [f64; 3] {
    std::array::from_fn(|i| r[i][0] * p[0] + r[i][1] * p[1] + r[i][2] * p[2])
}

fn validate(input: &FrameInput<'_>, params: &PipelineParams) -> Result<usize> {
    params.validate()?;
    let needs_baseline = matches!(input.depth, DepthInput::Disparity(_));
    input.camera.validate(needs_baseline)?;
    let (w, h) = (input.camera.width, input.camera.height);
    super::decode::ensure_size("left", input.left.width, input.left.height, w, h)?;
    if input.left.data.len() != 3 * input.left.pixel_count() {
        return Err(VisionError::invalid(
            "left",
            "pixel data length does not match its size",
        ));
    }
    let n = w as usize * h as usize;
    let (name, map) = match input.depth {
        DepthInput::Disparity(d) => ("disparity", d),
        DepthInput::Depth(d) => ("depth", d),
    };
    if map.len() != n {
        return Err(VisionError::invalid(
            name,
            format!("has {} values, the image has {n} pixels", map.len()),
        ));
    }
    input.window.validate(w, h)?;
    for (field, v) in [("pitch_deg", input.pitch_rad), ("roll_deg", input.roll_rad)] {
        if !v.is_finite() || v.abs() >= std::f64::consts::FRAC_PI_2 {
            return Err(VisionError::invalid(
                field,
                "must be finite and within ±90°",
            ));
        }
    }
    Ok(n)
}

/// The `q`-quantile (nearest rank) of a non-empty slice, reordering it.
fn quantile(values: &mut [f64], q: f64) -> f64 {
    let rank = ((values.len() - 1) as f64 * q).round() as usize;
    let (_, v, _) = values.select_nth_unstable_by(rank, f64::total_cmp);
    *v
}

/// Trim used by [`OriginMode::Axis`] on the kept points' x range.
const AXIS_TRIM: f64 = 0.02;

/// Steps 1–5: the landmark's view-frame points and colours.
pub fn landmark_points(input: &FrameInput<'_>, params: &PipelineParams) -> Result<LandmarkPoints> {
    validate(input, params)?;
    let cam = input.camera;
    let width = cam.width as usize;
    let depth_at = |u: u32, v: u32| -> Option<f64> {
        let i = v as usize * width + u as usize;
        match input.depth {
            DepthInput::Disparity(d) => cam.depth_of_disparity(d[i]),
            DepthInput::Depth(z) => {
                let z = z[i];
                (z.is_finite() && z > 0.0).then_some(f64::from(z))
            }
        }
    };
    let level = levelling(input.pitch_rad, input.roll_rad);
    let levelled =
        |u: u32, v: u32, z: f64| apply(&level, &cam.back_project(f64::from(u), f64::from(v), z));
    // Levelled Y points down: height above ground = camera height − Y.
    let near_ground = |p: &[f64; 3]| {
        params
            .ground
            .is_some_and(|g| g.camera_height_m - p[1] < g.clearance_m)
    };

    // 1. Centre depth.
    let win = input.window;
    let (uc, vc) = win.centre();
    let centre_depth = match params.centre {
        CentreDepth::Patch => {
            let half = f64::from(params.patch_px) / 2.0;
            let span = |c: f64, lo: u32, len: u32| {
                let start = (c - half + 0.5).floor().max(f64::from(lo)) as u32;
                let end = ((c + half + 0.5).floor() as u32).min(lo + len).max(start);
                start..end
            };
            let mut patch: Vec<f64> = Vec::new();
            for v in span(vc, win.y, win.h) {
                for u in span(uc, win.x, win.w) {
                    patch.extend(depth_at(u, v));
                }
            }
            if patch.is_empty() {
                return Err(VisionError::invalid(
                    "window",
                    format!(
                        "no valid depth in the {0}×{0} patch at the window centre",
                        params.patch_px
                    ),
                ));
            }
            match params.statistic {
                CentreStatistic::Mean => patch.iter().sum::<f64>() / patch.len() as f64,
                CentreStatistic::Median => quantile(&mut patch, 0.5),
            }
        }
        CentreDepth::WindowQuantile { q } => {
            let mut depths: Vec<f64> = Vec::new();
            for v in win.y..win.y + win.h {
                for u in win.x..win.x + win.w {
                    if let Some(z) = depth_at(u, v) {
                        if !near_ground(&levelled(u, v, z)) {
                            depths.push(z);
                        }
                    }
                }
            }
            if depths.is_empty() {
                return Err(VisionError::invalid(
                    "window",
                    "no pixel of the window has valid depth above the ground",
                ));
            }
            quantile(&mut depths, q)
        }
    };

    // 2–4. Filter, level, colour.
    let mut report = PointReport::default();
    let mut kept: Vec<[f64; 3]> = Vec::with_capacity(win.w as usize * win.h as usize);
    let mut values: Vec<f64> = Vec::with_capacity(3 * win.w as usize * win.h as usize);
    let mut pixels = Vec::with_capacity(win.w as usize * win.h as usize);
    for v in win.y..win.y + win.h {
        for u in win.x..win.x + win.w {
            report.window_pixels += 1;
            let Some(z) = depth_at(u, v) else {
                report.no_depth += 1;
                continue;
            };
            if (z - centre_depth).abs() > params.z_threshold_m {
                report.outside_depth_slab += 1;
                continue;
            }
            let p = levelled(u, v, z);
            if near_ground(&p) {
                report.near_ground += 1;
                continue;
            }
            kept.push(p);
            let [r, g, b] = input.left.pixel(u, v).expect("window is inside the image");
            values.extend(rgy_of_rgb(r, g, b));
            pixels.push((u, v));
            report.kept += 1;
        }
    }
    if report.kept == 0 {
        return Err(VisionError::invalid(
            "window",
            format!("no pixel survives the filters ({report:?})"),
        ));
    }
    if params.build.scheme.luma() == Luma::Relative {
        relative_luma(&mut values, params.build.scheme.channels()[2].hi);
    }

    // 5. Origin (levelled), then the view frame.
    let front = apply(&level, &cam.back_project(uc, vc, centre_depth));
    let origin = match params.origin {
        OriginMode::FrontSurface => front,
        OriginMode::Axis { depth_ratio } => {
            let mut xs: Vec<f64> = kept.iter().map(|p| p[0]).collect();
            let lo = quantile(&mut xs, AXIS_TRIM);
            let hi = quantile(&mut xs, 1.0 - AXIS_TRIM);
            [
                0.5 * (lo + hi),
                front[1],
                front[2] + 0.5 * (hi - lo) * depth_ratio,
            ]
        }
        OriginMode::Known { axis_camera } => {
            let axis = apply(&level, &axis_camera);
            [axis[0], front[1], axis[2]]
        }
    };
    // In place: a second point buffer would cost as much in page faults as the
    // arithmetic.
    let mut positions = kept;
    for p in &mut positions {
        *p = [p[0] - origin[0], origin[1] - p[1], origin[2] - p[2]];
    }
    // The levelling rotation is orthogonal: its transpose undoes it.
    let unlevel: [[f64; 3]; 3] = std::array::from_fn(|i| std::array::from_fn(|j| level[j][i]));
    Ok(LandmarkPoints {
        positions,
        values,
        pixels,
        report,
        centre_depth_m: centre_depth,
        origin_camera: apply(&unlevel, &origin),
    })
}

/// Replace every point's Y (point-major rgY values) by Y / median Y, clamped to
/// `[0, max]`: the luma of a relative-luma scheme. An all-black set (median 0)
/// keeps Y = 0.
pub fn relative_luma(values: &mut [f64], max: f64) {
    let mut luma: Vec<f64> = values.iter().skip(2).step_by(3).copied().collect();
    let median = quantile(&mut luma, 0.5);
    for y in values.iter_mut().skip(2).step_by(3) {
        *y = if median > 0.0 {
            (*y / median).clamp(0.0, max)
        } else {
            0.0
        };
    }
}

/// The whole pipeline: frame → spatiogram, with the point report.
pub fn landmark_spatiogram(
    input: &FrameInput<'_>,
    params: &PipelineParams,
) -> Result<(Spatiogram, LandmarkPoints)> {
    let points = landmark_points(input, params)?;
    let spatiogram = build_spatiogram(&points.positions, &points.values, &params.build)?;
    Ok((spatiogram, points))
}
