//! Layers in front of every handler: browser checks (Host, Origin), CORS, who is
//! calling (the API key), and per route whether that caller may call it, all
//! before any extractor has read a byte of the body, and the call's count and
//! time; and the answers to requests no route takes (404, 405), in the same
//! error shape.

use std::sync::Arc;
use std::time::{Duration, Instant};

use axum::extract::{Request, State};
use axum::http::{header, HeaderMap, HeaderValue, Method, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::routing::MethodRouter;
use tower_http::cors::{AllowOrigin, CorsLayer};

use super::{AppState, HttpConfig};
use crate::api::error::{ApiError, ErrorBody, ErrorCode};
use crate::api::metrics::{self, Transport};
use crate::auth::{Authenticator, Operation, Principal};
use crate::registry::RegistryError;

/// Who is calling: the key in the headers, checked against the keys in memory.
/// Refused credentials end here; the role check happens per operation.
pub(super) async fn authenticate(
    State(auth): State<Arc<Authenticator>>,
    mut req: Request,
    next: axum::middleware::Next,
) -> Response {
    let peer = req
        .extensions()
        .get::<axum::extract::ConnectInfo<crate::api::tls::Peer>>()
        .map(|c| c.0 .0);
    let headers = req.headers();
    let credential = match crate::auth::credential(|name| headers.get(name)?.to_str().ok()) {
        Ok(c) => c,
        Err(e) => return ApiError::from(e).into_response(),
    };
    match auth.authenticate(credential, peer) {
        Ok(principal) => {
            req.extensions_mut().insert(principal);
            next.run(req).await
        }
        Err(e) => ApiError::from(e).into_response(),
    }
}

pub(super) fn cors(origins: &[String]) -> Option<CorsLayer> {
    if origins.is_empty() {
        return None;
    }
    let allow = if origins.iter().any(|o| o == "*") {
        AllowOrigin::any()
    } else {
        AllowOrigin::list(origins.iter().filter_map(|o| HeaderValue::from_str(o).ok()))
    };
    Some(
        CorsLayer::new()
            .allow_origin(allow)
            .allow_methods([Method::GET, Method::POST, Method::DELETE])
            .allow_headers([header::CONTENT_TYPE, header::AUTHORIZATION])
            .max_age(Duration::from_secs(600)),
    )
}

/// `route` as `operation`, behind the one place REST authorises: the role check
/// in front of its handler (and so of its extractors: an anonymous or
/// under-privileged caller costs no body read).
pub(super) fn guarded(
    route: MethodRouter<AppState>,
    operation: Operation,
) -> MethodRouter<AppState> {
    route.route_layer(axum::middleware::from_fn(
        move |req: Request, next: axum::middleware::Next| authorized(operation, req, next),
    ))
}

/// The permission table's answer for this caller and operation, then the
/// handler; every outcome, a refusal too, is counted and timed. Open operations
/// (probes, pages) are neither checked nor counted.
async fn authorized(operation: Operation, req: Request, next: axum::middleware::Next) -> Response {
    if operation.required_role().is_none() {
        return next.run(req).await;
    }
    let start = Instant::now();
    let caller = req
        .extensions()
        .get::<Principal>()
        .cloned()
        .unwrap_or_else(Principal::anonymous);
    let response = match caller.authorize(operation) {
        Ok(()) => next.run(req).await,
        Err(refused) => ApiError(refused).into_response(),
    };
    let outcome = match response.extensions().get::<ErrorCode>() {
        Some(code) => code.0,
        // axum's own rejections (a path segment that is not UTF-8)
        None if response.status().is_client_error() => "invalid_argument",
        None if response.status().is_server_error() => "internal",
        None => "ok",
    };
    metrics::record(Transport::Http, operation, outcome, start.elapsed());
    response
}

/// What keeps browsers on other sites out (CSRF, DNS rebinding).
#[derive(Debug, Clone)]
pub(super) struct BrowserPolicy {
    /// Lower-case names; `*.suffix` for subdomains; `*` for any.
    allowed_hosts: Vec<String>,
    cors_origins: Vec<String>,
}

impl BrowserPolicy {
    pub(super) fn new(config: &HttpConfig) -> Self {
        Self {
            allowed_hosts: config
                .allowed_hosts
                .iter()
                .map(|h| h.trim().to_ascii_lowercase())
                .collect(),
            cors_origins: config.cors_origins.clone(),
        }
    }

    /// An IP literal (no DNS, so no rebinding) or an allowed name.
    fn host_allowed(&self, host: &str) -> bool {
        let name = host_name(host).to_ascii_lowercase();
        if name.parse::<std::net::IpAddr>().is_ok() {
            return true;
        }
        self.allowed_hosts.iter().any(|allowed| {
            allowed == "*"
                || *allowed == name
                || allowed.strip_prefix("*.").is_some_and(|suffix| {
                    name.len() > suffix.len() + 1 && name.ends_with(&format!(".{suffix}"))
                })
        })
    }

    /// The page that sent a state-changing request is this server's own (same
    /// host and port) or one of the CORS origins.
    fn origin_allowed(&self, origin: &str, host: Option<&str>) -> bool {
        if self.cors_origins.iter().any(|o| o == "*" || o == origin) {
            return true;
        }
        let authority = origin
            .strip_prefix("http://")
            .or_else(|| origin.strip_prefix("https://"));
        match (authority, host) {
            (Some(a), Some(h)) => a.eq_ignore_ascii_case(h),
            _ => false,
        }
    }
}

/// `host[:port]` or `[v6]:port` → the host part (brackets removed).
fn host_name(host: &str) -> &str {
    if let Some(rest) = host.strip_prefix('[') {
        return rest.split(']').next().unwrap_or(rest);
    }
    match host.rsplit_once(':') {
        Some((name, port)) if port.chars().all(|c| c.is_ascii_digit()) => name,
        _ => host,
    }
}

fn header_str(headers: &HeaderMap, name: header::HeaderName) -> Option<&str> {
    headers.get(name).and_then(|v| v.to_str().ok())
}

/// Refuse requests addressed to a name this server does not answer to, and
/// state-changing requests a page of another origin sent. Requests without an
/// `Origin` (robots, curl, the CLI) are not browsers' and pass.
pub(super) async fn browser_guard(
    State(policy): State<Arc<BrowserPolicy>>,
    req: Request,
    next: axum::middleware::Next,
) -> Response {
    let headers = req.headers();
    let host =
        header_str(headers, header::HOST).or_else(|| req.uri().authority().map(|a| a.as_str()));
    if let Some(h) = host {
        if !policy.host_allowed(h) {
            return ApiError(RegistryError::invalid(
                "host",
                format!(
                    "this server does not answer to {h:?}: add the name to allowed_hosts \
                     (LANDMARK_ALLOWED_HOSTS) or use its IP address"
                ),
            ))
            .into_response();
        }
    }
    let safe = matches!(*req.method(), Method::GET | Method::HEAD | Method::OPTIONS);
    if !safe {
        if let Some(origin) = header_str(headers, header::ORIGIN) {
            if !policy.origin_allowed(origin, host) {
                return ApiError(RegistryError::denied(
                    "origin",
                    format!(
                        "origin: a page of {origin} may not change anything here (only this \
                         server's own pages and the configured cors_origins may)"
                    ),
                ))
                .into_response();
            }
        }
    }
    next.run(req).await
}

/// A path no route serves: the error shape, not an empty 404.
pub(super) async fn no_route(method: Method, uri: axum::http::Uri) -> ApiError {
    ApiError(RegistryError::NotFound {
        what: "route",
        id: format!("{method} {}", uri.path()),
    })
}

/// A route asked with a method it does not take: 405 in the error shape, with
/// axum's `Allow` header listing the ones it does.
pub(super) async fn method_not_allowed(method: Method, uri: axum::http::Uri) -> Response {
    let body = ErrorBody::new(
        "method_not_allowed",
        format!(
            "{} does not take {method}; the Allow header lists the methods it does",
            uri.path()
        ),
        Some("method"),
    );
    (StatusCode::METHOD_NOT_ALLOWED, axum::Json(body)).into_response()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn policy(hosts: &[&str], cors: &[&str]) -> BrowserPolicy {
        BrowserPolicy::new(&HttpConfig {
            allowed_hosts: hosts.iter().map(|s| s.to_string()).collect(),
            cors_origins: cors.iter().map(|s| s.to_string()).collect(),
            ..HttpConfig::default()
        })
    }

    #[test]
    fn hosts_are_names_on_the_list_or_ip_addresses() {
        let p = policy(&["localhost", "*.localhost", "BaseStation.lan"], &[]);
        for ok in [
            "localhost",
            "localhost:8080",
            "LOCALHOST:1",
            "dash.localhost:8080",
            "basestation.lan:8080",
            "127.0.0.1:8080",
            "10.1.2.3",
            "[::1]:8080",
            "[fe80::1]",
        ] {
            assert!(p.host_allowed(ok), "{ok}");
        }
        for bad in [
            "evil.example",
            "evil.example:8080",
            "localhost.evil.example",
            "xlocalhost",
            ".localhost",
            "basestation.lan.evil",
        ] {
            assert!(!p.host_allowed(bad), "{bad}");
        }
        assert!(policy(&["*"], &[]).host_allowed("anything.example"));
    }

    #[test]
    fn origins_are_the_server_itself_or_the_cors_list() {
        let p = policy(&["localhost"], &["https://ops.example"]);
        assert!(p.origin_allowed("http://localhost:8080", Some("localhost:8080")));
        assert!(p.origin_allowed("http://LOCALHOST:8080", Some("localhost:8080")));
        assert!(p.origin_allowed("https://ops.example", Some("localhost:8080")));
        assert!(!p.origin_allowed("http://localhost:9999", Some("localhost:8080")));
        assert!(!p.origin_allowed("http://evil.example", Some("localhost:8080")));
        assert!(!p.origin_allowed("null", Some("localhost:8080")));
        assert!(!p.origin_allowed("http://localhost:8080", None));
        assert!(policy(&[], &["*"]).origin_allowed("http://evil.example", Some("x")));
    }
}
