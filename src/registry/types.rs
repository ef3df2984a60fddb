//! Requests and results of the application layer, transport-neutral. Enumerated
//! strings (mode, measure, statistic) arrive raw and are parsed by the registry, so
//! every transport gets the same validation and the same error messages.

pub use crate::domain::{AspectInfo, Sensor};
use crate::domain::{Pose, YawSource};
use crate::spatiogram::{Measure, Spatiogram};
pub use crate::vision::Warning;
use crate::vision::{Camera, Window};

/// Where a frame's depth comes from (encoded bytes, decoded by the registry).
#[derive(Debug, Clone, PartialEq)]
pub enum DepthSource {
    /// The right image of the rectified pair: the service runs stereo matching.
    Right(Vec<u8>),
    /// 16-bit PNG `d·256` or raw little-endian float32.
    Disparity(Vec<u8>),
    /// 16-bit PNG millimetres or raw little-endian float32 metres.
    Depth(Vec<u8>),
}

/// Overrides of the pipeline defaults (SPEC §8 `params`).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ParamOverrides {
    pub bins: Option<u32>,
    pub m: Option<u32>,
    pub z_th: Option<f64>,
    pub patch: Option<u32>,
    /// "median" | "mean"
    pub statistic: Option<String>,
    /// A point on the landmark's vertical axis in the camera frame (m), when the
    /// robot knows it: the origin goes there (`OriginMode::Known`).
    pub axis_camera: Option<[f64; 3]>,
    /// "recognition" | "paper" (absent = the server's recipe).
    pub recipe: Option<String>,
    /// `[near, far]` metres: the stereo disparity range of a raw pair (absent: the
    /// sensor's, else found from the frame).
    pub depth_range_m: Option<[f64; 2]>,
    /// Height of the camera above the ground (m; absent: the sensor's mount height).
    pub camera_height_m: Option<f64>,
}

/// One frame as a client sends it.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// PNG or JPEG bytes of the left image.
    pub left: Vec<u8>,
    pub depth: DepthSource,
    /// Absent when the sensor that took the frame is registered with its camera.
    pub camera: Option<Camera>,
    /// The sensor that took the frame (for ingest, absent = the provenance's).
    pub sensor_id: Option<String>,
    pub window: Window,
    pub pitch_deg: f64,
    pub roll_deg: f64,
    pub params: ParamOverrides,
}

/// Provenance as a client sends it; `captured_at` is RFC 3339 (absent = now).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ProvenanceInput {
    pub robot_id: String,
    pub sensor_id: String,
    pub pose: Option<Pose>,
    pub captured_at: Option<String>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct IngestFrameRequest {
    pub frame: Frame,
    pub provenance: ProvenanceInput,
    /// "create" | "fuse" | "auto" (absent = auto)
    pub mode: Option<String>,
    pub landmark_id: Option<String>,
    pub label: Option<String>,
    /// Absent on fuse/auto means "estimate it".
    pub view_yaw_deg: Option<f64>,
    pub observation_id: Option<String>,
}

/// The outcome of an ingest (frame or prebuilt), also what a retry returns.
#[derive(Debug, Clone, PartialEq)]
pub struct IngestResult {
    pub landmark_id: String,
    pub aspect_id: String,
    pub created: bool,
    /// An earlier request with this observation id did it: this is its answer
    /// again, and nothing was added now.
    pub replayed: bool,
    pub view_yaw_deg: f64,
    pub yaw_source: YawSource,
    /// Similarity to the entry the aspect was fused into, when it was estimated.
    pub similarity: Option<f64>,
    pub points: u64,
    /// How sure the estimated yaw is (estimated yaws only): how much its peak
    /// beats the best one ≥ 30° away.
    pub yaw_confidence: Option<f64>,
    /// The aspect is part of the fused entry; `false`: its estimated yaw is
    /// ambiguous, so it is stored but held out until the entry can tell.
    pub in_entry: bool,
    /// How `mode: auto` decided (auto only; not kept for replays).
    pub decision: Option<AutoDecision>,
    /// What the caller should know that did not stop the request (not kept for
    /// replays: an idempotent retry answers without them).
    pub warnings: Vec<Warning>,
}

/// Why `mode: auto` joined a landmark or made a new one (SPEC §7): the best and
/// runner-up match, and the evidence the join needed.
#[derive(Debug, Clone, PartialEq)]
pub struct AutoDecision {
    pub best: Option<AutoCandidate>,
    pub runner_up: Option<AutoCandidate>,
    /// The similarity the best needed (in the ranking measure's units): the
    /// threshold, or the lower one when both have map positions close together.
    pub threshold: f64,
    /// How far the best had to beat the runner-up.
    pub margin: f64,
    /// Landmarks farther than this on the map were not candidates (when the frame
    /// has a map position).
    pub max_distance_m: Option<f64>,
    pub joined: bool,
    /// The decision in words.
    pub reason: String,
}

/// A landmark `mode: auto` weighed.
#[derive(Debug, Clone, PartialEq)]
pub struct AutoCandidate {
    pub landmark_id: String,
    pub label: String,
    pub similarity: f64,
    /// From the frame's map position to the landmark's, when both are known.
    pub distance_m: Option<f64>,
}

/// A sensor as a client registers it.
#[derive(Debug, Clone, PartialEq)]
pub struct RegisterSensorRequest {
    pub sensor_id: String,
    pub robot_id: String,
    pub camera: Camera,
    pub mount_height_m: Option<f64>,
    pub depth_range_m: Option<[f64; 2]>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct CreateLandmarkRequest {
    pub label: Option<String>,
    pub spatiogram: Spatiogram,
    pub provenance: ProvenanceInput,
    pub view_yaw_deg: Option<f64>,
    pub observation_id: Option<String>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct AddAspectRequest {
    pub landmark_id: String,
    pub spatiogram: Spatiogram,
    pub provenance: ProvenanceInput,
    pub view_yaw_deg: Option<f64>,
    pub observation_id: Option<String>,
}

/// A region of the map (x, y in metres).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Region {
    pub min_x: f64,
    pub min_y: f64,
    pub max_x: f64,
    pub max_y: f64,
}

/// Query filters: a landmark passes when it has an aspect matching all of robot,
/// sensor and time range, and its label and map position match.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct QueryFilter {
    pub robot_id: Option<String>,
    pub sensor_id: Option<String>,
    pub label: Option<String>,
    pub since: Option<String>,
    pub until: Option<String>,
    pub region: Option<Region>,
}

#[derive(Debug, Clone, PartialEq)]
pub enum Probe {
    Spatiogram(Spatiogram),
    Frame(Box<Frame>),
}

#[derive(Debug, Clone, PartialEq)]
pub struct QueryRequest {
    pub probe: Probe,
    pub k: Option<u32>,
    /// Absent = true.
    pub estimate_yaw: Option<bool>,
    /// "colour_weighted" | "normalized" | "raw" (absent = the configured default,
    /// or the frame's recipe's when it names another)
    pub measure: Option<String>,
    pub filter: QueryFilter,
    /// Search the query's origin with the yaw (absent = the configured default).
    pub origin_search: Option<bool>,
    /// Only matches at or above this similarity, in [0, 1].
    pub min_similarity: Option<f64>,
    /// Search until the result is proven equal to exhaustive search (absent = false:
    /// the screened search, which says whether it was).
    pub exact: Option<bool>,
}

impl QueryRequest {
    /// The `k` best matches of `probe`, every other setting at its default.
    pub fn top(probe: Probe, k: u32) -> Self {
        Self {
            probe,
            k: Some(k),
            estimate_yaw: None,
            measure: None,
            filter: QueryFilter::default(),
            origin_search: None,
            min_similarity: None,
            exact: None,
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Match {
    pub landmark_id: String,
    pub label: String,
    pub similarity: f64,
    pub yaw_deg: Option<f64>,
    pub yaw_confidence: Option<f64>,
    pub runner_up_yaw_deg: Option<f64>,
    /// Two near-equal yaw peaks (confidence below the configured bound): the
    /// landmark looks nearly the same from both, `runner_up_yaw_deg` is the other.
    pub yaw_ambiguous: Option<bool>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct QueryResult {
    pub matches: Vec<Match>,
    pub measure: Measure,
    /// Proven equal to what scoring every candidate would return (always when the
    /// request asked for `exact`).
    pub exact: bool,
    /// About the probe frame, when the probe is a frame.
    pub warnings: Vec<Warning>,
}

#[derive(Debug, Clone, PartialEq)]
pub enum SpatiogramRef {
    Spatiogram(Spatiogram),
    Landmark(String),
}

#[derive(Debug, Clone, PartialEq)]
pub struct CompareRequest {
    pub a: SpatiogramRef,
    pub b: SpatiogramRef,
    pub estimate_yaw: Option<bool>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct CompareResult {
    /// ρ(R_y(yaw)·a, b)
    pub similarity: f64,
    /// ρ̂ at the same yaw
    pub normalized_similarity: f64,
    /// ρ̂ · √B at the same yaw (the recognising recipe's ranking)
    pub colour_weighted_similarity: f64,
    pub yaw_deg: f64,
    /// The server's measure: the curve's, a query's by default and the similarity
    /// matrix's.
    pub measure: Measure,
    /// (yaw_deg, similarity) over the coarse grid; empty without yaw estimation.
    pub curve: Vec<(f64, f64)>,
}

/// Pairwise similarities of a set of landmarks.
#[derive(Debug, Clone, PartialEq)]
pub struct SimilarityMatrix {
    pub landmarks: Vec<LandmarkSummary>,
    /// `values[i][j]`: landmark i as the query against landmark j.
    pub values: Vec<Vec<f64>>,
    /// The server's measure, the values'.
    pub measure: Measure,
}

#[derive(Debug, Clone, PartialEq)]
pub struct LandmarkSummary {
    pub landmark_id: String,
    pub label: String,
    pub aspects: u32,
    pub created_at_ms: i64,
    pub updated_at_ms: i64,
    /// The distinct robots and sensors of its aspects, sorted.
    pub robots: Vec<String>,
    pub sensors: Vec<String>,
}

/// A listing of landmarks as a client asks for it: strings arrive raw and are
/// validated by the registry (field-named errors), absent = no filter.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ListLandmarksRequest {
    pub limit: Option<u32>,
    /// `next_cursor` of the previous page, with the same sort and order.
    pub cursor: Option<String>,
    /// Landmarks with an aspect of this robot (and sensor, when both are given).
    pub robot_id: Option<String>,
    pub sensor_id: Option<String>,
    /// A case-insensitive substring of the label.
    pub label: Option<String>,
    /// RFC 3339 bounds on the last update, inclusive.
    pub since: Option<String>,
    pub until: Option<String>,
    /// "updated_at" | "created_at" (default) | "label" | "aspects"
    pub sort: Option<String>,
    /// "asc" (default) | "desc"
    pub order: Option<String>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct LandmarkDetail {
    pub summary: LandmarkSummary,
    pub spatiogram: Spatiogram,
    /// Aspects in the fused entry; the others are held out (ambiguous yaw).
    pub entry_aspects: u32,
    pub version: i64,
    pub created_at_ms: i64,
    pub position: Option<[f64; 3]>,
}

/// One page of a listing; `next_cursor` is absent on the last page.
#[derive(Debug, Clone, PartialEq)]
pub struct Page<T> {
    pub items: Vec<T>,
    pub next_cursor: Option<String>,
}
