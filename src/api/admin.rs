//! The gRPC admin service: rebuild, backup, export, import.

use std::sync::Arc;

use tonic::{Request, Response, Status};

use super::error::to_status;
use super::http::extract::parse_json;
use super::metrics::{observe, Transport};
use crate::domain;
use crate::registry::Registry;
use crate::wire::json::ExportDocument;
use crate::wire::pb::landmark_admin_server::LandmarkAdmin;
use crate::wire::{pb, spatiogram_to_pb};

pub struct AdminApi {
    registry: Arc<Registry>,
}

impl AdminApi {
    pub fn new(registry: Arc<Registry>) -> Self {
        Self { registry }
    }
}

#[tonic::async_trait]
impl LandmarkAdmin for AdminApi {
    async fn rebuild_landmark(
        &self,
        req: Request<pb::RebuildLandmarkRequest>,
    ) -> Result<Response<pb::Landmark>, Status> {
        observe(Transport::Grpc, "rebuild_landmark", async {
            let d = self.registry.rebuild(&req.into_inner().landmark_id).await?;
            Ok(Response::new(pb::Landmark {
                landmark_id: d.summary.landmark_id,
                label: d.summary.label,
                aspects: d.summary.aspects,
                updated_at: domain::format_time(d.summary.updated_at_ms),
                spatiogram: Some(spatiogram_to_pb(&d.spatiogram)),
            }))
        })
        .await
        .map_err(to_status)
    }

    async fn backup(
        &self,
        req: Request<pb::BackupRequest>,
    ) -> Result<Response<pb::BackupResponse>, Status> {
        observe(Transport::Grpc, "backup", async {
            let path = self.registry.backup_named(&req.into_inner().name).await?;
            Ok(Response::new(pb::BackupResponse {
                path: path.display().to_string(),
            }))
        })
        .await
        .map_err(to_status)
    }

    async fn export(
        &self,
        _req: Request<pb::ExportRequest>,
    ) -> Result<Response<pb::ExportResponse>, Status> {
        observe(Transport::Grpc, "export", async {
            let doc = self.registry.export().await?;
            let document_json =
                serde_json::to_string(&doc).map_err(crate::registry::RegistryError::internal)?;
            Ok(Response::new(pb::ExportResponse { document_json }))
        })
        .await
        .map_err(to_status)
    }

    async fn import(
        &self,
        req: Request<pb::ImportRequest>,
    ) -> Result<Response<pb::ImportResponse>, Status> {
        observe(Transport::Grpc, "import", async {
            let doc: ExportDocument =
                parse_json("document_json", req.into_inner().document_json.as_bytes())?;
            let report = self.registry.import(doc).await?;
            Ok(Response::new(pb::ImportResponse {
                imported: report.imported,
                skipped_existing: report.skipped_existing,
            }))
        })
        .await
        .map_err(to_status)
    }
}
