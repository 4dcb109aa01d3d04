//! The job store: one SQLite database (`DATA/sealdem.sqlite`, WAL) holding every job's
//! record and the samples of its series as they arrive. Calls are short; one connection
//! behind a mutex serves the HTTP handlers and the workers.

use std::path::Path;
use std::sync::{Mutex, MutexGuard};
use std::time::{SystemTime, UNIX_EPOCH};

use anyhow::Context;
use rusqlite::{Connection, OptionalExtension, params};
use serde::Serialize;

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

pub struct Store {
    conn: Mutex<Connection>,
}

const SCHEMA: &str = "
CREATE TABLE IF NOT EXISTS jobs (
    seq INTEGER PRIMARY KEY AUTOINCREMENT,
    id TEXT NOT NULL UNIQUE,
    status TEXT NOT NULL,
    name TEXT NOT NULL,
    preset TEXT,
    design TEXT NOT NULL,
    duration_s REAL NOT NULL,
    progress REAL NOT NULL DEFAULT 0,
    sim_time_s REAL NOT NULL DEFAULT 0,
    eta_s REAL,
    created_at TEXT NOT NULL,
    started_at TEXT,
    finished_at TEXT,
    attempts INTEGER NOT NULL DEFAULT 0,
    notes TEXT NOT NULL DEFAULT '[]',
    error TEXT,
    summary TEXT
);
CREATE INDEX IF NOT EXISTS jobs_status ON jobs (status, seq);
CREATE TABLE IF NOT EXISTS samples (
    job_id TEXT NOT NULL,
    idx INTEGER NOT NULL,
    json TEXT NOT NULL,
    csv TEXT NOT NULL,
    PRIMARY KEY (job_id, idx)
) WITHOUT ROWID;
CREATE TABLE IF NOT EXISTS sweeps (
    seq INTEGER PRIMARY KEY AUTOINCREMENT,
    id TEXT NOT NULL UNIQUE,
    name TEXT NOT NULL,
    request TEXT NOT NULL,
    vary TEXT NOT NULL,
    created_at TEXT NOT NULL
);
CREATE TABLE IF NOT EXISTS sweep_jobs (
    sweep_id TEXT NOT NULL,
    idx INTEGER NOT NULL,
    job_id TEXT NOT NULL UNIQUE,
    point TEXT NOT NULL,
    PRIMARY KEY (sweep_id, idx)
) WITHOUT ROWID;
";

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

/// The note a job gets when the server died while it ran and it is queued again.
pub const RERUN_NOTE: &str = "re-run after an interrupted attempt";

const JOB_COLUMNS: &str = "id, status, name, preset, progress, sim_time_s, duration_s, eta_s, \
     created_at, started_at, finished_at, attempts, notes, error";

impl Store {
    /// Opens (or creates) the database in WAL mode.
    pub fn open(path: &Path) -> anyhow::Result<Store> {
        let conn = Connection::open(path)
            .with_context(|| format!("cannot open the database {}", path.display()))?;
        conn.busy_timeout(std::time::Duration::from_secs(5))?;
        let mode: String = conn.query_row("PRAGMA journal_mode=WAL", [], |r| r.get(0))?;
        if !mode.eq_ignore_ascii_case("wal") {
            anyhow::bail!("the database {} refused WAL mode ({mode})", path.display());
        }
        conn.execute_batch("PRAGMA synchronous=NORMAL; PRAGMA foreign_keys=ON;")?;
        conn.execute_batch(SCHEMA)?;
        Ok(Store {
            conn: Mutex::new(conn),
        })
    }

    fn conn(&self) -> MutexGuard<'_, Connection> {
        // A panic while holding the lock leaves SQLite itself consistent (every change is
        // one statement or one transaction), so a poisoned lock is still usable.
        self.conn.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Inserts a new queued job unless `queue_limit` jobs are already queued; returns the
    /// job as inserted, or `None` (and inserts nothing) when the queue is full.
    pub fn insert_job(
        &self,
        id: &str,
        name: &str,
        preset: Option<&str>,
        design: &serde_json::Value,
        duration_s: f64,
        queue_limit: usize,
    ) -> anyhow::Result<Option<Job>> {
        let mut conn = self.conn();
        let tx = conn.transaction()?;
        if queued_count(&tx)? >= queue_limit {
            return Ok(None);
        }
        let job = NewJob {
            id,
            name,
            preset,
            design,
            duration_s,
        };
        insert_job_row(&tx, &job)?;
        let job = load_job(&tx, id)?;
        tx.commit()?;
        Ok(job)
    }

    /// Inserts a sweep and all its jobs (queued), or nothing when they would not all fit
    /// under `queue_limit`; returns whether it was inserted.
    pub fn insert_sweep(
        &self,
        sweep: &Sweep,
        jobs: &[NewJob<'_>],
        queue_limit: usize,
    ) -> anyhow::Result<bool> {
        let mut conn = self.conn();
        let tx = conn.transaction()?;
        if queued_count(&tx)? + jobs.len() > queue_limit {
            return Ok(false);
        }
        tx.execute(
            "INSERT INTO sweeps (id, name, request, vary, created_at) VALUES (?1, ?2, ?3, ?4, ?5)",
            params![
                sweep.id,
                sweep.name,
                sweep.request.to_string(),
                sweep.vary.to_string(),
                sweep.created_at
            ],
        )?;
        for (i, (job, point)) in jobs.iter().zip(&sweep.jobs).enumerate() {
            insert_job_row(&tx, job)?;
            tx.execute(
                "INSERT INTO sweep_jobs (sweep_id, idx, job_id, point) VALUES (?1, ?2, ?3, ?4)",
                params![sweep.id, i as i64, job.id, point.point.to_string()],
            )?;
        }
        tx.commit()?;
        Ok(true)
    }

    /// One sweep with its jobs in order; `None` if there is no such sweep.
    pub fn sweep(&self, id: &str) -> anyhow::Result<Option<Sweep>> {
        let conn = self.conn();
        let row = conn
            .query_row(
                "SELECT id, name, request, vary, created_at FROM sweeps WHERE id = ?1",
                params![id],
                |r| {
                    Ok((
                        r.get::<_, String>(0)?,
                        r.get::<_, String>(1)?,
                        r.get::<_, String>(2)?,
                        r.get::<_, String>(3)?,
                        r.get::<_, String>(4)?,
                    ))
                },
            )
            .optional()?;
        let Some((id, name, request, vary, created_at)) = row else {
            return Ok(None);
        };
        let mut st =
            conn.prepare("SELECT job_id, point FROM sweep_jobs WHERE sweep_id = ?1 ORDER BY idx")?;
        let rows = st.query_map(params![id], |r| {
            Ok((r.get::<_, String>(0)?, r.get::<_, String>(1)?))
        })?;
        let mut jobs = Vec::new();
        for r in rows {
            let (job_id, point) = r?;
            jobs.push(SweepPoint {
                job_id,
                point: serde_json::from_str(&point)?,
            });
        }
        Ok(Some(Sweep {
            id,
            name,
            created_at,
            request: serde_json::from_str(&request)?,
            vary: serde_json::from_str(&vary)?,
            jobs,
        }))
    }

    /// Ids of every sweep, newest first.
    pub fn sweep_ids(&self) -> anyhow::Result<Vec<String>> {
        let conn = self.conn();
        let mut st = conn.prepare("SELECT id FROM sweeps ORDER BY seq DESC")?;
        let ids = st
            .query_map([], |r| r.get(0))?
            .collect::<Result<Vec<String>, _>>()?;
        Ok(ids)
    }

    /// Jobs the server was running when it died go back to the queue, with a note, their
    /// stale samples removed. Returns their ids.
    pub fn requeue_interrupted(&self) -> anyhow::Result<Vec<String>> {
        let mut conn = self.conn();
        let tx = conn.transaction()?;
        let ids: Vec<(String, String)> = {
            let mut st = tx.prepare("SELECT id, notes FROM jobs WHERE status = 'running'")?;
            st.query_map([], |r| Ok((r.get(0)?, r.get(1)?)))?
                .collect::<Result<_, _>>()?
        };
        for (id, notes) in &ids {
            let mut notes: Vec<String> = serde_json::from_str(notes).unwrap_or_default();
            notes.push(RERUN_NOTE.to_string());
            tx.execute(
                "UPDATE jobs SET status = 'queued', progress = 0, sim_time_s = 0, eta_s = NULL,
                 started_at = NULL, notes = ?2 WHERE id = ?1",
                params![id, serde_json::to_string(&notes)?],
            )?;
            tx.execute("DELETE FROM samples WHERE job_id = ?1", params![id])?;
        }
        tx.commit()?;
        Ok(ids.into_iter().map(|(id, _)| id).collect())
    }

    /// Ids of queued jobs, oldest first.
    pub fn queued_ids(&self) -> anyhow::Result<Vec<String>> {
        let conn = self.conn();
        let mut st = conn.prepare("SELECT id FROM jobs WHERE status = 'queued' ORDER BY seq")?;
        let ids = st
            .query_map([], |r| r.get(0))?
            .collect::<Result<Vec<String>, _>>()?;
        Ok(ids)
    }

    /// Marks a queued job running (one more attempt) and clears its samples; returns its
    /// design, or `None` if the job is no longer queued (cancelled meanwhile).
    pub fn claim(&self, id: &str) -> anyhow::Result<Option<serde_json::Value>> {
        let mut conn = self.conn();
        let tx = conn.transaction()?;
        let n = tx.execute(
            "UPDATE jobs SET status = 'running', attempts = attempts + 1, started_at = ?2,
             progress = 0, sim_time_s = 0, eta_s = NULL
             WHERE id = ?1 AND status = 'queued'",
            params![id, now()],
        )?;
        if n == 0 {
            return Ok(None);
        }
        tx.execute("DELETE FROM samples WHERE job_id = ?1", params![id])?;
        let design: String =
            tx.query_row("SELECT design FROM jobs WHERE id = ?1", params![id], |r| {
                r.get(0)
            })?;
        tx.commit()?;
        Ok(Some(serde_json::from_str(&design)?))
    }

    /// Cancels a job that is still queued; false if it is not queued.
    pub fn cancel_queued(&self, id: &str) -> anyhow::Result<bool> {
        let n = self.conn().execute(
            "UPDATE jobs SET status = 'cancelled', finished_at = ?2
             WHERE id = ?1 AND status = 'queued'",
            params![id, now()],
        )?;
        Ok(n == 1)
    }

    /// Stores one sample and the job's progress with it.
    pub fn add_sample(
        &self,
        id: &str,
        s: &StoredSample,
        progress: f64,
        sim_time_s: f64,
        eta_s: Option<f64>,
    ) -> anyhow::Result<()> {
        let mut conn = self.conn();
        let tx = conn.transaction()?;
        tx.execute(
            "INSERT OR REPLACE INTO samples (job_id, idx, json, csv) VALUES (?1, ?2, ?3, ?4)",
            params![id, s.index as i64, s.json.to_string(), s.csv],
        )?;
        tx.execute(
            "UPDATE jobs SET progress = ?2, sim_time_s = ?3, eta_s = ?4 WHERE id = ?1",
            params![id, progress, sim_time_s, eta_s],
        )?;
        tx.commit()?;
        Ok(())
    }

    /// Records how a run ended.
    pub fn finish(
        &self,
        id: &str,
        status: Status,
        summary: Option<&serde_json::Value>,
        error: Option<&str>,
    ) -> anyhow::Result<()> {
        let done = status == Status::Done;
        self.conn().execute(
            "UPDATE jobs SET status = ?2, summary = ?3, error = ?4, finished_at = ?5,
             eta_s = CASE WHEN ?6 THEN 0 ELSE NULL END,
             progress = CASE WHEN ?6 THEN 1 ELSE progress END
             WHERE id = ?1",
            params![
                id,
                status.as_str(),
                summary.map(|s| s.to_string()),
                error,
                now(),
                done
            ],
        )?;
        Ok(())
    }

    /// One job with its summary and design; `None` if there is no such job.
    pub fn job(&self, id: &str) -> anyhow::Result<Option<Job>> {
        load_job(&self.conn(), id)
    }

    /// Every job, newest first, without summaries and designs.
    pub fn jobs(&self) -> anyhow::Result<Vec<Job>> {
        let conn = self.conn();
        let sql = format!("SELECT {JOB_COLUMNS} FROM jobs ORDER BY seq DESC");
        let mut st = conn.prepare(&sql)?;
        let rows = st.query_map([], row_job)?;
        let mut out = Vec::new();
        for r in rows {
            out.push(r??);
        }
        Ok(out)
    }

    /// Counts of jobs per status.
    pub fn counts(&self) -> anyhow::Result<Vec<(String, u64)>> {
        let conn = self.conn();
        let mut st = conn.prepare("SELECT status, COUNT(*) FROM jobs GROUP BY status")?;
        let rows = st
            .query_map([], |r| Ok((r.get(0)?, r.get::<_, i64>(1)? as u64)))?
            .collect::<Result<_, _>>()?;
        Ok(rows)
    }

    /// The job's samples so far, in order; `after` skips those with a smaller or equal index.
    pub fn samples(&self, id: &str, after: Option<u64>) -> anyhow::Result<Vec<StoredSample>> {
        let conn = self.conn();
        let mut st = conn.prepare(
            "SELECT idx, json, csv FROM samples WHERE job_id = ?1 AND idx > ?2 ORDER BY idx",
        )?;
        let after = after.map(|a| a as i64).unwrap_or(-1);
        let rows = st.query_map(params![id, after], |r| {
            Ok((
                r.get::<_, i64>(0)?,
                r.get::<_, String>(1)?,
                r.get::<_, String>(2)?,
            ))
        })?;
        let mut out = Vec::new();
        for r in rows {
            let (idx, json, csv) = r?;
            out.push(StoredSample {
                index: idx as u64,
                json: serde_json::from_str(&json)?,
                csv,
            });
        }
        Ok(out)
    }
}

fn queued_count(conn: &Connection) -> anyhow::Result<usize> {
    let n: i64 = conn.query_row(
        "SELECT COUNT(*) FROM jobs WHERE status = 'queued'",
        [],
        |r| r.get(0),
    )?;
    Ok(n as usize)
}

fn insert_job_row(conn: &Connection, job: &NewJob<'_>) -> anyhow::Result<()> {
    conn.execute(
        "INSERT INTO jobs (id, status, name, preset, design, duration_s, created_at)
         VALUES (?1, 'queued', ?2, ?3, ?4, ?5, ?6)",
        params![
            job.id,
            job.name,
            job.preset,
            job.design.to_string(),
            job.duration_s,
            now()
        ],
    )?;
    Ok(())
}

fn load_job(conn: &Connection, id: &str) -> anyhow::Result<Option<Job>> {
    let sql = format!("SELECT {JOB_COLUMNS}, summary, design FROM jobs WHERE id = ?1");
    let row = conn
        .query_row(&sql, params![id], |r| {
            Ok((
                row_job(r)?,
                r.get::<_, Option<String>>(14)?,
                r.get::<_, String>(15)?,
            ))
        })
        .optional()?;
    let Some((job, summary, design)) = row else {
        return Ok(None);
    };
    let mut job = job?;
    job.summary = summary.map(|s| serde_json::from_str(&s)).transpose()?;
    job.design = Some(serde_json::from_str(&design)?);
    Ok(Some(job))
}

/// The columns of `JOB_COLUMNS` as a job (without summary and design); the inner result
/// carries errors of the stored JSON and status text.
fn row_job(r: &rusqlite::Row<'_>) -> rusqlite::Result<anyhow::Result<Job>> {
    let status: String = r.get(1)?;
    let notes: String = r.get(12)?;
    let job = |status: Status, notes: Vec<String>| -> rusqlite::Result<Job> {
        Ok(Job {
            id: r.get(0)?,
            status,
            name: r.get(2)?,
            preset: r.get(3)?,
            progress: r.get(4)?,
            sim_time_s: r.get(5)?,
            duration_s: r.get(6)?,
            eta_s: r.get(7)?,
            created_at: r.get(8)?,
            started_at: r.get(9)?,
            finished_at: r.get(10)?,
            attempts: r.get(11)?,
            notes,
            error: r.get(13)?,
            summary: None,
            design: None,
        })
    };
    let status = match Status::parse(&status) {
        Ok(s) => s,
        Err(e) => return Ok(Err(e)),
    };
    let notes = match serde_json::from_str(&notes) {
        Ok(n) => n,
        Err(e) => return Ok(Err(e.into())),
    };
    Ok(Ok(job(status, notes)?))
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

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn rfc3339_matches_known_instants() {
        let at = |s: u64, ms: u64| rfc3339(UNIX_EPOCH + Duration::from_millis(s * 1000 + ms));
        assert_eq!(at(0, 0), "1970-01-01T00:00:00.000Z");
        assert_eq!(at(951_782_400, 5), "2000-02-29T00:00:00.005Z");
        assert_eq!(at(1_796_718_337, 123), "2026-12-08T08:25:37.123Z");
    }

    fn temp_store(name: &str) -> (Store, std::path::PathBuf) {
        let dir = std::env::temp_dir().join(format!("sealdem-store-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        (Store::open(&dir.join("sealdem.sqlite")).unwrap(), dir)
    }

    #[test]
    fn queue_limit_and_requeue_after_an_interrupted_attempt() {
        let (st, dir) = temp_store("queue");
        let d = serde_json::json!({"name": "x"});
        let a = st.insert_job("a", "x", None, &d, 1.0, 2).unwrap().unwrap();
        assert_eq!(a.status, Status::Queued);
        assert!(st.insert_job("b", "x", None, &d, 1.0, 2).unwrap().is_some());
        assert!(st.insert_job("c", "x", None, &d, 1.0, 2).unwrap().is_none());
        assert_eq!(st.queued_ids().unwrap(), ["a", "b"]);
        assert!(st.claim("a").unwrap().is_some());
        assert!(st.claim("a").unwrap().is_none(), "claimed twice");
        let s = StoredSample {
            index: 0,
            json: serde_json::json!({"t_s": 0.0}),
            csv: "0".into(),
        };
        st.add_sample("a", &s, 0.5, 0.5, Some(1.0)).unwrap();
        assert!(st.cancel_queued("b").unwrap());
        assert!(
            !st.cancel_queued("a").unwrap(),
            "a running job is not queued"
        );
        // The server dies with `a` running: on restart it is queued again, without samples.
        drop(st);
        let st = Store::open(&dir.join("sealdem.sqlite")).unwrap();
        assert_eq!(st.requeue_interrupted().unwrap(), ["a"]);
        let a = st.job("a").unwrap().unwrap();
        assert_eq!(a.status, Status::Queued);
        assert_eq!(a.progress, 0.0);
        assert_eq!(a.notes, [RERUN_NOTE]);
        assert!(st.samples("a", None).unwrap().is_empty());
        assert!(st.claim("a").unwrap().is_some());
        assert_eq!(st.job("a").unwrap().unwrap().attempts, 2);
        let list: Vec<String> = st.jobs().unwrap().into_iter().map(|j| j.id).collect();
        assert_eq!(list, ["b", "a"], "newest first");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
