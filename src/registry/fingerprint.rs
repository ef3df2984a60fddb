//! A fingerprint of everything a request says, so an idempotent retry (same
//! observation id, same request) is told apart from a conflicting reuse.

use sha2::{Digest, Sha256};

use crate::spatiogram::Spatiogram;

use super::types::{DepthSource, Frame, ProvenanceInput};

/// A fingerprint of everything a request says, for telling a retry from a conflict.
pub(super) struct Fingerprint(Sha256);

impl Fingerprint {
    pub(super) fn new(operation: &str) -> Self {
        let mut h = Sha256::new();
        h.update(operation.as_bytes());
        Self(h)
    }

    pub(super) fn bytes(&mut self, b: &[u8]) -> &mut Self {
        self.0.update((b.len() as u64).to_le_bytes());
        self.0.update(b);
        self
    }

    pub(super) fn str(&mut self, s: Option<&str>) -> &mut Self {
        match s {
            None => self.bytes(b"\0none"),
            Some(s) => self.bytes(s.as_bytes()),
        }
    }

    pub(super) fn num(&mut self, v: Option<f64>) -> &mut Self {
        match v {
            None => self.bytes(b"\0none"),
            Some(v) => self.bytes(&v.to_bits().to_le_bytes()),
        }
    }

    pub(super) fn provenance(&mut self, p: &ProvenanceInput) -> &mut Self {
        self.str(Some(&p.robot_id))
            .str(Some(&p.sensor_id))
            .str(p.captured_at.as_deref());
        match &p.pose {
            None => self.bytes(b"\0nopose"),
            Some(pose) => {
                self.num(Some(pose.x))
                    .num(Some(pose.y))
                    .num(Some(pose.z))
                    .num(pose.yaw_deg);
                for v in pose.quaternion.unwrap_or([f64::NAN; 4]) {
                    self.num(Some(v));
                }
                self
            }
        }
    }

    pub(super) fn spatiogram(&mut self, s: &Spatiogram) -> &mut Self {
        // the format-1 blob, not the current one: a retry must match what was
        // fingerprinted before the storage format changed
        self.bytes(&crate::wire::protobuf_blob(s))
    }

    pub(super) fn frame(&mut self, f: &Frame) -> &mut Self {
        self.bytes(&f.left);
        match &f.depth {
            DepthSource::Right(b) => self.str(Some("right")).bytes(b),
            DepthSource::Disparity(b) => self.str(Some("disparity")).bytes(b),
            DepthSource::Depth(b) => self.str(Some("depth")).bytes(b),
        };
        match f.camera {
            Some(c) => {
                for v in [
                    c.fx,
                    c.fy,
                    c.cx,
                    c.cy,
                    c.baseline_m,
                    c.doffs,
                    f64::from(c.width),
                    f64::from(c.height),
                ] {
                    self.num(Some(v));
                }
            }
            // the registered sensor's camera; a re-registration is not a new request
            None => {
                self.str(Some("\0sensor camera"))
                    .str(f.sensor_id.as_deref());
            }
        }
        for v in [f.window.x, f.window.y, f.window.w, f.window.h] {
            self.num(Some(f64::from(v)));
        }
        self.num(Some(f.pitch_deg)).num(Some(f.roll_deg));
        let p = &f.params;
        self.num(p.bins.map(f64::from))
            .num(p.m.map(f64::from))
            .num(p.z_th)
            .num(p.patch.map(f64::from))
            .str(p.statistic.as_deref());
        // Later fields count only when given, so earlier requests keep their prints.
        let later = [
            ("axis_camera", p.axis_camera.map(|a| a.to_vec())),
            ("recipe", None),
            ("depth_range_m", p.depth_range_m.map(|r| r.to_vec())),
            ("camera_height_m", p.camera_height_m.map(|h| vec![h])),
        ];
        for (name, values) in later {
            if let Some(values) = values {
                self.str(Some(name));
                for v in values {
                    self.num(Some(v));
                }
            }
        }
        if let Some(recipe) = &p.recipe {
            self.str(Some("recipe")).str(Some(recipe));
        }
        self
    }

    pub(super) fn finish(&mut self) -> Vec<u8> {
        std::mem::take(&mut self.0).finalize().to_vec()
    }
}
