//! The application layer every transport calls: ingest, fuse, query, list, delete,
//! the change feed, rebuild and backup. Validation lives here, once. SQLite (the
//! store) is the source of truth; queries run on an in-memory index.
//!
//! Write path (per landmark): lock the landmark, read its stored aspects, fuse all
//! of them plus the new one (off the runtime), then under the single write lock
//! commit aspect + entry + event in one transaction and swap the index entry. An
//! entry is therefore always the fusion of exactly its stored aspects, whatever the
//! interleaving, and the index changes in commit order.

mod admin;
mod curation;
mod error;
mod export;
mod fingerprint;
mod follow;
mod frames;
mod fusion;
mod geometry;
mod index;
mod ingest;
mod query;
mod read;
mod sensors;
mod types;
mod validate;

use std::collections::HashMap;
use std::path::Path;
use std::sync::{Arc, Mutex as StdMutex, Weak};

use tokio::sync::{broadcast, Mutex, RwLock};

use crate::domain::LandmarkEvent;
use crate::spatiogram::{
    FusionParams, OriginSearchParams, ScreenedParams, SimilarityParams, Spatiogram, YawCue,
    YawSearchParams,
};
use crate::store::{AspectMeta, Counts, LandmarkRow, Store};
use crate::vision::{DecodeLimits, PipelineParams, RangePolicy, Recipe, SgmParams};

pub use admin::ImportReport;
pub use curation::Curated;
pub use error::{RegistryError, Result};
pub use frames::{camera_height, depth_range, frame_setup, FrameSetup};
pub use query::MAX_MATRIX_LANDMARKS;
pub use types::*;

/// Every tunable of the application layer, with the SPEC's defaults (the
/// recognising recipe; `recipe = Paper` and its pipeline restore the paper's).
#[derive(Debug, Clone, PartialEq)]
pub struct RegistryConfig {
    /// The recipe `pipeline` was built from: a frame's `params.recipe` naming
    /// another one gets that recipe's preset instead.
    pub recipe: Recipe,
    pub pipeline: PipelineParams,
    /// The ground filter's clearance, applied when a frame's camera height is
    /// known (its sensor's mount height, or `params.camera_height_m`).
    pub ground_clearance_m: Option<f64>,
    /// Stereo matching of raw pairs (penalties, checks; the range when fixed).
    pub stereo: SgmParams,
    /// How a raw pair's disparity range is chosen when neither the frame nor its
    /// sensor gives a depth range (*default*: found from the frame).
    pub stereo_range: RangePolicy,
    pub decode: DecodeLimits,
    pub fusion: FusionParams,
    /// Ranking measure (the recipe's: colour-weighted ρ̂ by default, ρ̂ in the
    /// paper's) and channel combination.
    pub similarity: SimilarityParams,
    pub yaw: YawSearchParams,
    /// The channels a match's yaw comes from (*default* chromaticity; all in the
    /// paper's recipe).
    pub yaw_cue: YawCue,
    /// A match's yaw is reported ambiguous when its confidence (how much the best
    /// peak beats the best one ≥ 30° away) is below this: two near-equal peaks.
    pub yaw_ambiguous_below: f64,
    /// The evidence `mode: auto` needs to join a view to its best match.
    pub auto_join: AutoJoin,
    /// An aspect whose estimated yaw has a confidence below this is held out of
    /// the fused mixture until the entry can tell (SPEC §7): the flip of a
    /// symmetric landmark is not written in as if it were certain.
    pub hold_yaw_below: f64,
    pub default_k: u32,
    pub max_k: u32,
    /// Incoming spatiograms may not have more components in any bin.
    pub max_components_per_bin: usize,
    pub default_page: u32,
    pub max_page: u32,
    /// Where the Backup operation writes (file names only, never paths).
    pub backup_dir: std::path::PathBuf,
    /// Capacity of the live change feed; slower watchers are told they lagged.
    pub event_buffer: usize,
    /// Bytes of full descriptors the index keeps cached for queries.
    pub descriptor_cache_bytes: usize,
    /// Memory all frames being processed at once may take (MiB, estimated at
    /// [`FRAME_BYTES_PER_PIXEL`]); a frame waits up to [`FRAME_WAIT`] for room.
    pub frame_memory_mib: u32,
    /// How long a query may wait for its turn and compute (*default* 30 s): past
    /// it the search stops at its next batch and the caller gets
    /// [`RegistryError::DeadlineExceeded`], so one expensive query (`exact` over a
    /// large registry) cannot hold the cores indefinitely.
    pub query_deadline: std::time::Duration,
    /// Queries search their origin with the yaw unless they say otherwise
    /// (*default* on, the recognising recipe; off in the paper's).
    pub query_origin_search: bool,
    pub origin_search: OriginSearchParams,
    /// How deep a default query's screened search goes (its `k`, `min_similarity`
    /// and `exact` come from each query).
    pub screened: ScreenedParams,
}

impl Default for RegistryConfig {
    fn default() -> Self {
        Self::for_recipe(Recipe::Recognition)
    }
}

impl RegistryConfig {
    /// The defaults with `recipe`'s pipeline, ground filter and query search.
    pub fn for_recipe(recipe: Recipe) -> Self {
        Self {
            recipe,
            pipeline: recipe.pipeline(),
            ground_clearance_m: recipe.ground_clearance_m(),
            stereo: SgmParams::default(),
            stereo_range: RangePolicy::Auto,
            decode: DecodeLimits::default(),
            fusion: FusionParams {
                registration: recipe.registration(),
                ..FusionParams::default()
            },
            similarity: SimilarityParams {
                measure: recipe.measure(),
                ..SimilarityParams::default()
            },
            yaw: YawSearchParams::default(),
            yaw_cue: recipe.yaw_cue(),
            yaw_ambiguous_below: 0.02,
            auto_join: AutoJoin::default(),
            hold_yaw_below: 0.06,
            default_k: 10,
            max_k: 100,
            max_components_per_bin: 64,
            default_page: 50,
            max_page: 1000,
            backup_dir: std::path::PathBuf::from("backups"),
            event_buffer: 1024,
            descriptor_cache_bytes: 256 << 20,
            frame_memory_mib: 4096,
            query_deadline: std::time::Duration::from_secs(30),
            query_origin_search: recipe.query_origin_search(),
            origin_search: OriginSearchParams::default(),
            screened: ScreenedParams::default(),
        }
    }
}

/// When `mode: auto` joins a view to its best match (SPEC §7); similarities in
/// the units of the ranking measure (the colour-weighted ρ̂ by default).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AutoJoin {
    /// The best match must reach this …
    pub threshold: f64,
    /// … or this when the frame and the landmark both have map positions,
    /// within `max_distance_m` of each other (the position is evidence too).
    pub threshold_near: f64,
    /// The best must beat the runner-up by this much.
    pub margin: f64,
    /// Landmarks farther than this from the frame's map position are not
    /// candidates, however alike they look (metres).
    pub max_distance_m: f64,
}

impl Default for AutoJoin {
    fn default() -> Self {
        Self {
            threshold: 0.75,
            threshold_near: 0.35,
            margin: 0.01,
            max_distance_m: 3.0,
        }
    }
}

pub struct Registry {
    store: Store,
    config: RegistryConfig,
    index: Arc<RwLock<Index>>,
    /// SQLite has one writer; holding this also keeps index updates in commit
    /// order (and, on a shared database, out of the follower's way).
    write_lock: Arc<Mutex<()>>,
    landmark_locks: StdMutex<HashMap<String, Weak<Mutex<()>>>>,
    events: broadcast::Sender<LandmarkEvent>,
    /// Set when shutdown begins, so long-lived feeds end and let it finish.
    closing: tokio::sync::watch::Sender<bool>,
    /// Searches computing at once (each uses every core); the queue is FIFO, so a
    /// burst from one client cannot starve another.
    query_turns: tokio::sync::Semaphore,
    /// Permits are MiB of [`RegistryConfig::frame_memory_mib`].
    frame_budget: tokio::sync::Semaphore,
    /// Index records of committed entries not yet stored (a crash loses at most
    /// a batch: those entries are compiled again at the next start).
    pending_records: StdMutex<Vec<index::Record>>,
    startup: StartupStats,
    /// On a shared database: the task applying every process's writes to the
    /// index and the change feed ([`follow`]), and its wake-up for this
    /// process's own writes.
    follower: Option<follow::TaskGuard>,
    own_write: Arc<tokio::sync::Notify>,
}

/// Index records stored per batch.
const RECORD_BATCH: usize = 256;

/// Index seeds read per chunk at start-up (each chunk decodes while the next is
/// read).
const SEED_CHUNK: usize = 4096;

/// How the index was built at start-up: entries read from their stored records,
/// and entries compiled from their descriptors (no current, intact record).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct StartupStats {
    pub from_records: usize,
    pub compiled: usize,
}

/// Peak working set of processing a frame, per pixel of its left image, besides
/// the matcher's cost volume (budgeted from the window and the disparity range,
/// `vision::matcher_volume_bound`): decoded images, grey and float planes, the
/// disparity map and the point cloud. Measured (2026-12-18, VmHWM of the server,
/// `hardening.rs::many_large_frames_at_once_stay_within_the_frame_budget`):
/// 1024 × 768 raw pairs grow the peak by ≈ 72 MiB each, 23 MiB of it the volume,
/// i.e. ≈ 65 B/px besides it; 72 leaves a margin.
pub const FRAME_BYTES_PER_PIXEL: u64 = 72;

/// How long a frame waits for room in the frame budget before a 503.
pub const FRAME_WAIT: std::time::Duration = std::time::Duration::from_secs(10);

use crate::wire::index_record::INDEX_RECORD_FORMAT;
use index::Index;

/// Concurrent searches: two, so one waiting on its blocking thread never idles
/// the cores while the other computes.
const QUERIES_AT_ONCE: usize = 2;

/// Run CPU-bound work off the async runtime.
pub(super) async fn blocking<T: Send + 'static>(
    f: impl FnOnce() -> Result<T> + Send + 'static,
) -> Result<T> {
    tokio::task::spawn_blocking(f)
        .await
        .map_err(RegistryError::internal)?
}

pub(super) fn meta_of(a: &AspectInfo) -> AspectMeta {
    AspectMeta {
        robot_id: a.provenance.robot_id.clone(),
        sensor_id: a.provenance.sensor_id.clone(),
        captured_at_ms: a.provenance.captured_at_ms,
    }
}

impl Registry {
    /// Open the registry on a store: build the index from the stored index
    /// records, compiling (and storing records for) landmarks without a current one.
    pub async fn open(store: Store, config: RegistryConfig) -> Result<Registry> {
        config.pipeline.validate()?;
        config.fusion.validate()?;
        config.yaw.validate()?;
        config
            .stereo
            .validate()
            .map_err(|e| RegistryError::invalid("stereo", e.to_string()))?;
        // Read before the index: writes of other processes while it loads are
        // applied again by the follower (applying is idempotent).
        let follow_from = match store.is_shared() {
            true => Some(store.last_event_sequence().await?),
            false => None,
        };
        let (index, startup) = Self::load_index(&store, config.descriptor_cache_bytes).await?;
        tracing::info!(
            landmarks = index.len(),
            from_records = startup.from_records,
            compiled = startup.compiled,
            "index loaded"
        );
        let (events, _) = broadcast::channel(config.event_buffer.max(1));
        let frame_budget = tokio::sync::Semaphore::new(config.frame_memory_mib.max(1) as usize);
        let index = Arc::new(RwLock::new(index));
        let write_lock = Arc::new(Mutex::new(()));
        let own_write = Arc::new(tokio::sync::Notify::new());
        let closing = tokio::sync::watch::channel(false).0;
        let follower = follow_from.map(|applied| {
            let follower = follow::Follower {
                store: store.clone(),
                index: index.clone(),
                write_lock: write_lock.clone(),
                events: events.clone(),
                own_write: own_write.clone(),
                closing: closing.subscribe(),
            };
            follow::TaskGuard(tokio::spawn(follower.run(applied)))
        });
        Ok(Registry {
            store,
            config,
            index,
            write_lock,
            landmark_locks: StdMutex::new(HashMap::new()),
            events,
            closing,
            query_turns: tokio::sync::Semaphore::new(QUERIES_AT_ONCE),
            frame_budget,
            pending_records: StdMutex::new(Vec::new()),
            startup,
            follower,
            own_write,
        })
    }

    /// The index from the stored records; landmarks without a current, intact
    /// record are compiled from their descriptors, in chunks, and their records
    /// stored.
    async fn load_index(store: &Store, cache_bytes: usize) -> Result<(Index, StartupStats)> {
        // Each chunk decodes on the blocking pool while the next is read.
        let mut decoding = Vec::new();
        store
            .load_index_seeds(INDEX_RECORD_FORMAT, SEED_CHUNK, |seeds| {
                decoding.push(tokio::task::spawn_blocking(move || {
                    let restored = index::decode_records(&seeds);
                    (seeds, restored)
                }))
            })
            .await?;
        store.prune_index_records().await?;
        let mut index = Index::new(cache_bytes);
        let (mut total, mut missing) = (0, Vec::new());
        for chunk in decoding {
            // Inserting (about 5 µs an entry) runs here, on the runtime: nothing
            // is served before start-up ends, and it overlaps the later chunks'
            // decoding.
            let (seeds, restored) = chunk.await.map_err(RegistryError::internal)?;
            total += seeds.len();
            missing.extend(index.insert_restored(seeds, restored));
        }
        let stats = StartupStats {
            from_records: total - missing.len(),
            compiled: missing.len(),
        };
        for chunk in missing.chunks(1024) {
            let ids: Vec<&str> = chunk.iter().map(|(s, _)| s.id.as_str()).collect();
            let descriptors: HashMap<String, Spatiogram> = store
                .descriptors(&ids)
                .await?
                .into_iter()
                .map(|(id, _, d)| (id, d))
                .collect();
            let chunk = chunk.to_vec();
            let (back, records) = blocking(move || {
                let records = index.insert_compiled_seeds(&chunk, &descriptors);
                Ok((index, records))
            })
            .await?;
            index = back;
            store
                .put_index_records(&records, INDEX_RECORD_FORMAT)
                .await?;
        }
        Ok((index, stats))
    }

    /// How the index was built at start-up.
    pub fn startup_stats(&self) -> StartupStats {
        self.startup
    }

    /// Queue a committed entry's index record; stored with the next batch (the
    /// caller holds the write lock, so the batch's write does not race a commit).
    /// Records are a cache: a failure to store them is logged, the write stands.
    async fn queue_record(&self, record: index::Record) {
        let batch = {
            let mut pending = self
                .pending_records
                .lock()
                .unwrap_or_else(|p| p.into_inner());
            pending.push(record);
            if pending.len() < RECORD_BATCH {
                return;
            }
            std::mem::take(&mut *pending)
        };
        self.store_records(&batch).await;
    }

    pub(super) async fn store_records(&self, batch: &[index::Record]) {
        if let Err(e) = self
            .store
            .put_index_records(batch, INDEX_RECORD_FORMAT)
            .await
        {
            tracing::warn!(error = %e, records = batch.len(), "index records not stored; they are compiled again at the next start");
        }
    }

    /// Store the queued index records (shutdown).
    async fn flush_records(&self) {
        let batch = std::mem::take(
            &mut *self
                .pending_records
                .lock()
                .unwrap_or_else(|p| p.into_inner()),
        );
        if !batch.is_empty() {
            self.store_records(&batch).await;
        }
    }

    /// Open the SQLite file at `path` (created if missing) and the registry on it.
    pub async fn open_path(path: &Path, config: RegistryConfig) -> Result<Registry> {
        let store = Store::open(path).await?;
        Self::open(store, config).await
    }

    pub fn config(&self) -> &RegistryConfig {
        &self.config
    }

    pub fn store(&self) -> &Store {
        &self.store
    }

    /// Landmarks in the index and the bytes it holds (resident screens and
    /// stand-ins, and the cached full descriptors).
    /// Bytes of full descriptors in the query cache (part of `index_stats`).
    pub async fn cached_descriptor_bytes(&self) -> usize {
        self.index.read().await.cached_bytes()
    }

    /// The version of a landmark that queries search here (`None`: not indexed);
    /// on a shared database it trails the store by the follower's lag.
    pub async fn indexed_version(&self, id: &str) -> Option<i64> {
        self.index.read().await.version_of(id)
    }

    pub async fn index_stats(&self) -> (usize, usize) {
        let index = self.index.read().await;
        (index.len(), index.descriptor_bytes() + index.cached_bytes())
    }

    pub async fn counts(&self) -> Result<Counts> {
        Ok(self.store.counts().await?)
    }

    /// Live change feed from now on.
    /// The stored events after sequence number `after`, oldest first, at most
    /// `max` of them (the newest), and how many older ones that left out.
    /// The newest `limit` stored events (*default* the page size), oldest first.
    pub async fn recent_events(&self, limit: Option<u32>) -> Result<Vec<LandmarkEvent>> {
        let limit = self.page_limit(limit)?;
        Ok(self.events_after(0, limit as usize).await?.0)
    }

    pub async fn events_after(&self, after: i64, max: usize) -> Result<(Vec<LandmarkEvent>, u64)> {
        if after < 0 {
            return Err(RegistryError::invalid(
                "last-event-id",
                "must be an event's sequence number (≥ 0)",
            ));
        }
        let last = self.store.last_event_sequence().await?;
        let start = after.max(last - max as i64);
        let mut events = Vec::new();
        let mut cursor = start;
        loop {
            let page = self.store.events_after(cursor, 1000).await?;
            let Some(e) = page.last() else { break };
            cursor = e.sequence;
            events.extend(page);
            if events.len() >= max {
                events.truncate(max);
                break;
            }
        }
        Ok((events, (start - after) as u64))
    }

    /// Announce a committed write on the change feed. On a shared database the
    /// follower announces every process's events, this one's included, in log
    /// order, so this only wakes it.
    pub(super) fn publish(&self, event: LandmarkEvent) {
        if self.follower.is_some() {
            self.own_write.notify_one();
        } else {
            // No receivers is fine: nobody is watching.
            let _ = self.events.send(event);
        }
    }

    pub fn subscribe(&self) -> broadcast::Receiver<LandmarkEvent> {
        self.events.subscribe()
    }

    /// End the change feeds (watchers see their stream close).
    pub fn begin_shutdown(&self) {
        self.closing.send_replace(true);
    }

    /// Resolves once shutdown has begun.
    pub fn closing(&self) -> impl std::future::Future<Output = ()> + Send + 'static {
        let mut rx = self.closing.subscribe();
        async move {
            let _ = rx.wait_for(|closing| *closing).await;
        }
    }

    /// Fold the WAL into the database (shutdown) and close the pool.
    pub async fn shutdown(&self) -> Result<()> {
        self.begin_shutdown();
        let _guard = self.write_lock.lock().await;
        self.flush_records().await;
        self.store.checkpoint().await?;
        self.store.close().await;
        Ok(())
    }

    pub(super) fn landmark_lock(&self, id: &str) -> Arc<Mutex<()>> {
        // A panic under this guard leaves at worst a dead weak entry (dropped by
        // the next `retain`), so a poisoned map is still sound to use.
        let mut locks = self
            .landmark_locks
            .lock()
            .unwrap_or_else(|p| p.into_inner());
        if let Some(lock) = locks.get(id).and_then(Weak::upgrade) {
            return lock;
        }
        if locks.len() > 4096 {
            locks.retain(|_, w| w.strong_count() > 0);
        }
        let lock = Arc::new(Mutex::new(()));
        locks.insert(id.to_string(), Arc::downgrade(&lock));
        lock
    }

    /// A stored landmark by id (validated as `field`), or NotFound naming it.
    async fn stored_landmark(&self, field: &str, id: &str) -> Result<LandmarkRow> {
        validate::validate_id(field, id)?;
        self.store
            .landmark(id)
            .await?
            .ok_or_else(|| RegistryError::NotFound {
                what: "landmark",
                id: id.to_string(),
            })
    }

    /// Swap a landmark's index entry for its committed version, compiled before
    /// the write lock by `fuse_rows` (the caller's write lock keeps index updates
    /// in commit order).
    pub(super) async fn reindex(
        &self,
        landmark: &LandmarkRow,
        meta: &[AspectMeta],
        mut compiled: index::Compiled,
    ) {
        let record = std::mem::take(&mut compiled.record);
        self.index.write().await.upsert(landmark, meta, compiled);
        self.queue_record((landmark.id.clone(), landmark.version, record))
            .await;
    }

    /// [`Registry::reindex`] for a landmark that gained the aspects `added`: the
    /// others' provenance is kept from its index entry, not read again.
    pub(super) async fn reindex_adding(
        &self,
        landmark: &LandmarkRow,
        added: &[AspectMeta],
        mut compiled: index::Compiled,
    ) {
        let record = std::mem::take(&mut compiled.record);
        self.index
            .write()
            .await
            .upsert_adding(landmark, added, compiled);
        self.queue_record((landmark.id.clone(), landmark.version, record))
            .await;
    }

    /// A frame's spatiogram, with the camera, mount height and depth range of the
    /// sensor that took it (`frame.sensor_id`, else `sensor_id`) where it has none,
    /// and its room in the frame budget: the caller holds it until the request
    /// is done, so nothing a frame request allocates escapes the budget.
    pub(super) async fn frame_spatiogram(
        &self,
        frame: Frame,
        sensor_id: Option<&str>,
    ) -> Result<(frames::ProcessedFrame, tokio::sync::SemaphorePermit<'_>)> {
        let sensor = match frame.sensor_id.as_deref().or(sensor_id) {
            Some(id) if !id.is_empty() => {
                validate::validate_id("sensor_id", id)?;
                self.store.sensor(id).await?
            }
            _ => None,
        };
        let setup = frames::frame_setup(&self.config, &frame, sensor.as_ref())
            .map_err(|e| e.within("frame"))?;
        let stereo = self.config.stereo.clone();
        let limits = self.config.decode;
        let room = self.frame_room(&frame, &setup).await?;
        let processed = blocking(move || {
            frames::process_frame(&frame, &setup, &stereo, &limits).map_err(|e| e.within("frame"))
        })
        .await?;
        Ok((processed, room))
    }

    /// Reserve the frame's working set ([`frames::frame_working_set`]) in the
    /// frame budget: refused at once if it could never fit, 503 if there is no
    /// room within [`FRAME_WAIT`].
    async fn frame_room(
        &self,
        frame: &Frame,
        setup: &FrameSetup,
    ) -> Result<tokio::sync::SemaphorePermit<'_>> {
        let (w, h) = crate::vision::image_size("frame.left", &frame.left)?;
        self.config
            .decode
            .check("frame.left", u64::from(w), u64::from(h))?;
        let budget = self.config.frame_memory_mib.max(1);
        let bytes = frames::frame_working_set(frame, setup, &self.config.stereo, (w, h));
        let need = u32::try_from(bytes.div_ceil(1 << 20).max(1)).unwrap_or(u32::MAX);
        if need > budget {
            let hint = match frame.depth {
                DepthSource::Right(_) => {
                    "; a depth range (params.depth_range_m, or the sensor's) narrows the \
                     disparity search, a smaller window the pixels matched"
                }
                _ => "",
            };
            return Err(RegistryError::TooLarge {
                field: "frame.left".into(),
                message: format!(
                    "a {w}×{h} frame needs up to {need} MiB to process, more than the \
                     frame budget of {budget} MiB (limits.frame_memory_mib){hint}"
                ),
            });
        }
        match tokio::time::timeout(FRAME_WAIT, self.frame_budget.acquire_many(need)).await {
            Ok(Ok(permit)) => Ok(permit),
            Ok(Err(_)) => Err(RegistryError::Unavailable("shutting down".into())),
            Err(_) => Err(RegistryError::Unavailable(format!(
                "frames being processed fill the frame budget ({budget} MiB); retry in a few seconds"
            ))),
        }
    }
}
