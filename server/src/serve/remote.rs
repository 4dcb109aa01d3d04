//! `sealdem worker`: a worker on any host, for a server whose store is PostgreSQL. It claims
//! queued jobs from the database (row locks, `SKIP LOCKED`), heartbeats while one runs,
//! writes each sample to the database as it comes (the server relays them to its WebSocket
//! clients), streams the recording to a Rerun endpoint if told one, and when the run ends
//! sends the job's files to the server (`PUT /api/jobs/{id}/files/{name}`, the STL parts to
//! `PUT /api/jobs/{id}/files/stl/{name}`) before it stores the ending. It also queues again
//! the jobs of workers that stopped beating, so a cluster recovers even while the server is
//! down.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

use anyhow::Context;

use super::store::{Claim, Database, Status, Store};
use super::worker::{Host, job_pool, try_execute_job};
use super::{LiveJob, heartbeat_interval};

/// Settings of `sealdem worker`.
#[derive(Clone, Debug)]
pub struct WorkerConfig {
    /// The server's PostgreSQL.
    pub database: Database,
    /// The server's base URL (`http://HOST:PORT`), where the job files go.
    pub server: String,
    /// The server's bearer token, if it has one.
    pub token: Option<String>,
    /// This worker's name in the store (unique among the workers).
    pub name: String,
    /// Threads of the job's rayon pool.
    pub threads: usize,
    /// Where a job's files are written before they are sent.
    pub work: PathBuf,
    /// A job whose worker has not beaten for this long is queued again.
    pub heartbeat_timeout: Duration,
    /// The Rerun gRPC proxy to stream recordings to; `None`: the one the server advertises
    /// (if it has one).
    pub rerun_connect: Option<String>,
}

impl WorkerConfig {
    /// Checks the flags and reads the token file.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        database: &str,
        server: &str,
        token_file: Option<&Path>,
        name: Option<String>,
        threads: Option<usize>,
        work: Option<PathBuf>,
        heartbeat_timeout: Duration,
        rerun_connect: Option<String>,
    ) -> anyhow::Result<WorkerConfig> {
        let database = Database::parse(database)?;
        let server = server.trim_end_matches('/').to_string();
        if !server.starts_with("http://") || server.len() <= "http://".len() {
            anyhow::bail!("--server: expected the server's http://HOST:PORT URL");
        }
        let threads = match threads {
            Some(0) => anyhow::bail!("--threads: must be at least 1"),
            Some(t) => t,
            None => std::thread::available_parallelism().map_or(1, |n| n.get()),
        };
        let name = name.unwrap_or_else(|| format!("{}-{}", super::host_name(), std::process::id()));
        if name.is_empty() || name.len() > 200 || name.chars().any(|c| c.is_control()) {
            anyhow::bail!("--name: must be 1 to 200 printable characters");
        }
        let token = super::read_token_file(token_file)?;
        let work = work.unwrap_or_else(|| {
            std::env::temp_dir().join(format!("sealdem-worker-{}", std::process::id()))
        });
        Ok(WorkerConfig {
            database,
            server,
            token,
            name,
            threads,
            work,
            heartbeat_timeout,
            rerun_connect,
        })
    }
}

struct Remote {
    config: WorkerConfig,
    store: Box<dyn Store>,
    agent: ureq::Agent,
    rerun_url: Option<String>,
}

impl Host for Remote {
    fn store(&self) -> &dyn Store {
        self.store.as_ref()
    }

    fn claim(&self, worker: &str) -> anyhow::Result<Option<(Claim, Arc<LiveJob>)>> {
        let Some(claim) = self.store.claim_next(worker)? else {
            return Ok(None);
        };
        // No one here listens: the samples reach the server's clients through the store.
        let live = Arc::new(LiveJob {
            cancel: AtomicBool::new(false),
            tx: tokio::sync::broadcast::channel(1).0,
        });
        Ok(Some((claim, live)))
    }

    fn run_dir(&self, id: &str) -> PathBuf {
        self.config.work.join(id)
    }

    fn rerun_url(&self) -> Option<String> {
        self.rerun_url.clone()
    }

    fn heartbeat_interval(&self) -> Option<Duration> {
        Some(heartbeat_interval(self.config.heartbeat_timeout))
    }

    /// Sends every finished file of the job folder (not the `.part` of an unfinished one),
    /// then the STL parts of its `stl/` folder. A failed send is tried again for about two
    /// minutes (the server may be restarting; the heartbeats go on meanwhile, so the job
    /// stays this worker's).
    fn deliver(&self, claim: &Claim, dir: &Path) -> anyhow::Result<()> {
        let mut files: Vec<(&str, PathBuf)> = finished_files(dir)?
            .into_iter()
            .map(|p| ("files", p))
            .collect();
        files.extend(
            finished_files(&dir.join("stl"))?
                .into_iter()
                .filter(|p| p.extension().is_some_and(|x| x == "stl"))
                .map(|p| ("files/stl", p)),
        );
        for (route, path) in files {
            let name = path
                .file_name()
                .and_then(|n| n.to_str())
                .context("a job file name is not UTF-8")?;
            let mut waits = UPLOAD_RETRY_WAITS_S.iter();
            loop {
                match self.upload(claim, route, name, &path) {
                    Ok(()) => break,
                    // The server refused it (4xx): trying again would not help.
                    Err(e) if e.downcast_ref::<Refused>().is_some() => return Err(e),
                    Err(e) => match waits.next() {
                        Some(&w) => {
                            tracing::warn!(
                                job = claim.id,
                                file = name,
                                error = format!("{e:#}"),
                                "sending the file failed; trying again in {w} s"
                            );
                            std::thread::sleep(Duration::from_secs(w));
                        }
                        None => return Err(e),
                    },
                }
            }
        }
        Ok(())
    }

    fn ended(&self, id: &str, _ending: Option<(Status, Option<&str>)>, _live: &LiveJob) {
        let dir = self.run_dir(id);
        if let Err(e) = std::fs::remove_dir_all(&dir)
            && e.kind() != std::io::ErrorKind::NotFound
        {
            tracing::warn!(job = id, error = %e, "cannot remove {}", dir.display());
        }
    }
}

impl Remote {
    /// PUTs one file to `/api/jobs/{id}/{route}/{name}`.
    fn upload(&self, claim: &Claim, route: &str, name: &str, path: &Path) -> anyhow::Result<()> {
        let url = format!(
            "{}/api/jobs/{}/{route}/{name}",
            self.config.server, claim.id
        );
        let mut req = self
            .agent
            .put(&url)
            .header(WORKER_HEADER, &claim.worker)
            .header(ATTEMPT_HEADER, claim.attempt.to_string());
        if let Some(t) = &self.config.token {
            req = req.header("Authorization", format!("Bearer {t}"));
        }
        let file =
            std::fs::File::open(path).with_context(|| format!("opening {}", path.display()))?;
        let mut resp = req.send(file).with_context(|| format!("PUT {url}"))?;
        if !resp.status().is_success() {
            let body = resp.body_mut().read_to_string().unwrap_or_default();
            let m = format!("PUT {url}: {} {body}", resp.status());
            if resp.status().is_client_error() {
                return Err(Refused(m).into());
            }
            anyhow::bail!(m);
        }
        Ok(())
    }
}

/// The finished files of a folder (not the `.part` of an unfinished one), sorted; none if
/// the folder does not exist.
fn finished_files(dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
    let mut files: Vec<PathBuf> = match std::fs::read_dir(dir) {
        Ok(rd) => rd
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.is_file() && p.extension().is_none_or(|x| x != "part"))
            .collect(),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(e).context(format!("reading {}", dir.display())),
    };
    files.sort();
    Ok(files)
}

/// The server answered a job file with a 4xx status.
#[derive(Debug)]
struct Refused(String);

impl std::fmt::Display for Refused {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for Refused {}

/// Waits between tries of sending a job file (about two minutes in all).
const UPLOAD_RETRY_WAITS_S: [u64; 8] = [1, 2, 4, 8, 15, 30, 30, 30];

/// The header naming the uploading worker (it must hold the job's current claim).
pub const WORKER_HEADER: &str = "x-sealdem-worker";
/// The header with the uploading worker's attempt number.
pub const ATTEMPT_HEADER: &str = "x-sealdem-attempt";

/// The Rerun URL the server advertises, reachable from here: an unspecified address
/// (`0.0.0.0`, `[::]`) becomes the host of `--server`.
fn advertised_rerun_url(server: &str, health: &serde_json::Value) -> Option<String> {
    let url = health["rerun_grpc_url"].as_str()?;
    let authority = server.strip_prefix("http://")?.split('/').next()?;
    let host = authority.rsplit_once(':').map_or(authority, |(h, _)| h);
    Some(
        url.replacen("//0.0.0.0:", &format!("//{host}:"), 1)
            .replacen("//[::]:", &format!("//{host}:"), 1),
    )
}

/// The `sealdem worker` command: logs on stderr, one line `worker NAME ready` on stdout once
/// it reached the server and the database, then claims jobs until killed. A killed worker's
/// job is queued again once its heartbeat is older than the timeout.
pub fn run(config: WorkerConfig) -> anyhow::Result<i32> {
    let _ = tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info")),
        )
        .try_init();
    let agent: ureq::Agent = ureq::Agent::config_builder()
        .http_status_as_error(false)
        .timeout_connect(Some(Duration::from_secs(10)))
        .build()
        .into();
    let health_url = format!("{}/api/health", config.server);
    let health: serde_json::Value = agent
        .get(&health_url)
        .call()
        .map_err(|e| anyhow::anyhow!("--server: cannot reach {}: {e}", config.server))?
        .body_mut()
        .read_json()
        .map_err(|e| anyhow::anyhow!("--server: {} is not a sealdem server: {e}", config.server))?;
    if health["status"] != "ok" {
        anyhow::bail!("--server: {} is not a sealdem server", config.server);
    }
    let rerun_url = config
        .rerun_connect
        .clone()
        .or_else(|| advertised_rerun_url(&config.server, &health));
    std::fs::create_dir_all(&config.work)
        .with_context(|| format!("--work: cannot create {}", config.work.display()))?;
    let store = config.database.open(&config.work, &config.name)?;
    if !store.shared() {
        anyhow::bail!("--database: a worker needs the server's PostgreSQL (postgres://…)");
    }
    let pool = job_pool(config.threads, 0)?;
    let name = config.name.clone();
    let every = heartbeat_interval(config.heartbeat_timeout);
    let remote = Remote {
        config,
        store,
        agent,
        rerun_url,
    };
    {
        use std::io::Write;
        let mut out = std::io::stdout().lock();
        writeln!(out, "worker {name} ready")?;
        out.flush()?;
    }
    tracing::info!(worker = name, server = remote.config.server, rerun = ?remote.rerun_url,
        threads = remote.config.threads, "worker ready");
    let mut last_requeue: Option<Instant> = None;
    loop {
        if last_requeue.is_none_or(|t| t.elapsed() >= every) {
            last_requeue = Some(Instant::now());
            match remote
                .store
                .requeue_interrupted(remote.config.heartbeat_timeout)
            {
                Ok(ids) => {
                    for id in ids {
                        tracing::warn!(
                            job = id,
                            "the job's worker sent no heartbeat in time; queued again"
                        );
                    }
                }
                Err(e) => tracing::warn!(error = format!("{e:#}"), "requeueing stale jobs"),
            }
        }
        match try_execute_job(&remote, &name, &pool) {
            Ok(true) => {}
            Ok(false) => std::thread::sleep(Duration::from_millis(500)),
            Err(e) => {
                tracing::error!(error = format!("{e:#}"), "worker step failed");
                std::thread::sleep(Duration::from_secs(1));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_advertised_rerun_url_is_made_reachable_from_the_worker() {
        let h = serde_json::json!({"rerun_grpc_url": "rerun+http://0.0.0.0:9876/proxy"});
        assert_eq!(
            advertised_rerun_url("http://10.0.0.5:8080", &h).as_deref(),
            Some("rerun+http://10.0.0.5:9876/proxy")
        );
        let h = serde_json::json!({"rerun_grpc_url": "rerun+http://10.0.0.7:9876/proxy"});
        assert_eq!(
            advertised_rerun_url("http://head:8080", &h).as_deref(),
            Some("rerun+http://10.0.0.7:9876/proxy")
        );
        assert_eq!(
            advertised_rerun_url("http://head:8080", &serde_json::json!({})),
            None
        );
    }

    #[test]
    fn worker_flags_are_checked() {
        let t = Duration::from_secs(30);
        let e = |db: &str, server: &str| {
            WorkerConfig::new(db, server, None, None, None, None, t, None)
                .unwrap_err()
                .to_string()
        };
        assert!(e("sqlite", "http://h:1").starts_with("--database: "));
        assert!(e("postgres://u@h/x", "h:1").starts_with("--server: "));
        let c = WorkerConfig::new(
            "postgres://u@h/x",
            "http://h:1/",
            None,
            Some("w1".into()),
            Some(1),
            None,
            t,
            None,
        )
        .unwrap();
        assert_eq!((c.server.as_str(), c.name.as_str()), ("http://h:1", "w1"));
    }
}
