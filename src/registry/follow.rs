//! Following a shared database (PostgreSQL with several service processes): the
//! index and the change feed of this process take in every process's writes.
//!
//! The event log is the truth and is numbered in commit order, so reading
//! "events after the last one applied" never skips one. An event only says
//! which landmark changed: applying it compares the landmark's stored version
//! with the index's and reloads it when they differ (or drops it when it is gone),
//! so applying twice, or out of step with this process's own writes, is harmless.
//! Announcements (LISTEN/NOTIFY) and this process's own writes wake the follower
//! at once; a poll every [`FOLLOW_POLL`] covers lost announcements and a dropped
//! listening connection, which bounds how stale a replica's index can get.

use std::collections::HashMap;
use std::sync::Arc;
use std::time::Duration;

use tokio::sync::{broadcast, watch, Mutex, Notify, RwLock};

use crate::domain::LandmarkEvent;
use crate::store::{ChangeFeed, Store};

use super::index::{compile, screen_params, Index};
use super::{blocking, Result};

/// How often the follower reads the event log without being woken.
pub const FOLLOW_POLL: Duration = Duration::from_millis(500);

/// Events read per round.
const EVENTS_PER_ROUND: u32 = 256;

/// Landmarks reloaded per hold of the write lock (own writes wait meanwhile).
const RELOADS_PER_LOCK: usize = 32;

/// What following needs of the registry (shared with it).
pub(super) struct Follower {
    pub store: Store,
    pub index: Arc<RwLock<Index>>,
    pub write_lock: Arc<Mutex<()>>,
    pub events: broadcast::Sender<LandmarkEvent>,
    pub own_write: Arc<Notify>,
    pub closing: watch::Receiver<bool>,
}

/// A task aborted when its owner is dropped.
pub(super) struct TaskGuard(pub tokio::task::JoinHandle<()>);

impl Drop for TaskGuard {
    fn drop(&mut self) {
        self.0.abort();
    }
}

impl Follower {
    /// Keep the index and the change feed current with the shared database,
    /// from the event after `applied`, until shutdown begins.
    pub async fn run(mut self, mut applied: i64) {
        let mut feed: Option<ChangeFeed> = None;
        while !*self.closing.borrow() {
            if feed.is_none() {
                feed = match self.store.change_feed().await {
                    Ok(feed) => feed,
                    Err(e) => {
                        tracing::warn!(error = %e, "listening for other replicas' writes failed; polling the event log until it works");
                        None
                    }
                };
            }
            match self.catch_up(applied).await {
                Ok(last) => applied = last,
                Err(e) => {
                    tracing::warn!(error = %e, after = applied, "reading the event log failed; retrying")
                }
            }
            let feed_lost = tokio::select! {
                // closing only ever turns true (or its registry is gone)
                _ = self.closing.changed() => return,
                _ = self.own_write.notified() => false,
                lost = async {
                    match feed.as_mut() {
                        Some(f) => f.wait().await.is_err(),
                        None => std::future::pending().await,
                    }
                } => lost,
                _ = tokio::time::sleep(FOLLOW_POLL) => false,
            };
            if feed_lost {
                feed = None;
            }
        }
    }

    /// Apply every event after `after`; the last one applied.
    async fn catch_up(&self, mut after: i64) -> Result<i64> {
        loop {
            let events = self.store.events_after(after, EVENTS_PER_ROUND).await?;
            let Some(last) = events.last() else {
                return Ok(after);
            };
            let last = last.sequence;
            self.apply(&events).await?;
            for e in events {
                // No receivers is fine: nobody is watching.
                let _ = self.events.send(e);
            }
            after = last;
        }
    }

    /// Bring the index entries of the landmarks `events` name to their stored
    /// state.
    async fn apply(&self, events: &[LandmarkEvent]) -> Result<()> {
        let mut ids: Vec<&str> = events.iter().map(|e| e.landmark_id.as_str()).collect();
        ids.sort_unstable();
        ids.dedup();
        for chunk in ids.chunks(RELOADS_PER_LOCK) {
            // Own writes commit and index under this lock: holding it, the store
            // cannot move ahead of what this process indexes, nor fall behind it.
            let _write = self.write_lock.lock().await;
            let stored: HashMap<String, i64> =
                self.store.versions(chunk).await?.into_iter().collect();
            for id in chunk {
                let indexed = self.index.read().await.version_of(id);
                match (stored.get(*id), indexed) {
                    (None, None) => {}
                    (None, Some(_)) => self.index.write().await.remove(id),
                    (Some(v), Some(i)) if *v == i => {}
                    (Some(_), _) => self.reload(id).await?,
                }
            }
        }
        Ok(())
    }

    /// Index a landmark as stored now (the caller holds the write lock).
    async fn reload(&self, id: &str) -> Result<()> {
        let Some(row) = self.store.landmark(id).await? else {
            self.index.write().await.remove(id);
            return Ok(());
        };
        let meta = self.store.aspect_metas_of(id).await?;
        let params = screen_params();
        let (row, compiled) = blocking(move || {
            let compiled = compile(&row.descriptor, &params);
            Ok((row, compiled))
        })
        .await?;
        self.index.write().await.upsert(&row, &meta, compiled);
        Ok(())
    }
}
