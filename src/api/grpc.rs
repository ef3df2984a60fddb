//! The gRPC adapter: decode, one registry call, encode.

use std::future::Future;
use std::pin::Pin;
use std::sync::Arc;

use futures_util::{Stream, StreamExt};
use tonic::{Request, Response, Status, Streaming};

use super::convert::{self, non_empty};
use super::error::{to_status, to_stream_error};
use super::metrics::{observe, Transport};
use crate::api::feed::FeedItem;
use crate::auth::{Authenticator, Operation, Principal};
use crate::registry::{
    AddAspectRequest, CompareRequest, CreateLandmarkRequest, IngestFrameRequest, Probe, Registry,
    RegistryError,
};
use crate::wire::pb::landmark_registry_server::LandmarkRegistry;
use crate::wire::{pb, spatiogram_from_pb, spatiogram_to_pb};

pub struct GrpcApi {
    registry: Arc<Registry>,
    /// For the feeds: they end when their caller's key stops working.
    auth: Arc<Authenticator>,
}

impl GrpcApi {
    pub fn new(registry: Arc<Registry>, auth: Arc<Authenticator>) -> Self {
        Self { registry, auth }
    }
}

/// The caller that the authentication layer attached to a request (anonymous if
/// none: authorisation then refuses).
fn caller<T>(req: &Request<T>) -> Principal {
    req.extensions()
        .get::<Principal>()
        .cloned()
        .unwrap_or_else(Principal::anonymous)
}

/// The one place gRPC authorises: `work` runs if `caller`'s role allows
/// `operation`; either way the call is counted and timed with its outcome.
pub(super) async fn call<T>(
    operation: Operation,
    caller: &Principal,
    work: impl Future<Output = Result<T, RegistryError>>,
) -> Result<T, RegistryError> {
    observe(Transport::Grpc, operation, async {
        caller.authorize(operation)?;
        work.await
    })
    .await
}

/// A unary method as `operation`: the caller and the message go to `work` (run
/// only once authorised), its error to the status of the one error mapping.
pub(super) async fn unary<M, T, Fut>(
    operation: Operation,
    req: Request<M>,
    work: impl FnOnce(Principal, M) -> Fut,
) -> Result<Response<T>, Status>
where
    Fut: Future<Output = Result<T, RegistryError>>,
{
    let caller = caller(&req);
    let work = work(caller.clone(), req.into_inner());
    call(operation, &caller, work)
        .await
        .map(Response::new)
        .map_err(to_status)
}

fn required_spatiogram(
    field: &str,
    s: Option<&pb::Spatiogram>,
) -> Result<crate::spatiogram::Spatiogram, RegistryError> {
    let s = s.ok_or_else(|| RegistryError::invalid(field, "is required"))?;
    Ok(spatiogram_from_pb(field, s)?)
}

fn ingest_request(
    r: pb::IngestFrameRequest,
    caller: &Principal,
) -> Result<IngestFrameRequest, RegistryError> {
    let frame = convert::frame(
        r.frame
            .ok_or_else(|| RegistryError::invalid("frame", "is required"))?,
    )?;
    Ok(IngestFrameRequest {
        frame,
        provenance: caller.claim(convert::provenance(r.provenance.as_ref()))?,
        mode: non_empty(&r.mode),
        landmark_id: non_empty(&r.landmark_id),
        label: non_empty(&r.label),
        view_yaw_deg: r.view_yaw_deg,
        observation_id: non_empty(&r.observation_id),
    })
}

type EventStream = Pin<Box<dyn Stream<Item = Result<pb::LandmarkEvent, Status>> + Send>>;

#[tonic::async_trait]
impl LandmarkRegistry for GrpcApi {
    async fn build_spatiogram(
        &self,
        req: Request<pb::BuildSpatiogramRequest>,
    ) -> Result<Response<pb::BuildSpatiogramResponse>, Status> {
        unary(Operation::BuildSpatiogram, req, |_, r| async move {
            let frame = r
                .frame
                .ok_or_else(|| RegistryError::invalid("frame", "is required"))?;
            let (s, _, warnings) = self
                .registry
                .build_spatiogram(convert::frame(frame)?)
                .await?;
            Ok(convert::built(&s, &warnings))
        })
        .await
    }

    async fn ingest_frame(
        &self,
        req: Request<pb::IngestFrameRequest>,
    ) -> Result<Response<pb::IngestFrameResponse>, Status> {
        unary(Operation::IngestFrame, req, |caller, r| async move {
            let request = ingest_request(r, &caller)?;
            let result = self.registry.ingest_frame(request).await?;
            Ok(convert::ingest_result(&result))
        })
        .await
    }

    async fn ingest_frames(
        &self,
        req: Request<Streaming<pb::IngestFrameRequest>>,
    ) -> Result<Response<pb::IngestFramesResponse>, Status> {
        let caller = caller(&req);
        let mut stream = req.into_inner();
        let mut results = Vec::new();
        while let Some(next) = stream.next().await {
            let message = next?;
            // each frame is an ingest_frame call of its own, answered in the results
            let outcome = call(Operation::IngestFrame, &caller, async {
                self.registry
                    .ingest_frame(ingest_request(message, &caller)?)
                    .await
            })
            .await;
            results.push(pb::IngestFrameResult {
                outcome: Some(match outcome {
                    Ok(r) => pb::ingest_frame_result::Outcome::Ok(convert::ingest_result(&r)),
                    Err(e) => pb::ingest_frame_result::Outcome::Error(to_stream_error(e)),
                }),
            });
        }
        Ok(Response::new(pb::IngestFramesResponse { results }))
    }

    async fn create_landmark(
        &self,
        req: Request<pb::CreateLandmarkRequest>,
    ) -> Result<Response<pb::CreateLandmarkResponse>, Status> {
        unary(Operation::CreateLandmark, req, |caller, r| async move {
            let result = self
                .registry
                .create_landmark(CreateLandmarkRequest {
                    label: non_empty(&r.label),
                    spatiogram: required_spatiogram("spatiogram", r.spatiogram.as_ref())?,
                    provenance: caller.claim(convert::provenance(r.provenance.as_ref()))?,
                    view_yaw_deg: r.view_yaw_deg,
                    observation_id: non_empty(&r.observation_id),
                })
                .await?;
            Ok(convert::created(&result))
        })
        .await
    }

    async fn add_aspect(
        &self,
        req: Request<pb::AddAspectRequest>,
    ) -> Result<Response<pb::AddAspectResponse>, Status> {
        unary(Operation::AddAspect, req, |caller, r| async move {
            let result = self
                .registry
                .add_aspect(AddAspectRequest {
                    landmark_id: r.landmark_id,
                    spatiogram: required_spatiogram("spatiogram", r.spatiogram.as_ref())?,
                    provenance: caller.claim(convert::provenance(r.provenance.as_ref()))?,
                    view_yaw_deg: r.view_yaw_deg,
                    observation_id: non_empty(&r.observation_id),
                })
                .await?;
            Ok(convert::added(&result))
        })
        .await
    }

    async fn query(
        &self,
        req: Request<pb::QueryRequest>,
    ) -> Result<Response<pb::QueryResponse>, Status> {
        unary(Operation::Query, req, |_, mut r| async move {
            use pb::query_request::Probe as P;
            let probe = match r.probe.take() {
                Some(P::Spatiogram(s)) => Probe::Spatiogram(spatiogram_from_pb("spatiogram", &s)?),
                Some(P::Frame(f)) => Probe::Frame(Box::new(convert::frame(f)?)),
                None => {
                    return Err(RegistryError::invalid(
                        "probe",
                        "a spatiogram or a frame is required",
                    ))
                }
            };
            let result = self
                .registry
                .query(convert::query_request(probe, &r))
                .await?;
            Ok(convert::query_result(&result))
        })
        .await
    }

    async fn compare(
        &self,
        req: Request<pb::CompareRequest>,
    ) -> Result<Response<pb::CompareResponse>, Status> {
        unary(Operation::Compare, req, |_, r| async move {
            let result = self
                .registry
                .compare(CompareRequest {
                    a: convert::spatiogram_ref("a", r.a)?,
                    b: convert::spatiogram_ref("b", r.b)?,
                    estimate_yaw: r.estimate_yaw,
                })
                .await?;
            Ok(convert::compared(&result))
        })
        .await
    }

    async fn get_landmark(
        &self,
        req: Request<pb::GetLandmarkRequest>,
    ) -> Result<Response<pb::Landmark>, Status> {
        unary(Operation::GetLandmark, req, |_, r| async move {
            let d = self.registry.get_landmark(&r.landmark_id).await?;
            Ok(convert::landmark(&d))
        })
        .await
    }

    async fn list_landmarks(
        &self,
        req: Request<pb::ListLandmarksRequest>,
    ) -> Result<Response<pb::ListLandmarksResponse>, Status> {
        unary(Operation::ListLandmarks, req, |_, r| async move {
            let page = self
                .registry
                .list_landmarks(convert::list_request(r))
                .await?;
            Ok(pb::ListLandmarksResponse {
                landmarks: page.items.iter().map(convert::summary).collect(),
                next_cursor: page.next_cursor.unwrap_or_default(),
            })
        })
        .await
    }

    async fn list_aspects(
        &self,
        req: Request<pb::ListAspectsRequest>,
    ) -> Result<Response<pb::ListAspectsResponse>, Status> {
        unary(Operation::ListAspects, req, |_, r| async move {
            let page = self
                .registry
                .list_aspects(
                    &r.landmark_id,
                    (r.limit != 0).then_some(r.limit),
                    non_empty(&r.cursor),
                )
                .await?;
            Ok(pb::ListAspectsResponse {
                aspects: page.items.iter().map(convert::aspect).collect(),
                next_cursor: page.next_cursor.unwrap_or_default(),
            })
        })
        .await
    }

    async fn register_sensor(
        &self,
        req: Request<pb::RegisterSensorRequest>,
    ) -> Result<Response<pb::Sensor>, Status> {
        unary(Operation::RegisterSensor, req, |caller, r| async move {
            let r = convert::register_sensor(r, &caller)?;
            let sensor = self.registry.register_sensor(r).await?;
            Ok(convert::sensor(&sensor))
        })
        .await
    }

    async fn get_sensor(
        &self,
        req: Request<pb::GetSensorRequest>,
    ) -> Result<Response<pb::Sensor>, Status> {
        unary(Operation::GetSensor, req, |_, r| async move {
            let sensor = self.registry.get_sensor(&r.sensor_id).await?;
            Ok(convert::sensor(&sensor))
        })
        .await
    }

    async fn list_sensors(
        &self,
        req: Request<pb::ListSensorsRequest>,
    ) -> Result<Response<pb::ListSensorsResponse>, Status> {
        unary(Operation::ListSensors, req, |_, r| async move {
            let page = self
                .registry
                .list_sensors((r.limit != 0).then_some(r.limit), non_empty(&r.cursor))
                .await?;
            Ok(pb::ListSensorsResponse {
                sensors: page.items.iter().map(convert::sensor).collect(),
                next_cursor: page.next_cursor.unwrap_or_default(),
            })
        })
        .await
    }

    async fn get_aspect(
        &self,
        req: Request<pb::GetAspectRequest>,
    ) -> Result<Response<pb::Aspect>, Status> {
        unary(Operation::GetAspect, req, |_, r| async move {
            let a = self
                .registry
                .get_aspect(&r.landmark_id, &r.aspect_id)
                .await?;
            Ok(pb::Aspect {
                spatiogram: Some(spatiogram_to_pb(&a.spatiogram)),
                ..convert::aspect(&a.info)
            })
        })
        .await
    }

    async fn delete_landmark(
        &self,
        req: Request<pb::DeleteLandmarkRequest>,
    ) -> Result<Response<pb::DeleteLandmarkResponse>, Status> {
        unary(Operation::DeleteLandmark, req, |_, r| async move {
            self.registry.delete_landmark(&r.landmark_id).await?;
            Ok(pb::DeleteLandmarkResponse {
                landmark_id: r.landmark_id,
            })
        })
        .await
    }

    type WatchLandmarksStream = EventStream;

    async fn watch_landmarks(
        &self,
        req: Request<pb::WatchLandmarksRequest>,
    ) -> Result<Response<EventStream>, Status> {
        let caller = caller(&req);
        // counted when the feed starts, as REST counts its response
        let after = call(Operation::WatchLandmarks, &caller, async {
            req.get_ref()
                .after
                .map(|a| {
                    i64::try_from(a)
                        .map_err(|_| RegistryError::invalid("after", "is not a sequence number"))
                })
                .transpose()
        })
        .await
        .map_err(to_status)?;
        let stream = crate::api::feed::feed(&self.registry, &self.auth, &caller, after).map(
            |item| match item {
                FeedItem::Event(event) => Ok(convert::event(&event)),
                FeedItem::Lagged(n) => Err(Status::resource_exhausted(format!(
                    "watcher fell {n} events behind; resubscribe and re-read the listing"
                ))),
                FeedItem::Ended(refused) => Err(to_status(refused)),
            },
        );
        Ok(Response::new(Box::pin(stream)))
    }
}
