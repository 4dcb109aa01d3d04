//! Command-line parsing (clap) and dispatch. Every command exits non-zero with a one-line
//! message naming the offending field on bad input.

use std::path::PathBuf;

use clap::{Parser, Subcommand};

#[derive(Parser, Debug)]
#[command(
    name = "sealdem",
    version,
    about = "DEM simulation of regolith leakage through a spiral seal"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Run a generic DEM scene file (spec §2).
    Scene {
        /// The scene file (JSON).
        scene: PathBuf,
        /// Output directory for trajectory.csv and summary.json.
        #[arg(long, default_value = "out")]
        out: PathBuf,
        /// Worker threads (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
        /// Print nothing but errors.
        #[arg(long)]
        quiet: bool,
    },
    /// One seal simulation from a design file or a preset; writes the job files.
    Run {
        /// The design file (JSON); or use --preset.
        design: Option<PathBuf>,
        /// A built-in design (see `sealdem presets`).
        #[arg(long)]
        preset: Option<String>,
        /// Output directory (default out/<design name>).
        #[arg(long)]
        out: Option<PathBuf>,
        #[arg(long)]
        threads: Option<usize>,
        /// Also write the geometry parts as STL files into this directory.
        #[arg(long)]
        export_stl: Option<PathBuf>,
        /// Override a design field: `--set run.duration_s=0.02` (dotted path, JSON value);
        /// may be repeated.
        #[arg(long = "set", value_name = "PATH=VALUE")]
        sets: Vec<String>,
        #[arg(long)]
        quiet: bool,
        /// Write no recording.rrd (and stream nothing).
        #[arg(long)]
        no_recording: bool,
        /// Also stream the recording to a Rerun gRPC proxy, e.g. a viewer started with
        /// `rerun --bind 127.0.0.1 --port 9876`: `--rerun-connect rerun+http://127.0.0.1:9876/proxy`.
        #[arg(long, value_name = "URL")]
        rerun_connect: Option<String>,
    },
    /// The paper's analytic estimate (Eq. 1–4) for a design, with η from a calibration.
    Analytic {
        /// The design file (JSON); or use --preset.
        design: Option<PathBuf>,
        #[arg(long)]
        preset: Option<String>,
        /// A calibration made by `sealdem calibrate` (η and the measured inflow φ_a).
        #[arg(long)]
        calibration: Option<PathBuf>,
        /// η of Eq. 4 in kg·s/m³, instead of a calibration.
        #[arg(long)]
        eta: Option<f64>,
        /// The flow entering the gap, φ_a in g/s (default: the calibration's smooth twin).
        #[arg(long)]
        inflow_g_per_s: Option<f64>,
        #[arg(long)]
        json: bool,
    },
    /// Fit η of Eq. 4 on a smooth/spiral pair of finished jobs and test it on a held-out
    /// spiral job; writes the calibration JSON.
    Calibrate {
        #[arg(long)]
        smooth: PathBuf,
        #[arg(long)]
        spiral: PathBuf,
        #[arg(long)]
        held_out: PathBuf,
        #[arg(long, default_value = "calibration.json")]
        out: PathBuf,
    },
    /// Finished jobs side by side: a table of their summaries and overlaid charts.
    Compare {
        /// Job folders (each with design.json, series.csv, summary.json).
        #[arg(required = true, num_args = 2..)]
        jobs: Vec<PathBuf>,
        /// Write compare.md and the charts (SVG + CSV) here.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Also tabulate the stretch from this simulated time to the end: the sealed
        /// section's grains (full ring) at its first and last sample, their mean v_z and
        /// v_θ, the gap mass.
        #[arg(long)]
        from_s: Option<f64>,
    },
    /// Print the built-in designs as JSON (all, or one).
    Presets { name: Option<String> },
    /// The service: REST + WebSocket API and job workers (spec §5). Prints
    /// `listening on http://IP:PORT` once bound.
    Serve {
        /// Address to bind, exactly as given (port 0: any free port).
        #[arg(long, visible_alias = "addr", default_value = "127.0.0.1:8080")]
        listen: std::net::SocketAddr,
        /// Holds the embedded database (sealdem.sqlite) and every job's files (jobs/<id>/).
        #[arg(long, default_value = "sealdem-data")]
        data: PathBuf,
        /// Store jobs, series and summaries in PostgreSQL instead of the embedded database
        /// (`postgres://USER[:PASSWORD]@HOST[:PORT]/DBNAME`); `sealdem worker`s on other hosts
        /// then share the queue. The schema is migrated at start.
        #[arg(long, value_name = "URL")]
        database: Option<String>,
        /// With --database: a running job whose worker sent no heartbeat for this long is
        /// queued again (seconds).
        #[arg(long, value_name = "S", default_value_t = 30.0)]
        heartbeat_timeout_s: f64,
        /// Jobs this server runs at the same time (0 with --database: only remote workers).
        #[arg(long, default_value_t = 1)]
        workers: usize,
        /// Threads of each job (default: all cores / workers).
        #[arg(long)]
        threads_per_job: Option<usize>,
        /// Queued jobs beyond which submissions get 429.
        #[arg(long, default_value_t = 100)]
        queue_limit: usize,
        /// A file holding the bearer token that mutating endpoints and the live stream need.
        #[arg(long)]
        token_file: Option<PathBuf>,
        /// Also host a Rerun gRPC endpoint on the IP of --listen and this port (0: any free
        /// port; printed as `rerun grpc on rerun+http://IP:PORT/proxy`): every job streams its
        /// recording there (recording id = job id); `rerun --connect URL` watches them live.
        #[arg(long, value_name = "PORT")]
        rerun_grpc_port: Option<u16>,
        /// What the Rerun gRPC endpoint keeps for viewers that connect late (MiB); beyond it
        /// the oldest frames are dropped (the job's recording.rrd stays complete).
        #[arg(long, value_name = "MIB", default_value_t = 1024)]
        rerun_grpc_memory_mib: u64,
    },
    /// A worker on any host for a server with `--database postgres://…`: claims queued jobs
    /// from the database, heartbeats while one runs, writes its samples there (the server
    /// shows them live), sends the finished files to the server. Prints `worker NAME ready`.
    Worker {
        /// The server's PostgreSQL (the URL given to `sealdem serve --database`).
        #[arg(long, value_name = "URL")]
        database: String,
        /// The server's base URL, where finished job files are sent: `http://HOST:PORT`.
        #[arg(long, value_name = "URL")]
        server: String,
        /// A file holding the server's bearer token (as given to `serve --token-file`).
        #[arg(long)]
        token_file: Option<PathBuf>,
        /// This worker's name in the store (default HOSTNAME-PID); unique per worker.
        #[arg(long)]
        name: Option<String>,
        /// Threads of the running job (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
        /// Where a job's files are written before they are sent (default: a temp folder).
        #[arg(long)]
        work: Option<PathBuf>,
        /// A running job whose worker sent no heartbeat for this long is queued again
        /// (seconds; this worker beats every quarter of it, at most every 5 s).
        #[arg(long, value_name = "S", default_value_t = 30.0)]
        heartbeat_timeout_s: f64,
        /// Stream recordings to this Rerun gRPC proxy (default: the one the server
        /// advertises in /api/health, if it has one).
        #[arg(long, value_name = "URL")]
        rerun_connect: Option<String>,
    },
    /// Run the verification suite (Chung & Ooi 2011 and more); exit code 1 if a check fails.
    Validate {
        /// Print the rows as JSON.
        #[arg(long)]
        json: bool,
        /// Run only the checks whose name contains this text.
        #[arg(long)]
        only: Option<String>,
        /// Write each curve as CSV and SVG into this directory.
        #[arg(long)]
        out: Option<PathBuf>,
        #[arg(long)]
        threads: Option<usize>,
    },
    /// The stability map: the dense bed at time steps from 5 % to 200 % of the Rayleigh
    /// step with each rolling model; does each run stay stable, and does the guard stop
    /// every one that would report a wrong number? Exit code 1 if the guard missed one.
    Stability {
        #[arg(long, default_value_t = 300)]
        particles: usize,
        /// Simulated time of each run (the bed falls and settles).
        #[arg(long, default_value_t = 0.25)]
        duration_s: f64,
        /// Time steps as fractions of the Rayleigh step, comma-separated (default 0.05 … 2);
        /// the smallest is the reference.
        #[arg(long)]
        fractions: Option<String>,
        /// Write stability.csv, stability.json and stability.svg into this directory.
        #[arg(long)]
        out: Option<PathBuf>,
        #[arg(long)]
        threads: Option<usize>,
    },
    /// What each reduction of the seal model costs in accuracy: a reference run (dt 10 % of
    /// Rayleigh, the unsoftened regolith, the smallest periodic sector) and variants
    /// that each coarsen one reduction, judged by their error in leakage rate, gap mass and
    /// mean torque against it and charted against their cost (grains × steps; the CPU
    /// seconds beside it) with the Pareto front
    /// (study.csv, study.json, study.svg; every run's job folder under OUT/runs/, reused
    /// when the study is run again).
    Study {
        /// The base design file (JSON); default: `paper-sim-smooth` shortened so that grains
        /// leak within 10 ms (0.2 mm sealed section, 0.1 mm entrance, 25–50 µm grains, 15 Pa feed).
        design: Option<PathBuf>,
        /// A built-in design as the base instead (see `sealdem presets`).
        #[arg(long)]
        preset: Option<String>,
        /// Override a field of the base design (dotted path, JSON value); may be repeated.
        #[arg(long = "set", value_name = "PATH=VALUE")]
        sets: Vec<String>,
        #[arg(long, default_value = "out/study")]
        out: PathBuf,
        /// Threads of each run (the runs go one after another).
        #[arg(long)]
        threads: Option<usize>,
        /// Run only the reference and the variants whose name contains this text.
        #[arg(long)]
        only: Option<String>,
    },
    /// The dense-bed throughput benchmark; prints particle-steps per second.
    Bench {
        #[arg(long, default_value_t = 20_000)]
        particles: usize,
        #[arg(long, default_value_t = 2_000)]
        steps: u64,
        /// Thread counts to time, comma-separated (the bed is settled once, then timed at
        /// each count); default: all cores.
        #[arg(long, value_delimiter = ',')]
        threads: Vec<usize>,
        #[arg(long)]
        json: bool,
        /// Bed case: `dense` (settled bed) or `dilute` (5 % solids gas, fully periodic).
        #[arg(long, default_value = "dense")]
        case: String,
        /// Write the initial (unsettled) particles as a LAMMPS/LIGGGHTS data file here, for
        /// the side-by-side runs of `bench/peers.sh`.
        #[arg(long)]
        export_data: Option<PathBuf>,
        /// Reorder the particles at every K-th neighbour rebuild only (default 1: every
        /// rebuild), as a scene file's `reorder_every`.
        #[arg(long, default_value_t = 1)]
        reorder_every: u32,
        /// Margin of the active pairs, as a fraction of the skin: the force pass evaluates
        /// only the listed pairs whose gap was under it at the last refresh (0: every
        /// listed pair). The results are the same to the last bit for any value.
        #[arg(long, default_value_t = sealdem_sim::neighbour::ACTIVE_MARGIN)]
        active_margin: f64,
    },
}

/// Runs `f` on a rayon pool of `threads` threads (all cores when `None`).
pub fn with_threads<T: Send>(
    threads: Option<usize>,
    f: impl FnOnce() -> T + Send,
) -> anyhow::Result<T> {
    let mut b = rayon::ThreadPoolBuilder::new();
    if let Some(t) = threads {
        if t == 0 {
            anyhow::bail!("--threads: must be at least 1");
        }
        b = b.num_threads(t);
    }
    let pool = b.build()?;
    Ok(pool.install(f))
}

fn presets(name: Option<&str>) -> anyhow::Result<i32> {
    use sealdem_sim::scene::seal::presets;
    let v = match name {
        Some(n) => serde_json::to_value(presets::preset(n).ok_or_else(|| {
            anyhow::anyhow!(
                "unknown preset '{n}' (known: {})",
                presets::NAMES.join(", ")
            )
        })?)?,
        None => {
            let mut m = serde_json::Map::new();
            for n in presets::NAMES {
                m.insert(
                    n.to_string(),
                    serde_json::to_value(presets::preset(n).expect("listed"))?,
                );
            }
            serde_json::Value::Object(m)
        }
    };
    println!("{}", serde_json::to_string_pretty(&v)?);
    Ok(0)
}

/// Parses the command line and runs it; returns the process exit code.
pub fn main() -> i32 {
    let cli = Cli::parse();
    let r = match cli.command {
        Command::Run {
            design,
            preset,
            out,
            threads,
            export_stl,
            sets,
            quiet,
            no_recording,
            rerun_connect,
        } => crate::run_cmd::run(
            design.as_deref(),
            preset.as_deref(),
            crate::run_cmd::RunFlags {
                out: out.as_deref(),
                threads,
                export: export_stl.as_deref(),
                sets: &sets,
                quiet,
                no_recording,
                rerun_connect,
            },
        ),
        Command::Presets { name } => presets(name.as_deref()),
        Command::Serve {
            listen,
            data,
            database,
            heartbeat_timeout_s,
            workers,
            threads_per_job,
            queue_limit,
            token_file,
            rerun_grpc_port,
            rerun_grpc_memory_mib,
        } => crate::serve::Config::new(
            listen,
            data,
            workers,
            threads_per_job,
            queue_limit,
            token_file.as_deref(),
        )
        .and_then(|c| {
            let database = match database.as_deref() {
                None => crate::serve::store::Database::Embedded,
                Some(url) => crate::serve::store::Database::parse(url)?,
            };
            c.with_database(
                database,
                crate::serve::heartbeat_timeout(heartbeat_timeout_s)?,
            )?
            .with_rerun_grpc(rerun_grpc_port)?
            .with_rerun_grpc_memory_limit(rerun_grpc_memory_mib.saturating_mul(1 << 20))
        })
        .and_then(crate::serve::serve),
        Command::Worker {
            database,
            server,
            token_file,
            name,
            threads,
            work,
            heartbeat_timeout_s,
            rerun_connect,
        } => crate::serve::heartbeat_timeout(heartbeat_timeout_s)
            .and_then(|timeout| {
                crate::serve::remote::WorkerConfig::new(
                    &database,
                    &server,
                    token_file.as_deref(),
                    name,
                    threads,
                    work,
                    timeout,
                    rerun_connect,
                )
            })
            .and_then(crate::serve::remote::run),
        Command::Analytic {
            design,
            preset,
            calibration,
            eta,
            inflow_g_per_s,
            json,
        } => crate::analytic_cmd::analytic(
            design.as_deref(),
            preset.as_deref(),
            calibration.as_deref(),
            eta,
            inflow_g_per_s,
            json,
        ),
        Command::Calibrate {
            smooth,
            spiral,
            held_out,
            out,
        } => {
            let command = std::iter::once("sealdem".to_string())
                .chain(std::env::args().skip(1))
                .collect::<Vec<_>>()
                .join(" ");
            crate::analytic_cmd::calibrate(&smooth, &spiral, &held_out, &out, &command)
        }
        Command::Compare { jobs, out, from_s } => {
            crate::analytic_cmd::compare(&jobs, out.as_deref(), from_s)
        }
        Command::Scene {
            scene,
            out,
            threads,
            quiet,
        } => crate::scene_cmd::run(&scene, &out, threads, quiet),
        Command::Validate {
            json,
            only,
            out,
            threads,
        } => crate::validate::run(json, only.as_deref(), out.as_deref(), threads),
        Command::Study {
            design,
            preset,
            sets,
            out,
            threads,
            only,
        } => crate::study_cmd::run(crate::study_cmd::StudyArgs {
            design: design.as_deref(),
            preset: preset.as_deref(),
            sets: &sets,
            out: &out,
            threads,
            only: only.as_deref(),
        }),
        Command::Stability {
            particles,
            duration_s,
            fractions,
            out,
            threads,
        } => crate::stability_cmd::run(
            particles,
            duration_s,
            fractions.as_deref(),
            out.as_deref(),
            threads,
        ),
        Command::Bench {
            particles,
            steps,
            threads,
            json,
            case,
            export_data,
            reorder_every,
            active_margin,
        } => crate::bench::run(
            particles,
            steps,
            threads,
            json,
            &case,
            export_data,
            crate::bench::Lists {
                reorder_every,
                active_margin,
            },
        ),
    };
    match r {
        Ok(code) => code,
        Err(e) => {
            eprintln!("sealdem: {e:#}");
            2
        }
    }
}
