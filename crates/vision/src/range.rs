//! The disparity range searched for one frame (SPEC §3.7), and matching only the
//! part of the pair the landmark's window needs.
//!
//! A fixed range fails silently on every landmark nearer than `fx·b / range`: a
//! landmark 1.2 m from a camera with fx = 1600 px and b = 9 cm sits at 120 px. So
//! the range is chosen per frame — from a depth range and the camera, or found from
//! the frame itself: a coarse pass on the pair downsampled over the window's rows
//! covers every plausible disparity cheaply, and the full-resolution pass then
//! searches the window's disparities with a margin. Either way only the window's
//! rows (and the columns its matches can reach) are matched, so the cost follows
//! the window and the range actually searched, not the whole image at the largest
//! range. Disparities piling up at an end of the searched range mean the scene
//! goes beyond it: that is reported, never turned silently into wrong depth.

use super::camera::Camera;
use super::image::{RgbImage, Window};
use super::stereo::{match_pair, rgb_to_gray, GrayImage, SgmParams, StereoError};
use super::{Result, VisionError};

/// How the disparity range of a raw pair is chosen.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum RangePolicy {
    /// Found from the frame: coarse pass, then the window's range with a margin
    /// (*default*).
    #[default]
    Auto,
    /// From a depth range in metres and the camera: `d = fx·b / Z − doffs`.
    Depth { near_m: f64, far_m: f64 },
    /// The matcher parameters' `[min_disparity, min_disparity + num_disparities)`.
    Fixed,
}

/// Something the caller should know about a frame that did not stop it.
#[derive(Debug, Clone, PartialEq)]
pub struct Warning {
    /// The input or setting it concerns, e.g. `stereo.disparity_range`.
    pub field: String,
    pub message: String,
}

/// What was searched, and what the frame said about it.
#[derive(Debug, Clone, PartialEq)]
pub struct RangeReport {
    pub policy: RangePolicy,
    pub min_disparity: i32,
    pub num_disparities: u32,
    /// The depths the searched range covers (metres; `far_m` may be infinite).
    pub near_m: f64,
    pub far_m: f64,
    /// Pixels matched at full resolution (the crop around the window).
    pub matched_pixels: usize,
    pub warnings: Vec<Warning>,
}

/// The nearest depth the automatic range looks for: nothing a robot images as a
/// landmark is closer.
pub const AUTO_NEAREST_M: f64 = 0.25;

/// Context kept around the window for the census window and the path aggregation.
const CONTEXT_PX: u32 = 12;

/// A share of the window's valid pixels at the largest searched disparity above
/// which something nearer than the range is in view.
const NEAR_PILE_UP: f64 = 0.02;
/// The same at the smallest disparity: a landmark beyond the range fills much of
/// the window; background beyond it is common and harmless.
const FAR_PILE_UP: f64 = 0.25;

/// Depth of disparity `d` (metres; infinite at or below `−doffs`).
fn depth_of(camera: &Camera, d: f64) -> f64 {
    let denominator = d + camera.doffs;
    if denominator > 0.0 {
        camera.fx * camera.baseline_m / denominator
    } else {
        f64::INFINITY
    }
}

/// Disparity of depth `z` (metres).
fn disparity_of(camera: &Camera, z: f64) -> f64 {
    camera.fx * camera.baseline_m / z - camera.doffs
}

/// Rows and columns of the pair that matching `[lo, lo + count)` for `window` needs.
fn crop_for(window: Window, lo: i32, count: u32, width: u32, height: u32) -> (u32, u32, u32, u32) {
    let hi = i64::from(lo) + i64::from(count) - 1;
    let reach_left = hi.max(0) as u64 + u64::from(CONTEXT_PX);
    let reach_right = (-i64::from(lo)).max(0) as u64 + u64::from(CONTEXT_PX);
    let x0 = u64::from(window.x).saturating_sub(reach_left) as u32;
    let x1 = (u64::from(window.x + window.w) + reach_right).min(u64::from(width)) as u32;
    let y0 = window.y.saturating_sub(CONTEXT_PX);
    let y1 = (window.y + window.h + CONTEXT_PX).min(height);
    (x0, x1, y0, y1)
}

/// How the matcher searches `[lo, hi]` for `window` on a `width × height` image:
/// the range the image can hold (`lo`, `hi`, whether it had to be narrowed) and
/// the crop matched, which holds every pixel a match of the window can reach.
fn search_plan(
    window: Window,
    lo: i32,
    hi: i32,
    width: u32,
    height: u32,
) -> (i32, i32, bool, (u32, u32, u32, u32)) {
    let lo = lo.max(2 - width as i32);
    let mut hi = hi.clamp(lo, width as i32 - 2);
    let narrowed = hi - lo + 1 >= width as i32 - 1;
    if narrowed {
        hi = lo + width as i32 - 3;
    }
    let count = (hi - lo + 1) as u32;
    let mut region = crop_for(window, lo, count, width, height);
    if region.1 - region.0 <= count + (-lo).max(0) as u32 {
        // The crop cannot hold the range: match the window's rows at full width.
        region = (0, width, region.2, region.3);
    }
    (lo, hi, narrowed, region)
}

/// The widest range `Auto` searches: every depth from [`AUTO_NEAREST_M`] out, what
/// a pair too small or textureless for the coarse pass gets.
fn auto_widest(camera: &Camera) -> (i32, i32) {
    let cap = disparity_of(camera, AUTO_NEAREST_M).min(f64::from(camera.width) * 0.9);
    ((-camera.doffs).floor() as i32 - 1, cap.ceil() as i32)
}

/// The disparities `[lo, hi]` a fixed or depth `policy` searches (before the image
/// narrows them); `None` for `Auto`, whose range the frame decides.
fn given_range(
    camera: &Camera,
    policy: RangePolicy,
    sgm: &SgmParams,
) -> Result<Option<(i32, i32)>> {
    Ok(match policy {
        RangePolicy::Fixed => Some((
            sgm.min_disparity,
            sgm.min_disparity + sgm.num_disparities as i32 - 1,
        )),
        RangePolicy::Depth { near_m, far_m } => {
            if !(near_m.is_finite() && near_m > 0.0 && far_m > near_m) {
                return Err(VisionError::invalid(
                    "depth_range_m",
                    format!("needs 0 < near < far, got [{near_m}, {far_m}]"),
                ));
            }
            Some((
                disparity_of(camera, far_m).floor() as i32 - 1,
                disparity_of(camera, near_m).ceil() as i32 + 1,
            ))
        }
        RangePolicy::Auto => None,
    })
}

/// The most bytes the matcher's cost volume (one byte per pixel of the matched
/// crop and disparity searched) can take for `window` under `policy`, known
/// before the pair is decoded: what a caller budgets for. `Auto` is bounded by
/// its widest range, since a textureless pair falls back to it. 0 for a window
/// outside the image or an invalid depth range (the frame is refused later).
pub fn matcher_volume_bound(
    camera: &Camera,
    window: Window,
    policy: RangePolicy,
    sgm: &SgmParams,
) -> u64 {
    let (width, height) = (camera.width, camera.height);
    let inside = window.w > 0
        && window.h > 0
        && u64::from(window.x) + u64::from(window.w) <= u64::from(width)
        && u64::from(window.y) + u64::from(window.h) <= u64::from(height);
    if !inside || width < 4 {
        return 0;
    }
    let (lo, hi) = match given_range(camera, policy, sgm) {
        Ok(Some(range)) => range,
        Ok(None) => auto_widest(camera),
        Err(_) => return 0,
    };
    let (lo, hi, _, (x0, x1, y0, y1)) = search_plan(window, lo, hi, width, height);
    u64::from(x1 - x0) * u64::from(y1 - y0) * (hi - lo + 1) as u64
}

/// Gray pixels of rows `y0..y1`, columns `x0..x1`.
fn crop(gray: &[u8], width: u32, (x0, x1, y0, y1): (u32, u32, u32, u32)) -> Vec<u8> {
    let mut out = Vec::with_capacity(((x1 - x0) * (y1 - y0)) as usize);
    for y in y0..y1 {
        let row = (y * width) as usize;
        out.extend_from_slice(&gray[row + x0 as usize..row + x1 as usize]);
    }
    out
}

/// Box-filter downsampling by `f` (partial blocks at the edges are dropped).
fn downsample(gray: &[u8], width: usize, height: usize, f: usize) -> (Vec<u8>, usize, usize) {
    let (w, h) = (width / f, height / f);
    let mut out = Vec::with_capacity(w * h);
    for y in 0..h {
        for x in 0..w {
            let mut sum = 0u32;
            for dy in 0..f {
                let row = (y * f + dy) * width + x * f;
                sum += gray[row..row + f]
                    .iter()
                    .map(|&v| u32::from(v))
                    .sum::<u32>();
            }
            out.push(((sum + (f * f / 2) as u32) / (f * f) as u32) as u8);
        }
    }
    (out, w, h)
}

fn stereo_error(e: StereoError) -> VisionError {
    VisionError::invalid("right", e.to_string())
}

/// Match the `w × h` crops with `[lo, lo + count)`, widening the count to what the
/// crop can hold.
fn match_crop(
    left: &[u8],
    right: &[u8],
    w: usize,
    h: usize,
    lo: i32,
    count: u32,
    sgm: &SgmParams,
) -> Result<Vec<f32>> {
    let params = SgmParams {
        min_disparity: lo,
        num_disparities: count,
        ..sgm.clone()
    };
    let l = GrayImage::new(w, h, left).map_err(stereo_error)?;
    let r = GrayImage::new(w, h, right).map_err(stereo_error)?;
    Ok(match_pair(&l, &r, &params).map_err(stereo_error)?.data)
}

/// The `q`-quantile (nearest rank) of non-empty `values`, reordering them.
fn quantile(values: &mut [f32], q: f64) -> f32 {
    let rank = ((values.len() - 1) as f64 * q).round() as usize;
    *values.select_nth_unstable_by(rank, f32::total_cmp).1
}

/// What the coarse pass saw of the window, at full-resolution disparities.
#[derive(Debug, Clone, Copy)]
struct Coarse {
    /// The window's disparities with a margin: `[lo, hi]`.
    lo: i32,
    hi: i32,
    /// The window's median disparity: where the landmark mostly is.
    median: f64,
}

/// The window's disparities at full resolution, from a coarse pass; `None` when
/// the coarse pass finds too little texture to say.
fn coarse_range(
    left: &[u8],
    right: &[u8],
    camera: &Camera,
    window: Window,
    sgm: &SgmParams,
) -> Result<Option<Coarse>> {
    let (width, height) = (camera.width, camera.height);
    // Fine enough to keep a few dozen columns across the window.
    let f: u32 = match window.w {
        w if w >= 256 => 4,
        w if w >= 96 => 2,
        _ => return Ok(None),
    };
    let cap = disparity_of(camera, AUTO_NEAREST_M)
        .min(f64::from(width) * 0.9)
        .ceil() as i32;
    let lo_full = (-camera.doffs).floor() as i32 - 1;
    let (lo, count) = (
        lo_full.div_euclid(f as i32),
        ((cap - lo_full) as u32).div_ceil(f) + 1,
    );
    let region = crop_for(window, lo * f as i32, count * f, width, height);
    let (x0, x1, y0, y1) = region;
    let (cw, ch) = ((x1 - x0) as usize, (y1 - y0) as usize);
    let (l, dw, dh) = downsample(&crop(left, width, region), cw, ch, f as usize);
    let (r, _, _) = downsample(&crop(right, width, region), cw, ch, f as usize);
    if dw < 16 || dh < 8 {
        return Ok(None);
    }
    // The crop bounds the count the matcher accepts.
    let count = count.min(dw as u32 - 1 - (-lo).max(0) as u32);
    let disparity = match_crop(&l, &r, dw, dh, lo, count, sgm)?;
    let (wx0, wx1) = ((window.x - x0) / f, (window.x + window.w - x0) / f);
    let (wy0, wy1) = ((window.y - y0) / f, (window.y + window.h - y0) / f);
    let mut inside: Vec<f32> = (wy0..wy1.min(dh as u32))
        .flat_map(|y| (wx0..wx1.min(dw as u32)).map(move |x| (y, x)))
        .map(|(y, x)| disparity[y as usize * dw + x as usize])
        .filter(|d| d.is_finite())
        .collect();
    let window_cells = ((wx1 - wx0) * (wy1 - wy0)) as usize;
    if inside.len() < window_cells / 20 || inside.len() < 16 {
        return Ok(None);
    }
    let f = f as f32;
    let (p_lo, p_hi) = (quantile(&mut inside, 0.005), quantile(&mut inside, 0.995));
    let median = quantile(&mut inside, 0.5);
    // A coarse disparity is ±f/2 of the fine one, plus the coarse pass's own error.
    let margin = f + 2.0;
    Ok(Some(Coarse {
        lo: (p_lo * f - margin).floor() as i32,
        hi: (p_hi * f + margin).ceil() as i32,
        median: f64::from(median * f),
    }))
}

/// The left image's disparity for `window` (NaN elsewhere and where invalid), with
/// the range searched and any warning about it.
pub fn window_disparity(
    left: &RgbImage,
    right: &RgbImage,
    camera: &Camera,
    window: Window,
    sgm: &SgmParams,
    policy: RangePolicy,
) -> Result<(Vec<f32>, RangeReport)> {
    sgm.validate()
        .map_err(|e| VisionError::invalid("stereo", e.to_string()))?;
    let (width, height) = (camera.width, camera.height);
    let (w, h) = (width as usize, height as usize);
    let lg = rgb_to_gray(&left.data, w, h).map_err(stereo_error)?;
    let rg = rgb_to_gray(&right.data, w, h).map_err(stereo_error)?;
    let mut warnings = Vec::new();
    let coarse = coarse_range(&lg, &rg, camera, window, sgm)?;
    let (lo, hi) = match (given_range(camera, policy, sgm)?, coarse) {
        (Some(range), _) => range,
        (None, Some(c)) => (c.lo, c.hi),
        // Too small or textureless to judge coarsely: every plausible depth.
        (None, None) => auto_widest(camera),
    };
    // What the image can hold: a match must be able to land inside it.
    let (lo, hi, narrowed, region) = search_plan(window, lo, hi, width, height);
    if narrowed {
        warnings.push(Warning {
            field: "stereo.disparity_range".into(),
            message: format!(
                "the disparity range needed is wider than the {width}-pixel image; searched [{lo}, {hi}]"
            ),
        });
    }
    let count = (hi - lo + 1) as u32;
    let (x0, x1, y0, y1) = region;
    let (cw, ch) = ((x1 - x0) as usize, (y1 - y0) as usize);
    let matched = match_crop(
        &crop(&lg, width, region),
        &crop(&rg, width, region),
        cw,
        ch,
        lo,
        count,
        sgm,
    )?;
    let mut disparity = vec![f32::NAN; w * h];
    for (row, y) in (y0..y1).enumerate() {
        let dst = y as usize * w + x0 as usize;
        disparity[dst..dst + cw].copy_from_slice(&matched[row * cw..(row + 1) * cw]);
    }

    // A given range that misses where the coarse pass sees the landmark.
    if let (Some(c), false) = (coarse, matches!(policy, RangePolicy::Auto)) {
        let seen_m = depth_of(camera, c.median);
        if c.median > f64::from(hi) || c.median < f64::from(lo) {
            warnings.push(Warning {
                field: "stereo.disparity_range".into(),
                message: format!(
                    "the landmark is at about {seen_m:.2} m (disparity {:.0} px), outside the \
                     searched {:.2}–{:.2} m (disparities {lo}..{hi}): its depth is wrong; fix \
                     the depth range (params.depth_range_m, the sensor's) or use stereo.range \
                     = \"auto\"",
                    c.median,
                    depth_of(camera, f64::from(hi)),
                    depth_of(camera, f64::from(lo)),
                ),
            });
        }
    }
    // Pile-ups at the ends of the range: the scene goes beyond what was searched
    // (when the coarse pass has not said so already).
    let missed = !warnings.is_empty();
    let (mut valid, mut at_near, mut at_far) = (0usize, 0usize, 0usize);
    for y in window.y..window.y + window.h {
        for x in window.x..window.x + window.w {
            let d = disparity[y as usize * w + x as usize];
            if d.is_finite() {
                valid += 1;
                at_near += usize::from(f64::from(d) >= f64::from(hi) - 1.0);
                at_far += usize::from(f64::from(d) <= f64::from(lo) + 1.0);
            }
        }
    }
    let share = |n: usize| n as f64 / valid.max(1) as f64;
    let (near_m, far_m) = (
        depth_of(camera, f64::from(hi)),
        depth_of(camera, f64::from(lo)),
    );
    if share(at_near) > NEAR_PILE_UP && !missed {
        warnings.push(Warning {
            field: "stereo.disparity_range".into(),
            message: format!(
                "{:.0} % of the window's pixels sit at the largest disparity searched ({hi} px): \
                 part of the scene is nearer than {near_m:.2} m, so its depth is wrong; widen the \
                 range (params.depth_range_m, the sensor's depth range, or stereo.range = \"auto\")",
                100.0 * share(at_near)
            ),
        });
    }
    if share(at_far) > FAR_PILE_UP && far_m.is_finite() && !missed {
        warnings.push(Warning {
            field: "stereo.disparity_range".into(),
            message: format!(
                "{:.0} % of the window's pixels sit at the smallest disparity searched ({lo} px): \
                 the landmark may be farther than {far_m:.2} m; widen the range",
                100.0 * share(at_far)
            ),
        });
    }
    Ok((
        disparity,
        RangeReport {
            policy,
            min_disparity: lo,
            num_disparities: count,
            near_m,
            far_m,
            matched_pixels: cw * ch,
            warnings,
        },
    ))
}
