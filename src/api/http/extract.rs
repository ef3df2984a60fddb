//! Request decoding with errors in the registry's terms (field names, the SPEC
//! error shape) instead of axum's plain-text rejections.

use axum::body::Bytes;
use axum::extract::{FromRequest, Multipart, Request};
use axum::http::{header, StatusCode};
use serde::de::DeserializeOwned;

use super::dto::{FilterJson, FrameMeta, ProvenanceJson, QueryOptionsJson};
use super::AppState;
use crate::api::error::ApiError;
use crate::registry::{
    DepthSource, Frame, ListLandmarksRequest, Probe, ProvenanceInput, QueryFilter, QueryRequest,
    Region, RegistryError,
};
use crate::vision::{Camera, Window};

fn too_large(field: &str, message: impl Into<String>) -> RegistryError {
    RegistryError::TooLarge {
        field: field.into(),
        message: message.into(),
    }
}

/// Parse JSON, naming the offending field by its path (e.g. `spatiogram.channels[0].bins`).
pub fn parse_json<T: DeserializeOwned>(prefix: &str, bytes: &[u8]) -> Result<T, RegistryError> {
    Ok(crate::wire::meta::parse_json(prefix, bytes)?)
}

/// `Json<T>` with registry-shaped errors.
pub struct ApiJson<T>(pub T);

/// JSON bodies must say so: a browser may send `text/plain` (or a form) to any
/// site without asking first (no CORS preflight), so accepting those would let
/// any web page post JSON here.
fn ensure_json(req: &Request) -> Result<(), RegistryError> {
    let ctype = req
        .headers()
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .unwrap_or_default();
    let essence = ctype
        .split(';')
        .next()
        .unwrap_or_default()
        .trim()
        .to_ascii_lowercase();
    if essence == "application/json"
        || (essence.starts_with("application/") && essence.ends_with("+json"))
    {
        Ok(())
    } else {
        Err(RegistryError::UnsupportedMediaType {
            field: "content-type".into(),
            message: format!(
                "this operation takes JSON: send content-type: application/json (got {:?})",
                if ctype.is_empty() { "nothing" } else { ctype }
            ),
        })
    }
}

impl<T: DeserializeOwned> FromRequest<AppState> for ApiJson<T> {
    type Rejection = ApiError;

    async fn from_request(req: Request, state: &AppState) -> Result<Self, Self::Rejection> {
        ensure_json(&req)?;
        let bytes = Bytes::from_request(req, state).await.map_err(|e| {
            if e.status() == StatusCode::PAYLOAD_TOO_LARGE {
                ApiError(too_large(
                    "body",
                    "request body is larger than the configured limit",
                ))
            } else {
                ApiError(RegistryError::invalid("body", e.body_text()))
            }
        })?;
        Ok(Self(parse_json("", &bytes)?))
    }
}

pub fn is_multipart(req: &Request) -> bool {
    req.headers()
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .is_some_and(|v| v.starts_with("multipart/form-data"))
}

/// The parts of a frame upload: `left`, one of `right` | `disparity` | `depth`, `meta`.
pub async fn frame_upload(
    req: Request,
    state: &AppState,
) -> Result<(Frame, FrameMeta), RegistryError> {
    if !is_multipart(&req) {
        return Err(RegistryError::UnsupportedMediaType {
            field: "content-type".into(),
            message: "expected multipart/form-data with parts left, right|disparity|depth and meta"
                .into(),
        });
    }
    let mut multipart = Multipart::from_request(req, state)
        .await
        .map_err(|e| RegistryError::invalid("body", e.body_text()))?;
    let mut left = None;
    let mut depth = None;
    let mut meta = None;
    loop {
        let field = match multipart.next_field().await {
            Ok(Some(f)) => f,
            Ok(None) => break,
            Err(e) if e.status() == StatusCode::PAYLOAD_TOO_LARGE => {
                return Err(too_large(
                    "body",
                    "request body is larger than the configured limit",
                ))
            }
            Err(e) => return Err(RegistryError::invalid("body", e.body_text())),
        };
        let name = field.name().unwrap_or_default().to_string();
        let bytes = field.bytes().await.map_err(|e| {
            if e.status() == StatusCode::PAYLOAD_TOO_LARGE {
                too_large(&name, "request body is larger than the configured limit")
            } else {
                RegistryError::invalid(name.clone(), e.body_text())
            }
        })?;
        let bytes = bytes.to_vec();
        match name.as_str() {
            "left" => left = Some(bytes),
            "right" | "disparity" | "depth" => {
                if depth.is_some() {
                    return Err(RegistryError::invalid(
                        name,
                        "send exactly one of right, disparity or depth",
                    ));
                }
                depth = Some(match name.as_str() {
                    "right" => DepthSource::Right(bytes),
                    "disparity" => DepthSource::Disparity(bytes),
                    _ => DepthSource::Depth(bytes),
                });
            }
            "meta" => meta = Some(parse_json::<FrameMeta>("meta", &bytes)?),
            other => {
                return Err(RegistryError::invalid(
                    other,
                    "unknown part (expected left, right, disparity, depth, meta)",
                ))
            }
        }
    }
    let left =
        left.ok_or_else(|| RegistryError::invalid("left", "the left image part is required"))?;
    let depth = depth.ok_or_else(|| {
        RegistryError::invalid(
            "depth",
            "one of the parts right, disparity or depth is required",
        )
    })?;
    let meta =
        meta.ok_or_else(|| RegistryError::invalid("meta", "the meta part (JSON) is required"))?;
    let params = meta
        .params
        .as_ref()
        .map(crate::wire::pb::PipelineParams::from);
    let frame = Frame {
        left,
        depth,
        camera: meta.camera.as_ref().map(Camera::from),
        sensor_id: (!meta.provenance.sensor_id.is_empty())
            .then(|| meta.provenance.sensor_id.clone()),
        window: Window::from(meta.window),
        pitch_deg: meta.pitch_deg,
        roll_deg: meta.roll_deg,
        params: crate::api::convert::checked_params(params.as_ref())?,
    };
    Ok((frame, meta))
}

pub fn provenance(p: ProvenanceJson) -> ProvenanceInput {
    ProvenanceInput {
        robot_id: p.robot_id,
        sensor_id: p.sensor_id,
        pose: p.pose.map(crate::domain::Pose::from),
        captured_at: p.captured_at,
    }
}

/// A query of `probe` with the options of a JSON body or a frame's `meta`.
pub fn query_request(probe: Probe, o: QueryOptionsJson) -> QueryRequest {
    QueryRequest {
        probe,
        k: o.k,
        estimate_yaw: o.estimate_yaw,
        measure: o.measure,
        filter: filter(o.filter),
        origin_search: o.origin_search,
        min_similarity: o.min_similarity,
        exact: o.exact,
    }
}

fn filter(f: Option<FilterJson>) -> QueryFilter {
    let Some(f) = f else {
        return QueryFilter::default();
    };
    QueryFilter {
        robot_id: f.robot_id,
        sensor_id: f.sensor_id,
        label: f.label,
        since: f.since,
        until: f.until,
        region: f.region.map(|[min_x, min_y, max_x, max_y]| Region {
            min_x,
            min_y,
            max_x,
            max_y,
        }),
    }
}

/// The decoded `key=value` pairs of a query string (`+` and `%XX` as forms and
/// `URLSearchParams` write them).
pub fn query_pairs(query: Option<&str>) -> Vec<(String, String)> {
    form_urlencoded::parse(query.unwrap_or_default().as_bytes())
        .map(|(k, v)| (k.into_owned(), v.into_owned()))
        .collect()
}

fn unknown_parameter(key: &str, expected: &str) -> RegistryError {
    RegistryError::invalid(
        key,
        format!("unknown query parameter (expected {expected})"),
    )
}

fn limit_of(value: &str) -> Result<u32, RegistryError> {
    value
        .parse::<u32>()
        .map_err(|_| RegistryError::invalid("limit", format!("{value:?} is not a whole number")))
}

/// `limit` and `cursor` from a query string.
pub fn page_params(query: Option<&str>) -> Result<(Option<u32>, Option<String>), RegistryError> {
    let mut limit = None;
    let mut cursor = None;
    for (key, value) in query_pairs(query) {
        match key.as_str() {
            "limit" => limit = Some(limit_of(&value)?),
            "cursor" => cursor = Some(value),
            other => return Err(unknown_parameter(other, "limit, cursor")),
        }
    }
    Ok((limit, cursor))
}

/// The landmark listing's parameters: paging, filters and sort.
pub fn list_params(query: Option<&str>) -> Result<ListLandmarksRequest, RegistryError> {
    let mut r = ListLandmarksRequest::default();
    for (key, value) in query_pairs(query) {
        let slot = match key.as_str() {
            "limit" => {
                r.limit = Some(limit_of(&value)?);
                continue;
            }
            "cursor" => &mut r.cursor,
            "robot_id" => &mut r.robot_id,
            "sensor_id" => &mut r.sensor_id,
            "label" => &mut r.label,
            "since" => &mut r.since,
            "until" => &mut r.until,
            "sort" => &mut r.sort,
            "order" => &mut r.order,
            other => {
                return Err(unknown_parameter(
                    other,
                    "limit, cursor, robot_id, sensor_id, label, since, until, sort, order",
                ))
            }
        };
        *slot = Some(value);
    }
    Ok(r)
}
