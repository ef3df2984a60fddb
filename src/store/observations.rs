//! The `observations` table: the first result of each idempotent request,
//! kept after its landmark is deleted so a late retry cannot resurrect it.

use super::columns::{unique_as, Columns};
use super::engine::Tx;
use super::{Result, Store, StoreError};
use crate::domain::YawSource;

/// The first result of an idempotent request.
#[derive(Debug, Clone, PartialEq)]
pub struct ObservationRow {
    pub robot_id: String,
    pub observation_id: String,
    pub request_hash: Vec<u8>,
    pub landmark_id: String,
    pub aspect_id: String,
    pub created: bool,
    pub view_yaw_deg: f64,
    pub yaw_source: YawSource,
    pub similarity: Option<f64>,
    pub points: u64,
    pub in_entry: bool,
    pub yaw_confidence: Option<f64>,
}

impl Store {
    pub async fn observation(
        &self,
        robot_id: &str,
        observation_id: &str,
    ) -> Result<Option<ObservationRow>> {
        let row =
            sqlx::query("SELECT * FROM observations WHERE robot_id = $1 AND observation_id = $2")
                .bind(robot_id)
                .bind(observation_id)
                .fetch_optional(&self.pool)
                .await?;
        row.map(|r| {
            let c = Columns::new(&r, "observations", "observation_id")?;
            Ok(ObservationRow {
                robot_id: c.get("robot_id")?,
                request_hash: c.get("request_hash")?,
                yaw_source: YawSource::parse(&c.get::<String>("yaw_source")?)
                    .ok_or_else(|| c.corrupt("yaw_source"))?,
                landmark_id: c.get("landmark_id")?,
                aspect_id: c.get("aspect_id")?,
                created: c.get::<i64>("created")? != 0,
                view_yaw_deg: c.get("view_yaw_deg")?,
                similarity: c.get("similarity")?,
                points: c.get::<i64>("points")? as u64,
                in_entry: c.get::<i64>("in_entry")? != 0,
                yaw_confidence: c.get("yaw_confidence")?,
                observation_id: c.id,
            })
        })
        .transpose()
    }
}

pub(super) async fn insert_observation(tx: &mut Tx<'_>, obs: &ObservationRow) -> Result<()> {
    sqlx::query(
        "INSERT INTO observations (robot_id, observation_id, request_hash, landmark_id, aspect_id, created, \
         view_yaw_deg, yaw_source, similarity, points, created_at, in_entry, yaw_confidence) \
         VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10, $11, $12, $13)",
    )
    .bind(&obs.robot_id)
    .bind(&obs.observation_id)
    .bind(&obs.request_hash)
    .bind(&obs.landmark_id)
    .bind(&obs.aspect_id)
    .bind(i64::from(obs.created))
    .bind(obs.view_yaw_deg)
    .bind(obs.yaw_source.as_str())
    .bind(obs.similarity)
    .bind(obs.points as i64)
    .bind(crate::domain::now_ms())
    .bind(i64::from(obs.in_entry))
    .bind(obs.yaw_confidence)
    .execute(&mut **tx)
    .await
    .map_err(unique_as(|| StoreError::DuplicateObservation))?;
    Ok(())
}
