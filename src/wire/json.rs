//! The export/import document: landmarks with every aspect and its provenance,
//! spatiograms in the SPEC §8 JSON shape. Only the shapes live here; the registry
//! converts its rows to and from them (entries are recomputed on import).

use serde::{Deserialize, Serialize};

use super::pb;
use crate::domain::Pose;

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

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct PoseJson {
    pub x: f64,
    pub y: f64,
    #[serde(default)]
    pub z: f64,
    #[serde(default)]
    pub yaw_deg: Option<f64>,
    /// [w, x, y, z]
    #[serde(default)]
    pub orientation: Option<[f64; 4]>,
}

impl From<Pose> for PoseJson {
    fn from(p: Pose) -> Self {
        Self {
            x: p.x,
            y: p.y,
            z: p.z,
            yaw_deg: p.yaw_deg,
            orientation: p.quaternion,
        }
    }
}

impl From<PoseJson> for Pose {
    fn from(p: PoseJson) -> Self {
        Self {
            x: p.x,
            y: p.y,
            z: p.z,
            yaw_deg: p.yaw_deg,
            quaternion: p.orientation,
        }
    }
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
    pub spatiogram: pb::Spatiogram,
}
