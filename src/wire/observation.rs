//! The observation id a client derives for a frame that names none, the same in
//! the CLI, the Python client and docs/API.md ("Idempotency"): sending the same
//! frame again, from either, is then a retry the server answers without adding it.
//!
//! `frame-` and the first 40 hex digits of SHA-256 over
//! `landmark-registry/observation/1\n`, the robot id, `\n`, the depth source
//! (`right`, `disparity` or `depth`), `\n`, then the left image's bytes and the
//! depth source's bytes, each after its length as a little-endian u64.

use sha2::{Digest, Sha256};

/// The observation id of a frame: its robot's, and its images' bytes as sent.
pub fn frame_observation_id(
    robot_id: &str,
    left: &[u8],
    depth_source: &str,
    depth: &[u8],
) -> String {
    let mut hash = Sha256::new();
    hash.update(b"landmark-registry/observation/1\n");
    hash.update(robot_id.as_bytes());
    hash.update(b"\n");
    hash.update(depth_source.as_bytes());
    hash.update(b"\n");
    for part in [left, depth] {
        hash.update((part.len() as u64).to_le_bytes());
        hash.update(part);
    }
    let hex: String = hash.finalize()[..20]
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();
    format!("frame-{hex}")
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The vectors clients/python/tests/test_frame.py checks too: the two
    /// derivations agree.
    #[test]
    fn known_vectors() {
        assert_eq!(
            frame_observation_id(
                "robot_a",
                b"left image bytes",
                "disparity",
                b"disparity bytes"
            ),
            "frame-46e8e182ba698a2cd1d46db42a5ddcaf70d39d37"
        );
        assert_eq!(
            frame_observation_id("", b"left image bytes", "right", b"right image bytes"),
            "frame-ca5acf99bb8fc81f933acf7aff84346ec7b8994c"
        );
    }
}
