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
}

/// The routes of this module: web assets, not API operations, so the OpenAPI
/// document leaves them out (the coverage test checks everything else).
pub const NOT_IN_OPENAPI: &[(&str, &str, &str)] = ROUTES;

/// What the page may load: its own origin only; pictures also from `blob:`.
const CSP: &str = "default-src 'self'; img-src 'self' blob:; style-src 'self'; \
                   script-src 'self'; connect-src 'self'; object-src 'none'; base-uri 'none'; \
                   form-action 'none'; frame-ancestors 'none'";

struct Asset {
    name: &'static str,
    /// `text/javascript` for modules: browsers refuse module scripts of other types.
    content_type: &'static str,
    body: &'static [u8],
}

macro_rules! assets {
    ($($name:literal => $type:expr),* $(,)?) => {
        &[$(Asset { name: $name, content_type: $type, body: include_bytes!(concat!("dashboard/", $name)) }),*]
    };
}

const JS: &str = "text/javascript; charset=utf-8";

const ASSETS: &[Asset] = assets! {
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

/// A weak validator from the bytes (FNV-1a): assets change only with the binary,
/// so a reload costs a 304 instead of the files.
fn etag(body: &[u8]) -> String {
    let hash = body.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    });
    format!("\"{hash:016x}\"")
}

fn serve(asset: &Asset, request: &HeaderMap) -> Response {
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
            HeaderValue::from_static(CSP),
        );
        headers.insert(header::X_FRAME_OPTIONS, HeaderValue::from_static("DENY"));
        headers.insert(
            header::REFERRER_POLICY,
            HeaderValue::from_static("no-referrer"),
        );
    }
    response
}

fn asset(name: &str) -> Option<&'static Asset> {
    ASSETS.iter().find(|a| a.name == name)
}

/// The dashboard page.
async fn dashboard_index(headers: HeaderMap) -> ApiResult<Response> {
    let page = asset("index.html").ok_or_else(|| missing("index.html"))?;
    Ok(serve(page, &headers))
}

/// One of the page's files (scripts, style sheet, icon).
async fn dashboard_asset(Path(file): Path<String>, headers: HeaderMap) -> ApiResult<Response> {
    let found = asset(&file).ok_or_else(|| missing(&file))?;
    Ok(serve(found, &headers))
}

fn missing(file: &str) -> RegistryError {
    RegistryError::NotFound {
        what: "dashboard file",
        id: file.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_file_of_the_folder_is_served_with_its_type() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("src/api/http/dashboard");
        let mut on_disk: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().into_string().unwrap())
            .collect();
        on_disk.sort();
        let mut served: Vec<String> = ASSETS.iter().map(|a| a.name.to_string()).collect();
        served.sort();
        assert_eq!(
            on_disk, served,
            "a file in dashboard/ that is not served, or the reverse"
        );
        for a in ASSETS {
            let want = match a.name.rsplit('.').next() {
                Some("js") => JS,
                Some("css") => "text/css; charset=utf-8",
                Some("svg") => "image/svg+xml",
                Some("html") => "text/html; charset=utf-8",
                other => panic!("no content type for {other:?}"),
            };
            assert_eq!(a.content_type, want, "{}", a.name);
        }
    }

    #[test]
    fn the_page_references_only_served_files() {
        let page = std::str::from_utf8(asset("index.html").unwrap().body).unwrap();
        for part in page.split("/dashboard/").skip(1) {
            let name: String = part
                .chars()
                .take_while(|c| c.is_ascii_alphanumeric() || *c == '.' || *c == '-')
                .collect();
            assert!(asset(&name).is_some(), "index.html loads /dashboard/{name}");
        }
        for a in ASSETS.iter().filter(|a| a.name.ends_with(".js")) {
            let text = std::str::from_utf8(a.body).unwrap();
            for part in text.split("from './").skip(1) {
                let name = &part[..part.find('\'').unwrap()];
                assert!(asset(name).is_some(), "{} imports ./{name}", a.name);
            }
        }
    }
}
