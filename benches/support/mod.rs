//! What the registry benchmarks share (each bench includes it as a module).

use std::time::Duration;

use landmark_registry::registry::ProvenanceInput;

/// A robot's provenance with its stereo sensor and a fixed capture time.
pub fn provenance(robot: &str) -> ProvenanceInput {
    ProvenanceInput {
        robot_id: robot.into(),
        sensor_id: format!("{robot}-stereo"),
        pose: None,
        captured_at: Some("2026-12-13T10:00:00Z".into()),
    }
}

/// The `p`-quantile of sorted durations (nearest rank).
pub fn percentile(sorted: &[Duration], p: f64) -> Duration {
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}
