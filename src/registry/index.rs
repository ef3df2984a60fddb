//! The in-memory index a query runs on, so that a query never touches SQLite: per
//! landmark its screen (in one contiguous [`ScreenSet`]), its stand-in and its full
//! prepared descriptor, with the metadata filters need. Rebuilt from the store at
//! start-up and updated after every commit (in commit order, under the registry's
//! write lock), replacing whole entries, so a reader never sees a half-written one.

use std::collections::{BTreeMap, HashMap};
use std::sync::Arc;

use crate::spatiogram::{
    screened::stand_in, Prepared, Screen, ScreenParams, ScreenSet, Spatiogram,
};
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
#[derive(Debug, Clone)]
pub struct IndexEntry {
    pub id: Arc<str>,
    pub label: String,
    pub position: Option<[f64; 3]>,
    /// Where its screen sits in the index's [`ScreenSet`].
    pub slot: u32,
    /// The grid stage's stand-in (mixtures merged to 2 per bin).
    pub stand_in: Prepared,
    /// The descriptor every reported score is computed on.
    pub full: Arc<Prepared>,
    provenance: Vec<AspectKey>,
}

/// What the index derives from a descriptor (pure, so it can run in parallel).
struct Compiled {
    full: Prepared,
    stand_in: Prepared,
    screen: Screen,
}

fn compile(descriptor: &Spatiogram, params: &ScreenParams) -> Compiled {
    let full = Prepared::new(descriptor);
    Compiled {
        screen: Screen::new(descriptor, &full, params),
        stand_in: Prepared::new(&stand_in(descriptor)),
        full,
    }
}

/// Share of holes in the screen set at which it is compacted.
const COMPACT_AT: f64 = 0.25;

#[derive(Debug, Default)]
pub struct Index {
    entries: BTreeMap<Arc<str>, Arc<IndexEntry>>,
    names: Interner,
    screens: ScreenSet,
    screen_params: ScreenParams,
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

    pub fn screens(&self) -> &ScreenSet {
        &self.screens
    }

    pub fn screen_params(&self) -> &ScreenParams {
        &self.screen_params
    }

    /// Insert or replace the entry of a stored landmark.
    pub fn upsert(&mut self, row: &LandmarkRow, provenance: &[AspectMeta]) {
        let compiled = compile(&row.descriptor, &self.screen_params);
        self.insert(row, provenance, compiled);
    }

    /// Insert or replace many stored landmarks, compiling their descriptors in
    /// parallel (start-up, import).
    pub fn insert_all(&mut self, rows: &[(LandmarkRow, Vec<AspectMeta>)]) {
        use rayon::prelude::*;
        let params = self.screen_params;
        let compiled: Vec<Compiled> = rows
            .par_iter()
            .map(|(row, _)| compile(&row.descriptor, &params))
            .collect();
        for ((row, meta), c) in rows.iter().zip(compiled) {
            self.insert(row, meta, c);
        }
    }

    fn insert(&mut self, row: &LandmarkRow, provenance: &[AspectMeta], compiled: Compiled) {
        let provenance = provenance
            .iter()
            .map(|m| AspectKey {
                robot: self.names.intern(&m.robot_id),
                sensor: self.names.intern(&m.sensor_id),
                captured_at_ms: m.captured_at_ms,
            })
            .collect();
        let id: Arc<str> = Arc::from(row.id.as_str());
        let slot = self.screens.push(&compiled.screen);
        let entry = IndexEntry {
            id: id.clone(),
            label: row.label.clone(),
            position: row.position,
            slot,
            stand_in: compiled.stand_in,
            full: Arc::new(compiled.full),
            provenance,
        };
        if let Some(old) = self.entries.insert(id, Arc::new(entry)) {
            self.release(old.slot);
        }
    }

    pub fn remove(&mut self, id: &str) {
        if let Some(old) = self.entries.remove(id) {
            self.release(old.slot);
        }
    }

    /// Free a replaced or removed entry's screen; compact once holes pile up. A
    /// query holds a read lock for its whole search, so no slot moves under it.
    fn release(&mut self, slot: u32) {
        self.screens.remove(slot);
        if self.screens.garbage() < COMPACT_AT {
            return;
        }
        let moved = self.screens.compact();
        for entry in self.entries.values_mut() {
            let Some(Some(slot)) = moved.get(entry.slot as usize).copied() else {
                continue;
            };
            if slot != entry.slot {
                Arc::make_mut(entry).slot = slot;
            }
        }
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

    /// Approximate heap bytes of what the index holds (for metrics).
    pub fn descriptor_bytes(&self) -> usize {
        self.screens.heap_bytes()
            + self
                .entries
                .values()
                .map(|e| {
                    e.full.heap_bytes()
                        + e.stand_in.heap_bytes()
                        + std::mem::size_of::<IndexEntry>()
                })
                .sum::<usize>()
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
