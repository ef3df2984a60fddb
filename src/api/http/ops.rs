//! Operations endpoints, open to probes without a key: liveness, readiness,
//! Prometheus metrics and the OpenAPI document.

use std::sync::atomic::Ordering;

use utoipa::OpenApi;

use super::router::ApiDoc;
use crate::api::metrics;
use axum::extract::State;
use axum::http::{header, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Json;

use super::dto::*;
use super::AppState;

super::routes! {
    get "/healthz" => healthz,
    get "/readyz" => readyz,
    get "/metrics" => metrics_text,
    get "/openapi.json" => openapi_json,
}

#[utoipa::path(get, path = "/healthz", tag = "operations", responses((status = 200, body = StatusJson)))]
/// Liveness: the process answers.
async fn healthz() -> Json<StatusJson> {
    Json(StatusJson {
        status: "ok".into(),
    })
}

#[utoipa::path(get, path = "/readyz", tag = "operations", responses((status = 200, body = StatusJson), (status = 503, body = StatusJson)))]
/// Readiness: the index is loaded and the server is not shutting down.
async fn readyz(State(s): State<AppState>) -> (StatusCode, Json<StatusJson>) {
    if s.ready.load(Ordering::Relaxed) {
        (
            StatusCode::OK,
            Json(StatusJson {
                status: "ready".into(),
            }),
        )
    } else {
        (
            StatusCode::SERVICE_UNAVAILABLE,
            Json(StatusJson {
                status: "not ready".into(),
            }),
        )
    }
}

#[utoipa::path(get, path = "/metrics", tag = "operations", responses((status = 200, description = "Prometheus text format", content_type = "text/plain")))]
/// Prometheus metrics.
async fn metrics_text(State(s): State<AppState>) -> Response {
    let (landmarks, bytes) = s.registry.index_stats().await;
    let body = metrics::render(landmarks, bytes);
    ([(header::CONTENT_TYPE, "text/plain; version=0.0.4")], body).into_response()
}

#[utoipa::path(get, path = "/openapi.json", tag = "operations",
    responses((status = 200, description = "This document", content_type = "application/json")))]
/// The OpenAPI document of this API.
async fn openapi_json() -> Response {
    (
        [(header::CONTENT_TYPE, "application/json")],
        ApiDoc::openapi().to_pretty_json().unwrap_or_default(),
    )
        .into_response()
}
