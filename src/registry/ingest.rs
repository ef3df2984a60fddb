//! The write path: frames and prebuilt spatiograms become aspects, created as new
//! landmarks or fused into existing ones, idempotently (observation ids).

use crate::domain::{self, AspectInfo, AspectSource, LandmarkEvent, Provenance, YawSource};
use crate::spatiogram::{Prepared, Spatiogram, YawSearch};
use crate::store::{AspectMeta, AspectRow, LandmarkRow, ObservationRow, StoreError};
use crate::vision::{PointReport, Warning};

use super::error::{RegistryError, Result};
use super::fingerprint::Fingerprint;
use super::geometry::{azimuth_from_map, locate};
use super::index::{compile, screen_params, Compiled};
use super::types::*;
use super::validate::{validate_id, validate_label, validate_provenance, validate_yaw};
use super::{blocking, fuse_aspect_rows, meta_of, Registry};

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
    /// The origin is on the landmark's axis (the frame gave it).
    anchored: bool,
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

/// Outcome of a write: committed (with its event), or answered from the
/// idempotency record of an earlier identical request.
enum Written {
    Done(IngestResult, LandmarkEvent),
    Replayed(IngestResult),
    /// The landmark changed between reading and committing (another process
    /// wrote to a shared database): read it again and redo the fusion.
    Stale,
}

/// Fusions into one landmark retried after losing a race to another process.
const FUSE_ATTEMPTS: usize = 8;

pub(super) fn new_id() -> String {
    uuid::Uuid::now_v7().to_string()
}

impl Registry {
    /// Frame in, spatiogram out (with what the pipeline kept and any warning);
    /// nothing is stored.
    pub async fn build_spatiogram(
        &self,
        frame: Frame,
    ) -> Result<(Spatiogram, PointReport, Vec<Warning>)> {
        let (processed, _room) = self.frame_spatiogram(frame, None).await?;
        Ok((processed.spatiogram, processed.report, processed.warnings))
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
        let observation = self
            .observation_for(&provenance, req.observation_id.as_deref(), || {
                Fingerprint::new("frame")
                    .frame(&req.frame)
                    .provenance(&req.provenance)
                    .str(req.mode.as_deref())
                    .str(req.landmark_id.as_deref())
                    .str(req.label.as_deref())
                    .num(req.view_yaw_deg)
                    .finish()
            })
            .await?;
        let observation = match observation {
            Ok(obs) => obs,
            Err(done) => return Ok(done),
        };
        let (processed, _room) = self
            .frame_spatiogram(req.frame, Some(&provenance.sensor_id))
            .await?;
        let aspect = NewAspect {
            spatiogram: processed.spatiogram,
            source: AspectSource::Frame,
            provenance,
            origin_camera: Some(processed.origin_camera),
            anchored: processed.anchored,
            pitch_rad: processed.pitch_rad,
        };
        let mut result = self.ingest(aspect, target, view_yaw, observation).await?;
        result.warnings = processed.warnings;
        Ok(result)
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
            anchored: false,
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
            warnings: Vec::new(),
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
                self.publish(event);
                Ok(result)
            }
            Written::Replayed(result) => Ok(result),
            Written::Stale => Err(RegistryError::Unavailable(format!(
                "the landmark kept changing under this fusion ({FUSE_ATTEMPTS} attempts); retry"
            ))),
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
            (StoreError::VersionConflict(_), _) => Ok(Written::Stale),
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
                anchored: aspect.anchored,
            },
            spatiogram: aspect.spatiogram.clone(),
        }
    }

    /// The entry of `rows` and its index form, both computed off the runtime
    /// before any lock is taken.
    pub(super) async fn fuse_rows(
        &self,
        rows: Vec<AspectRow>,
    ) -> Result<(Spatiogram, Compiled, Vec<AspectRow>)> {
        let params = self.config.fusion;
        let screen = screen_params();
        blocking(move || {
            let descriptor = fuse_aspect_rows(&rows, &params)?;
            let compiled = compile(&descriptor, &screen);
            Ok((descriptor, compiled, rows))
        })
        .await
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
        let (descriptor, compiled, mut rows) = self.fuse_rows(vec![row]).await?;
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
            warnings: Vec::new(),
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
        self.reindex(&landmark, &meta, compiled).await;
        Ok(Written::Done(result, event))
    }

    async fn fuse_into(
        &self,
        landmark_id: &str,
        aspect: &NewAspect,
        view_yaw_deg: Option<f64>,
        obs: Option<&Observation>,
    ) -> Result<Written> {
        for _ in 1..FUSE_ATTEMPTS {
            match self
                .fuse_once(landmark_id, aspect, view_yaw_deg, obs)
                .await?
            {
                Written::Stale => continue,
                done => return Ok(done),
            }
        }
        self.fuse_once(landmark_id, aspect, view_yaw_deg, obs).await
    }

    /// One attempt of [`Registry::fuse_into`], on the landmark as read now.
    async fn fuse_once(
        &self,
        landmark_id: &str,
        aspect: &NewAspect,
        view_yaw_deg: Option<f64>,
        obs: Option<&Observation>,
    ) -> Result<Written> {
        validate_id("landmark_id", landmark_id)?;
        let lock = self.landmark_lock(landmark_id);
        let _guard = lock.lock().await;
        let current = self.stored_landmark("landmark_id", landmark_id).await?;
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
        let (descriptor, compiled, rows) = self.fuse_rows(rows).await?;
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
            warnings: Vec::new(),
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
        self.reindex(&landmark, &meta, compiled).await;
        Ok(Written::Done(result, event))
    }
}
