//! The routes of spec §5: health, presets, jobs (submit, list, show, series, recording,
//! cancel), the live WebSocket, and the upload of a remote worker's job files. Request bodies are parsed into a validated design
//! before anything is queued; job ids are server-issued and checked before any path is
//! made from them.

use std::sync::atomic::Ordering;

use axum::body::Bytes;
use axum::extract::rejection::BytesRejection;
use axum::extract::ws::rejection::WebSocketUpgradeRejection;
use axum::extract::ws::{CloseFrame, Message, WebSocket, WebSocketUpgrade};
use axum::extract::{DefaultBodyLimit, FromRequestParts, Path, Query, State};
use axum::http::request::Parts;
use axum::http::{HeaderMap, StatusCode, header};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use axum::{Json, Router};
use sealdem_sim::measure::seal::Sample;
use sealdem_sim::scene::seal::{Design, presets};
use serde_json::{Value, json};
use tokio::sync::broadcast::error::RecvError;
use utoipa::OpenApi;
use utoipa_axum::router::OpenApiRouter;
use utoipa_axum::routes;

use super::error::ApiError;
use super::openapi::{AnalyticRequest, ErrorBody, JobSubmission, LiveMessage};
use super::store::{Job, NewJob, Status};
use super::worker::sample_message;
use super::{AppState, EventKind};
use crate::run_cmd::override_design;

/// Largest request body accepted.
pub const BODY_LIMIT: usize = 1024 * 1024;

pub fn router(state: AppState) -> Router {
    let (routes, api) = api_routes().split_for_parts();
    let doc = std::sync::Arc::new(super::openapi::document(&api));
    routes
        .route(
            "/api/openapi.json",
            get(move || {
                let doc = doc.clone();
                async move { Json(doc.as_ref().clone()) }
            }),
        )
        .merge(super::web::router())
        .fallback(|| async { ApiError::NotFound("no such endpoint".into()) })
        .method_not_allowed_fallback(|| async { ApiError::MethodNotAllowed })
        .layer(DefaultBodyLimit::max(BODY_LIMIT))
        .layer(tower_http::trace::TraceLayer::new_for_http())
        .with_state(state)
}

/// Every documented route: registered with axum and entered in the OpenAPI document by
/// the same `routes!` call.
pub fn api_routes() -> OpenApiRouter<AppState> {
    OpenApiRouter::with_openapi(super::openapi::ApiDoc::openapi())
        .routes(routes!(health))
        .routes(routes!(list_presets))
        .routes(routes!(metrics))
        .routes(routes!(analytic_estimate))
        .merge(jobs_router())
        .merge(super::sweeps::router())
}

fn jobs_router() -> OpenApiRouter<AppState> {
    OpenApiRouter::new()
        .routes(routes!(list_jobs, create_job))
        .routes(routes!(show_job))
        .routes(routes!(series))
        .routes(routes!(recording))
        .routes(routes!(stl_parts))
        .routes(routes!(stl_part))
        .routes(routes!(cancel_job))
        .routes(routes!(live))
        .merge(
            // A job's files may be far larger than a request body: no body limit here
            // (the handler caps the size itself).
            OpenApiRouter::new()
                .routes(routes!(upload_file))
                .routes(routes!(upload_stl))
                .layer(DefaultBodyLimit::disable()),
        )
}

/// Proof that the request carries the server's bearer token (or that the server has none).
pub struct Authorized;

impl FromRequestParts<AppState> for Authorized {
    type Rejection = ApiError;

    async fn from_request_parts(parts: &mut Parts, state: &AppState) -> Result<Self, ApiError> {
        let Some(token) = &state.config.token else {
            return Ok(Authorized);
        };
        let header_token = parts
            .headers
            .get(header::AUTHORIZATION)
            .and_then(|v| v.to_str().ok())
            .and_then(|v| v.strip_prefix("Bearer "))
            .map(str::trim);
        // A browser cannot set headers on a WebSocket: the upgrade request may carry the
        // token as `?access_token=` instead (only there, so it stays out of other URLs).
        let is_upgrade = parts
            .headers
            .get(header::UPGRADE)
            .and_then(|v| v.to_str().ok())
            .is_some_and(|v| v.eq_ignore_ascii_case("websocket"));
        let query_token = if is_upgrade {
            Query::<std::collections::HashMap<String, String>>::try_from_uri(&parts.uri)
                .ok()
                .and_then(|Query(mut q)| q.remove("access_token"))
        } else {
            None
        };
        let given = header_token.or(query_token.as_deref());
        match given {
            Some(g) if constant_time_eq(g.as_bytes(), token.as_bytes()) => Ok(Authorized),
            _ => Err(ApiError::Unauthorized),
        }
    }
}

fn constant_time_eq(a: &[u8], b: &[u8]) -> bool {
    a.len() == b.len() && a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
}

/// A new job id: 128 random bits in lowercase hex.
pub fn new_id() -> String {
    format!("{:032x}", rand::random::<u128>())
}

/// Whether `id` has the shape of a server-issued id (only those reach the filesystem).
pub fn valid_id(id: &str) -> bool {
    id.len() == 32 && id.bytes().all(|b| matches!(b, b'0'..=b'9' | b'a'..=b'f'))
}

/// The job of a path id, or 404.
fn find_job(state: &AppState, id: &str) -> Result<Job, ApiError> {
    let missing = || ApiError::NotFound(format!("no job with id '{id}'"));
    if !valid_id(id) {
        return Err(missing());
    }
    state.store.job(id)?.ok_or_else(missing)
}

#[utoipa::path(get, path = "/api/health", tag = "service",
    responses((status = 200, description = "`{\"status\": \"ok\", version, workers, threads_per_job, queue_limit, jobs: {STATUS: count}}`", body = Value)))]
async fn health(State(state): State<AppState>) -> Result<Json<Value>, ApiError> {
    let mut jobs = serde_json::Map::new();
    for (status, n) in state.store.counts()? {
        jobs.insert(status, json!(n));
    }
    Ok(Json(json!({
        "status": "ok",
        "version": env!("CARGO_PKG_VERSION"),
        "workers": state.config.workers,
        "threads_per_job": state.config.threads_per_job,
        "queue_limit": state.config.queue_limit,
        "jobs": jobs,
        // `postgres`: `sealdem worker`s on other hosts may run the jobs.
        "database": if state.store.shared() { "postgres" } else { "embedded" },
        // `rerun --connect URL` shows the jobs as they run; null without --rerun-grpc-port.
        "rerun_grpc_url": state.rerun_grpc_url(),
    })))
}

/// Prometheus text format (version 0.0.4): jobs by status, the queue length, and the
/// simulation throughput of finished jobs (particle-steps and wall seconds in total, and the
/// rate of the latest one).
#[utoipa::path(get, path = "/metrics", tag = "service",
    responses((status = 200, description = "Prometheus text format 0.0.4", content_type = "text/plain", body = String)))]
async fn metrics(State(state): State<AppState>) -> Result<Response, ApiError> {
    let counts: std::collections::BTreeMap<String, u64> =
        state.store.counts()?.into_iter().collect();
    let mut out = String::new();
    out.push_str("# HELP sealdem_jobs Jobs by status.\n# TYPE sealdem_jobs gauge\n");
    for st in ["queued", "running", "done", "failed", "cancelled"] {
        let n = counts.get(st).copied().unwrap_or(0);
        out.push_str(&format!("sealdem_jobs{{status=\"{st}\"}} {n}\n"));
    }
    out.push_str("# HELP sealdem_queue_length Jobs waiting for a worker.\n# TYPE sealdem_queue_length gauge\n");
    out.push_str(&format!(
        "sealdem_queue_length {}\n",
        counts.get("queued").copied().unwrap_or(0)
    ));
    let (mut steps, mut wall, mut latest) = (0.0_f64, 0.0_f64, None::<f64>);
    for j in state.store.jobs()? {
        if j.status != Status::Done {
            continue;
        }
        let Some(job) = state.store.job(&j.id)? else {
            continue;
        };
        let Some(sum) = job.summary else { continue };
        let (Some(p), Some(n), Some(w)) = (
            sum["particles"].as_f64(),
            sum["steps"].as_f64(),
            sum["wall_seconds"].as_f64(),
        ) else {
            continue;
        };
        steps += p * n;
        wall += w;
        // Newest first: the first done job is the latest.
        if latest.is_none() {
            latest = sum["particle_steps_per_second"].as_f64();
        }
    }
    out.push_str("# HELP sealdem_particle_steps_total Particle-steps simulated by finished jobs.\n# TYPE sealdem_particle_steps_total counter\n");
    out.push_str(&format!("sealdem_particle_steps_total {steps}\n"));
    out.push_str("# HELP sealdem_job_wall_seconds_total Wall time of finished jobs.\n# TYPE sealdem_job_wall_seconds_total counter\n");
    out.push_str(&format!("sealdem_job_wall_seconds_total {wall}\n"));
    out.push_str("# HELP sealdem_particle_steps_per_second Throughput of the latest finished job.\n# TYPE sealdem_particle_steps_per_second gauge\n");
    out.push_str(&format!(
        "sealdem_particle_steps_per_second {}\n",
        latest.unwrap_or(0.0)
    ));
    Ok((
        [(
            header::CONTENT_TYPE,
            "text/plain; version=0.0.4; charset=utf-8",
        )],
        out,
    )
        .into_response())
}

#[utoipa::path(get, path = "/api/presets", tag = "designs",
    responses((status = 200, description = "`{NAME: design}`: every built-in design in full", body = Value)))]
async fn list_presets() -> Json<Value> {
    let mut m = serde_json::Map::new();
    for n in presets::NAMES {
        m.insert(
            n.to_string(),
            serde_json::to_value(presets::preset(n).expect("listed")).expect("serialises"),
        );
    }
    Json(Value::Object(m))
}

/// A request body, or the error for one too large (413) or unreadable (400).
pub fn request_body(body: Result<Bytes, BytesRejection>) -> Result<Bytes, ApiError> {
    body.map_err(|r| {
        if r.status() == StatusCode::PAYLOAD_TOO_LARGE {
            ApiError::PayloadTooLarge { limit: BODY_LIMIT }
        } else {
            ApiError::BadRequest(r.body_text())
        }
    })
}

/// The calibration `POST /api/analytic` uses unless the body gives η: made by
/// scripts/reproduce-paper (see docs/paper-sim/README.md).
const CALIBRATION: &str = include_str!("../../../docs/calibration/calibration.json");

/// `POST /api/analytic`: the Eq. 1–4 estimate for a design (the body of a job submission,
/// plus optional `eta_kg_s_per_m3` and `inflow_g_per_s`; defaults from the shipped
/// calibration, which the response reports).
#[utoipa::path(post, path = "/api/analytic", tag = "designs", request_body = AnalyticRequest,
    responses(
        (status = 200, description = "the Eq. 1-4 estimate, with where η and the inflow came from and the calibration's held-out errors", body = Value),
        (status = 400, body = ErrorBody), (status = 422, description = "a field is invalid; each is named by its path", body = ErrorBody)))]
async fn analytic_estimate(body: Result<Bytes, BytesRejection>) -> Result<Json<Value>, ApiError> {
    let body = request_body(body)?;
    let mut v: Value = serde_json::from_slice(&body)
        .map_err(|e| ApiError::BadRequest(format!("the body is not valid JSON: {e}")))?;
    let mut number = |key: &str| -> Result<Option<f64>, ApiError> {
        match v.as_object_mut().and_then(|m| m.remove(key)) {
            None => Ok(None),
            Some(x) => match x.as_f64() {
                Some(f) if f.is_finite() && f >= 0.0 => Ok(Some(f)),
                _ => Err(ApiError::field(
                    key,
                    "must be a finite number, not negative",
                )),
            },
        }
    };
    let eta = number("eta_kg_s_per_m3")?;
    let inflow = number("inflow_g_per_s")?;
    let req = parse_job_request(v.to_string().as_bytes())?;
    let cal: sealdem_sim::scene::seal::analytic::Calibration =
        serde_json::from_str(CALIBRATION).map_err(anyhow::Error::from)?;
    let e = sealdem_sim::scene::seal::analytic::estimate(
        &req.design,
        eta.unwrap_or(cal.eta_kg_s_per_m3),
        inflow.unwrap_or(cal.inflow_g_per_s),
    );
    Ok(Json(json!({
        "design": req.design.name,
        "estimate": e,
        "eta_source": if eta.is_some() { "request" } else { "docs/calibration/calibration.json" },
        "inflow_source": if inflow.is_some() { "request" } else { "docs/calibration/calibration.json (the smooth twin's φ_a)" },
        "calibration": {
            "fitted_on": [cal.smooth.name, cal.spiral.name],
            "held_out": cal.held_out.name,
            "held_out_relative_error": cal.held_out_relative_error,
            "held_out_discharge_relative_error": cal.held_out_discharge_relative_error,
        },
    })))
}

/// A submission parsed and validated: the full design and the preset it came from.
pub struct JobRequest {
    pub design: Design,
    pub preset: Option<String>,
}

/// Parses `{"design": {...}}` or `{"preset": NAME}`, either with `"overrides": {PATH: VALUE}`
/// (dotted paths into the design); every error names its field.
pub fn parse_job_request(body: &[u8]) -> Result<JobRequest, ApiError> {
    let v: Value = serde_json::from_slice(body)
        .map_err(|e| ApiError::BadRequest(format!("the body is not valid JSON: {e}")))?;
    let Value::Object(mut m) = v else {
        return Err(ApiError::BadRequest(
            "the body must be a JSON object: {\"design\": {...}} or {\"preset\": NAME, \"overrides\": {...}}"
                .into(),
        ));
    };
    let unknown: Vec<_> = m
        .keys()
        .filter(|k| !matches!(k.as_str(), "design" | "preset" | "overrides"))
        .map(|k| {
            super::error::ApiError::field(
                k.clone(),
                "unknown field (expected design, preset or overrides)",
            )
        })
        .collect();
    if let Some(e) = unknown.into_iter().next() {
        return Err(e);
    }
    let (design, preset) = match (m.remove("design"), m.remove("preset")) {
        (Some(_), Some(_)) => {
            return Err(ApiError::field(
                "preset",
                "give a design or a preset, not both",
            ));
        }
        (None, None) => {
            return Err(ApiError::field(
                "design",
                "missing: give a design or a preset",
            ));
        }
        (Some(d), None) => (
            Design::from_value(d).map_err(|e| ApiError::Invalid(vec![e]))?,
            None,
        ),
        (None, Some(Value::String(p))) => match presets::preset(&p) {
            Some(d) => (d, Some(p)),
            None => {
                return Err(ApiError::field(
                    "preset",
                    format!(
                        "unknown preset '{p}' (known: {})",
                        presets::NAMES.join(", ")
                    ),
                ));
            }
        },
        (None, Some(_)) => return Err(ApiError::field("preset", "must be a preset name")),
    };
    let sets: Vec<(String, Value)> = match m.remove("overrides") {
        None | Some(Value::Null) => Vec::new(),
        Some(Value::Object(o)) => o.into_iter().collect(),
        Some(_) => {
            return Err(ApiError::field(
                "overrides",
                "must be an object of dotted design paths to values, e.g. {\"run.duration_s\": 0.002}",
            ));
        }
    };
    let design = if sets.is_empty() {
        design.validate().map_err(ApiError::Invalid)?;
        design
    } else {
        override_design(design, &sets).map_err(ApiError::Invalid)?
    };
    Ok(JobRequest { design, preset })
}

#[utoipa::path(post, path = "/api/jobs", tag = "jobs", request_body = JobSubmission,
    security(("bearer" = [])),
    responses(
        (status = 202, description = "queued; `Location` is the job's URL", body = Job),
        (status = 400, body = ErrorBody), (status = 401, body = ErrorBody),
        (status = 413, body = ErrorBody),
        (status = 422, description = "a field is invalid; each is named by its path", body = ErrorBody),
        (status = 429, description = "the queue is full", body = ErrorBody)))]
async fn create_job(
    State(state): State<AppState>,
    _auth: Authorized,
    body: Result<Bytes, BytesRejection>,
) -> Result<Response, ApiError> {
    let body = request_body(body)?;
    let req = parse_job_request(&body)?;
    let id = new_id();
    let design = serde_json::to_value(&req.design).map_err(anyhow::Error::from)?;
    // Registered before it is queued: a live client of a queued job then has a channel.
    state.hub.register(&id);
    let queued = state.store.insert_job(
        &NewJob {
            id: &id,
            name: &req.design.name,
            preset: req.preset.as_deref(),
            design: &design,
            duration_s: req.design.run.duration_s,
        },
        state.config.queue_limit,
    );
    if !matches!(queued, Ok(Some(_))) {
        state.hub.lock().remove(&id);
    }
    let Some(mut job) = queued? else {
        return Err(ApiError::QueueFull {
            limit: state.config.queue_limit,
        });
    };
    state.wake.notify();
    tracing::info!(job = id, name = req.design.name, "job queued");
    job.design = None;
    Ok((
        StatusCode::ACCEPTED,
        [(header::LOCATION, format!("/api/jobs/{id}"))],
        Json(job),
    )
        .into_response())
}

#[utoipa::path(get, path = "/api/jobs", tag = "jobs",
    responses((status = 200, description = "`{\"jobs\": [...]}`, newest first, without summaries and designs", body = Value)))]
async fn list_jobs(State(state): State<AppState>) -> Result<Json<Value>, ApiError> {
    Ok(Json(json!({"jobs": state.store.jobs()?})))
}

#[utoipa::path(get, path = "/api/jobs/{id}", tag = "jobs", params(("id" = String, Path, description = "job id")),
    responses((status = 200, description = "the job with its summary (when finished) and full design", body = Job),
              (status = 404, body = ErrorBody)))]
async fn show_job(
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> Result<Json<Job>, ApiError> {
    Ok(Json(find_job(&state, &id)?))
}

/// `?format=json|csv` of the endpoints that give either.
#[derive(serde::Deserialize)]
pub struct FormatQuery {
    pub format: Option<String>,
}

/// The series so far (from the store, so also of a running job): JSON columns, or the
/// `series.csv` text with `?format=csv`.
#[utoipa::path(get, path = "/api/jobs/{id}/series", tag = "jobs",
    params(("id" = String, Path, description = "job id"),
           ("format" = Option<String>, Query, description = "`json` (default): columns t_s, leakage_g, gap_mass_g, torque_Nm, axial_force_N, ...; `csv`: series.csv")),
    responses((status = 200, description = "the samples so far (also of a running job)", body = Value),
              (status = 400, body = ErrorBody), (status = 404, body = ErrorBody)))]
async fn series(
    State(state): State<AppState>,
    Path(id): Path<String>,
    Query(q): Query<FormatQuery>,
) -> Result<Response, ApiError> {
    find_job(&state, &id)?;
    let samples = state.store.samples(&id, None)?;
    match q.format.as_deref() {
        Some("csv") => {
            // Rows stored by an earlier version have fewer (leading) columns.
            let fields = samples
                .first()
                .map_or(usize::MAX, |s| s.csv.split(',').count());
            let mut text = String::from(Sample::csv_header_for(fields));
            text.push('\n');
            for s in &samples {
                text.push_str(&s.csv);
                text.push('\n');
            }
            Ok(([(header::CONTENT_TYPE, "text/csv; charset=utf-8")], text).into_response())
        }
        None | Some("json") => {
            let mut cols = serde_json::Map::new();
            for k in [
                "t_s",
                "leakage_g",
                "gap_mass_g",
                "torque_Nm",
                "axial_force_N",
            ] {
                cols.insert(k.into(), json!([]));
            }
            for s in &samples {
                for (k, v) in s.json.as_object().into_iter().flatten() {
                    if let Value::Array(a) = cols.entry(k.clone()).or_insert_with(|| json!([])) {
                        a.push(v.clone());
                    }
                }
            }
            Ok(Json(Value::Object(cols)).into_response())
        }
        Some(f) => Err(ApiError::BadRequest(format!(
            "format: unknown format '{f}' (json or csv)"
        ))),
    }
}

#[utoipa::path(get, path = "/api/jobs/{id}/recording.rrd", tag = "jobs", params(("id" = String, Path, description = "job id")),
    responses((status = 200, description = "the job's Rerun recording (open with `rerun FILE`)", content_type = "application/octet-stream", body = Vec<u8>),
              (status = 404, description = "no such job, or it has no recording yet", body = ErrorBody)))]
async fn recording(
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> Result<Response, ApiError> {
    let job = find_job(&state, &id)?;
    let path = state.job_dir(&job.id).join("recording.rrd");
    // Streamed from the file: a long run's recording can be large.
    let file = match tokio::fs::File::open(&path).await {
        Ok(f) => f,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            return Err(ApiError::NotFound(format!(
                "job '{id}' has no recording (it is {}, or was built without recording)",
                job.status.as_str()
            )));
        }
        Err(e) => return Err(e.into()),
    };
    let len = file.metadata().await?.len();
    Ok((
        [
            (header::CONTENT_TYPE, "application/octet-stream".to_string()),
            (header::CONTENT_LENGTH, len.to_string()),
            (
                header::CONTENT_DISPOSITION,
                format!("attachment; filename=\"{id}.rrd\""),
            ),
        ],
        axum::body::Body::from_stream(tokio_util::io::ReaderStream::new(file)),
    )
        .into_response())
}

/// The STL files of a job's parts (the worker writes them into `jobs/<id>/stl/` when the
/// job starts), by name.
fn stl_files(state: &AppState, id: &str) -> std::io::Result<Vec<(String, u64)>> {
    let dir = state.job_dir(id).join("stl");
    let mut out = Vec::new();
    let entries = match std::fs::read_dir(&dir) {
        Ok(e) => e,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(out),
        Err(e) => return Err(e),
    };
    for entry in entries {
        let entry = entry?;
        let name = entry.file_name().to_string_lossy().into_owned();
        if name.ends_with(".stl") && entry.file_type()?.is_file() {
            out.push((name, entry.metadata()?.len()));
        }
    }
    out.sort();
    Ok(out)
}

#[utoipa::path(get, path = "/api/jobs/{id}/stl", tag = "jobs", params(("id" = String, Path, description = "job id")),
    responses((status = 200, description = "`{\"parts\": [{name, file, url, bytes}]}`: the job's parts as binary STL (none before it starts)", body = Value),
              (status = 404, body = ErrorBody)))]
async fn stl_parts(
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> Result<Json<Value>, ApiError> {
    let job = find_job(&state, &id)?;
    let parts: Vec<Value> = stl_files(&state, &job.id)?
        .into_iter()
        .map(|(file, bytes)| {
            json!({"name": file.trim_end_matches(".stl"), "url": format!("/api/jobs/{}/stl/{file}", job.id),
                   "file": file, "bytes": bytes})
        })
        .collect();
    Ok(Json(json!({ "parts": parts })))
}

#[utoipa::path(get, path = "/api/jobs/{id}/stl/{file}", tag = "jobs",
    params(("id" = String, Path, description = "job id"), ("file" = String, Path, description = "a part's file, e.g. `sheath.stl`")),
    responses((status = 200, description = "the part as binary STL", content_type = "model/stl", body = Vec<u8>),
              (status = 404, body = ErrorBody)))]
async fn stl_part(
    State(state): State<AppState>,
    Path((id, file)): Path<(String, String)>,
) -> Result<Response, ApiError> {
    let job = find_job(&state, &id)?;
    // Only a name the listing gives reaches the filesystem.
    if !stl_files(&state, &job.id)?.iter().any(|(f, _)| *f == file) {
        return Err(ApiError::NotFound(format!(
            "job '{id}' has no part '{file}'"
        )));
    }
    let bytes = tokio::fs::read(state.job_dir(&job.id).join("stl").join(&file)).await?;
    Ok((
        [
            (header::CONTENT_TYPE, "model/stl".to_string()),
            (
                header::CONTENT_DISPOSITION,
                format!("attachment; filename=\"{}-{file}\"", &job.id[..8]),
            ),
        ],
        bytes,
    )
        .into_response())
}

#[utoipa::path(post, path = "/api/jobs/{id}/cancel", tag = "jobs", params(("id" = String, Path, description = "job id")),
    security(("bearer" = [])),
    responses((status = 202, description = "cancelled (queued) or asked to stop (running)", body = Job),
              (status = 401, body = ErrorBody), (status = 404, body = ErrorBody),
              (status = 409, description = "the job has already ended", body = ErrorBody)))]
async fn cancel_job(
    State(state): State<AppState>,
    _auth: Authorized,
    Path(id): Path<String>,
) -> Result<Response, ApiError> {
    let job = find_job(&state, &id)?;
    if !cancel(&state, &job.id)? {
        return Err(ApiError::Conflict(format!(
            "job '{id}' is {} and cannot be cancelled",
            job.status.as_str()
        )));
    }
    tracing::info!(job = id, "cancel requested");
    let mut job = find_job(&state, &id)?;
    job.design = None;
    Ok((StatusCode::ACCEPTED, Json(job)).into_response())
}

/// Cancels a queued job at once, or asks a running one to stop; false if the job has
/// already ended.
pub fn cancel(state: &AppState, id: &str) -> Result<bool, ApiError> {
    let mut hub = state.hub.lock();
    if state.store.cancel_queued(id)? {
        if let Some(live) = hub.remove(id) {
            live.send(
                EventKind::Status(Status::Cancelled),
                json!({"type": "status", "id": id, "status": "cancelled", "error": null}),
            );
        }
        Ok(true)
    } else if state.store.request_cancel(id)? {
        // A worker of this server stops at once; one on another host at its next heartbeat.
        if let Some(live) = hub.get(id) {
            live.cancel.store(true, Ordering::SeqCst);
        }
        Ok(true)
    } else {
        Ok(false)
    }
}

/// Largest job file a worker may send.
pub const FILE_LIMIT: u64 = 64 << 30;

/// Whether `name` may be a file of a job folder: a plain name (letters, digits, `._-`),
/// not hidden, not a temporary `.part`.
pub fn valid_file_name(name: &str) -> bool {
    (1..=100).contains(&name.len())
        && !name.starts_with('.')
        && !name.ends_with(".part")
        && name
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || matches!(b, b'.' | b'_' | b'-'))
}

/// A `sealdem worker` on another host sends one file of a job it ran (`series.csv`,
/// `summary.json`, `recording.rrd`, velocity maps, ...) into the job's folder, so the
/// download endpoints serve it as for a job run here. Only the job's current claim may:
/// the job is running, as the attempt of the worker the headers name.
#[utoipa::path(put, path = "/api/jobs/{id}/files/{name}", tag = "workers",
    params(("id" = String, Path, description = "job id"),
           ("name" = String, Path, description = "the file's name in the job folder, e.g. `summary.json`"),
           ("x-sealdem-worker" = String, Header, description = "the uploading worker's name"),
           ("x-sealdem-attempt" = u32, Header, description = "the attempt of the job it ran")),
    request_body(content = Vec<u8>, content_type = "application/octet-stream", description = "the file"),
    security(("bearer" = [])),
    responses((status = 204, description = "stored"),
              (status = 400, body = ErrorBody), (status = 401, body = ErrorBody), (status = 404, body = ErrorBody),
              (status = 409, description = "the job is not running as this worker's attempt", body = ErrorBody),
              (status = 413, body = ErrorBody)))]
async fn upload_file(
    State(state): State<AppState>,
    _auth: Authorized,
    Path((id, name)): Path<(String, String)>,
    headers: HeaderMap,
    body: axum::body::Body,
) -> Result<StatusCode, ApiError> {
    receive_file(&state, &id, &name, None, &headers, body).await
}

/// A `sealdem worker` on another host sends one STL part of a job it ran into the job's
/// `stl/` folder, which `GET /api/jobs/{id}/stl` lists. The same rules as for the job's
/// other files.
#[utoipa::path(put, path = "/api/jobs/{id}/files/stl/{name}", tag = "workers",
    params(("id" = String, Path, description = "job id"),
           ("name" = String, Path, description = "the part's file, e.g. `sheath.stl`"),
           ("x-sealdem-worker" = String, Header, description = "the uploading worker's name"),
           ("x-sealdem-attempt" = u32, Header, description = "the attempt of the job it ran")),
    request_body(content = Vec<u8>, content_type = "application/octet-stream", description = "the part as binary STL"),
    security(("bearer" = [])),
    responses((status = 204, description = "stored"),
              (status = 400, body = ErrorBody), (status = 401, body = ErrorBody), (status = 404, body = ErrorBody),
              (status = 409, description = "the job is not running as this worker's attempt", body = ErrorBody),
              (status = 413, body = ErrorBody)))]
async fn upload_stl(
    State(state): State<AppState>,
    _auth: Authorized,
    Path((id, name)): Path<(String, String)>,
    headers: HeaderMap,
    body: axum::body::Body,
) -> Result<StatusCode, ApiError> {
    if !name.ends_with(".stl") {
        return Err(ApiError::BadRequest(format!(
            "name: '{name}' is not an STL part (it must end in .stl)"
        )));
    }
    receive_file(&state, &id, &name, Some("stl"), &headers, body).await
}

/// Stores an uploaded job file as `name` in the job's folder (or its `sub` folder), if the
/// headers name the job's current claim.
async fn receive_file(
    state: &AppState,
    id: &str,
    name: &str,
    sub: Option<&str>,
    headers: &HeaderMap,
    body: axum::body::Body,
) -> Result<StatusCode, ApiError> {
    let job = find_job(state, id)?;
    if !valid_file_name(name) {
        return Err(ApiError::BadRequest(format!(
            "name: '{name}' is not a job file name (letters, digits, '.', '_', '-')"
        )));
    }
    let header = |h: &str| headers.get(h).and_then(|v| v.to_str().ok());
    let worker = header(super::remote::WORKER_HEADER);
    let attempt = header(super::remote::ATTEMPT_HEADER).and_then(|a| a.parse::<u32>().ok());
    let (Some(worker), Some(attempt)) = (worker, attempt) else {
        return Err(ApiError::BadRequest(format!(
            "the {} and {} headers are required",
            super::remote::WORKER_HEADER,
            super::remote::ATTEMPT_HEADER
        )));
    };
    if job.status != Status::Running
        || job.worker.as_deref() != Some(worker)
        || job.attempts != attempt
    {
        return Err(ApiError::Conflict(format!(
            "job '{id}' is not running as attempt {attempt} of worker '{worker}'"
        )));
    }
    let dir = match sub {
        Some(sub) => state.job_dir(&job.id).join(sub),
        None => state.job_dir(&job.id),
    };
    tokio::fs::create_dir_all(&dir).await?;
    // Written under a temporary name, renamed once complete.
    let part = dir.join(format!("{name}.part"));
    let mut file = tokio::fs::File::create(&part).await?;
    let mut body = body;
    let mut len: u64 = 0;
    let written: Result<(), ApiError> = async {
        use http_body_util::BodyExt;
        use tokio::io::AsyncWriteExt;
        while let Some(frame) = body.frame().await {
            let frame =
                frame.map_err(|e| ApiError::BadRequest(format!("reading the body: {e}")))?;
            if let Ok(data) = frame.into_data() {
                len += data.len() as u64;
                if len > FILE_LIMIT {
                    return Err(ApiError::PayloadTooLarge {
                        limit: FILE_LIMIT as usize,
                    });
                }
                file.write_all(&data).await?;
            }
        }
        file.flush().await?;
        Ok(())
    }
    .await;
    drop(file);
    if let Err(e) = written {
        let _ = tokio::fs::remove_file(&part).await;
        return Err(e);
    }
    tokio::fs::rename(&part, dir.join(name)).await?;
    tracing::info!(
        job = id,
        file = name,
        bytes = len,
        worker,
        "job file received"
    );
    Ok(StatusCode::NO_CONTENT)
}

/// The live stream: the samples so far from the store, the current status, then every
/// event as it happens until the job ends. A client that falls more than
/// `CLIENT_BUFFER` messages behind is dropped; the worker never waits for it.
#[utoipa::path(get, path = "/api/jobs/{id}/live", tag = "jobs",
    description = "WebSocket. JSON text messages: `sample` (every sample so far first, then each as it comes), `status`, `progress`; closed with 1000 when the job ends, 1008 if the client falls more than 1024 messages behind. The token (if the server has one) as `Authorization: Bearer` or, for browsers, `?access_token=`.",
    params(("id" = String, Path, description = "job id"),
           ("access_token" = Option<String>, Query, description = "the bearer token, for clients that cannot send headers")),
    security(("bearer" = [])),
    responses((status = 101, description = "switching to the WebSocket protocol", body = LiveMessage),
              (status = 400, description = "not a WebSocket upgrade", body = ErrorBody),
              (status = 401, body = ErrorBody), (status = 404, body = ErrorBody)))]
async fn live(
    State(state): State<AppState>,
    _auth: Authorized,
    Path(id): Path<String>,
    ws: Result<WebSocketUpgrade, WebSocketUpgradeRejection>,
) -> Result<Response, ApiError> {
    let job = find_job(&state, &id)?;
    let ws = ws.map_err(|r| {
        ApiError::BadRequest(format!(
            "this endpoint is a WebSocket (connect with ws://): {}",
            r.body_text()
        ))
    })?;
    Ok(ws.on_upgrade(move |socket| async move {
        if let Err(e) = stream_job(state, job.id.clone(), socket).await {
            tracing::debug!(job = job.id, error = format!("{e:#}"), "live client gone");
        }
    }))
}

async fn stream_job(state: AppState, id: String, mut socket: WebSocket) -> anyhow::Result<()> {
    // Subscribe first, then read the store: nothing falls between the two.
    let mut rx = state.hub.get(&id).map(|l| l.tx.subscribe());
    let backlog = state.store.samples(&id, None)?;
    let mut last: Option<u64> = None;
    for s in &backlog {
        socket.send(text(&sample_message(s.index, &s.json))).await?;
        last = Some(s.index);
    }
    let job = state
        .store
        .job(&id)?
        .ok_or_else(|| anyhow::anyhow!("job vanished"))?;
    let status_msg = json!({"type": "status", "id": id, "status": job.status, "error": job.error,
                            "attempts": job.attempts});
    socket.send(text(&status_msg)).await?;
    if job.status == Status::Running {
        socket
            .send(text(&json!({"type": "progress", "progress": job.progress,
                               "sim_time_s": job.sim_time_s, "eta_s": job.eta_s})))
            .await?;
    }
    let rx = match (&mut rx, job.status.is_final()) {
        (Some(rx), false) => rx,
        _ => return close(socket, 1000, "job ended").await,
    };
    loop {
        tokio::select! {
            incoming = socket.recv() => match incoming {
                None | Some(Err(_)) | Some(Ok(Message::Close(_))) => return Ok(()),
                Some(Ok(_)) => {}
            },
            ev = rx.recv() => match ev {
                Ok(ev) => {
                    if let EventKind::Sample(i) = ev.kind {
                        if last.is_some_and(|l| i <= l) {
                            continue;
                        }
                        last = Some(i);
                    }
                    socket.send(Message::Text(ev.text.as_ref().into())).await?;
                    if let EventKind::Status(s) = ev.kind {
                        if s.is_final() {
                            return close(socket, 1000, "job ended").await;
                        }
                    }
                }
                Err(RecvError::Lagged(n)) => {
                    tracing::info!(job = id, missed = n, "live client too slow; dropped");
                    return close(socket, 1008, "client too slow: fell behind the live stream").await;
                }
                Err(RecvError::Closed) => {
                    // The job left the hub; its final status is in the store.
                    if let Some(j) = state.store.job(&id)? {
                        let m = json!({"type": "status", "id": id, "status": j.status, "error": j.error});
                        socket.send(text(&m)).await?;
                    }
                    return close(socket, 1000, "job ended").await;
                }
            },
        }
    }
}

fn text(v: &Value) -> Message {
    Message::Text(v.to_string().into())
}

async fn close(mut socket: WebSocket, code: u16, reason: &'static str) -> anyhow::Result<()> {
    socket
        .send(Message::Close(Some(CloseFrame {
            code,
            reason: reason.into(),
        })))
        .await?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fields(body: &str) -> Vec<String> {
        match parse_job_request(body.as_bytes()) {
            Err(ApiError::Invalid(f)) => f.into_iter().map(|e| e.path).collect(),
            Err(e) => panic!("{body}: not a field error: {e:?}"),
            Ok(_) => panic!("{body}: accepted"),
        }
    }

    #[test]
    fn job_requests_name_the_bad_field() {
        let ok = parse_job_request(br#"{"preset":"quick","overrides":{"run.duration_s":0.002}}"#)
            .unwrap();
        assert_eq!(ok.design.run.duration_s, 0.002);
        assert_eq!(ok.preset.as_deref(), Some("quick"));
        assert_eq!(
            fields(r#"{"preset":"quick","overrides":{"run.duration_s":-1}}"#),
            ["design.run.duration_s"]
        );
        assert_eq!(
            fields(r#"{"preset":"quick","overrides":{"run.durration_s":1}}"#),
            ["design.run.durration_s"]
        );
        assert_eq!(
            fields(r#"{"design":{"gap":{"slot_mm":0.05,"colour":"red"}}}"#),
            ["design.gap.colour"]
        );
        assert_eq!(fields(r#"{"preset":"nope"}"#), ["preset"]);
        assert_eq!(fields(r#"{}"#), ["design"]);
        assert_eq!(fields(r#"{"preset":"quick","extra":1}"#), ["extra"]);
        assert!(matches!(
            parse_job_request(b"[1]"),
            Err(ApiError::BadRequest(_))
        ));
    }

    /// The body limit, in process (over a socket the client may see the connection close
    /// before it has sent the whole body).
    #[tokio::test]
    async fn a_body_over_the_limit_gets_413_in_the_error_shape() {
        use tower::ServiceExt;
        let dir = std::env::temp_dir().join(format!("sealdem-api-{}-limit", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let config = super::super::Config::new(
            "127.0.0.1:0".parse().unwrap(),
            dir.clone(),
            1,
            Some(1),
            10,
            None,
        )
        .unwrap();
        let app = super::super::Application::build(config).await.unwrap();
        let body = format!(
            r#"{{"design":{{"description":"{}"}}}}"#,
            "x".repeat(BODY_LIMIT)
        );
        let req = axum::http::Request::post("/api/jobs")
            .header("content-type", "application/json")
            .body(axum::body::Body::from(body))
            .unwrap();
        let resp = router(app.state().clone()).oneshot(req).await.unwrap();
        assert_eq!(resp.status(), StatusCode::PAYLOAD_TOO_LARGE);
        let bytes = axum::body::to_bytes(resp.into_body(), 1 << 20)
            .await
            .unwrap();
        let v: Value = serde_json::from_slice(&bytes).unwrap();
        assert_eq!(v["error"]["code"], "payload_too_large", "{v}");
        assert!(app.state().store.jobs().unwrap().is_empty());
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn only_plain_job_file_names_are_accepted() {
        for ok in [
            "summary.json",
            "series.csv",
            "recording.rrd",
            "velocity_r_z.svg",
        ] {
            assert!(valid_file_name(ok), "{ok}");
        }
        for bad in [
            "",
            "../x",
            "a/b",
            ".hidden",
            "recording.rrd.part",
            "a b",
            "x\\y",
        ] {
            assert!(!valid_file_name(bad), "{bad:?}");
        }
    }

    #[test]
    fn only_server_shaped_ids_are_valid() {
        assert!(valid_id(&new_id()));
        assert!(!valid_id("../../etc/passwd"));
        assert!(!valid_id(&"A".repeat(32)));
        assert!(!valid_id("abc"));
    }
}
