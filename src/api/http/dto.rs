//! REST/JSON shapes of SPEC §8. Field names are part of the contract.

use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

pub use crate::wire::meta::{
    flattened, CameraJson, FilterJson, FrameMeta, ParamsJson, PoseJson, ProvenanceJson,
    QueryOptionsJson, WindowJson,
};
use crate::wire::pb;
/// Answers that are their protobuf message field for field.
pub use crate::wire::pb::{AddAspectResponse, CompareResponse, CreateLandmarkResponse};

/// Multipart frame upload (documentation of the parts).
#[derive(ToSchema)]
#[allow(dead_code)]
pub struct FrameUpload {
    /// Left image, PNG or JPEG.
    #[schema(value_type = String, format = Binary)]
    left: Vec<u8>,
    /// Right image of the rectified pair (the service runs stereo matching), or
    #[schema(value_type = Option<String>, format = Binary)]
    right: Option<Vec<u8>>,
    /// disparity: 16-bit PNG holding d·256, or raw little-endian float32, or
    #[schema(value_type = Option<String>, format = Binary)]
    disparity: Option<Vec<u8>>,
    /// depth: 16-bit PNG millimetres, or raw little-endian float32 metres.
    #[schema(value_type = Option<String>, format = Binary)]
    depth: Option<Vec<u8>>,
    /// JSON [`FrameMeta`].
    meta: FrameMeta,
}

/// Something the caller should know that did not stop the request: in every
/// response that can warn, as `warnings` (absent when none).
#[derive(Debug, Clone, Serialize, Deserialize, ToSchema, PartialEq)]
pub struct WarningJson {
    /// The input it is about, e.g. `stereo.disparity_range`.
    pub field: String,
    pub message: String,
}

/// `POST /v1/spatiograms`: the frame's spatiogram and what the frame warned of.
#[derive(Debug, Clone, Serialize, Deserialize, ToSchema)]
pub struct BuildSpatiogramResponse {
    pub spatiogram: pb::Spatiogram,
    /// e.g. a landmark nearer than the stereo range searched; absent when none.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub warnings: Vec<WarningJson>,
}

/// A sensor as registered (or only seen in provenance: no camera).
#[derive(Debug, Clone, Serialize, Deserialize, ToSchema)]
pub struct SensorJson {
    pub sensor_id: String,
    pub robot_id: String,
    pub camera: Option<CameraJson>,
    pub mount_height_m: Option<f64>,
    pub depth_range_m: Option<[f64; 2]>,
    /// RFC 3339; absent when never registered.
    pub registered_at: Option<String>,
    pub updated_at: String,
}

/// `PUT /v1/sensors/{id}`: every field is replaced.
#[derive(Debug, Clone, Deserialize, Serialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct RegisterSensorBody {
    /// Absent: the robot key's robot.
    #[serde(default)]
    pub robot_id: String,
    pub camera: CameraJson,
    /// Height of the optical centre above the ground (m): enables the ground filter.
    #[serde(default)]
    pub mount_height_m: Option<f64>,
    /// `[near, far]` metres the sensor images landmarks at: the stereo range.
    #[serde(default)]
    pub depth_range_m: Option<[f64; 2]>,
}

#[derive(Debug, Clone, Serialize, Deserialize, ToSchema)]
pub struct SensorListResponse {
    pub sensors: Vec<SensorJson>,
    pub next_cursor: Option<String>,
}

#[derive(Debug, Clone, Serialize, Deserialize, ToSchema)]
pub struct IngestResponse {
    pub landmark_id: String,
    pub aspect_id: String,
    pub created: bool,
    pub view_yaw_deg: f64,
    /// "given" | "pose" | "estimated"
    pub yaw_source: String,
    pub similarity: Option<f64>,
    pub points: u64,
    /// e.g. a landmark nearer than the stereo range searched; absent when none.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub warnings: Vec<WarningJson>,
    /// An estimated yaw's confidence (absent when given, from the pose, or new).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub yaw_confidence: Option<f64>,
    /// The estimated yaw was ambiguous: stored, held out of the fused entry.
    #[serde(default)]
    pub held_out: bool,
    /// `mode: auto`: the best and runner-up match, the threshold and the decision.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub decision: Option<pb::AutoDecision>,
    /// An earlier request with this observation id did it: its answer again.
    #[serde(default)]
    pub replayed: bool,
}

#[derive(Debug, Clone, Deserialize, Serialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct CreateLandmarkBody {
    #[serde(default)]
    pub label: Option<String>,
    pub spatiogram: pb::Spatiogram,
    #[serde(flatten, deserialize_with = "flattened")]
    pub provenance: ProvenanceJson,
    #[serde(default)]
    pub view_yaw_deg: Option<f64>,
    #[serde(default)]
    pub observation_id: Option<String>,
}

#[derive(Debug, Clone, Deserialize, Serialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct AddAspectBody {
    pub spatiogram: pb::Spatiogram,
    #[serde(flatten, deserialize_with = "flattened")]
    pub provenance: ProvenanceJson,
    /// Absent: estimated against the landmark.
    #[serde(default)]
    pub view_yaw_deg: Option<f64>,
    #[serde(default)]
    pub observation_id: Option<String>,
}

#[derive(Debug, Clone, Deserialize, Serialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct QueryBody {
    pub spatiogram: pb::Spatiogram,
    #[serde(flatten, deserialize_with = "flattened")]
    pub options: QueryOptionsJson,
}

#[derive(Debug, Clone, Serialize, Deserialize, ToSchema, PartialEq)]
pub struct MatchJson {
    pub landmark_id: String,
    pub label: String,
    pub similarity: f64,
    pub yaw_deg: Option<f64>,
    pub yaw_confidence: Option<f64>,
    pub runner_up_yaw_deg: Option<f64>,
    /// Two near-equal yaw peaks: `runner_up_yaw_deg` may be the true one.
    pub yaw_ambiguous: Option<bool>,
}

#[derive(Debug, Clone, Serialize, Deserialize, ToSchema)]
pub struct QueryResponse {
    pub matches: Vec<MatchJson>,
    pub measure: String,
    /// The matches are proven equal to exhaustive search.
    pub exact: bool,
    /// About the probe frame; absent when none.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub warnings: Vec<WarningJson>,
}

/// A spatiogram given inline, or a stored landmark's entry.
#[derive(Debug, Clone, Deserialize, Serialize, ToSchema)]
#[serde(untagged)]
pub enum SpatiogramRefJson {
    Landmark { landmark_id: String },
    Inline(pb::Spatiogram),
}

#[derive(Debug, Clone, Deserialize, Serialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct CompareBody {
    pub a: SpatiogramRefJson,
    pub b: SpatiogramRefJson,
    #[serde(default)]
    pub estimate_yaw: Option<bool>,
}

#[derive(Debug, Clone, Serialize, Deserialize, ToSchema)]
pub struct LandmarkSummaryJson {
    pub landmark_id: String,
    pub label: String,
    pub aspects: u32,
    /// The distinct robots and sensors of its aspects, sorted.
    pub robots: Vec<String>,
    pub sensors: Vec<String>,
    pub created_at: String,
    pub updated_at: String,
}

#[derive(Debug, Clone, Serialize, Deserialize, ToSchema)]
pub struct LandmarkListResponse {
    pub landmarks: Vec<LandmarkSummaryJson>,
    pub next_cursor: Option<String>,
}

#[derive(Debug, Clone, Serialize, Deserialize, ToSchema)]
pub struct LandmarkJson {
    pub landmark_id: String,
    pub label: String,
    pub aspects: u32,
    pub robots: Vec<String>,
    pub sensors: Vec<String>,
    pub updated_at: String,
    pub created_at: String,
    pub version: i64,
    pub position: Option<[f64; 3]>,
    /// Aspects in the fused entry; the others are held out (ambiguous yaw).
    pub entry_aspects: u32,
    pub spatiogram: pb::Spatiogram,
}

#[derive(Debug, Clone, Serialize, Deserialize, ToSchema)]
pub struct AspectJson {
    pub aspect_id: String,
    pub robot_id: String,
    pub sensor_id: String,
    pub pose: Option<PoseJson>,
    pub view_yaw_deg: f64,
    pub yaw_source: String,
    pub captured_at: String,
    pub points: u64,
    pub observation_id: Option<String>,
    /// Held out of the fused entry: its estimated yaw was ambiguous.
    #[serde(default)]
    pub held_out: bool,
    /// An estimated yaw's confidence (absent for given and pose yaws).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub yaw_confidence: Option<f64>,
    /// Why `mode: auto` put the view here (absent for other modes).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub join_reason: Option<String>,
}

/// One aspect with its own spatiogram (`GET /v1/landmarks/{id}/aspects/{aspect_id}`).
#[derive(Debug, Clone, Serialize, Deserialize, ToSchema)]
pub struct AspectDetailJson {
    #[serde(flatten)]
    pub aspect: AspectJson,
    /// In the aspect's view frame, before the rotation by its yaw.
    pub spatiogram: pb::Spatiogram,
}

#[derive(Debug, Clone, Serialize, Deserialize, ToSchema)]
pub struct AspectListResponse {
    pub aspects: Vec<AspectJson>,
    pub next_cursor: Option<String>,
}

#[derive(Debug, Clone, Serialize, Deserialize, ToSchema)]
pub struct EventJson {
    pub sequence: i64,
    /// "created" | "fused" | "deleted" | "rebuilt"
    pub kind: String,
    pub landmark_id: String,
    pub aspect_id: Option<String>,
    pub version: i64,
    pub at: String,
}

#[derive(Debug, Clone, Serialize, Deserialize, ToSchema)]
pub struct StatusJson {
    pub status: String,
}

#[derive(Debug, Clone, Deserialize, Serialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct SimilarityMatrixBody {
    pub landmark_ids: Vec<String>,
    #[serde(default)]
    pub estimate_yaw: Option<bool>,
}

#[derive(Debug, Clone, Serialize, Deserialize, ToSchema)]
pub struct SimilarityMatrixResponse {
    pub landmarks: Vec<LandmarkSummaryJson>,
    /// `values[i][j]`: landmark i as the query against landmark j.
    pub values: Vec<Vec<f64>>,
    /// The values' measure (the server's: `colour_weighted`, `normalized` or `raw`).
    pub measure: String,
}

#[derive(Debug, Clone, Deserialize, Serialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct BackupBody {
    /// File name inside the server's backup directory.
    pub name: String,
}

#[derive(Debug, Clone, Serialize, Deserialize, ToSchema)]
pub struct BackupResponse {
    pub path: String,
}

#[derive(Debug, Clone, Serialize, Deserialize, ToSchema)]
pub struct ImportResponse {
    pub imported: Vec<String>,
    pub skipped_existing: Vec<String>,
}

/// An API key as admins see it (never the secret).
#[derive(Debug, Clone, Serialize, Deserialize, ToSchema)]
pub struct ApiKeyJson {
    pub key_id: String,
    pub name: String,
    /// `robot`, `viewer` or `admin`.
    pub role: String,
    pub robot_id: Option<String>,
    pub created_at: String,
    pub expires_at: Option<String>,
    pub revoked_at: Option<String>,
}

#[derive(Debug, Clone, Deserialize, Serialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct CreateKeyBody {
    pub name: String,
    pub role: String,
    /// Required for robot keys: the only robot id the key may write as.
    #[serde(default)]
    pub robot_id: Option<String>,
    /// RFC 3339; absent = never expires.
    #[serde(default)]
    pub expires_at: Option<String>,
}

#[derive(Debug, Clone, Serialize, Deserialize, ToSchema)]
pub struct CreateKeyResponse {
    pub key: ApiKeyJson,
    /// Shown once: send it as `Authorization: Bearer <secret>`.
    pub secret: String,
}

#[derive(Debug, Clone, Serialize, Deserialize, ToSchema)]
pub struct KeysResponse {
    pub keys: Vec<ApiKeyJson>,
}

/// Who the caller is (`GET /v1/auth/whoami`).
#[derive(Debug, Clone, Serialize, Deserialize, ToSchema)]
pub struct WhoAmIResponse {
    /// `viewer`, `robot` or `admin` (`admin` for loopback callers of a server without keys).
    pub role: String,
    /// The key's public id; null without a key.
    pub key_id: Option<String>,
    /// For robot keys: the only robot id the key may write as.
    pub robot_id: Option<String>,
    /// False while the server has no keys (loopback callers are then trusted as admin).
    pub auth_required: bool,
}

/// What a curation left (`DELETE /v1/landmarks/{id}/aspects/{aspect_id}`,
/// `POST …/move`, `POST /v1/landmarks/{id}/merge`).
#[derive(Debug, Clone, Serialize, Deserialize, ToSchema)]
pub struct CurationJson {
    /// The entries it touched, as they are now.
    pub landmarks: Vec<LandmarkJson>,
    /// The landmarks it removed (emptied, or merged into another).
    pub deleted_landmark_ids: Vec<String>,
    /// A moved aspect's yaw in its new entry; a merged landmark's frame's yaw
    /// in the other (absent when both follow the map's axes).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub yaw_deg: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub yaw_confidence: Option<f64>,
}

#[derive(Debug, Clone, Deserialize, Serialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct MoveAspectBody {
    /// Absent: into a new landmark.
    #[serde(default)]
    pub to_landmark_id: Option<String>,
    /// The label of the landmark it joins (a new one's default: the one it leaves).
    #[serde(default)]
    pub label: Option<String>,
}

#[derive(Debug, Clone, Deserialize, Serialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct MergeBody {
    /// The landmark whose aspects join this one; it is removed.
    pub from_landmark_id: String,
}

/// `GET /v1/events/recent`: the newest stored events, oldest first.
#[derive(Debug, Clone, Serialize, Deserialize, ToSchema)]
pub struct RecentEventsResponse {
    pub events: Vec<EventJson>,
}
