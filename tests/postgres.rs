//! The service across processes through PostgreSQL (issue 7): one `sealdem serve
//! --database postgres://…` and two `sealdem worker`s share a fresh database; a sweep of 8
//! jobs is split between the workers, one of them is killed (SIGKILL) mid-job, and its job
//! completes on the other with attempts = 2; every job's series, summary and STL parts are
//! identical to the same sweep run on one machine with the embedded store; the server's WebSocket
//! shows a remote job live; a remote job can be cancelled. Bad `--database` values and an
//! unreachable database or server are one-line errors naming the flag, exit code 2.
//!
//! Needs a PostgreSQL server: `SEALDEM_TEST_DATABASE_URL` (a role that may create
//! databases, e.g. what `scripts/postgres start DIR` prints; scripts/test sets it). Unset,
//! the database tests are skipped and say so — unless `SEALDEM_REQUIRE_POSTGRES=1`
//! (scripts/test), which makes that a failure.

mod support;

use std::collections::BTreeMap;
use std::io::{BufRead, BufReader};
use std::net::TcpStream;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::{Value, json};

fn database_url(what: &str) -> Option<String> {
    match std::env::var("SEALDEM_TEST_DATABASE_URL") {
        Ok(u) => Some(u),
        Err(_) => {
            if std::env::var("SEALDEM_REQUIRE_POSTGRES").is_ok_and(|v| v == "1") {
                panic!(
                    "SEALDEM_REQUIRE_POSTGRES=1 but SEALDEM_TEST_DATABASE_URL is not set (scripts/postgres start DIR prints one)"
                );
            }
            eprintln!(
                "SKIPPED {what}: SEALDEM_TEST_DATABASE_URL is not set (scripts/postgres start DIR starts a server and prints it)"
            );
            None
        }
    }
}

/// A fresh database on the test server; its URL.
fn fresh_database(admin_url: &str, name: &str) -> String {
    let db = format!("sealdem_e2e_{}_{name}", std::process::id());
    let mut c = postgres::Client::connect(admin_url, postgres::NoTls)
        .expect("connecting to SEALDEM_TEST_DATABASE_URL");
    c.batch_execute(&format!("DROP DATABASE IF EXISTS {db}"))
        .unwrap();
    c.batch_execute(&format!("CREATE DATABASE {db}")).unwrap();
    let (base, _) = admin_url
        .rsplit_once('/')
        .expect("SEALDEM_TEST_DATABASE_URL: postgres://USER@HOST:PORT/DBNAME");
    format!("{base}/{db}")
}

/// A process killed (SIGKILL) when dropped.
struct Proc(Child);

impl Drop for Proc {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

struct Server {
    _proc: Proc,
    base: String,
    port: u16,
    agent: ureq::Agent,
    /// The viewer URL of its Rerun endpoint (with `--rerun-grpc-port`).
    rerun: Option<String>,
}

impl Server {
    fn start(data: &Path, args: &[&str]) -> Server {
        let sp = support::spawn_serve(data, args);
        let rerun = args.contains(&"--rerun-grpc-port").then(|| {
            let l = sp.next_line();
            l.strip_prefix("rerun grpc on ")
                .unwrap_or_else(|| panic!("unexpected line {l:?}"))
                .to_string()
        });
        Server {
            base: format!("http://{}", sp.addr),
            port: sp.port,
            _proc: Proc(sp.child),
            agent: support::agent(),
            rerun,
        }
    }

    fn get(&self, path: &str) -> (u16, Vec<u8>) {
        support::get(&self.agent, &format!("{}{path}", self.base))
    }

    fn get_json(&self, path: &str) -> Value {
        let (st, body) = self.get(path);
        assert_eq!(st, 200, "GET {path}: {}", String::from_utf8_lossy(&body));
        serde_json::from_slice(&body).unwrap()
    }

    fn post(&self, path: &str, body: &Value) -> (u16, Value) {
        let mut r = self
            .agent
            .post(format!("{}{path}", self.base))
            .send_json(body)
            .unwrap();
        let v = r.body_mut().read_json().unwrap();
        (r.status().as_u16(), v)
    }

    fn jobs(&self) -> Vec<Value> {
        self.get_json("/api/jobs")["jobs"]
            .as_array()
            .unwrap()
            .clone()
    }

    /// Polls the job list until `pred` holds (panics after `secs`).
    fn wait_jobs(&self, secs: u64, what: &str, pred: impl Fn(&[Value]) -> bool) -> Vec<Value> {
        let end = Instant::now() + Duration::from_secs(secs);
        loop {
            let jobs = self.jobs();
            if pred(&jobs) {
                return jobs;
            }
            assert!(Instant::now() < end, "not {what} after {secs} s: {jobs:#?}");
            std::thread::sleep(Duration::from_millis(100));
        }
    }

    /// Runs the sweep to its end; returns its jobs' ids in sweep order.
    fn run_sweep(&self, body: &Value, secs: u64) -> Vec<String> {
        let ids = self.submit_sweep(body);
        self.wait_jobs(secs, "all done", |jobs| {
            jobs.iter().all(|j| j["status"] == "done")
        });
        ids
    }

    fn submit_sweep(&self, body: &Value) -> Vec<String> {
        let (st, v) = self.post("/api/sweeps", body);
        assert_eq!(st, 202, "{v}");
        v["jobs"]
            .as_array()
            .unwrap()
            .iter()
            .map(|j| j["id"].as_str().unwrap().to_string())
            .collect()
    }
}

/// Starts `sealdem worker` named `name`; waits for its `worker NAME ready` line.
fn start_worker(db: &str, server: &Server, name: &str, dir: &Path, timeout_s: &str) -> Proc {
    let log = std::fs::File::create(dir.join(format!("{name}.log"))).unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_sealdem"))
        .args([
            "worker",
            "--database",
            db,
            "--server",
            &server.base,
            "--name",
            name,
        ])
        .args([
            "--threads",
            "1",
            "--heartbeat-timeout-s",
            timeout_s,
            "--work",
        ])
        .arg(dir.join(name))
        .stdout(Stdio::piped())
        .stderr(log)
        .spawn()
        .unwrap();
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    assert_eq!(
        line.trim(),
        format!("worker {name} ready"),
        "see {name}.log"
    );
    Proc(child)
}

/// A summary without what depends on the machine's speed and load, and on where the
/// recording was streamed.
fn deterministic(summary: &Value) -> Value {
    let mut s = summary.clone();
    for k in ["wall_seconds", "particle_steps_per_second", "stage_seconds"] {
        s.as_object_mut().unwrap().remove(k);
    }
    s["recording"]
        .as_object_mut()
        .expect("the summary says what the recording holds")
        .remove("grpc_url");
    s
}

/// Every JSON message of a live stream until the server closes it.
fn read_live(port: u16, id: &str) -> Vec<Value> {
    let stream = TcpStream::connect(("127.0.0.1", port)).unwrap();
    stream
        .set_read_timeout(Some(Duration::from_secs(180)))
        .unwrap();
    let url = format!("ws://127.0.0.1:{port}/api/jobs/{id}/live");
    let (mut ws, _) = tungstenite::client(url, stream).unwrap();
    let mut out = Vec::new();
    loop {
        match ws.read() {
            Ok(tungstenite::Message::Text(t)) => out.push(serde_json::from_str(&t).unwrap()),
            Ok(tungstenite::Message::Close(_)) | Err(tungstenite::Error::ConnectionClosed) => {
                break;
            }
            Ok(_) => {}
            Err(e) => panic!("live stream: {e} after {} messages", out.len()),
        }
    }
    out
}

/// Sweep results by point: (series.csv from the API, the job folder's series.csv, the
/// deterministic part of the job's summary from the API and of its summary.json).
/// Per sweep point: the series from the API and from the job folder, the summary (API, file),
/// the STL parts listed (file, bytes).
type Results = BTreeMap<String, (String, String, (Value, Value), Value)>;

fn results(s: &Server, data: &Path, ids: &[String]) -> Results {
    let mut out = BTreeMap::new();
    for id in ids {
        let j = s.get_json(&format!("/api/jobs/{id}"));
        let (st, csv) = s.get(&format!("/api/jobs/{id}/series?format=csv"));
        assert_eq!(st, 200);
        let file = std::fs::read_to_string(data.join("jobs").join(id).join("series.csv"))
            .unwrap_or_else(|e| panic!("job {id}: no series.csv in its folder: {e}"));
        // Not compared with the API's summary: the store keeps it as JSON text, and
        // serde_json (without `float_roundtrip`) may read a number back 1 ulp off.
        let on_disk: Value = serde_json::from_slice(
            &std::fs::read(data.join("jobs").join(id).join("summary.json")).unwrap(),
        )
        .unwrap();
        let (st, rrd) = s.get(&format!("/api/jobs/{id}/recording.rrd"));
        assert_eq!(st, 200, "job {id}: no recording");
        assert!(rrd.starts_with(b"RRF2"), "job {id}: not an .rrd");
        // The STL parts: listed (names and sizes), each served whole.
        let parts = s.get_json(&format!("/api/jobs/{id}/stl"))["parts"].clone();
        let listed = parts.as_array().unwrap();
        assert!(!listed.is_empty(), "job {id}: no STL parts");
        for part in listed {
            let (st, stl) = s.get(part["url"].as_str().unwrap());
            assert_eq!(st, 200, "{part}");
            assert_eq!(stl.len() as u64, part["bytes"].as_u64().unwrap(), "{part}");
        }
        let stl: Vec<Value> = listed
            .iter()
            .map(|p| json!([p["file"], p["bytes"]]))
            .collect();
        let point = j["design"]["name"].as_str().unwrap().to_string();
        out.insert(
            point,
            (
                String::from_utf8(csv).unwrap(),
                file,
                (deterministic(&j["summary"]), deterministic(&on_disk)),
                Value::from(stl),
            ),
        );
    }
    out
}

/// The quick preset with a thinner feed (about 4700 grains), a few seconds a job on one
/// thread. (Seed 3 packs this feed too tightly for the guard; the sweep skips it.)
fn small(duration_s: f64) -> Value {
    json!({"run.duration_s": duration_s, "run.sample_interval_s": 0.00025,
           "feed.fill_fraction": 0.15})
}

/// The sweep both runs use: 8 jobs (4 seeds × 2 vibration frequencies) of 1 ms.
fn sweep() -> Value {
    json!({"preset": "quick", "overrides": small(0.001),
           "vary": {"run.seed": [1, 2, 4, 5], "sheath.vibration_hz": [0, 5]}})
}

#[test]
fn a_sweep_split_between_two_workers_survives_a_killed_one_and_matches_the_embedded_run() {
    let Some(admin) = database_url("the PostgreSQL end-to-end test") else {
        return;
    };
    let root = support::tmpdir("postgres", "cluster");
    let started = Instant::now();

    // One machine, the embedded store.
    let embedded_data = root.join("embedded");
    let embedded = Server::start(&embedded_data, &["--threads-per-job", "1"]);
    let ids = embedded.run_sweep(&sweep(), 300);
    let reference = results(&embedded, &embedded_data, &ids);
    drop(embedded);
    assert_eq!(reference.len(), 8);
    eprintln!("embedded sweep: {:.1} s", started.elapsed().as_secs_f64());

    // One server that runs nothing itself, two workers, one database.
    let db = fresh_database(&admin, "sweep");
    let data = root.join("server");
    let server = Server::start(
        &data,
        &[
            "--database",
            &db,
            "--workers",
            "0",
            "--heartbeat-timeout-s",
            "5",
            "--rerun-grpc-port",
            "0",
        ],
    );
    let rerun = server.rerun.clone().unwrap();
    let h = server.get_json("/api/health");
    assert_eq!(h["database"], "postgres", "{h}");
    let mut w1 = Some(start_worker(&db, &server, "w1", &root, "5"));
    let _w2 = start_worker(&db, &server, "w2", &root, "5");
    let t0 = Instant::now();
    let ids = server.submit_sweep(&sweep());
    assert_eq!(ids.len(), 8);
    // A client follows the last job live from before any worker takes it.
    let port = server.port;
    let last = ids[7].clone();
    let watcher = std::thread::spawn(move || read_live(port, &last));

    // w1 finishes a job, and is killed in the middle of its next one.
    let jobs = server.wait_jobs(240, "w1 done once and running again", |jobs| {
        let w1 = |j: &&Value| j["worker"] == "w1";
        jobs.iter().filter(w1).any(|j| j["status"] == "done")
            && jobs
                .iter()
                .filter(w1)
                .any(|j| j["status"] == "running" && j["progress"].as_f64().unwrap() > 0.0)
    });
    let killed = jobs
        .iter()
        .find(|j| j["worker"] == "w1" && j["status"] == "running")
        .unwrap()["id"]
        .as_str()
        .unwrap()
        .to_string();
    drop(w1.take()); // SIGKILL
    let jobs = server.wait_jobs(300, "all done", |jobs| {
        jobs.iter().all(|j| j["status"] == "done")
    });
    eprintln!(
        "postgres sweep on two workers, one killed: {:.1} s",
        t0.elapsed().as_secs_f64()
    );
    let by = |w: &str| jobs.iter().filter(|j| j["worker"] == w).count();
    assert!(by("w1") >= 1, "w1 finished none: {jobs:#?}");
    assert!(by("w2") >= 1, "w2 finished none: {jobs:#?}");
    assert_eq!(by("w1") + by("w2"), 8, "{jobs:#?}");
    let k = server.get_json(&format!("/api/jobs/{killed}"));
    assert_eq!(k["status"], "done", "{k}");
    assert_eq!(k["attempts"], 2, "{k}");
    assert_eq!(k["worker"], "w2", "{k}");
    assert!(
        k["notes"][0].as_str().unwrap().contains("interrupted"),
        "{k}"
    );
    for j in &jobs {
        if j["id"] != json!(killed) {
            assert_eq!(j["attempts"], 1, "{j}");
        }
    }

    // Nothing lost, nothing different: every job as on one machine, bit for bit.
    let got = results(&server, &data, &ids);
    assert_eq!(
        got.keys().collect::<Vec<_>>(),
        reference.keys().collect::<Vec<_>>()
    );
    for (point, (csv, file, summary, stl)) in &got {
        let (ref_csv, ref_file, ref_summary, ref_stl) = &reference[point];
        assert_eq!(
            csv, file,
            "{point}: the CSV endpoint differs from series.csv"
        );
        assert_eq!(
            csv, ref_csv,
            "{point}: the series differs from the embedded run"
        );
        assert_eq!(file, ref_file, "{point}");
        assert_eq!(summary, ref_summary, "{point}: the summary differs");
        assert_eq!(stl, ref_stl, "{point}: the STL parts differ");
        assert_eq!(summary.0["status"], "done");
    }
    // The workers streamed each recording to the server's Rerun endpoint, which
    // /api/health advertises.
    for id in &ids {
        let j = server.get_json(&format!("/api/jobs/{id}"));
        assert_eq!(j["summary"]["recording"]["grpc_url"], json!(rerun), "{j}");
    }

    // The remote job was live on the server's WebSocket: its samples in order, then done.
    let msgs = watcher.join().unwrap();
    let samples: Vec<&Value> = msgs.iter().filter(|m| m["type"] == "sample").collect();
    let rows = reference.values().next().unwrap().0.lines().count() - 1;
    assert_eq!(samples.len(), rows, "{msgs:#?}");
    for (i, s) in samples.iter().enumerate() {
        assert_eq!(s["index"], i, "{s}");
    }
    assert!(msgs.iter().any(|m| m["type"] == "progress"), "{msgs:#?}");
    let end = msgs.last().unwrap();
    assert_eq!(
        (&end["type"], &end["status"]),
        (&json!("status"), &json!("done")),
        "{end}"
    );

    // A remote job can be cancelled: the worker hears it at its next heartbeat.
    let (st, v) = server.post(
        "/api/jobs",
        &json!({"preset": "quick", "overrides": small(0.2)}),
    );
    assert_eq!(st, 202, "{v}");
    let long = v["id"].as_str().unwrap().to_string();
    server.wait_jobs(120, "the long job running", |jobs| {
        jobs.iter().any(|j| {
            j["id"] == json!(long) && j["status"] == "running" && j["progress"].as_f64() > Some(0.0)
        })
    });
    let (st, v) = server.post(&format!("/api/jobs/{long}/cancel"), &json!({}));
    assert_eq!(st, 202, "{v}");
    let jobs = server.wait_jobs(60, "the long job cancelled", |jobs| {
        jobs.iter()
            .any(|j| j["id"] == json!(long) && j["status"] != "running")
    });
    let j = jobs.iter().find(|j| j["id"] == json!(long)).unwrap();
    assert_eq!(j["status"], "cancelled", "{j}");
    eprintln!("whole test: {:.1} s", started.elapsed().as_secs_f64());
    drop(server);
    let _ = std::fs::remove_dir_all(&root);
}

/// `sealdem ARGS` → (exit code, stderr).
fn sealdem(args: &[&str]) -> (i32, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_sealdem"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8(out.stderr).unwrap(),
    )
}

#[test]
fn bad_or_unreachable_databases_and_servers_are_one_line_errors_naming_the_flag() {
    let data = support::tmpdir("postgres", "errors");
    let d = data.to_str().unwrap();
    // A port nothing listens on.
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let closed_db = format!("postgres://sealdem:pw@127.0.0.1:{port}/x");
    let closed_server = format!("http://127.0.0.1:{port}");
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (
            vec!["serve", "--data", d, "--database", "mysql://h/x"],
            "sealdem: --database: expected a postgres://",
        ),
        (
            vec!["serve", "--data", d, "--database", &closed_db],
            "sealdem: --database: cannot connect to PostgreSQL at 127.0.0.1:",
        ),
        (
            vec!["serve", "--data", d, "--workers", "0"],
            "sealdem: --workers: must be at least 1",
        ),
        (
            vec![
                "serve",
                "--data",
                d,
                "--database",
                &closed_db,
                "--heartbeat-timeout-s",
                "0",
            ],
            "sealdem: --heartbeat-timeout-s: ",
        ),
        (
            vec![
                "worker",
                "--database",
                &closed_db,
                "--server",
                &closed_server,
            ],
            "sealdem: --server: cannot reach",
        ),
        (
            vec!["worker", "--database", "x", "--server", &closed_server],
            "sealdem: --database: ",
        ),
    ];
    for (args, want) in cases {
        let (code, err) = sealdem(&args);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(err.starts_with(want), "{args:?}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{args:?}: {err}");
        assert!(!err.contains("pw@"), "the password is not repeated: {err}");
    }
    let _ = std::fs::remove_dir_all(&data);
}
