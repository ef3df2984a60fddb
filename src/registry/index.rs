//! The in-memory index of every landmark's descriptor, used by queries so that a
//! query never touches SQLite. Rebuilt from the store at start-up and updated after
//! every commit (in commit order, under the registry's write lock), replacing whole
//! entries, so a reader never sees a half-written one.

use std::collections::{BTreeMap, HashMap};
use std::sync::Arc;

use crate::spatiogram::Prepared;
use crate::store::{AspectMeta, LandmarkRow};

use super::types::{QueryFilter, Region};

/// Small integer ids for robot and sensor names, so per-aspect metadata is compact.
#[derive(Debug, Default)]
struct Interner {
    ids: HashMap<String, u32>,
}

impl Interner {
    fn intern(&mut self, s: &str) -> u32 {
        let next = self.ids.len() as u32;
        *self.ids.entry(s.to_string()).or_insert(next)
    }

    fn get(&self, s: &str) -> Option<u32> {
        self.ids.get(s).copied()
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct AspectKey {
    robot: u32,
    sensor: u32,
    captured_at_ms: i64,
}

/// What a query needs of one landmark.
#[derive(Debug)]
pub struct IndexEntry {
    pub id: Arc<str>,
    pub label: String,
    pub position: Option<[f64; 3]>,
    pub prepared: Prepared,
    provenance: Vec<AspectKey>,
}

#[derive(Debug, Default)]
pub struct Index {
    entries: BTreeMap<Arc<str>, Arc<IndexEntry>>,
    names: Interner,
}

/// A filter resolved against the index's interned names.
pub struct ResolvedFilter<'a> {
    robot: Option<Option<u32>>,
    sensor: Option<Option<u32>>,
    label: Option<&'a str>,
    since: i64,
    until: i64,
    region: Option<Region>,
}

impl Index {
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// Insert or replace the entry of a stored landmark.
    pub fn upsert(&mut self, row: &LandmarkRow, provenance: &[AspectMeta]) {
        self.insert(row, provenance, Prepared::new(&row.descriptor));
    }

    /// Insert or replace many stored landmarks, preparing their descriptors in
    /// parallel (start-up, import).
    pub fn insert_all(&mut self, rows: &[(LandmarkRow, Vec<AspectMeta>)]) {
        use rayon::prelude::*;
        let prepared: Vec<Prepared> = rows
            .par_iter()
            .map(|(row, _)| Prepared::new(&row.descriptor))
            .collect();
        for ((row, meta), p) in rows.iter().zip(prepared) {
            self.insert(row, meta, p);
        }
    }

    /// Insert or replace, with the descriptor already prepared.
    fn insert(&mut self, row: &LandmarkRow, provenance: &[AspectMeta], prepared: Prepared) {
        let provenance = provenance
            .iter()
            .map(|m| AspectKey {
                robot: self.names.intern(&m.robot_id),
                sensor: self.names.intern(&m.sensor_id),
                captured_at_ms: m.captured_at_ms,
            })
            .collect();
        let id: Arc<str> = Arc::from(row.id.as_str());
        let entry = IndexEntry {
            id: id.clone(),
            label: row.label.clone(),
            position: row.position,
            prepared,
            provenance,
        };
        self.entries.insert(id, Arc::new(entry));
    }

    pub fn remove(&mut self, id: &str) {
        self.entries.remove(id);
    }

    pub fn resolve<'a>(
        &self,
        filter: &'a QueryFilter,
        since: Option<i64>,
        until: Option<i64>,
    ) -> ResolvedFilter<'a> {
        ResolvedFilter {
            robot: filter.robot_id.as_deref().map(|r| self.names.get(r)),
            sensor: filter.sensor_id.as_deref().map(|s| self.names.get(s)),
            label: filter.label.as_deref(),
            since: since.unwrap_or(i64::MIN),
            until: until.unwrap_or(i64::MAX),
            region: filter.region,
        }
    }

    /// The entries passing `filter`, in id order.
    pub fn candidates<'s>(
        &'s self,
        filter: &'s ResolvedFilter<'_>,
    ) -> impl Iterator<Item = &'s Arc<IndexEntry>> + 's {
        self.entries.values().filter(move |e| filter.admits(e))
    }

    /// Approximate heap bytes of the descriptors held (for metrics).
    pub fn descriptor_bytes(&self) -> usize {
        self.entries
            .values()
            .map(|e| e.prepared.heap_bytes() + std::mem::size_of::<IndexEntry>())
            .sum()
    }
}

impl ResolvedFilter<'_> {
    fn admits(&self, e: &IndexEntry) -> bool {
        if let Some(label) = self.label {
            if e.label != label {
                return false;
            }
        }
        if let Some(r) = self.region {
            match e.position {
                Some([x, y, _]) if x >= r.min_x && x <= r.max_x && y >= r.min_y && y <= r.max_y => {
                }
                _ => return false,
            }
        }
        let wants = |want: Option<Option<u32>>, got: u32| match want {
            None => true,
            Some(Some(w)) => w == got,
            // a name never seen cannot match any aspect
            Some(None) => false,
        };
        let unconstrained = self.robot.is_none()
            && self.sensor.is_none()
            && self.since == i64::MIN
            && self.until == i64::MAX;
        unconstrained
            || e.provenance.iter().any(|k| {
                wants(self.robot, k.robot)
                    && wants(self.sensor, k.sensor)
                    && k.captured_at_ms >= self.since
                    && k.captured_at_ms <= self.until
            })
    }
}
