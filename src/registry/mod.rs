//! The application layer every transport calls: ingest, fuse, query, list, delete,
//! the change feed, rebuild and backup. Validation lives here, once. SQLite (the
//! store) is the source of truth; queries run on an in-memory index.
//!
//! Write path (per landmark): lock the landmark, read its stored aspects, fuse all
//! of them plus the new one (off the runtime), then under the single write lock
//! commit aspect + entry + event in one transaction and swap the index entry. An
//! entry is therefore always the fusion of exactly its stored aspects, whatever the
//! interleaving, and the index changes in commit order.

mod error;
mod export;
mod frames;
mod index;
mod types;

use std::collections::HashMap;
use std::path::Path;
use std::sync::{Arc, Mutex as StdMutex, Weak};

use sha2::{Digest, Sha256};
use tokio::sync::{broadcast, Mutex, RwLock};

use crate::domain::{self, AspectSource, LandmarkEvent, Pose, Provenance, YawSource};
use crate::spatiogram::{
    fuse, top_k, top_k_with_origin, Aspect, FusionParams, Measure, OriginSearch,
    OriginSearchParams, Prepared, SimilarityParams, Spatiogram, TopKParams, YawSearch,
    YawSearchParams,
};
use crate::store::{
    AspectInfo, AspectMeta, AspectRow, Counts, LandmarkRow, ObservationRow, Store, StoreError,
};
use crate::vision::{DecodeLimits, PipelineParams, PointReport, SgmParams};
use crate::wire::json::{self, ExportDocument};

pub use error::{RegistryError, Result};
pub use frames::effective_params;
pub use types::*;

/// Every tunable of the application layer, with the SPEC's defaults.
#[derive(Debug, Clone, PartialEq)]
pub struct RegistryConfig {
    pub pipeline: PipelineParams,
    /// Stereo matching of raw pairs (disparity range, penalties, checks).
    pub stereo: SgmParams,
    pub decode: DecodeLimits,
    pub fusion: FusionParams,
    /// Ranking measure (normalized by default) and channel combination.
    pub similarity: SimilarityParams,
    pub yaw: YawSearchParams,
    /// `mode: auto` fuses into the best match at or above this similarity.
    pub auto_fuse_threshold: f64,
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
    /// Queries search their origin with the yaw unless they say otherwise
    /// (*default* off: the SPEC's yaw-only search).
    pub query_origin_search: bool,
    pub origin_search: OriginSearchParams,
}

impl Default for RegistryConfig {
    fn default() -> Self {
        Self {
            pipeline: PipelineParams::default(),
            stereo: SgmParams::default(),
            decode: DecodeLimits::default(),
            fusion: FusionParams::default(),
            similarity: SimilarityParams::default(),
            yaw: YawSearchParams::default(),
            auto_fuse_threshold: 0.5,
            default_k: 10,
            max_k: 100,
            max_components_per_bin: 64,
            default_page: 50,
            max_page: 1000,
            backup_dir: std::path::PathBuf::from("backups"),
            event_buffer: 1024,
            query_origin_search: false,
            origin_search: OriginSearchParams::default(),
        }
    }
}

/// What a write wants to do with its aspect.
enum Target {
    Create { label: String },
    Fuse { landmark_id: String },
    Auto { label: String },
}

/// An aspect ready to be stored, before its yaw is known.
struct NewAspect {
    spatiogram: Spatiogram,
    source: AspectSource,
    provenance: Provenance,
    /// Landmark centre in the camera frame (frames only), to locate it on the map.
    origin_camera: Option<[f64; 3]>,
    pitch_rad: f64,
}

/// The common part of CreateLandmark and AddAspect.
struct Prebuilt {
    spatiogram: Spatiogram,
    provenance: ProvenanceInput,
    view_yaw_deg: Option<f64>,
    observation_id: Option<String>,
}

/// Idempotency key and request fingerprint.
struct Observation {
    id: String,
    hash: Vec<u8>,
}

pub struct Registry {
    store: Store,
    config: RegistryConfig,
    index: Arc<RwLock<Index>>,
    /// SQLite has one writer; holding this also keeps index updates in commit order.
    write_lock: Mutex<()>,
    landmark_locks: StdMutex<HashMap<String, Weak<Mutex<()>>>>,
    events: broadcast::Sender<LandmarkEvent>,
    /// Set when shutdown begins, so long-lived feeds end and let it finish.
    closing: tokio::sync::watch::Sender<bool>,
}

use index::Index;

const ID_MAX_LEN: usize = 128;
/// Landmarks per import transaction: large enough to amortise the fsync.
const IMPORT_BATCH: usize = 256;
const LABEL_MAX_LEN: usize = 256;

fn validate_id(field: &str, value: &str) -> Result<()> {
    if value.is_empty() || value.len() > ID_MAX_LEN {
        return Err(RegistryError::invalid(
            field,
            format!("must be 1..={ID_MAX_LEN} characters"),
        ));
    }
    if !value
        .chars()
        .all(|c| c.is_ascii_alphanumeric() || "-_.:@/".contains(c))
    {
        return Err(RegistryError::invalid(
            field,
            "may contain only letters, digits and - _ . : @ /",
        ));
    }
    Ok(())
}

fn validate_label(label: &str) -> Result<()> {
    if label.len() > LABEL_MAX_LEN || label.chars().any(char::is_control) {
        return Err(RegistryError::invalid(
            "label",
            format!("must be at most {LABEL_MAX_LEN} printable characters"),
        ));
    }
    Ok(())
}

fn validate_yaw(field: &str, yaw: Option<f64>) -> Result<Option<f64>> {
    match yaw {
        Some(y) if !y.is_finite() => Err(RegistryError::invalid(
            field,
            "must be a finite number of degrees",
        )),
        other => Ok(other),
    }
}

fn validate_pose(pose: &Option<Pose>) -> Result<()> {
    if let Some(p) = pose {
        let mut values = vec![p.x, p.y, p.z];
        values.extend(p.yaw_deg);
        if let Some(q) = p.quaternion {
            values.extend(q);
            let norm = q.iter().map(|v| v * v).sum::<f64>().sqrt();
            if (norm - 1.0).abs() > 1e-3 {
                return Err(RegistryError::invalid(
                    "pose.orientation",
                    "must be a unit quaternion",
                ));
            }
        }
        if !values.iter().all(|v| v.is_finite()) {
            return Err(RegistryError::invalid("pose", "must be finite numbers"));
        }
    }
    Ok(())
}

fn validate_provenance(p: &ProvenanceInput) -> Result<Provenance> {
    validate_id("robot_id", &p.robot_id)?;
    validate_id("sensor_id", &p.sensor_id)?;
    validate_pose(&p.pose)?;
    let captured_at_ms = match &p.captured_at {
        None => domain::now_ms(),
        Some(s) => domain::parse_time(s).ok_or_else(|| {
            RegistryError::invalid("captured_at", format!("{s:?} is not an RFC 3339 time"))
        })?,
    };
    Ok(Provenance {
        robot_id: p.robot_id.clone(),
        sensor_id: p.sensor_id.clone(),
        pose: p.pose,
        captured_at_ms,
    })
}

fn parse_measure(field: &str, s: Option<&str>, default: Measure) -> Result<Measure> {
    match s {
        None | Some("") => Ok(default),
        Some("normalized") => Ok(Measure::Normalized),
        Some("raw") => Ok(Measure::Raw),
        Some(other) => Err(RegistryError::invalid(
            field,
            format!("must be \"normalized\" or \"raw\", got {other:?}"),
        )),
    }
}

pub fn measure_name(m: Measure) -> &'static str {
    match m {
        Measure::Normalized => "normalized",
        Measure::Raw => "raw",
    }
}

/// Run CPU-bound work off the async runtime.
async fn blocking<T: Send + 'static>(f: impl FnOnce() -> Result<T> + Send + 'static) -> Result<T> {
    tokio::task::spawn_blocking(f)
        .await
        .map_err(RegistryError::internal)?
}

/// A fingerprint of everything a request says, for telling a retry from a conflict.
struct Fingerprint(Sha256);

impl Fingerprint {
    fn new(operation: &str) -> Self {
        let mut h = Sha256::new();
        h.update(operation.as_bytes());
        Self(h)
    }

    fn bytes(&mut self, b: &[u8]) -> &mut Self {
        self.0.update((b.len() as u64).to_le_bytes());
        self.0.update(b);
        self
    }

    fn str(&mut self, s: Option<&str>) -> &mut Self {
        match s {
            None => self.bytes(b"\0none"),
            Some(s) => self.bytes(s.as_bytes()),
        }
    }

    fn num(&mut self, v: Option<f64>) -> &mut Self {
        match v {
            None => self.bytes(b"\0none"),
            Some(v) => self.bytes(&v.to_bits().to_le_bytes()),
        }
    }

    fn provenance(&mut self, p: &ProvenanceInput) -> &mut Self {
        self.str(Some(&p.robot_id))
            .str(Some(&p.sensor_id))
            .str(p.captured_at.as_deref());
        match &p.pose {
            None => self.bytes(b"\0nopose"),
            Some(pose) => {
                self.num(Some(pose.x))
                    .num(Some(pose.y))
                    .num(Some(pose.z))
                    .num(pose.yaw_deg);
                for v in pose.quaternion.unwrap_or([f64::NAN; 4]) {
                    self.num(Some(v));
                }
                self
            }
        }
    }

    fn spatiogram(&mut self, s: &Spatiogram) -> &mut Self {
        self.bytes(&crate::wire::encode_spatiogram_blob(s))
    }

    fn frame(&mut self, f: &Frame) -> &mut Self {
        self.bytes(&f.left);
        match &f.depth {
            DepthSource::Right(b) => self.str(Some("right")).bytes(b),
            DepthSource::Disparity(b) => self.str(Some("disparity")).bytes(b),
            DepthSource::Depth(b) => self.str(Some("depth")).bytes(b),
        };
        let c = f.camera;
        for v in [
            c.fx,
            c.fy,
            c.cx,
            c.cy,
            c.baseline_m,
            c.doffs,
            f64::from(c.width),
            f64::from(c.height),
        ] {
            self.num(Some(v));
        }
        for v in [f.window.x, f.window.y, f.window.w, f.window.h] {
            self.num(Some(f64::from(v)));
        }
        self.num(Some(f.pitch_deg)).num(Some(f.roll_deg));
        let p = &f.params;
        self.num(p.bins.map(f64::from))
            .num(p.m.map(f64::from))
            .num(p.z_th)
            .num(p.patch.map(f64::from))
            .str(p.statistic.as_deref())
    }

    fn finish(&mut self) -> Vec<u8> {
        std::mem::take(&mut self.0).finalize().to_vec()
    }
}

/// The entry of a landmark: the fusion of its stored aspects at their yaws.
fn fuse_aspect_rows(rows: &[AspectRow], params: &FusionParams) -> Result<Spatiogram> {
    let aspects: Vec<Aspect> = rows
        .iter()
        .map(|r| Aspect {
            spatiogram: &r.spatiogram,
            yaw: r.info.view_yaw_deg.to_radians(),
        })
        .collect();
    Ok(fuse(&aspects, params)?)
}

fn meta_of(a: &AspectInfo) -> AspectMeta {
    AspectMeta {
        robot_id: a.provenance.robot_id.clone(),
        sensor_id: a.provenance.sensor_id.clone(),
        captured_at_ms: a.provenance.captured_at_ms,
    }
}

fn new_id() -> String {
    uuid::Uuid::now_v7().to_string()
}

/// Azimuth (radians) of a camera at map position `camera` around a landmark at
/// `landmark`, in a landmark frame aligned with the map (x_L = x, z_L = −y).
fn azimuth_from_map(camera: [f64; 2], landmark: [f64; 2]) -> f64 {
    let (dx, dy) = (camera[0] - landmark[0], camera[1] - landmark[1]);
    dx.atan2(-dy).rem_euclid(std::f64::consts::TAU)
}

/// Where on the map a frame's landmark centre is, from the robot pose (camera
/// assumed at the robot's position and heading).
fn locate(pose: &Pose, origin_camera: [f64; 3], pitch: f64) -> Option<[f64; 3]> {
    let heading = pose.heading()?;
    let [x, y, z] = origin_camera;
    // level by pitch: forward and down components in a gravity-aligned frame
    let forward = z * pitch.cos() - y * pitch.sin();
    let down = z * pitch.sin() + y * pitch.cos();
    let (s, c) = heading.sin_cos();
    Some([
        pose.x + forward * c + x * s,
        pose.y + forward * s - x * c,
        pose.z - down,
    ])
}

impl Registry {
    /// Open the registry on a store: load every descriptor into the index.
    pub async fn open(store: Store, config: RegistryConfig) -> Result<Registry> {
        config.pipeline.validate()?;
        config.fusion.validate()?;
        config.yaw.validate()?;
        config
            .stereo
            .validate()
            .map_err(|e| RegistryError::invalid("stereo", e.to_string()))?;
        let rows = store.load_index().await?;
        let index = blocking(move || {
            use rayon::prelude::*;
            let prepared: Vec<Prepared> = rows
                .par_iter()
                .map(|(row, _)| Prepared::new(&row.descriptor))
                .collect();
            let mut index = Index::default();
            for ((row, meta), p) in rows.iter().zip(prepared) {
                index.insert(row, meta, p);
            }
            Ok(index)
        })
        .await?;
        let (events, _) = broadcast::channel(config.event_buffer.max(1));
        Ok(Registry {
            store,
            config,
            index: Arc::new(RwLock::new(index)),
            write_lock: Mutex::new(()),
            landmark_locks: StdMutex::new(HashMap::new()),
            events,
            closing: tokio::sync::watch::channel(false).0,
        })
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

    /// Landmarks in the index and the bytes their descriptors hold.
    pub async fn index_stats(&self) -> (usize, usize) {
        let index = self.index.read().await;
        (index.len(), index.descriptor_bytes())
    }

    pub async fn counts(&self) -> Result<Counts> {
        Ok(self.store.counts().await?)
    }

    /// Live change feed from now on.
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
        let _guard = self.write_lock.lock().await;
        self.store.checkpoint().await?;
        self.store.close().await;
        Ok(())
    }

    fn landmark_lock(&self, id: &str) -> Arc<Mutex<()>> {
        let mut locks = self
            .landmark_locks
            .lock()
            .expect("lock map is never poisoned by panics in safe code");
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

    /// Swap a landmark's index entry (preparing it off the runtime).
    async fn reindex(&self, landmark: LandmarkRow, meta: Vec<AspectMeta>) -> Result<()> {
        let mut index = self.index.clone().write_owned().await;
        blocking(move || {
            index.upsert(&landmark, &meta);
            Ok(())
        })
        .await
    }

    fn check_limits(&self, field: &str, s: &Spatiogram) -> Result<()> {
        let most = s.max_components_per_bin();
        if most > self.config.max_components_per_bin {
            return Err(RegistryError::TooLarge {
                field: field.to_string(),
                message: format!(
                    "a bin has {most} components; the limit is {}",
                    self.config.max_components_per_bin
                ),
            });
        }
        Ok(())
    }

    async fn frame_spatiogram(&self, frame: Frame) -> Result<frames::ProcessedFrame> {
        let params = self.config.pipeline.clone();
        let stereo = self.config.stereo.clone();
        let limits = self.config.decode;
        blocking(move || {
            frames::process_frame(&frame, &params, &stereo, &limits).map_err(|e| e.within("frame"))
        })
        .await
    }

    // ---- operations ----

    /// Frame in, spatiogram out; nothing is stored.
    pub async fn build_spatiogram(&self, frame: Frame) -> Result<(Spatiogram, PointReport)> {
        let processed = self.frame_spatiogram(frame).await?;
        Ok((processed.spatiogram, processed.points.report))
    }

    pub async fn ingest_frame(&self, req: IngestFrameRequest) -> Result<IngestResult> {
        let provenance = validate_provenance(&req.provenance)?;
        let view_yaw = validate_yaw("view_yaw_deg", req.view_yaw_deg)?;
        let label = req.label.clone().unwrap_or_default();
        validate_label(&label)?;
        let target = match req.mode.as_deref().unwrap_or("auto") {
            "create" => Target::Create { label },
            "fuse" => {
                let id = req.landmark_id.clone().ok_or_else(|| {
                    RegistryError::invalid("landmark_id", "is required with mode \"fuse\"")
                })?;
                Target::Fuse { landmark_id: id }
            }
            "auto" => Target::Auto { label },
            other => {
                return Err(RegistryError::invalid(
                    "mode",
                    format!("must be \"create\", \"fuse\" or \"auto\", got {other:?}"),
                ))
            }
        };
        let observation = match &req.observation_id {
            None => None,
            Some(id) => {
                validate_id("observation_id", id)?;
                let hash = Fingerprint::new("frame")
                    .frame(&req.frame)
                    .provenance(&req.provenance)
                    .str(req.mode.as_deref())
                    .str(req.landmark_id.as_deref())
                    .str(req.label.as_deref())
                    .num(req.view_yaw_deg)
                    .finish();
                let obs = Observation {
                    id: id.clone(),
                    hash,
                };
                if let Some(done) = self.replay(&provenance.robot_id, &obs).await? {
                    return Ok(done);
                }
                Some(obs)
            }
        };
        let processed = self.frame_spatiogram(req.frame).await?;
        let aspect = NewAspect {
            spatiogram: processed.spatiogram,
            source: AspectSource::Frame,
            provenance,
            origin_camera: Some(processed.points.origin_camera),
            pitch_rad: processed.pitch_rad,
        };
        self.ingest(aspect, target, view_yaw, observation).await
    }

    /// A new landmark from a prebuilt spatiogram.
    pub async fn create_landmark(&self, req: CreateLandmarkRequest) -> Result<IngestResult> {
        let label = req.label.clone().unwrap_or_default();
        validate_label(&label)?;
        let mut print = Fingerprint::new("create");
        print.str(req.label.as_deref());
        let prebuilt = Prebuilt {
            spatiogram: req.spatiogram,
            provenance: req.provenance,
            view_yaw_deg: req.view_yaw_deg,
            observation_id: req.observation_id,
        };
        self.ingest_prebuilt(prebuilt, print, Target::Create { label })
            .await
    }

    /// Fuse a prebuilt spatiogram into a landmark.
    pub async fn add_aspect(&self, req: AddAspectRequest) -> Result<IngestResult> {
        let mut print = Fingerprint::new("add");
        print.str(Some(&req.landmark_id));
        let prebuilt = Prebuilt {
            spatiogram: req.spatiogram,
            provenance: req.provenance,
            view_yaw_deg: req.view_yaw_deg,
            observation_id: req.observation_id,
        };
        let target = Target::Fuse {
            landmark_id: req.landmark_id,
        };
        self.ingest_prebuilt(prebuilt, print, target).await
    }

    async fn ingest_prebuilt(
        &self,
        req: Prebuilt,
        mut print: Fingerprint,
        target: Target,
    ) -> Result<IngestResult> {
        let provenance = validate_provenance(&req.provenance)?;
        let view_yaw = validate_yaw("view_yaw_deg", req.view_yaw_deg)?;
        self.check_limits("spatiogram", &req.spatiogram)?;
        let observation = self
            .observation_for(&provenance, req.observation_id.as_deref(), || {
                print
                    .spatiogram(&req.spatiogram)
                    .provenance(&req.provenance)
                    .num(req.view_yaw_deg)
                    .finish()
            })
            .await?;
        let observation = match observation {
            Ok(obs) => obs,
            Err(done) => return Ok(done),
        };
        let aspect = NewAspect {
            spatiogram: req.spatiogram,
            source: AspectSource::Prebuilt,
            provenance,
            origin_camera: None,
            pitch_rad: 0.0,
        };
        self.ingest(aspect, target, view_yaw, observation).await
    }

    /// `Ok(Ok(obs))`: go ahead and record `obs`; `Ok(Err(result))`: a retry, here is
    /// the first result.
    async fn observation_for(
        &self,
        provenance: &Provenance,
        id: Option<&str>,
        hash: impl FnOnce() -> Vec<u8>,
    ) -> Result<std::result::Result<Option<Observation>, IngestResult>> {
        let Some(id) = id else {
            return Ok(Ok(None));
        };
        validate_id("observation_id", id)?;
        let obs = Observation {
            id: id.to_string(),
            hash: hash(),
        };
        match self.replay(&provenance.robot_id, &obs).await? {
            Some(done) => Ok(Err(done)),
            None => Ok(Ok(Some(obs))),
        }
    }

    /// The stored result of an earlier request with this observation id, if any;
    /// a conflict if that request said something else.
    async fn replay(&self, robot_id: &str, obs: &Observation) -> Result<Option<IngestResult>> {
        let Some(row) = self.store.observation(robot_id, &obs.id).await? else {
            return Ok(None);
        };
        if row.request_hash != obs.hash {
            return Err(RegistryError::Conflict {
                field: "observation_id".into(),
                message: format!(
                    "observation {:?} of robot {robot_id:?} was already used for a different request",
                    obs.id
                ),
            });
        }
        Ok(Some(IngestResult {
            landmark_id: row.landmark_id,
            aspect_id: row.aspect_id,
            created: row.created,
            view_yaw_deg: row.view_yaw_deg,
            yaw_source: row.yaw_source,
            similarity: row.similarity,
            points: row.points,
        }))
    }

    async fn ingest(
        &self,
        aspect: NewAspect,
        target: Target,
        view_yaw_deg: Option<f64>,
        observation: Option<Observation>,
    ) -> Result<IngestResult> {
        let obs = observation.as_ref();
        let outcome = match target {
            Target::Create { label } => self.create(&aspect, label, view_yaw_deg, obs).await?,
            Target::Fuse { landmark_id } => {
                self.fuse_into(&landmark_id, &aspect, view_yaw_deg, obs)
                    .await?
            }
            Target::Auto { label } => match self.best_match(&aspect.spatiogram).await? {
                Some(id) => match self.fuse_into(&id, &aspect, view_yaw_deg, obs).await {
                    // deleted between the search and the lock: it is a new landmark after all
                    Err(RegistryError::NotFound { .. }) => {
                        self.create(&aspect, label, view_yaw_deg, obs).await?
                    }
                    other => other?,
                },
                None => self.create(&aspect, label, view_yaw_deg, obs).await?,
            },
        };
        match outcome {
            Written::Done(result, event) => {
                // No receivers is fine: nobody is watching.
                let _ = self.events.send(event);
                Ok(result)
            }
            Written::Replayed(result) => Ok(result),
        }
    }

    /// A commit failed because a concurrent retry recorded the observation first:
    /// answer with that retry's result (or a conflict).
    async fn lost_race(
        &self,
        robot_id: &str,
        obs: Option<&Observation>,
        e: StoreError,
    ) -> Result<Written> {
        match (e, obs) {
            (StoreError::DuplicateObservation, Some(obs)) => {
                match self.replay(robot_id, obs).await? {
                    Some(result) => Ok(Written::Replayed(result)),
                    None => Err(RegistryError::internal(StoreError::DuplicateObservation)),
                }
            }
            (e, _) => Err(e.into()),
        }
    }

    fn observation_row(
        obs: Option<&Observation>,
        robot_id: &str,
        result: &IngestResult,
    ) -> Option<ObservationRow> {
        obs.map(|o| ObservationRow {
            robot_id: robot_id.to_string(),
            observation_id: o.id.clone(),
            request_hash: o.hash.clone(),
            landmark_id: result.landmark_id.clone(),
            aspect_id: result.aspect_id.clone(),
            created: result.created,
            view_yaw_deg: result.view_yaw_deg,
            yaw_source: result.yaw_source,
            similarity: result.similarity,
            points: result.points,
        })
    }

    fn aspect_row(
        aspect: &NewAspect,
        landmark_id: &str,
        yaw_deg: f64,
        source: YawSource,
        obs: Option<&Observation>,
    ) -> AspectRow {
        AspectRow {
            info: AspectInfo {
                id: new_id(),
                landmark_id: landmark_id.to_string(),
                provenance: aspect.provenance.clone(),
                view_yaw_deg: yaw_deg,
                yaw_source: source,
                source: aspect.source,
                points: aspect.spatiogram.points(),
                observation_id: obs.map(|o| o.id.clone()),
                created_at_ms: domain::now_ms(),
            },
            spatiogram: aspect.spatiogram.clone(),
        }
    }

    async fn fuse_rows(&self, rows: Vec<AspectRow>) -> Result<(Spatiogram, Vec<AspectRow>)> {
        let params = self.config.fusion;
        blocking(move || Ok((fuse_aspect_rows(&rows, &params)?, rows))).await
    }

    async fn create(
        &self,
        aspect: &NewAspect,
        label: String,
        view_yaw_deg: Option<f64>,
        obs: Option<&Observation>,
    ) -> Result<Written> {
        let landmark_id = new_id();
        // A frame with a robot pose locates the landmark on the map; its frame then
        // follows the map's axes and this view's yaw is geometry.
        let position = match (aspect.origin_camera, aspect.provenance.pose) {
            (Some(origin), Some(pose)) => locate(&pose, origin, aspect.pitch_rad),
            _ => None,
        };
        let pose_yaw = position
            .zip(aspect.provenance.pose)
            .map(|(p, pose)| azimuth_from_map([pose.x, pose.y], [p[0], p[1]]).to_degrees());
        let (yaw, source) = match (view_yaw_deg, pose_yaw) {
            (Some(y), _) => (y, YawSource::Given),
            (None, Some(y)) => (y, YawSource::Pose),
            // the first view defines the landmark frame
            (None, None) => (0.0, YawSource::Given),
        };
        let row = Self::aspect_row(aspect, &landmark_id, yaw, source, obs);
        let (descriptor, mut rows) = self.fuse_rows(vec![row]).await?;
        let row = rows.pop().expect("one row in, one row out");
        let now = domain::now_ms();
        let landmark = LandmarkRow {
            id: landmark_id.clone(),
            label,
            position,
            map_aligned: position.is_some() && view_yaw_deg.is_none(),
            version: 1,
            aspect_count: 1,
            descriptor,
            created_at_ms: now,
            updated_at_ms: now,
        };
        let result = IngestResult {
            landmark_id,
            aspect_id: row.info.id.clone(),
            created: true,
            view_yaw_deg: yaw,
            yaw_source: source,
            similarity: None,
            points: row.info.points,
        };
        let robot = &aspect.provenance.robot_id;
        let obs_row = Self::observation_row(obs, robot, &result);
        let _write = self.write_lock.lock().await;
        let event = match self
            .store
            .insert_landmark(&landmark, &row, obs_row.as_ref())
            .await
        {
            Ok(event) => event,
            Err(e) => return self.lost_race(robot, obs, e).await,
        };
        let meta = vec![meta_of(&row.info)];
        self.reindex(landmark, meta).await?;
        Ok(Written::Done(result, event))
    }

    async fn fuse_into(
        &self,
        landmark_id: &str,
        aspect: &NewAspect,
        view_yaw_deg: Option<f64>,
        obs: Option<&Observation>,
    ) -> Result<Written> {
        validate_id("landmark_id", landmark_id)?;
        let lock = self.landmark_lock(landmark_id);
        let _guard = lock.lock().await;
        let current =
            self.store
                .landmark(landmark_id)
                .await?
                .ok_or_else(|| RegistryError::NotFound {
                    what: "landmark",
                    id: landmark_id.to_string(),
                })?;
        current
            .descriptor
            .scheme()
            .ensure_same(aspect.spatiogram.scheme())?;
        let pose_yaw = match (
            current.map_aligned,
            current.position,
            aspect.provenance.pose,
        ) {
            (true, Some(p), Some(pose)) => {
                Some(azimuth_from_map([pose.x, pose.y], [p[0], p[1]]).to_degrees())
            }
            _ => None,
        };
        let (yaw, source, similarity) = match (view_yaw_deg, pose_yaw) {
            (Some(y), _) => (y, YawSource::Given, None),
            (None, Some(y)) => (y, YawSource::Pose, None),
            (None, None) => {
                let query = Prepared::new(&aspect.spatiogram);
                let entry = Prepared::new(&current.descriptor);
                let (sim, yaw) = (self.config.similarity, self.config.yaw);
                let estimate =
                    blocking(move || Ok(YawSearch::new(&query, yaw)?.search(&entry, sim, false)))
                        .await?;
                (
                    estimate.best.yaw_deg(),
                    YawSource::Estimated,
                    Some(estimate.best.similarity),
                )
            }
        };
        let row = Self::aspect_row(aspect, landmark_id, yaw, source, obs);
        let mut rows = self.store.aspects_of(landmark_id).await?;
        rows.push(row);
        let (descriptor, rows) = self.fuse_rows(rows).await?;
        let row = rows.last().expect("the new row is there").clone();
        let landmark = LandmarkRow {
            version: current.version + 1,
            aspect_count: rows.len() as i64,
            descriptor,
            updated_at_ms: domain::now_ms(),
            ..current.clone()
        };
        let result = IngestResult {
            landmark_id: landmark_id.to_string(),
            aspect_id: row.info.id.clone(),
            created: false,
            view_yaw_deg: yaw,
            yaw_source: source,
            similarity,
            points: row.info.points,
        };
        let robot = &aspect.provenance.robot_id;
        let obs_row = Self::observation_row(obs, robot, &result);
        let _write = self.write_lock.lock().await;
        let event = match self
            .store
            .append_aspect(&landmark, current.version, &row, obs_row.as_ref())
            .await
        {
            Ok(event) => event,
            Err(e) => return self.lost_race(robot, obs, e).await,
        };
        let meta: Vec<AspectMeta> = rows.iter().map(|r| meta_of(&r.info)).collect();
        self.reindex(landmark, meta).await?;
        Ok(Written::Done(result, event))
    }

    /// The best landmark above the auto-fuse threshold, if any.
    async fn best_match(&self, spatiogram: &Spatiogram) -> Result<Option<String>> {
        let params = TopKParams {
            k: 1,
            similarity: self.config.similarity,
            yaw: Some(self.config.yaw),
            // prunes every candidate whose bound is below the threshold
            min_similarity: Some(self.config.auto_fuse_threshold),
        };
        let matches = self
            .search(
                spatiogram.clone(),
                QueryFilter::default(),
                None,
                None,
                params,
                self.config
                    .query_origin_search
                    .then_some(self.config.origin_search),
            )
            .await?;
        Ok(matches
            .into_iter()
            .next()
            .map(|(entry, _)| entry.id.to_string()))
    }

    /// Top-k over the index entries passing `filter` (off the runtime, under a read lock).
    async fn search(
        &self,
        query: Spatiogram,
        filter: QueryFilter,
        since: Option<i64>,
        until: Option<i64>,
        params: TopKParams,
        origin_search: Option<OriginSearchParams>,
    ) -> Result<Vec<(Arc<IndexEntry>, crate::spatiogram::Match<u32>)>> {
        let index = self.index.clone().read_owned().await;
        blocking(move || {
            let resolved = index.resolve(&filter, since, until);
            let entries: Vec<&Arc<IndexEntry>> = index.candidates(&resolved).collect();
            let candidates: Vec<(u32, &Prepared)> = entries
                .iter()
                .enumerate()
                .map(|(i, e)| (i as u32, &e.prepared))
                .collect();
            let matches = match (origin_search, params.yaw) {
                (Some(origin), Some(yaw)) => {
                    let search = OriginSearch::new(&query, origin, yaw)?;
                    top_k_with_origin(
                        &search,
                        &candidates,
                        params.k,
                        params.similarity,
                        params.min_similarity,
                    )?
                    .into_iter()
                    .map(|(m, _)| m)
                    .collect()
                }
                _ => top_k(&Prepared::new(&query), &candidates, &params)?.0,
            };
            Ok(matches
                .into_iter()
                .map(|m| (Arc::clone(entries[m.id as usize]), m))
                .collect())
        })
        .await
    }

    pub async fn query(&self, req: QueryRequest) -> Result<QueryResult> {
        let measure = parse_measure(
            "measure",
            req.measure.as_deref(),
            self.config.similarity.measure,
        )?;
        let k = req.k.unwrap_or(self.config.default_k);
        if k == 0 || k > self.config.max_k {
            return Err(RegistryError::invalid(
                "k",
                format!("must be in 1..={}", self.config.max_k),
            ));
        }
        let parse = |field: &str, v: &Option<String>| -> Result<Option<i64>> {
            v.as_deref()
                .map(|s| {
                    domain::parse_time(s).ok_or_else(|| {
                        RegistryError::invalid(field, format!("{s:?} is not an RFC 3339 time"))
                    })
                })
                .transpose()
        };
        if let Some(v) = req.min_similarity {
            if !(0.0..=1.0).contains(&v) {
                return Err(RegistryError::invalid(
                    "min_similarity",
                    format!("must be in [0, 1], got {v}"),
                ));
            }
        }
        let since = parse("filter.since", &req.filter.since)?;
        let until = parse("filter.until", &req.filter.until)?;
        if let Some(r) = req.filter.region {
            let ok = [r.min_x, r.min_y, r.max_x, r.max_y]
                .iter()
                .all(|v| v.is_finite())
                && r.min_x <= r.max_x
                && r.min_y <= r.max_y;
            if !ok {
                return Err(RegistryError::invalid(
                    "filter.region",
                    "needs finite min ≤ max on both axes",
                ));
            }
        }
        let spatiogram = match req.probe {
            Probe::Spatiogram(s) => {
                self.check_limits("spatiogram", &s)?;
                s
            }
            Probe::Frame(frame) => self.frame_spatiogram(*frame).await?.spatiogram,
        };
        let estimate_yaw = req.estimate_yaw.unwrap_or(true);
        let params = TopKParams {
            k: k as usize,
            similarity: SimilarityParams {
                measure,
                ..self.config.similarity
            },
            yaw: estimate_yaw.then_some(self.config.yaw),
            min_similarity: req.min_similarity,
        };
        // The configured default applies to yaw searches; asking for an origin
        // search without a yaw search is a contradiction.
        let origin_search = (req.origin_search.unwrap_or(self.config.query_origin_search)
            && estimate_yaw)
            .then_some(self.config.origin_search);
        if req.origin_search == Some(true) && !estimate_yaw {
            return Err(RegistryError::invalid(
                "origin_search",
                "searches the origin with the yaw: needs estimate_yaw",
            ));
        }
        let found = self
            .search(spatiogram, req.filter, since, until, params, origin_search)
            .await?;
        let matches = found
            .into_iter()
            .map(|(entry, m)| Match {
                landmark_id: entry.id.to_string(),
                label: entry.label.clone(),
                similarity: m.similarity,
                yaw_deg: m.yaw.as_ref().map(|y| y.best.yaw_deg()),
                yaw_confidence: m.yaw.as_ref().map(|y| y.confidence),
                runner_up_yaw_deg: m
                    .yaw
                    .as_ref()
                    .and_then(|y| y.runner_up.map(|p| p.yaw_deg())),
            })
            .collect();
        Ok(QueryResult { matches, measure })
    }

    async fn resolve_ref(&self, field: &str, r: SpatiogramRef) -> Result<Spatiogram> {
        match r {
            SpatiogramRef::Spatiogram(s) => {
                self.check_limits(field, &s)?;
                Ok(s)
            }
            SpatiogramRef::Landmark(id) => {
                validate_id(&format!("{field}.landmark_id"), &id)?;
                let row = self.store.landmark(&id).await?;
                row.map(|r| r.descriptor).ok_or(RegistryError::NotFound {
                    what: "landmark",
                    id,
                })
            }
        }
    }

    pub async fn compare(&self, req: CompareRequest) -> Result<CompareResult> {
        let a = self.resolve_ref("a", req.a).await?;
        let b = self.resolve_ref("b", req.b).await?;
        a.scheme().ensure_same(b.scheme())?;
        let estimate = req.estimate_yaw.unwrap_or(true);
        let (sim, yaw_params) = (self.config.similarity, self.config.yaw);
        blocking(move || {
            let (pa, pb) = (Prepared::new(&a), Prepared::new(&b));
            let (yaw, curve) = if estimate {
                let e = YawSearch::new(&pa, yaw_params)?.search(&pb, sim, true);
                let curve = e
                    .curve
                    .iter()
                    .map(|p| (p.yaw_deg(), p.similarity))
                    .collect();
                (e.best.yaw, curve)
            } else {
                (0.0, Vec::new())
            };
            let at = |measure| pa.similarity_at(&pb, yaw, SimilarityParams { measure, ..sim });
            Ok(CompareResult {
                similarity: at(Measure::Raw),
                normalized_similarity: at(Measure::Normalized),
                yaw_deg: yaw.to_degrees(),
                curve,
            })
        })
        .await
    }

    fn summary(row: &LandmarkRow) -> LandmarkSummary {
        LandmarkSummary {
            landmark_id: row.id.clone(),
            label: row.label.clone(),
            aspects: row.aspect_count as u32,
            updated_at_ms: row.updated_at_ms,
        }
    }

    pub async fn get_landmark(&self, id: &str) -> Result<LandmarkDetail> {
        validate_id("landmark_id", id)?;
        let row = self
            .store
            .landmark(id)
            .await?
            .ok_or_else(|| RegistryError::NotFound {
                what: "landmark",
                id: id.to_string(),
            })?;
        Ok(LandmarkDetail {
            summary: Self::summary(&row),
            version: row.version,
            created_at_ms: row.created_at_ms,
            position: row.position,
            spatiogram: row.descriptor,
        })
    }

    fn page_limit(&self, limit: Option<u32>) -> Result<u32> {
        let limit = limit.unwrap_or(self.config.default_page);
        if limit == 0 || limit > self.config.max_page {
            return Err(RegistryError::invalid(
                "limit",
                format!("must be in 1..={}", self.config.max_page),
            ));
        }
        Ok(limit)
    }

    fn cursor(cursor: &Option<String>) -> Result<Option<&str>> {
        match cursor.as_deref() {
            None | Some("") => Ok(None),
            Some(c) => {
                validate_id("cursor", c)?;
                Ok(Some(c))
            }
        }
    }

    pub async fn list_landmarks(
        &self,
        limit: Option<u32>,
        cursor: Option<String>,
    ) -> Result<Page<LandmarkSummary>> {
        let limit = self.page_limit(limit)?;
        let rows = self
            .store
            .list_landmarks(limit + 1, Self::cursor(&cursor)?)
            .await?;
        Ok(paged(
            rows.iter().map(Self::summary).collect(),
            limit,
            |s| s.landmark_id.clone(),
        ))
    }

    pub async fn list_aspects(
        &self,
        landmark_id: &str,
        limit: Option<u32>,
        cursor: Option<String>,
    ) -> Result<Page<AspectInfo>> {
        validate_id("landmark_id", landmark_id)?;
        let limit = self.page_limit(limit)?;
        if self.store.landmark(landmark_id).await?.is_none() {
            return Err(RegistryError::NotFound {
                what: "landmark",
                id: landmark_id.to_string(),
            });
        }
        let rows = self
            .store
            .list_aspects(landmark_id, limit + 1, Self::cursor(&cursor)?)
            .await?;
        Ok(paged(rows, limit, |a| a.id.clone()))
    }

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
        let _ = self.events.send(event);
        Ok(())
    }

    /// Recompute an entry from its stored aspects with the current fusion parameters.
    pub async fn rebuild(&self, id: &str) -> Result<LandmarkDetail> {
        validate_id("landmark_id", id)?;
        let lock = self.landmark_lock(id);
        let _guard = lock.lock().await;
        let current = self
            .store
            .landmark(id)
            .await?
            .ok_or_else(|| RegistryError::NotFound {
                what: "landmark",
                id: id.to_string(),
            })?;
        let rows = self.store.aspects_of(id).await?;
        let (descriptor, rows) = self.fuse_rows(rows).await?;
        let landmark = LandmarkRow {
            version: current.version + 1,
            aspect_count: rows.len() as i64,
            descriptor,
            updated_at_ms: domain::now_ms(),
            ..current.clone()
        };
        let _write = self.write_lock.lock().await;
        let event = self.store.replace_entry(&landmark, current.version).await?;
        let meta: Vec<AspectMeta> = rows.iter().map(|r| meta_of(&r.info)).collect();
        self.reindex(landmark.clone(), meta).await?;
        let _ = self.events.send(event);
        Ok(LandmarkDetail {
            summary: Self::summary(&landmark),
            version: landmark.version,
            created_at_ms: landmark.created_at_ms,
            position: landmark.position,
            spatiogram: landmark.descriptor,
        })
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
}

/// Largest similarity matrix the service computes (N² yaw searches).
pub const MAX_MATRIX_LANDMARKS: usize = 50;

impl Registry {
    /// Pairwise similarity of landmarks (row = query, column = entry), at the best
    /// yaw unless `estimate_yaw` is false; the diagonal is each entry against itself.
    pub async fn similarity_matrix(
        &self,
        ids: &[String],
        estimate_yaw: Option<bool>,
    ) -> Result<(Vec<LandmarkSummary>, Vec<Vec<f64>>)> {
        if ids.is_empty() || ids.len() > MAX_MATRIX_LANDMARKS {
            return Err(RegistryError::invalid(
                "landmark_ids",
                format!("give 1..={MAX_MATRIX_LANDMARKS} landmark ids"),
            ));
        }
        let mut rows = Vec::with_capacity(ids.len());
        for (i, id) in ids.iter().enumerate() {
            validate_id(&format!("landmark_ids[{i}]"), id)?;
            let row = self
                .store
                .landmark(id)
                .await?
                .ok_or_else(|| RegistryError::NotFound {
                    what: "landmark",
                    id: id.clone(),
                })?;
            rows.push(row);
        }
        let first = rows[0].descriptor.scheme().clone();
        for r in &rows {
            first.ensure_same(r.descriptor.scheme())?;
        }
        let summaries = rows.iter().map(Self::summary).collect();
        let (sim, yaw) = (self.config.similarity, self.config.yaw);
        let estimate = estimate_yaw.unwrap_or(true);
        let values = blocking(move || {
            use rayon::prelude::*;
            let prepared: Vec<Prepared> =
                rows.iter().map(|r| Prepared::new(&r.descriptor)).collect();
            prepared
                .par_iter()
                .map(|q| {
                    let search = YawSearch::new(q, yaw)?;
                    Ok(prepared
                        .iter()
                        .map(|e| {
                            if estimate {
                                search.search(e, sim, false).best.similarity
                            } else {
                                q.similarity(e, sim)
                            }
                        })
                        .collect())
                })
                .collect::<Result<Vec<Vec<f64>>>>()
        })
        .await?;
        Ok((summaries, values))
    }
}

/// What an import did.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ImportReport {
    pub imported: Vec<String>,
    /// Ids that already exist here (import is idempotent: they are left as they are).
    pub skipped_existing: Vec<String>,
}

impl Registry {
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
        let mut seen = std::collections::HashSet::new();
        for (i, l) in doc.landmarks.iter().enumerate() {
            let at = format!("landmarks[{i}]");
            validate_id(&format!("{at}.landmark_id"), &l.landmark_id)?;
            validate_label(&l.label).map_err(|e| e.within(&at))?;
            let imported = export::import_landmark(&at, l)?;
            for (k, a) in imported.aspects.iter().enumerate() {
                let here = format!("{at}.aspects[{k}]");
                validate_id(&format!("{here}.aspect_id"), &a.info.id)?;
                if !seen.insert(a.info.id.clone()) {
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
        let fusion = self.config.fusion;
        let built: Vec<(LandmarkRow, Vec<AspectRow>)> = blocking(move || {
            use rayon::prelude::*;
            fresh
                .into_par_iter()
                .map(|l| {
                    let descriptor = fuse_aspect_rows(&l.aspects, &fusion)?;
                    let landmark = LandmarkRow {
                        id: l.id,
                        label: l.label,
                        position: l.position,
                        map_aligned: l.map_aligned,
                        version: 1,
                        aspect_count: l.aspects.len() as i64,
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
                            Err(e) => return Err(e.into()),
                        }
                    }
                    events
                }
                Err(e) => return Err(e.into()),
            };
            let written: Vec<(LandmarkRow, Vec<AspectMeta>)> = batch
                .iter()
                .filter(|(l, _)| events.iter().any(|e| e.landmark_id == l.id))
                .map(|(l, rows)| (l.clone(), rows.iter().map(|r| meta_of(&r.info)).collect()))
                .collect();
            let mut index = self.index.clone().write_owned().await;
            let ids = blocking(move || {
                use rayon::prelude::*;
                let prepared: Vec<Prepared> = written
                    .par_iter()
                    .map(|(l, _)| Prepared::new(&l.descriptor))
                    .collect();
                let mut ids = Vec::with_capacity(written.len());
                for ((l, meta), p) in written.iter().zip(prepared) {
                    index.insert(l, meta, p);
                    ids.push(l.id.clone());
                }
                Ok(ids)
            })
            .await?;
            report.imported.extend(ids);
            for e in events {
                let _ = self.events.send(e);
            }
        }
        Ok(report)
    }
}

/// Outcome of a write: committed (with its event), or answered from the
/// idempotency record of an earlier identical request.
enum Written {
    Done(IngestResult, LandmarkEvent),
    Replayed(IngestResult),
}

use index::IndexEntry;

/// Cut a `limit + 1` fetch into a page and the cursor of the next one.
fn paged<T>(mut items: Vec<T>, limit: u32, key: impl Fn(&T) -> String) -> Page<T> {
    let more = items.len() > limit as usize;
    items.truncate(limit as usize);
    let next_cursor = if more { items.last().map(key) } else { None };
    Page { items, next_cursor }
}
