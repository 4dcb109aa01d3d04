//! End-to-end tests of `sealdem serve`: the real binary on port 0 with a fresh data
//! directory, spoken to over HTTP (ureq) and WebSocket (tungstenite): a job from submission
//! through its live stream to its series and recording, field errors, cancelling, the
//! bearer token and the queue limit, and a server killed mid-run whose jobs survive.

mod support;

use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::process::Child;
use std::time::{Duration, Instant};

use serde_json::{Value, json};

/// A running server; killed (SIGKILL) when dropped.
struct Server {
    child: Child,
    port: u16,
    base: String,
    agent: ureq::Agent,
    token: Option<String>,
}

fn tmpdir(name: &str) -> PathBuf {
    support::tmpdir("serve", name)
}

impl Server {
    /// Starts `sealdem serve` on 127.0.0.1:0 over `data` and reads the port it printed.
    fn start(data: &Path, extra: &[&str]) -> Server {
        let mut args = vec!["--threads-per-job", "1"];
        args.extend_from_slice(extra);
        let sp = support::spawn_serve(data, &args);
        Server {
            child: sp.child,
            port: sp.port,
            base: format!("http://{}", sp.addr),
            agent: support::agent(),
            token: None,
        }
    }

    fn get(&self, path: &str) -> (u16, Vec<u8>) {
        support::get(&self.agent, &format!("{}{path}", self.base))
    }

    fn get_json(&self, path: &str) -> Value {
        let (status, body) = self.get(path);
        assert_eq!(
            status,
            200,
            "GET {path}: {}",
            String::from_utf8_lossy(&body)
        );
        serde_json::from_slice(&body).unwrap()
    }

    fn post(&self, path: &str, body: Option<&Value>, token: Option<&str>) -> (u16, Value) {
        let mut req = self.agent.post(format!("{}{path}", self.base));
        if let Some(t) = token.or(self.token.as_deref()) {
            req = req.header("Authorization", format!("Bearer {t}"));
        }
        let mut r = match body {
            Some(b) => req.send_json(b).unwrap(),
            None => req.send_empty().unwrap(),
        };
        let text = r.body_mut().read_to_string().unwrap();
        let v = serde_json::from_str(&text).unwrap_or_else(|_| panic!("not JSON: {text}"));
        (r.status().as_u16(), v)
    }

    fn submit(&self, body: Value) -> String {
        let (status, v) = self.post("/api/jobs", Some(&body), None);
        assert_eq!(status, 202, "{v}");
        assert_eq!(v["status"], "queued", "{v}");
        v["id"].as_str().unwrap().to_string()
    }

    fn job(&self, id: &str) -> Value {
        self.get_json(&format!("/api/jobs/{id}"))
    }

    /// Polls the job until `pred` holds (panics after `secs`).
    fn wait_job(&self, id: &str, secs: u64, what: &str, pred: impl Fn(&Value) -> bool) -> Value {
        let end = Instant::now() + Duration::from_secs(secs);
        loop {
            let j = self.job(id);
            if pred(&j) {
                return j;
            }
            assert!(
                Instant::now() < end,
                "job {id}: not {what} after {secs} s: {j}"
            );
            std::thread::sleep(Duration::from_millis(100));
        }
    }

    /// Opens the job's live stream (with `token` as bearer token, if given).
    fn live(
        &self,
        id: &str,
        token: Option<&str>,
    ) -> Result<tungstenite::WebSocket<TcpStream>, tungstenite::Error> {
        self.live_url(&format!("/api/jobs/{id}/live"), token)
    }

    fn live_url(
        &self,
        path: &str,
        token: Option<&str>,
    ) -> Result<tungstenite::WebSocket<TcpStream>, tungstenite::Error> {
        use tungstenite::client::IntoClientRequest;
        let mut req = format!("ws://127.0.0.1:{}{path}", self.port)
            .into_client_request()
            .unwrap();
        if let Some(t) = token {
            req.headers_mut()
                .insert("Authorization", format!("Bearer {t}").parse().unwrap());
        }
        let stream = TcpStream::connect(("127.0.0.1", self.port)).unwrap();
        stream
            .set_read_timeout(Some(Duration::from_secs(120)))
            .unwrap();
        match tungstenite::client(req, stream) {
            Ok((ws, _)) => Ok(ws),
            Err(tungstenite::HandshakeError::Failure(e)) => Err(e),
            Err(tungstenite::HandshakeError::Interrupted(_)) => panic!("handshake interrupted"),
        }
    }

    fn kill(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        self.kill();
    }
}

/// Every JSON message of a live stream until the server closes it.
fn read_all(mut ws: tungstenite::WebSocket<TcpStream>) -> Vec<Value> {
    let mut out = Vec::new();
    loop {
        match ws.read() {
            Ok(tungstenite::Message::Text(t)) => out.push(serde_json::from_str(&t).unwrap()),
            Ok(tungstenite::Message::Close(_)) => break,
            Ok(_) => {}
            Err(tungstenite::Error::ConnectionClosed) => break,
            Err(e) => panic!("live stream: {e} after {} messages", out.len()),
        }
    }
    out
}

fn of_type<'a>(msgs: &'a [Value], t: &str) -> Vec<&'a Value> {
    msgs.iter().filter(|m| m["type"] == t).collect()
}

/// The quick preset cut to `duration_s` of simulated time, sampled every 0.25 ms.
fn quick(duration_s: f64) -> Value {
    json!({"preset": "quick", "overrides": {"run.duration_s": duration_s, "run.sample_interval_s": 0.00025}})
}

#[test]
fn a_job_runs_from_submission_through_its_live_stream_to_its_files() {
    let data = tmpdir("flow");
    let s = Server::start(&data.join("data"), &[]);
    let h = s.get_json("/api/health");
    assert_eq!(h["status"], "ok", "{h}");
    let p = s.get_json("/api/presets");
    assert!(p["quick"]["run"]["duration_s"].is_number(), "{p}");

    // Invalid submissions are refused with the field's path.
    let (st, e) = s.post(
        "/api/jobs",
        Some(&json!({"preset": "quick", "overrides": {"run.duration_s": -1}})),
        None,
    );
    assert_eq!(st, 422, "{e}");
    assert_eq!(e["error"]["code"], "invalid_design", "{e}");
    assert_eq!(
        e["error"]["fields"][0]["path"], "design.run.duration_s",
        "{e}"
    );
    let (st, e) = s.post(
        "/api/jobs",
        Some(&json!({"design": {"gap": {"slot_mm": 0.05, "colour": "red"}}})),
        None,
    );
    assert_eq!(st, 422, "{e}");
    let path = e["error"]["fields"][0]["path"].as_str().unwrap();
    assert!(path.starts_with("design.gap"), "{e}");
    assert!(
        e["error"]["message"].as_str().unwrap().contains("colour"),
        "{e}"
    );
    let (st, e) = s.post(
        "/api/jobs",
        Some(&json!({"preset": "quick", "overrides": {"run.durration_s": 1}})),
        None,
    );
    assert_eq!(st, 422, "{e}");
    assert_eq!(
        e["error"]["fields"][0]["path"], "design.run.durration_s",
        "{e}"
    );
    assert_eq!(s.get("/api/jobs/0123456789abcdef0123456789abcdef").0, 404);
    assert_eq!(s.get("/api/jobs/..%2F..%2Fsealdem.sqlite/series").0, 404);
    let (st, body) = s.get("/api/jobs/0123456789abcdef0123456789abcdef/live");
    assert_eq!(st, 404, "{}", String::from_utf8_lossy(&body));
    let e: Value = serde_json::from_slice(&s.get("/api/health/x").1).unwrap();
    assert_eq!(e["error"]["code"], "not_found", "{e}");

    // A short job, followed live from before it starts to its end.
    let id = s.submit(quick(0.002));
    assert!(
        id.len() == 32 && id.bytes().all(|b| b.is_ascii_hexdigit()),
        "{id}"
    );
    let msgs = read_all(s.live(&id, None).unwrap());
    let samples = of_type(&msgs, "sample");
    // t = 0 and one sample every 0.25 ms to 2 ms.
    assert_eq!(samples.len(), 9, "{msgs:?}");
    for w in samples.windows(2) {
        assert!(w[1]["t_s"].as_f64() > w[0]["t_s"].as_f64(), "{w:?}");
    }
    for k in ["leakage_g", "gap_mass_g", "torque_Nm", "axial_force_N"] {
        assert!(samples[8][k].is_number(), "{k}: {}", samples[8]);
    }
    assert!(!of_type(&msgs, "progress").is_empty());
    let last = msgs.last().unwrap();
    assert_eq!(last["type"], "status", "{last}");
    assert_eq!(last["status"], "done", "{last}");

    let j = s.job(&id);
    assert_eq!(j["status"], "done", "{j}");
    assert_eq!(j["progress"], 1.0, "{j}");
    assert_eq!(j["attempts"], 1, "{j}");
    assert_eq!(j["summary"]["status"], "done", "{j}");
    assert!(j["summary"]["leakage_g"].is_number(), "{j}");
    assert!(j["created_at"].as_str().unwrap().ends_with('Z'), "{j}");

    // A late joiner first gets every sample so far, then the final status.
    let late = read_all(s.live(&id, None).unwrap());
    assert_eq!(of_type(&late, "sample").len(), 9);
    assert_eq!(late.last().unwrap()["status"], "done");

    let series = s.get_json(&format!("/api/jobs/{id}/series"));
    for k in [
        "t_s",
        "leakage_g",
        "gap_mass_g",
        "torque_Nm",
        "axial_force_N",
    ] {
        assert_eq!(series[k].as_array().unwrap().len(), 9, "{k}: {series}");
    }
    let (st, csv) = s.get(&format!("/api/jobs/{id}/series?format=csv"));
    assert_eq!(st, 200);
    let csv = String::from_utf8(csv).unwrap();
    assert!(
        csv.starts_with("t_s,leakage_g,gap_mass_g,torque_Nm,axial_force_N"),
        "{csv}"
    );
    assert_eq!(csv.lines().count(), 10);
    let file =
        std::fs::read_to_string(data.join("data/jobs").join(&id).join("series.csv")).unwrap();
    assert_eq!(
        csv, file,
        "the CSV endpoint differs from the job's series.csv"
    );
    let (st, rrd) = s.get(&format!("/api/jobs/{id}/recording.rrd"));
    assert_eq!(st, 200);
    assert!(rrd.starts_with(b"RRF2"), "{:?}", &rrd[..rrd.len().min(8)]);
    let on_disk = std::fs::read(data.join("data/jobs").join(&id).join("recording.rrd")).unwrap();
    assert!(
        rrd == on_disk,
        "the recording endpoint differs from the job's recording.rrd"
    );

    // Cancelling: a long job once it runs, and one still queued behind it.
    let long = s.submit(quick(0.05));
    let waiting = s.submit(quick(0.05));
    let list = s.get_json("/api/jobs");
    let ids: Vec<&str> = list["jobs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|j| j["id"].as_str().unwrap())
        .collect();
    assert_eq!(
        ids,
        [waiting.as_str(), long.as_str(), id.as_str()],
        "newest first"
    );
    let (st, v) = s.post(&format!("/api/jobs/{waiting}/cancel"), None, None);
    assert_eq!(st, 202, "{v}");
    assert_eq!(s.job(&waiting)["status"], "cancelled");
    s.wait_job(&long, 120, "running", |j| {
        j["status"] == "running" && j["progress"].as_f64() > Some(0.0)
    });
    let (st, v) = s.post(&format!("/api/jobs/{long}/cancel"), None, None);
    assert_eq!(st, 202, "{v}");
    let j = s.wait_job(&long, 60, "cancelled", |j| j["status"] != "running");
    assert_eq!(j["status"], "cancelled", "{j}");
    assert!(j["progress"].as_f64().unwrap() < 1.0, "{j}");
    let (st, v) = s.post(&format!("/api/jobs/{id}/cancel"), None, None);
    assert_eq!(st, 409, "a finished job cannot be cancelled: {v}");
    assert_eq!(v["error"]["code"], "conflict");
    // POST /api/analytic: Eq. 4 scales with tan β; η from the request or the shipped
    // calibration; a bad field is named.
    let est = |body: Value| -> (u16, Value) { s.post("/api/analytic", Some(&body), None) };
    let (st, g7) = est(json!({"preset": "G7", "eta_kg_s_per_m3": 100.0, "inflow_g_per_s": 0.01}));
    assert_eq!(st, 200, "{g7}");
    let (_, g9) = est(json!({"preset": "G9", "eta_kg_s_per_m3": 100.0, "inflow_g_per_s": 0.01}));
    let cap = |v: &Value| {
        v["estimate"]["discharge_capacity_g_per_s"]
            .as_f64()
            .unwrap()
    };
    let ratio = 14f64.to_radians().tan() / 10f64.to_radians().tan();
    assert!((cap(&g9) / cap(&g7) - ratio).abs() < 1e-9, "{g7} {g9}");
    assert_eq!(g7["eta_source"], "request");
    let (st, shipped) = est(json!({"preset": "paper-sim-spiral"}));
    assert_eq!(st, 200, "{shipped}");
    assert_eq!(shipped["eta_source"], "docs/calibration/calibration.json");
    assert!(shipped["estimate"]["eta_kg_s_per_m3"].as_f64().unwrap() > 0.0);
    let (st, bad) = est(json!({"preset": "G7", "eta_kg_s_per_m3": -1.0}));
    assert_eq!(st, 422, "{bad}");
    assert_eq!(
        bad["error"]["fields"][0]["path"], "eta_kg_s_per_m3",
        "{bad}"
    );
    let (st, bad) = est(json!({"preset": "G7", "overrides": {"bit.speed_rpm": "fast"}}));
    assert_eq!(st, 422, "{bad}");
    // /metrics: Prometheus text with the jobs by status and the finished job's throughput.
    let (st, body) = s.get("/metrics");
    assert_eq!(st, 200);
    let text = String::from_utf8(body).unwrap();
    let metric = |name: &str| -> f64 {
        text.lines()
            .find(|l| l.starts_with(name) && l[name.len()..].starts_with(' '))
            .unwrap_or_else(|| panic!("no {name} in:\n{text}"))
            .rsplit(' ')
            .next()
            .unwrap()
            .parse()
            .unwrap()
    };
    assert_eq!(metric("sealdem_jobs{status=\"done\"}"), 1.0, "{text}");
    assert_eq!(metric("sealdem_jobs{status=\"cancelled\"}"), 2.0, "{text}");
    assert_eq!(metric("sealdem_queue_length"), 0.0, "{text}");
    let done = s.job(&id);
    let sum = &done["summary"];
    let want = sum["particles"].as_f64().unwrap() * sum["steps"].as_f64().unwrap();
    assert_eq!(metric("sealdem_particle_steps_total"), want, "{text}");
    assert_eq!(
        metric("sealdem_particle_steps_per_second"),
        sum["particle_steps_per_second"].as_f64().unwrap()
    );
    assert!(text.contains("# TYPE sealdem_particle_steps_total counter"));
    drop(s);
    let _ = std::fs::remove_dir_all(&data);
}

#[test]
fn the_token_guards_mutations_and_the_live_stream_and_the_queue_has_a_limit() {
    let data = tmpdir("token");
    std::fs::write(data.join("token"), "s3cret-token\n").unwrap();
    let tf = data.join("token");
    let mut s = Server::start(
        &data.join("data"),
        &["--token-file", tf.to_str().unwrap(), "--queue-limit", "1"],
    );
    assert_eq!(s.get("/api/health").0, 200, "reading needs no token");
    let body = quick(0.05);
    let (st, v) = s.post("/api/jobs", Some(&body), None);
    assert_eq!(st, 401, "{v}");
    assert_eq!(v["error"]["code"], "unauthorized", "{v}");
    let (st, _) = s.post("/api/jobs", Some(&body), Some("wrong"));
    assert_eq!(st, 401);
    s.token = Some("s3cret-token".into());
    let id = s.submit(body.clone());
    match s.live(&id, None) {
        Err(tungstenite::Error::Http(r)) => assert_eq!(r.status().as_u16(), 401),
        Err(e) => panic!("live without a token: {e}"),
        Ok(_) => panic!("live without a token was accepted"),
    }
    let mut ws = s.live(&id, Some("s3cret-token")).unwrap();
    let first = ws.read().unwrap();
    assert!(first.is_text(), "{first:?}");
    drop(ws);
    // A browser's WebSocket cannot send headers: the token may come as ?access_token=.
    let mut ws = s
        .live_url(
            &format!("/api/jobs/{id}/live?access_token=s3cret-token"),
            None,
        )
        .unwrap();
    assert!(ws.read().unwrap().is_text());
    drop(ws);
    match s.live_url(&format!("/api/jobs/{id}/live?access_token=wrong"), None) {
        Err(tungstenite::Error::Http(r)) => assert_eq!(r.status().as_u16(), 401),
        Err(e) => panic!("live with a wrong query token: {e}"),
        Ok(_) => panic!("live with a wrong query token was accepted"),
    }
    // ...but only on the WebSocket: a POST with the token in its URL is refused.
    let (st, _) = s.post("/api/jobs?access_token=s3cret-token", Some(&body), Some(""));
    assert_eq!(st, 401);
    // One job may wait: the next submissions fill the queue and then get 429.
    let mut refused = None;
    for _ in 0..3 {
        let (st, v) = s.post("/api/jobs", Some(&body), None);
        if st == 429 {
            refused = Some(v);
            break;
        }
        assert_eq!(st, 202, "{v}");
    }
    let v = refused.expect("the queue limit was never reached");
    assert_eq!(v["error"]["code"], "queue_full", "{v}");
    s.token = None;
    let (st, _) = s.post(&format!("/api/jobs/{id}/cancel"), None, None);
    assert_eq!(st, 401);
    let (st, v) = s.post(
        &format!("/api/jobs/{id}/cancel"),
        None,
        Some("s3cret-token"),
    );
    assert_eq!(st, 202, "{v}");
    s.kill();
    let _ = std::fs::remove_dir_all(&data);
}

#[test]
fn jobs_survive_a_killed_server_and_the_interrupted_one_runs_again() {
    let root = tmpdir("restart");
    let data = root.join("data");
    let mut s = Server::start(&data, &[]);
    let done = s.submit(quick(0.002));
    let before = s.wait_job(&done, 180, "done", |j| j["status"] == "done");
    let interrupted = s.submit(quick(0.003));
    s.wait_job(&interrupted, 120, "running", |j| {
        j["status"] == "running" && j["progress"].as_f64() > Some(0.0)
    });
    s.kill(); // SIGKILL: no chance to tidy up

    let s = Server::start(&data, &[]);
    let after = s.job(&done);
    assert_eq!(after["status"], "done");
    assert_eq!(
        after["summary"], before["summary"],
        "the finished job changed"
    );
    let series = s.get_json(&format!("/api/jobs/{done}/series"));
    assert_eq!(series["t_s"].as_array().unwrap().len(), 9);
    let j = s.wait_job(&interrupted, 180, "done", |j| {
        j["status"] == "done" || j["status"] == "failed"
    });
    assert_eq!(j["status"], "done", "{j}");
    assert_eq!(j["attempts"], 2, "{j}");
    assert!(
        j["notes"]
            .as_array()
            .unwrap()
            .iter()
            .any(|n| n.as_str().unwrap().contains("interrupted")),
        "{j}"
    );
    // The re-run's series starts again from t = 0, with no stale samples left.
    let t: Vec<f64> = s.get_json(&format!("/api/jobs/{interrupted}/series"))["t_s"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert_eq!(t.len(), 13, "{t:?}");
    assert_eq!(t[0], 0.0);
    assert!(t.windows(2).all(|w| w[1] > w[0]), "{t:?}");
    let (st, rrd) = s.get(&format!("/api/jobs/{interrupted}/recording.rrd"));
    assert_eq!(st, 200);
    assert!(rrd.starts_with(b"RRF2"));
    drop(s);
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn a_sweep_queues_one_job_per_combination_and_shows_their_summaries_side_by_side() {
    let data = tmpdir("sweep");
    let s = Server::start(&data.join("data"), &["--queue-limit", "3"]);
    let body = |vary: Value| {
        json!({"preset": "quick",
               "overrides": {"run.duration_s": 0.001, "run.sample_interval_s": 0.0005},
               "vary": vary})
    };
    // Bad values are named by path and index; nothing is queued.
    let (st, e) = s.post(
        "/api/sweeps",
        Some(&body(json!({"run.seed": [1, "two"]}))),
        None,
    );
    assert_eq!(st, 422, "{e}");
    assert_eq!(e["error"]["fields"][0]["path"], "vary.run.seed[1]", "{e}");
    // More combinations than the queue holds: refused as a whole.
    let (st, e) = s.post(
        "/api/sweeps",
        Some(&body(
            json!({"run.seed": [1, 2], "sheath.vibration_hz": [0, 5]}),
        )),
        None,
    );
    assert_eq!(st, 429, "{e}");
    assert!(
        s.get_json("/api/jobs")["jobs"]
            .as_array()
            .unwrap()
            .is_empty()
    );

    let (st, v) = s.post(
        "/api/sweeps",
        Some(&body(
            json!({"run.seed": [1, 2], "sheath.vibration_hz": [0]}),
        )),
        None,
    );
    assert_eq!(st, 202, "{v}");
    let id = v["id"].as_str().unwrap().to_string();
    let jobs: Vec<String> = v["jobs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|j| j["id"].as_str().unwrap().to_string())
        .collect();
    assert_eq!(jobs.len(), 2, "{v}");
    for (j, seed) in jobs.iter().zip([1, 2]) {
        let d = s.wait_job(j, 180, "done", |j| j["status"] == "done");
        assert_eq!(d["design"]["run"]["seed"], seed, "{d}");
        assert_eq!(d["design"]["run"]["duration_s"], 0.001, "{d}");
    }
    let r = s.get_json(&format!("/api/sweeps/{id}"));
    assert_eq!(r["counts"]["done"], 2, "{r}");
    let cols: Vec<&str> = r["table"]["columns"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c.as_str().unwrap())
        .collect();
    let col = |name: &str| cols.iter().position(|c| *c == name).unwrap();
    let rows = r["table"]["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 2, "{r}");
    for (row, (j, seed)) in rows.iter().zip(jobs.iter().zip([1, 2])) {
        let job = s.job(j);
        assert_eq!(row[col("job_id")], json!(j));
        assert_eq!(row[col("run.seed")], seed);
        // The table holds each job's own summary values.
        for k in [
            "leakage_g",
            "final_gap_mass_g",
            "mean_torque_Nm",
            "particles",
        ] {
            assert!(row[col(k)].is_number(), "{k}: {row}");
            assert_eq!(row[col(k)], job["summary"][k], "{k}");
        }
    }
    let (st, csv) = s.get(&format!("/api/sweeps/{id}?format=csv"));
    assert_eq!(st, 200);
    let csv = String::from_utf8(csv).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines.len(), 3, "{csv}");
    assert!(
        lines[0].starts_with("job_id,status,run.seed,sheath.vibration_hz,leakage_g"),
        "{csv}"
    );
    let list = s.get_json("/api/sweeps");
    assert_eq!(list["sweeps"][0]["id"], json!(id), "{list}");
    assert_eq!(s.get("/api/sweeps/0123456789abcdef0123456789abcdef").0, 404);
    drop(s);
    let _ = std::fs::remove_dir_all(&data);
}

#[test]
fn the_openapi_document_lists_every_route_the_server_answers() {
    let data = tmpdir("openapi");
    let s = Server::start(&data.join("data"), &[]);
    let doc = s.get_json("/api/openapi.json");
    assert!(
        doc["openapi"].as_str().unwrap().starts_with("3."),
        "{}",
        doc["openapi"]
    );
    let paths = doc["paths"].as_object().unwrap();
    let id = "0123456789abcdef0123456789abcdef";
    let expected = [
        ("/api/health", "get"),
        ("/api/presets", "get"),
        ("/api/analytic", "post"),
        ("/metrics", "get"),
        ("/api/jobs", "get"),
        ("/api/jobs", "post"),
        ("/api/jobs/{id}", "get"),
        ("/api/jobs/{id}/series", "get"),
        ("/api/jobs/{id}/recording.rrd", "get"),
        ("/api/jobs/{id}/cancel", "post"),
        ("/api/jobs/{id}/live", "get"),
        ("/api/sweeps", "get"),
        ("/api/sweeps", "post"),
        ("/api/sweeps/{id}", "get"),
        ("/api/sweeps/{id}/cancel", "post"),
        ("/api/jobs/{id}/files/{name}", "put"),
        ("/api/jobs/{id}/files/stl/{name}", "put"),
    ];
    for (path, method) in expected {
        let op = &paths
            .get(path)
            .unwrap_or_else(|| panic!("{path} is not documented"))[method];
        assert!(op["responses"].is_object(), "{method} {path}: {op}");
    }
    // And every documented operation is served: none answers "no such endpoint".
    for (path, item) in paths {
        let url = path.replace("{id}", id).replace("{name}", "summary.json");
        for method in item.as_object().unwrap().keys() {
            let (status, body) = match method.as_str() {
                "get" => s.get(&url),
                "post" => {
                    let (st, v) = s.post(&url, Some(&json!({})), None);
                    (st, v.to_string().into_bytes())
                }
                "put" => {
                    let mut r = s.agent.put(format!("{}{url}", s.base)).send("{}").unwrap();
                    let text = r.body_mut().read_to_string().unwrap();
                    (r.status().as_u16(), text.into_bytes())
                }
                m => panic!("{path}: unexpected method {m}"),
            };
            let text = String::from_utf8_lossy(&body);
            assert!(
                !text.contains("no such endpoint") && status != 405,
                "{method} {path} is documented but not served: {status} {text}"
            );
        }
    }
    // Error responses name the one error shape.
    let schemas = doc["components"]["schemas"].as_object().unwrap();
    assert!(schemas.contains_key("ErrorBody") && schemas.contains_key("Job"));
    assert_eq!(
        doc["components"]["securitySchemes"]["bearer"]["scheme"],
        "bearer"
    );
    drop(s);
    let _ = std::fs::remove_dir_all(&data);
}
