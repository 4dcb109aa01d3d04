//! Many clients on one job's live stream (`GET /api/jobs/{id}/live`), against the real
//! binary on port 0: a client that never reads is dropped (close code 1008) while a reading
//! client gets every sample in order and the job finishes; and, as a benchmark (ignored by
//! default, never a timed assertion), the job's wall time with 0 and with 50 clients.
//!
//! The job is `quick` cut to a thin sector with smooth parts (367 grains) and sampled every
//! step, so that it streams two messages (sample, progress) per step, thousands a second:
//! far more than the per-job buffer of 1024 messages and the kernel's socket buffers
//! (a few MB on loopback) that a client which never reads fills first.
//!
//! Benchmark (the test profile is optimised, opt-level 3):
//! `cargo test -p sealdem --test live_clients -- --ignored --nocapture`, with
//! `SEALDEM_LIVE_PIN=1` to give the job's thread a CPU of its own (Linux, `taskset`).

mod support;

use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::{Value, json};
use tungstenite::protocol::frame::coding::CloseCode;

/// A running `sealdem serve`; killed when dropped.
struct Server {
    child: Child,
    port: u16,
    base: String,
    agent: ureq::Agent,
}

fn tmpdir(name: &str) -> PathBuf {
    support::tmpdir("live", name)
}

impl Server {
    /// `sealdem serve` on 127.0.0.1:0, one worker with one thread, over `data`.
    fn start(data: &Path) -> Server {
        let sp = support::spawn_serve(data, &["--workers", "1", "--threads-per-job", "1"]);
        Server {
            child: sp.child,
            port: sp.port,
            base: format!("http://{}", sp.addr),
            agent: support::agent(),
        }
    }

    fn get_json(&self, path: &str) -> Value {
        let mut r = self
            .agent
            .get(format!("{}{path}", self.base))
            .call()
            .unwrap();
        assert_eq!(r.status().as_u16(), 200, "GET {path}");
        serde_json::from_str(&r.body_mut().read_to_string().unwrap()).unwrap()
    }

    fn post(&self, path: &str, body: &Value) -> (u16, Value) {
        let mut r = self
            .agent
            .post(format!("{}{path}", self.base))
            .send_json(body)
            .unwrap();
        let text = r.body_mut().read_to_string().unwrap();
        let v = serde_json::from_str(&text).unwrap_or_else(|_| panic!("not JSON: {text}"));
        (r.status().as_u16(), v)
    }

    fn submit(&self, body: &Value) -> String {
        let (status, v) = self.post("/api/jobs", body);
        assert_eq!(status, 202, "{v}");
        v["id"].as_str().unwrap().to_string()
    }

    /// Polls the job until it has a final status (panics after `secs`).
    fn wait_done(&self, id: &str, secs: u64) -> Value {
        let end = Instant::now() + Duration::from_secs(secs);
        loop {
            let j = self.get_json(&format!("/api/jobs/{id}"));
            if matches!(j["status"].as_str(), Some("done" | "failed" | "cancelled")) {
                return j;
            }
            assert!(
                Instant::now() < end,
                "job {id} not finished after {secs} s: {j}"
            );
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    fn live(&self, id: &str) -> tungstenite::WebSocket<TcpStream> {
        let stream = TcpStream::connect(("127.0.0.1", self.port)).unwrap();
        stream
            .set_read_timeout(Some(Duration::from_secs(120)))
            .unwrap();
        let url = format!("ws://127.0.0.1:{}/api/jobs/{id}/live", self.port);
        match tungstenite::client(url.as_str(), stream) {
            Ok((ws, _)) => ws,
            Err(e) => panic!("live stream of {id}: {e}"),
        }
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// How a live stream ended, and what came before.
#[derive(Debug)]
struct Stream {
    /// Indices of the sample messages, in arrival order.
    samples: Vec<u64>,
    last_status: Option<String>,
    close: Option<CloseCode>,
    /// The connection ended without a close frame (reset or closed).
    cut: bool,
}

fn read_stream(mut ws: tungstenite::WebSocket<TcpStream>) -> Stream {
    let mut s = Stream {
        samples: Vec::new(),
        last_status: None,
        close: None,
        cut: false,
    };
    loop {
        match ws.read() {
            Ok(tungstenite::Message::Text(t)) => {
                let m: Value = serde_json::from_str(&t).unwrap();
                match m["type"].as_str() {
                    Some("sample") => s.samples.push(m["index"].as_u64().unwrap()),
                    Some("status") => s.last_status = m["status"].as_str().map(String::from),
                    _ => {}
                }
            }
            Ok(tungstenite::Message::Close(f)) => {
                s.close = f.map(|f| f.code);
                // Answer the close handshake; the server may already be gone.
                let _ = ws.flush();
                break;
            }
            Ok(_) => {}
            Err(tungstenite::Error::ConnectionClosed | tungstenite::Error::AlreadyClosed) => {
                s.cut = true;
                break;
            }
            Err(tungstenite::Error::Io(e)) if e.kind() != std::io::ErrorKind::WouldBlock => {
                s.cut = true;
                break;
            }
            Err(e) => panic!("live stream: {e} after {} samples", s.samples.len()),
        }
    }
    s
}

/// The streaming-heavy job: `quick` in a 3° sector (120 sectors; smooth sheath and bit so
/// that any sector count repeats), sampled at every step (the sample interval is below
/// the time step), `duration_s` of simulated time.
fn streaming_job(duration_s: f64, sample_interval_s: f64) -> Value {
    json!({"preset": "quick", "overrides": {
        "sheath.surface": {"kind": "smooth"},
        "bit.interface": {"kind": "smooth"},
        "run.sectors": 120,
        "run.duration_s": duration_s,
        "run.sample_interval_s": sample_interval_s,
    }})
}

#[test]
fn a_client_that_never_reads_is_dropped_while_a_reader_gets_every_sample() {
    let data = tmpdir("slow");
    let s = Server::start(&data.join("data"));
    // Over HTTP, a design the parser refuses is a 422 naming the field, never a 500.
    let (st, e) = s.post(
        "/api/jobs",
        &json!({"preset": "quick", "overrides": {"feed.fill_fraction": "NaN"}}),
    );
    assert_eq!(st, 422, "{e}");
    assert_eq!(
        e["error"]["fields"][0]["path"], "design.feed.fill_fraction",
        "{e}"
    );

    // About 15 700 steps, each a sample and a progress message: some 9 MB of JSON.
    let id = s.submit(&streaming_job(0.02, 1e-7));
    // Both connect while the job is queued or just started.
    let silent = s.live(&id);
    let reader = {
        let ws = s.live(&id);
        std::thread::spawn(move || read_stream(ws))
    };
    let got = reader.join().unwrap();
    let job = s.wait_done(&id, 600);
    assert_eq!(job["status"], "done", "{job}");
    let steps = job["summary"]["steps"].as_u64().unwrap();
    let stored = s.get_json(&format!("/api/jobs/{id}/series"))["t_s"]
        .as_array()
        .unwrap()
        .len();
    assert!(
        stored as u64 > 2 * 1024,
        "the job streamed only {stored} samples ({steps} steps): not enough to overflow a buffer"
    );
    // The reader: every sample, each once, in order, then the final status and close 1000.
    let expected: Vec<u64> = (0..stored as u64).collect();
    assert!(
        got.samples == expected,
        "the reader got {} samples of {stored} (first gap at {:?})",
        got.samples.len(),
        got.samples.iter().zip(&expected).position(|(a, b)| a != b)
    );
    assert_eq!(got.last_status.as_deref(), Some("done"), "{got:?}");
    assert_eq!(got.close, Some(CloseCode::Normal), "{:?}", got.close);

    // The silent client reads only now: what the buffers held, then the server's 1008.
    let slow = read_stream(silent);
    eprintln!(
        "silent client: {} of {stored} samples before it was closed with {:?} (cut: {})",
        slow.samples.len(),
        slow.close,
        slow.cut
    );
    assert!(
        slow.close == Some(CloseCode::Policy) || slow.cut,
        "the silent client was not dropped: {:?}, {} samples",
        slow.close,
        slow.samples.len()
    );
    assert!(
        (slow.samples.len() as u64) < stored as u64,
        "the silent client got every sample: it was never behind"
    );
    assert_ne!(slow.last_status.as_deref(), Some("done"));
    let _ = std::fs::remove_dir_all(&data);
}

/// The job thread of the server (its one rayon thread, `sealdem-job0-0`, runs the
/// simulation) as a thread id.
fn job_thread(s: &Server) -> u32 {
    let pid = s.child.id();
    let end = Instant::now() + Duration::from_secs(30);
    loop {
        // The workers may start just after the server has printed its address.
        let found = std::fs::read_dir(format!("/proc/{pid}/task"))
            .unwrap()
            .filter_map(|e| e.ok()?.file_name().to_str()?.parse::<u32>().ok())
            .find(|tid| {
                std::fs::read_to_string(format!("/proc/{pid}/task/{tid}/comm"))
                    .is_ok_and(|c| c.trim() == "sealdem-job0-0")
            });
        if let Some(tid) = found {
            return tid;
        }
        assert!(
            Instant::now() < end,
            "the server has no thread sealdem-job0-0"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// CPU seconds (user + system) a thread of the server has used (Linux /proc, 100 ticks/s).
fn thread_cpu_seconds(s: &Server, tid: u32) -> f64 {
    let stat = std::fs::read_to_string(format!("/proc/{}/task/{tid}/stat", s.child.id())).unwrap();
    // Fields after the parenthesised name: state is field 3, utime 14, stime 15.
    let rest = &stat[stat.rfind(')').unwrap() + 2..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks: f64 = f[11].parse::<f64>().unwrap() + f[12].parse::<f64>().unwrap();
    ticks / 100.0
}

/// `taskset` on one thread or (with `all`) every thread of a process.
fn pin(id: u32, cpus: &str, all: bool) {
    let mut c = Command::new("taskset");
    if all {
        c.arg("-a");
    }
    let st = c
        .args(["-p", "-c", cpus, &id.to_string()])
        .stdout(Stdio::null())
        .status()
        .expect("taskset");
    assert!(st.success(), "taskset -c {cpus} {id}");
}

/// One run of the benchmark: the job's summary and what each client saw.
fn run_with_clients(s: &Server, job: &Value, clients: usize) -> (Value, Vec<Stream>) {
    let id = s.submit(job);
    let handles: Vec<_> = (0..clients)
        .map(|_| {
            let ws = s.live(&id);
            std::thread::spawn(move || read_stream(ws))
        })
        .collect();
    let summary = s.wait_done(&id, 1800);
    let streams = handles.into_iter().map(|h| h.join().unwrap()).collect();
    assert_eq!(summary["status"], "done", "{summary}");
    (summary["summary"].clone(), streams)
}

/// Benchmark (prints, asserts nothing about time): the job's wall time and particle-steps
/// per second with 0 and with 50 clients reading its live stream, alternating runs.
/// Server, clients and the job share the machine's cores; the job has one thread.
#[test]
#[ignore = "benchmark: cargo test -p sealdem --test live_clients -- --ignored --nocapture"]
fn benchmark_50_live_clients() {
    let clients: usize = std::env::var("SEALDEM_LIVE_CLIENTS")
        .ok()
        .and_then(|c| c.parse().ok())
        .unwrap_or(50);
    let rounds: usize = std::env::var("SEALDEM_LIVE_ROUNDS")
        .ok()
        .and_then(|c| c.parse().ok())
        .unwrap_or(2);
    // SEALDEM_LIVE_PIN=1: the job's thread alone on CPU 0, the rest of the server and the
    // clients on the other CPUs (other processes on the machine are not moved).
    let pinned = std::env::var("SEALDEM_LIVE_PIN").is_ok_and(|v| v == "1");
    let data = tmpdir("bench");
    let s = Server::start(&data.join("data"));
    let tid = job_thread(&s);
    if pinned {
        let others = format!(
            "1-{}",
            std::thread::available_parallelism().unwrap().get() - 1
        );
        pin(std::process::id(), &others, true);
        pin(s.child.id(), &others, true);
        pin(tid, "0", false);
    }
    println!(
        "{clients} clients, {rounds} rounds, {}",
        if pinned {
            "job thread pinned to CPU 0, server and clients to the others"
        } else {
            "not pinned"
        }
    );
    for (what, job) in [
        ("every step sampled", streaming_job(0.008, 1e-7)),
        ("sampled every 10 us", streaming_job(0.008, 1e-5)),
    ] {
        let mut rows: Vec<(usize, f64, f64, f64)> = Vec::new();
        for round in 0..rounds {
            for n in [0, clients] {
                let cpu0 = thread_cpu_seconds(&s, tid);
                let (sum, streams) = run_with_clients(&s, &job, n);
                let cpu = thread_cpu_seconds(&s, tid) - cpu0;
                let wall = sum["wall_seconds"].as_f64().unwrap();
                let rate = sum["particle_steps_per_second"].as_f64().unwrap();
                let samples = streams.first().map_or(0, |x| x.samples.len());
                let complete = streams
                    .iter()
                    .filter(|x| x.last_status.as_deref() == Some("done"))
                    .count();
                let dropped = streams
                    .iter()
                    .filter(|x| x.close == Some(CloseCode::Policy))
                    .count();
                println!(
                    "{what}, round {round}: {n:>3} clients: wall {wall:.3} s, {rate:.0} particle-steps/s, \
                     job thread CPU {cpu:.2} s (build included), {} particles x {} steps; \
                     {complete} clients got the whole stream ({samples} samples), {dropped} dropped",
                    sum["particles"], sum["steps"]
                );
                rows.push((n, wall, rate, cpu));
            }
        }
        let mean = |n: usize, i: usize| {
            let v: Vec<f64> = rows
                .iter()
                .filter(|r| r.0 == n)
                .map(|r| match i {
                    1 => r.1,
                    2 => r.2,
                    _ => r.3,
                })
                .collect();
            v.iter().sum::<f64>() / v.len() as f64
        };
        println!(
            "{what}: mean wall {:.3} s with 0 clients, {:.3} s with {clients}: ratio {:.3}; \
             particle-steps/s {:.0} vs {:.0}; job thread CPU {:.2} s vs {:.2} s",
            mean(0, 1),
            mean(clients, 1),
            mean(clients, 1) / mean(0, 1),
            mean(0, 2),
            mean(clients, 2),
            mean(0, 3),
            mean(clients, 3)
        );
    }
    let _ = std::fs::remove_dir_all(&data);
}
