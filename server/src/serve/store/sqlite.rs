//! The embedded store: one SQLite database (`DATA/sealdem.sqlite`, WAL) holding every
//! job's record and the samples of its series as they arrive. Calls are short; one
//! connection behind a mutex serves the HTTP handlers and the workers, all in this process,
//! so a claim needs no more than that mutex and no heartbeat is kept.

use std::path::Path;
use std::sync::{Mutex, MutexGuard};
use std::time::Duration;

use anyhow::Context;
use rusqlite::{Connection, OptionalExtension, params};

use super::{
    Beat, Claim, Job, NewJob, RERUN_NOTE, Status, Store, StoredSample, Sweep, SweepPoint, now,
    push_note,
};

pub struct SqliteStore {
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

const JOB_COLUMNS: &str = "id, status, name, preset, progress, sim_time_s, duration_s, eta_s, \
     created_at, started_at, finished_at, attempts, notes, error";

impl SqliteStore {
    /// Opens (or creates) the database in WAL mode.
    pub fn open(path: &Path) -> anyhow::Result<SqliteStore> {
        let conn = Connection::open(path)
            .with_context(|| format!("cannot open the database {}", path.display()))?;
        conn.busy_timeout(std::time::Duration::from_secs(5))?;
        let mode: String = conn.query_row("PRAGMA journal_mode=WAL", [], |r| r.get(0))?;
        if !mode.eq_ignore_ascii_case("wal") {
            anyhow::bail!("the database {} refused WAL mode ({mode})", path.display());
        }
        conn.execute_batch("PRAGMA synchronous=NORMAL; PRAGMA foreign_keys=ON;")?;
        conn.execute_batch(SCHEMA)?;
        Ok(SqliteStore {
            conn: Mutex::new(conn),
        })
    }

    fn conn(&self) -> MutexGuard<'_, Connection> {
        // A panic while holding the lock leaves SQLite itself consistent (every change is
        // one statement or one transaction), so a poisoned lock is still usable.
        self.conn.lock().unwrap_or_else(|p| p.into_inner())
    }

    fn ids(&self, sql: &str) -> anyhow::Result<Vec<String>> {
        let conn = self.conn();
        let mut st = conn.prepare(sql)?;
        let ids = st
            .query_map([], |r| r.get(0))?
            .collect::<Result<Vec<String>, _>>()?;
        Ok(ids)
    }
}

impl Store for SqliteStore {
    fn shared(&self) -> bool {
        false
    }

    fn insert_job(&self, job: &NewJob<'_>, queue_limit: usize) -> anyhow::Result<Option<Job>> {
        let mut conn = self.conn();
        let tx = conn.transaction()?;
        if queued_count(&tx)? >= queue_limit {
            return Ok(None);
        }
        insert_job_row(&tx, job)?;
        let job = load_job(&tx, job.id)?;
        tx.commit()?;
        Ok(job)
    }

    fn insert_sweep(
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

    fn sweep(&self, id: &str) -> anyhow::Result<Option<Sweep>> {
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

    fn sweep_ids(&self) -> anyhow::Result<Vec<String>> {
        self.ids("SELECT id FROM sweeps ORDER BY seq DESC")
    }

    fn requeue_interrupted(&self, _heartbeat_timeout: Duration) -> anyhow::Result<Vec<String>> {
        let mut conn = self.conn();
        let tx = conn.transaction()?;
        let ids: Vec<(String, String)> = {
            let mut st = tx.prepare("SELECT id, notes FROM jobs WHERE status = 'running'")?;
            st.query_map([], |r| Ok((r.get(0)?, r.get(1)?)))?
                .collect::<Result<_, _>>()?
        };
        for (id, notes) in &ids {
            tx.execute(
                "UPDATE jobs SET status = 'queued', progress = 0, sim_time_s = 0, eta_s = NULL,
                 started_at = NULL, notes = ?2 WHERE id = ?1",
                params![id, push_note(notes, RERUN_NOTE.to_string())?],
            )?;
            tx.execute("DELETE FROM samples WHERE job_id = ?1", params![id])?;
        }
        tx.commit()?;
        Ok(ids.into_iter().map(|(id, _)| id).collect())
    }

    fn queued_ids(&self) -> anyhow::Result<Vec<String>> {
        self.ids("SELECT id FROM jobs WHERE status = 'queued' ORDER BY seq")
    }

    fn running_ids(&self) -> anyhow::Result<Vec<String>> {
        self.ids("SELECT id FROM jobs WHERE status = 'running' ORDER BY seq")
    }

    fn claim_next(&self, worker: &str) -> anyhow::Result<Option<Claim>> {
        let mut conn = self.conn();
        let tx = conn.transaction()?;
        let id: Option<String> = tx
            .query_row(
                "SELECT id FROM jobs WHERE status = 'queued' ORDER BY seq LIMIT 1",
                [],
                |r| r.get(0),
            )
            .optional()?;
        let Some(id) = id else {
            return Ok(None);
        };
        tx.execute(
            "UPDATE jobs SET status = 'running', attempts = attempts + 1, started_at = ?2,
             progress = 0, sim_time_s = 0, eta_s = NULL WHERE id = ?1",
            params![id, now()],
        )?;
        tx.execute("DELETE FROM samples WHERE job_id = ?1", params![id])?;
        let (design, attempt): (String, u32) = tx.query_row(
            "SELECT design, attempts FROM jobs WHERE id = ?1",
            params![id],
            |r| Ok((r.get(0)?, r.get(1)?)),
        )?;
        tx.commit()?;
        Ok(Some(Claim {
            id,
            design: serde_json::from_str(&design)?,
            worker: worker.to_string(),
            attempt,
        }))
    }

    fn cancel_queued(&self, id: &str) -> anyhow::Result<bool> {
        let n = self.conn().execute(
            "UPDATE jobs SET status = 'cancelled', finished_at = ?2
             WHERE id = ?1 AND status = 'queued'",
            params![id, now()],
        )?;
        Ok(n == 1)
    }

    /// Only this process runs the jobs: the worker reads the cancel flag of the server's
    /// hub, so there is nothing to store.
    fn request_cancel(&self, id: &str) -> anyhow::Result<bool> {
        let n: i64 = self.conn().query_row(
            "SELECT COUNT(*) FROM jobs WHERE id = ?1 AND status = 'running'",
            params![id],
            |r| r.get(0),
        )?;
        Ok(n == 1)
    }

    fn add_sample(
        &self,
        claim: &Claim,
        s: &StoredSample,
        progress: f64,
        sim_time_s: f64,
        eta_s: Option<f64>,
    ) -> anyhow::Result<bool> {
        let mut conn = self.conn();
        let tx = conn.transaction()?;
        tx.execute(
            "INSERT OR REPLACE INTO samples (job_id, idx, json, csv) VALUES (?1, ?2, ?3, ?4)",
            params![claim.id, s.index as i64, s.json.to_string(), s.csv],
        )?;
        tx.execute(
            "UPDATE jobs SET progress = ?2, sim_time_s = ?3, eta_s = ?4 WHERE id = ?1",
            params![claim.id, progress, sim_time_s, eta_s],
        )?;
        tx.commit()?;
        Ok(true)
    }

    fn heartbeat(&self, _claim: &Claim) -> anyhow::Result<Beat> {
        Ok(Beat::Running)
    }

    fn finish(
        &self,
        claim: &Claim,
        status: Status,
        summary: Option<&serde_json::Value>,
        error: Option<&str>,
    ) -> anyhow::Result<bool> {
        let done = status == Status::Done;
        self.conn().execute(
            "UPDATE jobs SET status = ?2, summary = ?3, error = ?4, finished_at = ?5,
             eta_s = CASE WHEN ?6 THEN 0 ELSE NULL END,
             progress = CASE WHEN ?6 THEN 1 ELSE progress END
             WHERE id = ?1",
            params![
                claim.id,
                status.as_str(),
                summary.map(|s| s.to_string()),
                error,
                now(),
                done
            ],
        )?;
        Ok(true)
    }

    fn job(&self, id: &str) -> anyhow::Result<Option<Job>> {
        load_job(&self.conn(), id)
    }

    fn jobs(&self) -> anyhow::Result<Vec<Job>> {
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

    fn counts(&self) -> anyhow::Result<Vec<(String, u64)>> {
        let conn = self.conn();
        let mut st = conn.prepare("SELECT status, COUNT(*) FROM jobs GROUP BY status")?;
        let rows = st
            .query_map([], |r| Ok((r.get(0)?, r.get::<_, i64>(1)? as u64)))?
            .collect::<Result<_, _>>()?;
        Ok(rows)
    }

    fn samples(&self, id: &str, after: Option<u64>) -> anyhow::Result<Vec<StoredSample>> {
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
            worker: None,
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

#[cfg(test)]
mod tests {
    use super::*;

    fn temp_dir(name: &str) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("sealdem-store-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn the_embedded_store_keeps_the_store_contract() {
        let dir = temp_dir("contract");
        let path = dir.join("sealdem.sqlite");
        let open = || -> Box<dyn Store> { Box::new(SqliteStore::open(&path).unwrap()) };
        super::super::tests::store_contract(open(), &open);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn the_embedded_store_inserts_sweeps_whole() {
        let dir = temp_dir("sweep");
        super::super::tests::sweep_contract(Box::new(
            SqliteStore::open(&dir.join("sealdem.sqlite")).unwrap(),
        ));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
