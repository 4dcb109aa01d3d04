//! Shared by the end-to-end tests of `sealdem serve` (serve.rs, live_clients.rs,
//! rerun_grpc.rs): the real binary started on 127.0.0.1:0 over a fresh data directory, the
//! lines it prints on stdout, and an HTTP client that returns error statuses as responses.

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
