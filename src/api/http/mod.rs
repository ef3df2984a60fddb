//! The REST adapter (axum): decode, one registry call, encode. JSON bodies,
//! multipart frame uploads, SSE for the change feed, the SPEC §8 error shape.

pub mod dto;
pub(crate) mod extract;

use std::convert::Infallible;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

use axum::extract::{DefaultBodyLimit, FromRequest, Path, RawQuery, Request, State};
use axum::http::{header, HeaderValue, Method, StatusCode};
use axum::response::sse::{Event, KeepAlive, Sse};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use axum::{Extension, Json, Router};
use futures_util::{Stream, StreamExt};
use tokio_stream::wrappers::BroadcastStream;
use tower_http::cors::{AllowOrigin, CorsLayer};
use utoipa::OpenApi;

use self::dto::*;
use self::extract::{frame_upload, page_params, ApiJson};
use super::error::{ApiError, ErrorBody};
use super::metrics::{self, observe, Transport};
use crate::auth::{Authenticator, KeyInfo, Principal};
use crate::domain;
use crate::registry::{
    AddAspectRequest, CompareRequest, CreateLandmarkRequest, Probe, QueryRequest, Registry,
    RegistryError, SpatiogramRef,
};
use crate::wire::{pb, spatiogram_from_pb, spatiogram_to_pb};

/// Settings of the REST server.
#[derive(Debug, Clone, PartialEq)]
pub struct HttpConfig {
    /// Largest request body (frames are multipart uploads): *default* 32 MiB.
    pub max_request_bytes: usize,
    /// Origins allowed by CORS (`*` for any); empty = no CORS headers.
    pub cors_origins: Vec<String>,
}

impl Default for HttpConfig {
    fn default() -> Self {
        Self {
            max_request_bytes: 32 * 1024 * 1024,
            cors_origins: Vec::new(),
        }
    }
}

#[derive(Clone)]
pub struct AppState {
    pub registry: Arc<Registry>,
    pub auth: Arc<Authenticator>,
    /// False while starting or shutting down (`/readyz`).
    pub ready: Arc<AtomicBool>,
}

type ApiResult<T> = Result<T, ApiError>;

async fn http<T>(
    caller: &Principal,
    operation: &'static str,
    work: impl std::future::Future<Output = Result<T, RegistryError>>,
) -> ApiResult<T> {
    Ok(observe(Transport::Http, operation, caller, work).await?)
}

/// Who is calling: the key in the headers, checked against the keys in memory.
/// Refused credentials end here; the role check happens per operation.
async fn authenticate(
    State(auth): State<Arc<Authenticator>>,
    mut req: Request,
    next: axum::middleware::Next,
) -> Response {
    let peer = req
        .extensions()
        .get::<axum::extract::ConnectInfo<super::tls::Peer>>()
        .map(|c| c.0 .0);
    let headers = req.headers();
    let credential = crate::auth::credential(|name| headers.get(name)?.to_str().ok());
    match auth.authenticate(credential, peer) {
        Ok(principal) => {
            req.extensions_mut().insert(principal);
            next.run(req).await
        }
        Err(e) => ApiError::from(e).into_response(),
    }
}

pub fn router(state: AppState, config: &HttpConfig) -> Router {
    let auth = state.auth.clone();
    let api = Router::new()
        .route("/v1/spatiograms", post(build_spatiogram))
        .route("/v1/frames", post(ingest_frame))
        .route("/v1/landmarks", post(create_landmark).get(list_landmarks))
        .route(
            "/v1/landmarks/{id}",
            get(get_landmark).delete(delete_landmark),
        )
        .route(
            "/v1/landmarks/{id}/aspects",
            post(add_aspect).get(list_aspects),
        )
        .route("/v1/query", post(query))
        .route("/v1/compare", post(compare))
        .route("/v1/events", get(events))
        .route("/v1/landmarks/{id}/spatiogram.svg", get(spatiogram_svg))
        .route("/v1/similarity-matrix", post(similarity_matrix))
        .route("/v1/similarity-matrix.svg", get(similarity_matrix_svg))
        .route("/v1/landmarks/{id}/rebuild", post(rebuild_landmark))
        .route("/v1/admin/backup", post(backup))
        .route("/v1/admin/export", get(export))
        .route("/v1/admin/import", post(import))
        .route("/v1/admin/keys", post(create_key).get(list_keys))
        .route("/v1/admin/keys/{id}", axum::routing::delete(revoke_key))
        .route("/healthz", get(healthz))
        .route("/readyz", get(readyz))
        .route("/metrics", get(metrics_text))
        .route("/openapi.json", get(openapi_json))
        .layer(DefaultBodyLimit::max(config.max_request_bytes))
        .layer(axum::middleware::from_fn_with_state(auth, authenticate))
        .with_state(state);
    match cors(&config.cors_origins) {
        Some(layer) => api.layer(layer),
        None => api,
    }
}

fn cors(origins: &[String]) -> Option<CorsLayer> {
    if origins.is_empty() {
        return None;
    }
    let allow = if origins.iter().any(|o| o == "*") {
        AllowOrigin::any()
    } else {
        AllowOrigin::list(origins.iter().filter_map(|o| HeaderValue::from_str(o).ok()))
    };
    Some(
        CorsLayer::new()
            .allow_origin(allow)
            .allow_methods([Method::GET, Method::POST, Method::DELETE])
            .allow_headers([header::CONTENT_TYPE, header::AUTHORIZATION])
            .max_age(Duration::from_secs(600)),
    )
}

fn pose_json(p: &domain::Pose) -> PoseJson {
    PoseJson {
        x: p.x,
        y: p.y,
        z: p.z,
        yaw_deg: p.yaw_deg,
        orientation: p.quaternion,
    }
}

pub(crate) fn pose_of(p: &PoseJson) -> domain::Pose {
    domain::Pose {
        x: p.x,
        y: p.y,
        z: p.z,
        yaw_deg: p.yaw_deg,
        quaternion: p.orientation,
    }
}

fn ingest_json(r: &crate::registry::IngestResult) -> IngestResponse {
    IngestResponse {
        landmark_id: r.landmark_id.clone(),
        aspect_id: r.aspect_id.clone(),
        created: r.created,
        view_yaw_deg: r.view_yaw_deg,
        yaw_source: r.yaw_source.as_str().into(),
        similarity: r.similarity,
        points: r.points,
    }
}

fn summary_json(s: &crate::registry::LandmarkSummary) -> LandmarkSummaryJson {
    LandmarkSummaryJson {
        landmark_id: s.landmark_id.clone(),
        label: s.label.clone(),
        aspects: s.aspects,
        updated_at: domain::format_time(s.updated_at_ms),
    }
}

#[utoipa::path(post, path = "/v1/spatiograms", tag = "frames",
    request_body(content = FrameUpload, content_type = "multipart/form-data"),
    responses((status = 200, body = pb::Spatiogram), (status = 400, body = ErrorBody), (status = 413, body = ErrorBody), (status = 422, body = ErrorBody)))]
/// A frame in, its spatiogram out; nothing is stored.
async fn build_spatiogram(
    Extension(caller): Extension<Principal>,
    State(s): State<AppState>,
    req: Request,
) -> ApiResult<Json<pb::Spatiogram>> {
    http(&caller, "build_spatiogram", async {
        let (frame, _) = frame_upload(req, &s).await?;
        let (spatiogram, _) = s.registry.build_spatiogram(frame).await?;
        Ok(Json(spatiogram_to_pb(&spatiogram)))
    })
    .await
}

#[utoipa::path(post, path = "/v1/frames", tag = "frames",
    request_body(content = FrameUpload, content_type = "multipart/form-data"),
    responses((status = 200, body = IngestResponse), (status = 400, body = ErrorBody), (status = 404, body = ErrorBody),
        (status = 409, body = ErrorBody), (status = 413, body = ErrorBody), (status = 422, body = ErrorBody)))]
/// A frame with provenance: create a landmark, fuse into a named one, or auto.
async fn ingest_frame(
    Extension(caller): Extension<Principal>,
    State(s): State<AppState>,
    req: Request,
) -> ApiResult<Json<IngestResponse>> {
    http(&caller, "ingest_frame", async {
        let (frame, meta) = frame_upload(req, &s).await?;
        let result = s
            .registry
            .ingest_frame(crate::registry::IngestFrameRequest {
                frame,
                provenance: caller.claim(extract::provenance(
                    &meta.robot_id,
                    &meta.sensor_id,
                    meta.pose.as_ref(),
                    &meta.captured_at,
                ))?,
                mode: meta.mode,
                landmark_id: meta.landmark_id,
                label: meta.label,
                view_yaw_deg: meta.view_yaw_deg,
                observation_id: meta.observation_id,
            })
            .await?;
        Ok(Json(ingest_json(&result)))
    })
    .await
}

#[utoipa::path(post, path = "/v1/landmarks", tag = "landmarks", request_body = CreateLandmarkBody,
    responses((status = 201, body = CreateLandmarkResponse), (status = 400, body = ErrorBody), (status = 409, body = ErrorBody), (status = 413, body = ErrorBody)))]
/// A new landmark from a prebuilt spatiogram.
async fn create_landmark(
    Extension(caller): Extension<Principal>,
    State(s): State<AppState>,
    ApiJson(b): ApiJson<CreateLandmarkBody>,
) -> ApiResult<Response> {
    http(&caller, "create_landmark", async {
        let result = s
            .registry
            .create_landmark(CreateLandmarkRequest {
                label: b.label,
                spatiogram: spatiogram_from_pb("spatiogram", &b.spatiogram)?,
                provenance: caller.claim(extract::provenance(
                    &b.robot_id,
                    &b.sensor_id,
                    b.pose.as_ref(),
                    &b.captured_at,
                ))?,
                view_yaw_deg: b.view_yaw_deg,
                observation_id: b.observation_id,
            })
            .await?;
        let body = CreateLandmarkResponse {
            landmark_id: result.landmark_id,
            aspect_id: result.aspect_id,
        };
        Ok((StatusCode::CREATED, Json(body)).into_response())
    })
    .await
}

#[utoipa::path(post, path = "/v1/landmarks/{id}/aspects", tag = "landmarks", request_body = AddAspectBody,
    params(("id" = String, Path, description = "landmark id")),
    responses((status = 200, body = AddAspectResponse), (status = 400, body = ErrorBody), (status = 404, body = ErrorBody), (status = 409, body = ErrorBody)))]
/// Fuse a prebuilt spatiogram into a landmark.
async fn add_aspect(
    Extension(caller): Extension<Principal>,
    State(s): State<AppState>,
    Path(id): Path<String>,
    ApiJson(b): ApiJson<AddAspectBody>,
) -> ApiResult<Json<AddAspectResponse>> {
    http(&caller, "add_aspect", async {
        let result = s
            .registry
            .add_aspect(AddAspectRequest {
                landmark_id: id,
                spatiogram: spatiogram_from_pb("spatiogram", &b.spatiogram)?,
                provenance: caller.claim(extract::provenance(
                    &b.robot_id,
                    &b.sensor_id,
                    b.pose.as_ref(),
                    &b.captured_at,
                ))?,
                view_yaw_deg: b.view_yaw_deg,
                observation_id: b.observation_id,
            })
            .await?;
        Ok(Json(AddAspectResponse {
            landmark_id: result.landmark_id,
            aspect_id: result.aspect_id,
            view_yaw_deg: result.view_yaw_deg,
            yaw_source: result.yaw_source.as_str().into(),
        }))
    })
    .await
}

#[utoipa::path(post, path = "/v1/query", tag = "query", request_body = QueryBody,
    responses((status = 200, body = QueryResponse), (status = 400, body = ErrorBody), (status = 413, body = ErrorBody)))]
/// Top-k similar landmarks with the estimated yaw. JSON with a spatiogram, or
/// multipart with a frame and the query fields in `meta`.
async fn query(
    Extension(caller): Extension<Principal>,
    State(s): State<AppState>,
    req: Request,
) -> ApiResult<Json<QueryResponse>> {
    http(&caller, "query", async {
        let (probe, k, estimate_yaw, measure, filter, origin_search, min_similarity) =
            if extract::is_multipart(&req) {
                let (frame, meta) = frame_upload(req, &s).await?;
                (
                    Probe::Frame(Box::new(frame)),
                    meta.k,
                    meta.estimate_yaw,
                    meta.measure,
                    meta.filter,
                    meta.origin_search,
                    meta.min_similarity,
                )
            } else {
                let ApiJson(b) = ApiJson::<QueryBody>::from_request(req, &s)
                    .await
                    .map_err(|e| e.0)?;
                let spatiogram = spatiogram_from_pb("spatiogram", &b.spatiogram)?;
                (
                    Probe::Spatiogram(spatiogram),
                    b.k,
                    b.estimate_yaw,
                    b.measure,
                    b.filter,
                    b.origin_search,
                    b.min_similarity,
                )
            };
        let result = s
            .registry
            .query(QueryRequest {
                probe,
                k,
                estimate_yaw,
                measure,
                filter: extract::filter(filter)?,
                origin_search,
                min_similarity,
            })
            .await?;
        Ok(Json(QueryResponse {
            matches: result
                .matches
                .iter()
                .map(|m| MatchJson {
                    landmark_id: m.landmark_id.clone(),
                    label: m.label.clone(),
                    similarity: m.similarity,
                    yaw_deg: m.yaw_deg,
                    yaw_confidence: m.yaw_confidence,
                    runner_up_yaw_deg: m.runner_up_yaw_deg,
                })
                .collect(),
            measure: crate::registry::measure_name(result.measure).into(),
        }))
    })
    .await
}

fn spatiogram_ref(field: &str, r: SpatiogramRefJson) -> Result<SpatiogramRef, RegistryError> {
    Ok(match r {
        SpatiogramRefJson::Landmark { landmark_id } => SpatiogramRef::Landmark(landmark_id),
        SpatiogramRefJson::Inline(s) => SpatiogramRef::Spatiogram(spatiogram_from_pb(field, &s)?),
    })
}

#[utoipa::path(post, path = "/v1/compare", tag = "query", request_body = CompareBody,
    responses((status = 200, body = CompareResponse), (status = 400, body = ErrorBody), (status = 404, body = ErrorBody)))]
/// Two spatiograms (or landmarks): similarity, yaw and the similarity-versus-yaw curve.
async fn compare(
    Extension(caller): Extension<Principal>,
    State(s): State<AppState>,
    ApiJson(b): ApiJson<CompareBody>,
) -> ApiResult<Json<CompareResponse>> {
    http(&caller, "compare", async {
        let result = s
            .registry
            .compare(CompareRequest {
                a: spatiogram_ref("a", b.a)?,
                b: spatiogram_ref("b", b.b)?,
                estimate_yaw: b.estimate_yaw,
            })
            .await?;
        Ok(Json(CompareResponse {
            similarity: result.similarity,
            normalized_similarity: result.normalized_similarity,
            yaw_deg: result.yaw_deg,
            curve: result
                .curve
                .iter()
                .map(|&(yaw_deg, similarity)| CurvePointJson {
                    yaw_deg,
                    similarity,
                })
                .collect(),
        }))
    })
    .await
}

#[utoipa::path(get, path = "/v1/landmarks", tag = "landmarks",
    params(("limit" = Option<u32>, Query), ("cursor" = Option<String>, Query)),
    responses((status = 200, body = LandmarkListResponse), (status = 400, body = ErrorBody)))]
/// A page of landmarks, oldest first.
async fn list_landmarks(
    Extension(caller): Extension<Principal>,
    State(s): State<AppState>,
    RawQuery(query): RawQuery,
) -> ApiResult<Json<LandmarkListResponse>> {
    http(&caller, "list_landmarks", async {
        let (limit, cursor) = page_params(query.as_deref())?;
        let page = s.registry.list_landmarks(limit, cursor).await?;
        Ok(Json(LandmarkListResponse {
            landmarks: page.items.iter().map(summary_json).collect(),
            next_cursor: page.next_cursor,
        }))
    })
    .await
}

#[utoipa::path(get, path = "/v1/landmarks/{id}", tag = "landmarks", params(("id" = String, Path)),
    responses((status = 200, body = LandmarkJson), (status = 400, body = ErrorBody), (status = 404, body = ErrorBody)))]
/// One landmark with its fused spatiogram.
async fn get_landmark(
    Extension(caller): Extension<Principal>,
    State(s): State<AppState>,
    Path(id): Path<String>,
) -> ApiResult<Json<LandmarkJson>> {
    http(&caller, "get_landmark", async {
        let d = s.registry.get_landmark(&id).await?;
        Ok(Json(landmark_json(&d)))
    })
    .await
}

#[utoipa::path(get, path = "/v1/landmarks/{id}/aspects", tag = "landmarks",
    params(("id" = String, Path), ("limit" = Option<u32>, Query), ("cursor" = Option<String>, Query)),
    responses((status = 200, body = AspectListResponse), (status = 400, body = ErrorBody), (status = 404, body = ErrorBody)))]
/// A page of a landmark's aspects with their provenance.
async fn list_aspects(
    Extension(caller): Extension<Principal>,
    State(s): State<AppState>,
    Path(id): Path<String>,
    RawQuery(query): RawQuery,
) -> ApiResult<Json<AspectListResponse>> {
    http(&caller, "list_aspects", async {
        let (limit, cursor) = page_params(query.as_deref())?;
        let page = s.registry.list_aspects(&id, limit, cursor).await?;
        Ok(Json(AspectListResponse {
            aspects: page
                .items
                .iter()
                .map(|a| AspectJson {
                    aspect_id: a.id.clone(),
                    robot_id: a.provenance.robot_id.clone(),
                    sensor_id: a.provenance.sensor_id.clone(),
                    pose: a.provenance.pose.as_ref().map(pose_json),
                    view_yaw_deg: a.view_yaw_deg,
                    yaw_source: a.yaw_source.as_str().into(),
                    captured_at: domain::format_time(a.provenance.captured_at_ms),
                    points: a.points,
                    observation_id: a.observation_id.clone(),
                })
                .collect(),
            next_cursor: page.next_cursor,
        }))
    })
    .await
}

#[utoipa::path(delete, path = "/v1/landmarks/{id}", tag = "landmarks", params(("id" = String, Path)),
    responses((status = 204), (status = 400, body = ErrorBody), (status = 404, body = ErrorBody)))]
/// Delete a landmark and its aspects.
async fn delete_landmark(
    Extension(caller): Extension<Principal>,
    State(s): State<AppState>,
    Path(id): Path<String>,
) -> ApiResult<StatusCode> {
    http(&caller, "delete_landmark", async {
        s.registry.delete_landmark(&id).await?;
        Ok(StatusCode::NO_CONTENT)
    })
    .await
}

#[utoipa::path(get, path = "/v1/events", tag = "landmarks",
    responses((status = 200, description = "Server-sent events: `created`, `fused`, `deleted`, `rebuilt`, data an EventJson", content_type = "text/event-stream")))]
/// The change feed as server-sent events, from now on.
async fn events(
    Extension(caller): Extension<Principal>,
    State(s): State<AppState>,
) -> ApiResult<Sse<impl Stream<Item = Result<Event, Infallible>>>> {
    caller.authorize("watch_landmarks")?;
    let closing = s.registry.closing();
    let stream = BroadcastStream::new(s.registry.subscribe())
        .take_until(closing)
        .map(|item| {
            Ok(match item {
                Ok(e) => {
                    let json = EventJson {
                        sequence: e.sequence,
                        kind: e.kind.as_str().into(),
                        landmark_id: e.landmark_id.clone(),
                        aspect_id: e.aspect_id.clone(),
                        version: e.version,
                        at: domain::format_time(e.at_ms),
                    };
                    Event::default()
                        .event(e.kind.as_str())
                        .id(e.sequence.to_string())
                        .json_data(json)
                        .unwrap_or_else(|_| Event::default().comment("unserialisable event"))
                }
                Err(tokio_stream::wrappers::errors::BroadcastStreamRecvError::Lagged(n)) => {
                    Event::default()
                        .event("lagged")
                        .data(format!("{n} events were dropped; re-read the listing"))
                }
            })
        });
    Ok(Sse::new(stream).keep_alive(KeepAlive::default()))
}

#[utoipa::path(post, path = "/v1/landmarks/{id}/rebuild", tag = "admin", params(("id" = String, Path)),
    responses((status = 200, body = LandmarkJson), (status = 400, body = ErrorBody), (status = 404, body = ErrorBody)))]
/// Recompute a landmark's entry from its stored aspects with the current fusion parameters.
async fn rebuild_landmark(
    Extension(caller): Extension<Principal>,
    State(s): State<AppState>,
    Path(id): Path<String>,
) -> ApiResult<Json<LandmarkJson>> {
    http(&caller, "rebuild_landmark", async {
        let d = s.registry.rebuild(&id).await?;
        Ok(Json(landmark_json(&d)))
    })
    .await
}

#[utoipa::path(post, path = "/v1/admin/backup", tag = "admin", request_body = BackupBody,
    responses((status = 200, body = BackupResponse), (status = 400, body = ErrorBody), (status = 409, body = ErrorBody)))]
/// An online, consistent copy of the database into the backup directory.
async fn backup(
    Extension(caller): Extension<Principal>,
    State(s): State<AppState>,
    ApiJson(b): ApiJson<BackupBody>,
) -> ApiResult<Json<BackupResponse>> {
    http(&caller, "backup", async {
        let path = s.registry.backup_named(&b.name).await?;
        Ok(Json(BackupResponse {
            path: path.display().to_string(),
        }))
    })
    .await
}

#[utoipa::path(get, path = "/v1/admin/export", tag = "admin",
    responses((status = 200, description = "The export document (format landmark-registry-export/1)", content_type = "application/json")))]
/// Every landmark with its aspects and provenance, spatiograms in the SPEC shape.
async fn export(
    Extension(caller): Extension<Principal>,
    State(s): State<AppState>,
) -> ApiResult<Json<crate::wire::json::ExportDocument>> {
    http(&caller, "export", async {
        Ok(Json(s.registry.export().await?))
    })
    .await
}

#[utoipa::path(post, path = "/v1/admin/import", tag = "admin",
    request_body(content = String, description = "An export document", content_type = "application/json"),
    responses((status = 200, body = ImportResponse), (status = 400, body = ErrorBody), (status = 413, body = ErrorBody)))]
/// Import an export document: all validated first; existing ids are skipped.
async fn import(
    Extension(caller): Extension<Principal>,
    State(s): State<AppState>,
    ApiJson(doc): ApiJson<crate::wire::json::ExportDocument>,
) -> ApiResult<Json<ImportResponse>> {
    http(&caller, "import", async {
        let report = s.registry.import(doc).await?;
        Ok(Json(ImportResponse {
            imported: report.imported,
            skipped_existing: report.skipped_existing,
        }))
    })
    .await
}

fn landmark_json(d: &crate::registry::LandmarkDetail) -> LandmarkJson {
    let summary = summary_json(&d.summary);
    LandmarkJson {
        landmark_id: summary.landmark_id,
        label: summary.label,
        aspects: summary.aspects,
        updated_at: summary.updated_at,
        created_at: domain::format_time(d.created_at_ms),
        version: d.version,
        position: d.position,
        spatiogram: spatiogram_to_pb(&d.spatiogram),
    }
}

fn query_pairs(query: Option<&str>) -> impl Iterator<Item = (&str, &str)> {
    query
        .unwrap_or_default()
        .split('&')
        .filter(|p| !p.is_empty())
        .map(|p| p.split_once('=').unwrap_or((p, "")))
}

fn svg_response(svg: String) -> Response {
    ([(header::CONTENT_TYPE, "image/svg+xml")], svg).into_response()
}

#[utoipa::path(get, path = "/v1/landmarks/{id}/spatiogram.svg", tag = "visual",
    params(("id" = String, Path), ("plane" = Option<String>, Query, description = "xy (front, default) | xz (top) | yz (side)")),
    responses((status = 200, description = "Each bin's components as covariance ellipses in the bin's colour", content_type = "image/svg+xml"),
        (status = 400, body = ErrorBody), (status = 404, body = ErrorBody)))]
/// The fused spatiogram drawn as ellipses on a plane (paper Figs. 1c/d).
async fn spatiogram_svg(
    Extension(caller): Extension<Principal>,
    State(s): State<AppState>,
    Path(id): Path<String>,
    RawQuery(query): RawQuery,
) -> ApiResult<Response> {
    http(&caller, "spatiogram_svg", async {
        let mut plane = crate::svg::Plane::Xy;
        for (key, value) in query_pairs(query.as_deref()) {
            match key {
                "plane" => {
                    plane = crate::svg::Plane::parse(value)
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
        let d = s.registry.get_landmark(&id).await?;
        let blobs = crate::svg::spatiogram_blobs(&d.spatiogram);
        let title = if d.summary.label.is_empty() {
            d.summary.landmark_id.clone()
        } else {
            d.summary.label.clone()
        };
        Ok(svg_response(crate::svg::spatiogram_svg(
            &crate::svg::SpatiogramPicture::new(&title, &blobs, plane),
        )))
    })
    .await
}

async fn matrix(
    s: &AppState,
    ids: &[String],
    estimate_yaw: Option<bool>,
) -> Result<SimilarityMatrixResponse, RegistryError> {
    let (summaries, values) = s.registry.similarity_matrix(ids, estimate_yaw).await?;
    Ok(SimilarityMatrixResponse {
        landmarks: summaries.iter().map(summary_json).collect(),
        values,
    })
}

#[utoipa::path(post, path = "/v1/similarity-matrix", tag = "visual", request_body = SimilarityMatrixBody,
    responses((status = 200, body = SimilarityMatrixResponse), (status = 400, body = ErrorBody), (status = 404, body = ErrorBody)))]
/// Pairwise similarities of a set of landmarks (paper Figs. 6–8); row = query, column = entry.
async fn similarity_matrix(
    Extension(caller): Extension<Principal>,
    State(s): State<AppState>,
    ApiJson(b): ApiJson<SimilarityMatrixBody>,
) -> ApiResult<Json<SimilarityMatrixResponse>> {
    http(&caller, "similarity_matrix", async {
        Ok(Json(matrix(&s, &b.landmark_ids, b.estimate_yaw).await?))
    })
    .await
}

#[utoipa::path(get, path = "/v1/similarity-matrix.svg", tag = "visual",
    params(("ids" = String, Query, description = "comma-separated landmark ids"), ("estimate_yaw" = Option<bool>, Query)),
    responses((status = 200, description = "Heat map", content_type = "image/svg+xml"), (status = 400, body = ErrorBody), (status = 404, body = ErrorBody)))]
/// The similarity matrix as an SVG heat map.
async fn similarity_matrix_svg(
    Extension(caller): Extension<Principal>,
    State(s): State<AppState>,
    RawQuery(query): RawQuery,
) -> ApiResult<Response> {
    http(&caller, "similarity_matrix_svg", async {
        let mut ids = Vec::new();
        let mut estimate_yaw = None;
        for (key, value) in query_pairs(query.as_deref()) {
            match key {
                "ids" => {
                    ids = value
                        .split(',')
                        .filter(|v| !v.is_empty())
                        .map(str::to_string)
                        .collect()
                }
                "estimate_yaw" => {
                    estimate_yaw = Some(match value {
                        "true" | "1" => true,
                        "false" | "0" => false,
                        _ => {
                            return Err(RegistryError::invalid(
                                "estimate_yaw",
                                "must be true or false",
                            ))
                        }
                    })
                }
                other => {
                    return Err(RegistryError::invalid(
                        other,
                        "unknown query parameter (expected ids, estimate_yaw)",
                    ))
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
        let picture = crate::svg::MatrixPicture {
            title: "landmark similarity",
            labels: &labels,
            values: &m.values,
            cell_px: 48,
        };
        Ok(svg_response(crate::svg::similarity_matrix_svg(&picture)))
    })
    .await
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

fn key_json(k: &KeyInfo) -> ApiKeyJson {
    ApiKeyJson {
        key_id: k.key_id.clone(),
        name: k.name.clone(),
        role: k.role.as_str().into(),
        robot_id: k.robot_id.clone(),
        created_at: domain::format_time(k.created_at_ms),
        expires_at: k.expires_at_ms.map(domain::format_time),
        revoked_at: k.revoked_at_ms.map(domain::format_time),
    }
}

#[utoipa::path(post, path = "/v1/admin/keys", tag = "admin", request_body = CreateKeyBody,
    responses((status = 201, body = CreateKeyResponse), (status = 400, body = ErrorBody), (status = 403, body = ErrorBody)))]
/// Create an API key; the secret is in this response only.
async fn create_key(
    Extension(caller): Extension<Principal>,
    State(s): State<AppState>,
    ApiJson(b): ApiJson<CreateKeyBody>,
) -> ApiResult<Response> {
    http(&caller, "create_api_key", async {
        let new = crate::auth::NewKey::parse(
            &b.name,
            &b.role,
            b.robot_id.as_deref().unwrap_or(""),
            b.expires_at.as_deref().unwrap_or(""),
        )?;
        let (key, secret) = s.auth.create_key(new).await?;
        let body = CreateKeyResponse {
            key: key_json(&key),
            secret,
        };
        Ok((StatusCode::CREATED, Json(body)).into_response())
    })
    .await
}

#[utoipa::path(get, path = "/v1/admin/keys", tag = "admin",
    responses((status = 200, body = KeysResponse), (status = 403, body = ErrorBody)))]
/// Every API key, without secrets.
async fn list_keys(
    Extension(caller): Extension<Principal>,
    State(s): State<AppState>,
) -> ApiResult<Json<KeysResponse>> {
    http(&caller, "list_api_keys", async {
        let keys = s.auth.list_keys().await?;
        Ok(Json(KeysResponse {
            keys: keys.iter().map(key_json).collect(),
        }))
    })
    .await
}

#[utoipa::path(delete, path = "/v1/admin/keys/{id}", tag = "admin", params(("id" = String, Path)),
    responses((status = 200, body = ApiKeyJson), (status = 404, body = ErrorBody)))]
/// Revoke an API key; it stops working at once.
async fn revoke_key(
    Extension(caller): Extension<Principal>,
    State(s): State<AppState>,
    Path(id): Path<String>,
) -> ApiResult<Json<ApiKeyJson>> {
    http(&caller, "revoke_api_key", async {
        Ok(Json(key_json(&s.auth.revoke_key(&id).await?)))
    })
    .await
}

#[utoipa::path(get, path = "/metrics", tag = "operations", responses((status = 200, description = "Prometheus text format", content_type = "text/plain")))]
/// Prometheus metrics.
async fn metrics_text(State(s): State<AppState>) -> Response {
    let (landmarks, bytes) = s.registry.index_stats().await;
    let body = metrics::render(landmarks, bytes);
    ([(header::CONTENT_TYPE, "text/plain; version=0.0.4")], body).into_response()
}

/// The OpenAPI document of this API, generated from the handlers and types.
#[derive(OpenApi)]
#[openapi(
    info(
        title = "landmark-registry",
        description = "A landmark registry for robot teams: mixture-of-Gaussians terrain spatiograms, fused views, top-k with yaw."
    ),
    paths(
        build_spatiogram,
        ingest_frame,
        create_landmark,
        add_aspect,
        query,
        compare,
        list_landmarks,
        get_landmark,
        list_aspects,
        delete_landmark,
        events,
        create_key,
        list_keys,
        revoke_key,
        healthz,
        readyz,
        metrics_text
    ),
    components(schemas(
        pb::Spatiogram,
        pb::Channel,
        pb::Bin,
        pb::Component,
        ErrorBody,
        FrameMeta,
        FrameUpload
    ))
)]
pub struct ApiDoc;

async fn openapi_json() -> Response {
    (
        [(header::CONTENT_TYPE, "application/json")],
        ApiDoc::openapi().to_pretty_json().unwrap_or_default(),
    )
        .into_response()
}
