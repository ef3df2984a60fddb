//! Input validation shared by every operation: ids, labels, yaws, poses,
//! provenance, enumerated strings, limits. Each failure names the field.

use crate::domain::{self, Pose, Provenance};
use crate::spatiogram::Spatiogram;

use super::error::{RegistryError, Result};
use super::types::ProvenanceInput;
use super::Registry;

const ID_MAX_LEN: usize = 128;
const LABEL_MAX_LEN: usize = 256;

pub(super) fn validate_id(field: &str, value: &str) -> Result<()> {
    if value.is_empty() || value.len() > ID_MAX_LEN {
        return Err(RegistryError::invalid(
            field,
            format!("must be 1..={ID_MAX_LEN} characters"),
        ));
    }
    if !value
        .chars()
        .all(|c| c.is_ascii_alphanumeric() || "-_.:@/".contains(c))
    {
        return Err(RegistryError::invalid(
            field,
            "may contain only letters, digits and - _ . : @ /",
        ));
    }
    Ok(())
}

pub(super) fn validate_label(label: &str) -> Result<()> {
    if label.len() > LABEL_MAX_LEN || label.chars().any(char::is_control) {
        return Err(RegistryError::invalid(
            "label",
            format!("must be at most {LABEL_MAX_LEN} printable characters"),
        ));
    }
    Ok(())
}

pub(super) fn validate_yaw(field: &str, yaw: Option<f64>) -> Result<Option<f64>> {
    match yaw {
        Some(y) if !y.is_finite() => Err(RegistryError::invalid(
            field,
            "must be a finite number of degrees",
        )),
        other => Ok(other),
    }
}

pub(super) fn validate_pose(pose: &Option<Pose>) -> Result<()> {
    if let Some(p) = pose {
        let mut values = vec![p.x, p.y, p.z];
        values.extend(p.yaw_deg);
        if let Some(q) = p.quaternion {
            values.extend(q);
            let norm = q.iter().map(|v| v * v).sum::<f64>().sqrt();
            if (norm - 1.0).abs() > 1e-3 {
                return Err(RegistryError::invalid(
                    "pose.orientation",
                    "must be a unit quaternion",
                ));
            }
        }
        if !values.iter().all(|v| v.is_finite()) {
            return Err(RegistryError::invalid("pose", "must be finite numbers"));
        }
    }
    Ok(())
}

pub(super) fn validate_provenance(p: &ProvenanceInput) -> Result<Provenance> {
    if p.robot_id.is_empty() {
        // a robot key fills it in (`Principal::claim`); other callers must say
        return Err(RegistryError::invalid(
            "robot_id",
            "is required (a robot key supplies its own)",
        ));
    }
    validate_id("robot_id", &p.robot_id)?;
    validate_id("sensor_id", &p.sensor_id)?;
    validate_pose(&p.pose)?;
    let captured_at_ms = match &p.captured_at {
        None => domain::now_ms(),
        Some(s) => domain::parse_time(s).ok_or_else(|| {
            RegistryError::invalid("captured_at", format!("{s:?} is not an RFC 3339 time"))
        })?,
    };
    Ok(Provenance {
        robot_id: p.robot_id.clone(),
        sensor_id: p.sensor_id.clone(),
        pose: p.pose,
        captured_at_ms,
    })
}

/// An enumerated request field by its name; absent or empty means `default`.
pub(super) fn parse_named<T: std::str::FromStr<Err = crate::spatiogram::names::UnknownName>>(
    field: &str,
    value: Option<&str>,
    default: T,
) -> Result<T> {
    match value {
        None | Some("") => Ok(default),
        Some(s) => s
            .parse()
            .map_err(|e: crate::spatiogram::names::UnknownName| {
                RegistryError::invalid(field, e.to_string())
            }),
    }
}

impl Registry {
    pub(super) fn check_limits(&self, field: &str, s: &Spatiogram) -> Result<()> {
        let most = s.max_components_per_bin();
        if most > self.config.max_components_per_bin {
            return Err(RegistryError::TooLarge {
                field: field.to_string(),
                message: format!(
                    "a bin has {most} components; the limit is {}",
                    self.config.max_components_per_bin
                ),
            });
        }
        Ok(())
    }
}
