//! The one mapping of [`RegistryError`] to each transport. Both matches are
//! exhaustive (no `_` arm), so a new variant forces a decision for REST and gRPC.
//! Internal errors are logged with their cause chain and reported without detail.

use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};
use serde::Serialize;
use tonic::Code;
use tonic_types::{ErrorDetails, StatusExt};

use crate::registry::RegistryError;

fn log_internal(e: &RegistryError) {
    if let RegistryError::Internal(inner) = e {
        let mut chain = inner.to_string();
        let mut source = inner.source();
        while let Some(s) = source {
            chain.push_str(": ");
            chain.push_str(&s.to_string());
            source = s.source();
        }
        tracing::error!(error = %chain, "internal error");
    }
}

/// What a client may see of an error.
fn public_message(e: &RegistryError) -> String {
    match e {
        RegistryError::Internal(_) => "internal error".to_string(),
        other => other.to_string(),
    }
}

pub fn http_status(e: &RegistryError) -> StatusCode {
    match e {
        RegistryError::InvalidArgument { .. } => StatusCode::BAD_REQUEST,
        RegistryError::Unprocessable { .. } => StatusCode::UNPROCESSABLE_ENTITY,
        RegistryError::TooLarge { .. } => StatusCode::PAYLOAD_TOO_LARGE,
        RegistryError::UnsupportedMediaType { .. } => StatusCode::UNSUPPORTED_MEDIA_TYPE,
        RegistryError::NotFound { .. } => StatusCode::NOT_FOUND,
        RegistryError::Conflict { .. } => StatusCode::CONFLICT,
        RegistryError::Unauthenticated(_) => StatusCode::UNAUTHORIZED,
        RegistryError::PermissionDenied(_) => StatusCode::FORBIDDEN,
        RegistryError::Unavailable(_) | RegistryError::DeadlineExceeded(_) => {
            StatusCode::SERVICE_UNAVAILABLE
        }
        RegistryError::Internal(_) => StatusCode::INTERNAL_SERVER_ERROR,
    }
}

pub fn grpc_code(e: &RegistryError) -> Code {
    match e {
        RegistryError::InvalidArgument { .. }
        | RegistryError::Unprocessable { .. }
        | RegistryError::UnsupportedMediaType { .. } => Code::InvalidArgument,
        RegistryError::TooLarge { .. } => Code::ResourceExhausted,
        RegistryError::NotFound { .. } => Code::NotFound,
        RegistryError::Conflict { .. } => Code::AlreadyExists,
        RegistryError::Unauthenticated(_) => Code::Unauthenticated,
        RegistryError::PermissionDenied(_) => Code::PermissionDenied,
        RegistryError::Unavailable(_) => Code::Unavailable,
        RegistryError::DeadlineExceeded(_) => Code::DeadlineExceeded,
        RegistryError::Internal(_) => Code::Internal,
    }
}

/// gRPC status with the same message as REST; invalid fields as BadRequest details.
pub fn to_status(e: RegistryError) -> tonic::Status {
    log_internal(&e);
    let code = grpc_code(&e);
    let message = public_message(&e);
    match e.field() {
        Some(field) => {
            let details = ErrorDetails::with_bad_request_violation(field, message.clone());
            tonic::Status::with_error_details(code, message, details)
        }
        None => tonic::Status::new(code, message),
    }
}

/// The REST error body of SPEC §8.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct ErrorBody {
    pub error: ErrorInfo,
}

#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct ErrorInfo {
    /// Stable machine-readable code, e.g. `invalid_argument`, `not_found`.
    pub code: String,
    pub message: String,
    /// `{"field": "..."}` when one input field is at fault.
    pub details: serde_json::Value,
}

/// A registry error on its way out of a REST handler.
#[derive(Debug)]
pub struct ApiError(pub RegistryError);

impl From<RegistryError> for ApiError {
    fn from(e: RegistryError) -> Self {
        Self(e)
    }
}

impl ApiError {
    /// The SPEC §8 error body (also what an SSE `error` event carries).
    pub fn body(&self) -> ErrorBody {
        let details = match self.0.field() {
            Some(f) => serde_json::json!({ "field": f }),
            None => serde_json::json!({}),
        };
        ErrorBody {
            error: ErrorInfo {
                code: self.0.code().to_string(),
                message: public_message(&self.0),
                details,
            },
        }
    }
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        log_internal(&self.0);
        (http_status(&self.0), axum::Json(self.body())).into_response()
    }
}
