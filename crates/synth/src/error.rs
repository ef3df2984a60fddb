//! The renderer's one error type, plus the small validators that produce it.

use std::fmt;

/// Why a scene, rig, view or option set was rejected. `field` is a path such as
/// `"rig.fx"` or `"scene.landmark.primitives[2].shape.radius"`.
#[derive(Debug, Clone, PartialEq)]
pub enum SynthError {
    /// A number is not finite or lies outside its valid range.
    InvalidParameter {
        field: String,
        value: f64,
        expected: &'static str,
    },
    /// A rotation matrix is not orthonormal with determinant +1.
    NotARotation { field: String },
    /// No catalogue landmark has this name.
    UnknownLandmark { name: String },
}

impl fmt::Display for SynthError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SynthError::InvalidParameter {
                field,
                value,
                expected,
            } => write!(f, "invalid {field} = {value}: expected {expected}"),
            SynthError::NotARotation { field } => {
                write!(f, "invalid {field}: not a proper rotation matrix")
            }
            SynthError::UnknownLandmark { name } => {
                write!(f, "no catalogue landmark is called {name:?}")
            }
        }
    }
}

impl std::error::Error for SynthError {}

pub(crate) type Result<T> = std::result::Result<T, SynthError>;

fn reject(field: &str, value: f64, expected: &'static str) -> Result<()> {
    Err(SynthError::InvalidParameter {
        field: field.to_owned(),
        value,
        expected,
    })
}

pub(crate) fn finite(field: &str, value: f64) -> Result<()> {
    if value.is_finite() {
        Ok(())
    } else {
        reject(field, value, "a finite number")
    }
}

pub(crate) fn positive(field: &str, value: f64) -> Result<()> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        reject(field, value, "a finite number > 0")
    }
}

/// `lo <= value <= hi`; `expected` spells the range for the message.
pub(crate) fn within(
    field: &str,
    value: f64,
    lo: f64,
    hi: f64,
    expected: &'static str,
) -> Result<()> {
    if value.is_finite() && (lo..=hi).contains(&value) {
        Ok(())
    } else {
        reject(field, value, expected)
    }
}

/// `lo < value < hi`.
pub(crate) fn strictly_within(
    field: &str,
    value: f64,
    lo: f64,
    hi: f64,
    expected: &'static str,
) -> Result<()> {
    if value.is_finite() && value > lo && value < hi {
        Ok(())
    } else {
        reject(field, value, expected)
    }
}
