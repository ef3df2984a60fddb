//! Frames to spatiograms inside the registry: the request's recipe and overrides on
//! top of the server's, the camera, mount height and depth range of the sensor
//! that took the frame where the frame leaves them out, then `vision::frame`.
//! CPU-bound: callers run it off the async runtime.

use crate::domain::Sensor;
use crate::spatiogram::{BinModel, Luma, Scheme, Spatiogram};
use crate::vision::{
    spatiogram_of_frame, Camera, DecodeLimits, EncodedDepth, EncodedFrame, GroundFilter,
    OriginMode, PipelineParams, PointReport, RangePolicy, Recipe, SgmParams, Warning,
};

use super::error::{RegistryError, Result};
use super::types::{DepthSource, Frame, ParamOverrides};
use super::validate::parse_named;
use super::RegistryConfig;

/// A processed frame: its spatiogram, what the pipeline kept, what to tell the caller.
/// Not the point cloud itself: it is freed with the rest of the frame's working
/// set before the frame leaves its memory budget.
pub struct ProcessedFrame {
    pub spatiogram: Spatiogram,
    pub report: PointReport,
    /// The landmark frame's origin O in the (unlevelled) camera frame.
    pub origin_camera: [f64; 3],
    pub pitch_rad: f64,
    pub warnings: Vec<Warning>,
    /// The origin was put on the axis the frame gave (`params.axis_camera`).
    pub anchored: bool,
}

/// Bytes processing `frame` (a `width × height` left image) may take at its peak:
/// [`super::FRAME_BYTES_PER_PIXEL`] per pixel for the decoded images, grey and
/// float planes and the point cloud, plus, for a raw pair, the most the matcher's
/// cost volume can take for the window and the disparity range `setup` chose.
pub fn frame_working_set(
    frame: &Frame,
    setup: &FrameSetup,
    stereo: &SgmParams,
    (width, height): (u32, u32),
) -> u64 {
    let base = u64::from(width) * u64::from(height) * super::FRAME_BYTES_PER_PIXEL;
    let volume = match frame.depth {
        DepthSource::Right(_) => {
            crate::vision::matcher_volume_bound(&setup.camera, frame.window, setup.range, stereo)
        }
        _ => 0,
    };
    base + volume
}

/// Everything one frame is processed with.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameSetup {
    pub camera: Camera,
    pub pipeline: PipelineParams,
    pub range: RangePolicy,
}

/// The frame's recipe: the server's, or the one `params.recipe` names.
fn recipe_base(
    config: &RegistryConfig,
    o: &ParamOverrides,
) -> Result<(PipelineParams, Option<f64>)> {
    let recipe: Recipe = parse_named("params.recipe", o.recipe.as_deref(), config.recipe)?;
    Ok(if recipe == config.recipe {
        (config.pipeline.clone(), config.ground_clearance_m)
    } else {
        (recipe.pipeline(), recipe.ground_clearance_m())
    })
}

fn positive(field: &str, v: f64, max: f64) -> Result<f64> {
    if v.is_finite() && v > 0.0 && v <= max {
        Ok(v)
    } else {
        Err(RegistryError::invalid(
            field,
            format!("must be a number in (0, {max}], got {v}"),
        ))
    }
}

/// A `[near, far]` depth range in metres, checked.
pub fn depth_range(field: &str, r: [f64; 2]) -> Result<[f64; 2]> {
    let [near, far] = r;
    if near.is_finite() && far.is_finite() && near > 0.0 && far > near && far <= 10_000.0 {
        Ok(r)
    } else {
        Err(RegistryError::invalid(
            field,
            format!("needs 0 < near < far ≤ 10000 m, got [{near}, {far}]"),
        ))
    }
}

/// The camera height (m) a frame's ground filter uses, checked.
pub fn camera_height(field: &str, h: f64) -> Result<f64> {
    positive(field, h, 100.0)
}

/// The pipeline parameters, camera and disparity range for one frame: the server's
/// (or the named recipe's), with the request's overrides, and the registered
/// sensor's camera, mount height and depth range where the frame has none.
pub fn frame_setup(
    config: &RegistryConfig,
    frame: &Frame,
    sensor: Option<&Sensor>,
) -> Result<FrameSetup> {
    let o = &frame.params;
    let (mut p, clearance) = recipe_base(config, o)?;
    if let Some(bins) = o.bins {
        let bins = u16::try_from(bins)
            .map_err(|_| RegistryError::invalid("params.bins", "must be in 1..=256"))?;
        // The bin count changes; whether luma is relative stays the recipe's.
        let scheme = match p.build.scheme.luma() {
            Luma::Relative => Scheme::rgyn(bins),
            Luma::Absolute => Scheme::rgy(bins),
        };
        p.build.scheme =
            scheme.map_err(|e| RegistryError::invalid("params.bins", e.to_string()))?;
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
    let height = match o.camera_height_m {
        Some(h) => Some(camera_height("params.camera_height_m", h)?),
        None => sensor.and_then(|s| s.mount_height_m),
    };
    if let (Some(camera_height_m), Some(clearance_m)) = (height, clearance) {
        p.ground = Some(GroundFilter {
            camera_height_m,
            clearance_m,
        });
    }
    p.validate()?;
    let camera = match (frame.camera, sensor.and_then(|s| s.camera)) {
        (Some(c), _) | (None, Some(c)) => c,
        (None, None) => {
            return Err(RegistryError::invalid(
                "camera",
                match sensor {
                    Some(s) => format!(
                        "is required: sensor {:?} is not registered with a camera (PUT /v1/sensors/{{id}})",
                        s.id
                    ),
                    None => "is required unless sensor_id names a registered sensor".to_string(),
                },
            ))
        }
    };
    let range = match o.depth_range_m {
        Some(r) => Some(depth_range("params.depth_range_m", r)?),
        None => sensor.and_then(|s| s.depth_range_m),
    }
    .map_or(config.stereo_range, |[near_m, far_m]| RangePolicy::Depth {
        near_m,
        far_m,
    });
    Ok(FrameSetup {
        camera,
        pipeline: p,
        range,
    })
}

/// Decode and process one frame (blocking).
pub fn process_frame(
    frame: &Frame,
    setup: &FrameSetup,
    stereo: &SgmParams,
    limits: &DecodeLimits,
) -> Result<ProcessedFrame> {
    let pitch_rad = finite_angle("pitch_deg", frame.pitch_deg)?;
    let roll_rad = finite_angle("roll_deg", frame.roll_deg)?;
    let encoded = EncodedFrame {
        left: &frame.left,
        depth: match &frame.depth {
            DepthSource::Right(b) => EncodedDepth::Right(b),
            DepthSource::Disparity(b) => EncodedDepth::Disparity(b),
            DepthSource::Depth(b) => EncodedDepth::Depth(b),
        },
        camera: setup.camera,
        window: frame.window,
        pitch_rad,
        roll_rad,
        range: setup.range,
    };
    let outcome = spatiogram_of_frame(&encoded, &setup.pipeline, stereo, limits)?;
    let warnings = outcome.warnings().to_vec();
    Ok(ProcessedFrame {
        spatiogram: outcome.spatiogram,
        report: outcome.points.report,
        origin_camera: outcome.points.origin_camera,
        pitch_rad,
        warnings,
        anchored: matches!(setup.pipeline.origin, OriginMode::Known { .. }),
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
