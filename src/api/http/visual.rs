//! Pictures for dashboards: spatiogram projections and similarity matrices (SVG),
//! and the similarity matrix as JSON.

use super::convert::summary_json;
use axum::extract::{Path, RawQuery, State};
use axum::http::header;
use axum::response::{IntoResponse, Response};
use axum::Json;

use super::dto::*;
use super::extract::{query_pairs, ApiJson};
use super::{ApiResult, AppState};
use crate::api::error::ErrorBody;
use crate::registry::RegistryError;

super::routes! {
    get "/v1/landmarks/{id}/spatiogram.svg" => spatiogram_svg,
    get "/v1/landmarks/{id}/aspects/{aspect_id}/spatiogram.svg" => aspect_spatiogram_svg,
    post "/v1/similarity-matrix" => similarity_matrix,
    get "/v1/similarity-matrix.svg" => similarity_matrix_svg,
}

fn svg_response(svg: String) -> Response {
    ([(header::CONTENT_TYPE, "image/svg+xml")], svg).into_response()
}

/// `?plane=` of the spatiogram pictures (the only parameter they take).
fn plane_param(query: Option<&str>) -> Result<crate::svg::Plane, RegistryError> {
    let mut plane = crate::svg::Plane::Xy;
    for (key, value) in query_pairs(query) {
        match key.as_str() {
            "plane" => {
                plane = crate::svg::Plane::parse(&value)
                    .ok_or_else(|| RegistryError::invalid("plane", "must be xy, xz or yz"))?
            }
            other => {
                return Err(RegistryError::invalid(
                    other,
                    "unknown query parameter (expected plane)",
                ))
            }
        }
    }
    Ok(plane)
}

fn landmark_name(summary: &crate::registry::LandmarkSummary) -> &str {
    if summary.label.is_empty() {
        &summary.landmark_id
    } else {
        &summary.label
    }
}

fn picture(
    title: &str,
    spatiogram: &crate::spatiogram::Spatiogram,
    plane: crate::svg::Plane,
) -> Response {
    svg_response(crate::svg::spatiogram_picture(title, spatiogram, plane))
}

#[utoipa::path(get, path = "/v1/landmarks/{id}/spatiogram.svg", tag = "visual",
    params(("id" = String, Path), ("plane" = Option<String>, Query, description = "xy (front, default) | xz (top) | yz (side)")),
    responses((status = 200, description = "Each bin's components as covariance ellipses in the colour the bin stands for, with a legend", content_type = "image/svg+xml"),
        (status = 400, body = ErrorBody), (status = 404, body = ErrorBody)))]
/// The fused spatiogram drawn as ellipses on a plane (paper Figs. 1c/d).
async fn spatiogram_svg(
    State(s): State<AppState>,
    Path(id): Path<String>,
    RawQuery(query): RawQuery,
) -> ApiResult<Response> {
    let plane = plane_param(query.as_deref())?;
    let d = s.registry.get_landmark(&id).await?;
    Ok(picture(landmark_name(&d.summary), &d.spatiogram, plane))
}

#[utoipa::path(get, path = "/v1/landmarks/{id}/aspects/{aspect_id}/spatiogram.svg", tag = "visual",
    params(("id" = String, Path), ("aspect_id" = String, Path),
        ("plane" = Option<String>, Query, description = "xy (front, default) | xz (top) | yz (side)")),
    responses((status = 200, description = "The aspect's own spatiogram (its view frame) as ellipses, with a legend", content_type = "image/svg+xml"),
        (status = 400, body = ErrorBody), (status = 404, body = ErrorBody)))]
/// One aspect's spatiogram drawn like the fused one, in the aspect's view frame.
async fn aspect_spatiogram_svg(
    State(s): State<AppState>,
    Path((id, aspect_id)): Path<(String, String)>,
    RawQuery(query): RawQuery,
) -> ApiResult<Response> {
    let plane = plane_param(query.as_deref())?;
    let d = s.registry.get_landmark(&id).await?;
    let a = s.registry.get_aspect(&id, &aspect_id).await?;
    let title = format!(
        "{}: aspect of {} at {:.0}\u{b0}",
        landmark_name(&d.summary),
        a.info.provenance.robot_id,
        a.info.view_yaw_deg
    );
    Ok(picture(&title, &a.spatiogram, plane))
}

async fn matrix(
    s: &AppState,
    ids: &[String],
    estimate_yaw: Option<bool>,
) -> Result<SimilarityMatrixResponse, RegistryError> {
    let m = s.registry.similarity_matrix(ids, estimate_yaw).await?;
    Ok(SimilarityMatrixResponse {
        landmarks: m.landmarks.iter().map(summary_json).collect(),
        values: m.values,
        measure: m.measure.as_str().into(),
    })
}

#[utoipa::path(post, path = "/v1/similarity-matrix", tag = "visual", request_body = SimilarityMatrixBody,
    responses((status = 200, body = SimilarityMatrixResponse), (status = 400, body = ErrorBody), (status = 404, body = ErrorBody)))]
/// Pairwise similarities of a set of landmarks (paper Figs. 6–8); row = query, column = entry.
async fn similarity_matrix(
    State(s): State<AppState>,
    ApiJson(b): ApiJson<SimilarityMatrixBody>,
) -> ApiResult<Json<SimilarityMatrixResponse>> {
    Ok(Json(matrix(&s, &b.landmark_ids, b.estimate_yaw).await?))
}

#[utoipa::path(get, path = "/v1/similarity-matrix.svg", tag = "visual",
    params(("ids" = String, Query, description = "comma-separated landmark ids"), ("estimate_yaw" = Option<bool>, Query)),
    responses((status = 200, description = "Heat map", content_type = "image/svg+xml"), (status = 400, body = ErrorBody), (status = 404, body = ErrorBody)))]
/// The similarity matrix as an SVG heat map.
async fn similarity_matrix_svg(
    State(s): State<AppState>,
    RawQuery(query): RawQuery,
) -> ApiResult<Response> {
    let mut ids = Vec::new();
    let mut estimate_yaw = None;
    for (key, value) in query_pairs(query.as_deref()) {
        match key.as_str() {
            "ids" => {
                ids = value
                    .split(',')
                    .filter(|v| !v.is_empty())
                    .map(str::to_string)
                    .collect()
            }
            "estimate_yaw" => {
                estimate_yaw = Some(match value.as_str() {
                    "true" | "1" => true,
                    "false" | "0" => false,
                    _ => {
                        return Err(
                            RegistryError::invalid("estimate_yaw", "must be true or false").into(),
                        )
                    }
                })
            }
            other => {
                return Err(RegistryError::invalid(
                    other,
                    "unknown query parameter (expected ids, estimate_yaw)",
                )
                .into())
            }
        }
    }
    let m = matrix(&s, &ids, estimate_yaw).await?;
    let labels: Vec<String> = m
        .landmarks
        .iter()
        .map(|l| {
            if l.label.is_empty() {
                l.landmark_id.chars().take(8).collect()
            } else {
                l.label.clone()
            }
        })
        .collect();
    let title = format!("landmark similarity ({})", m.measure.as_str());
    let picture = crate::svg::MatrixPicture {
        title: &title,
        labels: &labels,
        values: &m.values,
        cell_px: 48,
    };
    Ok(svg_response(crate::svg::similarity_matrix_svg(&picture)))
}
