//! The gRPC admin service: rebuild, backup, export, import, API keys, whoami.

use std::sync::Arc;

use tonic::{Request, Response, Status};

use super::error::to_status;
use super::metrics::{caller, observe, Transport};
use crate::auth::{Authenticator, KeyInfo, NewKey};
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
        let caller = caller(&req);
        observe(Transport::Grpc, "rebuild_landmark", &caller, async {
            let d = self.registry.rebuild(&req.into_inner().landmark_id).await?;
            Ok(Response::new(super::convert::landmark(&d)))
        })
        .await
        .map_err(to_status)
    }

    async fn backup(
        &self,
        req: Request<pb::BackupRequest>,
    ) -> Result<Response<pb::BackupResponse>, Status> {
        let caller = caller(&req);
        observe(Transport::Grpc, "backup", &caller, async {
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
        req: Request<pb::ExportRequest>,
    ) -> Result<Response<pb::ExportResponse>, Status> {
        let caller = caller(&req);
        observe(Transport::Grpc, "export", &caller, async {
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
        let caller = caller(&req);
        observe(Transport::Grpc, "import", &caller, async {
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

    async fn create_api_key(
        &self,
        req: Request<pb::CreateApiKeyRequest>,
    ) -> Result<Response<pb::CreateApiKeyResponse>, Status> {
        let caller = caller(&req);
        observe(Transport::Grpc, "create_api_key", &caller, async {
            let r = req.into_inner();
            let new = NewKey::parse(&r.name, &r.role, &r.robot_id, &r.expires_at)?;
            let (key, secret) = self.auth.create_key(new).await?;
            Ok(Response::new(pb::CreateApiKeyResponse {
                key: Some(api_key(&key)),
                secret,
            }))
        })
        .await
        .map_err(to_status)
    }

    async fn list_api_keys(
        &self,
        req: Request<pb::ListApiKeysRequest>,
    ) -> Result<Response<pb::ListApiKeysResponse>, Status> {
        let caller = caller(&req);
        observe(Transport::Grpc, "list_api_keys", &caller, async {
            let keys = self.auth.list_keys().await?;
            Ok(Response::new(pb::ListApiKeysResponse {
                keys: keys.iter().map(api_key).collect(),
            }))
        })
        .await
        .map_err(to_status)
    }

    async fn who_am_i(
        &self,
        req: Request<pb::WhoAmIRequest>,
    ) -> Result<Response<pb::WhoAmIResponse>, Status> {
        let caller = caller(&req);
        observe(Transport::Grpc, "whoami", &caller, async {
            let me = caller.whoami(self.auth.required())?;
            Ok(Response::new(pb::WhoAmIResponse {
                role: me.role.as_str().to_string(),
                key_id: me.key_id.unwrap_or_default(),
                robot_id: me.robot_id.unwrap_or_default(),
                auth_required: me.auth_required,
            }))
        })
        .await
        .map_err(to_status)
    }

    async fn revoke_api_key(
        &self,
        req: Request<pb::RevokeApiKeyRequest>,
    ) -> Result<Response<pb::ApiKey>, Status> {
        let caller = caller(&req);
        observe(Transport::Grpc, "revoke_api_key", &caller, async {
            let key = self.auth.revoke_key(&req.into_inner().key_id).await?;
            Ok(Response::new(api_key(&key)))
        })
        .await
        .map_err(to_status)
    }
}
