//! Shared by the end-to-end tests (serve.rs, live_clients.rs, rerun_grpc.rs, recording.rs):
//! the real `sealdem serve` started on 127.0.0.1:0 over a fresh data directory, the lines it
//! prints on stdout, an HTTP client that returns error statuses as responses, and the venv
//! of the independent Rerun reader.

#![allow(dead_code)]

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc::Receiver;
use std::time::Duration;

/// A fresh, empty directory under the temp dir, named for the test file and test.
pub fn tmpdir(prefix: &str, name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("sealdem-{prefix}-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A started `sealdem serve`: the process, the address of its first line, and the later
/// stdout lines as they come.
pub struct Spawned {
    pub child: Child,
    /// `IP:PORT` from `listening on http://IP:PORT`.
    pub addr: String,
    pub port: u16,
    pub lines: Receiver<String>,
}

impl Spawned {
    /// The next stdout line (panics after 60 s).
    pub fn next_line(&self) -> String {
        self.lines
            .recv_timeout(Duration::from_secs(60))
            .expect("the server printed too few lines")
    }
}

/// Starts `sealdem serve --listen 127.0.0.1:0 ARGS --data DATA` (stderr appended to
/// `DATA.log`) and waits for the line with the address it bound.
pub fn spawn_serve(data: &Path, args: &[&str]) -> Spawned {
    let log = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(data.with_extension("log"))
        .unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_sealdem"))
        .args(["serve", "--listen", "127.0.0.1:0"])
        .args(args)
        .arg("--data")
        .arg(data)
        .stdout(Stdio::piped())
        .stderr(log)
        .spawn()
        .unwrap();
    let stdout = child.stdout.take().unwrap();
    let (tx, lines) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines() {
            let Ok(line) = line else { break };
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    let mut s = Spawned {
        child,
        addr: String::new(),
        port: 0,
        lines,
    };
    let first = match s.lines.recv_timeout(Duration::from_secs(60)) {
        Ok(l) => l,
        Err(_) => {
            let _ = s.child.kill();
            panic!("the server printed no address");
        }
    };
    s.addr = first
        .trim()
        .strip_prefix("listening on http://")
        .unwrap_or_else(|| panic!("unexpected first line: {first:?}"))
        .to_string();
    assert!(s.addr.starts_with("127.0.0.1:"), "bound {}", s.addr);
    s.port = s.addr.rsplit(':').next().unwrap().parse().unwrap();
    s
}

/// An HTTP client that hands back 4xx/5xx responses instead of errors, 30 s per request.
pub fn agent() -> ureq::Agent {
    ureq::Agent::config_builder()
        .http_status_as_error(false)
        .timeout_global(Some(Duration::from_secs(30)))
        .build()
        .into()
}

/// GET `url`: the status and the whole body (up to 1 GiB).
pub fn get(agent: &ureq::Agent, url: &str) -> (u16, Vec<u8>) {
    let mut r = agent.get(url).call().unwrap();
    let body = r
        .body_mut()
        .with_config()
        .limit(1 << 30)
        .read_to_vec()
        .unwrap();
    (r.status().as_u16(), body)
}

/// The venv with rerun-sdk 0.36.3 (`$SEALDEM_RERUN_VENV`, else `~/.cache/rerun-venv`, made
/// by scripts/rerun-venv). Missing: `what` is skipped and says so, unless
/// `SEALDEM_REQUIRE_RERUN_VENV=1`, which makes it a failure.
pub fn rerun_venv(what: &str) -> Option<PathBuf> {
    let dir = std::env::var_os("SEALDEM_RERUN_VENV")
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cache/rerun-venv")))?;
    if dir.join("bin/python").exists() && dir.join("bin/rerun").exists() {
        return Some(dir);
    }
    if std::env::var("SEALDEM_REQUIRE_RERUN_VENV").is_ok_and(|v| v == "1") {
        panic!(
            "SEALDEM_REQUIRE_RERUN_VENV=1 but no rerun-sdk venv at {}",
            dir.display()
        );
    }
    eprintln!(
        "SKIPPED {what}: no venv with rerun-sdk==0.36.3 at {} (scripts/rerun-venv makes it)",
        dir.display()
    );
    None
}
