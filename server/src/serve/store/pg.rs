//! The shared store: PostgreSQL, for one server and workers on any number of hosts.
//!
//! - Schema: versioned migrations in `sealdem_schema`, applied at connect under an advisory
//!   lock, so a server and workers starting together migrate once.
//! - Claims: `FOR UPDATE SKIP LOCKED` on the oldest queued job; the claim (worker name and
//!   attempt number) guards every later write, so a worker presumed dead that comes back
//!   writes nothing over the job's new attempt.
//! - Heartbeats use the database's clock (`now()`), never the hosts' clocks.
//!
//! One connection behind a mutex, as the embedded store; it reconnects when the server
//! closed it. The `postgres` client drives its own small tokio runtime, which must not run
//! on a thread of another runtime: calls made from async code run on a scoped thread.

use std::sync::Mutex;
use std::time::Duration;

use ::postgres::{Client, GenericClient, NoTls, Row};

use super::{
    Beat, Claim, Job, JobState, NewJob, RERUN_NOTE, Status, Store, StoredSample, Sweep, SweepPoint,
    now, push_note,
};

/// Key of the advisory lock that serialises migrations.
const MIGRATION_LOCK: i64 = 0x5ea1_de30;

/// The schema, one entry per version; a new version appends an entry, never edits one.
/// JSON stays TEXT: it reads back byte for byte as written.
const MIGRATIONS: &[(i32, &str)] = &[(
    1,
    "CREATE TABLE jobs (
        seq BIGSERIAL PRIMARY KEY,
        id TEXT NOT NULL UNIQUE,
        status TEXT NOT NULL,
        name TEXT NOT NULL,
        preset TEXT,
        design TEXT NOT NULL,
        duration_s DOUBLE PRECISION NOT NULL,
        progress DOUBLE PRECISION NOT NULL DEFAULT 0,
        sim_time_s DOUBLE PRECISION NOT NULL DEFAULT 0,
        eta_s DOUBLE PRECISION,
        created_at TEXT NOT NULL,
        started_at TEXT,
        finished_at TEXT,
        attempts INTEGER NOT NULL DEFAULT 0,
        notes TEXT NOT NULL DEFAULT '[]',
        error TEXT,
        summary TEXT,
        worker TEXT,
        heartbeat_at TIMESTAMPTZ,
        cancel_requested BOOLEAN NOT NULL DEFAULT FALSE
    );
    CREATE INDEX jobs_status ON jobs (status, seq);
    CREATE TABLE samples (
        job_id TEXT NOT NULL,
        idx BIGINT NOT NULL,
        json TEXT NOT NULL,
        csv TEXT NOT NULL,
        PRIMARY KEY (job_id, idx)
    );
    CREATE TABLE sweeps (
        seq BIGSERIAL PRIMARY KEY,
        id TEXT NOT NULL UNIQUE,
        name TEXT NOT NULL,
        request TEXT NOT NULL,
        vary TEXT NOT NULL,
        created_at TEXT NOT NULL
    );
    CREATE TABLE sweep_jobs (
        sweep_id TEXT NOT NULL,
        idx INTEGER NOT NULL,
        job_id TEXT NOT NULL UNIQUE,
        point TEXT NOT NULL,
        PRIMARY KEY (sweep_id, idx)
    );",
)];

const JOB_COLUMNS: &str = "id, status, name, preset, progress, sim_time_s, duration_s, eta_s, \
     created_at, started_at, finished_at, attempts, notes, error, worker";

pub struct PgStore {
    config: ::postgres::Config,
    client: Mutex<Option<Client>>,
}

/// `HOST:PORT/DBNAME as USER`: where a config points, without its password.
pub fn describe(c: &::postgres::Config) -> String {
    let host = match c.get_hosts().first() {
        Some(::postgres::config::Host::Tcp(h)) => h.clone(),
        #[cfg(unix)]
        Some(::postgres::config::Host::Unix(p)) => p.display().to_string(),
        None => "?".into(),
    };
    let port = c.get_ports().first().copied().unwrap_or(5432);
    format!(
        "{host}:{port}/{} as {}",
        c.get_dbname().unwrap_or("(default)"),
        c.get_user().unwrap_or("(default)")
    )
}

/// Runs `f` where the `postgres` client may block: on this thread, or on a scoped thread
/// when this one belongs to a tokio runtime.
fn off_runtime<T: Send>(f: impl FnOnce() -> T + Send) -> T {
    if tokio::runtime::Handle::try_current().is_err() {
        return f();
    }
    std::thread::scope(|s| match s.spawn(f).join() {
        Ok(v) => v,
        Err(panic) => std::panic::resume_unwind(panic),
    })
}

fn connect(config: &::postgres::Config, application: &str) -> anyhow::Result<Client> {
    let mut config = config.clone();
    if config.get_connect_timeout().is_none() {
        config.connect_timeout(Duration::from_secs(10));
    }
    config.application_name(application);
    config.connect(NoTls).map_err(|e| {
        anyhow::anyhow!(
            "--database: cannot connect to PostgreSQL at {}: {}",
            describe(&config),
            db_message(&e)
        )
    })
}

/// The server's own message for a database error, else the client's.
fn db_message(e: &::postgres::Error) -> String {
    match e.as_db_error() {
        Some(db) => format!("{}: {}", db.severity(), db.message()),
        None => match std::error::Error::source(e) {
            Some(s) => format!("{e}: {s}"),
            None => e.to_string(),
        },
    }
}

/// Brings the schema to the newest version this build knows; refuses a newer one.
fn migrate(c: &mut Client) -> anyhow::Result<()> {
    let mut tx = c.transaction()?;
    tx.execute("SELECT pg_advisory_xact_lock($1)", &[&MIGRATION_LOCK])?;
    tx.batch_execute(
        "CREATE TABLE IF NOT EXISTS sealdem_schema (
            version INTEGER PRIMARY KEY,
            applied_at TIMESTAMPTZ NOT NULL DEFAULT now()
        )",
    )?;
    let current: i32 = tx
        .query_one("SELECT COALESCE(MAX(version), 0) FROM sealdem_schema", &[])?
        .get(0);
    let latest = MIGRATIONS.last().map_or(0, |m| m.0);
    if current > latest {
        anyhow::bail!(
            "--database: the database has schema version {current}, newer than this sealdem knows ({latest}); run a newer sealdem"
        );
    }
    for (version, sql) in MIGRATIONS.iter().filter(|m| m.0 > current) {
        tx.batch_execute(sql)?;
        tx.execute(
            "INSERT INTO sealdem_schema (version) VALUES ($1)",
            &[version],
        )?;
        tracing::info!(version, "database schema migrated");
    }
    tx.commit()?;
    Ok(())
}

impl PgStore {
    /// Connects (`application` names the connection in `pg_stat_activity`) and migrates
    /// the schema.
    pub fn connect(config: &::postgres::Config, application: &str) -> anyhow::Result<PgStore> {
        let mut config = config.clone();
        config.application_name(application);
        let client = off_runtime(|| -> anyhow::Result<Client> {
            let mut c = connect(&config, application)?;
            migrate(&mut c).map_err(|e| match e.downcast_ref::<::postgres::Error>() {
                Some(pe) => anyhow::anyhow!("--database: migrating the schema: {}", db_message(pe)),
                None => e,
            })?;
            Ok(c)
        })?;
        Ok(PgStore {
            config,
            client: Mutex::new(Some(client)),
        })
    }

    /// Runs `f` on the connection (reconnecting first if the server closed it).
    fn with<T: Send>(
        &self,
        f: impl FnOnce(&mut Client) -> anyhow::Result<T> + Send,
    ) -> anyhow::Result<T> {
        let mut guard = self.client.lock().unwrap_or_else(|p| p.into_inner());
        let slot: &mut Option<Client> = &mut guard;
        let config = &self.config;
        off_runtime(move || {
            if slot.as_ref().is_none_or(|c| c.is_closed()) {
                let name = config
                    .get_application_name()
                    .unwrap_or("sealdem")
                    .to_string();
                *slot = Some(connect(config, &name)?);
            }
            let c = slot.as_mut().expect("connected above");
            f(c).map_err(|e| match e.downcast_ref::<::postgres::Error>() {
                Some(pe) => anyhow::anyhow!("PostgreSQL: {}", db_message(pe)),
                None => e,
            })
        })
    }

    fn ids(&self, sql: &'static str) -> anyhow::Result<Vec<String>> {
        self.with(|c| Ok(c.query(sql, &[])?.iter().map(|r| r.get(0)).collect()))
    }
}

impl Drop for PgStore {
    fn drop(&mut self) {
        // Closing sends a message through the client's own runtime.
        let client = self
            .client
            .get_mut()
            .unwrap_or_else(|p| p.into_inner())
            .take();
        if let Some(c) = client {
            off_runtime(move || drop(c));
        }
    }
}

fn queued_count(c: &mut impl GenericClient) -> anyhow::Result<usize> {
    let n: i64 = c
        .query_one("SELECT COUNT(*) FROM jobs WHERE status = 'queued'", &[])?
        .get(0);
    Ok(n as usize)
}

fn insert_job_row(c: &mut impl GenericClient, job: &NewJob<'_>) -> anyhow::Result<()> {
    c.execute(
        "INSERT INTO jobs (id, status, name, preset, design, duration_s, created_at)
         VALUES ($1, 'queued', $2, $3, $4, $5, $6)",
        &[
            &job.id,
            &job.name,
            &job.preset,
            &job.design.to_string(),
            &job.duration_s,
            &now(),
        ],
    )?;
    Ok(())
}

fn load_job(c: &mut impl GenericClient, id: &str) -> anyhow::Result<Option<Job>> {
    let sql = format!("SELECT {JOB_COLUMNS}, summary, design FROM jobs WHERE id = $1");
    let Some(r) = c.query_opt(&sql, &[&id])? else {
        return Ok(None);
    };
    let mut job = row_job(&r)?;
    let summary: Option<String> = r.get(15);
    let design: String = r.get(16);
    job.summary = summary.map(|s| serde_json::from_str(&s)).transpose()?;
    job.design = Some(serde_json::from_str(&design)?);
    Ok(Some(job))
}

/// The columns of `JOB_COLUMNS` as a job (without summary and design).
fn row_job(r: &Row) -> anyhow::Result<Job> {
    let status: String = r.get(1);
    let notes: String = r.get(12);
    Ok(Job {
        id: r.get(0),
        status: Status::parse(&status)?,
        name: r.get(2),
        preset: r.get(3),
        progress: r.get(4),
        sim_time_s: r.get(5),
        duration_s: r.get(6),
        eta_s: r.get(7),
        created_at: r.get(8),
        started_at: r.get(9),
        finished_at: r.get(10),
        attempts: r.get::<_, i32>(11) as u32,
        notes: serde_json::from_str(&notes)?,
        error: r.get(13),
        worker: r.get(14),
        summary: None,
        design: None,
    })
}

/// The guard of every write a claim makes: the job is running, as this attempt of this
/// worker (`$W` and `$A` are the claim's worker and attempt parameters).
fn claim_guard(w: usize, a: usize) -> String {
    format!("status = 'running' AND worker = ${w} AND attempts = ${a}")
}

impl Store for PgStore {
    fn shared(&self) -> bool {
        true
    }

    fn insert_job(&self, job: &NewJob<'_>, queue_limit: usize) -> anyhow::Result<Option<Job>> {
        self.with(|c| {
            let mut tx = c.transaction()?;
            if queued_count(&mut tx)? >= queue_limit {
                return Ok(None);
            }
            insert_job_row(&mut tx, job)?;
            let job = load_job(&mut tx, job.id)?;
            tx.commit()?;
            Ok(job)
        })
    }

    fn insert_sweep(
        &self,
        sweep: &Sweep,
        jobs: &[NewJob<'_>],
        queue_limit: usize,
    ) -> anyhow::Result<bool> {
        self.with(|c| {
            let mut tx = c.transaction()?;
            if queued_count(&mut tx)? + jobs.len() > queue_limit {
                return Ok(false);
            }
            tx.execute(
                "INSERT INTO sweeps (id, name, request, vary, created_at) VALUES ($1, $2, $3, $4, $5)",
                &[
                    &sweep.id,
                    &sweep.name,
                    &sweep.request.to_string(),
                    &sweep.vary.to_string(),
                    &sweep.created_at,
                ],
            )?;
            for (i, (job, point)) in jobs.iter().zip(&sweep.jobs).enumerate() {
                insert_job_row(&mut tx, job)?;
                tx.execute(
                    "INSERT INTO sweep_jobs (sweep_id, idx, job_id, point) VALUES ($1, $2, $3, $4)",
                    &[&sweep.id, &(i as i32), &job.id, &point.point.to_string()],
                )?;
            }
            tx.commit()?;
            Ok(true)
        })
    }

    fn sweep(&self, id: &str) -> anyhow::Result<Option<Sweep>> {
        self.with(|c| {
            let Some(r) = c.query_opt(
                "SELECT id, name, request, vary, created_at FROM sweeps WHERE id = $1",
                &[&id],
            )?
            else {
                return Ok(None);
            };
            let request: String = r.get(2);
            let vary: String = r.get(3);
            let mut jobs = Vec::new();
            for p in c.query(
                "SELECT job_id, point FROM sweep_jobs WHERE sweep_id = $1 ORDER BY idx",
                &[&id],
            )? {
                let point: String = p.get(1);
                jobs.push(SweepPoint {
                    job_id: p.get(0),
                    point: serde_json::from_str(&point)?,
                });
            }
            Ok(Some(Sweep {
                id: r.get(0),
                name: r.get(1),
                created_at: r.get(4),
                request: serde_json::from_str(&request)?,
                vary: serde_json::from_str(&vary)?,
                jobs,
            }))
        })
    }

    fn sweep_ids(&self) -> anyhow::Result<Vec<String>> {
        self.ids("SELECT id FROM sweeps ORDER BY seq DESC")
    }

    fn requeue_interrupted(&self, heartbeat_timeout: Duration) -> anyhow::Result<Vec<String>> {
        let secs = heartbeat_timeout.as_secs_f64();
        self.with(|c| {
            let mut tx = c.transaction()?;
            // Rows another process is requeueing right now are skipped, not waited for.
            let stale = tx.query(
                "SELECT id, notes, worker, cancel_requested FROM jobs
                 WHERE status = 'running'
                   AND (heartbeat_at IS NULL OR heartbeat_at <= now() - make_interval(secs => $1))
                 FOR UPDATE SKIP LOCKED",
                &[&secs],
            )?;
            let mut ids = Vec::new();
            for r in &stale {
                let id: String = r.get(0);
                let notes: String = r.get(1);
                let worker: Option<String> = r.get(2);
                let worker = worker.unwrap_or_else(|| "?".into());
                if r.get::<_, bool>(3) {
                    // Its cancel was asked for: the worker is gone, so the job ends here.
                    let note = format!("cancelled: worker {worker} stopped while stopping");
                    tx.execute(
                        "UPDATE jobs SET status = 'cancelled', finished_at = $2, eta_s = NULL,
                         heartbeat_at = NULL, notes = $3 WHERE id = $1",
                        &[&id, &now(), &push_note(&notes, note)?],
                    )?;
                } else {
                    let note =
                        format!("{RERUN_NOTE}: worker {worker} sent no heartbeat for {secs} s");
                    tx.execute(
                        "UPDATE jobs SET status = 'queued', progress = 0, sim_time_s = 0,
                         eta_s = NULL, started_at = NULL, worker = NULL, heartbeat_at = NULL,
                         notes = $2 WHERE id = $1",
                        &[&id, &push_note(&notes, note)?],
                    )?;
                    tx.execute("DELETE FROM samples WHERE job_id = $1", &[&id])?;
                }
                ids.push(id);
            }
            tx.commit()?;
            Ok(ids)
        })
    }

    fn queued_ids(&self) -> anyhow::Result<Vec<String>> {
        self.ids("SELECT id FROM jobs WHERE status = 'queued' ORDER BY seq")
    }

    fn running_ids(&self) -> anyhow::Result<Vec<String>> {
        self.ids("SELECT id FROM jobs WHERE status = 'running' ORDER BY seq")
    }

    fn claim_next(&self, worker: &str) -> anyhow::Result<Option<Claim>> {
        self.with(|c| {
            let mut tx = c.transaction()?;
            let row = tx.query_opt(
                "WITH next AS (
                     SELECT id FROM jobs WHERE status = 'queued'
                     ORDER BY seq LIMIT 1 FOR UPDATE SKIP LOCKED)
                 UPDATE jobs SET status = 'running', attempts = jobs.attempts + 1,
                     started_at = $2, progress = 0, sim_time_s = 0, eta_s = NULL,
                     worker = $1, heartbeat_at = now(), cancel_requested = FALSE
                 FROM next WHERE jobs.id = next.id
                 RETURNING jobs.id, jobs.design, jobs.attempts",
                &[&worker, &now()],
            )?;
            let Some(r) = row else {
                return Ok(None);
            };
            let id: String = r.get(0);
            let design: String = r.get(1);
            tx.execute("DELETE FROM samples WHERE job_id = $1", &[&id])?;
            tx.commit()?;
            Ok(Some(Claim {
                id,
                design: serde_json::from_str(&design)?,
                worker: worker.to_string(),
                attempt: r.get::<_, i32>(2) as u32,
            }))
        })
    }

    fn cancel_queued(&self, id: &str) -> anyhow::Result<bool> {
        self.with(|c| {
            let n = c.execute(
                "UPDATE jobs SET status = 'cancelled', finished_at = $2
                 WHERE id = $1 AND status = 'queued'",
                &[&id, &now()],
            )?;
            Ok(n == 1)
        })
    }

    fn request_cancel(&self, id: &str) -> anyhow::Result<bool> {
        self.with(|c| {
            let n = c.execute(
                "UPDATE jobs SET cancel_requested = TRUE WHERE id = $1 AND status = 'running'",
                &[&id],
            )?;
            Ok(n == 1)
        })
    }

    fn add_sample(
        &self,
        claim: &Claim,
        s: &StoredSample,
        progress: f64,
        sim_time_s: f64,
        eta_s: Option<f64>,
    ) -> anyhow::Result<bool> {
        let attempt = claim.attempt as i32;
        let guard = claim_guard(5, 6);
        self.with(|c| {
            let mut tx = c.transaction()?;
            let n = tx.execute(
                &format!(
                    "UPDATE jobs SET progress = $2, sim_time_s = $3, eta_s = $4, heartbeat_at = now()
                     WHERE id = $1 AND {guard}"
                ),
                &[
                    &claim.id,
                    &progress,
                    &sim_time_s,
                    &eta_s,
                    &claim.worker,
                    &attempt,
                ],
            )?;
            if n == 0 {
                return Ok(false);
            }
            tx.execute(
                "INSERT INTO samples (job_id, idx, json, csv) VALUES ($1, $2, $3, $4)
                 ON CONFLICT (job_id, idx) DO UPDATE SET json = EXCLUDED.json, csv = EXCLUDED.csv",
                &[&claim.id, &(s.index as i64), &s.json.to_string(), &s.csv],
            )?;
            tx.commit()?;
            Ok(true)
        })
    }

    fn heartbeat(&self, claim: &Claim) -> anyhow::Result<Beat> {
        let attempt = claim.attempt as i32;
        let guard = claim_guard(2, 3);
        self.with(|c| {
            let row = c.query_opt(
                &format!(
                    "UPDATE jobs SET heartbeat_at = now() WHERE id = $1 AND {guard}
                     RETURNING cancel_requested"
                ),
                &[&claim.id, &claim.worker, &attempt],
            )?;
            Ok(match row {
                None => Beat::Lost,
                Some(r) if r.get::<_, bool>(0) => Beat::CancelRequested,
                Some(_) => Beat::Running,
            })
        })
    }

    fn finish(
        &self,
        claim: &Claim,
        status: Status,
        summary: Option<&serde_json::Value>,
        error: Option<&str>,
    ) -> anyhow::Result<bool> {
        let done = status == Status::Done;
        let attempt = claim.attempt as i32;
        let summary = summary.map(|s| s.to_string());
        let guard = claim_guard(7, 8);
        self.with(|c| {
            let n = c.execute(
                &format!(
                    "UPDATE jobs SET status = $2, summary = $3, error = $4, finished_at = $5,
                     eta_s = CASE WHEN $6 THEN 0 ELSE NULL END,
                     progress = CASE WHEN $6 THEN 1 ELSE progress END,
                     heartbeat_at = NULL
                     WHERE id = $1 AND {guard}"
                ),
                &[
                    &claim.id,
                    &status.as_str(),
                    &summary,
                    &error,
                    &now(),
                    &done,
                    &claim.worker,
                    &attempt,
                ],
            )?;
            Ok(n == 1)
        })
    }

    fn job(&self, id: &str) -> anyhow::Result<Option<Job>> {
        self.with(|c| load_job(c, id))
    }

    fn jobs(&self) -> anyhow::Result<Vec<Job>> {
        self.with(|c| {
            let sql = format!("SELECT {JOB_COLUMNS} FROM jobs ORDER BY seq DESC");
            c.query(&sql, &[])?.iter().map(row_job).collect()
        })
    }

    fn job_states(&self, ids: &[String]) -> anyhow::Result<Vec<JobState>> {
        self.with(|c| {
            let rows = c.query(
                "SELECT id, status, progress, sim_time_s, eta_s, attempts, worker, error
                 FROM jobs WHERE id = ANY($1)",
                &[&ids],
            )?;
            rows.iter()
                .map(|r| {
                    let status: String = r.get(1);
                    Ok(JobState {
                        id: r.get(0),
                        status: Status::parse(&status)?,
                        progress: r.get(2),
                        sim_time_s: r.get(3),
                        eta_s: r.get(4),
                        attempts: r.get::<_, i32>(5) as u32,
                        worker: r.get(6),
                        error: r.get(7),
                    })
                })
                .collect()
        })
    }

    fn counts(&self) -> anyhow::Result<Vec<(String, u64)>> {
        self.with(|c| {
            Ok(
                c.query("SELECT status, COUNT(*) FROM jobs GROUP BY status", &[])?
                    .iter()
                    .map(|r| (r.get(0), r.get::<_, i64>(1) as u64))
                    .collect(),
            )
        })
    }

    fn samples(&self, id: &str, after: Option<u64>) -> anyhow::Result<Vec<StoredSample>> {
        let after = after.map(|a| a as i64).unwrap_or(-1);
        self.with(|c| {
            let rows = c.query(
                "SELECT idx, json, csv FROM samples WHERE job_id = $1 AND idx > $2 ORDER BY idx",
                &[&id, &after],
            )?;
            rows.iter()
                .map(|r| {
                    let json: String = r.get(1);
                    Ok(StoredSample {
                        index: r.get::<_, i64>(0) as u64,
                        json: serde_json::from_str(&json)?,
                        csv: r.get(2),
                    })
                })
                .collect()
        })
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A fresh database on the test server `SEALDEM_TEST_DATABASE_URL` points to (a role
    /// that may create databases), or `None` — and a note — when it is unset, unless
    /// `SEALDEM_REQUIRE_POSTGRES=1` (scripts/test), which makes that a failure.
    pub(crate) fn fresh_database(name: &str) -> Option<::postgres::Config> {
        let Ok(url) = std::env::var("SEALDEM_TEST_DATABASE_URL") else {
            if std::env::var("SEALDEM_REQUIRE_POSTGRES").is_ok_and(|v| v == "1") {
                panic!("SEALDEM_REQUIRE_POSTGRES=1 but SEALDEM_TEST_DATABASE_URL is not set");
            }
            eprintln!(
                "SKIPPED {name} on PostgreSQL: SEALDEM_TEST_DATABASE_URL is not set (scripts/postgres starts a server)"
            );
            return None;
        };
        let admin: ::postgres::Config = url.parse().expect("SEALDEM_TEST_DATABASE_URL");
        let db = format!("sealdem_unit_{}_{name}", std::process::id());
        let mut c = admin.connect(NoTls).expect("the test PostgreSQL server");
        c.batch_execute(&format!("DROP DATABASE IF EXISTS {db}"))
            .unwrap();
        c.batch_execute(&format!("CREATE DATABASE {db}")).unwrap();
        let mut config = admin.clone();
        config.dbname(&db);
        Some(config)
    }

    #[test]
    fn postgres_keeps_the_store_contract() {
        let Some(config) = fresh_database("contract") else {
            return;
        };
        let open = || -> Box<dyn Store> { Box::new(PgStore::connect(&config, "test").unwrap()) };
        super::super::tests::store_contract(open(), &open);
    }

    #[test]
    fn postgres_inserts_sweeps_whole() {
        let Some(config) = fresh_database("sweep") else {
            return;
        };
        super::super::tests::sweep_contract(Box::new(PgStore::connect(&config, "test").unwrap()));
    }

    #[test]
    fn concurrent_claims_never_take_a_job_twice_and_migrations_run_once() {
        let Some(config) = fresh_database("claims") else {
            return;
        };
        // Eight stores connect at once: the schema is made once, under the advisory lock.
        let stores: Vec<PgStore> = std::thread::scope(|s| {
            let hs: Vec<_> = (0..8)
                .map(|_| s.spawn(|| PgStore::connect(&config, "test").unwrap()))
                .collect();
            hs.into_iter().map(|h| h.join().unwrap()).collect()
        });
        let d = serde_json::json!({});
        let ids: Vec<String> = (0..40).map(|i| format!("job{i:02}")).collect();
        for id in &ids {
            let job = NewJob {
                id,
                name: "x",
                preset: None,
                design: &d,
                duration_s: 1.0,
            };
            stores[0].insert_job(&job, 100).unwrap().unwrap();
        }
        let mut taken: Vec<String> = std::thread::scope(|s| {
            let hs: Vec<_> = stores
                .iter()
                .enumerate()
                .map(|(w, st)| {
                    s.spawn(move || {
                        let mut mine = Vec::new();
                        while let Some(c) = st.claim_next(&format!("w{w}")).unwrap() {
                            mine.push(c.id);
                        }
                        mine
                    })
                })
                .collect();
            hs.into_iter().flat_map(|h| h.join().unwrap()).collect()
        });
        taken.sort();
        assert_eq!(taken, ids, "every job claimed exactly once");
        let mut c = config.connect(NoTls).unwrap();
        let versions: i64 = c
            .query_one("SELECT COUNT(*) FROM sealdem_schema", &[])
            .unwrap()
            .get(0);
        assert_eq!(versions, MIGRATIONS.len() as i64);
    }

    #[test]
    fn an_unreachable_database_is_one_line_naming_the_flag() {
        // A port nothing listens on (bound, then closed).
        let port = std::net::TcpListener::bind("127.0.0.1:0")
            .unwrap()
            .local_addr()
            .unwrap()
            .port();
        let config: ::postgres::Config = format!("postgres://u:pw@127.0.0.1:{port}/x")
            .parse()
            .unwrap();
        let e = PgStore::connect(&config, "test").err().unwrap();
        let m = format!("{e:#}");
        assert!(
            m.starts_with("--database: cannot connect to PostgreSQL at 127.0.0.1:"),
            "{m}"
        );
        assert!(!m.contains("pw") && !m.contains('\n'), "{m}");
    }
}
