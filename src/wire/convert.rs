//! Protobuf ⇄ core and domain types, as `From` impls in one place, so every
//! adapter (gRPC, CLI, store) converts the same way.

use super::meta::{CameraJson, ParamsJson, PoseJson, ProvenanceJson, WindowJson};
use super::pb;
use crate::domain::Pose;
use crate::vision::{Camera, Window};

impl From<&pb::Camera> for Camera {
    fn from(c: &pb::Camera) -> Self {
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

impl From<Camera> for pb::Camera {
    fn from(c: Camera) -> Self {
        pb::Camera {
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

impl From<&pb::Window> for Window {
    fn from(w: &pb::Window) -> Self {
        Window {
            x: w.x,
            y: w.y,
            w: w.w,
            h: w.h,
        }
    }
}

impl From<Window> for pb::Window {
    fn from(w: Window) -> Self {
        pb::Window {
            x: w.x,
            y: w.y,
            w: w.w,
            h: w.h,
        }
    }
}

impl From<&pb::Pose> for Pose {
    fn from(p: &pb::Pose) -> Self {
        Pose {
            x: p.x,
            y: p.y,
            z: p.z,
            yaw_deg: p.yaw_deg,
            quaternion: p.orientation.as_ref().map(|q| [q.w, q.x, q.y, q.z]),
        }
    }
}

impl From<Pose> for pb::Pose {
    fn from(p: Pose) -> Self {
        pb::Pose {
            x: p.x,
            y: p.y,
            z: p.z,
            yaw_deg: p.yaw_deg,
            orientation: p
                .quaternion
                .map(|[w, x, y, z]| pb::Quaternion { w, x, y, z }),
        }
    }
}

impl From<&PoseJson> for pb::Pose {
    fn from(p: &PoseJson) -> Self {
        Pose::from(*p).into()
    }
}

/// The JSON provenance (a frame directory's `meta.json`) as the CLI sends it.
impl From<&ProvenanceJson> for pb::Provenance {
    fn from(p: &ProvenanceJson) -> Self {
        pb::Provenance {
            robot_id: p.robot_id.clone(),
            sensor_id: p.sensor_id.clone(),
            pose: p.pose.as_ref().map(pb::Pose::from),
            captured_at: p.captured_at.clone().unwrap_or_default(),
        }
    }
}

impl From<&CameraJson> for pb::Camera {
    fn from(c: &CameraJson) -> Self {
        Camera::from(c).into()
    }
}

impl From<WindowJson> for pb::Window {
    fn from(w: WindowJson) -> Self {
        Window::from(w).into()
    }
}

/// The JSON `params` and the protobuf `PipelineParams` carry the same fields; the
/// REST adapter and the CLI both go through this one mapping.
impl From<&ParamsJson> for pb::PipelineParams {
    fn from(p: &ParamsJson) -> Self {
        pb::PipelineParams {
            bins: p.bins,
            m: p.m,
            z_th: p.z_th,
            patch: p.patch,
            statistic: p.statistic.clone(),
            axis_camera: p.axis_camera.map(|a| a.to_vec()).unwrap_or_default(),
            recipe: p.recipe.clone(),
            depth_range_m: p.depth_range_m.map(|r| r.to_vec()).unwrap_or_default(),
            camera_height_m: p.camera_height_m,
        }
    }
}
