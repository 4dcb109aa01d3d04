//! `sealdem serve --rerun-grpc-port`: the service hosts one Rerun gRPC endpoint on the IP of
//! `--listen`, and every job streams its recording there (recording id = job id) while it
//! runs, besides writing its `recording.rrd`.
//!
//! The endpoint is checked from outside: the kernel's socket table says what it listens on,
//! and an independent client — the `rerun` CLI of the Python rerun-sdk 0.36.3 (`rerun download
//! rerun+http://…/proxy`, which writes what the proxy sends into an `.rrd`) — receives the
//! job, which `tests/check_rrd.py` then reads with the Python SDK's reader. The venv is
//! `$SEALDEM_RERUN_VENV`, else `$HOME/.cache/rerun-venv` (made by `scripts/rerun-venv`);
//! without it the client part is skipped and says so, and with `SEALDEM_REQUIRE_RERUN_VENV=1`
//! a missing venv is a failure.

mod support;

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::{Value, json};

fn tmpdir(name: &str) -> PathBuf {
    support::tmpdir("grpc", name)
}

/// A child process killed when dropped.
struct Killed(Child);

impl Drop for Killed {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// `sealdem serve` with a Rerun endpoint; its two stdout lines.
struct Server {
    _child: Killed,
    base: String,
    grpc_url: String,
    agent: ureq::Agent,
}

impl Server {
    fn start(data: &Path) -> Server {
        let sp = support::spawn_serve(data, &["--rerun-grpc-port", "0", "--threads-per-job", "2"]);
        let second = sp.next_line();
        let grpc_url = second
            .strip_prefix("rerun grpc on ")
            .unwrap_or_else(|| panic!("unexpected second line: {second:?}"))
            .to_string();
        Server {
            base: format!("http://{}", sp.addr),
            grpc_url,
            agent: support::agent(),
            _child: Killed(sp.child),
        }
    }

    fn get_json(&self, path: &str) -> Value {
        let mut r = self
            .agent
            .get(format!("{}{path}", self.base))
            .call()
            .unwrap();
        let text = r.body_mut().read_to_string().unwrap();
        assert_eq!(r.status().as_u16(), 200, "GET {path}: {text}");
        serde_json::from_str(&text).unwrap()
    }

    fn submit(&self, body: Value) -> String {
        let mut r = self
            .agent
            .post(format!("{}/api/jobs", self.base))
            .send_json(&body)
            .unwrap();
        let v: Value = serde_json::from_str(&r.body_mut().read_to_string().unwrap()).unwrap();
        assert_eq!(r.status().as_u16(), 202, "{v}");
        v["id"].as_str().unwrap().to_string()
    }
}

/// The port of a `rerun+http://IP:PORT/proxy` URL.
fn url_port(url: &str) -> u16 {
    let rest = url.strip_prefix("rerun+http://").expect("rerun+http URL");
    let hostport = rest.strip_suffix("/proxy").expect("a /proxy URL");
    hostport.rsplit(':').next().unwrap().parse().unwrap()
}

/// Local addresses (as the kernel writes them: hex IP, port) of every listening TCP socket
/// on `port`, from /proc/net/tcp and /proc/net/tcp6.
fn listeners_on(port: u16) -> Vec<String> {
    let mut found = Vec::new();
    for table in ["/proc/net/tcp", "/proc/net/tcp6"] {
        let Ok(text) = std::fs::read_to_string(table) else {
            continue;
        };
        for line in text.lines().skip(1) {
            let f: Vec<&str> = line.split_whitespace().collect();
            // sl local_address rem_address st ...; st 0A = LISTEN
            if f.len() < 4 || f[3] != "0A" {
                continue;
            }
            let Some((ip, p)) = f[1].split_once(':') else {
                continue;
            };
            if u16::from_str_radix(p, 16).ok() == Some(port) {
                found.push(format!("{table}:{ip}"));
            }
        }
    }
    found
}

fn run(cmd: &mut Command) -> String {
    let out = cmd
        .output()
        .unwrap_or_else(|e| panic!("running {cmd:?}: {e}"));
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        out.status.success(),
        "{cmd:?} failed ({}):\n{text}",
        out.status
    );
    text
}

fn size(p: &Path) -> u64 {
    std::fs::metadata(p).map_or(0, |m| m.len())
}

#[test]
fn a_job_streams_to_the_rerun_endpoint_bound_on_the_listen_ip() {
    let data = tmpdir("data");
    let s = Server::start(&data);

    // The endpoint: a real port, on 127.0.0.1 (the IP of --listen), never on every interface.
    let port = url_port(&s.grpc_url);
    assert_ne!(port, 0, "{}", s.grpc_url);
    assert_eq!(s.grpc_url, format!("rerun+http://127.0.0.1:{port}/proxy"));
    let listening = listeners_on(port);
    assert_eq!(
        listening,
        vec!["/proc/net/tcp:0100007F".to_string()],
        "the gRPC port {port} should have exactly one listener, on 127.0.0.1"
    );
    let health = s.get_json("/api/health");
    assert_eq!(health["rerun_grpc_url"], json!(s.grpc_url), "{health}");

    let venv = support::rerun_venv("the independent gRPC client");
    // The independent client connects before the job exists, so what it gets is streamed.
    let received = data.with_extension("received");
    std::fs::create_dir_all(&received).unwrap();
    let client = venv.as_ref().map(|v| {
        let log = std::fs::File::create(data.with_extension("client.log")).unwrap();
        Killed(
            Command::new(v.join("bin/rerun"))
                .arg("download")
                .arg(&s.grpc_url)
                .arg("--output-dir")
                .arg(&received)
                .stdout(Stdio::null())
                .stderr(log)
                .spawn()
                .unwrap(),
        )
    });
    std::thread::sleep(Duration::from_millis(500));
    let file = received.join("output.rrd");
    let before = size(&file);

    let id = s.submit(json!({"preset": "quick", "overrides": {
        "run.duration_s": 0.004, "run.sample_interval_s": 0.00025, "run.frame_rate_hz": 2000.0}}));
    // While the job runs, the client's file grows (at least the parts' meshes, logged first).
    let end = Instant::now() + Duration::from_secs(600);
    let mut grown_while_running = 0;
    let job = loop {
        let j = s.get_json(&format!("/api/jobs/{id}"));
        if j["status"] == "running" {
            grown_while_running = grown_while_running.max(size(&file).saturating_sub(before));
        }
        if ["done", "failed", "cancelled"].contains(&j["status"].as_str().unwrap_or("")) {
            break j;
        }
        assert!(Instant::now() < end, "job {id} did not end: {j}");
        std::thread::sleep(Duration::from_millis(50));
    };
    assert_eq!(job["status"], "done", "{job}");
    let summary = &job["summary"];
    assert_eq!(
        summary["recording"]["grpc_url"],
        json!(s.grpc_url),
        "{summary:#}"
    );

    // The job's own recording.rrd is still complete with two sinks on the stream.
    let rrd = data.join("jobs").join(&id).join("recording.rrd");
    assert!(rrd.exists(), "no {}", rrd.display());

    let (Some(venv), Some(client)) = (venv, client) else {
        return;
    };
    eprintln!(
        "rerun rrd verify: {}",
        run(Command::new(venv.join("bin/rerun"))
            .args(["rrd", "verify"])
            .arg(&rrd))
        .trim()
    );
    assert!(
        grown_while_running > 1000,
        "the client received {grown_while_running} bytes while job {id} ran"
    );
    // The client never ends by itself (the proxy stream stays open): once the job is done
    // and the file has stopped growing for 2 s, stop it.
    let mut last = (size(&file), Instant::now());
    let end = Instant::now() + Duration::from_secs(60);
    while last.1.elapsed() < Duration::from_secs(2) {
        assert!(Instant::now() < end, "the client's file kept growing");
        std::thread::sleep(Duration::from_millis(100));
        let n = size(&file);
        if n != last.0 {
            last = (n, Instant::now());
        }
    }
    drop(client);

    // What came over gRPC is the job: recording id = job id, every particle frame with every
    // grain, every sample, the parts and their poses.
    let r = &summary["recording"];
    let names: Vec<String> = r["parts"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap().to_string())
        .collect();
    let frames = r["particle_frames"].as_u64().unwrap();
    assert!(frames >= 8, "{frames} frames");
    let particles = summary["particles"].as_u64().unwrap();
    assert_eq!(
        summary["particles_at_end"].as_u64().unwrap(),
        particles,
        "a grain left during the run: the per-frame count below would not hold"
    );
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/check_rrd.py");
    let checked = run(Command::new(venv.join("bin/python"))
        .arg(&script)
        .arg(&file)
        .args(["--job-id", &id])
        .args(["--particle-frames", &frames.to_string()])
        .args(["--particles", &particles.to_string()])
        .args(["--samples", &r["samples"].as_u64().unwrap().to_string()])
        .arg("--parts")
        .args(&names)
        .arg("--moving")
        .args(&names)
        .args(["--pose-frames", &frames.to_string()]));
    eprintln!("over gRPC: {}", checked.trim());
    if std::env::var_os("SEALDEM_KEEP_RRD").is_none() {
        let _ = std::fs::remove_dir_all(&data);
        let _ = std::fs::remove_dir_all(&received);
    }
}
