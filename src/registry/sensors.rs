//! Sensors as first-class records: registered once (camera, mount height, depth
//! range), then named by frames that leave those out.

use crate::domain::{self, Sensor};

use super::error::{RegistryError, Result};
use super::frames::{camera_height, depth_range};
use super::read::paged;
use super::types::{Page, RegisterSensorRequest};
use super::validate::validate_id;
use super::Registry;

impl Registry {
    /// Register (or re-register: every field is replaced) a sensor.
    pub async fn register_sensor(&self, req: RegisterSensorRequest) -> Result<Sensor> {
        validate_id("sensor_id", &req.sensor_id)?;
        validate_id("robot_id", &req.robot_id)?;
        // The stored camera's field names are the request's (`camera.fx`, …).
        req.camera.validate(false)?;
        let mount_height_m = req
            .mount_height_m
            .map(|h| camera_height("mount_height_m", h))
            .transpose()?;
        let depth_range_m = req
            .depth_range_m
            .map(|r| depth_range("depth_range_m", r))
            .transpose()?;
        if let Some(existing) = self.store.sensor(&req.sensor_id).await? {
            if existing.robot_id != req.robot_id && existing.registered_at_ms.is_some() {
                return Err(RegistryError::Conflict {
                    field: "robot_id".into(),
                    message: format!(
                        "sensor {:?} is registered to robot {:?}",
                        req.sensor_id, existing.robot_id
                    ),
                });
            }
        }
        let now = domain::now_ms();
        let sensor = Sensor {
            id: req.sensor_id,
            robot_id: req.robot_id,
            camera: Some(req.camera),
            mount_height_m,
            depth_range_m,
            registered_at_ms: Some(now),
            updated_at_ms: now,
        };
        self.store.register_sensor(&sensor).await?;
        self.get_sensor(&sensor.id).await
    }

    pub async fn get_sensor(&self, id: &str) -> Result<Sensor> {
        validate_id("sensor_id", id)?;
        self.store
            .sensor(id)
            .await?
            .ok_or_else(|| RegistryError::NotFound {
                what: "sensor",
                id: id.to_string(),
            })
    }

    pub async fn list_sensors(
        &self,
        limit: Option<u32>,
        cursor: Option<String>,
    ) -> Result<Page<Sensor>> {
        let limit = self.page_limit(limit)?;
        let rows = self
            .store
            .list_sensors(limit + 1, Self::cursor(&cursor)?)
            .await?;
        Ok(paged(rows, limit, |s| s.id.clone()))
    }
}
