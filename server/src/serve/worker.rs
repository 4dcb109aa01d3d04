//! Job workers: OS threads (never async tasks), each with its own rayon pool, each a loop
//! around one [`try_execute_job`] step: claim the oldest queued job, run it with
//! `run_cmd::run_recorded` (recording.rrd, and a Rerun gRPC endpoint if there is one,
//! recording id = job id), store every sample as it arrives and fan it out to the job's
//! WebSocket clients, record how it ended.
//!
//! The step does not care where it runs; a [`Host`] says that. Inside the server
//! ([`Shared`]) the files go straight into the data directory and events to the hub; on
//! another host (`sealdem worker`, see `remote.rs`) they go into a work directory and are
//! sent to the server before the ending is stored. With a shared store a heartbeat thread
//! beats while the job runs, carries cancel requests back, and stops a run whose claim
//! was taken away (its worker presumed dead).

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError};
use std::time::Duration;

use sealdem_sim::measure::seal::Sample;
use sealdem_sim::scene::seal::Design;
use serde_json::json;

use super::store::{Beat, Claim, Status, Store, StoredSample};
use super::{AppState, EventKind, LiveJob, Shared};
use crate::run_cmd::{Progress, RecordingOptions, run_recorded};

/// Where a worker runs: its store, where a job's files go, who hears of its events.
pub trait Host: Sync {
    fn store(&self) -> &dyn Store;
    /// Claims the oldest queued job for `worker`, with the live entry that carries its
    /// cancel flag and events.
    fn claim(&self, worker: &str) -> anyhow::Result<Option<(Claim, Arc<LiveJob>)>>;
    /// Where the run writes the job's files.
    fn run_dir(&self, id: &str) -> PathBuf;
    /// The Rerun gRPC proxy the run also streams to.
    fn rerun_url(&self) -> Option<String>;
    /// How often to beat while a job runs; `None`: no heartbeats (embedded store).
    fn heartbeat_interval(&self) -> Option<Duration>;
    /// The run wrote its files into `dir`: makes them the server's, before the ending is
    /// stored (so a job shown as ended has its files).
    fn deliver(&self, claim: &Claim, dir: &Path) -> anyhow::Result<()>;
    /// The job's ending is stored (`Some`), or its claim was lost (`None`; the job is
    /// queued again): tells whoever listens and forgets the job.
    fn ended(&self, id: &str, ending: Option<(Status, Option<&str>)>, live: &LiveJob);
}

/// The server's own workers.
impl Host for Shared {
    fn store(&self) -> &dyn Store {
        self.store.as_ref()
    }

    /// Under the hub's lock, so a cancel sees the job either queued or running with its
    /// cancel flag.
    fn claim(&self, worker: &str) -> anyhow::Result<Option<(Claim, Arc<LiveJob>)>> {
        let mut hub = self.hub.lock();
        let Some(claim) = self.store.claim_next(worker)? else {
            return Ok(None);
        };
        let live = super::register(&mut hub, &claim.id);
        // A queued job carries no cancel (cancelling a queued job removes it from the hub);
        // a flag left from an earlier attempt (a lost claim) must not stop this one.
        live.cancel.store(false, Ordering::SeqCst);
        Ok(Some((claim, live)))
    }

    fn run_dir(&self, id: &str) -> PathBuf {
        self.job_dir(id)
    }

    fn rerun_url(&self) -> Option<String> {
        self.rerun_grpc.as_ref().map(|e| e.client_url.clone())
    }

    fn heartbeat_interval(&self) -> Option<Duration> {
        self.store
            .shared()
            .then(|| super::heartbeat_interval(self.config.heartbeat_timeout))
    }

    fn deliver(&self, _claim: &Claim, _dir: &Path) -> anyhow::Result<()> {
        Ok(())
    }

    fn ended(&self, id: &str, ending: Option<(Status, Option<&str>)>, live: &LiveJob) {
        // A lost job stays in the hub: it is queued again and its clients keep following it.
        let Some((status, error)) = ending else {
            return;
        };
        // The final status is in the store: only now may the job leave the hub (and if the
        // store failed, its clients are not left waiting for an end that never comes).
        live.send(
            EventKind::Status(status),
            json!({"type": "status", "id": id, "status": status, "error": error}),
        );
        self.hub.lock().remove(id);
    }
}

/// Starts `config.workers` worker threads.
pub fn spawn_workers(state: &AppState) -> anyhow::Result<Vec<std::thread::JoinHandle<()>>> {
    let mut handles = Vec::new();
    for w in 0..state.config.workers {
        let pool = job_pool(state.config.threads_per_job, w)?;
        let state = state.clone();
        handles.push(
            std::thread::Builder::new()
                .name(format!("sealdem-worker{w}"))
                .spawn(move || {
                    let name = format!("{}{w}", state.worker_prefix);
                    while !state.stop.load(Ordering::SeqCst) {
                        match try_execute_job(state.as_ref(), &name, &pool) {
                            Ok(true) => {}
                            Ok(false) => state.wake.wait(Duration::from_millis(500)),
                            Err(e) => {
                                tracing::error!(error = format!("{e:#}"), "worker step failed");
                                std::thread::sleep(Duration::from_secs(1));
                            }
                        }
                    }
                })?,
        );
    }
    Ok(handles)
}

/// The rayon pool of worker `w`: `threads` threads.
pub fn job_pool(threads: usize, w: usize) -> anyhow::Result<rayon::ThreadPool> {
    Ok(rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .thread_name(move |i| format!("sealdem-job{w}-{i}"))
        .build()?)
}

type Ending = (Status, Option<serde_json::Value>, Option<String>);

/// Claims the oldest queued job as `worker` and runs it to its end on `pool`; false if no
/// job was waiting.
pub fn try_execute_job(
    host: &dyn Host,
    worker: &str,
    pool: &rayon::ThreadPool,
) -> anyhow::Result<bool> {
    let Some((claim, live)) = host.claim(worker)? else {
        return Ok(false);
    };
    let id = claim.id.clone();
    tracing::info!(job = id, worker, attempt = claim.attempt, "job started");
    live.send(
        EventKind::Status(Status::Running),
        json!({"type": "status", "id": id, "status": "running", "attempts": claim.attempt}),
    );
    let dir = host.run_dir(&id);
    // Files of an interrupted attempt are stale.
    if dir.exists() {
        std::fs::remove_dir_all(&dir)?;
    }
    let lost = AtomicBool::new(false);
    let (status, summary, error) = std::thread::scope(|s| {
        // Dropped when this closure returns, which ends the heartbeat thread.
        let (_stop, stopped) = std::sync::mpsc::channel::<()>();
        if let Some(every) = host.heartbeat_interval() {
            let (store, claim, live, lost) = (host.store(), &claim, live.as_ref(), &lost);
            s.spawn(move || beat(store, claim, live, lost, every, stopped));
        }
        let ended = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            pool.install(|| execute(host, &claim, &dir, &live, &lost))
        }));
        let (status, summary, error) = match ended {
            Ok(r) => r,
            Err(_) => {
                tracing::error!(job = id, "the run panicked");
                (
                    Status::Failed,
                    None,
                    Some(
                        "internal error: the run stopped unexpectedly (see the server log)".into(),
                    ),
                )
            }
        };
        if lost.load(Ordering::SeqCst) {
            return (status, summary, error);
        }
        // Still beating while the files travel.
        match host.deliver(&claim, &dir) {
            Ok(()) => (status, summary, error),
            Err(e) => {
                tracing::error!(
                    job = id,
                    error = format!("{e:#}"),
                    "delivering the job's files"
                );
                (
                    Status::Failed,
                    summary,
                    Some("the worker could not send the job's files to the server (see the worker log)".into()),
                )
            }
        }
    });
    let stored = if lost.load(Ordering::SeqCst) {
        Ok(false)
    } else {
        host.store()
            .finish(&claim, status, summary.as_ref(), error.as_deref())
    };
    if let Ok(false) = stored {
        tracing::warn!(
            job = id,
            worker,
            "the job was taken from this worker (its heartbeats came too late); this attempt is dropped"
        );
        host.ended(&id, None, &live);
        return Ok(true);
    }
    tracing::info!(job = id, status = status.as_str(), "job ended");
    host.ended(&id, Some((status, error.as_deref())), &live);
    stored?;
    Ok(true)
}

/// Beats every `every` until `stop` closes; a cancel request sets the job's cancel flag,
/// a lost claim sets `lost` and stops the run. A failed beat (the database out of reach
/// for a moment) is retried at the next one: past the timeout the job is requeued and the
/// next beat that arrives says so.
fn beat(
    store: &dyn Store,
    claim: &Claim,
    live: &LiveJob,
    lost: &AtomicBool,
    every: Duration,
    stop: Receiver<()>,
) {
    while let Err(RecvTimeoutError::Timeout) = stop.recv_timeout(every) {
        match store.heartbeat(claim) {
            Ok(Beat::Running) => {}
            Ok(Beat::CancelRequested) => live.cancel.store(true, Ordering::SeqCst),
            Ok(Beat::Lost) => {
                lost.store(true, Ordering::SeqCst);
                live.cancel.store(true, Ordering::SeqCst);
                return;
            }
            Err(e) => tracing::warn!(job = claim.id, error = format!("{e:#}"), "heartbeat failed"),
        }
    }
}

fn execute(
    host: &dyn Host,
    claim: &Claim,
    dir: &Path,
    live: &LiveJob,
    lost: &AtomicBool,
) -> Ending {
    let id = claim.id.as_str();
    let failed = |m: String| (Status::Failed, None, Some(m));
    let design = match Design::from_value(claim.design.clone()) {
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
        store: host.store(),
        claim,
        live,
        lost,
        next: 0,
        error: None,
    };
    // Recording id = job id, in recording.rrd and on the Rerun endpoint alike.
    let recording = RecordingOptions {
        recording_id: id.to_string(),
        grpc_url: host.rerun_url(),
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
    store: &'a dyn Store,
    claim: &'a Claim,
    live: &'a LiveJob,
    lost: &'a AtomicBool,
    next: u64,
    error: Option<anyhow::Error>,
}

impl JobProgress<'_> {
    fn record(&mut self, s: &Sample, fraction: f64, eta_s: Option<f64>) {
        if self.error.is_some() || self.lost.load(Ordering::SeqCst) {
            return;
        }
        let stored = StoredSample {
            index: self.next,
            json: serde_json::to_value(s).expect("a sample serialises"),
            csv: s.csv_row(),
        };
        match self
            .store
            .add_sample(self.claim, &stored, fraction, s.t_s, eta_s)
        {
            Ok(true) => {}
            Ok(false) => {
                self.lost.store(true, Ordering::SeqCst);
                return;
            }
            Err(e) => {
                self.error = Some(e);
                return;
            }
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
        self.live.cancel.load(Ordering::SeqCst)
            || self.error.is_some()
            || self.lost.load(Ordering::SeqCst)
    }
}
