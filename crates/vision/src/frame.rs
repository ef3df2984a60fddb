//! A frame as a robot sends it (encoded images and the camera) to a spatiogram:
//! decode, get depth (given, or by semi-global matching of the pair), run the
//! pipeline. This is what the service does with an uploaded frame and what a robot
//! that builds spatiograms on board calls.

use spatiogram::Spatiogram;

use super::camera::Camera;
use super::decode::{decode_map, decode_rgb, ensure_size, DecodeLimits, MapKind};
use super::image::{RgbImage, Window};
use super::pipeline::{
    landmark_spatiogram, DepthInput, FrameInput, LandmarkPoints, PipelineParams,
};
use super::range::{window_disparity, RangePolicy, RangeReport, Warning};
use super::stereo::{match_pair, rgb_to_gray, GrayImage, SgmParams, StereoError};
use super::{Result, VisionError};

/// Where the frame's depth comes from, still encoded (SPEC §2 encodings).
#[derive(Debug, Clone, Copy)]
pub enum EncodedDepth<'a> {
    /// The right image of the rectified pair (PNG or JPEG): the matcher runs.
    Right(&'a [u8]),
    /// 16-bit PNG holding d·256, or little-endian float32 pixels.
    Disparity(&'a [u8]),
    /// 16-bit PNG in millimetres, or little-endian float32 metres.
    Depth(&'a [u8]),
}

/// One frame as it arrives: the left image (PNG or JPEG), its depth source, the
/// camera, the landmark's window and the camera's tilt.
#[derive(Debug, Clone, Copy)]
pub struct EncodedFrame<'a> {
    pub left: &'a [u8],
    pub depth: EncodedDepth<'a>,
    pub camera: Camera,
    pub window: Window,
    /// Camera pitch relative to gravity, > 0 looking down (radians).
    pub pitch_rad: f64,
    pub roll_rad: f64,
    /// How a raw pair's disparity range is chosen.
    pub range: RangePolicy,
}

/// A frame's spatiogram, the points it was built from, and what stereo matching
/// searched (raw pairs only).
#[derive(Debug, Clone)]
pub struct FrameOutcome {
    pub spatiogram: Spatiogram,
    pub points: LandmarkPoints,
    pub stereo: Option<RangeReport>,
    /// What the caller should know that did not stop the frame: the stereo
    /// range's, and a left image without colour.
    pub warnings: Vec<Warning>,
}

impl FrameOutcome {
    /// What the caller should know that did not stop the frame.
    pub fn warnings(&self) -> &[Warning] {
        &self.warnings
    }
}

/// A warning for a left image with no colour at all (every pixel R = G = B, as a
/// greyscale camera or a converted file gives): the spatiogram bins colour, so
/// every such frame lands in the few grey bins and matches the wrong landmark.
fn colourless(left: &RgbImage) -> Option<Warning> {
    let grey = left
        .data
        .chunks_exact(3)
        .all(|p| p[0] == p[1] && p[1] == p[2]);
    grey.then(|| Warning {
        field: "left".into(),
        message: "the image has no colour (every pixel is grey): the spatiogram bins \
                  colour, so matches will be poor; send the camera's colour image"
            .into(),
    })
}

/// Semi-global matching of a rectified pair: the left image's disparity (NaN where
/// invalid). Errors name `right`, the input that made matching impossible.
pub fn disparity_of_pair(
    left: &RgbImage,
    right: &RgbImage,
    params: &SgmParams,
) -> Result<Vec<f32>> {
    let stereo = |e: StereoError| VisionError::invalid("right", e.to_string());
    let (w, h) = (left.width as usize, left.height as usize);
    let lg = rgb_to_gray(&left.data, w, h).map_err(stereo)?;
    let rg = rgb_to_gray(&right.data, w, h).map_err(stereo)?;
    let l = GrayImage::new(w, h, &lg).map_err(stereo)?;
    let r = GrayImage::new(w, h, &rg).map_err(stereo)?;
    Ok(match_pair(&l, &r, params).map_err(stereo)?.data)
}

/// Decode and process one frame: its spatiogram, the points it was built from and
/// the stereo range report. CPU-bound (the matcher uses the rayon pool).
pub fn spatiogram_of_frame(
    frame: &EncodedFrame<'_>,
    params: &PipelineParams,
    stereo: &SgmParams,
    limits: &DecodeLimits,
) -> Result<FrameOutcome> {
    params.validate()?;
    let needs_baseline = !matches!(frame.depth, EncodedDepth::Depth(_));
    frame.camera.validate(needs_baseline)?;
    let left = decode_rgb("left", frame.left, limits)?;
    let (w, h) = (frame.camera.width, frame.camera.height);
    ensure_size("left", left.width, left.height, w, h)?;
    let mut report = None;
    let map = match frame.depth {
        EncodedDepth::Disparity(bytes) => DepthMap::Disparity(decode_map(
            MapKind::Disparity,
            "disparity",
            bytes,
            w,
            h,
            limits,
        )?),
        EncodedDepth::Depth(bytes) => {
            DepthMap::Depth(decode_map(MapKind::Depth, "depth", bytes, w, h, limits)?)
        }
        EncodedDepth::Right(bytes) => {
            let right = decode_rgb("right", bytes, limits)?;
            ensure_size("right", right.width, right.height, w, h)?;
            frame.window.validate(w, h)?;
            let (disparity, searched) = window_disparity(
                &left,
                &right,
                &frame.camera,
                frame.window,
                stereo,
                frame.range,
            )?;
            report = Some(searched);
            DepthMap::Disparity(disparity)
        }
    };
    let input = FrameInput {
        left: &left,
        depth: match &map {
            DepthMap::Disparity(d) => DepthInput::Disparity(d),
            DepthMap::Depth(d) => DepthInput::Depth(d),
        },
        camera: &frame.camera,
        window: frame.window,
        pitch_rad: frame.pitch_rad,
        roll_rad: frame.roll_rad,
    };
    let (spatiogram, points) = landmark_spatiogram(&input, params)?;
    let mut warnings: Vec<Warning> = report.iter().flat_map(|r| r.warnings.clone()).collect();
    warnings.extend(colourless(&left));
    Ok(FrameOutcome {
        spatiogram,
        points,
        stereo: report,
        warnings,
    })
}

/// A decoded per-pixel map.
enum DepthMap {
    Disparity(Vec<f32>),
    Depth(Vec<f32>),
}
