//! The `aspects` table: every view of a landmark with its provenance, pose,
//! view yaw and own spatiogram; reads, and appending an aspect with the
//! landmark's recomputed entry.

use std::collections::HashMap;

use sqlx::any::AnyRow;

use super::columns::{in_list, unique_as, Columns};
use super::engine::Tx;
use super::events::insert_event;
use super::landmarks::{insert_landmark_row, update_landmark, LandmarkRow};
use super::observations::{insert_observation, ObservationRow};
use super::sensors::upsert_provenance;
use super::{Result, Store, StoreError};
use crate::domain::{
    AspectInfo, AspectSource, EventKind, LandmarkEvent, Placement, Pose, Provenance, YawSource,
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
            placement: Placement {
                offset_m: [c.get("offset_x")?, c.get("offset_z")?],
                in_entry: c.get::<i64>("in_entry")? != 0,
                yaw_confidence: c.get("yaw_confidence")?,
                checked_entry_aspects: c.get("checked_entry_aspects")?,
            },
            join_reason: c.get("join_reason")?,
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

    /// The first `limit` aspects in a landmark's fused mixture, in the order they
    /// came (ids are time-ordered).
    pub async fn first_in_entry(&self, landmark_id: &str, limit: u32) -> Result<Vec<AspectRow>> {
        let rows = sqlx::query(
            "SELECT * FROM aspects WHERE landmark_id = $1 AND in_entry = 1 ORDER BY id LIMIT $2",
        )
        .bind(landmark_id)
        .bind(i64::from(limit))
        .fetch_all(&self.pool)
        .await?;
        rows.iter().map(Self::aspect_from_row).collect()
    }

    /// Up to `per_side` aspects of the fused mixture on each side of `yaw_deg`
    /// (round the circle), nearest first on each side: the views a new one is
    /// registered against. Reads do not grow with the entry's history.
    pub async fn nearest_in_entry(
        &self,
        landmark_id: &str,
        yaw_deg: f64,
        per_side: u32,
    ) -> Result<Vec<AspectRow>> {
        let yaw = yaw_deg.rem_euclid(360.0);
        let side = |sql: &'static str, bound: f64| {
            sqlx::query(sql)
                .bind(landmark_id.to_string())
                .bind(bound)
                .bind(i64::from(per_side))
        };
        let mut rows = Vec::new();
        for (sql, bound) in [
            ("SELECT * FROM aspects WHERE landmark_id = $1 AND in_entry = 1 AND view_yaw_deg >= $2 ORDER BY view_yaw_deg, id LIMIT $3", yaw),
            ("SELECT * FROM aspects WHERE landmark_id = $1 AND in_entry = 1 AND view_yaw_deg < $2 ORDER BY view_yaw_deg DESC, id DESC LIMIT $3", yaw),
            // round the circle: the smallest yaws follow the largest
            ("SELECT * FROM aspects WHERE landmark_id = $1 AND in_entry = 1 AND view_yaw_deg >= $2 ORDER BY view_yaw_deg, id LIMIT $3", 0.0),
            ("SELECT * FROM aspects WHERE landmark_id = $1 AND in_entry = 1 AND view_yaw_deg < $2 ORDER BY view_yaw_deg DESC, id DESC LIMIT $3", 360.0),
        ] {
            rows.extend(side(sql, bound).fetch_all(&self.pool).await?);
        }
        let mut found: Vec<AspectRow> = rows
            .iter()
            .map(Self::aspect_from_row)
            .collect::<Result<_>>()?;
        found.sort_by(|a, b| a.info.id.cmp(&b.info.id));
        found.dedup_by(|a, b| a.info.id == b.info.id);
        let gap = |a: &AspectRow| {
            let d = (a.info.view_yaw_deg - yaw).rem_euclid(360.0);
            d.min(360.0 - d)
        };
        found.sort_by(|a, b| gap(a).total_cmp(&gap(b)).then(a.info.id.cmp(&b.info.id)));
        found.truncate(2 * per_side as usize);
        Ok(found)
    }

    /// Up to `limit` held-out aspects of a landmark due to be estimated again
    /// now that its entry holds `entry_aspects`: those last tried when it held at
    /// most four fifths as many, and at least two fewer (so each is tried a
    /// logarithmic number of times as the entry grows), longest ago first.
    pub async fn held_aspects_due(
        &self,
        landmark_id: &str,
        entry_aspects: i64,
        limit: u32,
    ) -> Result<Vec<AspectRow>> {
        // one range on the index (landmark, in_entry, checked, id): no sort
        let last_checked_at_most = (entry_aspects - 2).min(4 * entry_aspects / 5);
        let rows = sqlx::query(
            "SELECT * FROM aspects WHERE landmark_id = $1 AND in_entry = 0 \
             AND checked_entry_aspects <= $2 ORDER BY checked_entry_aspects, id LIMIT $3",
        )
        .bind(landmark_id)
        .bind(last_checked_at_most)
        .bind(i64::from(limit))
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
             anchored, offset_x, offset_z, in_entry, yaw_confidence, checked_entry_aspects, join_reason \
             FROM aspects WHERE landmark_id = $1 AND id > $2 ORDER BY id LIMIT $3",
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

/// What one write changes, committed in one transaction by [`Store::apply`]:
/// an ingest's fusion, or a curation (delete, move, merge) of several entries.
#[derive(Debug, Default)]
pub struct Changes<'a> {
    /// The idempotency record of the request (first, so a concurrent retry
    /// loses before anything else is written).
    pub observation: Option<&'a ObservationRow>,
    /// New entries (their aspects come in `new_aspects` or `placed`).
    pub created: Vec<&'a LandmarkRow>,
    /// Entries replaced if still at the version given (optimistic check).
    pub updated: Vec<(&'a LandmarkRow, i64)>,
    pub new_aspects: Vec<&'a AspectRow>,
    /// Stored aspects whose landmark, yaw or placement changes.
    pub placed: Vec<&'a AspectInfo>,
    /// (aspect id, its landmark): removed, leaving a tombstone so a retried
    /// deletion finds it was done.
    pub deleted_aspects: Vec<(&'a str, &'a str)>,
    /// Entries removed if still at the version given, with their aspects.
    pub deleted: Vec<(&'a str, i64)>,
    /// (old id, the entry it was merged into).
    pub aliases: Vec<(&'a str, &'a str)>,
    /// In this order, after everything else.
    pub events: Vec<NewEvent<'a>>,
}

/// An event a [`Changes`] records.
#[derive(Debug, Clone, Copy)]
pub struct NewEvent<'a> {
    pub kind: EventKind,
    pub landmark_id: &'a str,
    pub aspect_id: Option<&'a str>,
    pub version: i64,
    pub at_ms: i64,
}

impl Store {
    /// Commit `changes` in one transaction; the events it recorded. A version
    /// check that fails is [`StoreError::VersionConflict`] and nothing is written.
    pub async fn apply(&self, changes: &Changes<'_>) -> Result<Vec<LandmarkEvent>> {
        let mut tx = self.pool.begin().await?;
        if let Some(obs) = changes.observation {
            insert_observation(&mut tx, obs).await?;
        }
        for a in &changes.new_aspects {
            upsert_provenance(&mut tx, &a.info.provenance, a.info.created_at_ms).await?;
        }
        for landmark in &changes.created {
            insert_landmark_row(&mut tx, landmark).await?;
        }
        for (landmark, expected) in &changes.updated {
            update_landmark(&mut tx, landmark, *expected).await?;
        }
        for a in &changes.new_aspects {
            insert_aspect(&mut tx, a).await?;
        }
        for a in &changes.placed {
            place_aspect(&mut tx, a).await?;
        }
        for (id, landmark_id) in &changes.deleted_aspects {
            sqlx::query("DELETE FROM aspects WHERE id = $1")
                .bind(*id)
                .execute(&mut *tx)
                .await?;
            sqlx::query(
                "INSERT INTO aspect_tombstones (id, landmark_id, deleted_at) VALUES ($1, $2, $3) \
                 ON CONFLICT (id) DO NOTHING",
            )
            .bind(*id)
            .bind(*landmark_id)
            .bind(crate::domain::now_ms())
            .execute(&mut *tx)
            .await?;
        }
        for (id, expected) in &changes.deleted {
            let done = sqlx::query("DELETE FROM landmarks WHERE id = $1 AND version = $2")
                .bind(*id)
                .bind(*expected)
                .execute(&mut *tx)
                .await?;
            if done.rows_affected() != 1 {
                return Err(StoreError::VersionConflict((*id).to_string()));
            }
        }
        for (old, into) in &changes.aliases {
            // earlier merges into the old entry now point where it went
            sqlx::query("UPDATE landmark_aliases SET landmark_id = $1 WHERE landmark_id = $2")
                .bind(*into)
                .bind(*old)
                .execute(&mut *tx)
                .await?;
            sqlx::query(
                "INSERT INTO landmark_aliases (id, landmark_id, merged_at) VALUES ($1, $2, $3) \
                 ON CONFLICT (id) DO UPDATE SET landmark_id = excluded.landmark_id",
            )
            .bind(*old)
            .bind(*into)
            .bind(crate::domain::now_ms())
            .execute(&mut *tx)
            .await?;
        }
        let mut events = Vec::with_capacity(changes.events.len());
        for e in &changes.events {
            events.push(
                insert_event(
                    &mut tx,
                    e.kind,
                    e.landmark_id,
                    e.aspect_id,
                    e.version,
                    e.at_ms,
                )
                .await?,
            );
        }
        tx.commit().await?;
        Ok(events)
    }

    /// The landmark a deleted aspect belonged to, if it was deleted.
    pub async fn aspect_tombstone(&self, id: &str) -> Result<Option<String>> {
        let row = sqlx::query("SELECT id, landmark_id FROM aspect_tombstones WHERE id = $1")
            .bind(id)
            .fetch_optional(&self.pool)
            .await?;
        row.map(|r| Columns::new(&r, "aspect_tombstones", "id")?.get("landmark_id"))
            .transpose()
    }

    /// The entry a merged landmark's id now stands for, if it was merged.
    pub async fn alias(&self, id: &str) -> Result<Option<String>> {
        let row = sqlx::query("SELECT id, landmark_id FROM landmark_aliases WHERE id = $1")
            .bind(id)
            .fetch_optional(&self.pool)
            .await?;
        row.map(|r| Columns::new(&r, "landmark_aliases", "id")?.get("landmark_id"))
            .transpose()
    }
}

/// Write an aspect's landmark, yaw and placement.
async fn place_aspect(tx: &mut Tx<'_>, a: &AspectInfo) -> Result<()> {
    let p = &a.placement;
    sqlx::query(
        "UPDATE aspects SET landmark_id = $1, view_yaw_deg = $2, yaw_source = $3, offset_x = $4, \
         offset_z = $5, in_entry = $6, yaw_confidence = $7, checked_entry_aspects = $8 WHERE id = $9",
    )
    .bind(&a.landmark_id)
    .bind(a.view_yaw_deg)
    .bind(a.yaw_source.as_str())
    .bind(p.offset_m[0])
    .bind(p.offset_m[1])
    .bind(i64::from(p.in_entry))
    .bind(p.yaw_confidence)
    .bind(p.checked_entry_aspects)
    .bind(&a.id)
    .execute(&mut **tx)
    .await?;
    Ok(())
}

pub(super) async fn insert_aspect(tx: &mut Tx<'_>, row: &AspectRow) -> Result<()> {
    let a = &row.info;
    let pose = a.provenance.pose;
    let q = pose.and_then(|p| p.quaternion);
    sqlx::query(
        "INSERT INTO aspects (id, landmark_id, robot_id, sensor_id, pose_x, pose_y, pose_z, pose_yaw_deg, pose_qw, \
         pose_qx, pose_qy, pose_qz, view_yaw_deg, yaw_source, source, captured_at, points, spatiogram, \
         observation_id, created_at, anchored, offset_x, offset_z, in_entry, yaw_confidence, checked_entry_aspects, \
         join_reason) \
         VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10, $11, $12, $13, $14, $15, $16, $17, $18, $19, $20, $21, \
         $22, $23, $24, $25, $26, $27)",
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
    .bind(a.placement.offset_m[0])
    .bind(a.placement.offset_m[1])
    .bind(i64::from(a.placement.in_entry))
    .bind(a.placement.yaw_confidence)
    .bind(a.placement.checked_entry_aspects)
    .bind(&a.join_reason)
    .execute(&mut **tx)
    .await
    .map_err(unique_as(|| StoreError::DuplicateAspect(a.id.clone())))?;
    Ok(())
}
