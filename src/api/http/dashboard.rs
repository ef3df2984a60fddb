//! The dashboard (SPEC §8: `GET /` serves it): a page of vanilla ES modules in
//! `dashboard/`, compiled into the binary so that a robot network without internet
//! (and a fresh `cargo build`) needs nothing else: no CDN, no files at run time.
//!
//! The assets carry no data and are served without a key; every API call the page
//! makes carries the tab's key (viewer role at least once keys exist). The page's
//! Content-Security-Policy allows only this origin (and `blob:` images: the SVGs are
//! fetched with the key and shown as object URLs), so an injected label can never
//! load or run anything.
//!
//! `GET /docs` is the interactive API page: Swagger UI (swagger-ui-dist 5.36.0,
//! Apache-2.0, vendored in `apidocs/` with its LICENSE and NOTICE, which are served
//! too) over this server's `/openapi.json`, likewise built in and served without a
//! key ("Authorize" takes one for the calls it makes).
//!
//! These routes are not API operations and are not in the OpenAPI document; the
//! route-coverage test leaves out exactly [`NOT_IN_OPENAPI`].

use axum::extract::Path;
use axum::http::{header, HeaderMap, HeaderValue, StatusCode};
use axum::response::{IntoResponse, Response};

use super::ApiResult;
use crate::registry::RegistryError;

super::routes! {
    get "/" => dashboard_index,
    get "/dashboard/{file}" => dashboard_asset,
    get "/docs" => api_docs_index,
    get "/docs/{file}" => api_docs_asset,
}

/// The routes of this module: web assets, not API operations, so the OpenAPI
/// document leaves them out (the coverage test checks everything else).
pub const NOT_IN_OPENAPI: &[(&str, &str, crate::auth::Operation)] = ROUTES;

/// What the dashboard may load: its own origin only; pictures also from `blob:`.
const CSP: &str = "default-src 'self'; img-src 'self' blob:; style-src 'self'; \
                   script-src 'self'; connect-src 'self'; object-src 'none'; base-uri 'none'; \
                   form-action 'none'; frame-ancestors 'none'";

/// What the API page may load: its own origin only; Swagger UI's icons are `data:`
/// images and its components set inline styles.
const API_DOCS_CSP: &str = "default-src 'self'; img-src 'self' data:; \
                   style-src 'self' 'unsafe-inline'; script-src 'self'; connect-src 'self'; \
                   object-src 'none'; base-uri 'none'; form-action 'none'; frame-ancestors 'none'";

/// A set of files served under one path, with the policy of its `index.html`.
struct Site {
    /// The folder under `src/api/http/` that holds the files.
    folder: &'static str,
    csp: &'static str,
    assets: &'static [Asset],
}

struct Asset {
    name: &'static str,
    /// `text/javascript` for modules: browsers refuse module scripts of other types.
    content_type: &'static str,
    body: &'static [u8],
}

macro_rules! assets {
    ($folder:literal: $($name:literal => $type:expr),* $(,)?) => {
        &[$(Asset { name: $name, content_type: $type, body: include_bytes!(concat!($folder, "/", $name)) }),*]
    };
}

const JS: &str = "text/javascript; charset=utf-8";
const TEXT: &str = "text/plain; charset=utf-8";

const DASHBOARD: Site = Site {
    folder: "dashboard",
    csp: CSP,
    assets: DASHBOARD_ASSETS,
};

const DASHBOARD_ASSETS: &[Asset] = assets! { "dashboard":
    "index.html" => "text/html; charset=utf-8",
    "style.css" => "text/css; charset=utf-8",
    "favicon.svg" => "image/svg+xml",
    "app.js" => JS,
    "api.js" => JS,
    "ui.js" => JS,
    "plots.js" => JS,
    "landmarks.js" => JS,
    "landmark.js" => JS,
    "query.js" => JS,
    "matrix.js" => JS,
    "feed.js" => JS,
    "keys.js" => JS,
};

const API_DOCS: Site = Site {
    folder: "apidocs",
    csp: API_DOCS_CSP,
    assets: API_DOCS_ASSETS,
};

const API_DOCS_ASSETS: &[Asset] = assets! { "apidocs":
    "index.html" => "text/html; charset=utf-8",
    "init.js" => JS,
    "swagger-ui-bundle.js" => JS,
    "swagger-ui.css" => "text/css; charset=utf-8",
    "LICENSE" => TEXT,
    "NOTICE" => TEXT,
    "swagger-ui-bundle.js.LICENSE.txt" => TEXT,
};

/// A weak validator from the bytes (FNV-1a): assets change only with the binary,
/// so a reload costs a 304 instead of the files.
fn etag(body: &[u8]) -> String {
    let hash = body.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    });
    format!("\"{hash:016x}\"")
}

fn serve(site: &Site, asset: &Asset, request: &HeaderMap) -> Response {
    let tag = etag(asset.body);
    let fresh = request
        .get(header::IF_NONE_MATCH)
        .and_then(|v| v.to_str().ok())
        .is_some_and(|v| v.split(',').any(|t| t.trim() == tag));
    let mut response = if fresh {
        StatusCode::NOT_MODIFIED.into_response()
    } else {
        ([(header::CONTENT_TYPE, asset.content_type)], asset.body).into_response()
    };
    let headers = response.headers_mut();
    headers.insert(header::CACHE_CONTROL, HeaderValue::from_static("no-cache"));
    if let Ok(tag) = HeaderValue::from_str(&tag) {
        headers.insert(header::ETAG, tag);
    }
    headers.insert(
        header::X_CONTENT_TYPE_OPTIONS,
        HeaderValue::from_static("nosniff"),
    );
    if asset.name == "index.html" {
        headers.insert(
            header::CONTENT_SECURITY_POLICY,
            HeaderValue::from_static(site.csp),
        );
        headers.insert(header::X_FRAME_OPTIONS, HeaderValue::from_static("DENY"));
        headers.insert(
            header::REFERRER_POLICY,
            HeaderValue::from_static("no-referrer"),
        );
    }
    response
}

impl Site {
    fn asset(&self, name: &str) -> Option<&'static Asset> {
        self.assets.iter().find(|a| a.name == name)
    }

    /// `file` of this site, or a 404 naming it.
    fn respond(&self, file: &str, headers: &HeaderMap) -> ApiResult<Response> {
        let found = self.asset(file).ok_or_else(|| RegistryError::NotFound {
            what: "web page file",
            id: format!("{}/{file}", self.folder),
        })?;
        Ok(serve(self, found, headers))
    }
}

/// The dashboard page.
async fn dashboard_index(headers: HeaderMap) -> ApiResult<Response> {
    DASHBOARD.respond("index.html", &headers)
}

/// One of the page's files (scripts, style sheet, icon).
async fn dashboard_asset(Path(file): Path<String>, headers: HeaderMap) -> ApiResult<Response> {
    DASHBOARD.respond(&file, &headers)
}

/// The interactive API page (Swagger UI over `/openapi.json`).
async fn api_docs_index(headers: HeaderMap) -> ApiResult<Response> {
    API_DOCS.respond("index.html", &headers)
}

/// One of the API page's files (Swagger UI's script and style sheet, its licence).
async fn api_docs_asset(Path(file): Path<String>, headers: HeaderMap) -> ApiResult<Response> {
    API_DOCS.respond(&file, &headers)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_file_of_the_folder_is_served_with_its_type() {
        for site in [&DASHBOARD, &API_DOCS] {
            let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("src/api/http")
                .join(site.folder);
            let mut on_disk: Vec<String> = std::fs::read_dir(dir)
                .unwrap()
                .map(|e| e.unwrap().file_name().into_string().unwrap())
                .collect();
            on_disk.sort();
            let mut served: Vec<String> = site.assets.iter().map(|a| a.name.to_string()).collect();
            served.sort();
            assert_eq!(
                on_disk, served,
                "a file in {}/ that is not served, or the reverse",
                site.folder
            );
            for a in site.assets {
                let want = match a.name.rsplit('.').next() {
                    Some("js") => JS,
                    Some("css") => "text/css; charset=utf-8",
                    Some("svg") => "image/svg+xml",
                    Some("html") => "text/html; charset=utf-8",
                    Some("txt" | "LICENSE" | "NOTICE") => TEXT,
                    other => panic!("no content type for {other:?}"),
                };
                assert_eq!(a.content_type, want, "{}", a.name);
            }
        }
    }

    #[test]
    fn the_pages_reference_only_served_files() {
        for site in [&DASHBOARD, &API_DOCS] {
            let page = std::str::from_utf8(site.asset("index.html").unwrap().body).unwrap();
            let prefix = if site.folder == "apidocs" {
                "/docs/"
            } else {
                "/dashboard/"
            };
            for part in page.split(prefix).skip(1) {
                let name: String = part
                    .chars()
                    .take_while(|c| c.is_ascii_alphanumeric() || *c == '.' || *c == '-')
                    .collect();
                assert!(
                    site.asset(&name).is_some(),
                    "index.html loads {prefix}{name}"
                );
            }
        }
        for a in DASHBOARD.assets.iter().filter(|a| a.name.ends_with(".js")) {
            let text = std::str::from_utf8(a.body).unwrap();
            for part in text.split("from './").skip(1) {
                let name = &part[..part.find('\'').unwrap()];
                assert!(
                    DASHBOARD.asset(name).is_some(),
                    "{} imports ./{name}",
                    a.name
                );
            }
        }
    }
}
