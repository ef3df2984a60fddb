//! The registry's resources over REST: frames, landmarks and their aspects,
//! queries and comparisons, and the change feed.

use std::convert::Infallible;

use crate::api::error::ApiError;
use crate::api::feed::FeedItem;
use axum::extract::FromRequest;
use axum::response::sse::{Event, KeepAlive, Sse};
use futures_util::{Stream, StreamExt};

use super::convert::{
    aspect_json, built_json, event_json, ingest_json, landmark_json, query_json, sensor_json,
    summary_json,
};
use crate::api::convert::{added, compared, created};
use crate::registry::{
    AddAspectRequest, CompareRequest, CreateLandmarkRequest, IngestFrameRequest, Probe,
    SpatiogramRef,
};
use axum::extract::{Path, RawQuery, Request, State};
use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};
use axum::{Extension, Json};

use super::dto::*;
use super::extract::{self, frame_upload, page_params, query_request, ApiJson};
use super::{ApiResult, AppState};
use crate::api::error::ErrorBody;
use crate::auth::Principal;
use crate::registry::RegistryError;
use crate::wire::{spatiogram_from_pb, spatiogram_to_pb};

super::routes! {
    post "/v1/spatiograms" => build_spatiogram,
    post "/v1/frames" => ingest_frame,
    post "/v1/landmarks" => create_landmark,
    get "/v1/landmarks" => list_landmarks,
    get "/v1/landmarks/{id}" => get_landmark,
    delete "/v1/landmarks/{id}" => delete_landmark,
    post "/v1/landmarks/{id}/aspects" => add_aspect,
    get "/v1/landmarks/{id}/aspects" => list_aspects,
    get "/v1/landmarks/{id}/aspects/{aspect_id}" => get_aspect,
    post "/v1/query" => query,
    post "/v1/compare" => compare,
    get "/v1/events" => watch_landmarks,
    get "/v1/events/recent" => recent_events,
    put "/v1/sensors/{id}" => register_sensor,
    get "/v1/sensors/{id}" => get_sensor,
    get "/v1/sensors" => list_sensors,
}

#[utoipa::path(post, path = "/v1/spatiograms", tag = "frames",
    request_body(content = FrameUpload, content_type = "multipart/form-data"),
    responses((status = 200, body = BuildSpatiogramResponse),
        (status = 400, body = ErrorBody), (status = 413, body = ErrorBody), (status = 422, body = ErrorBody)))]
/// A frame in, its spatiogram (and what the frame warned of) out; nothing is stored.
async fn build_spatiogram(
    State(s): State<AppState>,
    req: Request,
) -> ApiResult<Json<BuildSpatiogramResponse>> {
    let (frame, _) = frame_upload(req, &s).await?;
    let (spatiogram, _, warnings) = s.registry.build_spatiogram(frame).await?;
    Ok(Json(built_json(&spatiogram, &warnings)))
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
    let (frame, meta) = frame_upload(req, &s).await?;
    let result = s
        .registry
        .ingest_frame(IngestFrameRequest {
            frame,
            provenance: caller.claim(extract::provenance(meta.provenance))?,
            mode: meta.mode,
            landmark_id: meta.landmark_id,
            label: meta.label,
            view_yaw_deg: meta.view_yaw_deg,
            observation_id: meta.observation_id,
        })
        .await?;
    Ok(Json(ingest_json(&result)))
}

#[utoipa::path(post, path = "/v1/landmarks", tag = "landmarks", request_body = CreateLandmarkBody,
    responses((status = 201, body = CreateLandmarkResponse), (status = 400, body = ErrorBody), (status = 409, body = ErrorBody), (status = 413, body = ErrorBody)))]
/// A new landmark from a prebuilt spatiogram.
async fn create_landmark(
    Extension(caller): Extension<Principal>,
    State(s): State<AppState>,
    ApiJson(b): ApiJson<CreateLandmarkBody>,
) -> ApiResult<Response> {
    let result = s
        .registry
        .create_landmark(CreateLandmarkRequest {
            label: b.label,
            spatiogram: spatiogram_from_pb("spatiogram", &b.spatiogram)?,
            provenance: caller.claim(extract::provenance(b.provenance))?,
            view_yaw_deg: b.view_yaw_deg,
            observation_id: b.observation_id,
        })
        .await?;
    Ok((StatusCode::CREATED, Json(created(&result))).into_response())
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
    let result = s
        .registry
        .add_aspect(AddAspectRequest {
            landmark_id: id,
            spatiogram: spatiogram_from_pb("spatiogram", &b.spatiogram)?,
            provenance: caller.claim(extract::provenance(b.provenance))?,
            view_yaw_deg: b.view_yaw_deg,
            observation_id: b.observation_id,
        })
        .await?;
    Ok(Json(added(&result)))
}

#[utoipa::path(post, path = "/v1/query", tag = "query", request_body = QueryBody,
    responses((status = 200, body = QueryResponse), (status = 400, body = ErrorBody), (status = 413, body = ErrorBody)))]
/// Top-k similar landmarks with the estimated yaw. JSON with a spatiogram, or
/// multipart with a frame and the query fields in `meta`.
async fn query(State(s): State<AppState>, req: Request) -> ApiResult<Json<QueryResponse>> {
    let request = if extract::is_multipart(&req) {
        let (frame, meta) = frame_upload(req, &s).await?;
        query_request(Probe::Frame(Box::new(frame)), meta.query)
    } else {
        let ApiJson(b) = ApiJson::<QueryBody>::from_request(req, &s)
            .await
            .map_err(|e| e.0)?;
        let spatiogram = spatiogram_from_pb("spatiogram", &b.spatiogram)?;
        query_request(Probe::Spatiogram(spatiogram), b.options)
    };
    Ok(Json(query_json(&s.registry.query(request).await?)))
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
    State(s): State<AppState>,
    ApiJson(b): ApiJson<CompareBody>,
) -> ApiResult<Json<CompareResponse>> {
    let result = s
        .registry
        .compare(CompareRequest {
            a: spatiogram_ref("a", b.a)?,
            b: spatiogram_ref("b", b.b)?,
            estimate_yaw: b.estimate_yaw,
        })
        .await?;
    Ok(Json(compared(&result)))
}

#[utoipa::path(get, path = "/v1/landmarks", tag = "landmarks",
    params(("limit" = Option<u32>, Query, description = "page size (default 50)"),
        ("cursor" = Option<String>, Query, description = "next_cursor of the previous page, with the same sort and order"),
        ("robot_id" = Option<String>, Query, description = "only landmarks with an aspect of this robot"),
        ("sensor_id" = Option<String>, Query, description = "only landmarks with an aspect of this sensor (with robot_id: the same aspect)"),
        ("label" = Option<String>, Query, description = "a case-insensitive substring of the label"),
        ("since" = Option<String>, Query, description = "RFC 3339: last update at or after"),
        ("until" = Option<String>, Query, description = "RFC 3339: last update at or before"),
        ("sort" = Option<String>, Query, description = "updated_at | created_at (default) | label | aspects; ties by id"),
        ("order" = Option<String>, Query, description = "asc (default) | desc")),
    responses((status = 200, body = LandmarkListResponse), (status = 400, body = ErrorBody)))]
/// A page of landmarks, filtered and sorted (default: oldest first).
async fn list_landmarks(
    State(s): State<AppState>,
    RawQuery(query): RawQuery,
) -> ApiResult<Json<LandmarkListResponse>> {
    let page = s
        .registry
        .list_landmarks(extract::list_params(query.as_deref())?)
        .await?;
    Ok(Json(LandmarkListResponse {
        landmarks: page.items.iter().map(summary_json).collect(),
        next_cursor: page.next_cursor,
    }))
}

#[utoipa::path(get, path = "/v1/landmarks/{id}", tag = "landmarks", params(("id" = String, Path)),
    responses((status = 200, body = LandmarkJson), (status = 400, body = ErrorBody), (status = 404, body = ErrorBody)))]
/// One landmark with its fused spatiogram.
async fn get_landmark(
    State(s): State<AppState>,
    Path(id): Path<String>,
) -> ApiResult<Json<LandmarkJson>> {
    let d = s.registry.get_landmark(&id).await?;
    Ok(Json(landmark_json(&d)))
}

#[utoipa::path(get, path = "/v1/landmarks/{id}/aspects", tag = "landmarks",
    params(("id" = String, Path), ("limit" = Option<u32>, Query), ("cursor" = Option<String>, Query)),
    responses((status = 200, body = AspectListResponse), (status = 400, body = ErrorBody), (status = 404, body = ErrorBody)))]
/// A page of a landmark's aspects with their provenance.
async fn list_aspects(
    State(s): State<AppState>,
    Path(id): Path<String>,
    RawQuery(query): RawQuery,
) -> ApiResult<Json<AspectListResponse>> {
    let (limit, cursor) = page_params(query.as_deref())?;
    let page = s.registry.list_aspects(&id, limit, cursor).await?;
    Ok(Json(AspectListResponse {
        aspects: page.items.iter().map(aspect_json).collect(),
        next_cursor: page.next_cursor,
    }))
}

#[utoipa::path(get, path = "/v1/landmarks/{id}/aspects/{aspect_id}", tag = "landmarks",
    params(("id" = String, Path), ("aspect_id" = String, Path)),
    responses((status = 200, body = AspectDetailJson), (status = 400, body = ErrorBody), (status = 404, body = ErrorBody)))]
/// One aspect with its provenance and its own spatiogram (in its view frame, before
/// the rotation by its yaw).
async fn get_aspect(
    State(s): State<AppState>,
    Path((id, aspect_id)): Path<(String, String)>,
) -> ApiResult<Json<AspectDetailJson>> {
    let a = s.registry.get_aspect(&id, &aspect_id).await?;
    Ok(Json(AspectDetailJson {
        aspect: aspect_json(&a.info),
        spatiogram: spatiogram_to_pb(&a.spatiogram),
    }))
}

#[utoipa::path(delete, path = "/v1/landmarks/{id}", tag = "landmarks", params(("id" = String, Path)),
    responses((status = 204), (status = 400, body = ErrorBody), (status = 404, body = ErrorBody)))]
/// Delete a landmark and its aspects.
async fn delete_landmark(
    State(s): State<AppState>,
    Path(id): Path<String>,
) -> ApiResult<StatusCode> {
    s.registry.delete_landmark(&id).await?;
    Ok(StatusCode::NO_CONTENT)
}

#[utoipa::path(get, path = "/v1/events/recent", tag = "landmarks",
    params(("limit" = Option<u32>, Query, description = "How many of the newest stored events (default limits.default_page)")),
    responses((status = 200, body = RecentEventsResponse), (status = 400, body = ErrorBody)))]
/// The newest stored events, oldest first: what a page shows before its feed
/// (`/v1/events`, or gRPC `WatchLandmarks` with `after`) brings live ones.
async fn recent_events(
    State(s): State<AppState>,
    RawQuery(query): RawQuery,
) -> ApiResult<Json<RecentEventsResponse>> {
    let (limit, cursor) = page_params(query.as_deref())?;
    if cursor.is_some() {
        return Err(RegistryError::invalid("cursor", "recent events have no pages").into());
    }
    let events = s.registry.recent_events(limit).await?;
    Ok(Json(RecentEventsResponse {
        events: events.iter().map(event_json).collect(),
    }))
}

#[utoipa::path(get, path = "/v1/events", tag = "landmarks",
    params(("last-event-id" = Option<u64>, Header, description = "Replay the stored events after this sequence number first (what a reconnecting EventSource sends)"),
        ("after" = Option<u64>, Query, description = "The same as a query parameter")),
    responses((status = 200, description = "Server-sent events: `created`, `fused`, `deleted`, `rebuilt`, data an EventJson; `lagged` when events were dropped", content_type = "text/event-stream"),
        (status = 400, body = ErrorBody)))]
/// The change feed as server-sent events: the stored events after
/// `Last-Event-ID` (or `?after=`) first, then live ones.
async fn watch_landmarks(
    Extension(caller): Extension<Principal>,
    State(s): State<AppState>,
    headers: axum::http::HeaderMap,
    RawQuery(query): RawQuery,
) -> ApiResult<Sse<impl Stream<Item = Result<Event, Infallible>>>> {
    let from_query = form_urlencoded::parse(query.as_deref().unwrap_or("").as_bytes())
        .find(|(k, _)| k == "after")
        .map(|(_, v)| ("after", v.into_owned()));
    let from_header = headers
        .get("last-event-id")
        .map(|v| ("last-event-id", v.to_str().unwrap_or("?").to_string()));
    let after = from_query
        .or(from_header)
        .map(|(field, v)| {
            v.trim()
                .parse::<i64>()
                .ok()
                .filter(|n| *n >= 0)
                .ok_or_else(|| {
                    RegistryError::invalid(
                        field,
                        format!("{v:?} is not an event's sequence number"),
                    )
                })
        })
        .transpose()?;
    let stream = crate::api::feed::feed(&s.registry, &s.auth, &caller, after).map(|item| {
        Ok(match item {
            FeedItem::Event(e) => Event::default()
                .event(e.kind.as_str())
                .id(e.sequence.to_string())
                .json_data(event_json(&e))
                .unwrap_or_else(|_| Event::default().comment("unserialisable event")),
            FeedItem::Lagged(n) => Event::default()
                .event("lagged")
                .data(format!("{n} events were dropped; re-read the listing")),
            FeedItem::Ended(refused) => Event::default()
                .event("error")
                .json_data(ApiError(refused).body())
                .unwrap_or_else(|_| Event::default().event("error")),
        })
    });
    Ok(Sse::new(stream).keep_alive(KeepAlive::default()))
}

#[utoipa::path(put, path = "/v1/sensors/{id}", tag = "sensors", request_body = RegisterSensorBody,
    params(("id" = String, Path, description = "sensor id")),
    responses((status = 200, body = SensorJson), (status = 400, body = ErrorBody), (status = 403, body = ErrorBody), (status = 409, body = ErrorBody)))]
/// Register (or re-register) a sensor: frames naming it may leave out the camera;
/// its mount height enables the ground filter, its depth range picks the stereo range.
async fn register_sensor(
    Extension(caller): Extension<Principal>,
    State(s): State<AppState>,
    Path(id): Path<String>,
    ApiJson(b): ApiJson<RegisterSensorBody>,
) -> ApiResult<Json<SensorJson>> {
    let sensor = s
        .registry
        .register_sensor(crate::registry::RegisterSensorRequest {
            sensor_id: id,
            robot_id: caller.claim_robot(&b.robot_id)?,
            camera: crate::vision::Camera::from(&b.camera),
            mount_height_m: b.mount_height_m,
            depth_range_m: b.depth_range_m,
        })
        .await?;
    Ok(Json(sensor_json(&sensor)))
}

#[utoipa::path(get, path = "/v1/sensors/{id}", tag = "sensors", params(("id" = String, Path)),
    responses((status = 200, body = SensorJson), (status = 400, body = ErrorBody), (status = 404, body = ErrorBody)))]
/// One sensor.
async fn get_sensor(
    State(s): State<AppState>,
    Path(id): Path<String>,
) -> ApiResult<Json<SensorJson>> {
    Ok(Json(sensor_json(&s.registry.get_sensor(&id).await?)))
}

#[utoipa::path(get, path = "/v1/sensors", tag = "sensors",
    params(("limit" = Option<u32>, Query), ("cursor" = Option<String>, Query)),
    responses((status = 200, body = SensorListResponse), (status = 400, body = ErrorBody)))]
/// Sensors in id order: registered ones and those only seen in provenance.
async fn list_sensors(
    State(s): State<AppState>,
    RawQuery(query): RawQuery,
) -> ApiResult<Json<SensorListResponse>> {
    let (limit, cursor) = page_params(query.as_deref())?;
    let page = s.registry.list_sensors(limit, cursor).await?;
    Ok(Json(SensorListResponse {
        sensors: page.items.iter().map(sensor_json).collect(),
        next_cursor: page.next_cursor,
    }))
}
