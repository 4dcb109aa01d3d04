//! The dashboard at `/`: the files of `web/dist/` (made by `scripts/web-build`), embedded
//! in the binary by rust-embed, so the one binary serves the page wherever it runs.
//!
//! A clone where `web/dist/` was never built still compiles; `/` then answers an HTML
//! page saying how to build the dashboard. The files sit flat in `web/dist/`, so only
//! `/` and `/{file}` are routed here: every deeper path, `/api/...` included, falls through
//! to the API's JSON 404.
//!
//! With `SEALDEM_WEB_DIR` set, the files are read from that folder at each request instead
//! (for working on the page without rebuilding the binary).
//!
//! With the `viewer` feature, `/viewer/` serves Rerun's web viewer at the recording's version
//! (the files the `re_web_viewer_server` crate ships, embedded); the page opens a job's
//! recording in it with `/viewer/?url=<recording URL>`. `/dashboard.json` tells the page
//! whether the viewer is there.

use axum::Router;
use axum::extract::{Path, State};
use axum::http::{HeaderMap, HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};
use axum::routing::get;

use super::AppState;
use super::error::ApiError;

#[derive(rust_embed::Embed)]
#[folder = "../web/dist/"]
#[allow_missing = true]
struct Dist;

/// The dashboard's routes (merged into the API router).
pub fn router() -> Router<AppState> {
    Router::new()
        .route("/", get(index))
        .route("/dashboard.json", get(dashboard_config))
        .route("/{file}", get(file))
        .merge(viewer::router())
}

/// What the page cannot know from the API: whether this binary has the 3D viewer, whether
/// the server wants a token (so the page can say so before the first refusal), and the
/// Rerun gRPC endpoint live jobs stream to (null without `--rerun-grpc-port`).
async fn dashboard_config(State(state): State<AppState>) -> Response {
    (
        [(header::CACHE_CONTROL, "no-cache")],
        axum::Json(serde_json::json!({
            "viewer": viewer::AVAILABLE,
            "token_required": state.config.token.is_some(),
            "rerun_grpc_url": state.rerun_grpc_url(),
        })),
    )
        .into_response()
}

/// Where the page may load from: only this server (uPlot's styles are set through the
/// CSSOM, which `style-src` does not restrict); WebSockets back to the same host.
const CSP: &str = "default-src 'self'; img-src 'self' data:; connect-src 'self'; \
                   frame-ancestors 'none'; base-uri 'none'; form-action 'none'";

const NOT_BUILT: &str = "<!doctype html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\
<title>sealdem: dashboard not built</title></head><body>\
<h1>Dashboard not built</h1>\
<p>This sealdem binary was compiled without the dashboard's files: run \
<code>scripts/web-build</code>, then build the binary again (<code>scripts/run</code> does both).</p>\
<p>The HTTP API is served as usual under <a href=\"/api/health\">/api/</a>.</p>\
</body></html>\n";

async fn index(headers: HeaderMap) -> Response {
    index_or_not_built(serve("index.html", &headers))
}

/// The page, or (a binary without the built files) 503 with the page that says so.
fn index_or_not_built(page: Option<Response>) -> Response {
    match page {
        Some(r) => r,
        None => (
            StatusCode::SERVICE_UNAVAILABLE,
            [
                (header::CONTENT_TYPE, "text/html; charset=utf-8"),
                (header::CACHE_CONTROL, "no-store"),
            ],
            NOT_BUILT,
        )
            .into_response(),
    }
}

async fn file(Path(name): Path<String>, headers: HeaderMap) -> Response {
    let found = if plain_name(&name) {
        serve(&name, &headers)
    } else {
        None
    };
    found.unwrap_or_else(|| {
        ApiError::NotFound(format!("no such endpoint or dashboard file: /{name}")).into_response()
    })
}

/// A file name as the build writes them: letters, digits, `.`, `-`, `_`, not starting with
/// a dot (so a decoded `..%2F` never leaves the folder).
fn plain_name(name: &str) -> bool {
    !name.is_empty()
        && !name.starts_with('.')
        && name
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || matches!(b, b'.' | b'-' | b'_'))
}

/// The bytes of dashboard file `name`, from `SEALDEM_WEB_DIR` if set, else embedded.
fn contents(name: &str) -> Option<Vec<u8>> {
    contents_in(std::env::var_os("SEALDEM_WEB_DIR").as_deref(), name)
}

/// The bytes of dashboard file `name`: from folder `dir` if given, else embedded.
fn contents_in(dir: Option<&std::ffi::OsStr>, name: &str) -> Option<Vec<u8>> {
    match dir {
        Some(dir) => std::fs::read(std::path::Path::new(dir).join(name)).ok(),
        None => Dist::get(name).map(|f| f.data.into_owned()),
    }
}

/// The file `name` (None if there is none), revalidated by its hash: the names carry no
/// hash, so browsers must ask again (`no-cache`) and get 304 when nothing changed.
fn serve(name: &str, headers: &HeaderMap) -> Option<Response> {
    let data = contents(name)?;
    let etag = format!("\"{:016x}\"", fnv1a(&data));
    let mut common = HeaderMap::new();
    common.insert(header::CACHE_CONTROL, HeaderValue::from_static("no-cache"));
    common.insert(
        header::ETAG,
        HeaderValue::from_str(&etag).expect("hex is a valid header value"),
    );
    let unchanged = headers
        .get(header::IF_NONE_MATCH)
        .and_then(|v| v.to_str().ok())
        .is_some_and(|v| v.split(',').any(|t| t.trim() == etag));
    if unchanged {
        return Some((StatusCode::NOT_MODIFIED, common).into_response());
    }
    common.insert(
        header::CONTENT_TYPE,
        HeaderValue::from_str(content_type(name)).expect("a static type"),
    );
    common.insert(
        header::X_CONTENT_TYPE_OPTIONS,
        HeaderValue::from_static("nosniff"),
    );
    if name.ends_with(".html") {
        common.insert(
            header::CONTENT_SECURITY_POLICY,
            HeaderValue::from_static(CSP),
        );
    }
    Some((common, data).into_response())
}

#[cfg(feature = "viewer")]
mod viewer {
    use std::sync::LazyLock;

    use axum::Router;
    use axum::extract::{Path, State};
    use axum::http::{HeaderValue, header};
    use axum::response::{IntoResponse, Redirect, Response};
    use axum::routing::get;
    use re_web_viewer_server::WebViewerData;

    use super::super::AppState;
    use super::super::error::ApiError;

    pub const AVAILABLE: bool = true;

    /// The viewer's files, embedded in the binary by the crate (loading them copies nothing).
    static DATA: LazyLock<Result<WebViewerData, String>> =
        LazyLock::new(|| WebViewerData::load(None).map_err(|e| e.to_string()));

    pub fn router() -> Router<AppState> {
        Router::new()
            // The viewer's page names its files relative to itself: it must be under a slash.
            .route("/viewer", get(|| async { Redirect::permanent("/viewer/") }))
            .route(
                "/viewer/",
                get(|State(state): State<AppState>| async move { page(&state) }),
            )
            .route(
                "/viewer/{file}",
                get(
                    |State(state): State<AppState>, Path(name): Path<String>| async move {
                        if name == "index.html" {
                            page(&state)
                        } else {
                            file(&name)
                        }
                    },
                ),
            )
    }

    /// The viewer's page, with a policy that keeps it to this server and its Rerun gRPC
    /// endpoint: Rerun's page would otherwise send usage analytics to tel.rerun.io and load
    /// Google's fonts. Its inline scripts stay allowed, and compiling its wasm.
    fn page(state: &AppState) -> Response {
        let mut r = file("index.html");
        let grpc = state
            .rerun_grpc_url()
            .and_then(super::grpc_origin)
            .unwrap_or_default();
        let csp = format!(
            "default-src 'self'; script-src 'self' 'unsafe-inline' 'wasm-unsafe-eval'; \
             style-src 'self' 'unsafe-inline'; img-src 'self' data: blob:; font-src 'self' data:; \
             connect-src 'self' {grpc}; worker-src 'self' blob:; frame-ancestors 'self'; \
             base-uri 'none'; form-action 'none'"
        );
        if let Ok(v) = HeaderValue::from_str(&csp) {
            r.headers_mut().insert(header::CONTENT_SECURITY_POLICY, v);
        }
        r
    }

    fn file(name: &str) -> Response {
        let data: &'static WebViewerData = match LazyLock::force(&DATA) {
            Ok(d) => d,
            Err(e) => {
                return ApiError::Internal(anyhow::anyhow!("web viewer files: {e}"))
                    .into_response();
            }
        };
        let (mime, bytes): (&str, &'static [u8]) = match name {
            "index.html" => ("text/html; charset=utf-8", data.index_html()),
            "favicon.ico" => ("image/x-icon", data.favicon()),
            "apple-touch-icon.png" => ("image/png", data.apple_touch_icon()),
            "sw.js" => ("text/javascript", data.sw_js()),
            "re_viewer.js" => ("text/javascript", data.viewer_js()),
            "re_viewer_bg.wasm" => ("application/wasm", data.viewer_wasm()),
            _ => {
                return ApiError::NotFound(format!("no such web viewer file: /viewer/{name}"))
                    .into_response();
            }
        };
        (
            [
                (header::CONTENT_TYPE, mime),
                (header::CACHE_CONTROL, "no-cache"),
            ],
            bytes,
        )
            .into_response()
    }
}

#[cfg(not(feature = "viewer"))]
mod viewer {
    use axum::Router;

    use super::super::AppState;

    pub const AVAILABLE: bool = false;

    pub fn router() -> Router<AppState> {
        Router::new()
    }
}

/// The HTTP origin a viewer reaches a Rerun gRPC URL at: `rerun+http://127.0.0.1:9876/proxy`
/// → `http://127.0.0.1:9876`. On every interface (0.0.0.0, ::) the page puts its own host
/// in the URL, so any host at that port: `http://*:9876`.
#[cfg_attr(not(feature = "viewer"), allow(dead_code))]
fn grpc_origin(url: &str) -> Option<String> {
    let rest = url.strip_prefix("rerun+")?;
    let host = rest.find("://")? + 3;
    let end = rest[host..].find('/').map_or(rest.len(), |i| host + i);
    if end == host {
        return None;
    }
    let origin = &rest[..end];
    for any in ["0.0.0.0:", "[::]:"] {
        if let Some(port) = origin[host..].strip_prefix(any) {
            return Some(format!("{}*:{port}", &origin[..host]));
        }
    }
    Some(origin.to_string())
}

/// 64-bit FNV-1a: an ETag only has to change when the bytes do.
fn fnv1a(data: &[u8]) -> u64 {
    data.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// The types of the files the build writes (anything else is served as bytes).
fn content_type(name: &str) -> &'static str {
    match name.rsplit_once('.').map(|(_, ext)| ext) {
        Some("html") => "text/html; charset=utf-8",
        Some("js" | "mjs") => "text/javascript; charset=utf-8",
        Some("css") => "text/css; charset=utf-8",
        Some("svg") => "image/svg+xml",
        Some("json") => "application/json",
        Some("png") => "image/png",
        Some("ico") => "image/x-icon",
        _ => "application/octet-stream",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn content_types_of_the_built_files() {
        assert_eq!(content_type("index.html"), "text/html; charset=utf-8");
        assert_eq!(content_type("app.js"), "text/javascript; charset=utf-8");
        assert_eq!(content_type("uPlot.min.css"), "text/css; charset=utf-8");
        assert_eq!(content_type("README"), "application/octet-stream");
    }

    /// A binary whose web/dist was never built (rust-embed's `allow_missing` gives an empty
    /// folder) answers `/` with 503 and a page that says how to build the dashboard; the
    /// same when SEALDEM_WEB_DIR names a folder without the files.
    #[tokio::test]
    async fn without_the_built_files_the_page_says_dashboard_not_built() {
        let empty = std::env::temp_dir().join(format!("sealdem-web-empty-{}", std::process::id()));
        std::fs::create_dir_all(&empty).unwrap();
        assert!(contents_in(Some(empty.as_os_str()), "index.html").is_none());
        let resp = index_or_not_built(None);
        assert_eq!(resp.status(), StatusCode::SERVICE_UNAVAILABLE);
        assert_eq!(
            resp.headers()[header::CONTENT_TYPE],
            "text/html; charset=utf-8"
        );
        let body = axum::body::to_bytes(resp.into_body(), 1 << 16)
            .await
            .unwrap();
        let text = String::from_utf8(body.to_vec()).unwrap();
        assert!(text.contains("Dashboard not built"), "{text}");
        assert!(text.contains("scripts/web-build"), "{text}");
        let _ = std::fs::remove_dir(&empty);
    }

    #[test]
    fn the_viewer_may_reach_the_grpc_endpoint_at_its_http_origin() {
        assert_eq!(
            grpc_origin("rerun+http://127.0.0.1:9876/proxy").as_deref(),
            Some("http://127.0.0.1:9876")
        );
        assert_eq!(
            grpc_origin("rerun+https://[::1]:9/proxy").as_deref(),
            Some("https://[::1]:9")
        );
        assert_eq!(
            grpc_origin("rerun+http://0.0.0.0:9876/proxy").as_deref(),
            Some("http://*:9876")
        );
        assert_eq!(
            grpc_origin("rerun+http://[::]:9876/proxy").as_deref(),
            Some("http://*:9876")
        );
        assert_eq!(grpc_origin("http://127.0.0.1:9876/proxy"), None);
        assert_eq!(grpc_origin("rerun+http:///proxy"), None);
    }

    #[test]
    fn only_plain_file_names_are_looked_up() {
        assert!(plain_name("uPlot.min.css"));
        assert!(plain_name("app.js"));
        assert!(!plain_name("../Cargo.toml"));
        assert!(!plain_name(".."));
        assert!(!plain_name("a/b.js"));
        assert!(!plain_name(".gitignore"));
        assert!(!plain_name(""));
    }
}
