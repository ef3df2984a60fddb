//! Curation, for admins: delete one aspect, move one to another entry or a new
//! one, merge two entries. Each rebuilds every entry it touches from its aspects
//! ([`rebuild_all`](super::fusion::rebuild_all), in the order they came), writes
//! everything in one transaction with its feed events, and answers a retry of
//! a change already made with the state it left (idempotent):
//! - a deleted aspect leaves a tombstone naming its landmark;
//! - a moved aspect is found where it went;
//! - a merged landmark's id is an alias of the entry it went into.

use crate::domain::{self, EventKind, YawSource};
use crate::store::{AspectMeta, AspectRow, Changes, LandmarkRow, NewEvent};

use super::error::{RegistryError, Result};
use super::index::Compiled;
use super::ingest::new_id;
use super::types::*;
use super::validate::{validate_id, validate_label};
use super::{meta_of, Registry};

/// What a curation left: the entries it touched as they are now, the landmarks
/// it removed, and the yaw it gave (a moved aspect's in its new entry, a merged
/// entry's frame in the one it joined) with the estimate's confidence.
#[derive(Debug, Clone, PartialEq)]
pub struct Curated {
    pub landmarks: Vec<LandmarkDetail>,
    pub deleted_landmark_ids: Vec<String>,
    pub yaw_deg: Option<f64>,
    pub yaw_confidence: Option<f64>,
}

/// An entry rebuilt for a curation, ready to commit; its index form apart, as
/// the index takes it when the change commits.
struct Rebuilt {
    landmark: LandmarkRow,
    previous_version: Option<i64>,
    rows: Vec<AspectRow>,
}

impl Curated {
    fn new(landmarks: Vec<LandmarkDetail>, deleted_landmark_ids: Vec<String>) -> Self {
        Self {
            landmarks,
            deleted_landmark_ids,
            yaw_deg: None,
            yaw_confidence: None,
        }
    }
}

impl Registry {
    /// Remove one aspect from its landmark and rebuild the entry; the last aspect
    /// takes its landmark with it.
    pub async fn delete_aspect(&self, landmark_id: &str, aspect_id: &str) -> Result<Curated> {
        validate_id("landmark_id", landmark_id)?;
        validate_id("aspect_id", aspect_id)?;
        let lock = self.landmark_lock(landmark_id);
        let _guard = lock.lock().await;
        let Some(current) = self.store.landmark(landmark_id).await? else {
            return match self.store.aspect_tombstone(aspect_id).await? {
                // a retry after the landmark's last aspect went
                Some(home) if home == landmark_id => Ok(Curated::new(vec![], vec![home])),
                _ => Err(not_found("landmark", landmark_id)),
            };
        };
        let mut rows = self.store.aspects_of(landmark_id).await?;
        let Some(at) = rows.iter().position(|r| r.info.id == aspect_id) else {
            return match self.store.aspect_tombstone(aspect_id).await? {
                Some(home) if home == landmark_id => {
                    let detail = self.detail(current).await?;
                    Ok(Curated::new(vec![detail], vec![]))
                }
                _ => Err(not_found("aspect", aspect_id)),
            };
        };
        rows.remove(at);
        // the last aspect takes its landmark with it
        let (rebuilt, compiled) = match rows.is_empty() {
            true => (None, None),
            false => {
                let (r, c) = self.rebuild_rows(&current, rows).await?;
                (Some(r), Some(c))
            }
        };
        let (kind, version) = match &rebuilt {
            Some(r) => (EventKind::Rebuilt, r.landmark.version),
            None => (EventKind::Deleted, current.version + 1),
        };
        let changes = Changes {
            updated: rebuilt
                .iter()
                .map(|r| (&r.landmark, current.version))
                .collect(),
            placed: rebuilt
                .iter()
                .flat_map(|r| r.rows.iter().map(|a| &a.info))
                .collect(),
            deleted_aspects: vec![(aspect_id, landmark_id)],
            deleted: match rebuilt {
                Some(_) => vec![],
                None => vec![(landmark_id, current.version)],
            },
            events: vec![NewEvent {
                kind,
                landmark_id,
                aspect_id: Some(aspect_id),
                version,
                at_ms: domain::now_ms(),
            }],
            ..Changes::default()
        };
        let touched = rebuilt.iter().zip(compiled).collect();
        let removed: &[&str] = match rebuilt {
            Some(_) => &[],
            None => &[landmark_id],
        };
        self.commit(&changes, touched, removed).await?;
        Ok(match rebuilt {
            Some(r) => {
                let detail = self.detail(r.landmark).await?;
                Curated::new(vec![detail], vec![])
            }
            None => Curated::new(vec![], vec![landmark_id.to_string()]),
        })
    }

    /// Move one aspect of `landmark_id` into `to` (another landmark), or into a
    /// new landmark labelled `label` (default: the one it leaves). Its yaw in
    /// the new entry is estimated against it, as a fusion would (kept when both
    /// entries follow the map's axes and the yaw came from the robot's pose).
    pub async fn move_aspect(
        &self,
        landmark_id: &str,
        aspect_id: &str,
        to: Option<&str>,
        label: Option<&str>,
    ) -> Result<Curated> {
        validate_id("landmark_id", landmark_id)?;
        validate_id("aspect_id", aspect_id)?;
        if let Some(to) = to {
            validate_id("to_landmark_id", to)?;
            if to == landmark_id {
                return Err(RegistryError::invalid(
                    "to_landmark_id",
                    "is the landmark the aspect is in",
                ));
            }
        }
        if let Some(label) = label {
            validate_label(label)?;
        }
        // both landmarks' locks, in id order so two moves cannot wait on each other
        let target_id = to.map(str::to_string).unwrap_or_else(new_id);
        let mut ids = [landmark_id, target_id.as_str()];
        ids.sort();
        let (first, second) = (self.landmark_lock(ids[0]), self.landmark_lock(ids[1]));
        let _first = first.lock().await;
        let _second = second.lock().await;

        let home = self.store.stored_aspects(&[aspect_id]).await?;
        match home.first().map(|(_, l)| l.as_str()) {
            Some(l) if l == landmark_id => {}
            // a retry: the aspect is where this move put it
            Some(l) if to.is_none_or(|t| t == l) => {
                let row = self.stored_landmark("to_landmark_id", l).await?;
                let detail = self.detail(row).await?;
                return Ok(Curated::new(vec![detail], vec![]));
            }
            Some(l) => {
                return Err(RegistryError::Conflict {
                    field: "aspect_id".into(),
                    message: format!(
                        "aspect {aspect_id:?} is in landmark {l:?}, not {landmark_id:?}"
                    ),
                })
            }
            None => return Err(not_found("aspect", aspect_id)),
        }
        let source = self.stored_landmark("landmark_id", landmark_id).await?;
        let target = match to {
            Some(to) => Some(self.stored_landmark("to_landmark_id", to).await?),
            None => None,
        };
        let mut source_rows = self.store.aspects_of(landmark_id).await?;
        let at = source_rows
            .iter()
            .position(|r| r.info.id == aspect_id)
            .ok_or_else(|| not_found("aspect", aspect_id))?;
        let mut moving = source_rows.remove(at);
        if let Some(target) = &target {
            target
                .descriptor
                .scheme()
                .ensure_same(moving.spatiogram.scheme())?;
        }

        // its yaw in the entry it joins
        let keeps_yaw = moving.info.yaw_source == YawSource::Pose
            && source.map_aligned
            && target.as_ref().is_some_and(|t| t.map_aligned);
        let mut confidence = None;
        moving.info.landmark_id = target_id.clone();
        moving.info.placement = domain::Placement::default();
        if target.is_none() {
            // the first view defines the new landmark's frame
            moving.info.view_yaw_deg = 0.0;
            moving.info.yaw_source = YawSource::Given;
        } else if !keeps_yaw {
            let estimate = self
                .estimate_against(&moving.spatiogram, &target_id)
                .await?
                .ok_or_else(|| not_found("landmark", &target_id))?;
            moving.info.view_yaw_deg = estimate.yaw_deg.rem_euclid(360.0);
            moving.info.yaw_source = YawSource::Estimated;
            moving.info.placement.yaw_confidence = Some(estimate.confidence);
            moving.info.placement.in_entry = estimate.confidence >= self.config.hold_yaw_below;
            confidence = Some(estimate.confidence);
        }
        let yaw = moving.info.view_yaw_deg;

        let now = domain::now_ms();
        let (source_rebuilt, source_compiled) = match source_rows.is_empty() {
            true => (None, None),
            false => {
                let (r, c) = self.rebuild_rows(&source, source_rows).await?;
                (Some(r), Some(c))
            }
        };
        let target_row = target.clone().unwrap_or_else(|| LandmarkRow {
            id: target_id.clone(),
            label: label
                .map(str::to_string)
                .unwrap_or_else(|| source.label.clone()),
            position: None,
            map_aligned: false,
            version: 0,
            aspect_count: 0,
            entry_aspects: 0,
            descriptor: moving.spatiogram.clone(),
            created_at_ms: now,
            updated_at_ms: now,
        });
        let mut target_rows = match &target {
            Some(_) => self.store.aspects_of(&target_id).await?,
            None => Vec::new(),
        };
        target_rows.push(moving);
        // a rebuild replays aspects in id order: so does this one
        target_rows.sort_by(|a, b| a.info.id.cmp(&b.info.id));
        let (mut target_rebuilt, target_compiled) =
            self.rebuild_rows(&target_row, target_rows).await?;
        if let Some(label) = label.filter(|_| target.is_some()) {
            target_rebuilt.landmark.label = label.to_string();
        }
        if target.is_none() {
            target_rebuilt.previous_version = None;
        }

        let mut events = vec![NewEvent {
            kind: match target {
                Some(_) => EventKind::Fused,
                None => EventKind::Created,
            },
            landmark_id: &target_id,
            aspect_id: Some(aspect_id),
            version: target_rebuilt.landmark.version,
            at_ms: now,
        }];
        events.push(NewEvent {
            kind: match source_rebuilt {
                Some(_) => EventKind::Rebuilt,
                None => EventKind::Deleted,
            },
            landmark_id,
            aspect_id: Some(aspect_id),
            version: source_rebuilt
                .as_ref()
                .map_or(source.version + 1, |r| r.landmark.version),
            at_ms: now,
        });
        let touched: Vec<&Rebuilt> = source_rebuilt.iter().chain([&target_rebuilt]).collect();
        let changes = Changes {
            created: target
                .is_none()
                .then_some(&target_rebuilt.landmark)
                .into_iter()
                .collect(),
            updated: touched
                .iter()
                .filter_map(|r| r.previous_version.map(|v| (&r.landmark, v)))
                .collect(),
            placed: touched
                .iter()
                .flat_map(|r| r.rows.iter().map(|a| &a.info))
                .collect(),
            deleted: source_rebuilt
                .is_none()
                .then_some((landmark_id, source.version))
                .into_iter()
                .collect(),
            events,
            ..Changes::default()
        };
        let removed: Vec<&str> = match source_rebuilt {
            Some(_) => vec![],
            None => vec![landmark_id],
        };
        let index_updates = source_rebuilt
            .iter()
            .zip(source_compiled)
            .chain([(&target_rebuilt, target_compiled)])
            .collect();
        self.commit(&changes, index_updates, &removed).await?;
        let mut landmarks = vec![self.detail(target_rebuilt.landmark).await?];
        if let Some(r) = source_rebuilt {
            landmarks.push(self.detail(r.landmark).await?);
        }
        let removed = removed.iter().map(|s| s.to_string()).collect();
        Ok(Curated {
            yaw_deg: Some(yaw),
            yaw_confidence: confidence,
            ..Curated::new(landmarks, removed)
        })
    }

    /// Merge `from_id` into `into_id`: its aspects join the entry with their
    /// yaws turned by the estimated yaw of its entry in the other's frame (none
    /// when both follow the map's axes); `from_id` is then an alias of `into_id`.
    pub async fn merge_landmarks(&self, into_id: &str, from_id: &str) -> Result<Curated> {
        validate_id("landmark_id", into_id)?;
        validate_id("from_landmark_id", from_id)?;
        if into_id == from_id {
            return Err(RegistryError::invalid(
                "from_landmark_id",
                "is the landmark it would merge into",
            ));
        }
        let mut ids = [into_id, from_id];
        ids.sort();
        let (first, second) = (self.landmark_lock(ids[0]), self.landmark_lock(ids[1]));
        let _first = first.lock().await;
        let _second = second.lock().await;
        let into = self.stored_landmark("landmark_id", into_id).await?;
        let Some(from) = self.store.landmark(from_id).await? else {
            return match self.store.alias(from_id).await? {
                // a retry: it was merged here already
                Some(target) if target == into_id => {
                    let detail = self.detail(into).await?;
                    Ok(Curated::new(vec![detail], vec![from_id.to_string()]))
                }
                _ => Err(not_found("landmark", from_id)),
            };
        };
        into.descriptor
            .scheme()
            .ensure_same(from.descriptor.scheme())?;
        let (turn, confidence) = if into.map_aligned && from.map_aligned {
            (0.0, None)
        } else {
            let estimate = self
                .estimate_against(&from.descriptor, into_id)
                .await?
                .ok_or_else(|| not_found("landmark", into_id))?;
            (estimate.yaw_deg, Some(estimate.confidence))
        };
        let mut rows = self.store.aspects_of(into_id).await?;
        for mut row in self.store.aspects_of(from_id).await? {
            row.info.landmark_id = into_id.to_string();
            if confidence.is_some() {
                row.info.view_yaw_deg = (row.info.view_yaw_deg + turn).rem_euclid(360.0);
                row.info.yaw_source = YawSource::Estimated;
            }
            // its offset put it on the other entry's origin: registered again
            // when among the first, else at the entry's origin
            row.info.placement.offset_m = [0.0, 0.0];
            rows.push(row);
        }
        rows.sort_by(|a, b| a.info.id.cmp(&b.info.id));
        let (rebuilt, compiled) = self.rebuild_rows(&into, rows).await?;
        let now = domain::now_ms();
        let changes = Changes {
            updated: vec![(&rebuilt.landmark, into.version)],
            placed: rebuilt.rows.iter().map(|a| &a.info).collect(),
            deleted: vec![(from_id, from.version)],
            aliases: vec![(from_id, into_id)],
            events: vec![
                NewEvent {
                    kind: EventKind::Rebuilt,
                    landmark_id: into_id,
                    aspect_id: None,
                    version: rebuilt.landmark.version,
                    at_ms: now,
                },
                NewEvent {
                    kind: EventKind::Deleted,
                    landmark_id: from_id,
                    aspect_id: None,
                    version: from.version + 1,
                    at_ms: now,
                },
            ],
            ..Changes::default()
        };
        self.commit(&changes, vec![(&rebuilt, compiled)], &[from_id])
            .await?;
        let detail = self.detail(rebuilt.landmark).await?;
        Ok(Curated {
            yaw_deg: confidence.map(|_| turn.rem_euclid(360.0)),
            yaw_confidence: confidence,
            ..Curated::new(vec![detail], vec![from_id.to_string()])
        })
    }

    /// `landmark` with its entry rebuilt from `rows` (its aspects after the
    /// change, in the order they came), at its next version.
    async fn rebuild_rows(
        &self,
        landmark: &LandmarkRow,
        rows: Vec<AspectRow>,
    ) -> Result<(Rebuilt, Compiled)> {
        let (descriptor, compiled, rows, entry_aspects) = self.rebuilt(rows).await?;
        let rebuilt = Rebuilt {
            landmark: LandmarkRow {
                version: landmark.version + 1,
                aspect_count: rows.len() as i64,
                entry_aspects,
                descriptor,
                updated_at_ms: domain::now_ms(),
                ..landmark.clone()
            },
            previous_version: Some(landmark.version),
            rows,
        };
        Ok((rebuilt, compiled))
    }

    /// Write `changes`, then bring the index to them: `touched` entries swapped
    /// for their rebuilt forms, `removed` landmarks taken out; events published.
    async fn commit(
        &self,
        changes: &Changes<'_>,
        touched: Vec<(&Rebuilt, Compiled)>,
        removed: &[&str],
    ) -> Result<()> {
        let _write = self.write_lock.lock().await;
        let events = self.store.apply(changes).await?;
        for (r, compiled) in touched {
            let meta: Vec<AspectMeta> = r.rows.iter().map(|a| meta_of(&a.info)).collect();
            self.reindex(&r.landmark, &meta, compiled).await;
        }
        if !removed.is_empty() {
            let mut index = self.index.write().await;
            for id in removed {
                index.remove(id);
            }
        }
        for event in events {
            self.publish(event);
        }
        Ok(())
    }
}

fn not_found(what: &'static str, id: &str) -> RegistryError {
    RegistryError::NotFound {
        what,
        id: id.to_string(),
    }
}
