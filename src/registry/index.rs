//! The in-memory index a query runs on: per landmark its screen (in one contiguous
//! [`ScreenSet`]) and its stand-in, with the metadata filters need, all resident;
//! full prepared descriptors are loaded from the store on demand (only the few
//! candidates a query searches need them) and kept in a [`FullCache`] up to a
//! byte budget. Rebuilt from the store at start-up and updated after every commit
//! (in commit order, under the registry's write lock), replacing whole entries,
//! so a reader never sees a half-written one.

use std::collections::{BTreeMap, HashMap};
use std::sync::{Arc, Mutex};

use crate::spatiogram::{
    screened::stand_in, Prepared, Screen, ScreenParams, ScreenSet, Spatiogram,
};
use crate::store::{AspectMeta, IndexSeed, LandmarkRow};
use crate::wire::index_record::{decode_index_record, encode_index_record};

use super::error::RegistryError;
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
    /// The stored descriptor's version (what a loaded full descriptor must match).
    pub version: i64,
    /// The grid stage's stand-in (mixtures merged to 2 per bin).
    pub stand_in: Prepared,
    provenance: Vec<AspectKey>,
}

/// Full prepared descriptors by landmark, loaded on demand and kept up to a byte
/// budget, the least recently used leaving first.
#[derive(Debug)]
pub struct FullCache {
    budget: usize,
    inner: Mutex<CacheInner>,
}

#[derive(Debug, Default)]
struct CacheInner {
    map: HashMap<Arc<str>, Cached>,
    bytes: usize,
    tick: u64,
}

#[derive(Debug)]
struct Cached {
    full: Arc<Prepared>,
    version: i64,
    used: u64,
    bytes: usize,
}

impl FullCache {
    pub fn new(budget_bytes: usize) -> Self {
        Self {
            budget: budget_bytes,
            inner: Mutex::default(),
        }
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, CacheInner> {
        self.inner.lock().unwrap_or_else(|p| p.into_inner())
    }

    fn get(&self, id: &str, version: i64) -> Option<Arc<Prepared>> {
        let mut inner = self.lock();
        inner.tick += 1;
        let tick = inner.tick;
        let cached = inner.map.get_mut(id).filter(|c| c.version == version)?;
        cached.used = tick;
        Some(Arc::clone(&cached.full))
    }

    fn put(&self, id: Arc<str>, version: i64, full: Arc<Prepared>) {
        let bytes = full.heap_bytes() + std::mem::size_of::<Prepared>();
        if bytes > self.budget {
            return;
        }
        let mut inner = self.lock();
        inner.tick += 1;
        let used = inner.tick;
        if let Some(old) = inner.map.insert(
            id,
            Cached {
                full,
                version,
                used,
                bytes,
            },
        ) {
            inner.bytes -= old.bytes;
        }
        inner.bytes += bytes;
        if inner.bytes > self.budget {
            // Down to 90 % at once, so a full cache does not sort on every insert.
            let mut by_age: Vec<(u64, Arc<str>)> = inner
                .map
                .iter()
                .map(|(k, c)| (c.used, Arc::clone(k)))
                .collect();
            by_age.sort_unstable();
            for (_, key) in by_age {
                if inner.bytes <= self.budget / 10 * 9 {
                    break;
                }
                if let Some(c) = inner.map.remove(&key) {
                    inner.bytes -= c.bytes;
                }
            }
        }
    }

    fn remove(&self, id: &str) {
        let mut inner = self.lock();
        if let Some(c) = inner.map.remove(id) {
            inner.bytes -= c.bytes;
        }
    }

    pub fn bytes(&self) -> usize {
        self.lock().bytes
    }
}

/// Full descriptors of some candidates, and whether any was not the version the
/// index screened (a write committed whose index update waits on this query).
pub struct Loaded {
    pub fulls: Vec<Arc<Prepared>>,
    pub stale: bool,
}

/// What the index derives from a descriptor (pure, so it can run in parallel),
/// and its stored form.
pub struct Compiled {
    full: Prepared,
    stand_in: Prepared,
    screen: Screen,
    /// For `index_records` ([`crate::wire::index_record`]).
    pub record: Vec<u8>,
}

impl Compiled {
    /// The grid stage's stand-in and the full descriptor, for scoring against
    /// an entry before it is committed.
    pub fn parts(&self) -> (&Prepared, &Prepared) {
        (&self.stand_in, &self.full)
    }
}

pub fn compile(descriptor: &Spatiogram, params: &ScreenParams) -> Compiled {
    // the index only scores what it holds (its bounds are the screens)
    let full = Prepared::without_bounds(descriptor);
    let screen = Screen::new(descriptor, &full, params);
    let stand_in = stand_in(descriptor);
    Compiled {
        record: encode_index_record(&stand_in, &screen),
        stand_in: Prepared::without_bounds(&stand_in),
        screen,
        full,
    }
}

/// The stand-ins and screens of `seeds`' records, decoded in parallel (`None`
/// where a seed has no intact record). Needs no index: start-up runs it on one
/// chunk while the next is read.
pub fn decode_records(seeds: &[(IndexSeed, Vec<AspectMeta>)]) -> Vec<Option<(Prepared, Screen)>> {
    use rayon::prelude::*;
    seeds
        .par_iter()
        .map(|(seed, _)| seed.record.as_deref().and_then(restore))
        .collect()
}

/// An entry's parts from its stored record; `None` if the record is damaged.
fn restore(record: &[u8]) -> Option<(Prepared, Screen)> {
    let (stand_in, screen) = decode_index_record(record)?;
    Some((Prepared::without_bounds(&stand_in), screen))
}

/// What identifies an entry and what filters read, apart from its descriptor.
struct Head<'a> {
    id: &'a str,
    label: &'a str,
    position: Option<[f64; 3]>,
    version: i64,
}

impl<'a> From<&'a LandmarkRow> for Head<'a> {
    fn from(row: &'a LandmarkRow) -> Self {
        Head {
            id: &row.id,
            label: &row.label,
            position: row.position,
            version: row.version,
        }
    }
}

impl<'a> From<&'a IndexSeed> for Head<'a> {
    fn from(seed: &'a IndexSeed) -> Self {
        Head {
            id: &seed.id,
            label: &seed.label,
            position: seed.position,
            version: seed.version,
        }
    }
}

/// A stored landmark's index record, to be written.
pub type Record = (String, i64, Vec<u8>);

/// Share of holes in the screen set at which it is compacted.
const COMPACT_AT: f64 = 0.25;

#[derive(Debug)]
pub struct Index {
    entries: BTreeMap<Arc<str>, Arc<IndexEntry>>,
    names: Interner,
    screens: ScreenSet,
    fulls: FullCache,
}

/// The screen every entry and query of the index is built with.
pub fn screen_params() -> ScreenParams {
    ScreenParams::default()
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
    /// An empty index keeping up to `cache_bytes` of full descriptors.
    pub fn new(cache_bytes: usize) -> Self {
        Self {
            entries: BTreeMap::new(),
            names: Interner::default(),
            screens: ScreenSet::default(),
            fulls: FullCache::new(cache_bytes),
        }
    }

    pub fn len(&self) -> usize {
        self.entries.len()
    }

    pub fn screens(&self) -> &ScreenSet {
        &self.screens
    }

    /// Insert or replace the entry of a stored landmark, its descriptor compiled
    /// beforehand ([`compile`], outside the index's lock, so queries are not held
    /// up by it).
    pub fn upsert(&mut self, row: &LandmarkRow, provenance: &[AspectMeta], compiled: Compiled) {
        self.insert(
            row.into(),
            provenance,
            &compiled.screen,
            compiled.stand_in,
            Some(compiled.full),
        );
    }

    /// Replace the entry of a landmark that gained the aspects `added` (their
    /// provenance joins what the entry already filters on; the rest of the
    /// landmark's aspects need not be read again).
    pub fn upsert_adding(&mut self, row: &LandmarkRow, added: &[AspectMeta], compiled: Compiled) {
        let kept = self
            .entries
            .get(row.id.as_str())
            .map(|e| e.provenance.clone())
            .unwrap_or_default();
        self.insert_keys(
            row.into(),
            kept,
            added,
            &compiled.screen,
            compiled.stand_in,
            Some(compiled.full),
        );
    }

    /// Insert or replace many stored landmarks, compiling their descriptors in
    /// parallel (import); their records, to be stored.
    pub fn insert_all(&mut self, rows: &[(LandmarkRow, Vec<AspectMeta>)]) -> Vec<Record> {
        use rayon::prelude::*;
        let params = screen_params();
        let mut records = Vec::with_capacity(rows.len());
        // in chunks: every compiled entry holds its full descriptor until the
        // cache takes or drops it
        for chunk in rows.chunks(1024) {
            let compiled: Vec<Compiled> = chunk
                .par_iter()
                .map(|(row, _)| compile(&row.descriptor, &params))
                .collect();
            for ((row, meta), c) in chunk.iter().zip(compiled) {
                records.push((row.id.clone(), row.version, c.record));
                self.insert(row.into(), meta, &c.screen, c.stand_in, Some(c.full));
            }
        }
        records
    }

    /// Insert seeds whose records [`decode_records`] restored; the seeds without
    /// an intact record are returned.
    pub fn insert_restored(
        &mut self,
        seeds: Vec<(IndexSeed, Vec<AspectMeta>)>,
        restored: Vec<Option<(Prepared, Screen)>>,
    ) -> Vec<(IndexSeed, Vec<AspectMeta>)> {
        let mut missing = Vec::new();
        for ((seed, meta), parts) in seeds.into_iter().zip(restored) {
            match parts {
                Some((stand_in, screen)) => {
                    self.insert((&seed).into(), &meta, &screen, stand_in, None)
                }
                None => missing.push((seed, meta)),
            }
        }
        missing
    }

    /// Insert seeds with their descriptors compiled (in parallel); their records.
    pub fn insert_compiled_seeds(
        &mut self,
        seeds: &[(IndexSeed, Vec<AspectMeta>)],
        descriptors: &HashMap<String, Spatiogram>,
    ) -> Vec<Record> {
        use rayon::prelude::*;
        let params = screen_params();
        let compiled: Vec<Option<Compiled>> = seeds
            .par_iter()
            .map(|(seed, _)| descriptors.get(&seed.id).map(|d| compile(d, &params)))
            .collect();
        let mut records = Vec::new();
        for ((seed, meta), c) in seeds.iter().zip(compiled) {
            // a landmark deleted since its seed was read has no descriptor
            let Some(c) = c else { continue };
            records.push((seed.id.clone(), seed.version, c.record));
            self.insert(seed.into(), meta, &c.screen, c.stand_in, Some(c.full));
        }
        records
    }

    fn insert(
        &mut self,
        head: Head<'_>,
        provenance: &[AspectMeta],
        screen: &Screen,
        stand_in: Prepared,
        full: Option<Prepared>,
    ) {
        self.insert_keys(head, Vec::new(), provenance, screen, stand_in, full);
    }

    /// [`Index::insert`] with provenance keys already interned (`kept`) ahead of
    /// the new ones.
    fn insert_keys(
        &mut self,
        head: Head<'_>,
        mut kept: Vec<AspectKey>,
        provenance: &[AspectMeta],
        screen: &Screen,
        stand_in: Prepared,
        full: Option<Prepared>,
    ) {
        kept.extend(provenance.iter().map(|m| AspectKey {
            robot: self.names.intern(&m.robot_id),
            sensor: self.names.intern(&m.sensor_id),
            captured_at_ms: m.captured_at_ms,
        }));
        let provenance = kept;
        let id: Arc<str> = Arc::from(head.id);
        let slot = self.screens.push(screen);
        // the newest version is the likeliest to be asked for next
        match full {
            Some(full) => self.fulls.put(id.clone(), head.version, Arc::new(full)),
            None => self.fulls.remove(head.id),
        }
        let entry = IndexEntry {
            id: id.clone(),
            label: head.label.to_string(),
            position: head.position,
            slot,
            version: head.version,
            stand_in,
            provenance,
        };
        if let Some(old) = self.entries.insert(id, Arc::new(entry)) {
            self.release(old.slot);
        }
    }

    /// The version of a landmark's entry, if it has one.
    pub fn version_of(&self, id: &str) -> Option<i64> {
        self.entries.get(id).map(|e| e.version)
    }

    pub fn remove(&mut self, id: &str) {
        if let Some(old) = self.entries.remove(id) {
            self.release(old.slot);
        }
        self.fulls.remove(id);
    }

    /// The full descriptors of `entries`, in order: from the cache, else from
    /// `fetch` (the store: id, version, descriptor of those still stored), then
    /// cached. An entry whose stored version differs from the index's, or that is
    /// gone, is marked stale (it gets the newer descriptor, or its stand-in).
    pub fn load_fulls(
        &self,
        entries: &[&IndexEntry],
        fetch: impl FnOnce(&[&str]) -> Result<Vec<(String, i64, Spatiogram)>, RegistryError>,
    ) -> Result<Loaded, RegistryError> {
        let mut fulls: Vec<Option<Arc<Prepared>>> = entries
            .iter()
            .map(|e| self.fulls.get(&e.id, e.version))
            .collect();
        let missing: Vec<&str> = entries
            .iter()
            .zip(&fulls)
            .filter(|(_, f)| f.is_none())
            .map(|(e, _)| &*e.id)
            .collect();
        let mut stale = false;
        if !missing.is_empty() {
            use rayon::prelude::*;
            let rows = fetch(&missing)?;
            let prepared: Vec<(String, i64, Arc<Prepared>)> = rows
                .into_par_iter()
                .map(|(id, version, s)| (id, version, Arc::new(Prepared::without_bounds(&s))))
                .collect();
            let by_id: HashMap<&str, (i64, &Arc<Prepared>)> = prepared
                .iter()
                .map(|(id, v, p)| (id.as_str(), (*v, p)))
                .collect();
            for (e, slot) in entries.iter().zip(fulls.iter_mut()) {
                if slot.is_some() {
                    continue;
                }
                *slot = Some(match by_id.get(&*e.id) {
                    Some(&(version, p)) => {
                        stale |= version != e.version;
                        self.fulls.put(e.id.clone(), version, Arc::clone(p));
                        Arc::clone(p)
                    }
                    None => {
                        stale = true;
                        Arc::new(e.stand_in.clone())
                    }
                });
            }
        }
        Ok(Loaded {
            fulls: fulls.into_iter().flatten().collect(),
            stale,
        })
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
                .map(|e| e.stand_in.heap_bytes() + std::mem::size_of::<IndexEntry>())
                .sum::<usize>()
    }

    /// Heap bytes of the cached full descriptors (bounded by the budget).
    pub fn cached_bytes(&self) -> usize {
        self.fulls.bytes()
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
