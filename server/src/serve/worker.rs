//! Job workers: OS threads (never async tasks), each with its own rayon pool, each a loop
//! around one [`try_execute_job`] step: claim the oldest queued job, run it with
//! `run_cmd::run_recorded` (recording.rrd, and the server's Rerun gRPC endpoint if it has
//! one, recording id = job id), store every sample as it arrives and fan it out to the job's
//! WebSocket clients, record how it ended.

use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::Duration;

use sealdem_sim::measure::seal::Sample;
use sealdem_sim::scene::seal::Design;
use serde_json::json;

use super::store::{Status, StoredSample};
use super::{AppState, EventKind, LiveJob, Shared};
use crate::run_cmd::{Progress, RecordingOptions, run_recorded};

/// Starts `config.workers` worker threads.
pub fn spawn_workers(state: &AppState) -> anyhow::Result<Vec<std::thread::JoinHandle<()>>> {
    let mut handles = Vec::new();
    for w in 0..state.config.workers {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(state.config.threads_per_job)
            .thread_name(move |i| format!("sealdem-job{w}-{i}"))
            .build()?;
        let state = state.clone();
        handles.push(
            std::thread::Builder::new()
                .name(format!("sealdem-worker{w}"))
                .spawn(move || worker_loop(&state, &pool))?,
        );
    }
    Ok(handles)
}

fn worker_loop(state: &Shared, pool: &rayon::ThreadPool) {
    while !state.stop.load(Ordering::SeqCst) {
        match try_execute_job(state, pool) {
            Ok(true) => {}
            Ok(false) => state.wake.wait(Duration::from_millis(500)),
            Err(e) => {
                tracing::error!(error = format!("{e:#}"), "worker step failed");
                std::thread::sleep(Duration::from_secs(1));
            }
        }
    }
}

/// Runs the oldest queued job to its end on `pool`; false if no job was waiting.
pub fn try_execute_job(state: &Shared, pool: &rayon::ThreadPool) -> anyhow::Result<bool> {
    let Some((id, design, live)) = claim_next(state)? else {
        return Ok(false);
    };
    let attempts = state.store.job(&id)?.map_or(1, |j| j.attempts);
    tracing::info!(job = id, attempts, "job started");
    live.send(
        EventKind::Status(Status::Running),
        json!({"type": "status", "id": id, "status": "running", "attempts": attempts}),
    );
    let dir = state.job_dir(&id);
    // Files of an interrupted attempt are stale.
    if dir.exists() {
        std::fs::remove_dir_all(&dir)?;
    }
    let ended = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        pool.install(|| execute(state, &id, design, &dir, &live))
    }));
    let (status, summary, error) = match ended {
        Ok(r) => r,
        Err(_) => {
            tracing::error!(job = id, "the run panicked");
            (
                Status::Failed,
                None,
                Some("internal error: the run stopped unexpectedly (see the server log)".into()),
            )
        }
    };
    let stored = state
        .store
        .finish(&id, status, summary.as_ref(), error.as_deref());
    tracing::info!(job = id, status = status.as_str(), "job ended");
    // The final status is in the store: only now may the job leave the hub (and if the
    // store failed, its clients are not left waiting for an end that never comes).
    live.send(
        EventKind::Status(status),
        json!({"type": "status", "id": id, "status": status, "error": error}),
    );
    state.hub.lock().remove(&id);
    stored?;
    Ok(true)
}

/// Claims the oldest queued job; under the hub's lock, so a cancel sees it either queued or
/// running with its cancel flag.
fn claim_next(state: &Shared) -> anyhow::Result<Option<(String, serde_json::Value, Arc<LiveJob>)>> {
    for id in state.store.queued_ids()? {
        let mut hub = state.hub.lock();
        if let Some(design) = state.store.claim(&id)? {
            let live = super::register(&mut hub, &id);
            return Ok(Some((id, design, live)));
        }
    }
    Ok(None)
}

type Ending = (Status, Option<serde_json::Value>, Option<String>);

fn execute(
    state: &Shared,
    id: &str,
    design: serde_json::Value,
    dir: &Path,
    live: &LiveJob,
) -> Ending {
    let failed = |m: String| (Status::Failed, None, Some(m));
    let design = match Design::from_value(design) {
        Ok(d) => d,
        Err(e) => return failed(format!("{e}")),
    };
    let scene = match sealdem_sim::scene::seal::build::build(&design) {
        Ok(s) => s,
        Err(errs) => {
            let m: Vec<String> = errs.iter().map(|e| e.to_string()).collect();
            return failed(m.join("; "));
        }
    };
    if live.cancel.load(Ordering::SeqCst) {
        return (Status::Cancelled, None, None);
    }
    // The parts as `sealdem run --export-stl` writes them, for the dashboard's downloads
    // (GET /api/jobs/{id}/stl); a failure here costs the downloads, not the run.
    if let Err(e) = crate::run_cmd::export_stl(&scene, &dir.join("stl")) {
        tracing::warn!(
            job = id,
            error = format!("{e:#}"),
            "exporting the parts as STL"
        );
    }
    let mut p = JobProgress {
        state,
        id,
        live,
        next: 0,
        error: None,
    };
    // Recording id = job id, in recording.rrd and on the Rerun endpoint alike.
    let recording = RecordingOptions {
        recording_id: id.to_string(),
        grpc_url: state.rerun_grpc.as_ref().map(|e| e.client_url.clone()),
        off: false,
    };
    let outcome = run_recorded(scene, dir, &mut p, &recording);
    if let Some(e) = p.error {
        tracing::error!(
            job = id,
            error = format!("{e:#}"),
            "storing the job's samples"
        );
        return failed(
            "internal error: storing the job's samples failed (see the server log)".into(),
        );
    }
    match outcome {
        Ok(o) => {
            let status = match o.status {
                "done" => Status::Done,
                "cancelled" => Status::Cancelled,
                _ => Status::Failed,
            };
            let error = (status == Status::Failed).then(|| {
                match o.summary["stability"]["failure"]["message"].as_str() {
                    Some(m) => format!("the stability guard stopped the run: {m}"),
                    None => "the run failed".into(),
                }
            });
            (status, Some(o.summary), error)
        }
        Err(e) => {
            tracing::error!(job = id, error = format!("{e:#}"), "the run failed");
            failed("internal error while running the job (see the server log)".into())
        }
    }
}

/// Stores each sample as it arrives (with the job's progress) and broadcasts it; reads the
/// cancel flag.
struct JobProgress<'a> {
    state: &'a Shared,
    id: &'a str,
    live: &'a LiveJob,
    next: u64,
    error: Option<anyhow::Error>,
}

impl JobProgress<'_> {
    fn record(&mut self, s: &Sample, fraction: f64, eta_s: Option<f64>) {
        if self.error.is_some() {
            return;
        }
        let stored = StoredSample {
            index: self.next,
            json: serde_json::to_value(s).expect("a sample serialises"),
            csv: s.csv_row(),
        };
        if let Err(e) = self
            .state
            .store
            .add_sample(self.id, &stored, fraction, s.t_s, eta_s)
        {
            self.error = Some(e);
            return;
        }
        self.live.send(
            EventKind::Sample(stored.index),
            sample_message(stored.index, &stored.json),
        );
        self.live.send(
            EventKind::Progress,
            json!({"type": "progress", "progress": fraction, "sim_time_s": s.t_s, "eta_s": eta_s}),
        );
        self.next += 1;
    }
}

/// The `{"type":"sample", "index", "t_s", "leakage_g", ...}` message of a stored sample.
pub fn sample_message(index: u64, sample: &serde_json::Value) -> serde_json::Value {
    let mut m = sample.clone();
    if let Some(o) = m.as_object_mut() {
        o.insert("type".into(), json!("sample"));
        o.insert("index".into(), json!(index));
    }
    m
}

impl Progress for JobProgress<'_> {
    fn first_sample(&mut self, s: &Sample) {
        self.record(s, 0.0, None);
    }
    fn sample(&mut self, s: &Sample, fraction: f64, eta_s: f64) {
        self.record(s, fraction, eta_s.is_finite().then_some(eta_s));
    }
    fn cancelled(&self) -> bool {
        self.live.cancel.load(Ordering::SeqCst) || self.error.is_some()
    }
}
