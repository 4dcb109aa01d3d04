//! With a shared store: the server follows the jobs that workers on other hosts run, so
//! their WebSocket clients see them live as if they ran here. Every `POLL` it reads where
//! the hub's jobs stand (one query), and for those not run by this server's own workers
//! broadcasts what changed — new samples from the store, progress, status — and removes a
//! job from the hub once its final status is stored. It also puts back in the queue the
//! jobs whose worker stopped beating.
//!
//! A job run again after a dead worker keeps its sample indices: samples the clients already
//! have are not sent twice, and the engine being deterministic, the new attempt's samples
//! at those indices are the same numbers.

use std::collections::HashMap;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use serde_json::json;

use super::store::{JobState, Status};
use super::worker::sample_message;
use super::{EventKind, Shared};

/// How often the store is read for jobs run elsewhere.
pub const POLL: Duration = Duration::from_millis(250);

/// What the relay has told a job's clients so far.
#[derive(Default)]
struct Told {
    status: Option<Status>,
    attempts: u32,
    sim_time_s: f64,
    last_sample: Option<u64>,
}

/// Runs until the server stops.
pub fn relay_loop(state: &Shared) {
    let mut told: HashMap<String, Told> = HashMap::new();
    let every = super::heartbeat_interval(state.config.heartbeat_timeout);
    let mut last_requeue = Instant::now();
    while !state.stop.load(Ordering::SeqCst) {
        if last_requeue.elapsed() >= every {
            last_requeue = Instant::now();
            match state
                .store
                .requeue_interrupted(state.config.heartbeat_timeout)
            {
                Ok(ids) => {
                    for id in ids {
                        tracing::warn!(
                            job = id,
                            "the job's worker sent no heartbeat in time; queued again"
                        );
                        state.wake.notify();
                    }
                }
                Err(e) => tracing::warn!(error = format!("{e:#}"), "requeueing stale jobs"),
            }
        }
        if let Err(e) = relay_once(state, &mut told) {
            tracing::warn!(error = format!("{e:#}"), "following remote jobs");
        }
        std::thread::sleep(POLL);
    }
}

/// One round: every job in the hub that is not this server's own.
fn relay_once(state: &Shared, told: &mut HashMap<String, Told>) -> anyhow::Result<()> {
    let ids: Vec<String> = state.hub.lock().keys().cloned().collect();
    let in_hub: std::collections::HashSet<&String> = ids.iter().collect();
    told.retain(|id, _| in_hub.contains(id));
    if ids.is_empty() {
        return Ok(());
    }
    for s in state.store.job_states(&ids)? {
        let local = s
            .worker
            .as_deref()
            .is_some_and(|w| w.starts_with(&state.worker_prefix));
        if local {
            // This server's own worker tells its clients itself.
            continue;
        }
        let t = told.entry(s.id.clone()).or_default();
        follow(state, &s, t)?;
        if s.status.is_final() {
            told.remove(&s.id);
        }
    }
    Ok(())
}

fn follow(state: &Shared, s: &JobState, t: &mut Told) -> anyhow::Result<()> {
    let Some(live) = state.hub.get(&s.id) else {
        return Ok(());
    };
    let changed = t.status != Some(s.status) || t.attempts != s.attempts;
    if s.status == Status::Queued {
        if changed && t.status.is_some() {
            live.send(
                EventKind::Status(Status::Queued),
                json!({"type": "status", "id": s.id, "status": "queued", "attempts": s.attempts}),
            );
        }
        t.status = Some(s.status);
        t.attempts = s.attempts;
        return Ok(());
    }
    if s.status == Status::Running && changed {
        live.send(
            EventKind::Status(Status::Running),
            json!({"type": "status", "id": s.id, "status": "running", "attempts": s.attempts,
                   "worker": s.worker}),
        );
    }
    if changed || s.sim_time_s != t.sim_time_s || s.status.is_final() {
        for sample in state.store.samples(&s.id, t.last_sample)? {
            live.send(
                EventKind::Sample(sample.index),
                sample_message(sample.index, &sample.json),
            );
            t.last_sample = Some(sample.index);
        }
        if s.status == Status::Running {
            live.send(
                EventKind::Progress,
                json!({"type": "progress", "progress": s.progress, "sim_time_s": s.sim_time_s,
                       "eta_s": s.eta_s}),
            );
        }
    }
    t.status = Some(s.status);
    t.attempts = s.attempts;
    t.sim_time_s = s.sim_time_s;
    if s.status.is_final() {
        // The final status is in the store: the job may leave the hub.
        state.hub.lock().remove(&s.id);
        live.send(
            EventKind::Status(s.status),
            json!({"type": "status", "id": s.id, "status": s.status, "error": s.error}),
        );
    }
    Ok(())
}
