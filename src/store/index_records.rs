//! The `index_records` table: each landmark's stand-in and screen as the index
//! last compiled them (a cache, never the truth), and the seeds start-up builds
//! the index from.

use std::collections::HashMap;

use sqlx::any::AnyRow;

use super::aspects::AspectMeta;
use super::columns::Columns;
use super::{Result, Store};

/// What building a landmark's index entry needs besides its descriptor, with its
/// stored index record when that is of `format` and of the landmark's version.
#[derive(Debug, Clone, PartialEq)]
pub struct IndexSeed {
    pub id: String,
    pub label: String,
    pub position: Option<[f64; 3]>,
    pub version: i64,
    pub record: Option<Vec<u8>>,
}

impl Store {
    /// Every landmark's index seed with its aspects' provenance, without decoding
    /// a descriptor; index records of another format or version are left out.
    /// Handed to `on_chunk` `chunk` seeds at a time as the rows arrive (one
    /// query, one snapshot), so that decoding one chunk overlaps reading the next.
    pub async fn load_index_seeds(
        &self,
        format: i64,
        chunk: usize,
        mut on_chunk: impl FnMut(Vec<(IndexSeed, Vec<AspectMeta>)>),
    ) -> Result<()> {
        use futures_util::TryStreamExt;
        let mut by_landmark = self.aspect_metas().await?;
        let mut rows = sqlx::query(
            "SELECT l.id, l.label, l.map_x, l.map_y, l.map_z, l.version, r.record \
             FROM landmarks l LEFT JOIN index_records r \
             ON r.landmark_id = l.id AND r.version = l.version AND r.format = $1 ORDER BY l.id",
        )
        .bind(format)
        .fetch(&self.pool);
        let mut seeds = Vec::with_capacity(chunk);
        while let Some(row) = rows.try_next().await? {
            seeds.push(Self::index_seed(&row, &mut by_landmark)?);
            if seeds.len() == chunk {
                on_chunk(std::mem::replace(&mut seeds, Vec::with_capacity(chunk)));
            }
        }
        if !seeds.is_empty() {
            on_chunk(seeds);
        }
        Ok(())
    }

    fn index_seed(
        row: &AnyRow,
        by_landmark: &mut HashMap<String, Vec<AspectMeta>>,
    ) -> Result<(IndexSeed, Vec<AspectMeta>)> {
        let c = Columns::new(row, "landmarks", "id")?;
        let position = c.map_position()?;
        let seed = IndexSeed {
            label: c.get("label")?,
            position,
            version: c.get("version")?,
            record: c.get("record")?,
            id: c.id.clone(),
        };
        let meta = by_landmark.remove(&seed.id).unwrap_or_default();
        Ok((seed, meta))
    }

    /// Store index records (landmark id, version, record) in one transaction,
    /// replacing older ones.
    pub async fn put_index_records(
        &self,
        records: &[(String, i64, Vec<u8>)],
        format: i64,
    ) -> Result<()> {
        let mut tx = self.pool.begin().await?;
        for (id, version, record) in records {
            sqlx::query(
                "INSERT INTO index_records (landmark_id, version, format, record) VALUES ($1, $2, $3, $4) \
                 ON CONFLICT(landmark_id) DO UPDATE SET version = excluded.version, \
                 format = excluded.format, record = excluded.record",
            )
            .bind(id)
            .bind(version)
            .bind(format)
            .bind(record)
            .execute(&mut *tx)
            .await?;
        }
        tx.commit().await?;
        Ok(())
    }

    /// Forget index records of landmarks no longer stored.
    pub async fn prune_index_records(&self) -> Result<u64> {
        Ok(sqlx::query(
            "DELETE FROM index_records WHERE landmark_id NOT IN (SELECT id FROM landmarks)",
        )
        .execute(&self.pool)
        .await?
        .rows_affected())
    }
}
