//! Plain types shared by the registry and the store (no behaviour beyond parsing).

use std::fmt;

/// One aspect (view) of a landmark: everything but its spatiogram.
#[derive(Debug, Clone, PartialEq)]
pub struct AspectInfo {
    pub id: String,
    pub landmark_id: String,
    pub provenance: Provenance,
    pub view_yaw_deg: f64,
    pub yaw_source: YawSource,
    pub source: AspectSource,
    /// The view's origin was on the landmark's axis (known from the frame), so
    /// registration of the landmark's aspects leaves it in place.
    pub anchored: bool,
    pub points: u64,
    pub observation_id: Option<String>,
    pub created_at_ms: i64,
    pub placement: Placement,
    /// Why `mode: auto` put the view in this landmark (its decision's reason),
    /// for whoever curates the map later.
    pub join_reason: Option<String>,
}

/// Where fusion put an aspect in its landmark's entry, besides its yaw: kept
/// with the aspect, so the entry is rebuilt from its aspects as it was built.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Placement {
    /// The registration offset (landmark-frame x, z, metres) that moved the
    /// view's origin onto the entry's.
    pub offset_m: [f64; 2],
    /// In the fused mixture; `false`: held out, its estimated yaw ambiguous.
    pub in_entry: bool,
    /// How much the estimated yaw's peak beat the best one ≥ 30° away
    /// (estimated yaws only).
    pub yaw_confidence: Option<f64>,
    /// How many aspects the entry held when this held-out aspect was last
    /// estimated against it (it is tried again once the entry has grown).
    pub checked_entry_aspects: i64,
}

impl Default for Placement {
    fn default() -> Self {
        Self {
            offset_m: [0.0, 0.0],
            in_entry: true,
            yaw_confidence: None,
            checked_entry_aspects: 0,
        }
    }
}

/// A registered sensor (or one only seen in provenance, with no camera yet): what
/// frames that name it may leave out.
#[derive(Debug, Clone, PartialEq)]
pub struct Sensor {
    pub id: String,
    pub robot_id: String,
    /// Absent for sensors only seen in provenance, never registered.
    pub camera: Option<crate::vision::Camera>,
    /// Height of the optical centre above the ground (m): enables the ground filter.
    pub mount_height_m: Option<f64>,
    /// Depths (metres) the sensor images landmarks at, `[near, far]`: the stereo
    /// disparity range of its raw pairs.
    pub depth_range_m: Option<[f64; 2]>,
    pub registered_at_ms: Option<i64>,
    pub updated_at_ms: i64,
}

/// Robot pose in the map frame (x, y horizontal, z up; metres). Orientation is a
/// heading (degrees, counter-clockwise from +x) or a full quaternion (w, x, y, z).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pose {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub yaw_deg: Option<f64>,
    pub quaternion: Option<[f64; 4]>,
}

impl Pose {
    /// The heading in radians, from the yaw or the quaternion's rotation about z.
    pub fn heading(&self) -> Option<f64> {
        if let Some(y) = self.yaw_deg {
            return Some(y.to_radians());
        }
        self.quaternion
            .map(|[w, x, y, z]| (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z)))
    }
}

/// How an aspect's yaw in the landmark frame was obtained (SPEC §7).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum YawSource {
    Given,
    Pose,
    Estimated,
}

impl YawSource {
    pub fn as_str(self) -> &'static str {
        match self {
            YawSource::Given => "given",
            YawSource::Pose => "pose",
            YawSource::Estimated => "estimated",
        }
    }

    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "given" => Some(Self::Given),
            "pose" => Some(Self::Pose),
            "estimated" => Some(Self::Estimated),
            _ => None,
        }
    }
}

impl fmt::Display for YawSource {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Whether an aspect came from a frame processed here or a prebuilt spatiogram.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AspectSource {
    Frame,
    Prebuilt,
}

impl AspectSource {
    pub fn as_str(self) -> &'static str {
        match self {
            AspectSource::Frame => "frame",
            AspectSource::Prebuilt => "prebuilt",
        }
    }

    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "frame" => Some(Self::Frame),
            "prebuilt" => Some(Self::Prebuilt),
            _ => None,
        }
    }
}

/// Who saw an aspect, with what, from where, when.
#[derive(Debug, Clone, PartialEq)]
pub struct Provenance {
    pub robot_id: String,
    pub sensor_id: String,
    pub pose: Option<Pose>,
    /// Unix milliseconds, UTC.
    pub captured_at_ms: i64,
}

/// Kinds of change-feed events.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EventKind {
    Created,
    Fused,
    Deleted,
    Rebuilt,
}

impl EventKind {
    pub fn as_str(self) -> &'static str {
        match self {
            EventKind::Created => "created",
            EventKind::Fused => "fused",
            EventKind::Deleted => "deleted",
            EventKind::Rebuilt => "rebuilt",
        }
    }

    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "created" => Some(Self::Created),
            "fused" => Some(Self::Fused),
            "deleted" => Some(Self::Deleted),
            "rebuilt" => Some(Self::Rebuilt),
            _ => None,
        }
    }
}

/// One change-feed event as committed.
#[derive(Debug, Clone, PartialEq)]
pub struct LandmarkEvent {
    pub sequence: i64,
    pub kind: EventKind,
    pub landmark_id: String,
    pub aspect_id: Option<String>,
    pub version: i64,
    pub at_ms: i64,
}

/// What a listing of landmarks is ordered by (ties: by id, in the same direction).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum LandmarkSort {
    UpdatedAt,
    /// Oldest first by default: the order of the first releases (ids are UUIDv7).
    #[default]
    CreatedAt,
    /// Case-insensitive (ASCII letters).
    Label,
    /// The number of aspects.
    Aspects,
}

spatiogram::named_enum!(LandmarkSort {
    UpdatedAt => "updated_at",
    CreatedAt => "created_at",
    Label => "label",
    Aspects => "aspects",
});

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SortOrder {
    #[default]
    Asc,
    Desc,
}

spatiogram::named_enum!(SortOrder { Asc => "asc", Desc => "desc" });

/// RFC 3339 (UTC, milliseconds) of Unix milliseconds.
pub fn format_time(ms: i64) -> String {
    let t = time::OffsetDateTime::from_unix_timestamp_nanos(i128::from(ms) * 1_000_000)
        .unwrap_or(time::OffsetDateTime::UNIX_EPOCH);
    t.format(&time::format_description::well_known::Rfc3339)
        .unwrap_or_else(|_| ms.to_string())
}

/// Unix milliseconds of an RFC 3339 time, or `None` if it does not parse.
pub fn parse_time(s: &str) -> Option<i64> {
    let t = time::OffsetDateTime::parse(s, &time::format_description::well_known::Rfc3339).ok()?;
    i64::try_from(t.unix_timestamp_nanos() / 1_000_000).ok()
}

pub fn now_ms() -> i64 {
    (time::OffsetDateTime::now_utc().unix_timestamp_nanos() / 1_000_000) as i64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn times_round_trip_in_rfc3339() {
        let ms = parse_time("2026-12-13T21:36:29.250Z").unwrap();
        assert_eq!(format_time(ms), "2026-12-13T21:36:29.25Z");
        assert_eq!(parse_time("2026-12-13T22:36:29.250+01:00"), Some(ms));
        assert_eq!(parse_time("yesterday"), None);
    }

    #[test]
    fn heading_from_a_quaternion() {
        let half = 0.5f64.to_radians() * 60.0;
        let pose = Pose {
            quaternion: Some([half.cos(), 0.0, 0.0, half.sin()]),
            ..Pose::default()
        };
        assert!((pose.heading().unwrap() - 60f64.to_radians()).abs() < 1e-12);
    }
}
