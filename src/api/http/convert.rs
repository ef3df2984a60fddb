//! Registry results as REST JSON (SPEC §8 shapes): one function per shape, used by
//! every handler that returns it.

use super::dto::*;
use crate::auth::{KeyInfo, WhoAmI};
use crate::domain::{self, LandmarkEvent};
use crate::registry::{IngestResult, QueryResult, Warning};
use crate::spatiogram::Spatiogram;
use crate::wire::spatiogram_to_pb;

pub(super) fn built_json(spatiogram: &Spatiogram, warnings: &[Warning]) -> BuildSpatiogramResponse {
    BuildSpatiogramResponse {
        spatiogram: spatiogram_to_pb(spatiogram),
        warnings: warnings_json(warnings),
    }
}

pub(super) fn ingest_json(r: &IngestResult) -> IngestResponse {
    IngestResponse {
        landmark_id: r.landmark_id.clone(),
        aspect_id: r.aspect_id.clone(),
        created: r.created,
        view_yaw_deg: r.view_yaw_deg,
        yaw_source: r.yaw_source.as_str().into(),
        similarity: r.similarity,
        points: r.points,
        warnings: warnings_json(&r.warnings),
        yaw_confidence: r.yaw_confidence,
        held_out: !r.in_entry,
        decision: r.decision.as_ref().map(crate::api::convert::decision),
        replayed: r.replayed,
    }
}

pub(super) fn query_json(r: &QueryResult) -> QueryResponse {
    QueryResponse {
        matches: r.matches.iter().map(match_json).collect(),
        measure: r.measure.as_str().into(),
        exact: r.exact,
        warnings: warnings_json(&r.warnings),
    }
}

pub(super) fn event_json(e: &LandmarkEvent) -> EventJson {
    EventJson {
        sequence: e.sequence,
        kind: e.kind.as_str().into(),
        landmark_id: e.landmark_id.clone(),
        aspect_id: e.aspect_id.clone(),
        version: e.version,
        at: domain::format_time(e.at_ms),
    }
}

pub(super) fn match_json(m: &crate::registry::Match) -> MatchJson {
    MatchJson {
        landmark_id: m.landmark_id.clone(),
        label: m.label.clone(),
        similarity: m.similarity,
        yaw_deg: m.yaw_deg,
        yaw_confidence: m.yaw_confidence,
        runner_up_yaw_deg: m.runner_up_yaw_deg,
        yaw_ambiguous: m.yaw_ambiguous,
    }
}

pub(super) fn warnings_json(w: &[Warning]) -> Vec<WarningJson> {
    w.iter()
        .map(|w| WarningJson {
            field: w.field.clone(),
            message: w.message.clone(),
        })
        .collect()
}

pub(super) fn sensor_json(s: &crate::registry::Sensor) -> SensorJson {
    SensorJson {
        sensor_id: s.id.clone(),
        robot_id: s.robot_id.clone(),
        camera: s.camera.map(CameraJson::from),
        mount_height_m: s.mount_height_m,
        depth_range_m: s.depth_range_m,
        registered_at: s.registered_at_ms.map(domain::format_time),
        updated_at: domain::format_time(s.updated_at_ms),
    }
}

pub(super) fn summary_json(s: &crate::registry::LandmarkSummary) -> LandmarkSummaryJson {
    LandmarkSummaryJson {
        landmark_id: s.landmark_id.clone(),
        label: s.label.clone(),
        aspects: s.aspects,
        robots: s.robots.clone(),
        sensors: s.sensors.clone(),
        created_at: domain::format_time(s.created_at_ms),
        updated_at: domain::format_time(s.updated_at_ms),
    }
}

pub(super) fn landmark_json(d: &crate::registry::LandmarkDetail) -> LandmarkJson {
    let summary = summary_json(&d.summary);
    LandmarkJson {
        landmark_id: summary.landmark_id,
        label: summary.label,
        aspects: summary.aspects,
        robots: summary.robots,
        sensors: summary.sensors,
        updated_at: summary.updated_at,
        created_at: summary.created_at,
        version: d.version,
        position: d.position,
        entry_aspects: d.entry_aspects,
        spatiogram: spatiogram_to_pb(&d.spatiogram),
    }
}

pub(super) fn curation_json(c: &crate::registry::Curated) -> CurationJson {
    CurationJson {
        landmarks: c.landmarks.iter().map(landmark_json).collect(),
        deleted_landmark_ids: c.deleted_landmark_ids.clone(),
        yaw_deg: c.yaw_deg,
        yaw_confidence: c.yaw_confidence,
    }
}

pub(super) fn key_json(k: &KeyInfo) -> ApiKeyJson {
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

pub(super) fn whoami_json(w: &WhoAmI) -> WhoAmIResponse {
    WhoAmIResponse {
        role: w.role.as_str().into(),
        key_id: w.key_id.clone(),
        robot_id: w.robot_id.clone(),
        auth_required: w.auth_required,
    }
}

pub(super) fn aspect_json(a: &crate::registry::AspectInfo) -> AspectJson {
    AspectJson {
        aspect_id: a.id.clone(),
        robot_id: a.provenance.robot_id.clone(),
        sensor_id: a.provenance.sensor_id.clone(),
        pose: a.provenance.pose.map(PoseJson::from),
        view_yaw_deg: a.view_yaw_deg,
        yaw_source: a.yaw_source.as_str().into(),
        captured_at: domain::format_time(a.provenance.captured_at_ms),
        points: a.points,
        observation_id: a.observation_id.clone(),
        held_out: !a.placement.in_entry,
        yaw_confidence: a.placement.yaw_confidence,
        join_reason: a.join_reason.clone(),
    }
}
