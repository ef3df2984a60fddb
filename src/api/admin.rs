//! The gRPC admin service: rebuild and curation, backup, export, import, API
//! keys, whoami.

use std::sync::Arc;

use tonic::{Request, Response, Status};

use super::grpc::unary;
use crate::auth::{Authenticator, KeyInfo, NewKey, Operation};
use crate::domain;
use crate::registry::Registry;
use crate::wire::json::ExportDocument;
use crate::wire::meta::parse_json;
use crate::wire::pb;
use crate::wire::pb::landmark_admin_server::LandmarkAdmin;

pub struct AdminApi {
    registry: Arc<Registry>,
    auth: Arc<Authenticator>,
}

impl AdminApi {
    pub fn new(registry: Arc<Registry>, auth: Arc<Authenticator>) -> Self {
        Self { registry, auth }
    }
}

fn optional_time(ms: Option<i64>) -> String {
    ms.map(domain::format_time).unwrap_or_default()
}

/// A key as both the admin service and the offline CLI show it.
pub fn api_key(k: &KeyInfo) -> pb::ApiKey {
    pb::ApiKey {
        key_id: k.key_id.clone(),
        name: k.name.clone(),
        role: k.role.as_str().to_string(),
        robot_id: k.robot_id.clone().unwrap_or_default(),
        created_at: domain::format_time(k.created_at_ms),
        expires_at: optional_time(k.expires_at_ms),
        revoked_at: optional_time(k.revoked_at_ms),
    }
}

#[tonic::async_trait]
impl LandmarkAdmin for AdminApi {
    async fn rebuild_landmark(
        &self,
        req: Request<pb::RebuildLandmarkRequest>,
    ) -> Result<Response<pb::Landmark>, Status> {
        unary(Operation::RebuildLandmark, req, |_, r| async move {
            let d = self.registry.rebuild(&r.landmark_id).await?;
            Ok(super::convert::landmark(&d))
        })
        .await
    }

    async fn delete_aspect(
        &self,
        req: Request<pb::DeleteAspectRequest>,
    ) -> Result<Response<pb::CurationResponse>, Status> {
        unary(Operation::DeleteAspect, req, |_, r| async move {
            let c = self
                .registry
                .delete_aspect(&r.landmark_id, &r.aspect_id)
                .await?;
            Ok(super::convert::curated(&c))
        })
        .await
    }

    async fn move_aspect(
        &self,
        req: Request<pb::MoveAspectRequest>,
    ) -> Result<Response<pb::CurationResponse>, Status> {
        unary(Operation::MoveAspect, req, |_, r| async move {
            let to = super::convert::non_empty(&r.to_landmark_id);
            let c = self
                .registry
                .move_aspect(
                    &r.landmark_id,
                    &r.aspect_id,
                    to.as_deref(),
                    r.label.as_deref(),
                )
                .await?;
            Ok(super::convert::curated(&c))
        })
        .await
    }

    async fn merge_landmarks(
        &self,
        req: Request<pb::MergeLandmarksRequest>,
    ) -> Result<Response<pb::CurationResponse>, Status> {
        unary(Operation::MergeLandmarks, req, |_, r| async move {
            let c = self
                .registry
                .merge_landmarks(&r.landmark_id, &r.from_landmark_id)
                .await?;
            Ok(super::convert::curated(&c))
        })
        .await
    }

    async fn backup(
        &self,
        req: Request<pb::BackupRequest>,
    ) -> Result<Response<pb::BackupResponse>, Status> {
        unary(Operation::Backup, req, |_, r| async move {
            let path = self.registry.backup_named(&r.name).await?;
            Ok(pb::BackupResponse {
                path: path.display().to_string(),
            })
        })
        .await
    }

    async fn export(
        &self,
        req: Request<pb::ExportRequest>,
    ) -> Result<Response<pb::ExportResponse>, Status> {
        unary(Operation::Export, req, |_, _| async move {
            let doc = self.registry.export().await?;
            let document_json =
                serde_json::to_string(&doc).map_err(crate::registry::RegistryError::internal)?;
            Ok(pb::ExportResponse { document_json })
        })
        .await
    }

    async fn import(
        &self,
        req: Request<pb::ImportRequest>,
    ) -> Result<Response<pb::ImportResponse>, Status> {
        unary(Operation::Import, req, |_, r| async move {
            let doc: ExportDocument = parse_json("document_json", r.document_json.as_bytes())?;
            let report = self.registry.import(doc).await?;
            Ok(pb::ImportResponse {
                imported: report.imported,
                skipped_existing: report.skipped_existing,
            })
        })
        .await
    }

    async fn create_api_key(
        &self,
        req: Request<pb::CreateApiKeyRequest>,
    ) -> Result<Response<pb::CreateApiKeyResponse>, Status> {
        unary(Operation::CreateApiKey, req, |_, r| async move {
            let new = NewKey::parse(&r.name, &r.role, &r.robot_id, &r.expires_at)?;
            let (key, secret) = self.auth.create_key(new).await?;
            Ok(pb::CreateApiKeyResponse {
                key: Some(api_key(&key)),
                secret,
            })
        })
        .await
    }

    async fn list_api_keys(
        &self,
        req: Request<pb::ListApiKeysRequest>,
    ) -> Result<Response<pb::ListApiKeysResponse>, Status> {
        unary(Operation::ListApiKeys, req, |_, _| async move {
            let keys = self.auth.list_keys().await?;
            Ok(pb::ListApiKeysResponse {
                keys: keys.iter().map(api_key).collect(),
            })
        })
        .await
    }

    async fn who_am_i(
        &self,
        req: Request<pb::WhoAmIRequest>,
    ) -> Result<Response<pb::WhoAmIResponse>, Status> {
        unary(Operation::WhoAmI, req, |caller, _| async move {
            let me = caller.whoami(self.auth.required())?;
            Ok(pb::WhoAmIResponse {
                role: me.role.as_str().to_string(),
                key_id: me.key_id.unwrap_or_default(),
                robot_id: me.robot_id.unwrap_or_default(),
                auth_required: me.auth_required,
            })
        })
        .await
    }

    async fn revoke_api_key(
        &self,
        req: Request<pb::RevokeApiKeyRequest>,
    ) -> Result<Response<pb::ApiKey>, Status> {
        unary(Operation::RevokeApiKey, req, |_, r| async move {
            let key = self.auth.revoke_key(&r.key_id).await?;
            Ok(api_key(&key))
        })
        .await
    }
}
