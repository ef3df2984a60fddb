//! Map geometry: where a frame's landmark sits on the map, and from which azimuth
//! a robot sees it.

use crate::domain::Pose;

/// Azimuth (radians) of a camera at map position `camera` around a landmark at
/// `landmark`, in a landmark frame aligned with the map (x_L = x, z_L = −y).
pub(super) fn azimuth_from_map(camera: [f64; 2], landmark: [f64; 2]) -> f64 {
    let (dx, dy) = (camera[0] - landmark[0], camera[1] - landmark[1]);
    dx.atan2(-dy).rem_euclid(std::f64::consts::TAU)
}

/// Where on the map a frame's landmark centre is, from the robot pose (camera
/// assumed at the robot's position and heading).
pub(super) fn locate(pose: &Pose, origin_camera: [f64; 3], pitch: f64) -> Option<[f64; 3]> {
    let heading = pose.heading()?;
    let [x, y, z] = origin_camera;
    // level by pitch: forward and down components in a gravity-aligned frame
    let forward = z * pitch.cos() - y * pitch.sin();
    let down = z * pitch.sin() + y * pitch.cos();
    let (s, c) = heading.sin_cos();
    Some([
        pose.x + forward * c + x * s,
        pose.y + forward * s - x * c,
        pose.z - down,
    ])
}
