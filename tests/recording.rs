//! The recording module writes `.rrd` data that an independent reader (the Python
//! `rerun-sdk` of the same version) accepts, with the entities, timeline and frame counts we
//! logged.
//!
//! The Python check needs a venv with `rerun-sdk==0.36.3`: `$SEALDEM_RERUN_VENV`, else
//! `$HOME/.cache/rerun-venv`. Without it these tests check the bytes only and say so on
//! stderr; with `SEALDEM_REQUIRE_RERUN_VENV=1` (CI) a missing venv is a failure.

mod support;

use std::path::{Path, PathBuf};
use std::process::Command;

use glam::DVec3;
use sealdem::recording::{self, MeshPart, ParticleLog};

const FRAMES: usize = 6;
const PARTICLES: usize = 40;

/// A small closed box as triangles (counter-clockwise from outside).
fn box_part(name: &str, lo: DVec3, hi: DVec3, colour: [u8; 4]) -> MeshPart {
    let c = |i: usize| {
        DVec3::new(
            if i & 1 == 0 { lo.x } else { hi.x },
            if i & 2 == 0 { lo.y } else { hi.y },
            if i & 4 == 0 { lo.z } else { hi.z },
        )
    };
    let quads = [
        [0, 2, 3, 1],
        [4, 5, 7, 6],
        [0, 1, 5, 4],
        [2, 6, 7, 3],
        [0, 4, 6, 2],
        [1, 3, 7, 5],
    ];
    let triangles = quads
        .iter()
        .flat_map(|q| [[c(q[0]), c(q[1]), c(q[2])], [c(q[0]), c(q[2]), c(q[3])]])
        .collect();
    MeshPart {
        name: name.into(),
        triangles,
        colour,
    }
}

fn parts() -> Vec<MeshPart> {
    vec![
        box_part(
            "bit",
            DVec3::new(-0.01, -0.01, -0.05),
            DVec3::new(0.01, 0.01, 0.05),
            [180, 180, 190, 255],
        ),
        box_part(
            "sheath",
            DVec3::new(-0.013, -0.013, -0.03),
            DVec3::new(0.013, 0.013, 0.03),
            [200, 120, 60, 96],
        ),
    ]
}

/// Logs a small run: setup, then FRAMES steps of poses, particles and samples. Radii are
/// constant, so a `ParticleLog` sends them once; speeds change every frame.
fn log_run(rec: &rerun::RecordingStream) -> anyhow::Result<()> {
    recording::log_setup(rec, &parts())?;
    let radii: Vec<f64> = (0..PARTICLES)
        .map(|i| 10e-6 + 1e-6 * (i % 40) as f64)
        .collect();
    let mut particles = ParticleLog::new();
    for step in 0..FRAMES {
        let t = step as f64 * 1e-3;
        let omega = 2.0 * std::f64::consts::PI * 2.0; // 120 rpm
        recording::log_part_pose(rec, t, "bit", omega * t, DVec3::ZERO)?;
        recording::log_part_pose(
            rec,
            t,
            "sheath",
            0.0,
            DVec3::new(0.0, 0.0, 1e-4 * (step as f64)),
        )?;
        let positions: Vec<DVec3> = (0..PARTICLES)
            .map(|i| {
                let a = i as f64 * 0.3 + t;
                DVec3::new(
                    0.012 * a.cos(),
                    0.012 * a.sin(),
                    -0.02 + 1e-3 * i as f64 - 0.1 * t,
                )
            })
            .collect();
        let speeds: Vec<f64> = (0..PARTICLES).map(|i| 0.01 * (i + step) as f64).collect();
        particles.log(rec, t, &positions, &radii, &speeds, 0.5)?;
        recording::log_sample(
            rec,
            t,
            0.1 * step as f64,
            0.02 * step as f64,
            0.3 + 0.01 * step as f64,
            5.0 + step as f64,
        )?;
    }
    Ok(())
}

fn scratch_dir(tag: &str) -> PathBuf {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_nanos();
    let dir =
        std::env::temp_dir().join(format!("sealdem-rrd-{tag}-{}-{nanos}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn check_script() -> PathBuf {
    std::env::var_os("SEALDEM_CHECK_RRD")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/check_rrd.py"))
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

/// What a recording must hold, for `check_rrd.py`.
struct Expect<'a> {
    job_id: &'a str,
    frames: usize,
    particles: usize,
    radii_frames: Option<usize>,
    samples: usize,
    parts: Vec<String>,
    moving: Vec<String>,
}

/// `rerun rrd verify` and `check_rrd.py` on `file`.
fn check_independently(file: &Path, job_id: &str) {
    let parts = vec!["bit".to_string(), "sheath".to_string()];
    check_expecting(
        file,
        &Expect {
            job_id,
            frames: FRAMES,
            particles: PARTICLES,
            radii_frames: Some(1),
            samples: FRAMES,
            parts: parts.clone(),
            moving: parts,
        },
    );
}

fn check_expecting(file: &Path, e: &Expect) {
    let Some(venv) = support::rerun_venv("the independent .rrd check") else {
        return;
    };
    let verify = run(Command::new(venv.join("bin/rerun"))
        .args(["rrd", "verify"])
        .arg(file));
    eprintln!("rerun rrd verify: {}", verify.trim());
    let mut cmd = Command::new(venv.join("bin/python"));
    cmd.arg(check_script())
        .arg(file)
        .args(["--job-id", e.job_id])
        .args(["--particle-frames", &e.frames.to_string()])
        .args(["--particles", &e.particles.to_string()])
        .args(["--samples", &e.samples.to_string()])
        .arg("--parts")
        .args(&e.parts)
        .arg("--moving")
        .args(&e.moving)
        .args(["--pose-frames", &e.frames.to_string()]);
    if let Some(r) = e.radii_frames {
        cmd.args(["--radii-frames", &r.to_string()]);
    }
    let checked = run(&mut cmd);
    eprintln!("{}", checked.trim());
}

#[test]
fn memory_recording_is_a_valid_rrd_with_everything_logged() {
    let job_id = "job-mem-0001";
    let (rec, storage) = recording::new_memory_recording(job_id).unwrap();
    log_run(&rec).unwrap();
    let bytes = storage.drain_as_bytes().unwrap();
    assert!(bytes.len() > 1000, "only {} bytes", bytes.len());
    assert_eq!(&bytes[..4], b"RRF2", "not an RRD stream");

    let dir = scratch_dir("mem");
    let file = dir.join("recording.rrd");
    std::fs::write(&file, &bytes).unwrap();
    check_independently(&file, job_id);
    if std::env::var_os("SEALDEM_KEEP_RRD").is_none() {
        std::fs::remove_dir_all(&dir).ok();
    }
}

#[test]
fn file_recording_is_complete_once_finished() {
    let job_id = "job-file-0002";
    let dir = scratch_dir("file");
    let file = dir.join("recording.rrd");
    let rec = recording::new_file_recording(job_id, &file).unwrap();
    log_run(&rec).unwrap();
    recording::finish(rec).unwrap();

    let bytes = std::fs::read(&file).unwrap();
    assert!(bytes.len() > 1000, "only {} bytes", bytes.len());
    assert_eq!(&bytes[..4], b"RRF2", "not an RRD file");
    check_independently(&file, job_id);
    if std::env::var_os("SEALDEM_KEEP_RRD").is_none() {
        std::fs::remove_dir_all(&dir).ok();
    }
}

#[test]
fn bad_input_is_an_error_not_a_corrupt_recording() {
    let (rec, _storage) = recording::new_memory_recording("job-bad").unwrap();
    let p = [DVec3::ZERO, DVec3::X * 0.01];
    assert!(recording::log_particles(&rec, 0.0, &p, &[1e-5], &[0.0, 0.0], 1.0).is_err());
    assert!(recording::log_particles(&rec, 0.0, &p, &[1e-5, 1e-5], &[0.0, 0.0], 0.0).is_err());
    assert!(recording::log_particles(&rec, -1.0, &p, &[1e-5, 1e-5], &[0.0, 0.0], 1.0).is_err());
    assert!(
        recording::log_particles(
            &rec,
            0.0,
            &[DVec3::NAN, DVec3::ZERO],
            &[1e-5, 1e-5],
            &[0.0, 0.0],
            1.0
        )
        .is_err()
    );
    assert!(recording::log_part_pose(&rec, f64::NAN, "bit", 0.0, DVec3::ZERO).is_err());
    assert!(recording::log_particles(&rec, 0.0, &p, &[1e-5, 1e-5], &[0.0, 0.0], 1.0).is_ok());
}

/// `sealdem run` writes `recording.rrd` beside the job files: the seal's parts once, a
/// particle frame (with the parts' poses) at the design's frame rate, and every sample of
/// the series; an independent reader agrees with the counts the summary states.
#[test]
fn seal_run_writes_a_recording_the_python_sdk_reads() {
    let dir = scratch_dir("run");
    let bin = env!("CARGO_BIN_EXE_sealdem");
    let out = Command::new(bin)
        .args(["presets", "quick"])
        .output()
        .unwrap();
    assert!(out.status.success());
    let mut design: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    design["run"]["duration_s"] = serde_json::json!(2.0e-3);
    design["run"]["sample_interval_s"] = serde_json::json!(2.5e-4);
    design["run"]["frame_rate_hz"] = serde_json::json!(2000.0);
    let file = dir.join("design.json");
    std::fs::write(&file, serde_json::to_string(&design).unwrap()).unwrap();
    let job = dir.join("job");
    run(Command::new(bin)
        .arg("run")
        .arg(&file)
        .arg("--out")
        .arg(&job)
        .args(["--threads", "2", "--quiet"]));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(job.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["status"], "done", "{summary:#}");
    let rrd = job.join("recording.rrd");
    assert!(rrd.exists(), "no recording.rrd");
    assert!(
        !job.join("recording.rrd.part").exists(),
        "temporary file left behind"
    );
    let bytes = std::fs::read(&rrd).unwrap();
    assert_eq!(&bytes[..4], b"RRF2", "not an RRD file");
    let r = &summary["recording"];
    let frames = r["particle_frames"].as_u64().unwrap() as usize;
    let samples = r["samples"].as_u64().unwrap() as usize;
    // 2 ms at 2000 frames/s: t = 0 and every 0.5 ms; one sample at t = 0 and every 0.25 ms.
    assert!((5..=6).contains(&frames), "{frames} frames");
    assert!((9..=10).contains(&samples), "{samples} samples");
    let series = std::fs::read_to_string(job.join("series.csv")).unwrap();
    assert_eq!(
        series.lines().count() - 1,
        samples,
        "series.csv and recording disagree"
    );
    let particles = summary["particles"].as_u64().unwrap() as usize;
    assert_eq!(
        summary["particles_at_end"].as_u64().unwrap() as usize,
        particles,
        "a grain left during 2 ms: the per-frame count below would not hold"
    );
    let names: Vec<String> = r["parts"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap().to_string())
        .collect();
    assert!(names.iter().any(|n| n.contains("bit")), "{names:?}");
    assert!(names.iter().any(|n| n.contains("sheath")), "{names:?}");
    check_expecting(
        &rrd,
        &Expect {
            job_id: "quick",
            frames,
            particles,
            radii_frames: None,
            samples,
            parts: names.clone(),
            moving: names,
        },
    );
    if std::env::var_os("SEALDEM_KEEP_RRD").is_none() {
        std::fs::remove_dir_all(&dir).ok();
    }
}
