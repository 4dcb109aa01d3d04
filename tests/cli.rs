//! End-to-end tests of the `sealdem` command line: scene runs, the bad-scene corpus, the
//! guard's verdict on an unstable scene, and the bench command.

use std::path::{Path, PathBuf};
use std::process::Command;

fn bin() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_sealdem"))
}

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_path_buf()
}

/// An example scene from `examples/scenes/`, as JSON to modify.
fn example(name: &str) -> serde_json::Value {
    let path = repo().join(format!("examples/scenes/{name}.json"));
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("sealdem-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn bad_scene_corpus_is_refused_naming_the_field() {
    let dir = repo().join("tests/bad_scenes");
    let manifest = std::fs::read_to_string(dir.join("expected.tsv")).unwrap();
    let mut n = 0;
    for line in manifest
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
    {
        let (file, expect) = line.split_once('\t').unwrap();
        let out = tmpdir("bad");
        let o = Command::new(bin())
            .arg("scene")
            .arg(dir.join(file))
            .arg("--out")
            .arg(&out)
            .arg("--quiet")
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(
            o.status.code(),
            Some(2),
            "{file}: exit code {:?}, stderr {err}",
            o.status.code()
        );
        assert!(!err.contains("panicked"), "{file} panicked: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{file}: not one line: {err}");
        assert!(
            err.contains(expect),
            "{file}: expected «{expect}» in «{err}»"
        );
        assert!(!out.join("summary.json").exists(), "{file}: ran anyway");
        n += 1;
    }
    assert!(n >= 25, "corpus shrank to {n}");
}

#[test]
fn two_spheres_scene_writes_trajectory_and_summary() {
    let out = tmpdir("two");
    let o = Command::new(bin())
        .args(["scene"])
        .arg(repo().join("examples/scenes/two_spheres.json"))
        .arg("--out")
        .arg(&out)
        .arg("--quiet")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let traj = std::fs::read_to_string(out.join("trajectory.csv")).unwrap();
    let mut lines = traj.lines();
    assert_eq!(
        lines.next().unwrap(),
        "step,t,id,x,y,z,vx,vy,vz,wx,wy,wz,fx,fy,fz,tx,ty,tz"
    );
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    // 2000 steps, every 10, two particles, plus the initial state.
    assert_eq!(rows.len(), 2 * 201);
    // Elastic-ish head-on impact (e = 0.9): the spheres come back apart, at 0.9 × 10 m/s.
    let last = &rows[rows.len() - 2..];
    let v0 = last.iter().find(|r| r[2] == 0.0).unwrap()[6];
    assert!((v0 + 9.0).abs() < 0.1, "rebound speed {v0}");
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    for k in [
        "steps",
        "dt",
        "dt_rayleigh",
        "particles",
        "wall_seconds",
        "particle_steps_per_second",
        "stability",
    ] {
        assert!(s.get(k).is_some(), "summary lacks {k}");
    }
    assert_eq!(s["steps"], 2000);
    assert_eq!(s["stability"]["status"], "ok");
}

#[test]
fn omitted_dt_is_twenty_percent_of_rayleigh() {
    let dir = tmpdir("dt");
    let mut scene: serde_json::Value = example("two_spheres");
    scene.as_object_mut().unwrap().remove("dt");
    scene["duration"] = serde_json::json!(1e-5);
    let f = dir.join("scene.json");
    std::fs::write(&f, scene.to_string()).unwrap();
    let o = Command::new(bin())
        .arg("scene")
        .arg(&f)
        .arg("--out")
        .arg(&dir)
        .output()
        .unwrap();
    assert!(o.status.success());
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    let dt = s["dt"].as_f64().unwrap();
    let tr = s["dt_rayleigh"].as_f64().unwrap();
    assert!((dt / tr - 0.2).abs() < 1e-12, "dt {dt} T_R {tr}");
    assert!(String::from_utf8_lossy(&o.stderr).contains("20 % of the Rayleigh"));
}

/// A scene's `reorder_every` (reorder at every K-th rebuild): 0 is refused, naming the
/// field; 5 runs.
#[test]
fn scene_reorder_every_is_validated() {
    let dir = tmpdir("reorder-every");
    let mut scene: serde_json::Value = example("two_spheres");
    scene["duration"] = serde_json::json!(1e-5);
    for (k, ok) in [(0, false), (5, true)] {
        scene["reorder_every"] = serde_json::json!(k);
        let f = dir.join(format!("scene-{k}.json"));
        std::fs::write(&f, scene.to_string()).unwrap();
        let o = Command::new(bin())
            .arg("scene")
            .arg(&f)
            .arg("--out")
            .arg(dir.join(format!("out-{k}")))
            .arg("--quiet")
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.success(), ok, "reorder_every {k}: {err}");
        if !ok {
            assert!(err.contains("reorder_every"), "{err}");
        }
    }
}

#[test]
fn unstable_scene_fails_with_named_check_and_no_trajectory() {
    let dir = tmpdir("unstable");
    let mut scene: serde_json::Value = example("two_spheres");
    // 5x the Rayleigh step, explicitly overridden: the head-on impact overlaps far too deep.
    scene["dt"] = serde_json::json!(6.5e-5);
    scene["dt_override"] = serde_json::json!(true);
    scene["duration"] = serde_json::json!(1e-2);
    let f = dir.join("scene.json");
    std::fs::write(&f, scene.to_string()).unwrap();
    let o = Command::new(bin())
        .arg("scene")
        .arg(&f)
        .arg("--out")
        .arg(&dir)
        .arg("--quiet")
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["status"], "failed");
    let fail = &s["stability"]["failure"];
    assert!(
        fail["check"].is_string() && fail["step"].as_u64().unwrap() > 0,
        "{fail}"
    );
    assert!(fail["suggested_dt"].as_f64().unwrap() < 6.5e-5);
    assert!(!dir.join("trajectory.csv").exists());
    assert!(dir.join("trajectory.failed.csv").exists());
}

#[test]
fn mesh_scene_runs_and_loads_its_stl() {
    let dir = tmpdir("mesh");
    let mut scene: serde_json::Value = example("hopper_on_mesh");
    scene["duration"] = serde_json::json!(0.02);
    // Keep the STL path relative to the examples folder.
    let f = repo().join("examples/scenes/.cli_test_mesh.json");
    std::fs::write(&f, scene.to_string()).unwrap();
    let o = Command::new(bin())
        .arg("scene")
        .arg(&f)
        .arg("--out")
        .arg(&dir)
        .arg("--quiet")
        .output()
        .unwrap();
    let _ = std::fs::remove_file(&f);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["particles"], 400);
    assert_eq!(s["walls"][0]["name"], "floor");
}

#[test]
fn bench_reports_throughput_as_json() {
    let o = Command::new(bin())
        .args([
            "bench",
            "--case",
            "lattice",
            "--particles",
            "2000",
            "--steps",
            "50",
            "--threads",
            "1",
            "--json",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let run = &s["runs"][0];
    assert_eq!(run["threads"], 1);
    assert!(run["particle_steps_per_second"].as_f64().unwrap() > 0.0);
    let cpp = run["contacts_per_particle"].as_f64().unwrap();
    assert!(cpp > 4.0 && cpp < 7.0, "lattice coordination {cpp}");
}

#[test]
fn stability_map_writes_its_table_and_chart_and_names_bad_flags() {
    let dir = tmpdir("stability");
    let o = Command::new(bin())
        .args([
            "stability",
            "--fractions",
            "2.0,0.2",
            "--duration-s",
            "0.03",
            "--threads",
            "1",
            "--out",
        ])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let csv = std::fs::read_to_string(dir.join("stability.csv")).unwrap();
    let rows: Vec<Vec<&str>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    assert_eq!(rows.len(), 4, "two models × two steps: {csv}");
    for r in &rows {
        // The smallest step is each model's reference; twice the Rayleigh step is stopped.
        let verdict = r[12];
        match r[1] {
            "0.2" => assert_eq!(verdict, "accurate", "{csv}"),
            "2" => assert_eq!((r[4], verdict), ("false", "caught"), "{csv}"),
            f => panic!("unexpected fraction {f}: {csv}"),
        }
    }
    let svg = std::fs::read_to_string(dir.join("stability.svg")).unwrap();
    assert!(svg.starts_with("<svg") && svg.contains("stopped by the guard"));
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("stability.json")).unwrap())
            .unwrap();
    assert_eq!(j["references"].as_array().unwrap().len(), 2, "{j}");
    let o = Command::new(bin())
        .args(["stability", "--fractions", "0.2,fast"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--fractions"));
    let _ = std::fs::remove_dir_all(&dir);
}

/// A `quick` design shortened to `ms` milliseconds, written to `dir/design.json`.
fn short_quick(dir: &Path, name: &str, ms: f64) -> PathBuf {
    let out = Command::new(bin())
        .args(["presets", "quick"])
        .output()
        .unwrap();
    assert!(out.status.success());
    let mut d: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    d["name"] = serde_json::json!(name);
    d["run"]["duration_s"] = serde_json::json!(ms * 1e-3);
    d["run"]["sample_interval_s"] = serde_json::json!(2.5e-4);
    let f = dir.join(format!("{name}.json"));
    std::fs::write(&f, serde_json::to_string_pretty(&d).unwrap()).unwrap();
    f
}

/// `sealdem run` writes every job file of spec §3 and, on request, STL parts that parse.
#[test]
fn seal_run_writes_the_job_files_and_stl_parts() {
    let dir = tmpdir("seal-run");
    let design = short_quick(&dir, "quick-2ms", 2.0);
    let job = dir.join("job");
    let stl = dir.join("stl");
    let out = Command::new(bin())
        .arg("run")
        .arg(&design)
        .arg("--out")
        .arg(&job)
        .arg("--export-stl")
        .arg(&stl)
        .args(["--threads", "2"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    // What it says while it runs: the scene, the approximations, the outcome.
    assert!(err.contains("grains") && err.contains("sector"), "{err}");
    assert!(err.contains("quick-2ms: done"), "{err}");
    // Progress, as plain lines when stderr is not a terminal: simulated time, rate, ETA.
    let progress: Vec<&str> = err.lines().filter(|l| l.contains("steps/s")).collect();
    assert!(progress.len() >= 5, "{err}");
    assert!(
        progress
            .iter()
            .all(|l| l.contains("ETA") && l.contains("t = ")),
        "{err}"
    );
    assert!(
        progress.last().unwrap().trim_start().starts_with("100 %"),
        "{err}"
    );
    // design.json: the full design as run, defaults filled in.
    let as_run: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(job.join("design.json")).unwrap()).unwrap();
    assert_eq!(as_run["name"], "quick-2ms");
    assert!(as_run["regolith"]["shear_modulus_pa"].is_number());
    // series.csv: the header of spec §3, then one row per sample, the counts closing.
    let series = std::fs::read_to_string(job.join("series.csv")).unwrap();
    let mut lines = series.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(
        &header[..5],
        [
            "t_s",
            "leakage_g",
            "gap_mass_g",
            "torque_Nm",
            "axial_force_N"
        ]
    );
    let col = |n: &str| header.iter().position(|h| *h == n).unwrap();
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|f| f.parse().unwrap()).collect())
        .collect();
    assert!(rows.len() >= 9, "{} rows", rows.len());
    for r in &rows {
        assert_eq!(
            r[col("fed")],
            r[col("in_gap")]
                + r[col("leaked")]
                + r[col("discharged")]
                + r[col("in_feed")]
                + r[col("crushed")]
        );
        // Grain crushing is off by default.
        assert_eq!(r[col("crushed")], 0.0);
    }
    assert!((rows.last().unwrap()[0] - 2e-3).abs() < 1e-5);
    // The turning bit feels a resisting torque once grains touch it.
    assert!(rows.last().unwrap()[col("torque_Nm")] > 0.0);
    // summary.json: the keys of spec §3, trusted numbers for a run that is done.
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(job.join("summary.json")).unwrap()).unwrap();
    for k in [
        "status",
        "leakage_g",
        "leakage_rate_g_per_s",
        "mean_torque_Nm",
        "peak_torque_Nm",
        "mean_axial_force_N",
        "peak_axial_force_N",
        "particles",
        "steps",
        "dt",
        "wall_seconds",
        "particle_steps_per_second",
        "stability",
    ] {
        assert!(!s[k].is_null(), "summary.json lacks {k}: {s:#}");
    }
    assert_eq!(s["status"], "done");
    assert_eq!(s["stability"]["status"], "ok", "{:#}", s["stability"]);
    assert!(s["peak_torque_Nm"].as_f64().unwrap() >= s["mean_torque_Nm"].as_f64().unwrap());
    // Nothing crushed without run.crush_grains, and the summary says so.
    assert_eq!(s["crushed_grains"], 0, "{s:#}");
    assert_eq!(s["crushed_mass_g"], 0.0, "{s:#}");
    assert_eq!(s["stability"]["crushed_grains"], 0, "{s:#}");
    assert_eq!(
        s["crushed_where"],
        serde_json::json!({"feed": 0, "entrance": 0, "seal": 0})
    );
    // Velocity maps, as CSV and as pictures.
    for f in ["velocity_theta_z", "velocity_r_z"] {
        let csv = std::fs::read_to_string(job.join(format!("{f}.csv"))).unwrap();
        assert!(csv.lines().count() > 1, "{f}.csv is empty");
        let svg = std::fs::read_to_string(job.join(format!("{f}.svg"))).unwrap();
        assert!(svg.starts_with("<svg") && svg.contains("</svg>"), "{f}.svg");
    }
    // No temporary file is left for a reader to mistake for a result.
    for e in std::fs::read_dir(&job).unwrap() {
        let name = e.unwrap().file_name().into_string().unwrap();
        assert!(
            !name.ends_with(".part") && !name.ends_with(".tmp"),
            "{name}"
        );
    }
    // STL parts: each parses and holds a closed-ish, non-empty surface inside the seal.
    let mut parts = Vec::new();
    for e in std::fs::read_dir(&stl).unwrap() {
        let p = e.unwrap().path();
        let tris = sealdem_sim::geometry::stl::parse_stl(&std::fs::read(&p).unwrap())
            .unwrap_or_else(|e| panic!("{}: {e}", p.display()));
        assert!(
            tris.len() > 100,
            "{}: {} triangles",
            p.display(),
            tris.len()
        );
        let r_max = tris
            .iter()
            .flatten()
            .map(|v| (v.x * v.x + v.y * v.y).sqrt())
            .fold(0.0, f64::max);
        assert!(r_max < 0.02, "{}: r up to {r_max} m", p.display());
        parts.push(p.file_stem().unwrap().to_string_lossy().to_string());
    }
    parts.sort();
    assert!(parts.iter().any(|p| p.contains("bit")), "{parts:?}");
    assert!(parts.iter().any(|p| p.contains("sheath")), "{parts:?}");
}

/// `sealdem analytic` evaluates Eq. 1–4: the discharge capacity scales with tan β, a smooth
/// sheath discharges nothing, and the given inflow is what a smooth sheath leaks.
#[test]
fn analytic_estimate_follows_eq_4() {
    let est = |preset: &str, extra: &[&str]| -> serde_json::Value {
        let out = Command::new(bin())
            .args(["analytic", "--preset", preset, "--json", "--eta", "100"])
            .args(extra)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        serde_json::from_slice(&out.stdout).unwrap()
    };
    let g7 = est("G7", &["--inflow-g-per-s", "0.01"]);
    let g9 = est("G9", &["--inflow-g-per-s", "0.01"]);
    let cap = |v: &serde_json::Value| {
        v["estimate"]["discharge_capacity_g_per_s"]
            .as_f64()
            .unwrap()
    };
    assert!(cap(&g7) > 0.0);
    let ratio = 14f64.to_radians().tan() / 10f64.to_radians().tan();
    assert!((cap(&g9) / cap(&g7) - ratio).abs() < 1e-9);
    let g5 = est("G5", &["--inflow-g-per-s", "0.25"]);
    assert_eq!(cap(&g5), 0.0);
    assert_eq!(
        g5["estimate"]["leakage_rate_g_per_s"].as_f64().unwrap(),
        0.25
    );
    assert_eq!(g7["estimate"]["eta_kg_s_per_m3"].as_f64().unwrap(), 100.0);
    assert_eq!(g7["eta_source"], "--eta");
    // Without η there is no estimate, and the message says where η comes from.
    let out = Command::new(bin())
        .args(["analytic", "--preset", "G7"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("sealdem calibrate"));
    // Bad input names the flag.
    let out = Command::new(bin())
        .args([
            "analytic",
            "--preset",
            "G7",
            "--eta",
            "1",
            "--inflow-g-per-s=-1",
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--inflow-g-per-s must be"));
}

/// `sealdem compare` puts finished jobs side by side and refuses an unfinished one.
#[test]
fn compare_tables_and_charts_two_jobs() {
    let dir = tmpdir("compare");
    let mut jobs = Vec::new();
    // One job from a design file, one from the preset with --set overrides.
    let design = short_quick(&dir, "quick-a", 1.0);
    // Job a starts with grains in the gap (2,710 per sector in its lowest 0.1 mm), so that
    // the sealed-section rows of --from-s below have grains to count.
    let mut a: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&design).unwrap()).unwrap();
    a["feed"]["prefill_gap_mm"] = serde_json::json!(0.1);
    std::fs::write(&design, a.to_string()).unwrap();
    let sets = [
        "name=quick-b",
        "run.duration_s=0.0015",
        "run.sample_interval_s=2.5e-4",
    ];
    for (name, args) in [
        ("quick-a", vec![design.to_string_lossy().to_string()]),
        (
            "quick-b",
            ["--preset", "quick"]
                .iter()
                .map(|s| s.to_string())
                .chain(
                    sets.iter()
                        .flat_map(|s| ["--set".to_string(), s.to_string()]),
                )
                .collect(),
        ),
    ] {
        let job = dir.join(name);
        let out = Command::new(bin())
            .arg("run")
            .args(&args)
            .arg("--out")
            .arg(&job)
            .args(["--threads", "2", "--quiet"])
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        jobs.push(job);
    }
    let b: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(jobs[1].join("design.json")).unwrap())
            .unwrap();
    assert_eq!(b["name"], "quick-b");
    assert_eq!(b["run"]["duration_s"], 0.0015);
    // A mistyped --set path or a bad value is refused, naming it.
    for (set, says) in [
        ("run.durration_s=1", "design.run.durration_s"),
        ("run.duration_s=-1", "run.duration_s"),
        ("run.duration_s", "PATH=VALUE"),
    ] {
        let out = Command::new(bin())
            .args(["run", "--preset", "quick", "--set", set])
            .arg("--out")
            .arg(dir.join("refused"))
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2), "--set {set}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(says), "--set {set}: {err}");
    }
    assert!(!dir.join("refused").exists(), "a refused run wrote files");
    // `sealdem compare` on the two jobs with `extra` arguments: its table, once it succeeded.
    let compare = |extra: &[&str]| {
        let out = Command::new(bin())
            .arg("compare")
            .args(&jobs)
            .args(extra)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "compare {extra:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        String::from_utf8_lossy(&out.stdout).into_owned()
    };
    let charts = dir.join("charts");
    let table = compare(&["--out", charts.to_str().unwrap()]);
    assert!(table.contains("| | quick-a | quick-b |"), "{table}");
    assert!(table.contains("final gap mass"), "{table}");
    for f in [
        "gap_mass.svg",
        "leakage.svg",
        "torque.svg",
        "axial_force.svg",
        "seal_vz.svg",
        "seal_height.svg",
        "compare.md",
    ] {
        assert!(charts.join(f).exists(), "{f} missing");
    }
    let svg = std::fs::read_to_string(charts.join("gap_mass.svg")).unwrap();
    assert!(
        svg.contains("quick-a") && svg.contains("quick-b"),
        "legend lacks a job"
    );
    // --from-s adds the stretch from that time on: the sealed section's grains on the full
    // ring at its first and last sample and their grain-weighted mean v_z, checked here
    // against job a's own series.csv; a time past the run's end is refused, naming the flag.
    let from = 0.0007;
    let table = compare(&["--from-s", &from.to_string()]);
    let text = std::fs::read_to_string(jobs[0].join("series.csv")).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let rows: Vec<Vec<f64>> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|f| f.parse().unwrap()).collect())
        .filter(|r: &Vec<f64>| r[col("t_s")] >= from)
        .collect();
    assert!(rows.len() >= 2, "too few samples after {from} s");
    assert!(
        rows[0][col("in_seal")] > 0.0,
        "job a has no grains in the sealed section"
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(jobs[0].join("summary.json")).unwrap())
            .unwrap();
    let sectors = summary["sectors"].as_f64().unwrap();
    // The summary's radial bands split its sealed-section mean: shares that sum to one,
    // and share-weighted band means that give `seal_mean_vz_m_s` back.
    let band = |b: &str, k: &str| summary[format!("seal_{b}_{k}")].as_f64().unwrap();
    let shares: f64 = ["grooves", "clearance", "texture"]
        .iter()
        .map(|b| band(b, "share"))
        .sum();
    assert!((shares - 1.0).abs() < 1e-12, "band shares sum to {shares}");
    let split: f64 = ["grooves", "clearance", "texture"]
        .iter()
        .map(|b| band(b, "share") * band(b, "mean_vz_m_s"))
        .sum();
    let whole = summary["seal_mean_vz_m_s"].as_f64().unwrap();
    assert!(
        (split - whole).abs() <= 1e-9 * whole.abs().max(1e-12),
        "bands give {split}, the summary {whole}"
    );
    let (n0, n1) = (
        rows[0][col("in_seal")] * sectors,
        rows[rows.len() - 1][col("in_seal")] * sectors,
    );
    let w: f64 = rows.iter().map(|r| r[col("in_seal")]).sum();
    let vz = if w > 0.0 {
        rows.iter()
            .map(|r| r[col("in_seal")] * r[col("seal_mean_vz_m_s")])
            .sum::<f64>()
            / w
    } else {
        0.0
    };
    let line = |label: &str| {
        table
            .lines()
            .find(|l| l.starts_with(&format!("| {label}")))
            .unwrap_or_else(|| panic!("no row {label}: {table}"))
            .to_string()
    };
    let grains = line("from: grains in the sealed section");
    assert!(
        grains.contains(&format!("| {n0:.0} → {n1:.0}")),
        "{grains} (want {n0:.0} → {n1:.0})"
    );
    let vz_row = line("from: sealed-section mean v_z");
    assert!(
        vz_row.contains(&format!("| {vz:.4e} |")),
        "{vz_row} (want {vz:.4e})"
    );
    // The section's summed grain height on the full ring, at the stretch's ends.
    let h = |r: &Vec<f64>| r[col("in_seal")] * r[col("seal_mean_height_m")] * sectors;
    let (h0, h1) = (h(&rows[0]), h(&rows[rows.len() - 1]));
    assert!(h0 > 0.0, "job a's sealed section has no height");
    let h_row = line("from: summed grain height in the sealed section");
    assert!(
        h_row.contains(&format!("| {h0:.4e} → {h1:.4e} (")),
        "{h_row} (want {h0:.4e} → {h1:.4e})"
    );
    // The radial bands over the same stretch: their shares sum to the sealed section's
    // grain-samples, and the grooves' row is job a's own grain-weighted mean.
    let band_n: Vec<f64> = ["grooves", "clearance", "texture"]
        .iter()
        .map(|b| rows.iter().map(|r| r[col(&format!("seal_in_{b}"))]).sum())
        .collect();
    assert_eq!(
        band_n.iter().sum::<f64>(),
        w,
        "the bands do not sum to in_seal"
    );
    assert!(
        band_n[0] > 0.0,
        "job a's prefill left no grain in its grooves"
    );
    let g_vz = rows
        .iter()
        .map(|r| r[col("seal_in_grooves")] * r[col("seal_grooves_vz_m_s")])
        .sum::<f64>()
        / band_n[0];
    let g_row = line("from: sealed section, below the rib tops (grooves)");
    assert!(
        g_row.contains(&format!("| {:.1} %, {g_vz:.4e} |", 100.0 * band_n[0] / w)),
        "{g_row} (want {:.1} %, {g_vz:.4e})",
        100.0 * band_n[0] / w
    );
    let out = Command::new(bin())
        .arg("compare")
        .args(&jobs)
        .args(["--from-s", "1"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("--from-s 1 leaves fewer than two samples")
    );
    // A job that is not done is refused, naming the folder.
    let broken = dir.join("broken");
    std::fs::create_dir_all(&broken).unwrap();
    std::fs::write(broken.join("summary.json"), r#"{"status":"failed"}"#).unwrap();
    let out = Command::new(bin())
        .arg("compare")
        .arg(&jobs[0])
        .arg(&broken)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("broken"));
}

/// A finished job folder made by hand: the design of `preset` with `sets` applied (through
/// `sealdem run --set` is not needed: the JSON is edited), and a series whose gap mass grows
/// at `rate_g_s` from t = 0 to `t_end`.
fn synthetic_job(
    dir: &Path,
    name: &str,
    preset: &str,
    helix: Option<f64>,
    rate_g_s: f64,
) -> PathBuf {
    let out = Command::new(bin())
        .args(["presets", preset])
        .output()
        .unwrap();
    assert!(out.status.success());
    let mut d: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    d["name"] = serde_json::json!(name);
    if let Some(h) = helix {
        d["sheath"]["surface"]["helix_angle_deg"] = serde_json::json!(h);
    }
    let job = dir.join(name);
    std::fs::create_dir_all(&job).unwrap();
    std::fs::write(job.join("design.json"), d.to_string()).unwrap();
    let mut csv = String::from("t_s,leakage_g,gap_mass_g,torque_Nm,axial_force_N\n");
    for k in 0..=20 {
        let t = k as f64 * 1e-3;
        // Half the net inflow leaks, half stays in the gap; a start-up bump before t = 10 ms
        // that the second-half slope must ignore.
        let bump = if k < 10 { 1e-4 * (k as f64) } else { 0.0 };
        csv.push_str(&format!(
            "{t:e},{:e},{:e},1e-6,1e-3\n",
            0.5 * rate_g_s * t,
            0.5 * rate_g_s * t + bump
        ));
    }
    std::fs::write(job.join("series.csv"), csv).unwrap();
    std::fs::write(
        job.join("summary.json"),
        r#"{"status":"done","wall_seconds":1.0,"threads":1}"#,
    )
    .unwrap();
    job
}

/// `sealdem calibrate` fits η of Eq. 4 on a smooth/spiral pair and predicts the held-out
/// run; `sealdem analytic --calibration` then uses it. With rates that follow Eq. 4
/// exactly, the held-out prediction is exact; the fitted η reproduces the spiral's rate.
#[test]
fn calibrate_fits_eta_and_predicts_the_held_out_run() {
    let dir = tmpdir("calibrate");
    // Spiral 10° net inflow 0.6 g/s, smooth 1.0 g/s: the spiral returns 0.4 g/s, which is
    // η A ω² R tan 10°. At 14° Eq. 4 returns 0.4 tan 14° / tan 10° g/s.
    let returned_14 = 0.4 * 14f64.to_radians().tan() / 10f64.to_radians().tan();
    let smooth = synthetic_job(&dir, "twin-smooth", "paper-sim-smooth", None, 1.0);
    let spiral = synthetic_job(&dir, "twin-spiral", "paper-sim-spiral", Some(10.0), 0.6);
    let held = synthetic_job(
        &dir,
        "held-14",
        "paper-sim-spiral",
        Some(14.0),
        1.0 - returned_14,
    );
    let cal = dir.join("calibration.json");
    let out = Command::new(bin())
        .args(["calibrate", "--smooth"])
        .arg(&smooth)
        .arg("--spiral")
        .arg(&spiral)
        .arg("--held-out")
        .arg(&held)
        .arg("--out")
        .arg(&cal)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let c: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&cal).unwrap()).unwrap();
    let rel = |a: f64, b: f64| (a - b).abs() / b.abs();
    assert!(
        rel(c["inflow_g_per_s"].as_f64().unwrap(), 1.0) < 1e-6,
        "{c:#}"
    );
    assert!(rel(c["spiral"]["net_inflow_g_per_s"].as_f64().unwrap(), 0.6) < 1e-6);
    assert!(
        c["held_out_relative_error"].as_f64().unwrap().abs() < 1e-6,
        "{c:#}"
    );
    // η itself: 0.4 g/s over A ω² R tan β of the spiral design.
    let e = Command::new(bin())
        .args([
            "analytic",
            "--preset",
            "paper-sim-spiral",
            "--json",
            "--calibration",
        ])
        .arg(&cal)
        .output()
        .unwrap();
    assert!(e.status.success(), "{}", String::from_utf8_lossy(&e.stderr));
    let e: serde_json::Value = serde_json::from_slice(&e.stdout).unwrap();
    assert!(
        rel(
            e["estimate"]["discharge_capacity_g_per_s"]
                .as_f64()
                .unwrap(),
            0.4
        ) < 1e-6,
        "{e:#}"
    );
    assert!(
        rel(e["estimate"]["leakage_rate_g_per_s"].as_f64().unwrap(), 0.6) < 1e-6,
        "{e:#}"
    );
    // A pair the wrong way round is refused, naming the folder.
    let out = Command::new(bin())
        .args(["calibrate", "--smooth"])
        .arg(&spiral)
        .arg("--spiral")
        .arg(&smooth)
        .arg("--held-out")
        .arg(&held)
        .arg("--out")
        .arg(dir.join("bad.json"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("twin-spiral"));
}

#[test]
fn a_study_judges_each_reduction_against_its_reference_and_reuses_finished_runs() {
    let dir = tmpdir("study");
    let study = |only: &str| {
        Command::new(bin())
            .args(["study", "--threads", "1", "--only", only])
            .args([
                "--set",
                "run.duration_s=0.0002",
                "--set",
                "run.sample_interval_s=0.0001",
            ])
            .arg("--out")
            .arg(&dir)
            .output()
            .unwrap()
    };
    let o = study("presets");
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let csv = std::fs::read_to_string(dir.join("study.csv")).unwrap();
    let rows: Vec<Vec<&str>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let names: Vec<&str> = rows.iter().map(|r| r[0]).collect();
    assert_eq!(
        names,
        ["reference", "reference-seed-2", "presets-default"],
        "{csv}"
    );
    // The reference is the unsoftened regolith at 10 % of Rayleigh; the presets' defaults
    // soften it 20 times and take twice the fraction: a step about 9 times longer.
    let dt = |r: &Vec<&str>| r[col("dt_s")].parse::<f64>().unwrap();
    let ratio = dt(&rows[2]) / dt(&rows[0]);
    assert!(
        (ratio - 2.0 * 20f64.sqrt()).abs() < 0.05,
        "dt ratio {ratio}"
    );
    // Each run is a job folder with its own summary; the reference's error is not defined.
    for n in names {
        let s: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(dir.join("runs").join(n).join("summary.json")).unwrap(),
        )
        .unwrap();
        assert_eq!(s["status"], "done", "{n}: {s}");
    }
    assert_eq!(
        rows[0][col("error")],
        "",
        "the reference has no error against itself"
    );
    let svg = std::fs::read_to_string(dir.join("study.svg")).unwrap();
    assert!(
        svg.starts_with("<svg") && svg.contains("reference"),
        "{svg:.200}"
    );
    // Run again: nothing is run twice.
    let o = study("presets");
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success());
    assert_eq!(stdout.matches("(reused)").count(), 3, "{stdout}");
}
