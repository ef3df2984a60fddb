//! From a frame to landmark points and a spatiogram (SPEC §3, paper §V.A).
//!
//! 1. Centre depth: median (or mean) of the valid depths in a square patch around
//!    the window centre. 2. Origin O: the window centre back-projected at that depth.
//! 3. Keep the window's pixels with valid depth and `|Z − Zo| ≤ z_th`.
//! 4. Level by the camera's pitch and roll, express in the view frame
//!    (x right, y up, z toward the camera, origin O). 5. rgY per point. 6. Build.
//!
//! Beyond the paper, an optional ground filter drops points near the ground plane
//! when the camera's height above it is known (the depth slab alone keeps the
//! ground at the landmark's foot).

use crate::spatiogram::{build_spatiogram, rgy_of_rgb, BuildParams, Spatiogram};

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

/// Drop points whose levelled height above the ground is below `clearance_m`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GroundFilter {
    /// Height of the camera's optical centre above the ground (m).
    pub camera_height_m: f64,
    pub clearance_m: f64,
}

/// Every parameter of the pipeline, with the SPEC's defaults.
#[derive(Debug, Clone, PartialEq)]
pub struct PipelineParams {
    /// Side of the square centre patch in pixels (*default* 20).
    pub patch_px: u32,
    pub statistic: CentreStatistic,
    /// Depth slab half-width z_th in metres (*default* 1.0).
    pub z_threshold_m: f64,
    pub ground: Option<GroundFilter>,
    /// Binning scheme, bin model (single or m-component mixture), k-means, floor.
    pub build: BuildParams,
}

impl Default for PipelineParams {
    fn default() -> Self {
        Self {
            patch_px: 20,
            statistic: CentreStatistic::Median,
            z_threshold_m: 1.0,
            ground: None,
            build: BuildParams::default(),
        }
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

    // 1. Centre depth over the patch (clipped to the window).
    let win = input.window;
    let (uc, vc) = win.centre();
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
    let centre_depth = match params.statistic {
        CentreStatistic::Mean => patch.iter().sum::<f64>() / patch.len() as f64,
        CentreStatistic::Median => {
            let mid = patch.len() / 2;
            let (_, m, _) = patch.select_nth_unstable_by(mid, f64::total_cmp);
            *m
        }
    };

    // 2. Origin, levelled.
    let origin_camera = cam.back_project(uc, vc, centre_depth);
    let level = levelling(input.pitch_rad, input.roll_rad);
    let origin = apply(&level, &origin_camera);

    // 3–5. Filter, level, express in the view frame, colour.
    let mut out = LandmarkPoints {
        positions: Vec::with_capacity(win.w as usize * win.h as usize),
        values: Vec::with_capacity(3 * win.w as usize * win.h as usize),
        pixels: Vec::new(),
        report: PointReport::default(),
        centre_depth_m: centre_depth,
        origin_camera,
    };
    let report = &mut out.report;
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
            let p = apply(&level, &cam.back_project(f64::from(u), f64::from(v), z));
            if let Some(g) = params.ground {
                // Levelled Y points down: height above ground = camera height − Y.
                if g.camera_height_m - p[1] < g.clearance_m {
                    report.near_ground += 1;
                    continue;
                }
            }
            out.positions
                .push([p[0] - origin[0], origin[1] - p[1], origin[2] - p[2]]);
            let [r, g, b] = input.left.pixel(u, v).expect("window is inside the image");
            out.values.extend(rgy_of_rgb(r, g, b));
            out.pixels.push((u, v));
            report.kept += 1;
        }
    }
    if out.report.kept == 0 {
        return Err(VisionError::invalid(
            "window",
            format!("no pixel survives the filters ({:?})", out.report),
        ));
    }
    Ok(out)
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
