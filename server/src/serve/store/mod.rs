//! The job store: every job's record, the samples of its series as they arrive, and the
//! sweeps. One interface, two engines: the embedded SQLite database in the data directory
//! (the default, one machine) and PostgreSQL (`--database postgres://…`), which workers on
//! other hosts share with the server — they claim jobs with row locks (`FOR UPDATE SKIP
//! LOCKED`), prove they are alive with heartbeats, and a job whose worker stops beating
//! goes back to the queue.

pub mod pg;
pub mod sqlite;

use std::path::Path;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use serde::Serialize;

pub use self::pg::PgStore;
pub use self::sqlite::SqliteStore;

/// Where a job is in its life.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, utoipa::ToSchema)]
#[serde(rename_all = "lowercase")]
pub enum Status {
    Queued,
    Running,
    Done,
    Failed,
    Cancelled,
}

impl Status {
    pub fn as_str(self) -> &'static str {
        match self {
            Status::Queued => "queued",
            Status::Running => "running",
            Status::Done => "done",
            Status::Failed => "failed",
            Status::Cancelled => "cancelled",
        }
    }
    pub fn parse(s: &str) -> anyhow::Result<Status> {
        Ok(match s {
            "queued" => Status::Queued,
            "running" => Status::Running,
            "done" => Status::Done,
            "failed" => Status::Failed,
            "cancelled" => Status::Cancelled,
            _ => anyhow::bail!("unknown job status '{s}' in the store"),
        })
    }
    /// Done, failed or cancelled: the job will not change again.
    pub fn is_final(self) -> bool {
        matches!(self, Status::Done | Status::Failed | Status::Cancelled)
    }
}

/// A job's record as the API shows it.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct Job {
    pub id: String,
    pub status: Status,
    pub name: String,
    pub preset: Option<String>,
    /// Fraction of the simulated duration done, 0–1.
    pub progress: f64,
    pub sim_time_s: f64,
    pub duration_s: f64,
    pub eta_s: Option<f64>,
    pub created_at: String,
    pub started_at: Option<String>,
    pub finished_at: Option<String>,
    /// How many times a worker started the job (more than 1 after an interrupted attempt).
    pub attempts: u32,
    /// The worker that runs (or last ran) the job; only with a shared (PostgreSQL) store.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub worker: Option<String>,
    pub notes: Vec<String>,
    pub error: Option<String>,
    /// `summary.json` of the finished run.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub summary: Option<serde_json::Value>,
    /// The full design as run.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub design: Option<serde_json::Value>,
}

/// One stored sample: its index in the series, its JSON object and its `series.csv` row.
pub struct StoredSample {
    pub index: u64,
    pub json: serde_json::Value,
    pub csv: String,
}

/// A job to queue: its id, name, preset (if it came from one), full design and duration.
pub struct NewJob<'a> {
    pub id: &'a str,
    pub name: &'a str,
    pub preset: Option<&'a str>,
    pub design: &'a serde_json::Value,
    pub duration_s: f64,
}

/// A sweep as stored: the request it was made from, the varied paths with their values,
/// and its jobs in order with the point (path → value) each one runs.
#[derive(Clone, Debug, Serialize)]
pub struct Sweep {
    pub id: String,
    pub name: String,
    pub created_at: String,
    pub request: serde_json::Value,
    pub vary: serde_json::Value,
    pub jobs: Vec<SweepPoint>,
}

#[derive(Clone, Debug, Serialize)]
pub struct SweepPoint {
    pub job_id: String,
    pub point: serde_json::Value,
}

/// A job a worker has claimed: which attempt of it this worker runs. Every later write of
/// the worker (samples, heartbeats, the ending) names the claim, and a shared store takes
/// it only while the claim is still the job's current one.
#[derive(Clone, Debug)]
pub struct Claim {
    pub id: String,
    pub design: serde_json::Value,
    pub worker: String,
    pub attempt: u32,
}

/// What a heartbeat learns about the claimed job.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Beat {
    /// Still this worker's; run on.
    Running,
    /// Still this worker's, and a cancel was asked for.
    CancelRequested,
    /// No longer this worker's (it was presumed dead and the job queued again): stop and
    /// write nothing more.
    Lost,
}

/// Where a job stands, for following jobs run elsewhere (see `serve::relay`).
#[derive(Clone, Debug, PartialEq)]
pub struct JobState {
    pub id: String,
    pub status: Status,
    pub progress: f64,
    pub sim_time_s: f64,
    pub eta_s: Option<f64>,
    pub attempts: u32,
    pub worker: Option<String>,
    pub error: Option<String>,
}

/// The note a job gets when the server died while it ran and it is queued again.
pub const RERUN_NOTE: &str = "re-run after an interrupted attempt";

/// The job store. Calls are short and blocking; both engines may be called from async
/// handlers and from worker threads alike.
pub trait Store: Send + Sync {
    /// Whether workers on other hosts may share this store (PostgreSQL): jobs then carry
    /// heartbeats, and a job's samples may come from another process.
    fn shared(&self) -> bool;

    /// Inserts a new queued job unless `queue_limit` jobs are already queued; returns the
    /// job as inserted, or `None` (and inserts nothing) when the queue is full.
    fn insert_job(&self, job: &NewJob<'_>, queue_limit: usize) -> anyhow::Result<Option<Job>>;

    /// Inserts a sweep and all its jobs (queued), or nothing when they would not all fit
    /// under `queue_limit`; returns whether it was inserted.
    fn insert_sweep(
        &self,
        sweep: &Sweep,
        jobs: &[NewJob<'_>],
        queue_limit: usize,
    ) -> anyhow::Result<bool>;

    /// One sweep with its jobs in order; `None` if there is no such sweep.
    fn sweep(&self, id: &str) -> anyhow::Result<Option<Sweep>>;

    /// Ids of every sweep, newest first.
    fn sweep_ids(&self) -> anyhow::Result<Vec<String>>;

    /// Running jobs whose worker is gone go back to the queue, with a note, their stale
    /// samples removed (a running job with a cancel asked for is cancelled instead).
    /// Embedded: every running job (only this server's workers run them, and it has just
    /// started). Shared: those whose last heartbeat is older than `heartbeat_timeout`.
    /// Returns their ids.
    fn requeue_interrupted(&self, heartbeat_timeout: Duration) -> anyhow::Result<Vec<String>>;

    /// Ids of queued jobs, oldest first.
    fn queued_ids(&self) -> anyhow::Result<Vec<String>>;

    /// Ids of running jobs.
    fn running_ids(&self) -> anyhow::Result<Vec<String>>;

    /// Atomically takes the oldest queued job for `worker`: marks it running (one more
    /// attempt), clears its samples. `None` if no job is queued.
    fn claim_next(&self, worker: &str) -> anyhow::Result<Option<Claim>>;

    /// Cancels a job that is still queued; false if it is not queued.
    fn cancel_queued(&self, id: &str) -> anyhow::Result<bool>;

    /// Asks a running job to stop (its worker learns it at its next heartbeat); false if
    /// the job is not running.
    fn request_cancel(&self, id: &str) -> anyhow::Result<bool>;

    /// Stores one sample and the job's progress with it (and counts as a heartbeat);
    /// false, storing nothing, if the claim is no longer the job's.
    fn add_sample(
        &self,
        claim: &Claim,
        s: &StoredSample,
        progress: f64,
        sim_time_s: f64,
        eta_s: Option<f64>,
    ) -> anyhow::Result<bool>;

    /// The claim's worker is alive.
    fn heartbeat(&self, claim: &Claim) -> anyhow::Result<Beat>;

    /// Records how a run ended; false, recording nothing, if the claim is no longer the
    /// job's.
    fn finish(
        &self,
        claim: &Claim,
        status: Status,
        summary: Option<&serde_json::Value>,
        error: Option<&str>,
    ) -> anyhow::Result<bool>;

    /// One job with its summary and design; `None` if there is no such job.
    fn job(&self, id: &str) -> anyhow::Result<Option<Job>>;

    /// Every job, newest first, without summaries and designs.
    fn jobs(&self) -> anyhow::Result<Vec<Job>>;

    /// Where each of these jobs stands (missing ids are left out).
    fn job_states(&self, ids: &[String]) -> anyhow::Result<Vec<JobState>> {
        let mut out = Vec::new();
        for id in ids {
            if let Some(j) = self.job(id)? {
                out.push(JobState {
                    id: j.id,
                    status: j.status,
                    progress: j.progress,
                    sim_time_s: j.sim_time_s,
                    eta_s: j.eta_s,
                    attempts: j.attempts,
                    worker: j.worker,
                    error: j.error,
                });
            }
        }
        Ok(out)
    }

    /// Counts of jobs per status.
    fn counts(&self) -> anyhow::Result<Vec<(String, u64)>>;

    /// The job's samples so far, in order; `after` skips those with a smaller or equal index.
    fn samples(&self, id: &str, after: Option<u64>) -> anyhow::Result<Vec<StoredSample>>;
}

/// Which engine holds the store (`--database`).
#[derive(Clone)]
pub enum Database {
    /// SQLite in `DATA/sealdem.sqlite`.
    Embedded,
    /// A PostgreSQL server, shared by the server and workers on any host.
    Postgres(::postgres::Config),
}

impl std::fmt::Debug for Database {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Database::Embedded => f.write_str("Embedded"),
            // Never the password.
            Database::Postgres(c) => write!(f, "Postgres({})", pg::describe(c)),
        }
    }
}

impl Database {
    /// Parses `--database`: a `postgres://` or `postgresql://` URL. Errors name the flag
    /// and never repeat the URL (it may hold a password).
    pub fn parse(url: &str) -> anyhow::Result<Database> {
        if !(url.starts_with("postgres://") || url.starts_with("postgresql://")) {
            anyhow::bail!(
                "--database: expected a postgres://USER@HOST:PORT/DBNAME URL (leave the flag out for the embedded database in --data)"
            );
        }
        let config: ::postgres::Config = url
            .parse()
            .map_err(|e| anyhow::anyhow!("--database: not a valid PostgreSQL URL: {e}"))?;
        if config.get_hosts().is_empty() {
            anyhow::bail!("--database: the URL names no host");
        }
        Ok(Database::Postgres(config))
    }

    /// Opens the store: the embedded database in `data`, or a connection to PostgreSQL
    /// (its schema migrated to this version first).
    pub fn open(&self, data: &Path, application: &str) -> anyhow::Result<Box<dyn Store>> {
        Ok(match self {
            Database::Embedded => Box::new(SqliteStore::open(&data.join("sealdem.sqlite"))?),
            Database::Postgres(c) => Box::new(PgStore::connect(c, application)?),
        })
    }
}

/// The current time as RFC 3339 UTC with milliseconds (`2026-12-13T08:25:37.123Z`).
pub fn now() -> String {
    rfc3339(SystemTime::now())
}

pub fn rfc3339(t: SystemTime) -> String {
    let d = t.duration_since(UNIX_EPOCH).unwrap_or_default();
    let secs = d.as_secs();
    let (days, rem) = ((secs / 86_400) as i64, secs % 86_400);
    // Civil date from days since 1970-01-01 (H. Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + if month <= 2 { 1 } else { 0 };
    format!(
        "{year:04}-{month:02}-{day:02}T{:02}:{:02}:{:02}.{:03}Z",
        rem / 3600,
        rem / 60 % 60,
        rem % 60,
        d.subsec_millis()
    )
}

/// Appends `note` to a job's notes (a JSON array of strings as stored).
fn push_note(notes: &str, note: String) -> anyhow::Result<String> {
    let mut notes: Vec<String> = serde_json::from_str(notes).unwrap_or_default();
    notes.push(note);
    Ok(serde_json::to_string(&notes)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rfc3339_matches_known_instants() {
        let at = |s: u64, ms: u64| rfc3339(UNIX_EPOCH + Duration::from_millis(s * 1000 + ms));
        assert_eq!(at(0, 0), "1970-01-01T00:00:00.000Z");
        assert_eq!(at(951_782_400, 5), "2000-02-29T00:00:00.005Z");
        assert_eq!(at(1_796_718_337, 123), "2026-12-08T08:25:37.123Z");
    }

    #[test]
    fn database_urls_are_checked_and_their_errors_name_the_flag() {
        assert!(matches!(
            Database::parse("postgres://sealdem@db.example:5432/sealdem"),
            Ok(Database::Postgres(_))
        ));
        assert!(Database::parse("postgresql://u:pw@127.0.0.1/x").is_ok());
        for bad in [
            "mysql://db/x",
            "sealdem.sqlite",
            "postgres://u@h:notaport/x",
        ] {
            let e = Database::parse(bad).unwrap_err().to_string();
            assert!(e.starts_with("--database: "), "{bad}: {e}");
            assert!(!e.contains("notaport"), "the URL is not repeated: {e}");
        }
        let d = Database::parse("postgres://u:secret@h/x").unwrap();
        assert!(!format!("{d:?}").contains("secret"), "{d:?}");
    }

    /// A sample with index `i`.
    fn sample(i: u64) -> StoredSample {
        StoredSample {
            index: i,
            json: serde_json::json!({"t_s": i as f64 * 0.5}),
            csv: format!("{i}"),
        }
    }

    fn new_job<'a>(id: &'a str, design: &'a serde_json::Value) -> NewJob<'a> {
        NewJob {
            id,
            name: "x",
            preset: None,
            design,
            duration_s: 1.0,
        }
    }

    /// The behaviour both engines share: the queue limit, claiming, samples, cancelling,
    /// claims that outlive their attempt, and requeueing an interrupted attempt.
    /// `reopen` gives the same store as after a restart.
    pub(crate) fn store_contract(st: Box<dyn Store>, reopen: &dyn Fn() -> Box<dyn Store>) {
        let d = serde_json::json!({"name": "x"});
        let a = st.insert_job(&new_job("a", &d), 2).unwrap().unwrap();
        assert_eq!(a.status, Status::Queued);
        assert_eq!(a.design.as_ref(), Some(&d));
        assert!(st.insert_job(&new_job("b", &d), 2).unwrap().is_some());
        assert!(st.insert_job(&new_job("c", &d), 2).unwrap().is_none());
        assert_eq!(st.queued_ids().unwrap(), ["a", "b"]);
        let claim = st.claim_next("w1").unwrap().unwrap();
        assert_eq!((claim.id.as_str(), claim.attempt), ("a", 1));
        assert_eq!(claim.design, d);
        assert_eq!(st.running_ids().unwrap(), ["a"]);
        assert!(
            st.add_sample(&claim, &sample(0), 0.5, 0.5, Some(1.0))
                .unwrap()
        );
        assert_eq!(st.heartbeat(&claim).unwrap(), Beat::Running);
        let j = st.job("a").unwrap().unwrap();
        assert_eq!(
            (j.status, j.progress, j.eta_s),
            (Status::Running, 0.5, Some(1.0))
        );
        assert!(st.cancel_queued("b").unwrap());
        assert!(
            !st.cancel_queued("a").unwrap(),
            "a running job is not queued"
        );
        assert!(
            st.claim_next("w2").unwrap().is_none(),
            "nothing left to claim"
        );
        assert!(!st.request_cancel("b").unwrap(), "b is not running");

        // The server dies with `a` running: on restart it is queued again, without samples.
        drop(st);
        let st = reopen();
        assert_eq!(
            st.requeue_interrupted(Duration::ZERO).unwrap(),
            ["a"],
            "with no heartbeat for 0 s"
        );
        let a = st.job("a").unwrap().unwrap();
        assert_eq!(a.status, Status::Queued);
        assert_eq!(a.progress, 0.0);
        assert_eq!(a.notes.len(), 1);
        assert!(a.notes[0].starts_with(RERUN_NOTE), "{:?}", a.notes);
        assert!(st.samples("a", None).unwrap().is_empty());
        let again = st.claim_next("w2").unwrap().unwrap();
        assert_eq!((again.id.as_str(), again.attempt), ("a", 2));
        assert_eq!(st.job("a").unwrap().unwrap().attempts, 2);
        if st.shared() {
            // The first attempt's worker comes back: every write of its old claim is refused.
            assert!(!st.add_sample(&claim, &sample(5), 0.9, 0.9, None).unwrap());
            assert_eq!(st.heartbeat(&claim).unwrap(), Beat::Lost);
            assert!(!st.finish(&claim, Status::Done, None, None).unwrap());
            assert_eq!(st.job("a").unwrap().unwrap().worker.as_deref(), Some("w2"));
            // A fresh heartbeat keeps a job from being taken away.
            assert!(
                st.requeue_interrupted(Duration::from_secs(60))
                    .unwrap()
                    .is_empty()
            );
        }
        for i in 0..3 {
            assert!(st.add_sample(&again, &sample(i), 0.1, 0.1, None).unwrap());
        }
        let idx: Vec<u64> = st
            .samples("a", Some(0))
            .unwrap()
            .iter()
            .map(|s| s.index)
            .collect();
        assert_eq!(idx, [1, 2]);
        assert!(st.request_cancel("a").unwrap());
        if st.shared() {
            assert_eq!(st.heartbeat(&again).unwrap(), Beat::CancelRequested);
        }
        let summary = serde_json::json!({"status": "cancelled", "x": 0.1});
        assert!(
            st.finish(&again, Status::Cancelled, Some(&summary), None)
                .unwrap()
        );
        let a = st.job("a").unwrap().unwrap();
        assert_eq!(a.status, Status::Cancelled);
        assert_eq!(a.summary.as_ref(), Some(&summary));
        assert!(a.finished_at.is_some());
        let list: Vec<String> = st.jobs().unwrap().into_iter().map(|j| j.id).collect();
        assert_eq!(list, ["b", "a"], "newest first");
        let mut counts = st.counts().unwrap();
        counts.sort();
        assert_eq!(counts, [("cancelled".to_string(), 2)]);
        let states = st.job_states(&["a".into(), "zz".into()]).unwrap();
        assert_eq!(states.len(), 1);
        assert_eq!(
            (states[0].status, states[0].attempts),
            (Status::Cancelled, 2)
        );
    }

    /// Sweeps go in whole or not at all.
    pub(crate) fn sweep_contract(st: Box<dyn Store>) {
        let d = serde_json::json!({"name": "x"});
        let sweep = Sweep {
            id: "s1".into(),
            name: "x".into(),
            created_at: now(),
            request: serde_json::json!({"preset": "quick"}),
            vary: serde_json::json!({"run.seed": [1, 2]}),
            jobs: vec![
                SweepPoint {
                    job_id: "j1".into(),
                    point: serde_json::json!({"run.seed": 1}),
                },
                SweepPoint {
                    job_id: "j2".into(),
                    point: serde_json::json!({"run.seed": 2}),
                },
            ],
        };
        let jobs = [new_job("j1", &d), new_job("j2", &d)];
        assert!(
            !st.insert_sweep(&sweep, &jobs, 1).unwrap(),
            "over the limit"
        );
        assert!(st.jobs().unwrap().is_empty());
        assert!(st.insert_sweep(&sweep, &jobs, 2).unwrap());
        let got = st.sweep("s1").unwrap().unwrap();
        assert_eq!(got.jobs.len(), 2);
        assert_eq!(got.jobs[1].point, serde_json::json!({"run.seed": 2}));
        assert_eq!(got.vary, sweep.vary);
        assert_eq!(st.sweep_ids().unwrap(), ["s1"]);
        assert!(st.sweep("nope").unwrap().is_none());
        assert_eq!(st.queued_ids().unwrap(), ["j1", "j2"]);
    }
}
