//! Frame directories, as a robot (or the demo) leaves them: `meta.json` (the SPEC
//! §8 frame `meta` object: camera, window, provenance, mode, …), `left.png` (or
//! `.jpg`) and one of `right.png` (raw pair: the server matches it),
//! `disparity.png` (16-bit, d·256) or `depth.png` (16-bit mm); and spatiogram JSON
//! files.

use std::path::Path;

use super::Error;
use crate::wire::meta::FrameMeta;
use crate::wire::pb;

pub(super) fn read_file(path: &Path) -> Result<Vec<u8>, Error> {
    std::fs::read(path).map_err(|e| format!("{}: {e}", path.display()).into())
}

pub(super) fn read_spatiogram(path: &Path) -> Result<pb::Spatiogram, Error> {
    let bytes = read_file(path)?;
    serde_json::from_slice(&bytes)
        .map_err(|e| format!("{}: not a spatiogram JSON: {e}", path.display()).into())
}

/// A frame directory as the gRPC frame plus its meta.
pub fn read_frame_dir(dir: &Path) -> Result<(pb::Frame, FrameMeta), Error> {
    let meta_path = dir.join("meta.json");
    let meta: FrameMeta = serde_json::from_slice(&read_file(&meta_path)?)
        .map_err(|e| format!("{}: {e}", meta_path.display()))?;
    let first = |names: &[&str]| names.iter().map(|n| dir.join(n)).find(|p| p.exists());
    let left = first(&["left.png", "left.jpg", "left.jpeg"])
        .ok_or_else(|| format!("{}: no left.png or left.jpg", dir.display()))?;
    use pb::frame::DepthSource as D;
    let depth = if let Some(p) = first(&["right.png", "right.jpg"]) {
        D::Right(read_file(&p)?)
    } else if let Some(p) = first(&["disparity.png", "disparity.f32"]) {
        D::Disparity(read_file(&p)?)
    } else if let Some(p) = first(&["depth.png", "depth.f32"]) {
        D::Depth(read_file(&p)?)
    } else {
        return Err(format!(
            "{}: needs right.png, disparity.png or depth.png",
            dir.display()
        )
        .into());
    };
    let frame = pb::Frame {
        left: read_file(&left)?,
        depth_source: Some(depth),
        camera: meta.camera.as_ref().map(pb::Camera::from),
        window: Some(meta.window.into()),
        pitch_deg: meta.pitch_deg,
        roll_deg: meta.roll_deg,
        params: meta.params.as_ref().map(pb::PipelineParams::from),
        sensor_id: meta.provenance.sensor_id.clone(),
    };
    Ok((frame, meta))
}

/// The observation id of a request that names none: a hash of everything it says
/// (images, camera, window, provenance, mode, …), so sending the same frame or
/// file again is recognised by the server as a retry and changes nothing.
pub(super) fn content_observation_id(request: &impl prost::Message) -> String {
    use sha2::{Digest, Sha256};
    let digest = Sha256::digest(request.encode_to_vec());
    let hex: String = digest[..16].iter().map(|b| format!("{b:02x}")).collect();
    format!("content-{hex}")
}

/// A frame request's observation id when its meta names none (unless `force`):
/// the one derivation the Python client and docs/API.md share, from its robot
/// and its images' bytes ([`crate::wire::frame_observation_id`]).
pub(super) fn derive_frame_observation_id(request: &mut pb::IngestFrameRequest, force: bool) {
    use pb::frame::DepthSource;
    if force || !request.observation_id.is_empty() {
        return;
    }
    let Some(frame) = &request.frame else { return };
    let (source, depth) = match &frame.depth_source {
        Some(DepthSource::Right(b)) => ("right", b),
        Some(DepthSource::Disparity(b)) => ("disparity", b),
        Some(DepthSource::Depth(b)) => ("depth", b),
        None => return,
    };
    let robot = request
        .provenance
        .as_ref()
        .map_or("", |p| p.robot_id.as_str());
    request.observation_id = crate::wire::frame_observation_id(robot, &frame.left, source, depth);
}

/// `request`'s observation id when it has one, else (unless `force`) the hash of
/// its content.
pub(super) fn derive_observation_id<M: prost::Message>(
    request: &mut M,
    id: impl Fn(&mut M) -> &mut String,
    force: bool,
) {
    if !force && id(request).is_empty() {
        *id(request) = content_observation_id(request);
    }
}

pub(super) fn ingest_request(frame: pb::Frame, meta: FrameMeta) -> pb::IngestFrameRequest {
    pb::IngestFrameRequest {
        frame: Some(frame),
        provenance: Some(pb::Provenance::from(&meta.provenance)),
        mode: meta.mode.unwrap_or_default(),
        landmark_id: meta.landmark_id.unwrap_or_default(),
        label: meta.label.unwrap_or_default(),
        view_yaw_deg: meta.view_yaw_deg,
        observation_id: meta.observation_id.unwrap_or_default(),
    }
}
