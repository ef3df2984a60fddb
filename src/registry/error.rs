//! The one transport-neutral error of the application layer. `api/` maps it
//! exhaustively to HTTP status + JSON and to gRPC status.

use crate::spatiogram::SpatiogramError;
use crate::store::StoreError;
use crate::vision::VisionError;

#[derive(Debug, thiserror::Error)]
pub enum RegistryError {
    /// Malformed input (400 / INVALID_ARGUMENT); `field` names it.
    #[error("{field}: {message}")]
    InvalidArgument { field: String, message: String },
    /// Well-formed input that cannot be processed, e.g. a window with no valid
    /// depth (422 / INVALID_ARGUMENT).
    #[error("{field}: {message}")]
    Unprocessable { field: String, message: String },
    /// Input above a configured size limit (413 / RESOURCE_EXHAUSTED).
    #[error("{field}: {message}")]
    TooLarge { field: String, message: String },
    /// A body in a format the operation does not take, e.g. JSON sent as
    /// `text/plain` (415 / INVALID_ARGUMENT); `field` is `content-type`.
    #[error("{field}: {message}")]
    UnsupportedMediaType { field: String, message: String },
    #[error("{what} {id} not found")]
    NotFound { what: &'static str, id: String },
    /// The same observation id with a different payload, or an id that exists
    /// (409 / ALREADY_EXISTS).
    #[error("{message}")]
    Conflict { field: String, message: String },
    #[error("{0}")]
    Unauthenticated(String),
    /// A caller whose key may not do this (403 / PERMISSION_DENIED); `field` names
    /// what was refused: `role` (the key's role is too low), `robot_id` (a robot
    /// key writing as another robot), `origin` (a page of another site).
    #[error("{message}")]
    PermissionDenied { field: String, message: String },
    /// Shutting down, or a dependency is not ready (503 / UNAVAILABLE).
    #[error("{0}")]
    Unavailable(String),
    /// The request's compute ran past its deadline and was stopped (503 /
    /// DEADLINE_EXCEEDED): asking again the same way will not help.
    #[error("{0}")]
    DeadlineExceeded(String),
    /// Anything else; logged with its cause, reported to clients without details.
    #[error("internal error")]
    Internal(#[source] Box<dyn std::error::Error + Send + Sync>),
}

pub type Result<T, E = RegistryError> = std::result::Result<T, E>;

impl RegistryError {
    pub fn invalid(field: impl Into<String>, message: impl Into<String>) -> Self {
        Self::InvalidArgument {
            field: field.into(),
            message: message.into(),
        }
    }

    pub fn denied(field: impl Into<String>, message: impl Into<String>) -> Self {
        Self::PermissionDenied {
            field: field.into(),
            message: message.into(),
        }
    }

    pub fn internal(e: impl std::error::Error + Send + Sync + 'static) -> Self {
        Self::Internal(Box::new(e))
    }

    /// The offending input field, when there is one.
    pub fn field(&self) -> Option<&str> {
        match self {
            Self::InvalidArgument { field, .. }
            | Self::Unprocessable { field, .. }
            | Self::TooLarge { field, .. }
            | Self::UnsupportedMediaType { field, .. }
            | Self::Conflict { field, .. }
            | Self::PermissionDenied { field, .. } => Some(field),
            _ => None,
        }
    }

    /// A stable machine-readable code (the JSON error's `code`).
    pub fn code(&self) -> &'static str {
        match self {
            Self::InvalidArgument { .. } => "invalid_argument",
            Self::Unprocessable { .. } => "unprocessable",
            Self::TooLarge { .. } => "too_large",
            Self::UnsupportedMediaType { .. } => "unsupported_media_type",
            Self::NotFound { .. } => "not_found",
            Self::Conflict { .. } => "conflict",
            Self::Unauthenticated(_) => "unauthenticated",
            Self::PermissionDenied { .. } => "permission_denied",
            Self::Unavailable(_) => "unavailable",
            Self::DeadlineExceeded(_) => "deadline_exceeded",
            Self::Internal(_) => "internal",
        }
    }

    /// Prefix the field path (e.g. `frame` + `window` → `frame.window`).
    pub fn within(self, prefix: &str) -> Self {
        let join = |field: String| {
            if field.is_empty() {
                prefix.to_string()
            } else {
                format!("{prefix}.{field}")
            }
        };
        match self {
            Self::InvalidArgument { field, message } => Self::InvalidArgument {
                field: join(field),
                message,
            },
            Self::Unprocessable { field, message } => Self::Unprocessable {
                field: join(field),
                message,
            },
            Self::TooLarge { field, message } => Self::TooLarge {
                field: join(field),
                message,
            },
            other => other,
        }
    }
}

impl From<SpatiogramError> for RegistryError {
    fn from(e: SpatiogramError) -> Self {
        let field = e.field().unwrap_or("spatiogram").to_string();
        let message = match &e {
            SpatiogramError::Invalid { reason, .. } => reason.clone(),
            other => other.to_string(),
        };
        Self::InvalidArgument { field, message }
    }
}

impl From<crate::wire::meta::JsonError> for RegistryError {
    fn from(e: crate::wire::meta::JsonError) -> Self {
        Self::InvalidArgument {
            field: e.field,
            message: format!("invalid JSON: {}", e.message),
        }
    }
}

impl From<VisionError> for RegistryError {
    fn from(e: VisionError) -> Self {
        match e {
            VisionError::Invalid { field, reason } if field == "window" => Self::Unprocessable {
                field,
                message: reason,
            },
            VisionError::Invalid { field, reason } => Self::InvalidArgument {
                field,
                message: reason,
            },
            VisionError::Decode { field, reason } => Self::InvalidArgument {
                field,
                message: format!("cannot decode: {reason}"),
            },
            e @ VisionError::TooLarge { .. } => Self::TooLarge {
                field: e.field().unwrap_or_default().to_string(),
                message: e.to_string(),
            },
            VisionError::Spatiogram(e) => e.into(),
        }
    }
}

impl From<StoreError> for RegistryError {
    fn from(e: StoreError) -> Self {
        match e {
            StoreError::Unsupported(message) => Self::Unprocessable {
                field: "database".into(),
                message: message.into(),
            },
            // the database (a PostgreSQL server, most likely) is out of reach:
            // the client may retry, unlike after a fault of ours
            StoreError::Database(
                e @ (sqlx::Error::PoolTimedOut | sqlx::Error::PoolClosed | sqlx::Error::Io(_)),
            ) => Self::Unavailable(format!("the database is unreachable ({e}); retry shortly")),
            StoreError::VersionConflict(id) => Self::Conflict {
                field: "landmark_id".into(),
                message: format!("landmark {id} changed while this request ran; retry it"),
            },
            e => Self::internal(e),
        }
    }
}
