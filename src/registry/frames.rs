//! Frames to spatiograms inside the registry: decode the bytes, get depth (given,
//! or by stereo matching), run the pipeline with the request's parameter overrides.
//! CPU-bound: callers run it off the async runtime.

use crate::spatiogram::{BinModel, Scheme, Spatiogram};
use crate::vision::{
    decode_map, decode_rgb, landmark_spatiogram, match_pair, rgb_to_gray, CentreStatistic,
    DecodeLimits, DepthInput, FrameInput, GrayImage, LandmarkPoints, MapKind, OriginMode,
    PipelineParams, RgbImage, SgmParams, StereoError,
};

use super::error::{RegistryError, Result};
use super::types::{DepthSource, Frame, ParamOverrides};

/// A processed frame: its spatiogram and what the pipeline kept.
pub struct ProcessedFrame {
    pub spatiogram: Spatiogram,
    pub points: LandmarkPoints,
    pub pitch_rad: f64,
}

/// The pipeline parameters for one request: the server's, with overrides.
pub fn effective_params(base: &PipelineParams, o: &ParamOverrides) -> Result<PipelineParams> {
    let mut p = base.clone();
    if let Some(bins) = o.bins {
        let bins = u16::try_from(bins)
            .map_err(|_| RegistryError::invalid("params.bins", "must be in 1..=256"))?;
        p.build.scheme =
            Scheme::rgy(bins).map_err(|e| RegistryError::invalid("params.bins", e.to_string()))?;
    }
    if let Some(m) = o.m {
        p.build.model = BinModel::Mixture { m: m as usize };
    }
    if let Some(z) = o.z_th {
        p.z_threshold_m = z;
    }
    if let Some(patch) = o.patch {
        p.patch_px = patch;
    }
    if let Some(s) = &o.statistic {
        p.statistic = match s.as_str() {
            "median" => CentreStatistic::Median,
            "mean" => CentreStatistic::Mean,
            other => {
                return Err(RegistryError::invalid(
                    "params.statistic",
                    format!("must be \"median\" or \"mean\", got {other:?}"),
                ))
            }
        };
    }
    if let Some(axis) = o.axis_camera {
        if !axis.iter().all(|v| v.is_finite() && v.abs() < 1e4) {
            return Err(RegistryError::invalid(
                "params.axis_camera",
                "must be three finite coordinates in metres",
            ));
        }
        p.origin = OriginMode::Known { axis_camera: axis };
    }
    p.validate()?;
    Ok(p)
}

/// Decode and process one frame (blocking).
/// Semi-global matching of a rectified pair (left image disparity, NaN = invalid).
fn disparity_of_pair(left: &RgbImage, right: &RgbImage, params: &SgmParams) -> Result<Vec<f32>> {
    let stereo = |e: StereoError| RegistryError::invalid("right", e.to_string());
    let (w, h) = (left.width as usize, left.height as usize);
    let lg = rgb_to_gray(&left.data, w, h).map_err(stereo)?;
    let rg = rgb_to_gray(&right.data, w, h).map_err(stereo)?;
    let l = GrayImage::new(w, h, &lg).map_err(stereo)?;
    let r = GrayImage::new(w, h, &rg).map_err(stereo)?;
    Ok(match_pair(&l, &r, params).map_err(stereo)?.data)
}

/// Decode and process one frame (blocking).
pub fn process_frame(
    frame: &Frame,
    base: &PipelineParams,
    stereo: &SgmParams,
    limits: &DecodeLimits,
) -> Result<ProcessedFrame> {
    let params = effective_params(base, &frame.params)?;
    let needs_baseline = !matches!(frame.depth, DepthSource::Depth(_));
    frame.camera.validate(needs_baseline)?;
    let left = decode_rgb("left", &frame.left, limits)?;
    let (w, h) = (frame.camera.width, frame.camera.height);
    crate::vision::decode::ensure_size("left", left.width, left.height, w, h)?;
    let (map, is_disparity) = match &frame.depth {
        DepthSource::Disparity(bytes) => (
            decode_map(MapKind::Disparity, "disparity", bytes, w, h, limits)?,
            true,
        ),
        DepthSource::Depth(bytes) => (
            decode_map(MapKind::Depth, "depth", bytes, w, h, limits)?,
            false,
        ),
        DepthSource::Right(bytes) => {
            let right = decode_rgb("right", bytes, limits)?;
            crate::vision::decode::ensure_size("right", right.width, right.height, w, h)?;
            (disparity_of_pair(&left, &right, stereo)?, true)
        }
    };
    let pitch_rad = finite_angle("pitch_deg", frame.pitch_deg)?;
    let roll_rad = finite_angle("roll_deg", frame.roll_deg)?;
    let input = FrameInput {
        left: &left,
        depth: if is_disparity {
            DepthInput::Disparity(&map)
        } else {
            DepthInput::Depth(&map)
        },
        camera: &frame.camera,
        window: frame.window,
        pitch_rad,
        roll_rad,
    };
    let (spatiogram, points) = landmark_spatiogram(&input, &params)?;
    Ok(ProcessedFrame {
        spatiogram,
        points,
        pitch_rad,
    })
}

fn finite_angle(field: &str, deg: f64) -> Result<f64> {
    if deg.is_finite() && deg.abs() < 90.0 {
        Ok(deg.to_radians())
    } else {
        Err(RegistryError::invalid(
            field,
            "must be a finite angle within ±90°",
        ))
    }
}
