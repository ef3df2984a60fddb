//! The `aspects` table: every view of a landmark with its provenance, pose,
//! view yaw and own spatiogram; reads, and appending an aspect with the
//! landmark's recomputed entry.

use std::collections::HashMap;

use sqlx::any::AnyRow;

use super::columns::{in_list, unique_as, Columns};
use super::engine::Tx;
use super::events::insert_event;
use super::landmarks::{update_landmark, LandmarkRow};
use super::observations::{insert_observation, ObservationRow};
use super::sensors::upsert_provenance;
use super::{Result, Store, StoreError};
use crate::domain::{
    AspectInfo, AspectSource, EventKind, LandmarkEvent, Pose, Provenance, YawSource,
};
use crate::spatiogram::Spatiogram;
use crate::wire::{decode_spatiogram_blob, encode_spatiogram_blob};

/// An aspect with its own spatiogram (in its view frame).
#[derive(Debug, Clone, PartialEq)]
pub struct AspectRow {
    pub info: AspectInfo,
    pub spatiogram: Spatiogram,
}

/// Provenance summary of one aspect, enough for query filters.
#[derive(Debug, Clone, PartialEq)]
pub struct AspectMeta {
    pub robot_id: String,
    pub sensor_id: String,
    pub captured_at_ms: i64,
}

impl Store {
    fn aspect_info_from_row(row: &AnyRow) -> Result<AspectInfo> {
        let c = Columns::new(row, "aspects", "id")?;
        let yaw_source = YawSource::parse(&c.get::<String>("yaw_source")?)
            .ok_or_else(|| c.corrupt("yaw_source"))?;
        let source =
            AspectSource::parse(&c.get::<String>("source")?).ok_or_else(|| c.corrupt("source"))?;
        let pose = match (
            c.get::<Option<f64>>("pose_x")?,
            c.get::<Option<f64>>("pose_y")?,
        ) {
            (Some(x), Some(y)) => {
                let q = [
                    c.get::<Option<f64>>("pose_qw")?,
                    c.get::<Option<f64>>("pose_qx")?,
                    c.get::<Option<f64>>("pose_qy")?,
                    c.get::<Option<f64>>("pose_qz")?,
                ];
                Some(Pose {
                    x,
                    y,
                    z: c.get::<Option<f64>>("pose_z")?.unwrap_or(0.0),
                    yaw_deg: c.get("pose_yaw_deg")?,
                    quaternion: match q {
                        [Some(w), Some(x), Some(y), Some(z)] => Some([w, x, y, z]),
                        _ => None,
                    },
                })
            }
            _ => None,
        };
        Ok(AspectInfo {
            landmark_id: c.get("landmark_id")?,
            provenance: Provenance {
                robot_id: c.get("robot_id")?,
                sensor_id: c.get("sensor_id")?,
                pose,
                captured_at_ms: c.get("captured_at")?,
            },
            view_yaw_deg: c.get("view_yaw_deg")?,
            yaw_source,
            source,
            points: c.get::<i64>("points")? as u64,
            observation_id: c.get("observation_id")?,
            created_at_ms: c.get("created_at")?,
            anchored: c.get::<i64>("anchored")? != 0,
            id: c.id,
        })
    }

    fn aspect_from_row(row: &AnyRow) -> Result<AspectRow> {
        let info = Self::aspect_info_from_row(row)?;
        let c = Columns::keyed(row, "aspects", info.id.clone());
        let blob: Vec<u8> = c.get("spatiogram")?;
        let spatiogram = decode_spatiogram_blob(&blob).map_err(|e| c.corrupt(e.to_string()))?;
        Ok(AspectRow { info, spatiogram })
    }

    /// Which of `aspect_ids` are stored, with the landmark each belongs to.
    pub async fn stored_aspects(&self, aspect_ids: &[&str]) -> Result<Vec<(String, String)>> {
        let mut found = Vec::new();
        // SQLite's bound-parameter limit is 32766; stay well below it
        for chunk in aspect_ids.chunks(500) {
            let q = in_list("SELECT id, landmark_id FROM aspects WHERE id IN (", chunk);
            for row in q.fetch_all(&self.pool).await? {
                let c = Columns::new(&row, "aspects", "id")?;
                found.push((c.id.clone(), c.get("landmark_id")?));
            }
        }
        Ok(found)
    }

    /// All aspects of a landmark with their spatiograms (for fusion and rebuild).
    pub async fn aspects_of(&self, landmark_id: &str) -> Result<Vec<AspectRow>> {
        let rows = sqlx::query("SELECT * FROM aspects WHERE landmark_id = $1 ORDER BY id")
            .bind(landmark_id)
            .fetch_all(&self.pool)
            .await?;
        rows.iter().map(Self::aspect_from_row).collect()
    }

    /// One aspect of a landmark with its spatiogram, if both exist.
    pub async fn aspect(&self, landmark_id: &str, aspect_id: &str) -> Result<Option<AspectRow>> {
        let row = sqlx::query("SELECT * FROM aspects WHERE landmark_id = $1 AND id = $2")
            .bind(landmark_id)
            .bind(aspect_id)
            .fetch_optional(&self.pool)
            .await?;
        row.as_ref().map(Self::aspect_from_row).transpose()
    }

    /// A page of a landmark's aspects (without their spatiograms).
    pub async fn list_aspects(
        &self,
        landmark_id: &str,
        limit: u32,
        after: Option<&str>,
    ) -> Result<Vec<AspectInfo>> {
        let rows = sqlx::query(
            "SELECT id, landmark_id, robot_id, sensor_id, pose_x, pose_y, pose_z, pose_yaw_deg, pose_qw, pose_qx, \
             pose_qy, pose_qz, view_yaw_deg, yaw_source, source, captured_at, points, observation_id, created_at, \
             anchored FROM aspects WHERE landmark_id = $1 AND id > $2 ORDER BY id LIMIT $3",
        )
        .bind(landmark_id)
        .bind(after.unwrap_or(""))
        .bind(i64::from(limit))
        .fetch_all(&self.pool)
        .await?;
        rows.iter().map(Self::aspect_info_from_row).collect()
    }

    /// The provenance of one landmark's aspects (what its index entry filters on).
    pub async fn aspect_metas_of(&self, landmark_id: &str) -> Result<Vec<AspectMeta>> {
        let rows = sqlx::query(
            "SELECT id, robot_id, sensor_id, captured_at FROM aspects WHERE landmark_id = $1 ORDER BY id",
        )
        .bind(landmark_id)
        .fetch_all(&self.pool)
        .await?;
        rows.iter()
            .map(|row| {
                let c = Columns::new(row, "aspects", "id")?;
                Ok(AspectMeta {
                    robot_id: c.get("robot_id")?,
                    sensor_id: c.get("sensor_id")?,
                    captured_at_ms: c.get("captured_at")?,
                })
            })
            .collect()
    }

    /// Every aspect's provenance by landmark.
    pub(super) async fn aspect_metas(&self) -> Result<HashMap<String, Vec<AspectMeta>>> {
        let metas = sqlx::query("SELECT landmark_id, robot_id, sensor_id, captured_at FROM aspects ORDER BY landmark_id")
            .fetch_all(&self.pool)
            .await?;
        let mut by_landmark: HashMap<String, Vec<AspectMeta>> = HashMap::new();
        for m in &metas {
            let c = Columns::new(m, "aspects", "landmark_id")?;
            let meta = AspectMeta {
                robot_id: c.get("robot_id")?,
                sensor_id: c.get("sensor_id")?,
                captured_at_ms: c.get("captured_at")?,
            };
            by_landmark.entry(c.id).or_default().push(meta);
        }
        Ok(by_landmark)
    }
}

impl Store {
    /// A new aspect and the landmark's recomputed entry, if the landmark is still at
    /// `expected_version` (optimistic check: a concurrent change is never overwritten).
    pub async fn append_aspect(
        &self,
        landmark: &LandmarkRow,
        expected_version: i64,
        aspect: &AspectRow,
        observation: Option<&ObservationRow>,
    ) -> Result<LandmarkEvent> {
        let mut tx = self.pool.begin().await?;
        if let Some(obs) = observation {
            insert_observation(&mut tx, obs).await?;
        }
        upsert_provenance(&mut tx, &aspect.info.provenance, aspect.info.created_at_ms).await?;
        update_landmark(&mut tx, landmark, expected_version).await?;
        insert_aspect(&mut tx, aspect).await?;
        let event = insert_event(
            &mut tx,
            EventKind::Fused,
            &landmark.id,
            Some(&aspect.info.id),
            landmark.version,
            landmark.updated_at_ms,
        )
        .await?;
        tx.commit().await?;
        Ok(event)
    }
}

pub(super) async fn insert_aspect(tx: &mut Tx<'_>, row: &AspectRow) -> Result<()> {
    let a = &row.info;
    let pose = a.provenance.pose;
    let q = pose.and_then(|p| p.quaternion);
    sqlx::query(
        "INSERT INTO aspects (id, landmark_id, robot_id, sensor_id, pose_x, pose_y, pose_z, pose_yaw_deg, pose_qw, \
         pose_qx, pose_qy, pose_qz, view_yaw_deg, yaw_source, source, captured_at, points, spatiogram, \
         observation_id, created_at, anchored) \
         VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10, $11, $12, $13, $14, $15, $16, $17, $18, $19, $20, $21)",
    )
    .bind(&a.id)
    .bind(&a.landmark_id)
    .bind(&a.provenance.robot_id)
    .bind(&a.provenance.sensor_id)
    .bind(pose.map(|p| p.x))
    .bind(pose.map(|p| p.y))
    .bind(pose.map(|p| p.z))
    .bind(pose.and_then(|p| p.yaw_deg))
    .bind(q.map(|q| q[0]))
    .bind(q.map(|q| q[1]))
    .bind(q.map(|q| q[2]))
    .bind(q.map(|q| q[3]))
    .bind(a.view_yaw_deg)
    .bind(a.yaw_source.as_str())
    .bind(a.source.as_str())
    .bind(a.provenance.captured_at_ms)
    .bind(a.points as i64)
    .bind(encode_spatiogram_blob(&row.spatiogram))
    .bind(&a.observation_id)
    .bind(a.created_at_ms)
    .bind(i64::from(a.anchored))
    .execute(&mut **tx)
    .await
    .map_err(unique_as(|| StoreError::DuplicateAspect(a.id.clone())))?;
    Ok(())
}
