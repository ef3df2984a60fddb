//! The gRPC mapping: protobuf messages into registry requests, and every registry
//! result into its message (REST's JSON is in `http::convert`). REST shares two
//! pieces: a frame's pipeline overrides go through [`checked_params`] (its
//! `params` JSON maps onto `PipelineParams`), and the answers whose JSON is their
//! message field for field (create, add an aspect, compare, an auto decision) are
//! encoded here once.

use crate::domain::{self, LandmarkEvent, Pose};
use crate::registry::{
    AspectInfo, AutoCandidate, AutoDecision, CompareResult, Curated, DepthSource, Frame,
    IngestResult, LandmarkDetail, LandmarkSummary, ListLandmarksRequest, Match, ParamOverrides,
    Probe, ProvenanceInput, QueryFilter, QueryRequest, QueryResult, Region, RegisterSensorRequest,
    RegistryError, Sensor, SpatiogramRef, Warning,
};
use crate::spatiogram::Spatiogram;
use crate::vision::{Camera, Window};
use crate::wire::{pb, spatiogram_from_pb, spatiogram_to_pb};

/// An empty string means "absent" (proto3 strings have no presence).
pub fn non_empty(s: &str) -> Option<String> {
    (!s.is_empty()).then(|| s.to_string())
}

pub fn params(p: Option<&pb::PipelineParams>) -> ParamOverrides {
    p.map(|p| ParamOverrides {
        bins: p.bins,
        m: p.m,
        z_th: p.z_th,
        patch: p.patch,
        statistic: p.statistic.clone(),
        axis_camera: <[f64; 3]>::try_from(p.axis_camera.as_slice()).ok(),
        recipe: p.recipe.clone(),
        depth_range_m: <[f64; 2]>::try_from(p.depth_range_m.as_slice()).ok(),
        camera_height_m: p.camera_height_m,
    })
    .unwrap_or_default()
}

/// A repeated field that must hold exactly `N` values when it holds any.
fn fixed<const N: usize>(field: &str, values: &[f64]) -> Result<Option<[f64; N]>, RegistryError> {
    match values.len() {
        0 => Ok(None),
        n if n == N => Ok(Some(std::array::from_fn(|i| values[i]))),
        n => Err(RegistryError::invalid(
            field,
            format!("needs {N} numbers, got {n}"),
        )),
    }
}

/// The pipeline overrides, with the repeated fields' lengths checked.
pub fn checked_params(p: Option<&pb::PipelineParams>) -> Result<ParamOverrides, RegistryError> {
    if let Some(p) = p {
        fixed::<3>("frame.params.axis_camera", &p.axis_camera)?;
        fixed::<2>("frame.params.depth_range_m", &p.depth_range_m)?;
    }
    Ok(params(p))
}

pub fn frame(f: pb::Frame) -> Result<Frame, RegistryError> {
    use pb::frame::DepthSource as D;
    let depth = match f.depth_source {
        Some(D::Right(b)) => DepthSource::Right(b),
        Some(D::Disparity(b)) => DepthSource::Disparity(b),
        Some(D::Depth(b)) => DepthSource::Depth(b),
        None => {
            return Err(RegistryError::invalid(
                "frame.depth_source",
                "one of right, disparity or depth is required",
            ))
        }
    };
    Ok(Frame {
        left: f.left,
        depth,
        camera: f.camera.as_ref().map(Camera::from),
        sensor_id: non_empty(&f.sensor_id),
        window: f
            .window
            .as_ref()
            .map(Window::from)
            .ok_or_else(|| RegistryError::invalid("frame.window", "is required"))?,
        pitch_deg: f.pitch_deg,
        roll_deg: f.roll_deg,
        params: checked_params(f.params.as_ref())?,
    })
}

/// A request's provenance; absent is all empty (the registry says what is missing).
pub fn provenance(p: Option<&pb::Provenance>) -> ProvenanceInput {
    p.map(|p| ProvenanceInput {
        robot_id: p.robot_id.clone(),
        sensor_id: p.sensor_id.clone(),
        pose: p.pose.as_ref().map(Pose::from),
        captured_at: non_empty(&p.captured_at),
    })
    .unwrap_or_default()
}

/// A query of `probe` with the options of `r`.
pub fn query_request(probe: Probe, r: &pb::QueryRequest) -> QueryRequest {
    QueryRequest {
        probe,
        // 0: the server's default_k
        k: (r.k != 0).then_some(r.k),
        estimate_yaw: r.estimate_yaw,
        measure: non_empty(&r.measure),
        filter: filter(r.filter.as_ref()),
        origin_search: r.origin_search,
        min_similarity: r.min_similarity,
        exact: r.exact,
    }
}

pub fn spatiogram_ref(
    field: &str,
    r: Option<pb::SpatiogramRef>,
) -> Result<SpatiogramRef, RegistryError> {
    use pb::spatiogram_ref::Target;
    match r.and_then(|r| r.target) {
        Some(Target::Spatiogram(s)) => Ok(SpatiogramRef::Spatiogram(spatiogram_from_pb(
            &format!("{field}.spatiogram"),
            &s,
        )?)),
        Some(Target::LandmarkId(id)) => Ok(SpatiogramRef::Landmark(id)),
        None => Err(RegistryError::invalid(
            field,
            "a spatiogram or a landmark_id is required",
        )),
    }
}

fn filter(f: Option<&pb::QueryFilter>) -> QueryFilter {
    f.map(|f| QueryFilter {
        robot_id: non_empty(&f.robot_id),
        sensor_id: non_empty(&f.sensor_id),
        label: non_empty(&f.label),
        since: non_empty(&f.since),
        until: non_empty(&f.until),
        region: f.region.as_ref().map(|r| Region {
            min_x: r.min_x,
            min_y: r.min_y,
            max_x: r.max_x,
            max_y: r.max_y,
        }),
    })
    .unwrap_or_default()
}

pub fn built(s: &Spatiogram, w: &[Warning]) -> pb::BuildSpatiogramResponse {
    pb::BuildSpatiogramResponse {
        spatiogram: Some(spatiogram_to_pb(s)),
        warnings: warnings(w),
    }
}

/// Why `mode: auto` joined or created (both transports serve this message).
pub fn decision(d: &AutoDecision) -> pb::AutoDecision {
    let candidate = |c: &AutoCandidate| pb::AutoCandidate {
        landmark_id: c.landmark_id.clone(),
        label: c.label.clone(),
        similarity: c.similarity,
        distance_m: c.distance_m,
    };
    pb::AutoDecision {
        best: d.best.as_ref().map(candidate),
        runner_up: d.runner_up.as_ref().map(candidate),
        threshold: d.threshold,
        margin: d.margin,
        max_distance_m: d.max_distance_m,
        joined: d.joined,
        reason: d.reason.clone(),
    }
}

pub fn curated(c: &Curated) -> pb::CurationResponse {
    pb::CurationResponse {
        landmarks: c.landmarks.iter().map(landmark).collect(),
        deleted_landmark_ids: c.deleted_landmark_ids.clone(),
        yaw_deg: c.yaw_deg,
        yaw_confidence: c.yaw_confidence,
    }
}

pub fn created(r: &IngestResult) -> pb::CreateLandmarkResponse {
    pb::CreateLandmarkResponse {
        landmark_id: r.landmark_id.clone(),
        aspect_id: r.aspect_id.clone(),
        replayed: r.replayed,
    }
}

pub fn added(r: &IngestResult) -> pb::AddAspectResponse {
    pb::AddAspectResponse {
        landmark_id: r.landmark_id.clone(),
        aspect_id: r.aspect_id.clone(),
        view_yaw_deg: r.view_yaw_deg,
        yaw_source: r.yaw_source.as_str().to_string(),
        similarity: r.similarity,
        yaw_confidence: r.yaw_confidence,
        held_out: !r.in_entry,
        replayed: r.replayed,
    }
}

pub fn query_result(r: &QueryResult) -> pb::QueryResponse {
    pb::QueryResponse {
        matches: r.matches.iter().map(matched).collect(),
        measure: r.measure.as_str().to_string(),
        warnings: warnings(&r.warnings),
        exact: r.exact,
    }
}

pub fn compared(r: &CompareResult) -> pb::CompareResponse {
    pb::CompareResponse {
        similarity: r.similarity,
        normalized_similarity: r.normalized_similarity,
        colour_weighted_similarity: r.colour_weighted_similarity,
        yaw_deg: r.yaw_deg,
        measure: r.measure.as_str().into(),
        curve: r
            .curve
            .iter()
            .map(|&(yaw_deg, similarity)| pb::CurvePoint {
                yaw_deg,
                similarity,
            })
            .collect(),
    }
}

pub fn ingest_result(r: &IngestResult) -> pb::IngestFrameResponse {
    pb::IngestFrameResponse {
        landmark_id: r.landmark_id.clone(),
        aspect_id: r.aspect_id.clone(),
        created: r.created,
        view_yaw_deg: r.view_yaw_deg,
        yaw_source: r.yaw_source.as_str().to_string(),
        similarity: r.similarity,
        points: r.points,
        warnings: warnings(&r.warnings),
        yaw_confidence: r.yaw_confidence,
        held_out: !r.in_entry,
        decision: r.decision.as_ref().map(decision),
        replayed: r.replayed,
    }
}

pub fn warnings(w: &[Warning]) -> Vec<pb::Warning> {
    w.iter()
        .map(|w| pb::Warning {
            field: w.field.clone(),
            message: w.message.clone(),
        })
        .collect()
}

pub fn sensor(s: &Sensor) -> pb::Sensor {
    pb::Sensor {
        sensor_id: s.id.clone(),
        robot_id: s.robot_id.clone(),
        camera: s.camera.map(pb::Camera::from),
        mount_height_m: s.mount_height_m,
        depth_range_m: s.depth_range_m.map(|r| r.to_vec()).unwrap_or_default(),
        registered_at: s
            .registered_at_ms
            .map(domain::format_time)
            .unwrap_or_default(),
        updated_at: domain::format_time(s.updated_at_ms),
    }
}

/// A sensor registration, made as `caller` (a robot key registers its own).
pub fn register_sensor(
    r: pb::RegisterSensorRequest,
    caller: &crate::auth::Principal,
) -> Result<RegisterSensorRequest, RegistryError> {
    Ok(RegisterSensorRequest {
        robot_id: caller.claim_robot(&r.robot_id)?,
        camera: r
            .camera
            .as_ref()
            .map(Camera::from)
            .ok_or_else(|| RegistryError::invalid("camera", "is required"))?,
        mount_height_m: r.mount_height_m,
        depth_range_m: fixed::<2>("depth_range_m", &r.depth_range_m)?,
        sensor_id: r.sensor_id,
    })
}

pub fn matched(m: &Match) -> pb::Match {
    pb::Match {
        landmark_id: m.landmark_id.clone(),
        label: m.label.clone(),
        similarity: m.similarity,
        yaw_deg: m.yaw_deg,
        yaw_confidence: m.yaw_confidence,
        runner_up_yaw_deg: m.runner_up_yaw_deg,
        yaw_ambiguous: m.yaw_ambiguous,
    }
}

pub fn summary(s: &LandmarkSummary) -> pb::LandmarkSummary {
    pb::LandmarkSummary {
        landmark_id: s.landmark_id.clone(),
        label: s.label.clone(),
        aspects: s.aspects,
        updated_at: domain::format_time(s.updated_at_ms),
        robots: s.robots.clone(),
        sensors: s.sensors.clone(),
        created_at: domain::format_time(s.created_at_ms),
    }
}

/// A landmark with its fused entry: what `GetLandmark` and `RebuildLandmark` answer.
pub fn landmark(d: &LandmarkDetail) -> pb::Landmark {
    let s = summary(&d.summary);
    pb::Landmark {
        landmark_id: s.landmark_id,
        label: s.label,
        aspects: s.aspects,
        updated_at: s.updated_at,
        spatiogram: Some(spatiogram_to_pb(&d.spatiogram)),
        version: d.version as u64,
        created_at: s.created_at,
        position: d.position.map(|p| p.to_vec()).unwrap_or_default(),
        robots: s.robots,
        sensors: s.sensors,
        entry_aspects: d.entry_aspects,
    }
}

pub fn list_request(r: pb::ListLandmarksRequest) -> ListLandmarksRequest {
    ListLandmarksRequest {
        limit: (r.limit != 0).then_some(r.limit),
        cursor: non_empty(&r.cursor),
        robot_id: non_empty(&r.robot_id),
        sensor_id: non_empty(&r.sensor_id),
        label: non_empty(&r.label),
        since: non_empty(&r.since),
        until: non_empty(&r.until),
        sort: non_empty(&r.sort),
        order: non_empty(&r.order),
    }
}

pub fn aspect(a: &AspectInfo) -> pb::Aspect {
    pb::Aspect {
        aspect_id: a.id.clone(),
        robot_id: a.provenance.robot_id.clone(),
        sensor_id: a.provenance.sensor_id.clone(),
        pose: a.provenance.pose.map(pb::Pose::from),
        view_yaw_deg: a.view_yaw_deg,
        yaw_source: a.yaw_source.as_str().to_string(),
        captured_at: domain::format_time(a.provenance.captured_at_ms),
        points: a.points,
        observation_id: a.observation_id.clone().unwrap_or_default(),
        spatiogram: None,
        held_out: !a.placement.in_entry,
        yaw_confidence: a.placement.yaw_confidence,
        join_reason: a.join_reason.clone().unwrap_or_default(),
    }
}

pub fn event(e: &LandmarkEvent) -> pb::LandmarkEvent {
    pb::LandmarkEvent {
        sequence: e.sequence as u64,
        kind: e.kind.as_str().to_string(),
        landmark_id: e.landmark_id.clone(),
        aspect_id: e.aspect_id.clone().unwrap_or_default(),
        version: e.version as u64,
        at: domain::format_time(e.at_ms),
    }
}
