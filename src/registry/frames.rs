//! Frames to spatiograms inside the registry: decode the bytes, get depth (given,
//! or by stereo matching), run the pipeline with the request's parameter overrides.
//! CPU-bound: callers run it off the async runtime.

use crate::spatiogram::{BinModel, Scheme, Spatiogram};
use crate::vision::{
    spatiogram_of_frame, DecodeLimits, EncodedDepth, EncodedFrame, LandmarkPoints, OriginMode,
    PipelineParams, SgmParams,
};

use super::error::{RegistryError, Result};
use super::types::{DepthSource, Frame, ParamOverrides};
use super::validate::parse_named;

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
    p.statistic = parse_named("params.statistic", o.statistic.as_deref(), p.statistic)?;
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
pub fn process_frame(
    frame: &Frame,
    base: &PipelineParams,
    stereo: &SgmParams,
    limits: &DecodeLimits,
) -> Result<ProcessedFrame> {
    let params = effective_params(base, &frame.params)?;
    let pitch_rad = finite_angle("pitch_deg", frame.pitch_deg)?;
    let roll_rad = finite_angle("roll_deg", frame.roll_deg)?;
    let encoded = EncodedFrame {
        left: &frame.left,
        depth: match &frame.depth {
            DepthSource::Right(b) => EncodedDepth::Right(b),
            DepthSource::Disparity(b) => EncodedDepth::Disparity(b),
            DepthSource::Depth(b) => EncodedDepth::Depth(b),
        },
        camera: frame.camera,
        window: frame.window,
        pitch_rad,
        roll_rad,
    };
    let (spatiogram, points) = spatiogram_of_frame(&encoded, &params, stereo, limits)?;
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
