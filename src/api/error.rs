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
        RegistryError::PermissionDenied { .. } => StatusCode::FORBIDDEN,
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
        RegistryError::PermissionDenied { .. } => Code::PermissionDenied,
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

/// Whether a gRPC outcome is the server's fault (its request log line at ERROR)
/// rather than the caller's (INFO): the codes whose REST counterparts are 5xx,
/// which REST's trace layer (`ServerErrorsAsFailures`) logs at ERROR.
pub fn grpc_server_fault(code: Code) -> bool {
    matches!(
        code,
        Code::Internal
            | Code::Unknown
            | Code::DataLoss
            | Code::Unavailable
            | Code::DeadlineExceeded
    )
}

/// The canonical name of a gRPC code (`INVALID_ARGUMENT`, `NOT_FOUND`, ...).
pub fn grpc_code_name(code: Code) -> String {
    let mut name = String::new();
    for (i, c) in format!("{code:?}").chars().enumerate() {
        if c.is_ascii_uppercase() && i > 0 {
            name.push('_');
        }
        name.push(c.to_ascii_uppercase());
    }
    name
}

/// One frame's error in an `IngestFrames` stream: what [`to_status`] makes of it
/// as a message — the code's canonical name, the message, and the field at fault
/// (`details.field`, the BadRequest violation of a unary call).
pub fn to_stream_error(e: RegistryError) -> crate::wire::pb::Error {
    let status = to_status(e);
    let details = status
        .get_details_bad_request()
        .into_iter()
        .flat_map(|b| b.field_violations)
        .take(1)
        .map(|v| ("field".to_string(), v.field))
        .collect();
    crate::wire::pb::Error {
        code: grpc_code_name(status.code()),
        message: status.message().to_string(),
        details,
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

/// The code of the error a REST response answers (a response extension): the
/// outcome the route layer counts in the metrics.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ErrorCode(pub &'static str);

impl From<RegistryError> for ApiError {
    fn from(e: RegistryError) -> Self {
        Self(e)
    }
}

/// A spatiogram of a request that is not valid (`spatiogram_from_pb`).
impl From<crate::spatiogram::SpatiogramError> for ApiError {
    fn from(e: crate::spatiogram::SpatiogramError) -> Self {
        Self(e.into())
    }
}

impl ApiError {
    /// The SPEC §8 error body (also what an SSE `error` event carries).
    pub fn body(&self) -> ErrorBody {
        ErrorBody::new(self.0.code(), public_message(&self.0), self.0.field())
    }
}

impl ErrorBody {
    /// `details` is `{"field": field}`, or `{}` when no one field is at fault.
    pub fn new(code: &str, message: String, field: Option<&str>) -> Self {
        let details = match field {
            Some(f) => serde_json::json!({ "field": f }),
            None => serde_json::json!({}),
        };
        ErrorBody {
            error: ErrorInfo {
                code: code.to_string(),
                message,
                details,
            },
        }
    }
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        log_internal(&self.0);
        let status = http_status(&self.0);
        let mut response = (status, axum::Json(self.body())).into_response();
        response.extensions_mut().insert(ErrorCode(self.0.code()));
        if status == StatusCode::PAYLOAD_TOO_LARGE {
            // The rest of the body may be unread, so the connection cannot carry
            // another request: say so, or a client reusing it sees a reset.
            response.headers_mut().insert(
                axum::http::header::CONNECTION,
                axum::http::HeaderValue::from_static("close"),
            );
        }
        response
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn canonical_code_names() {
        assert_eq!(grpc_code_name(Code::InvalidArgument), "INVALID_ARGUMENT");
        assert_eq!(grpc_code_name(Code::NotFound), "NOT_FOUND");
        assert_eq!(grpc_code_name(Code::Ok), "OK");
        assert_eq!(grpc_code_name(Code::DeadlineExceeded), "DEADLINE_EXCEEDED");
    }

    #[test]
    fn stream_errors_carry_the_unary_code_message_and_field() {
        let e = to_stream_error(RegistryError::invalid("frame.window", "is required"));
        assert_eq!(e.code, "INVALID_ARGUMENT");
        assert_eq!(e.message, "frame.window: is required");
        assert_eq!(e.details["field"], "frame.window");
        let e = to_stream_error(RegistryError::internal(std::io::Error::other(
            "disk on fire",
        )));
        assert_eq!(
            (e.code.as_str(), e.message.as_str()),
            ("INTERNAL", "internal error")
        );
        assert!(e.details.is_empty());
    }

    /// Client errors are INFO on both transports; what is 5xx on REST is ERROR on gRPC.
    #[test]
    fn faults_are_the_same_on_both_transports() {
        let all = [
            RegistryError::invalid("f", "bad"),
            RegistryError::Unprocessable {
                field: "f".into(),
                message: "m".into(),
            },
            RegistryError::NotFound {
                what: "landmark",
                id: "x".into(),
            },
            RegistryError::Unauthenticated("no key".into()),
            RegistryError::denied("role", "viewer"),
            RegistryError::Unavailable("shutting down".into()),
            RegistryError::DeadlineExceeded("too long".into()),
            RegistryError::internal(std::io::Error::other("boom")),
        ];
        for e in &all {
            assert_eq!(
                grpc_server_fault(grpc_code(e)),
                http_status(e).is_server_error(),
                "{e:?}"
            );
        }
        assert!(!grpc_server_fault(Code::NotFound));
        assert!(grpc_server_fault(Code::Internal));
    }
}
