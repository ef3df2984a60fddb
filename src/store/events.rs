//! The `events` log: every change numbered in commit order, what watchers and
//! the replicas' followers read after a sequence number.

use super::columns::Columns;
use super::engine::Tx;
use super::{Result, Store};
use crate::domain::{EventKind, LandmarkEvent};

impl Store {
    /// The newest event's sequence number (0 when there is none).
    pub async fn last_event_sequence(&self) -> Result<i64> {
        let row = sqlx::query("SELECT COALESCE(MAX(seq), 0) AS seq FROM events")
            .fetch_one(&self.pool)
            .await?;
        Columns::keyed(&row, "events", "*".to_string()).get("seq")
    }

    /// Events after `sequence`, oldest first (for watchers catching up).
    pub async fn events_after(&self, sequence: i64, limit: u32) -> Result<Vec<LandmarkEvent>> {
        let rows = sqlx::query("SELECT * FROM events WHERE seq > $1 ORDER BY seq LIMIT $2")
            .bind(sequence)
            .bind(i64::from(limit))
            .fetch_all(&self.pool)
            .await?;
        rows.iter()
            .map(|r| {
                let (c, seq) = Columns::numbered(r, "events", "seq")?;
                Ok(LandmarkEvent {
                    sequence: seq,
                    kind: EventKind::parse(&c.get::<String>("kind")?)
                        .ok_or_else(|| c.corrupt("kind"))?,
                    landmark_id: c.get("landmark_id")?,
                    aspect_id: c.get("aspect_id")?,
                    version: c.get("version")?,
                    at_ms: c.get("at")?,
                })
            })
            .collect()
    }
}

pub(super) async fn insert_event(
    tx: &mut Tx<'_>,
    kind: EventKind,
    landmark_id: &str,
    aspect_id: Option<&str>,
    version: i64,
    at_ms: i64,
) -> Result<LandmarkEvent> {
    let seq: i64 =
        sqlx::query_scalar("INSERT INTO events (kind, landmark_id, aspect_id, version, at) VALUES ($1, $2, $3, $4, $5) RETURNING seq")
            .bind(kind.as_str())
            .bind(landmark_id)
            .bind(aspect_id)
            .bind(version)
            .bind(at_ms)
            .fetch_one(&mut **tx)
            .await?;
    Ok(LandmarkEvent {
        sequence: seq,
        kind,
        landmark_id: landmark_id.to_string(),
        aspect_id: aspect_id.map(str::to_string),
        version,
        at_ms,
    })
}
