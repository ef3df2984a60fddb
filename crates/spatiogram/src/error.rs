//! The one error type of the pure core.

/// What went wrong in the spatiogram core.
///
/// `field` is a path in the shape of the spatiogram JSON (SPEC §8), e.g.
/// `channels[1].bins[4].components[0].cov`, so the API layer can hand it to the
/// client unchanged.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SpatiogramError {
    #[error("{field}: {reason}")]
    Invalid { field: String, reason: String },
    #[error("binning schemes differ: {left} vs {right}")]
    SchemeMismatch { left: String, right: String },
}

impl SpatiogramError {
    pub fn invalid(field: impl Into<String>, reason: impl Into<String>) -> Self {
        Self::Invalid {
            field: field.into(),
            reason: reason.into(),
        }
    }

    /// Prefix the field path with the enclosing element, e.g. `bins[3]` + `n`
    /// becomes `bins[3].n`.
    pub fn within(self, prefix: &str) -> Self {
        match self {
            Self::Invalid { field, reason } => Self::Invalid {
                field: if field.is_empty() {
                    prefix.to_string()
                } else {
                    format!("{prefix}.{field}")
                },
                reason,
            },
            other => other,
        }
    }

    /// The offending field, if the error names one.
    pub fn field(&self) -> Option<&str> {
        match self {
            Self::Invalid { field, .. } => Some(field),
            Self::SchemeMismatch { .. } => Some("scheme"),
        }
    }
}

pub type Result<T, E = SpatiogramError> = std::result::Result<T, E>;

/// Check that every number is finite, naming the field otherwise.
pub(crate) fn ensure_finite(field: &str, values: &[f64]) -> Result<()> {
    if values.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(SpatiogramError::invalid(field, "must be finite numbers"))
    }
}
