//! `sealdem serve`: the HTTP service (spec §5) — jobs queued in the store (embedded SQLite,
//! or PostgreSQL shared with `sealdem worker`s on other hosts), run on worker threads, their
//! progress streamed to WebSocket clients.
//!
//! `Application::build` opens the data directory and the store, puts jobs a dead server (or
//! a dead worker) left running back in the queue and binds the listener (port 0 in tests);
//! `run_until_stopped` starts the workers (and, with a shared store, the relay that follows
//! jobs run elsewhere) and serves until Ctrl-C or SIGTERM.

pub mod api;
pub mod error;
pub mod openapi;
pub mod relay;
pub mod remote;
#[cfg(feature = "recording")]
pub mod rerun_grpc;
pub mod store;
pub mod sweeps;
pub mod web;
pub mod worker;

use std::collections::HashMap;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::time::Duration;

use anyhow::Context;
use tokio::sync::broadcast;

use store::{Database, Status, Store};

/// Settings of the service (the `sealdem serve` flags).
#[derive(Clone, Debug)]
pub struct Config {
    /// The exact address to bind (port 0: any free port).
    pub listen: SocketAddr,
    /// Holds `sealdem.sqlite` (embedded store) and `jobs/<id>/`.
    pub data: PathBuf,
    /// Where jobs, series and summaries are stored.
    pub database: Database,
    /// A running job whose worker has not sent a heartbeat for this long goes back to the
    /// queue (shared store only; the embedded store requeues at start).
    pub heartbeat_timeout: Duration,
    /// Jobs this server runs at the same time (0: only workers on other hosts run them,
    /// which needs a shared store).
    pub workers: usize,
    /// Threads of each job's own rayon pool.
    pub threads_per_job: usize,
    /// Queued jobs beyond which submissions are refused (429).
    pub queue_limit: usize,
    /// Bearer token that mutating endpoints and the live stream require, if set.
    pub token: Option<String>,
    /// Port of the Rerun gRPC endpoint on the IP of `listen` (0: any free port); `None`: no
    /// endpoint, jobs write only their `recording.rrd`.
    pub rerun_grpc_port: Option<u16>,
    /// What the Rerun gRPC endpoint keeps for viewers that connect late, bytes.
    pub rerun_grpc_memory_limit: u64,
}

/// Default of [`Config::rerun_grpc_memory_limit`]: 1 GiB, as Rerun's own server.
pub const RERUN_GRPC_MEMORY_LIMIT: u64 = 1 << 30;

/// Default of [`Config::heartbeat_timeout`] (`--heartbeat-timeout-s`).
pub const HEARTBEAT_TIMEOUT: Duration = Duration::from_secs(30);

/// How often a worker with a shared store proves it is alive: often enough that a few
/// beats fit in the timeout, at most every 5 s.
pub fn heartbeat_interval(timeout: Duration) -> Duration {
    (timeout / 4).clamp(Duration::from_millis(100), Duration::from_secs(5))
}

/// A `--heartbeat-timeout-s` value: finite, at least 1 s.
pub fn heartbeat_timeout(secs: f64) -> anyhow::Result<Duration> {
    if !(secs.is_finite() && secs >= 1.0) {
        anyhow::bail!("--heartbeat-timeout-s: must be at least 1 (seconds)");
    }
    Ok(Duration::from_secs_f64(secs))
}

impl Config {
    /// Checks the numbers and reads the token file (trimmed; must not be empty).
    pub fn new(
        listen: SocketAddr,
        data: PathBuf,
        workers: usize,
        threads_per_job: Option<usize>,
        queue_limit: usize,
        token_file: Option<&Path>,
    ) -> anyhow::Result<Config> {
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        let threads_per_job = threads_per_job.unwrap_or((cores / workers.max(1)).max(1));
        if threads_per_job == 0 {
            anyhow::bail!("--threads-per-job: must be at least 1");
        }
        let token = read_token_file(token_file)?;
        Ok(Config {
            listen,
            data,
            database: Database::Embedded,
            heartbeat_timeout: HEARTBEAT_TIMEOUT,
            workers,
            threads_per_job,
            queue_limit,
            token,
            rerun_grpc_port: None,
            rerun_grpc_memory_limit: RERUN_GRPC_MEMORY_LIMIT,
        })
    }

    /// Also hosts a Rerun gRPC endpoint on the IP of `listen` and `port` (0: any free port);
    /// every job then streams its recording there too. Rerun's viewer cannot send the
    /// server's bearer token, so with a token the endpoint is allowed only on a loopback
    /// address (reach it from elsewhere through an SSH tunnel or an authenticating proxy).
    pub fn with_rerun_grpc(mut self, port: Option<u16>) -> anyhow::Result<Config> {
        if port.is_some() && self.token.is_some() && !self.listen.ip().is_loopback() {
            anyhow::bail!(
                "--rerun-grpc-port: the Rerun endpoint cannot check --token-file's token, so with a token it may only listen on a loopback address (got --listen {})",
                self.listen
            );
        }
        self.rerun_grpc_port = port;
        Ok(self)
    }

    /// Stores jobs in `database`; a running job whose worker sent no heartbeat for
    /// `heartbeat_timeout` is queued again (shared store). `--workers 0` needs a shared store.
    pub fn with_database(
        mut self,
        database: Database,
        heartbeat_timeout: Duration,
    ) -> anyhow::Result<Config> {
        if self.workers == 0 && matches!(database, Database::Embedded) {
            anyhow::bail!(
                "--workers: must be at least 1 (0 only with --database postgres://…, where `sealdem worker`s on other hosts run the jobs)"
            );
        }
        self.database = database;
        self.heartbeat_timeout = heartbeat_timeout;
        Ok(self)
    }

    /// The most the Rerun gRPC endpoint keeps for late viewers (bytes; at least 1 MiB).
    pub fn with_rerun_grpc_memory_limit(mut self, bytes: u64) -> anyhow::Result<Config> {
        if bytes < 1 << 20 {
            anyhow::bail!("--rerun-grpc-memory-mib: must be at least 1");
        }
        self.rerun_grpc_memory_limit = bytes;
        Ok(self)
    }
}

/// What a job's WebSocket clients receive: the JSON text of one message.
#[derive(Clone, Debug)]
pub struct Event {
    pub kind: EventKind,
    pub text: Arc<str>,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum EventKind {
    /// A sample with its index in the series (a late joiner got the earlier ones from the store).
    Sample(u64),
    Progress,
    Status(Status),
}

/// A job that is queued or running: its cancel flag and the channel its events fan out on.
pub struct LiveJob {
    pub cancel: AtomicBool,
    pub tx: broadcast::Sender<Event>,
}

/// Messages a client may fall behind by before it is dropped.
pub const CLIENT_BUFFER: usize = 1024;

/// The live jobs by id. Every job that is not final has an entry; it is removed only after
/// the job's final status is in the store. Its lock also orders a worker's claim of a job
/// against a cancel of the same job.
#[derive(Default)]
pub struct Hub {
    jobs: Mutex<HashMap<String, Arc<LiveJob>>>,
}

impl Hub {
    pub fn lock(&self) -> MutexGuard<'_, HashMap<String, Arc<LiveJob>>> {
        self.jobs.lock().unwrap_or_else(|p| p.into_inner())
    }
    /// The job's entry, made if it has none.
    pub fn register(&self, id: &str) -> Arc<LiveJob> {
        register(&mut self.lock(), id)
    }
    pub fn get(&self, id: &str) -> Option<Arc<LiveJob>> {
        self.lock().get(id).cloned()
    }
}

pub fn register(map: &mut HashMap<String, Arc<LiveJob>>, id: &str) -> Arc<LiveJob> {
    map.entry(id.to_string())
        .or_insert_with(|| {
            Arc::new(LiveJob {
                cancel: AtomicBool::new(false),
                tx: broadcast::channel(CLIENT_BUFFER).0,
            })
        })
        .clone()
}

impl LiveJob {
    /// Sends to every subscribed client; never waits (no client is a normal case).
    pub fn send(&self, kind: EventKind, message: serde_json::Value) {
        let _ = self.tx.send(Event {
            kind,
            text: message.to_string().into(),
        });
    }
}

/// Wakes idle workers when a job is queued.
#[derive(Default)]
pub struct Wake {
    pending: Mutex<bool>,
    cv: Condvar,
}

impl Wake {
    pub fn notify(&self) {
        *self.pending.lock().unwrap_or_else(|p| p.into_inner()) = true;
        self.cv.notify_all();
    }
    /// Waits until notified or the timeout passes.
    pub fn wait(&self, timeout: Duration) {
        let g = self.pending.lock().unwrap_or_else(|p| p.into_inner());
        let (mut g, _) = self
            .cv
            .wait_timeout_while(g, timeout, |p| !*p)
            .unwrap_or_else(|p| p.into_inner());
        *g = false;
    }
}

/// Everything the handlers and workers share.
pub struct Shared {
    pub config: Config,
    pub store: Box<dyn Store>,
    /// This server's worker threads are named this followed by their number, so jobs run
    /// elsewhere are told apart by the store's `worker` column.
    pub worker_prefix: String,
    pub hub: Hub,
    pub wake: Wake,
    pub stop: AtomicBool,
    /// The Rerun gRPC endpoint, once bound.
    pub rerun_grpc: Option<RerunEndpoint>,
}

/// Where the Rerun gRPC endpoint listens.
#[derive(Clone, Debug)]
pub struct RerunEndpoint {
    /// What a viewer connects to: `rerun+http://IP:PORT/proxy` with the bound address.
    pub viewer_url: String,
    /// What the jobs stream to (loopback when the endpoint is bound on every interface).
    pub client_url: String,
}

pub type AppState = Arc<Shared>;

impl Shared {
    /// The folder of a job; `id` must be a server-issued id (see `api::valid_id`).
    pub fn job_dir(&self, id: &str) -> PathBuf {
        self.config.data.join("jobs").join(id)
    }

    /// The viewer URL of the Rerun gRPC endpoint, if the server hosts one.
    pub fn rerun_grpc_url(&self) -> Option<&str> {
        self.rerun_grpc.as_ref().map(|e| e.viewer_url.as_str())
    }
}

pub struct Application {
    listener: tokio::net::TcpListener,
    #[cfg(feature = "recording")]
    rerun_grpc: Option<rerun_grpc::RerunGrpc>,
    state: AppState,
}

impl Application {
    /// Opens the data directory and the database, queues again the jobs a dead server was
    /// running, and binds the listener.
    pub async fn build(config: Config) -> anyhow::Result<Application> {
        std::fs::create_dir_all(config.data.join("jobs")).with_context(|| {
            format!(
                "--data: cannot create {}",
                config.data.join("jobs").display()
            )
        })?;
        if config.workers == 0 && matches!(config.database, Database::Embedded) {
            anyhow::bail!("--workers: must be at least 1 with the embedded database");
        }
        let worker_prefix = format!("{}-{}-serve", host_name(), std::process::id());
        let store = config.database.open(&config.data, &worker_prefix)?;
        // Embedded: every running job was this (dead) server's. Shared: only those whose
        // worker stopped beating; the others are running on live workers.
        for id in store.requeue_interrupted(config.heartbeat_timeout)? {
            tracing::warn!(
                job = id,
                "job was running when its server or worker stopped; queued again"
            );
        }
        let hub = Hub::default();
        for id in store.queued_ids()?.into_iter().chain(store.running_ids()?) {
            hub.register(&id);
        }
        let listener = tokio::net::TcpListener::bind(config.listen)
            .await
            .with_context(|| format!("--listen: cannot bind {}", config.listen))?;
        // Rerun's endpoint on the same IP: never a default of Rerun's (0.0.0.0).
        #[cfg(feature = "recording")]
        let rerun_grpc = match config.rerun_grpc_port {
            None => None,
            Some(port) => Some(
                rerun_grpc::RerunGrpc::bind(
                    SocketAddr::new(config.listen.ip(), port),
                    config.rerun_grpc_memory_limit,
                )
                .await?,
            ),
        };
        #[cfg(feature = "recording")]
        let endpoint = rerun_grpc.as_ref().map(|g| RerunEndpoint {
            viewer_url: rerun_grpc::proxy_url(g.local_addr()),
            client_url: rerun_grpc::proxy_url(g.client_addr()),
        });
        #[cfg(not(feature = "recording"))]
        let endpoint = match config.rerun_grpc_port {
            None => None,
            Some(_) => anyhow::bail!(
                "--rerun-grpc-port: this sealdem was built without the `recording` feature"
            ),
        };
        let state = Arc::new(Shared {
            config,
            store,
            worker_prefix,
            hub,
            wake: Wake::default(),
            stop: AtomicBool::new(false),
            rerun_grpc: endpoint,
        });
        Ok(Application {
            listener,
            #[cfg(feature = "recording")]
            rerun_grpc,
            state,
        })
    }

    pub fn local_addr(&self) -> anyhow::Result<SocketAddr> {
        Ok(self.listener.local_addr()?)
    }

    pub fn state(&self) -> &AppState {
        &self.state
    }

    /// Starts the workers and serves until Ctrl-C or SIGTERM. Jobs still running then are
    /// left `running` in the store, so the next start runs them again.
    pub async fn run_until_stopped(self) -> anyhow::Result<()> {
        // The Rerun endpoint serves before any job can stream to it.
        #[cfg(feature = "recording")]
        let (grpc_stop, grpc) = match self.rerun_grpc {
            None => (None, None),
            Some(g) => {
                let (tx, rx) = tokio::sync::oneshot::channel::<()>();
                let task = tokio::spawn(g.serve(async {
                    let _ = rx.await;
                }));
                (Some(tx), Some(task))
            }
        };
        let workers = worker::spawn_workers(&self.state)?;
        let relay = if self.state.store.shared() {
            let state = self.state.clone();
            Some(
                std::thread::Builder::new()
                    .name("sealdem-relay".into())
                    .spawn(move || relay::relay_loop(&state))?,
            )
        } else {
            None
        };
        let app = api::router(self.state.clone());
        let r = axum::serve(self.listener, app)
            .with_graceful_shutdown(shutdown_signal())
            .await;
        self.state.stop.store(true, Ordering::SeqCst);
        #[cfg(feature = "recording")]
        if let (Some(tx), Some(task)) = (grpc_stop, grpc) {
            // Connected viewers hold their streams open: give them a moment, then stop.
            let _ = tx.send(());
            if let Ok(Ok(Err(e))) = tokio::time::timeout(Duration::from_secs(1), task).await {
                tracing::warn!(error = format!("{e:#}"), "the Rerun gRPC endpoint failed");
            }
        }
        self.state.wake.notify();
        if let Some(r) = relay {
            let _ = r.join();
        }
        tracing::info!(
            workers = workers.len(),
            "server stopped; jobs still running are re-run at the next start"
        );
        r.context("serving HTTP")
    }
}

/// This machine's name (for worker names), or `localhost` if it has none.
pub fn host_name() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .ok()
        .or_else(|| std::env::var("HOSTNAME").ok())
        .map(|h| h.trim().to_string())
        .filter(|h| !h.is_empty())
        .unwrap_or_else(|| "localhost".into())
}

async fn shutdown_signal() {
    let ctrl_c = async {
        let _ = tokio::signal::ctrl_c().await;
    };
    #[cfg(unix)]
    let term = async {
        match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            Ok(mut s) => {
                s.recv().await;
            }
            Err(_) => std::future::pending::<()>().await,
        }
    };
    #[cfg(not(unix))]
    let term = std::future::pending::<()>();
    tokio::select! {
        _ = ctrl_c => {},
        _ = term => {},
    }
}

/// The `sealdem serve` command: structured logs on stderr, one line
/// `listening on http://IP:PORT` on stdout once bound (then, with a Rerun endpoint,
/// `rerun grpc on rerun+http://IP:PORT/proxy`).
pub fn serve(config: Config) -> anyhow::Result<i32> {
    let _ = tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info")),
        )
        .try_init();
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .thread_name("sealdem-http")
        .build()?;
    rt.block_on(async move {
        let app = Application::build(config).await?;
        let addr = app.local_addr()?;
        {
            use std::io::Write;
            let mut out = std::io::stdout().lock();
            writeln!(out, "listening on http://{addr}")?;
            if let Some(url) = app.state.rerun_grpc_url() {
                writeln!(out, "rerun grpc on {url}")?;
            }
            out.flush()?;
        }
        tracing::info!(%addr, workers = app.state.config.workers,
            threads_per_job = app.state.config.threads_per_job,
            database = ?app.state.config.database, "serving");
        if let Some(url) = app.state.rerun_grpc_url() {
            tracing::info!(url, "Rerun gRPC endpoint: rerun --connect {url}");
        }
        app.run_until_stopped().await
    })?;
    // Workers still in a run are abandoned here; the store marks their jobs for a re-run.
    Ok(0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_token_keeps_the_unprotected_rerun_endpoint_on_loopback() {
        let dir = std::env::temp_dir().join(format!("sealdem-config-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let tf = dir.join("token");
        std::fs::write(&tf, "t0ken\n").unwrap();
        let config = |listen: &str, token: bool| {
            Config::new(
                listen.parse().unwrap(),
                dir.clone(),
                1,
                Some(1),
                10,
                token.then_some(tf.as_path()),
            )
            .unwrap()
        };
        assert!(
            config("0.0.0.0:8080", false)
                .with_rerun_grpc(Some(9876))
                .is_ok()
        );
        assert!(
            config("127.0.0.1:8080", true)
                .with_rerun_grpc(Some(9876))
                .is_ok()
        );
        assert!(config("0.0.0.0:8080", true).with_rerun_grpc(None).is_ok());
        let e = config("0.0.0.0:8080", true)
            .with_rerun_grpc(Some(9876))
            .unwrap_err();
        assert!(e.to_string().starts_with("--rerun-grpc-port"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}

/// The bearer token of `--token-file` (trimmed; an empty file is an error), shared by
/// `sealdem serve` and `sealdem worker`.
pub(crate) fn read_token_file(token_file: Option<&Path>) -> anyhow::Result<Option<String>> {
    let Some(f) = token_file else {
        return Ok(None);
    };
    let t = std::fs::read_to_string(f)
        .with_context(|| format!("--token-file: cannot read {}", f.display()))?;
    let t = t.trim().to_string();
    if t.is_empty() {
        anyhow::bail!("--token-file: {} is empty", f.display());
    }
    Ok(Some(t))
}
