//! Frames to spatiograms: decoding, the camera model, stereo matching and the
//! paper's landmark pipeline.
//!
//! Pure: no async and no I/O beyond decoding bytes handed to it.

pub mod camera;
pub mod decode;
pub mod error;
pub mod frame;
pub mod image;
pub mod pipeline;
pub mod range;
pub mod stereo;

pub use camera::{Camera, MAX_IMAGE_SIDE};
pub use decode::{decode_map, decode_rgb, image_size, DecodeLimits, MapKind};
pub use error::{Result, VisionError};
pub use frame::{disparity_of_pair, spatiogram_of_frame, EncodedDepth, EncodedFrame, FrameOutcome};
pub use image::{RgbImage, Window};
pub use pipeline::{
    landmark_points, landmark_spatiogram, relative_luma, CentreDepth, CentreStatistic, DepthInput,
    FrameInput, GroundFilter, LandmarkPoints, OriginMode, PipelineParams, PointReport, Recipe,
};
pub use range::{matcher_volume_bound, window_disparity, RangePolicy, RangeReport, Warning};
pub use stereo::{
    match_pair, rgb_to_gray, DisparityMap, GrayImage, SgmMatcher, SgmParams, StereoError,
};
