//! Sweeps (spec §5): one base design (or preset, with overrides) and `vary`, dotted design
//! paths each with a list of values; the cartesian product becomes one queued job per
//! combination, inserted all together or not at all. `GET /api/sweeps/{id}` shows the
//! jobs and, for the finished ones, their summaries side by side (JSON, or CSV with
//! `?format=csv`).

use axum::Json;
use axum::body::Bytes;
use axum::extract::rejection::BytesRejection;
use axum::extract::{Path, Query, State};
use axum::http::{StatusCode, header};
use axum::response::{IntoResponse, Response};
use sealdem_sim::scene::seal::Design;
use sealdem_sim::scene::seal::design::FieldError;
use serde_json::{Value, json};
use utoipa_axum::router::OpenApiRouter;
use utoipa_axum::routes;

use super::AppState;
use super::api::{
    Authorized, FormatQuery, JobRequest, new_id, parse_job_request, request_body, valid_id,
};
use super::error::ApiError;
use super::openapi::{ErrorBody, SweepSubmission};
use super::store::{NewJob, Sweep, SweepPoint};
use crate::plot::csv_field;
use crate::run_cmd::override_design;

/// Most jobs one sweep may create.
pub const MAX_SWEEP_JOBS: usize = 256;

/// The summary entries a sweep shows side by side (the job's summary.json keys).
pub const SUMMARY_COLUMNS: [&str; 8] = [
    "leakage_g",
    "leakage_rate_g_per_s",
    "final_gap_mass_g",
    "mean_torque_Nm",
    "mean_axial_force_N",
    "particles",
    "wall_seconds",
    "particle_steps_per_second",
];

pub fn router() -> OpenApiRouter<AppState> {
    OpenApiRouter::new()
        .routes(routes!(list_sweeps, create_sweep))
        .routes(routes!(show_sweep))
        .routes(routes!(cancel_sweep))
}

/// A sweep request parsed and validated: the base, the varied paths in order (the first
/// varies slowest) and one validated design per combination with its point.
pub struct SweepRequest {
    pub base: JobRequest,
    /// The request without `vary` (preset or design, and overrides), as given.
    pub base_request: Value,
    pub vary: Vec<(String, Vec<Value>)>,
    pub points: Vec<(Value, Design)>,
}

/// Parses `{"preset" | "design", "overrides"?, "vary": {PATH: [VALUES...]}}`. Every value
/// is checked on its own first (errors at `vary.PATH[i]`), then every combination (errors
/// at `vary`, naming the combination).
pub fn parse_sweep_request(body: &[u8]) -> Result<SweepRequest, ApiError> {
    let v: Value = serde_json::from_slice(body)
        .map_err(|e| ApiError::BadRequest(format!("the body is not valid JSON: {e}")))?;
    let Value::Object(mut m) = v else {
        return Err(ApiError::BadRequest(
            "the body must be a JSON object: {\"preset\": NAME, \"vary\": {PATH: [VALUES]}}".into(),
        ));
    };
    let vary = match m.remove("vary") {
        None => {
            return Err(ApiError::field(
                "vary",
                "missing: give {\"vary\": {\"<design path>\": [values...]}}",
            ));
        }
        Some(Value::Object(o)) if !o.is_empty() => o,
        Some(_) => {
            return Err(ApiError::field(
                "vary",
                "must be a non-empty object of dotted design paths to arrays of values, e.g. {\"sheath.helix_angle_deg\": [7, 10, 14]}",
            ));
        }
    };
    let base_request = Value::Object(m);
    let base = parse_job_request(base_request.to_string().as_bytes())?;
    let mut errors = Vec::new();
    let mut axes = Vec::new();
    let mut total: usize = 1;
    for (path, values) in vary {
        let key = format!("vary.{path}");
        let Value::Array(values) = values else {
            errors.push(FieldError {
                path: key,
                message: "must be an array of values".into(),
            });
            continue;
        };
        if values.is_empty() {
            errors.push(FieldError {
                path: key,
                message: "must have at least one value".into(),
            });
            continue;
        }
        for (i, x) in values.iter().enumerate() {
            if let Err(es) = override_design(base.design.clone(), &[(path.clone(), x.clone())]) {
                errors.extend(es.into_iter().map(|e| FieldError {
                    path: format!("{key}[{i}]"),
                    message: format!("{}: {}", e.path, e.message),
                }));
            }
        }
        total = total.saturating_mul(values.len());
        axes.push((path, values));
    }
    if !errors.is_empty() {
        return Err(ApiError::Invalid(errors));
    }
    if total > MAX_SWEEP_JOBS {
        return Err(ApiError::field(
            "vary",
            format!("{total} combinations; a sweep may have at most {MAX_SWEEP_JOBS}"),
        ));
    }
    let mut points = Vec::with_capacity(total);
    for k in 0..total {
        let mut sets = Vec::with_capacity(axes.len());
        let mut rest = k;
        for (path, values) in axes.iter().rev() {
            sets.push((path.clone(), values[rest % values.len()].clone()));
            rest /= values.len();
        }
        sets.reverse();
        let label = sets
            .iter()
            .map(|(p, v)| format!("{}={v}", p.rsplit('.').next().unwrap_or(p)))
            .collect::<Vec<_>>()
            .join(", ");
        let point = Value::Object(sets.iter().cloned().collect());
        let mut all = sets;
        all.push((
            "name".into(),
            json!(format!("{} [{label}]", base.design.name)),
        ));
        match override_design(base.design.clone(), &all) {
            Ok(d) => points.push((point, d)),
            Err(es) => errors.extend(es.into_iter().map(|e| FieldError {
                path: "vary".into(),
                message: format!("the combination {label}: {}: {}", e.path, e.message),
            })),
        }
    }
    if !errors.is_empty() {
        return Err(ApiError::Invalid(errors));
    }
    Ok(SweepRequest {
        base,
        base_request,
        vary: axes,
        points,
    })
}

#[utoipa::path(post, path = "/api/sweeps", tag = "sweeps", request_body = SweepSubmission,
    security(("bearer" = [])),
    responses(
        (status = 202, description = "`{id, name, vary, jobs: [{id, point, status}]}`; every job queued", body = Value),
        (status = 400, body = ErrorBody), (status = 401, body = ErrorBody), (status = 413, body = ErrorBody),
        (status = 422, description = "a value (`vary.PATH[i]`) or a combination (`vary`) is invalid", body = ErrorBody),
        (status = 429, description = "the queue cannot take every job of the sweep; none was queued", body = ErrorBody)))]
async fn create_sweep(
    State(state): State<AppState>,
    _auth: Authorized,
    body: Result<Bytes, BytesRejection>,
) -> Result<Response, ApiError> {
    let body = request_body(body)?;
    let req = parse_sweep_request(&body)?;
    let id = new_id();
    let ids: Vec<String> = req.points.iter().map(|_| new_id()).collect();
    let designs: Vec<Value> = req
        .points
        .iter()
        .map(|(_, d)| serde_json::to_value(d))
        .collect::<Result<_, _>>()
        .map_err(anyhow::Error::from)?;
    let jobs: Vec<NewJob<'_>> = req
        .points
        .iter()
        .zip(&ids)
        .zip(&designs)
        .map(|(((_, d), id), design)| NewJob {
            id,
            name: &d.name,
            preset: req.base.preset.as_deref(),
            design,
            duration_s: d.run.duration_s,
        })
        .collect();
    let sweep = Sweep {
        id: id.clone(),
        name: req.base.design.name.clone(),
        created_at: super::store::now(),
        request: req.base_request.clone(),
        vary: Value::Object(
            req.vary
                .iter()
                .map(|(p, v)| (p.clone(), Value::Array(v.clone())))
                .collect(),
        ),
        jobs: req
            .points
            .iter()
            .zip(&ids)
            .map(|((point, _), job_id)| SweepPoint {
                job_id: job_id.clone(),
                point: point.clone(),
            })
            .collect(),
    };
    // Registered before they are queued: a live client of a queued job then has a channel.
    for j in &ids {
        state.hub.register(j);
    }
    let inserted = state
        .store
        .insert_sweep(&sweep, &jobs, state.config.queue_limit);
    if !matches!(inserted, Ok(true)) {
        let mut hub = state.hub.lock();
        for j in &ids {
            hub.remove(j);
        }
    }
    if !inserted? {
        return Err(ApiError::QueueFull {
            limit: state.config.queue_limit,
        });
    }
    state.wake.notify();
    tracing::info!(
        sweep = id,
        jobs = ids.len(),
        name = sweep.name,
        "sweep queued"
    );
    Ok((
        StatusCode::ACCEPTED,
        [(header::LOCATION, format!("/api/sweeps/{id}"))],
        Json(json!({
            "id": id,
            "name": sweep.name,
            "vary": sweep.vary,
            "jobs": sweep.jobs.iter().map(|p| json!({"id": p.job_id, "point": p.point, "status": "queued"})).collect::<Vec<_>>(),
        })),
    )
        .into_response())
}

fn find_sweep(state: &AppState, id: &str) -> Result<Sweep, ApiError> {
    let missing = || ApiError::NotFound(format!("no sweep with id '{id}'"));
    if !valid_id(id) {
        return Err(missing());
    }
    state.store.sweep(id)?.ok_or_else(missing)
}

/// The sweep's jobs with their points, status and (when done) the summary entries of
/// `SUMMARY_COLUMNS`, plus the same as one table.
pub fn sweep_report(state: &AppState, sweep: &Sweep) -> Result<Value, ApiError> {
    let paths: Vec<String> = sweep
        .vary
        .as_object()
        .map(|o| o.keys().cloned().collect())
        .unwrap_or_default();
    let mut columns: Vec<String> = vec!["job_id".into(), "status".into()];
    columns.extend(paths.iter().cloned());
    columns.extend(SUMMARY_COLUMNS.iter().map(|c| c.to_string()));
    let mut rows = Vec::new();
    let mut jobs = Vec::new();
    let mut counts = serde_json::Map::new();
    for p in &sweep.jobs {
        let Some(job) = state.store.job(&p.job_id)? else {
            continue;
        };
        let status = job.status.as_str();
        let n = counts.get(status).and_then(Value::as_u64).unwrap_or(0);
        counts.insert(status.into(), json!(n + 1));
        let summary: serde_json::Map<String, Value> = match &job.summary {
            Some(s) => SUMMARY_COLUMNS
                .iter()
                .map(|c| (c.to_string(), s.get(*c).cloned().unwrap_or(Value::Null)))
                .collect(),
            None => serde_json::Map::new(),
        };
        let mut row = vec![json!(job.id), json!(status)];
        row.extend(
            paths
                .iter()
                .map(|k| p.point.get(k).cloned().unwrap_or(Value::Null)),
        );
        row.extend(
            SUMMARY_COLUMNS
                .iter()
                .map(|c| summary.get(*c).cloned().unwrap_or(Value::Null)),
        );
        rows.push(Value::Array(row));
        jobs.push(json!({
            "id": job.id,
            "name": job.name,
            "status": job.status,
            "progress": job.progress,
            "eta_s": job.eta_s,
            "error": job.error,
            "point": p.point,
            "summary": if job.summary.is_some() { Value::Object(summary) } else { Value::Null },
        }));
    }
    Ok(json!({
        "id": sweep.id,
        "name": sweep.name,
        "created_at": sweep.created_at,
        "request": sweep.request,
        "vary": sweep.vary,
        "counts": counts,
        "jobs": jobs,
        "table": {"columns": columns, "rows": rows},
    }))
}

#[utoipa::path(get, path = "/api/sweeps/{id}", tag = "sweeps",
    params(("id" = String, Path, description = "sweep id"),
           ("format" = Option<String>, Query, description = "`json` (default) or `csv` (the table only)")),
    responses((status = 200, description = "`{id, name, request, vary, counts, jobs: [{id, status, progress, point, summary}], table: {columns, rows}}`: the finished jobs' summaries side by side", body = Value),
              (status = 400, body = ErrorBody), (status = 404, body = ErrorBody)))]
async fn show_sweep(
    State(state): State<AppState>,
    Path(id): Path<String>,
    Query(q): Query<FormatQuery>,
) -> Result<Response, ApiError> {
    let sweep = find_sweep(&state, &id)?;
    let report = sweep_report(&state, &sweep)?;
    match q.format.as_deref() {
        None | Some("json") => Ok(Json(report).into_response()),
        Some("csv") => {
            let cell = |v: &Value| match v {
                Value::Null => String::new(),
                Value::String(s) => csv_field(s),
                other => csv_field(&other.to_string()),
            };
            let mut text = String::new();
            let t = &report["table"];
            let line = |vals: &[Value]| vals.iter().map(cell).collect::<Vec<_>>().join(",");
            text.push_str(&line(t["columns"].as_array().map_or(&[][..], |a| a)));
            text.push('\n');
            for r in t["rows"].as_array().into_iter().flatten() {
                text.push_str(&line(r.as_array().map_or(&[][..], |a| a)));
                text.push('\n');
            }
            Ok(([(header::CONTENT_TYPE, "text/csv; charset=utf-8")], text).into_response())
        }
        Some(f) => Err(ApiError::BadRequest(format!(
            "format: unknown format '{f}' (json or csv)"
        ))),
    }
}

#[utoipa::path(get, path = "/api/sweeps", tag = "sweeps",
    responses((status = 200, description = "`{\"sweeps\": [{id, name, created_at, vary, jobs}]}`, newest first", body = Value)))]
async fn list_sweeps(State(state): State<AppState>) -> Result<Json<Value>, ApiError> {
    let mut out = Vec::new();
    for id in state.store.sweep_ids()? {
        if let Some(s) = state.store.sweep(&id)? {
            out.push(
                json!({"id": s.id, "name": s.name, "created_at": s.created_at,
                            "vary": s.vary, "jobs": s.jobs.len()}),
            );
        }
    }
    Ok(Json(json!({ "sweeps": out })))
}

/// Cancels every job of the sweep that is still queued or running.
#[utoipa::path(post, path = "/api/sweeps/{id}/cancel", tag = "sweeps", params(("id" = String, Path, description = "sweep id")),
    security(("bearer" = [])),
    responses((status = 202, description = "the sweep's report after its unfinished jobs were cancelled", body = Value),
              (status = 401, body = ErrorBody), (status = 404, body = ErrorBody)))]
async fn cancel_sweep(
    State(state): State<AppState>,
    _auth: Authorized,
    Path(id): Path<String>,
) -> Result<Response, ApiError> {
    let sweep = find_sweep(&state, &id)?;
    let mut cancelled = 0;
    for p in &sweep.jobs {
        if super::api::cancel(&state, &p.job_id)? {
            cancelled += 1;
        }
    }
    tracing::info!(sweep = id, cancelled, "sweep cancel requested");
    let report = sweep_report(&state, &sweep)?;
    Ok((StatusCode::ACCEPTED, Json(report)).into_response())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fields(body: &str) -> Vec<String> {
        match parse_sweep_request(body.as_bytes()) {
            Err(ApiError::Invalid(f)) => f.into_iter().map(|e| e.path).collect(),
            Err(e) => panic!("{body}: not a field error: {e:?}"),
            Ok(_) => panic!("{body}: accepted"),
        }
    }

    #[test]
    fn a_sweep_is_the_cartesian_product_with_the_first_path_slowest() {
        let r = parse_sweep_request(
            br#"{"preset":"quick","overrides":{"run.duration_s":0.002},
                 "vary":{"run.seed":[1,2,3],"sheath.vibration_hz":[0,5]}}"#,
        )
        .unwrap();
        assert_eq!(r.points.len(), 6);
        let seeds: Vec<u64> = r.points.iter().map(|(_, d)| d.run.seed).collect();
        assert_eq!(seeds, [1, 1, 2, 2, 3, 3]);
        let hz: Vec<f64> = r
            .points
            .iter()
            .map(|(_, d)| d.sheath.vibration_hz)
            .collect();
        assert_eq!(hz, [0.0, 5.0, 0.0, 5.0, 0.0, 5.0]);
        assert!(r.points.iter().all(|(_, d)| d.run.duration_s == 0.002));
        assert_eq!(
            r.points[3].0,
            json!({"run.seed": 2, "sheath.vibration_hz": 5})
        );
        assert_eq!(r.points[3].1.name, "quick [seed=2, vibration_hz=5]");
    }

    #[test]
    fn sweep_errors_name_the_path_and_the_value() {
        assert_eq!(fields(r#"{"preset":"quick"}"#), ["vary"]);
        assert_eq!(fields(r#"{"preset":"quick","vary":{}}"#), ["vary"]);
        assert_eq!(
            fields(r#"{"preset":"quick","vary":{"run.duration_s":[0.001,-1]}}"#),
            ["vary.run.duration_s[1]"]
        );
        assert_eq!(
            fields(r#"{"preset":"quick","vary":{"run.nope":[1]}}"#),
            ["vary.run.nope[0]"]
        );
        assert_eq!(
            fields(r#"{"preset":"quick","vary":{"run.seed":3}}"#),
            ["vary.run.seed"]
        );
        let many: Vec<u32> = (0..17).collect();
        let body =
            json!({"preset": "quick", "vary": {"run.seed": many, "sheath.vibration_hz": many}});
        assert_eq!(fields(&body.to_string()), ["vary"]);
        assert_eq!(
            fields(r#"{"preset":"nope","vary":{"run.seed":[1]}}"#),
            ["preset"]
        );
    }
}
