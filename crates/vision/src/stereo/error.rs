//! The stereo matcher's errors: which input, which parameter, and why.

use std::fmt;

/// Which input image an error refers to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ImageSide {
    Left,
    Right,
    /// An image given to a helper such as [`super::rgb_to_gray`].
    Input,
}

impl fmt::Display for ImageSide {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Left => "left image",
            Self::Right => "right image",
            Self::Input => "input image",
        })
    }
}

/// Everything that can go wrong in the stereo module; no function in it panics on bad input.
#[derive(Debug, Clone, PartialEq)]
pub enum StereoError {
    /// Left and right images differ in size.
    SizeMismatch {
        left: (usize, usize),
        right: (usize, usize),
    },
    /// `data.len()` is not `width * height * channels` (or that product overflows).
    DataLength {
        side: ImageSide,
        expected: Option<usize>,
        actual: usize,
    },
    /// The image cannot hold one census window.
    ImageTooSmall {
        width: usize,
        height: usize,
        window: (u32, u32),
    },
    /// The disparity search range does not fit the image width.
    DisparityRange {
        min_disparity: i32,
        num_disparities: u32,
        width: usize,
    },
    /// A field of [`super::SgmParams`] is out of its allowed range.
    InvalidParam {
        field: &'static str,
        reason: &'static str,
    },
    /// The local rayon pool requested by `SgmParams::threads` could not be built.
    ThreadPool(String),
}

impl fmt::Display for StereoError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::SizeMismatch { left, right } => write!(
                f,
                "image sizes differ: left is {}x{}, right is {}x{}",
                left.0, left.1, right.0, right.1
            ),
            Self::DataLength {
                side,
                expected: Some(expected),
                actual,
            } => write!(f, "{side}: data has {actual} bytes, expected {expected}"),
            Self::DataLength {
                side,
                expected: None,
                actual,
            } => write!(
                f,
                "{side}: dimensions overflow usize (data has {actual} bytes)"
            ),
            Self::ImageTooSmall {
                width,
                height,
                window,
            } => write!(
                f,
                "image {width}x{height} is smaller than the {}x{} census window",
                window.0, window.1
            ),
            Self::DisparityRange {
                min_disparity,
                num_disparities,
                width,
            } => write!(
                f,
                "disparity range [{min_disparity}, {min_disparity} + {num_disparities}) \
                 does not fit an image {width} pixels wide"
            ),
            Self::InvalidParam { field, reason } => {
                write!(f, "invalid parameter `{field}`: {reason}")
            }
            Self::ThreadPool(message) => write!(f, "cannot build thread pool: {message}"),
        }
    }
}

impl std::error::Error for StereoError {}
