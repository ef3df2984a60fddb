//! Stored landmarks ⇄ the export document (`wire::json`).

use crate::domain::{self, AspectSource, Pose, Provenance, YawSource};
use crate::domain::{AspectInfo, Placement};
use crate::spatiogram::SpatiogramError;
use crate::store::{AspectRow, LandmarkRow};
use crate::wire::json::{ExportedAspect, ExportedLandmark, PoseJson};
use crate::wire::{spatiogram_from_pb, spatiogram_to_pb};

pub fn export_landmark(row: &LandmarkRow, aspects: &[AspectRow]) -> ExportedLandmark {
    ExportedLandmark {
        landmark_id: row.id.clone(),
        label: row.label.clone(),
        position: row.position,
        map_aligned: row.map_aligned,
        created_at: domain::format_time(row.created_at_ms),
        updated_at: domain::format_time(row.updated_at_ms),
        spatiogram: Some(spatiogram_to_pb(&row.descriptor)),
        aspects: aspects
            .iter()
            .map(|a| ExportedAspect {
                aspect_id: a.info.id.clone(),
                robot_id: a.info.provenance.robot_id.clone(),
                sensor_id: a.info.provenance.sensor_id.clone(),
                pose: a.info.provenance.pose.map(PoseJson::from),
                view_yaw_deg: a.info.view_yaw_deg,
                yaw_source: a.info.yaw_source.as_str().into(),
                source: a.info.source.as_str().into(),
                captured_at: domain::format_time(a.info.provenance.captured_at_ms),
                observation_id: a.info.observation_id.clone(),
                anchored: a.info.anchored,
                offset_m: Some(a.info.placement.offset_m).filter(|o| *o != [0.0, 0.0]),
                held_out: !a.info.placement.in_entry,
                yaw_confidence: a.info.placement.yaw_confidence,
                join_reason: a.info.join_reason.clone(),
                spatiogram: spatiogram_to_pb(&a.spatiogram),
            })
            .collect(),
    }
}

/// A landmark read back from a document: its identity and validated aspects.
#[derive(Debug, Clone, PartialEq)]
pub struct ImportedLandmark {
    pub id: String,
    pub label: String,
    pub position: Option<[f64; 3]>,
    pub map_aligned: bool,
    pub created_at_ms: i64,
    pub aspects: Vec<AspectRow>,
}

/// Validate one exported landmark; errors name the field under `at`.
pub fn import_landmark(
    at: &str,
    l: &ExportedLandmark,
) -> Result<ImportedLandmark, SpatiogramError> {
    let time = |field: String, s: &str| {
        domain::parse_time(s).ok_or_else(|| {
            SpatiogramError::invalid(field, format!("{s:?} is not an RFC 3339 time"))
        })
    };
    if l.aspects.is_empty() {
        return Err(SpatiogramError::invalid(
            format!("{at}.aspects"),
            "a landmark needs at least one aspect",
        ));
    }
    let aspects = l
        .aspects
        .iter()
        .enumerate()
        .map(|(i, a)| {
            let here = |f: &str| format!("{at}.aspects[{i}].{f}");
            Ok(AspectRow {
                info: AspectInfo {
                    id: a.aspect_id.clone(),
                    landmark_id: l.landmark_id.clone(),
                    provenance: Provenance {
                        robot_id: a.robot_id.clone(),
                        sensor_id: a.sensor_id.clone(),
                        pose: a.pose.map(Pose::from),
                        captured_at_ms: time(here("captured_at"), &a.captured_at)?,
                    },
                    view_yaw_deg: if a.view_yaw_deg.is_finite() {
                        a.view_yaw_deg
                    } else {
                        return Err(SpatiogramError::invalid(
                            here("view_yaw_deg"),
                            "must be finite",
                        ));
                    },
                    yaw_source: YawSource::parse(&a.yaw_source).ok_or_else(|| {
                        SpatiogramError::invalid(
                            here("yaw_source"),
                            "must be given, pose or estimated",
                        )
                    })?,
                    source: AspectSource::parse(&a.source).ok_or_else(|| {
                        SpatiogramError::invalid(here("source"), "must be frame or prebuilt")
                    })?,
                    points: a.spatiogram.points,
                    observation_id: a.observation_id.clone(),
                    created_at_ms: domain::now_ms(),
                    anchored: a.anchored,
                    placement: Placement {
                        offset_m: match a.offset_m {
                            Some(o) if o.iter().all(|v| v.is_finite() && v.abs() <= 100.0) => o,
                            Some(_) => {
                                return Err(SpatiogramError::invalid(
                                    here("offset_m"),
                                    "must be two finite numbers of at most 100 m",
                                ))
                            }
                            None => [0.0, 0.0],
                        },
                        in_entry: !a.held_out,
                        yaw_confidence: a.yaw_confidence.filter(|c| c.is_finite()),
                        checked_entry_aspects: 0,
                    },
                    join_reason: a.join_reason.clone(),
                },
                spatiogram: spatiogram_from_pb(&here("spatiogram"), &a.spatiogram)?,
            })
        })
        .collect::<Result<Vec<_>, SpatiogramError>>()?;
    Ok(ImportedLandmark {
        id: l.landmark_id.clone(),
        label: l.label.clone(),
        position: l.position,
        map_aligned: l.map_aligned,
        created_at_ms: time(format!("{at}.created_at"), &l.created_at)?,
        aspects,
    })
}
