//! The export/import document: landmarks with every aspect and its provenance,
//! spatiograms in the SPEC §8 JSON shape. Only the shapes live here; the registry
//! converts its rows to and from them (entries are recomputed on import).

use serde::{Deserialize, Serialize};

pub use super::meta::PoseJson;
use super::pb;

pub const EXPORT_FORMAT: &str = "landmark-registry-export/1";

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExportDocument {
    pub format: String,
    pub exported_at: String,
    pub landmarks: Vec<ExportedLandmark>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExportedLandmark {
    pub landmark_id: String,
    #[serde(default)]
    pub label: String,
    #[serde(default)]
    pub position: Option<[f64; 3]>,
    #[serde(default)]
    pub map_aligned: bool,
    pub created_at: String,
    pub updated_at: String,
    /// The fused entry at export time (informative; recomputed on import).
    #[serde(default)]
    pub spatiogram: Option<pb::Spatiogram>,
    pub aspects: Vec<ExportedAspect>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExportedAspect {
    pub aspect_id: String,
    pub robot_id: String,
    pub sensor_id: String,
    #[serde(default)]
    pub pose: Option<PoseJson>,
    pub view_yaw_deg: f64,
    pub yaw_source: String,
    pub source: String,
    pub captured_at: String,
    #[serde(default)]
    pub observation_id: Option<String>,
    /// The view's origin was on the landmark's axis (registration keeps it).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub anchored: bool,
    /// The registration offset fusion placed the view with (landmark-frame x, z,
    /// metres); absent: none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub offset_m: Option<[f64; 2]>,
    /// Held out of the fused entry (its estimated yaw ambiguous); absent: in it.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub held_out: bool,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub yaw_confidence: Option<f64>,
    /// Why `mode: auto` put the view in this landmark.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub join_reason: Option<String>,
    pub spatiogram: pb::Spatiogram,
}

impl ExportedLandmark {
    /// A landmark of one prebuilt view seen from yaw 0: what bulk loads (benchmarks,
    /// migrations from other tools) import.
    pub fn single_view(
        landmark_id: String,
        label: String,
        robot_id: &str,
        sensor_id: &str,
        at: &str,
        spatiogram: pb::Spatiogram,
    ) -> Self {
        ExportedLandmark {
            aspects: vec![ExportedAspect {
                aspect_id: format!("{landmark_id}-a"),
                robot_id: robot_id.into(),
                sensor_id: sensor_id.into(),
                pose: None,
                view_yaw_deg: 0.0,
                yaw_source: "given".into(),
                source: "prebuilt".into(),
                captured_at: at.into(),
                observation_id: None,
                anchored: false,
                offset_m: None,
                held_out: false,
                yaw_confidence: None,
                join_reason: None,
                spatiogram,
            }],
            landmark_id,
            label,
            position: None,
            map_aligned: false,
            created_at: at.into(),
            updated_at: at.into(),
            spatiogram: None,
        }
    }
}
