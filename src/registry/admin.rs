//! Administration: delete, rebuild, backup, export and import.

use std::path::Path;

use crate::domain;
use crate::domain::{AspectInfo, EventKind};
use crate::store::{AspectMeta, AspectRow, Changes, LandmarkRow, NewEvent, StoreError};
use crate::wire::json::{self, ExportDocument};

use super::error::{RegistryError, Result};
use super::export;
use super::fusion::rebuild_all;
use super::types::*;
use super::validate::{validate_id, validate_label};
use super::{blocking, meta_of, Registry};

/// Landmarks per import transaction: large enough to amortise the fsync.
const IMPORT_BATCH: usize = 256;

/// What an import did.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ImportReport {
    pub imported: Vec<String>,
    /// Ids that already exist here (import is idempotent: they are left as they are).
    pub skipped_existing: Vec<String>,
}

impl Registry {
    pub async fn delete_landmark(&self, id: &str) -> Result<()> {
        validate_id("landmark_id", id)?;
        let lock = self.landmark_lock(id);
        let _guard = lock.lock().await;
        let _write = self.write_lock.lock().await;
        let event = self
            .store
            .delete_landmark(id, domain::now_ms())
            .await?
            .ok_or_else(|| RegistryError::NotFound {
                what: "landmark",
                id: id.to_string(),
            })?;
        self.index.write().await.remove(id);
        self.publish(event);
        Ok(())
    }

    /// Recompute an entry from its stored aspects with the current fusion parameters.
    pub async fn rebuild(&self, id: &str) -> Result<LandmarkDetail> {
        validate_id("landmark_id", id)?;
        let lock = self.landmark_lock(id);
        let _guard = lock.lock().await;
        let current = self.stored_landmark("landmark_id", id).await?;
        let rows = self.store.aspects_of(id).await?;
        let (descriptor, compiled, rows, entry_aspects) = self.rebuilt(rows).await?;
        let landmark = LandmarkRow {
            version: current.version + 1,
            aspect_count: rows.len() as i64,
            entry_aspects,
            descriptor,
            updated_at_ms: domain::now_ms(),
            ..current.clone()
        };
        let placed: Vec<&AspectInfo> = rows.iter().map(|r| &r.info).collect();
        let changes = Changes {
            updated: vec![(&landmark, current.version)],
            placed,
            events: vec![NewEvent {
                kind: EventKind::Rebuilt,
                landmark_id: id,
                aspect_id: None,
                version: landmark.version,
                at_ms: landmark.updated_at_ms,
            }],
            ..Changes::default()
        };
        let _write = self.write_lock.lock().await;
        let events = self.store.apply(&changes).await?;
        let meta: Vec<AspectMeta> = rows.iter().map(|r| meta_of(&r.info)).collect();
        self.reindex(&landmark, &meta, compiled).await;
        for event in events {
            self.publish(event);
        }
        self.detail(landmark).await
    }

    /// A backup named `name` in the configured backup directory (created if needed).
    pub async fn backup_named(&self, name: &str) -> Result<std::path::PathBuf> {
        let ok = !name.is_empty()
            && name.len() <= 128
            && !name.starts_with('.')
            && name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || "._-".contains(c));
        if !ok {
            return Err(RegistryError::invalid(
                "name",
                "a file name of letters, digits and . _ - (no paths), not starting with a dot",
            ));
        }
        tokio::fs::create_dir_all(&self.config.backup_dir)
            .await
            .map_err(RegistryError::internal)?;
        let path = self.config.backup_dir.join(name);
        self.backup(&path).await?;
        Ok(path)
    }

    /// An online, consistent copy of the database at `path` (which must not exist).
    pub async fn backup(&self, path: &Path) -> Result<()> {
        if path.exists() {
            return Err(RegistryError::Conflict {
                field: "path".into(),
                message: format!("{} already exists", path.display()),
            });
        }
        Ok(self.store.backup_to(path).await?)
    }

    /// Every landmark with its aspects, in the export document format.
    pub async fn export(&self) -> Result<ExportDocument> {
        let mut landmarks = Vec::new();
        let mut after: Option<String> = None;
        loop {
            let page = self.store.list_landmarks(500, after.as_deref()).await?;
            let Some(last) = page.last() else { break };
            after = Some(last.id.clone());
            for row in &page {
                let aspects = self.store.aspects_of(&row.id).await?;
                landmarks.push(export::export_landmark(row, &aspects));
            }
        }
        Ok(ExportDocument {
            format: json::EXPORT_FORMAT.into(),
            exported_at: domain::format_time(domain::now_ms()),
            landmarks,
        })
    }

    /// Import a document: everything is validated before anything is written;
    /// entries are recomputed from the aspects with this registry's fusion.
    pub async fn import(&self, doc: ExportDocument) -> Result<ImportReport> {
        if doc.format != json::EXPORT_FORMAT {
            return Err(RegistryError::invalid(
                "format",
                format!("expected {:?}, got {:?}", json::EXPORT_FORMAT, doc.format),
            ));
        }
        let mut parsed = Vec::with_capacity(doc.landmarks.len());
        // aspect id → its field, landmark id → its index: duplicates are refused
        let mut seen = std::collections::HashMap::new();
        let mut landmark_at = std::collections::HashMap::new();
        for (i, l) in doc.landmarks.iter().enumerate() {
            let at = format!("landmarks[{i}]");
            validate_id(&format!("{at}.landmark_id"), &l.landmark_id)?;
            if let Some(first) = landmark_at.insert(l.landmark_id.clone(), i) {
                return Err(RegistryError::invalid(
                    format!("{at}.landmark_id"),
                    format!(
                        "landmark id {} appears twice in the document (also landmarks[{first}])",
                        l.landmark_id
                    ),
                ));
            }
            validate_label(&l.label).map_err(|e| e.within(&at))?;
            let imported = export::import_landmark(&at, l)?;
            for (k, a) in imported.aspects.iter().enumerate() {
                let here = format!("{at}.aspects[{k}]");
                validate_id(&format!("{here}.aspect_id"), &a.info.id)?;
                if seen.insert(a.info.id.clone(), here.clone()).is_some() {
                    return Err(RegistryError::Conflict {
                        field: format!("{here}.aspect_id"),
                        message: format!("aspect id {} appears twice in the document", a.info.id),
                    });
                }
                validate_id(&format!("{here}.robot_id"), &a.info.provenance.robot_id)?;
                validate_id(&format!("{here}.sensor_id"), &a.info.provenance.sensor_id)?;
                self.check_limits(&format!("{here}.spatiogram"), &a.spatiogram)?;
                a.spatiogram
                    .scheme()
                    .ensure_same(imported.aspects[0].spatiogram.scheme())?;
            }
            parsed.push(imported);
        }
        let mut report = ImportReport::default();
        let mut fresh = Vec::with_capacity(parsed.len());
        for l in parsed {
            if self.store.landmark(&l.id).await?.is_some() {
                report.skipped_existing.push(l.id);
            } else {
                fresh.push(l);
            }
        }
        // An aspect id already stored under another landmark (an export whose
        // landmark ids were changed) is a conflict, found before anything is written.
        let fresh_aspects: Vec<&str> = fresh
            .iter()
            .flat_map(|l| l.aspects.iter().map(|a| a.info.id.as_str()))
            .collect();
        if let Some((aspect, owner)) = self
            .store
            .stored_aspects(&fresh_aspects)
            .await?
            .into_iter()
            .next()
        {
            return Err(aspect_conflict(&seen, &aspect, &owner));
        }
        let fusion = self.config.fusion;
        let built: Vec<(LandmarkRow, Vec<AspectRow>)> = blocking(move || {
            use rayon::prelude::*;
            fresh
                .into_par_iter()
                .map(|mut l| {
                    l.aspects.sort_by(|a, b| a.info.id.cmp(&b.info.id));
                    let (descriptor, entry_aspects) = rebuild_all(&mut l.aspects, &fusion)?;
                    let landmark = LandmarkRow {
                        id: l.id,
                        label: l.label,
                        position: l.position,
                        map_aligned: l.map_aligned,
                        version: 1,
                        aspect_count: l.aspects.len() as i64,
                        entry_aspects,
                        descriptor,
                        created_at_ms: l.created_at_ms,
                        updated_at_ms: domain::now_ms(),
                    };
                    Ok((landmark, l.aspects))
                })
                .collect()
        })
        .await?;
        for batch in built.chunks(IMPORT_BATCH) {
            let _write = self.write_lock.lock().await;
            let events = match self.store.insert_imported(batch).await {
                Ok(events) => events,
                // a concurrent import got there first: fall back to one at a time
                Err(StoreError::DuplicateLandmark(_)) => {
                    let mut events = Vec::new();
                    for one in batch {
                        match self.store.insert_imported(std::slice::from_ref(one)).await {
                            Ok(mut e) => events.append(&mut e),
                            Err(StoreError::DuplicateLandmark(id)) => {
                                report.skipped_existing.push(id)
                            }
                            Err(StoreError::DuplicateAspect(id)) => {
                                return Err(aspect_conflict(&seen, &id, "another landmark"))
                            }
                            Err(e) => return Err(e.into()),
                        }
                    }
                    events
                }
                Err(StoreError::DuplicateAspect(id)) => {
                    return Err(aspect_conflict(&seen, &id, "another landmark"))
                }
                Err(e) => return Err(e.into()),
            };
            let written: Vec<(LandmarkRow, Vec<AspectMeta>)> = batch
                .iter()
                .filter(|(l, _)| events.iter().any(|e| e.landmark_id == l.id))
                .map(|(l, rows)| (l.clone(), rows.iter().map(|r| meta_of(&r.info)).collect()))
                .collect();
            let mut index = self.index.clone().write_owned().await;
            let (ids, records) = blocking(move || {
                let records = index.insert_all(&written);
                Ok((
                    written.into_iter().map(|(l, _)| l.id).collect::<Vec<_>>(),
                    records,
                ))
            })
            .await?;
            self.store_records(&records).await;
            report.imported.extend(ids);
            for e in events {
                self.publish(e);
            }
        }
        Ok(report)
    }
}

/// The 409 for an imported aspect whose id is already stored (`owner`: where).
fn aspect_conflict(
    fields: &std::collections::HashMap<String, String>,
    aspect: &str,
    owner: &str,
) -> RegistryError {
    RegistryError::Conflict {
        field: fields
            .get(aspect)
            .map(|f| format!("{f}.aspect_id"))
            .unwrap_or_else(|| "landmarks".into()),
        message: format!(
            "aspect id {aspect} is already stored, under landmark {owner}: import the \
             document with its original landmark ids, or give the aspects new ids"
        ),
    }
}
