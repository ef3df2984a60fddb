//! The `robots` and `sensors` tables: every robot and sensor seen in provenance,
//! and each sensor's registered intrinsics, mount and depth range.

use sqlx::any::AnyRow;

use super::columns::Columns;
use super::engine::Tx;
use super::{Result, Store};
use crate::domain::{Provenance, Sensor};

impl Store {
    fn sensor_from_row(r: &AnyRow) -> Result<Sensor> {
        let c = Columns::new(r, "sensors", "id")?;
        let camera = match (c.get::<Option<f64>>("fx")?, c.get::<Option<i64>>("width")?) {
            (Some(fx), Some(width)) => Some(crate::vision::Camera {
                fx,
                fy: c.get::<Option<f64>>("fy")?.unwrap_or(fx),
                cx: c.get::<Option<f64>>("cx")?.unwrap_or(0.0),
                cy: c.get::<Option<f64>>("cy")?.unwrap_or(0.0),
                baseline_m: c.get::<Option<f64>>("baseline_m")?.unwrap_or(0.0),
                doffs: c.get::<Option<f64>>("doffs")?.unwrap_or(0.0),
                width: width as u32,
                height: c.get::<Option<i64>>("height")?.unwrap_or(0) as u32,
            }),
            _ => None,
        };
        let depth_range_m = match (
            c.get::<Option<f64>>("near_m")?,
            c.get::<Option<f64>>("far_m")?,
        ) {
            (Some(near), Some(far)) => Some([near, far]),
            _ => None,
        };
        Ok(Sensor {
            robot_id: c.get("robot_id")?,
            camera,
            mount_height_m: c.get("mount_height_m")?,
            depth_range_m,
            registered_at_ms: c.get("registered_at")?,
            updated_at_ms: c.get("updated_at")?,
            id: c.id,
        })
    }

    pub async fn sensor(&self, id: &str) -> Result<Option<Sensor>> {
        let row = sqlx::query("SELECT * FROM sensors WHERE id = $1")
            .bind(id)
            .fetch_optional(&self.pool)
            .await?;
        row.as_ref().map(Self::sensor_from_row).transpose()
    }

    /// A page of sensors in id order (registered and only-seen ones).
    pub async fn list_sensors(&self, limit: u32, after: Option<&str>) -> Result<Vec<Sensor>> {
        let rows = sqlx::query("SELECT * FROM sensors WHERE id > $1 ORDER BY id LIMIT $2")
            .bind(after.unwrap_or(""))
            .bind(i64::from(limit))
            .fetch_all(&self.pool)
            .await?;
        rows.iter().map(Self::sensor_from_row).collect()
    }

    /// Record a sensor's intrinsics and mount (from a frame or an admin call).
    /// Register (or re-register) a sensor: every field is replaced.
    pub async fn register_sensor(&self, sensor: &Sensor) -> Result<()> {
        let c = sensor.camera;
        let range = sensor.depth_range_m;
        sqlx::query(
            "INSERT INTO sensors (id, robot_id, fx, fy, cx, cy, baseline_m, doffs, width, height, \
             mount_height_m, near_m, far_m, registered_at, updated_at) \
             VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10, $11, $12, $13, $14, $15) ON CONFLICT (id) DO UPDATE SET \
             robot_id = excluded.robot_id, fx = excluded.fx, fy = excluded.fy, cx = excluded.cx, \
             cy = excluded.cy, baseline_m = excluded.baseline_m, doffs = excluded.doffs, \
             width = excluded.width, height = excluded.height, \
             mount_height_m = excluded.mount_height_m, near_m = excluded.near_m, \
             far_m = excluded.far_m, registered_at = coalesce(sensors.registered_at, excluded.registered_at), \
             updated_at = excluded.updated_at",
        )
        .bind(&sensor.id)
        .bind(&sensor.robot_id)
        .bind(c.map(|c| c.fx))
        .bind(c.map(|c| c.fy))
        .bind(c.map(|c| c.cx))
        .bind(c.map(|c| c.cy))
        .bind(c.map(|c| c.baseline_m))
        .bind(c.map(|c| c.doffs))
        .bind(c.map(|c| i64::from(c.width)))
        .bind(c.map(|c| i64::from(c.height)))
        .bind(sensor.mount_height_m)
        .bind(range.map(|r| r[0]))
        .bind(range.map(|r| r[1]))
        .bind(sensor.registered_at_ms)
        .bind(sensor.updated_at_ms)
        .execute(&self.pool)
        .await?;
        Ok(())
    }
}

pub(super) async fn upsert_provenance(tx: &mut Tx<'_>, p: &Provenance, at_ms: i64) -> Result<()> {
    sqlx::query("INSERT INTO robots (id, created_at) VALUES ($1, $2) ON CONFLICT (id) DO NOTHING")
        .bind(&p.robot_id)
        .bind(at_ms)
        .execute(&mut **tx)
        .await?;
    sqlx::query("INSERT INTO sensors (id, robot_id, updated_at) VALUES ($1, $2, $3) ON CONFLICT (id) DO NOTHING")
        .bind(&p.sensor_id)
        .bind(&p.robot_id)
        .bind(at_ms)
        .execute(&mut **tx)
        .await?;
    Ok(())
}
