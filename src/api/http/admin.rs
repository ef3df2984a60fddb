//! Administration over REST: rebuild and curation, backup, export/import, API
//! keys, and who the caller is.

use super::convert::{curation_json, key_json, landmark_json, whoami_json};
use axum::extract::{Path, State};
use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};
use axum::{Extension, Json};

use super::dto::*;
use super::extract::ApiJson;
use super::{ApiResult, AppState};
use crate::api::error::ErrorBody;
use crate::auth::Principal;

super::routes! {
    post "/v1/landmarks/{id}/rebuild" => rebuild_landmark,
    delete "/v1/landmarks/{id}/aspects/{aspect_id}" => delete_aspect,
    post "/v1/landmarks/{id}/aspects/{aspect_id}/move" => move_aspect,
    post "/v1/landmarks/{id}/merge" => merge_landmarks,
    post "/v1/admin/backup" => backup,
    get "/v1/admin/export" => export,
    post "/v1/admin/import" => import,
    post "/v1/admin/keys" => create_api_key,
    get "/v1/admin/keys" => list_api_keys,
    delete "/v1/admin/keys/{id}" => revoke_api_key,
    get "/v1/auth/whoami" => whoami,
}

#[utoipa::path(post, path = "/v1/landmarks/{id}/rebuild", tag = "admin", params(("id" = String, Path)),
    responses((status = 200, body = LandmarkJson), (status = 400, body = ErrorBody), (status = 404, body = ErrorBody)))]
/// Recompute a landmark's entry from its stored aspects with the current fusion parameters.
async fn rebuild_landmark(
    State(s): State<AppState>,
    Path(id): Path<String>,
) -> ApiResult<Json<LandmarkJson>> {
    let d = s.registry.rebuild(&id).await?;
    Ok(Json(landmark_json(&d)))
}

#[utoipa::path(delete, path = "/v1/landmarks/{id}/aspects/{aspect_id}", tag = "admin",
    params(("id" = String, Path), ("aspect_id" = String, Path)),
    responses((status = 200, body = CurationJson), (status = 400, body = ErrorBody), (status = 404, body = ErrorBody)))]
/// Remove one aspect and rebuild its entry; the last aspect takes the landmark
/// with it. A retry answers as the first call did.
async fn delete_aspect(
    State(s): State<AppState>,
    Path((id, aspect_id)): Path<(String, String)>,
) -> ApiResult<Json<CurationJson>> {
    let c = s.registry.delete_aspect(&id, &aspect_id).await?;
    Ok(Json(curation_json(&c)))
}

#[utoipa::path(post, path = "/v1/landmarks/{id}/aspects/{aspect_id}/move", tag = "admin",
    params(("id" = String, Path), ("aspect_id" = String, Path)), request_body = MoveAspectBody,
    responses((status = 200, body = CurationJson), (status = 400, body = ErrorBody), (status = 404, body = ErrorBody), (status = 409, body = ErrorBody)))]
/// Move one aspect into another landmark (its yaw estimated there) or a new one;
/// both entries are rebuilt. A retry answers as the first call did.
async fn move_aspect(
    State(s): State<AppState>,
    Path((id, aspect_id)): Path<(String, String)>,
    ApiJson(b): ApiJson<MoveAspectBody>,
) -> ApiResult<Json<CurationJson>> {
    let c = s
        .registry
        .move_aspect(
            &id,
            &aspect_id,
            b.to_landmark_id.as_deref().filter(|t| !t.is_empty()),
            b.label.as_deref(),
        )
        .await?;
    Ok(Json(curation_json(&c)))
}

#[utoipa::path(post, path = "/v1/landmarks/{id}/merge", tag = "admin",
    params(("id" = String, Path)), request_body = MergeBody,
    responses((status = 200, body = CurationJson), (status = 400, body = ErrorBody), (status = 404, body = ErrorBody)))]
/// Merge `from_landmark_id` into this landmark: its aspects join with their yaws
/// turned into this entry's frame, and its id becomes an alias. A retry
/// answers as the first call did.
async fn merge_landmarks(
    State(s): State<AppState>,
    Path(id): Path<String>,
    ApiJson(b): ApiJson<MergeBody>,
) -> ApiResult<Json<CurationJson>> {
    let c = s.registry.merge_landmarks(&id, &b.from_landmark_id).await?;
    Ok(Json(curation_json(&c)))
}

#[utoipa::path(post, path = "/v1/admin/backup", tag = "admin", request_body = BackupBody,
    responses((status = 200, body = BackupResponse), (status = 400, body = ErrorBody), (status = 409, body = ErrorBody)))]
/// An online, consistent copy of the database into the backup directory.
async fn backup(
    State(s): State<AppState>,
    ApiJson(b): ApiJson<BackupBody>,
) -> ApiResult<Json<BackupResponse>> {
    let path = s.registry.backup_named(&b.name).await?;
    Ok(Json(BackupResponse {
        path: path.display().to_string(),
    }))
}

#[utoipa::path(get, path = "/v1/admin/export", tag = "admin",
    responses((status = 200, description = "The export document (format landmark-registry-export/1)", content_type = "application/json")))]
/// Every landmark with its aspects and provenance, spatiograms in the SPEC shape.
async fn export(State(s): State<AppState>) -> ApiResult<Json<crate::wire::json::ExportDocument>> {
    Ok(Json(s.registry.export().await?))
}

#[utoipa::path(post, path = "/v1/admin/import", tag = "admin",
    request_body(content = String, description = "An export document", content_type = "application/json"),
    responses((status = 200, body = ImportResponse), (status = 400, body = ErrorBody), (status = 413, body = ErrorBody)))]
/// Import an export document: all validated first; existing ids are skipped.
async fn import(
    State(s): State<AppState>,
    ApiJson(doc): ApiJson<crate::wire::json::ExportDocument>,
) -> ApiResult<Json<ImportResponse>> {
    let report = s.registry.import(doc).await?;
    Ok(Json(ImportResponse {
        imported: report.imported,
        skipped_existing: report.skipped_existing,
    }))
}

#[utoipa::path(post, path = "/v1/admin/keys", tag = "admin", request_body = CreateKeyBody,
    responses((status = 201, body = CreateKeyResponse), (status = 400, body = ErrorBody), (status = 403, body = ErrorBody)))]
/// Create an API key; the secret is in this response only.
async fn create_api_key(
    State(s): State<AppState>,
    ApiJson(b): ApiJson<CreateKeyBody>,
) -> ApiResult<Response> {
    let new = crate::auth::NewKey::parse(
        &b.name,
        &b.role,
        b.robot_id.as_deref().unwrap_or(""),
        b.expires_at.as_deref().unwrap_or(""),
    )?;
    let (key, secret) = s.auth.create_key(new).await?;
    let body = CreateKeyResponse {
        key: key_json(&key),
        secret,
    };
    Ok((StatusCode::CREATED, Json(body)).into_response())
}

#[utoipa::path(get, path = "/v1/admin/keys", tag = "admin",
    responses((status = 200, body = KeysResponse), (status = 403, body = ErrorBody)))]
/// Every API key, without secrets.
async fn list_api_keys(State(s): State<AppState>) -> ApiResult<Json<KeysResponse>> {
    let keys = s.auth.list_keys().await?;
    Ok(Json(KeysResponse {
        keys: keys.iter().map(key_json).collect(),
    }))
}

#[utoipa::path(delete, path = "/v1/admin/keys/{id}", tag = "admin", params(("id" = String, Path)),
    responses((status = 200, body = ApiKeyJson), (status = 404, body = ErrorBody)))]
/// Revoke an API key; it stops working at once.
async fn revoke_api_key(
    State(s): State<AppState>,
    Path(id): Path<String>,
) -> ApiResult<Json<ApiKeyJson>> {
    Ok(Json(key_json(&s.auth.revoke_key(&id).await?)))
}

#[utoipa::path(get, path = "/v1/auth/whoami", tag = "admin",
    responses((status = 200, body = WhoAmIResponse), (status = 401, body = ErrorBody)))]
/// The caller's role, key and robot, and whether this server requires keys.
async fn whoami(
    Extension(caller): Extension<Principal>,
    State(s): State<AppState>,
) -> ApiResult<Json<WhoAmIResponse>> {
    Ok(Json(whoami_json(&caller.whoami(s.auth.required())?)))
}
