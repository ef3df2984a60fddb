//! The REST adapter (axum): decode, one registry call, encode. JSON bodies,
//! multipart frame uploads, SSE for the change feed, the SPEC §8 error shape.
//!
//! - [`router`]: the router, its layers and the OpenAPI document.
//! - `resources`, `admin`, `visual`, `ops`: the handlers, by audience;
//!   `dashboard`: the web page and its assets (built in).
//! - [`dto`]: the JSON shapes; `convert`: registry results into them;
//!   `extract`: request decoding with field-named errors; `middleware`: auth, CORS.

mod admin;
mod convert;
mod dashboard;
pub mod dto;
pub(crate) mod extract;
mod middleware;
mod ops;
mod resources;
pub mod router;
mod visual;

use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use super::error::ApiError;
use crate::auth::Authenticator;
use crate::registry::Registry;

pub use dashboard::NOT_IN_OPENAPI;
pub use router::{operations, route_table, router, ApiDoc};

/// Settings of the REST server.
#[derive(Debug, Clone, PartialEq)]
pub struct HttpConfig {
    /// Largest request body (frames are multipart uploads): *default* 32 MiB.
    pub max_request_bytes: usize,
    /// Origins allowed by CORS (`*` for any); empty = no CORS headers. The same
    /// origins (and the server's own) may make state-changing requests.
    pub cors_origins: Vec<String>,
    /// Host names requests may be addressed to (`Host`), so that a web page on a
    /// name that resolves here (DNS rebinding) is refused; `*.suffix` matches
    /// subdomains, `*` anything. IP addresses are always accepted (no DNS, no
    /// rebinding).
    pub allowed_hosts: Vec<String>,
}

impl Default for HttpConfig {
    fn default() -> Self {
        Self {
            max_request_bytes: 32 * 1024 * 1024,
            cors_origins: Vec::new(),
            allowed_hosts: vec!["localhost".into(), "*.localhost".into()],
        }
    }
}

#[derive(Clone)]
pub struct AppState {
    pub registry: Arc<Registry>,
    pub auth: Arc<Authenticator>,
    /// False while starting or shutting down (`/readyz`).
    pub ready: Arc<AtomicBool>,
}

pub(super) type ApiResult<T> = Result<T, ApiError>;

/// A module's routes and its `(method, path, operation)` table, written once. The
/// handler's name is the operation's (`auth::Operation`: the permission table and
/// the metrics label; a name that is not an operation does not compile); each
/// route checks the caller's role for it before any extractor reads the body, and
/// the table is what the OpenAPI coverage test compares with the document.
macro_rules! routes {
    ($($method:ident $path:literal => $handler:ident),* $(,)?) => {
        pub(super) fn routes() -> axum::Router<super::AppState> {
            axum::Router::new()$(.route(
                $path,
                super::middleware::guarded(axum::routing::$method($handler), super::operation!($handler)),
            ))*
        }

        pub(super) const ROUTES: &[(&str, &str, crate::auth::Operation)] =
            &[$((stringify!($method), $path, super::operation!($handler))),*];
    };
}
use routes;

/// The operation a handler is named after, found when the code compiles.
macro_rules! operation {
    ($handler:ident) => {
        const {
            match crate::auth::Operation::named(stringify!($handler)) {
                Some(operation) => operation,
                None => panic!(concat!(
                    "`",
                    stringify!($handler),
                    "` is not an operation: add it to auth::Operation"
                )),
            }
        }
    };
}
use operation;
