//! The REST router: every resource module's routes behind the authentication and
//! body-limit layers, and the OpenAPI document that describes them.

use axum::extract::DefaultBodyLimit;
use axum::Router;
use utoipa::OpenApi;

use super::dto::*;
use super::{admin, dashboard, middleware, ops, resources, visual, AppState, HttpConfig};
use crate::api::error::ErrorBody;
use crate::auth::Operation;
use crate::wire::pb;

/// Every (method, path, operation) the router serves, from the same lists it is
/// built from.
pub fn operations() -> Vec<(&'static str, &'static str, Operation)> {
    [
        resources::ROUTES,
        admin::ROUTES,
        visual::ROUTES,
        ops::ROUTES,
        dashboard::ROUTES,
    ]
    .concat()
}

/// Every (method, path) the router serves.
pub fn route_table() -> Vec<(&'static str, &'static str)> {
    operations().into_iter().map(|(m, p, _)| (m, p)).collect()
}

/// The layers, outermost first: browser checks (Host, then Origin on
/// state-changing requests), CORS, authentication; each route then checks the
/// caller's role before its extractors read the body (`routes!`).
pub fn router(state: AppState, config: &HttpConfig) -> Router {
    let auth = state.auth.clone();
    let api = Router::new()
        .merge(resources::routes())
        .merge(admin::routes())
        .merge(visual::routes())
        .merge(ops::routes())
        .merge(dashboard::routes())
        .fallback(middleware::no_route)
        .method_not_allowed_fallback(middleware::method_not_allowed)
        .layer(DefaultBodyLimit::max(config.max_request_bytes))
        .layer(axum::middleware::from_fn_with_state(
            auth,
            middleware::authenticate,
        ))
        .with_state(state);
    let api = match middleware::cors(&config.cors_origins) {
        Some(layer) => api.layer(layer),
        None => api,
    };
    api.layer(axum::middleware::from_fn_with_state(
        std::sync::Arc::new(middleware::BrowserPolicy::new(config)),
        middleware::browser_guard,
    ))
}

/// The OpenAPI document of this API, generated from the handlers and types.
#[derive(OpenApi)]
#[openapi(
    modifiers(&Security),
    info(
        title = "landmark-registry",
        description = "A landmark registry for robot teams: mixture-of-Gaussians terrain spatiograms, fused views, top-k with yaw."
    ),
    paths(
        resources::build_spatiogram,
        resources::ingest_frame,
        resources::create_landmark,
        resources::add_aspect,
        resources::query,
        resources::compare,
        resources::list_landmarks,
        resources::get_landmark,
        resources::list_aspects,
        resources::get_aspect,
        resources::delete_landmark,
        resources::watch_landmarks,
        resources::recent_events,
        resources::register_sensor,
        resources::get_sensor,
        resources::list_sensors,
        admin::rebuild_landmark,
        admin::delete_aspect,
        admin::move_aspect,
        admin::merge_landmarks,
        admin::backup,
        admin::export,
        admin::import,
        admin::create_api_key,
        admin::list_api_keys,
        admin::revoke_api_key,
        admin::whoami,
        visual::spatiogram_svg,
        visual::aspect_spatiogram_svg,
        visual::similarity_matrix,
        visual::similarity_matrix_svg,
        ops::healthz,
        ops::readyz,
        ops::metrics_text,
        ops::openapi_json
    ),
    components(schemas(
        pb::Spatiogram,
        pb::Channel,
        pb::Bin,
        pb::Component,
        ErrorBody,
        FrameMeta,
        FrameUpload,
        EventJson
    ))
)]
pub struct ApiDoc;

/// Bearer API keys in the document, and on every operation that needs one the
/// role it needs (from [`Operation`]), so the API page can authorise and call.
struct Security;

impl utoipa::Modify for Security {
    fn modify(&self, api: &mut utoipa::openapi::OpenApi) {
        use utoipa::openapi::security::{
            HttpAuthScheme, HttpBuilder, SecurityRequirement, SecurityScheme,
        };
        let components = api.components.get_or_insert_with(Default::default);
        components.add_security_scheme(
            "api_key",
            SecurityScheme::Http(
                HttpBuilder::new()
                    .scheme(HttpAuthScheme::Bearer)
                    .bearer_format("lmk_<key id>_<secret>")
                    .description(Some(
                        "An API key (`landmark-registry keys create`, or POST /v1/admin/keys) \
                         as `Authorization: Bearer <key>`. A server without keys trusts \
                         loopback callers as admin.",
                    ))
                    .build(),
            ),
        );
        for item in api.paths.paths.values_mut() {
            let operations = [
                &mut item.get,
                &mut item.post,
                &mut item.put,
                &mut item.delete,
                &mut item.patch,
            ];
            for op in operations.into_iter().flatten() {
                let role = op
                    .operation_id
                    .as_deref()
                    .and_then(Operation::named)
                    .and_then(Operation::required_role);
                if let Some(role) = role {
                    op.security = Some(vec![SecurityRequirement::new(
                        "api_key",
                        Vec::<String>::new(),
                    )]);
                    let needs = format!("Needs a key of role `{}` or above.", role.as_str());
                    op.description = Some(match op.description.take() {
                        Some(d) => format!("{d}\n\n{needs}"),
                        None => needs,
                    });
                }
            }
        }
    }
}
