//! The frame `meta` JSON of SPEC §8: the JSON part of a REST multipart upload, and
//! the `meta.json` of a frame directory (the CLI, the demo). Shared by REST, the
//! CLI and the export document, so there is one definition of each shape.

use serde::de::DeserializeOwned;
use serde::{Deserialize, Deserializer, Serialize};
use utoipa::ToSchema;

use crate::domain::Pose;
use crate::vision::{Camera, Window};

#[derive(Debug, Clone, Deserialize, Serialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct CameraJson {
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    #[serde(default)]
    pub baseline_m: f64,
    #[serde(default)]
    pub doffs: f64,
    pub width: u32,
    pub height: u32,
}

#[derive(Debug, Clone, Copy, Deserialize, Serialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct WindowJson {
    pub x: u32,
    pub y: u32,
    pub w: u32,
    pub h: u32,
}

#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize, ToSchema, Default)]
#[serde(deny_unknown_fields)]
pub struct PoseJson {
    pub x: f64,
    pub y: f64,
    #[serde(default)]
    pub z: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub yaw_deg: Option<f64>,
    /// Unit quaternion [w, x, y, z], instead of `yaw_deg`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub orientation: Option<[f64; 4]>,
}

#[derive(Debug, Clone, Deserialize, Serialize, ToSchema, Default)]
#[serde(deny_unknown_fields)]
pub struct ParamsJson {
    pub bins: Option<u32>,
    pub m: Option<u32>,
    pub z_th: Option<f64>,
    pub patch: Option<u32>,
    /// "median" | "mean"
    pub statistic: Option<String>,
    /// A point on the landmark's vertical axis in the camera frame (m), if known.
    #[serde(default)]
    pub axis_camera: Option<[f64; 3]>,
    /// "recognition" (the server's default) | "paper"
    #[serde(default)]
    pub recipe: Option<String>,
    /// `[near, far]` metres: the stereo disparity range of a raw pair.
    #[serde(default)]
    pub depth_range_m: Option<[f64; 2]>,
    /// Height of the camera above the ground (m): enables the ground filter.
    #[serde(default)]
    pub camera_height_m: Option<f64>,
}

#[derive(Debug, Clone, Deserialize, Serialize, ToSchema, Default)]
#[serde(deny_unknown_fields)]
pub struct FilterJson {
    pub robot_id: Option<String>,
    pub sensor_id: Option<String>,
    pub label: Option<String>,
    /// RFC 3339
    pub since: Option<String>,
    /// RFC 3339
    pub until: Option<String>,
    /// Map region `[min_x, min_y, max_x, max_y]` (metres).
    pub region: Option<[f64; 4]>,
}

/// Who observed, with which sensor, from where and when: the protobuf
/// `Provenance`, flattened into every JSON body that writes an observation (the
/// field names of SPEC §8 at the top level).
#[derive(Debug, Clone, Deserialize, Serialize, ToSchema, Default, PartialEq)]
pub struct ProvenanceJson {
    /// Optional with a robot key, which supplies it.
    #[serde(default)]
    pub robot_id: String,
    #[serde(default)]
    pub sensor_id: String,
    #[serde(default)]
    pub pose: Option<PoseJson>,
    /// RFC 3339; absent = when the server receives it.
    #[serde(default)]
    pub captured_at: Option<String>,
}

/// What a query asks besides its probe: flattened into the JSON query body and
/// into a frame's `meta` when the frame is the probe.
#[derive(Debug, Clone, Deserialize, Serialize, ToSchema, Default)]
pub struct QueryOptionsJson {
    #[serde(default)]
    pub k: Option<u32>,
    #[serde(default)]
    pub estimate_yaw: Option<bool>,
    /// "colour_weighted" (the default; "normalized" in the paper's recipe) |
    /// "normalized" | "raw"
    #[serde(default)]
    pub measure: Option<String>,
    #[serde(default)]
    pub filter: Option<FilterJson>,
    /// Search the query's origin with the yaw (absent = the server's default).
    #[serde(default)]
    pub origin_search: Option<bool>,
    /// Return only matches at or above this similarity, in [0, 1].
    #[serde(default)]
    pub min_similarity: Option<f64>,
    /// Return exactly what scoring every candidate would (absent = false).
    #[serde(default)]
    pub exact: Option<bool>,
}

/// The `meta` part of a multipart frame upload (ingest, build, or query).
#[derive(Debug, Clone, Deserialize, Serialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct FrameMeta {
    /// Absent when `sensor_id` names a sensor registered with its camera.
    #[serde(default)]
    pub camera: Option<CameraJson>,
    pub window: WindowJson,
    #[serde(default)]
    pub pitch_deg: f64,
    #[serde(default)]
    pub roll_deg: f64,
    #[serde(flatten, deserialize_with = "flattened")]
    pub provenance: ProvenanceJson,
    /// "create" | "fuse" | "auto"
    #[serde(default)]
    pub mode: Option<String>,
    #[serde(default)]
    pub landmark_id: Option<String>,
    #[serde(default)]
    pub label: Option<String>,
    #[serde(default)]
    pub view_yaw_deg: Option<f64>,
    #[serde(default)]
    pub observation_id: Option<String>,
    #[serde(default)]
    pub params: Option<ParamsJson>,
    /// When a frame is the probe of a query.
    #[serde(flatten, deserialize_with = "flattened")]
    pub query: QueryOptionsJson,
}

impl From<&CameraJson> for Camera {
    fn from(c: &CameraJson) -> Self {
        Camera {
            fx: c.fx,
            fy: c.fy,
            cx: c.cx,
            cy: c.cy,
            baseline_m: c.baseline_m,
            doffs: c.doffs,
            width: c.width,
            height: c.height,
        }
    }
}

impl From<Camera> for CameraJson {
    fn from(c: Camera) -> Self {
        CameraJson {
            fx: c.fx,
            fy: c.fy,
            cx: c.cx,
            cy: c.cy,
            baseline_m: c.baseline_m,
            doffs: c.doffs,
            width: c.width,
            height: c.height,
        }
    }
}

impl From<WindowJson> for Window {
    fn from(w: WindowJson) -> Self {
        Window {
            x: w.x,
            y: w.y,
            w: w.w,
            h: w.h,
        }
    }
}

impl From<Window> for WindowJson {
    fn from(w: Window) -> Self {
        WindowJson {
            x: w.x,
            y: w.y,
            w: w.w,
            h: w.h,
        }
    }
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

/// JSON that does not parse as the expected shape, with the path of the offending
/// field (e.g. `spatiogram.channels[0].bins`).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{field}: invalid JSON: {message}")]
pub struct JsonError {
    pub field: String,
    pub message: String,
}

/// Marks the path a flattened part puts in front of its error message.
const PATH_MARK: char = '\u{1f}';

/// A flattened field's deserializer (`#[serde(flatten, deserialize_with =
/// "flattened")]`): serde reads a flattened part from a buffer after the map, so
/// the path of an error inside it is lost; this one tracks it and puts it in the
/// message, where [`parse_json`] finds it again.
pub fn flattened<'de, D: Deserializer<'de>, T: Deserialize<'de>>(d: D) -> Result<T, D::Error> {
    serde_path_to_error::deserialize(d).map_err(|e| {
        serde::de::Error::custom(format_args!(
            "{PATH_MARK}{}{PATH_MARK}{}",
            e.path(),
            e.inner()
        ))
    })
}

/// Parse JSON, naming the offending field by its path below `prefix` (`body` when
/// the document itself is wrong and there is no prefix).
pub fn parse_json<T: DeserializeOwned>(prefix: &str, bytes: &[u8]) -> Result<T, JsonError> {
    let mut de = serde_json::Deserializer::from_slice(bytes);
    serde_path_to_error::deserialize(&mut de).map_err(|e| {
        let mut path = e.path().to_string();
        let mut message = e.inner().to_string();
        if path == "." {
            if let Some((inner, rest)) = message
                .strip_prefix(PATH_MARK)
                .and_then(|m| m.split_once(PATH_MARK))
            {
                // an error inside a flattened part
                (path, message) = (inner.to_string(), rest.to_string());
            } else if let Some(name) = message
                .strip_prefix("unknown field `")
                .and_then(|m| m.split('`').next())
            {
                // beside flattened parts, unknown fields are found after the map
                path = name.to_string();
            }
        }
        let field = match (prefix.is_empty(), path.as_str()) {
            (true, ".") => "body".to_string(),
            (true, p) => p.to_string(),
            (false, ".") => prefix.to_string(),
            (false, p) => format!("{prefix}.{p}"),
        };
        JsonError { field, message }
    })
}
