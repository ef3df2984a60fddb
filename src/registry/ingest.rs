//! The write path: frames and prebuilt spatiograms become aspects, created as new
//! landmarks or fused into existing ones, idempotently (observation ids).

use crate::domain::{
    self, AspectInfo, AspectSource, EventKind, LandmarkEvent, Placement, Provenance, YawSource,
};
use crate::spatiogram::Spatiogram;
use crate::store::{AspectRow, Changes, LandmarkRow, NewEvent, ObservationRow, StoreError};
use crate::vision::{PointReport, Warning};

use super::error::{RegistryError, Result};
use super::fingerprint::Fingerprint;
use super::fusion::{rebuild_all, Entry};
use super::geometry::{azimuth_from_map, locate};
use super::index::{compile, screen_params, Compiled};
use super::query::Estimate;
use super::types::*;
use super::validate::{validate_id, validate_label, validate_provenance, validate_yaw};
use super::{blocking, meta_of, Registry};

/// What a write wants to do with its aspect.
enum Target {
    Create { label: String },
    Fuse { landmark_id: String },
    Auto { label: String },
}

/// An aspect ready to be stored, before its yaw is known.
pub(super) struct NewAspect {
    pub spatiogram: Spatiogram,
    pub source: AspectSource,
    pub provenance: Provenance,
    /// Landmark centre in the camera frame (frames only), to locate it on the map.
    pub origin_camera: Option<[f64; 3]>,
    /// The origin is on the landmark's axis (the frame gave it).
    pub anchored: bool,
    pub pitch_rad: f64,
    /// `mode: auto`: why it went where it went (set once decided).
    pub join_reason: Option<String>,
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
    Done(IngestResult, Vec<LandmarkEvent>),
    Replayed(IngestResult),
    /// The landmark changed between reading and committing (another process
    /// wrote to a shared database): read it again and redo the fusion.
    Stale,
}

/// Fusions into one landmark retried after losing a race to another process
/// (a shared database; within one process the landmark's lock orders them).
const FUSE_ATTEMPTS: usize = 64;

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
            join_reason: None,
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
            join_reason: None,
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
            replayed: true,
            view_yaw_deg: row.view_yaw_deg,
            yaw_source: row.yaw_source,
            similarity: row.similarity,
            points: row.points,
            yaw_confidence: row.yaw_confidence,
            in_entry: row.in_entry,
            decision: None,
            warnings: Vec::new(),
        }))
    }

    async fn ingest(
        &self,
        mut aspect: NewAspect,
        target: Target,
        view_yaw_deg: Option<f64>,
        observation: Option<Observation>,
    ) -> Result<IngestResult> {
        let obs = observation.as_ref();
        let outcome = match target {
            Target::Create { label } => self.create(&aspect, label, view_yaw_deg, obs).await?,
            Target::Fuse { landmark_id } => {
                self.fuse_into(&landmark_id, &aspect, view_yaw_deg, None, obs)
                    .await?
            }
            Target::Auto { label } => {
                let (decision, estimate) = self.decide(&aspect).await?;
                aspect.join_reason = Some(decision.reason.clone());
                let mut outcome = match (&decision.best, decision.joined) {
                    (Some(best), true) => {
                        match self
                            .fuse_into(&best.landmark_id, &aspect, view_yaw_deg, estimate, obs)
                            .await
                        {
                            // deleted between the search and the lock: it is a new landmark after all
                            Err(RegistryError::NotFound { .. }) => {
                                self.create(&aspect, label, view_yaw_deg, obs).await?
                            }
                            other => other?,
                        }
                    }
                    _ => self.create(&aspect, label, view_yaw_deg, obs).await?,
                };
                if let Written::Done(result, _) = &mut outcome {
                    result.decision = Some(decision);
                }
                outcome
            }
        };
        match outcome {
            Written::Done(result, events) => {
                for event in events {
                    self.publish(event);
                }
                Ok(result)
            }
            Written::Replayed(result) => Ok(result),
            Written::Stale => Err(RegistryError::Unavailable(format!(
                "the landmark kept changing under this fusion ({FUSE_ATTEMPTS} attempts); retry"
            ))),
        }
    }

    /// `mode: auto`: the best and runner-up landmark by the default query's
    /// search (within the distance gate when the frame has a map position) and
    /// whether the evidence is enough to join the best (SPEC §7); with the best's
    /// yaw estimate, which a join stores.
    async fn decide(&self, aspect: &NewAspect) -> Result<(AutoDecision, Option<Estimate>)> {
        let rule = self.config.auto_join;
        let position = match (aspect.origin_camera, aspect.provenance.pose) {
            (Some(origin), Some(pose)) => locate(&pose, origin, aspect.pitch_rad),
            _ => None,
        };
        let near = position.map(|p| ([p[0], p[1]], rule.max_distance_m));
        let found = self.auto_candidates(&aspect.spatiogram, near).await?;
        let candidate =
            |(entry, e): &(std::sync::Arc<super::index::IndexEntry>, Estimate)| AutoCandidate {
                landmark_id: entry.id.to_string(),
                label: entry.label.clone(),
                similarity: e.similarity,
                distance_m: position
                    .zip(entry.position)
                    .map(|(a, b)| (a[0] - b[0]).hypot(a[1] - b[1])),
            };
        let best = found.first().map(candidate);
        let runner_up = found.get(1).map(candidate);
        let threshold = match best.as_ref().and_then(|b| b.distance_m) {
            Some(_) => rule.threshold_near,
            None => rule.threshold,
        };
        let (joined, reason) = match (&best, &runner_up) {
            (None, _) => (
                false,
                match position {
                    Some(_) => format!(
                        "no landmark within {} m of the frame's map position, or without one",
                        rule.max_distance_m
                    ),
                    None => "no landmark to compare with".to_string(),
                },
            ),
            (Some(b), _) if b.similarity < threshold => (
                false,
                format!(
                    "the best match's similarity {:.3} is below the threshold {threshold:.3}",
                    b.similarity
                ),
            ),
            (Some(b), Some(r)) if b.similarity - r.similarity < rule.margin => (
                false,
                format!(
                    "the best match ({:.3}) beats the runner-up ({:.3}) by less than the margin {:.3}",
                    b.similarity, r.similarity, rule.margin
                ),
            ),
            (Some(b), _) => (
                true,
                format!(
                    "the best match's similarity {:.3} reaches the threshold {threshold:.3}{}",
                    b.similarity,
                    match &runner_up {
                        Some(r) => format!(" and beats the runner-up by {:.3}", b.similarity - r.similarity),
                        None => String::new(),
                    }
                ),
            ),
        };
        let estimate = found.first().map(|(_, e)| *e);
        Ok((
            AutoDecision {
                best,
                runner_up,
                threshold,
                margin: rule.margin,
                max_distance_m: position.map(|_| rule.max_distance_m),
                joined,
                reason,
            },
            estimate,
        ))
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
            in_entry: result.in_entry,
            yaw_confidence: result.yaw_confidence,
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
                placement: Placement::default(),
                join_reason: aspect.join_reason.clone(),
            },
            spatiogram: aspect.spatiogram.clone(),
        }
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
        let (descriptor, compiled, mut rows, _) = self.rebuilt(vec![row]).await?;
        let row = rows.pop().expect("one row in, one row out");
        let now = domain::now_ms();
        let landmark = LandmarkRow {
            id: landmark_id.clone(),
            label,
            position,
            map_aligned: position.is_some() && view_yaw_deg.is_none(),
            version: 1,
            aspect_count: 1,
            entry_aspects: 1,
            descriptor,
            created_at_ms: now,
            updated_at_ms: now,
        };
        let result = IngestResult {
            landmark_id,
            aspect_id: row.info.id.clone(),
            created: true,
            replayed: false,
            view_yaw_deg: yaw,
            yaw_source: source,
            similarity: None,
            points: row.info.points,
            yaw_confidence: None,
            in_entry: true,
            decision: None,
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
        self.reindex(&landmark, &[meta_of(&row.info)], compiled)
            .await;
        Ok(Written::Done(result, vec![event]))
    }

    /// The entry of a landmark's aspects (`rows`, in the order they came;
    /// [`rebuild_all`]) and its index form, computed off the runtime; the rows
    /// with their placements as rebuilt, and how many are in the entry.
    pub(super) async fn rebuilt(
        &self,
        mut rows: Vec<AspectRow>,
    ) -> Result<(Spatiogram, Compiled, Vec<AspectRow>, i64)> {
        let params = self.config.fusion;
        let screen = screen_params();
        blocking(move || {
            let (descriptor, count) = rebuild_all(&mut rows, &params)?;
            let compiled = compile(&descriptor, &screen);
            Ok((descriptor, compiled, rows, count))
        })
        .await
    }

    /// Fuse `aspect` into `landmark_id`; the server retries a fusion that lost a
    /// race with another process (a shared database), so the caller never has to.
    async fn fuse_into(
        &self,
        landmark_id: &str,
        aspect: &NewAspect,
        view_yaw_deg: Option<f64>,
        estimate: Option<Estimate>,
        obs: Option<&Observation>,
    ) -> Result<Written> {
        validate_id("landmark_id", landmark_id)?;
        for attempt in 0..FUSE_ATTEMPTS {
            match self
                .fuse_once(landmark_id, aspect, view_yaw_deg, estimate, obs)
                .await?
            {
                Written::Stale => {
                    // another process committed first: back off a little, read again
                    let pause = 5 * (1 + attempt as u64).min(20);
                    tokio::time::sleep(std::time::Duration::from_millis(pause)).await;
                }
                done => return Ok(done),
            }
        }
        Ok(Written::Stale)
    }

    /// One attempt of [`Registry::fuse_into`]. The yaw search (the costly part)
    /// runs before the landmark's lock, against the entry as indexed then; under
    /// the lock the aspect is registered and folded into the entry as stored now,
    /// at a cost bounded by the entry, not by its history.
    async fn fuse_once(
        &self,
        landmark_id: &str,
        aspect: &NewAspect,
        view_yaw_deg: Option<f64>,
        estimate: Option<Estimate>,
        obs: Option<&Observation>,
    ) -> Result<Written> {
        let known = self.known_yaw(landmark_id, aspect, view_yaw_deg).await?;
        let estimate = match (known, estimate) {
            (Some(_), _) => None,
            (None, Some(e)) => Some(e),
            (None, None) => match self
                .estimate_against(&aspect.spatiogram, landmark_id)
                .await?
            {
                Some(e) => Some(e),
                None => {
                    // not indexed, or not comparable: say which
                    let current = self.stored_landmark("landmark_id", landmark_id).await?;
                    current
                        .descriptor
                        .scheme()
                        .ensure_same(aspect.spatiogram.scheme())?;
                    return Err(RegistryError::Unavailable(format!(
                        "landmark {landmark_id:?} is not in the index yet; retry"
                    )));
                }
            },
        };
        let lock = self.landmark_lock(landmark_id);
        let _guard = lock.lock().await;
        let current = self.stored_landmark("landmark_id", landmark_id).await?;
        current
            .descriptor
            .scheme()
            .ensure_same(aspect.spatiogram.scheme())?;
        let (yaw, source) = match (known, &estimate) {
            (Some(known), _) => known,
            (None, Some(e)) => (e.yaw_deg, YawSource::Estimated),
            (None, None) => unreachable!("an unknown yaw is estimated above"),
        };
        let mut row = Self::aspect_row(aspect, landmark_id, yaw, source, obs);
        let held = estimate.is_some_and(|e| e.confidence < self.config.hold_yaw_below);
        row.info.placement.in_entry = !held;
        row.info.placement.yaw_confidence = estimate.map(|e| e.confidence);
        row.info.placement.checked_entry_aspects = current.entry_aspects;
        let mut entry = Entry::of(&current);
        let mut placed = Vec::new();
        if !held {
            self.admit(&mut entry, &mut row, &mut placed).await?;
            self.recheck_held(&mut entry, &mut placed).await?;
        }
        let compiled = {
            let (descriptor, screen) = (entry.descriptor.clone(), screen_params());
            blocking(move || Ok(compile(&descriptor, &screen))).await?
        };
        let landmark = LandmarkRow {
            version: current.version + 1,
            aspect_count: current.aspect_count + 1,
            entry_aspects: entry.count,
            descriptor: entry.descriptor,
            updated_at_ms: domain::now_ms(),
            ..current.clone()
        };
        let result = IngestResult {
            landmark_id: landmark_id.to_string(),
            aspect_id: row.info.id.clone(),
            created: false,
            replayed: false,
            view_yaw_deg: yaw,
            yaw_source: source,
            similarity: estimate.map(|e| e.similarity),
            points: row.info.points,
            yaw_confidence: estimate.map(|e| e.confidence),
            in_entry: row.info.placement.in_entry,
            decision: None,
            warnings: Vec::new(),
        };
        let robot = &aspect.provenance.robot_id;
        let obs_row = Self::observation_row(obs, robot, &result);
        let placed_refs: Vec<&AspectInfo> = placed.iter().collect();
        let changes = Changes {
            observation: obs_row.as_ref(),
            updated: vec![(&landmark, current.version)],
            new_aspects: vec![&row],
            placed: placed_refs,
            events: vec![NewEvent {
                kind: EventKind::Fused,
                landmark_id,
                aspect_id: Some(&row.info.id),
                version: landmark.version,
                at_ms: landmark.updated_at_ms,
            }],
            ..Changes::default()
        };
        let _write = self.write_lock.lock().await;
        let events = match self.store.apply(&changes).await {
            Ok(events) => events,
            Err(e) => return self.lost_race(robot, obs, e).await,
        };
        self.reindex_adding(&landmark, &[meta_of(&row.info)], compiled)
            .await;
        Ok(Written::Done(result, events))
    }
}
