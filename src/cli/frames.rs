//! Frame directories, as a robot (or the demo) leaves them: `meta.json` (the SPEC
//! §8 frame `meta` object: camera, window, provenance, mode, …), `left.png` (or
//! `.jpg`) and one of `right.png` (raw pair: the server matches it),
//! `disparity.png` (16-bit, d·256) or `depth.png` (16-bit mm); and spatiogram JSON
//! files.

use std::path::Path;

use super::Error;
use crate::wire::meta::{FrameMeta, PoseJson};
use crate::wire::pb;

pub(super) fn read_file(path: &Path) -> Result<Vec<u8>, Error> {
    std::fs::read(path).map_err(|e| format!("{}: {e}", path.display()).into())
}

pub(super) fn read_spatiogram(path: &Path) -> Result<pb::Spatiogram, Error> {
    let bytes = read_file(path)?;
    serde_json::from_slice(&bytes)
        .map_err(|e| format!("{}: not a spatiogram JSON: {e}", path.display()).into())
}

pub(super) fn pose_pb(p: &PoseJson) -> pb::Pose {
    pb::Pose {
        x: p.x,
        y: p.y,
        z: p.z,
        yaw_deg: p.yaw_deg,
        orientation: p
            .orientation
            .map(|[w, x, y, z]| pb::Quaternion { w, x, y, z }),
    }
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
    let c = &meta.camera;
    let w = meta.window;
    let frame = pb::Frame {
        left: read_file(&left)?,
        depth_source: Some(depth),
        camera: Some(pb::Camera {
            fx: c.fx,
            fy: c.fy,
            cx: c.cx,
            cy: c.cy,
            baseline_m: c.baseline_m,
            doffs: c.doffs,
            width: c.width,
            height: c.height,
        }),
        window: Some(pb::Window {
            x: w.x,
            y: w.y,
            w: w.w,
            h: w.h,
        }),
        pitch_deg: meta.pitch_deg,
        roll_deg: meta.roll_deg,
        params: meta.params.as_ref().map(|p| pb::PipelineParams {
            bins: p.bins,
            m: p.m,
            z_th: p.z_th,
            patch: p.patch,
            statistic: p.statistic.clone(),
            axis_camera: p.axis_camera.map(|a| a.to_vec()).unwrap_or_default(),
        }),
    };
    Ok((frame, meta))
}

pub(super) fn ingest_request(frame: pb::Frame, meta: FrameMeta) -> pb::IngestFrameRequest {
    pb::IngestFrameRequest {
        frame: Some(frame),
        robot_id: meta.robot_id,
        sensor_id: meta.sensor_id,
        pose: meta.pose.as_ref().map(pose_pb),
        captured_at: meta.captured_at.unwrap_or_default(),
        mode: meta.mode.unwrap_or_default(),
        landmark_id: meta.landmark_id.unwrap_or_default(),
        label: meta.label.unwrap_or_default(),
        view_yaw_deg: meta.view_yaw_deg,
        observation_id: meta.observation_id.unwrap_or_default(),
    }
}
