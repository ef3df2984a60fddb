//! The `landmarks` table: each entry's label, map position, version and fused
//! descriptor; reads, and the transactions that create, refuse, replace and
//! delete an entry (each with its aspects, observation and event).

use sqlx::any::AnyRow;

use super::aspects::{insert_aspect, AspectRow};
use super::columns::{in_list, unique_as, Columns};
use super::engine::Tx;
use super::events::insert_event;
use super::observations::{insert_observation, ObservationRow};
use super::sensors::upsert_provenance;
use super::{Result, Store, StoreError};
use crate::domain::{EventKind, LandmarkEvent};
use crate::spatiogram::Spatiogram;
use crate::wire::{decode_spatiogram_blob, encode_spatiogram_blob};

/// A landmark entry as stored.
#[derive(Debug, Clone, PartialEq)]
pub struct LandmarkRow {
    pub id: String,
    pub label: String,
    pub position: Option<[f64; 3]>,
    pub map_aligned: bool,
    pub version: i64,
    pub aspect_count: i64,
    /// Aspects in the fused mixture (the rest are held out).
    pub entry_aspects: i64,
    pub descriptor: Spatiogram,
    pub created_at_ms: i64,
    pub updated_at_ms: i64,
}

impl Store {
    fn landmark_from_row(row: &AnyRow) -> Result<LandmarkRow> {
        let c = Columns::new(row, "landmarks", "id")?;
        let blob: Vec<u8> = c.get("descriptor")?;
        let descriptor = decode_spatiogram_blob(&blob).map_err(|e| c.corrupt(e.to_string()))?;
        let position = c.map_position()?;
        Ok(LandmarkRow {
            label: c.get("label")?,
            position,
            map_aligned: c.get::<i64>("map_aligned")? != 0,
            version: c.get("version")?,
            aspect_count: c.get("aspect_count")?,
            entry_aspects: c.get("entry_aspects")?,
            descriptor,
            created_at_ms: c.get("created_at")?,
            updated_at_ms: c.get("updated_at")?,
            id: c.id,
        })
    }

    pub async fn landmark(&self, id: &str) -> Result<Option<LandmarkRow>> {
        let row = sqlx::query("SELECT * FROM landmarks WHERE id = $1")
            .bind(id)
            .fetch_optional(&self.pool)
            .await?;
        row.as_ref().map(Self::landmark_from_row).transpose()
    }

    /// Whether a landmark's frame follows the map's axes, and its map position
    /// (`None`: no such landmark); without decoding its descriptor.
    pub async fn map_frame(&self, id: &str) -> Result<Option<(bool, Option<[f64; 3]>)>> {
        let row =
            sqlx::query("SELECT id, map_aligned, map_x, map_y, map_z FROM landmarks WHERE id = $1")
                .bind(id)
                .fetch_optional(&self.pool)
                .await?;
        row.map(|r| {
            let c = Columns::new(&r, "landmarks", "id")?;
            Ok((c.get::<i64>("map_aligned")? != 0, c.map_position()?))
        })
        .transpose()
    }

    /// The current descriptors of `ids` with their versions (those still stored),
    /// for the index's on-demand loading of full descriptors.
    pub async fn descriptors(&self, ids: &[&str]) -> Result<Vec<(String, i64, Spatiogram)>> {
        if ids.is_empty() {
            return Ok(Vec::new());
        }
        let rows = in_list(
            "SELECT id, version, descriptor FROM landmarks WHERE id IN (",
            ids,
        )
        .fetch_all(&self.pool)
        .await?;
        // Decoding validates every component: in parallel, since a query waits
        // on it (BENCHMARKS.md, "Fleet scale").
        use rayon::prelude::*;
        rows.par_iter()
            .map(|row| {
                let c = Columns::new(row, "landmarks", "id")?;
                let blob: Vec<u8> = c.get("descriptor")?;
                let descriptor =
                    decode_spatiogram_blob(&blob).map_err(|e| c.corrupt(e.to_string()))?;
                Ok((c.id.clone(), c.get("version")?, descriptor))
            })
            .collect()
    }

    /// A page of landmarks in id order (ids are time-ordered UUIDv7s).
    pub async fn list_landmarks(
        &self,
        limit: u32,
        after: Option<&str>,
    ) -> Result<Vec<LandmarkRow>> {
        let rows = sqlx::query("SELECT * FROM landmarks WHERE id > $1 ORDER BY id LIMIT $2")
            .bind(after.unwrap_or(""))
            .bind(i64::from(limit))
            .fetch_all(&self.pool)
            .await?;
        rows.iter().map(Self::landmark_from_row).collect()
    }

    /// The stored versions of those of `ids` still stored.
    pub async fn versions(&self, ids: &[&str]) -> Result<Vec<(String, i64)>> {
        if ids.is_empty() {
            return Ok(Vec::new());
        }
        let rows = in_list("SELECT id, version FROM landmarks WHERE id IN (", ids)
            .fetch_all(&self.pool)
            .await?;
        rows.iter()
            .map(|row| {
                let c = Columns::new(row, "landmarks", "id")?;
                Ok((c.id.clone(), c.get("version")?))
            })
            .collect()
    }
}

impl Store {
    // ---- writes (each one transaction; the caller serialises writers) ----

    /// A new landmark with its first aspect (and idempotency record).
    pub async fn insert_landmark(
        &self,
        landmark: &LandmarkRow,
        aspect: &AspectRow,
        observation: Option<&ObservationRow>,
    ) -> Result<LandmarkEvent> {
        let mut tx = self.pool.begin().await?;
        if let Some(obs) = observation {
            insert_observation(&mut tx, obs).await?;
        }
        upsert_provenance(&mut tx, &aspect.info.provenance, aspect.info.created_at_ms).await?;
        insert_landmark_row(&mut tx, landmark).await?;
        insert_aspect(&mut tx, aspect).await?;
        let event = insert_event(
            &mut tx,
            EventKind::Created,
            &landmark.id,
            Some(&aspect.info.id),
            landmark.version,
            landmark.updated_at_ms,
        )
        .await?;
        tx.commit().await?;
        Ok(event)
    }

    /// Landmarks with all their aspects, in one transaction (import, bulk load).
    /// All or nothing: a duplicate id fails the whole batch.
    pub async fn insert_imported(
        &self,
        batch: &[(LandmarkRow, Vec<AspectRow>)],
    ) -> Result<Vec<LandmarkEvent>> {
        let mut tx = self.pool.begin().await?;
        let mut events = Vec::with_capacity(batch.len());
        for (landmark, aspects) in batch {
            for a in aspects {
                upsert_provenance(&mut tx, &a.info.provenance, a.info.created_at_ms).await?;
            }
            insert_landmark_row(&mut tx, landmark).await?;
            for a in aspects {
                insert_aspect(&mut tx, a).await?;
            }
            events.push(
                insert_event(
                    &mut tx,
                    EventKind::Created,
                    &landmark.id,
                    None,
                    landmark.version,
                    landmark.updated_at_ms,
                )
                .await?,
            );
        }
        tx.commit().await?;
        Ok(events)
    }

    /// Delete a landmark and its aspects; `None` if it does not exist.
    pub async fn delete_landmark(&self, id: &str, at_ms: i64) -> Result<Option<LandmarkEvent>> {
        let mut tx = self.pool.begin().await?;
        let version: Option<i64> =
            sqlx::query_scalar("SELECT version FROM landmarks WHERE id = $1")
                .bind(id)
                .fetch_optional(&mut *tx)
                .await?;
        let Some(version) = version else {
            return Ok(None);
        };
        sqlx::query("DELETE FROM landmarks WHERE id = $1")
            .bind(id)
            .execute(&mut *tx)
            .await?;
        let event = insert_event(&mut tx, EventKind::Deleted, id, None, version + 1, at_ms).await?;
        tx.commit().await?;
        Ok(Some(event))
    }
}

pub(super) async fn insert_landmark_row(tx: &mut Tx<'_>, landmark: &LandmarkRow) -> Result<()> {
    sqlx::query(
        "INSERT INTO landmarks (id, label, map_x, map_y, map_z, map_aligned, version, aspect_count, scheme, \
         descriptor, created_at, updated_at, entry_aspects) \
         VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10, $11, $12, $13)",
    )
    .bind(&landmark.id)
    .bind(&landmark.label)
    .bind(landmark.position.map(|p| p[0]))
    .bind(landmark.position.map(|p| p[1]))
    .bind(landmark.position.map(|p| p[2]))
    .bind(i64::from(landmark.map_aligned))
    .bind(landmark.version)
    .bind(landmark.aspect_count)
    .bind(landmark.descriptor.scheme().name())
    .bind(encode_spatiogram_blob(&landmark.descriptor))
    .bind(landmark.created_at_ms)
    .bind(landmark.updated_at_ms)
    .bind(landmark.entry_aspects)
    .execute(&mut **tx)
    .await
    .map_err(unique_as(|| StoreError::DuplicateLandmark(landmark.id.clone())))?;
    Ok(())
}

pub(super) async fn update_landmark(
    tx: &mut Tx<'_>,
    landmark: &LandmarkRow,
    expected_version: i64,
) -> Result<()> {
    let done = sqlx::query(
        "UPDATE landmarks SET label = $1, map_x = $2, map_y = $3, map_z = $4, map_aligned = $5, version = $6, \
         aspect_count = $7, scheme = $8, descriptor = $9, updated_at = $10, entry_aspects = $11 \
         WHERE id = $12 AND version = $13",
    )
    .bind(&landmark.label)
    .bind(landmark.position.map(|p| p[0]))
    .bind(landmark.position.map(|p| p[1]))
    .bind(landmark.position.map(|p| p[2]))
    .bind(i64::from(landmark.map_aligned))
    .bind(landmark.version)
    .bind(landmark.aspect_count)
    .bind(landmark.descriptor.scheme().name())
    .bind(encode_spatiogram_blob(&landmark.descriptor))
    .bind(landmark.updated_at_ms)
    .bind(landmark.entry_aspects)
    .bind(&landmark.id)
    .bind(expected_version)
    .execute(&mut **tx)
    .await?;
    if done.rows_affected() == 1 {
        Ok(())
    } else {
        Err(StoreError::VersionConflict(landmark.id.clone()))
    }
}
