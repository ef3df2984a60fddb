//! The vision pipeline's error type.

use spatiogram::SpatiogramError;

/// What went wrong turning a frame into a spatiogram. `field` names the input
/// (e.g. `left`, `disparity`, `camera.fx`, `window`, `params.z_threshold_m`).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum VisionError {
    #[error("{field}: {reason}")]
    Invalid { field: String, reason: String },
    /// Image or depth bytes that are corrupt, truncated or of the wrong format.
    #[error("{field}: cannot decode: {reason}")]
    Decode { field: String, reason: String },
    /// Dimensions above the configured cap (decompression bombs, typos).
    #[error("{field}: {width}×{height} exceeds the limit of {max_width}×{max_height} ({max_pixels} pixels)")]
    TooLarge {
        field: String,
        width: u64,
        height: u64,
        max_width: u32,
        max_height: u32,
        max_pixels: u64,
    },
    #[error(transparent)]
    Spatiogram(#[from] SpatiogramError),
}

impl VisionError {
    pub fn invalid(field: impl Into<String>, reason: impl Into<String>) -> Self {
        Self::Invalid {
            field: field.into(),
            reason: reason.into(),
        }
    }

    pub fn decode(field: impl Into<String>, reason: impl Into<String>) -> Self {
        Self::Decode {
            field: field.into(),
            reason: reason.into(),
        }
    }

    pub fn field(&self) -> Option<&str> {
        match self {
            Self::Invalid { field, .. }
            | Self::Decode { field, .. }
            | Self::TooLarge { field, .. } => Some(field),
            Self::Spatiogram(e) => e.field(),
        }
    }
}

pub type Result<T, E = VisionError> = std::result::Result<T, E>;
