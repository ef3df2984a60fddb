//! The gRPC adapter: decode, one registry call, encode.

use std::pin::Pin;
use std::sync::Arc;

use futures_util::{Stream, StreamExt};
use tonic::{Request, Response, Status, Streaming};

use super::convert::{self, non_empty};
use super::error::{to_status, to_stream_error};
use super::metrics::{caller, observe, Transport};
use crate::api::feed::FeedItem;
use crate::auth::{Authenticator, Principal};
use crate::registry::{
    AddAspectRequest, CompareRequest, CreateLandmarkRequest, IngestFrameRequest, Probe,
    QueryRequest, Registry, RegistryError, SpatiogramRef,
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
        provenance: caller.claim(convert::provenance(
            &r.robot_id,
            &r.sensor_id,
            r.pose.as_ref(),
            &r.captured_at,
        ))?,
        mode: non_empty(&r.mode),
        landmark_id: non_empty(&r.landmark_id),
        label: non_empty(&r.label),
        view_yaw_deg: r.view_yaw_deg,
        observation_id: non_empty(&r.observation_id),
    })
}

fn spatiogram_ref(
    field: &str,
    r: Option<pb::SpatiogramRef>,
) -> Result<SpatiogramRef, RegistryError> {
    use pb::spatiogram_ref::Target;
    match r.and_then(|r| r.target) {
        Some(Target::Spatiogram(s)) => Ok(SpatiogramRef::Spatiogram(spatiogram_from_pb(
            &format!("{field}.spatiogram"),
            &s,
        )?)),
        Some(Target::LandmarkId(id)) => Ok(SpatiogramRef::Landmark(id)),
        None => Err(RegistryError::invalid(
            field,
            "a spatiogram or a landmark_id is required",
        )),
    }
}

type EventStream = Pin<Box<dyn Stream<Item = Result<pb::LandmarkEvent, Status>> + Send>>;

#[tonic::async_trait]
impl LandmarkRegistry for GrpcApi {
    async fn build_spatiogram(
        &self,
        req: Request<pb::BuildSpatiogramRequest>,
    ) -> Result<Response<pb::Spatiogram>, Status> {
        let caller = caller(&req);
        observe(Transport::Grpc, "build_spatiogram", &caller, async {
            let frame = req
                .into_inner()
                .frame
                .ok_or_else(|| RegistryError::invalid("frame", "is required"))?;
            let (s, _, warnings) = self
                .registry
                .build_spatiogram(convert::frame(frame)?)
                .await?;
            // The response is the spatiogram itself: warnings travel as metadata.
            let mut response = Response::new(spatiogram_to_pb(&s));
            if !warnings.is_empty() {
                let text: Vec<String> = warnings
                    .iter()
                    .map(|w| format!("{}: {}", w.field, w.message))
                    .collect();
                if let Ok(v) = tonic::metadata::MetadataValue::try_from(text.join("; ")) {
                    response.metadata_mut().insert("x-landmark-warnings", v);
                }
            }
            Ok(response)
        })
        .await
        .map_err(to_status)
    }

    async fn ingest_frame(
        &self,
        req: Request<pb::IngestFrameRequest>,
    ) -> Result<Response<pb::IngestFrameResponse>, Status> {
        let caller = caller(&req);
        observe(Transport::Grpc, "ingest_frame", &caller, async {
            let result = self
                .registry
                .ingest_frame(ingest_request(req.into_inner(), &caller)?)
                .await?;
            Ok(Response::new(convert::ingest_result(&result)))
        })
        .await
        .map_err(to_status)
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
            let outcome = observe(Transport::Grpc, "ingest_frame", &caller, async {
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
        let caller = caller(&req);
        observe(Transport::Grpc, "create_landmark", &caller, async {
            let r = req.into_inner();
            let result = self
                .registry
                .create_landmark(CreateLandmarkRequest {
                    label: non_empty(&r.label),
                    spatiogram: required_spatiogram("spatiogram", r.spatiogram.as_ref())?,
                    provenance: caller.claim(convert::provenance(
                        &r.robot_id,
                        &r.sensor_id,
                        r.pose.as_ref(),
                        &r.captured_at,
                    ))?,
                    view_yaw_deg: r.view_yaw_deg,
                    observation_id: non_empty(&r.observation_id),
                })
                .await?;
            Ok(Response::new(pb::CreateLandmarkResponse {
                landmark_id: result.landmark_id,
                aspect_id: result.aspect_id,
            }))
        })
        .await
        .map_err(to_status)
    }

    async fn add_aspect(
        &self,
        req: Request<pb::AddAspectRequest>,
    ) -> Result<Response<pb::AddAspectResponse>, Status> {
        let caller = caller(&req);
        observe(Transport::Grpc, "add_aspect", &caller, async {
            let r = req.into_inner();
            let result = self
                .registry
                .add_aspect(AddAspectRequest {
                    landmark_id: r.landmark_id.clone(),
                    spatiogram: required_spatiogram("spatiogram", r.spatiogram.as_ref())?,
                    provenance: caller.claim(convert::provenance(
                        &r.robot_id,
                        &r.sensor_id,
                        r.pose.as_ref(),
                        &r.captured_at,
                    ))?,
                    view_yaw_deg: r.view_yaw_deg,
                    observation_id: non_empty(&r.observation_id),
                })
                .await?;
            Ok(Response::new(pb::AddAspectResponse {
                landmark_id: result.landmark_id,
                aspect_id: result.aspect_id,
                view_yaw_deg: result.view_yaw_deg,
                yaw_source: result.yaw_source.as_str().to_string(),
            }))
        })
        .await
        .map_err(to_status)
    }

    async fn query(
        &self,
        req: Request<pb::QueryRequest>,
    ) -> Result<Response<pb::QueryResponse>, Status> {
        let caller = caller(&req);
        observe(Transport::Grpc, "query", &caller, async {
            use pb::query_request::Probe as P;
            let r = req.into_inner();
            let probe = match r.probe {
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
                .query(QueryRequest {
                    probe,
                    k: (r.k != 0).then_some(r.k),
                    estimate_yaw: r.estimate_yaw,
                    measure: non_empty(&r.measure),
                    filter: convert::filter(r.filter.as_ref()),
                    origin_search: r.origin_search,
                    min_similarity: r.min_similarity,
                    exact: r.exact,
                })
                .await?;
            Ok(Response::new(pb::QueryResponse {
                matches: result.matches.iter().map(convert::matched).collect(),
                measure: result.measure.as_str().to_string(),
                warnings: convert::warnings(&result.warnings),
                exact: result.exact,
            }))
        })
        .await
        .map_err(to_status)
    }

    async fn compare(
        &self,
        req: Request<pb::CompareRequest>,
    ) -> Result<Response<pb::CompareResponse>, Status> {
        let caller = caller(&req);
        observe(Transport::Grpc, "compare", &caller, async {
            let r = req.into_inner();
            let result = self
                .registry
                .compare(CompareRequest {
                    a: spatiogram_ref("a", r.a)?,
                    b: spatiogram_ref("b", r.b)?,
                    estimate_yaw: r.estimate_yaw,
                })
                .await?;
            Ok(Response::new(pb::CompareResponse {
                similarity: result.similarity,
                normalized_similarity: result.normalized_similarity,
                colour_weighted_similarity: result.colour_weighted_similarity,
                yaw_deg: result.yaw_deg,
                measure: result.measure.as_str().into(),
                curve: result
                    .curve
                    .iter()
                    .map(|&(yaw_deg, similarity)| pb::CurvePoint {
                        yaw_deg,
                        similarity,
                    })
                    .collect(),
            }))
        })
        .await
        .map_err(to_status)
    }

    async fn get_landmark(
        &self,
        req: Request<pb::GetLandmarkRequest>,
    ) -> Result<Response<pb::Landmark>, Status> {
        let caller = caller(&req);
        observe(Transport::Grpc, "get_landmark", &caller, async {
            let d = self
                .registry
                .get_landmark(&req.into_inner().landmark_id)
                .await?;
            Ok(Response::new(convert::landmark(&d)))
        })
        .await
        .map_err(to_status)
    }

    async fn list_landmarks(
        &self,
        req: Request<pb::ListLandmarksRequest>,
    ) -> Result<Response<pb::ListLandmarksResponse>, Status> {
        let caller = caller(&req);
        observe(Transport::Grpc, "list_landmarks", &caller, async {
            let page = self
                .registry
                .list_landmarks(convert::list_request(req.into_inner()))
                .await?;
            Ok(Response::new(pb::ListLandmarksResponse {
                landmarks: page.items.iter().map(convert::summary).collect(),
                next_cursor: page.next_cursor.unwrap_or_default(),
            }))
        })
        .await
        .map_err(to_status)
    }

    async fn list_aspects(
        &self,
        req: Request<pb::ListAspectsRequest>,
    ) -> Result<Response<pb::ListAspectsResponse>, Status> {
        let caller = caller(&req);
        observe(Transport::Grpc, "list_aspects", &caller, async {
            let r = req.into_inner();
            let page = self
                .registry
                .list_aspects(
                    &r.landmark_id,
                    (r.limit != 0).then_some(r.limit),
                    non_empty(&r.cursor),
                )
                .await?;
            Ok(Response::new(pb::ListAspectsResponse {
                aspects: page.items.iter().map(convert::aspect).collect(),
                next_cursor: page.next_cursor.unwrap_or_default(),
            }))
        })
        .await
        .map_err(to_status)
    }

    async fn register_sensor(
        &self,
        req: Request<pb::RegisterSensorRequest>,
    ) -> Result<Response<pb::Sensor>, Status> {
        let caller = caller(&req);
        observe(Transport::Grpc, "register_sensor", &caller, async {
            let r = convert::register_sensor(req.into_inner(), &caller)?;
            let sensor = self.registry.register_sensor(r).await?;
            Ok(Response::new(convert::sensor(&sensor)))
        })
        .await
        .map_err(to_status)
    }

    async fn get_sensor(
        &self,
        req: Request<pb::GetSensorRequest>,
    ) -> Result<Response<pb::Sensor>, Status> {
        let caller = caller(&req);
        observe(Transport::Grpc, "get_sensor", &caller, async {
            let sensor = self
                .registry
                .get_sensor(&req.into_inner().sensor_id)
                .await?;
            Ok(Response::new(convert::sensor(&sensor)))
        })
        .await
        .map_err(to_status)
    }

    async fn list_sensors(
        &self,
        req: Request<pb::ListSensorsRequest>,
    ) -> Result<Response<pb::ListSensorsResponse>, Status> {
        let caller = caller(&req);
        observe(Transport::Grpc, "list_sensors", &caller, async {
            let r = req.into_inner();
            let page = self
                .registry
                .list_sensors((r.limit != 0).then_some(r.limit), non_empty(&r.cursor))
                .await?;
            Ok(Response::new(pb::ListSensorsResponse {
                sensors: page.items.iter().map(convert::sensor).collect(),
                next_cursor: page.next_cursor.unwrap_or_default(),
            }))
        })
        .await
        .map_err(to_status)
    }

    async fn get_aspect(
        &self,
        req: Request<pb::GetAspectRequest>,
    ) -> Result<Response<pb::Aspect>, Status> {
        let caller = caller(&req);
        observe(Transport::Grpc, "get_aspect", &caller, async {
            let r = req.into_inner();
            let a = self
                .registry
                .get_aspect(&r.landmark_id, &r.aspect_id)
                .await?;
            Ok(Response::new(pb::Aspect {
                spatiogram: Some(spatiogram_to_pb(&a.spatiogram)),
                ..convert::aspect(&a.info)
            }))
        })
        .await
        .map_err(to_status)
    }

    async fn delete_landmark(
        &self,
        req: Request<pb::DeleteLandmarkRequest>,
    ) -> Result<Response<pb::DeleteLandmarkResponse>, Status> {
        let caller = caller(&req);
        observe(Transport::Grpc, "delete_landmark", &caller, async {
            let id = req.into_inner().landmark_id;
            self.registry.delete_landmark(&id).await?;
            Ok(Response::new(pb::DeleteLandmarkResponse {
                landmark_id: id,
            }))
        })
        .await
        .map_err(to_status)
    }

    type WatchLandmarksStream = EventStream;

    async fn watch_landmarks(
        &self,
        req: Request<pb::WatchLandmarksRequest>,
    ) -> Result<Response<EventStream>, Status> {
        let caller = caller(&req);
        caller.authorize("watch_landmarks").map_err(to_status)?;
        let after = req
            .get_ref()
            .after
            .map(|a| {
                i64::try_from(a)
                    .map_err(|_| RegistryError::invalid("after", "is not a sequence number"))
            })
            .transpose()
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
