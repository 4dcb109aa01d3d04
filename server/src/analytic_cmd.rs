//! `sealdem analytic` (the paper's Eq. 1–4 for a design, η from a calibration),
//! `sealdem calibrate` (η from finished DEM job folders, with a held-out check) and
//! `sealdem compare` (finished jobs side by side: a table and overlaid charts).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use sealdem_sim::measure::seal::Sample;
use sealdem_sim::scene::seal::Design;
use sealdem_sim::scene::seal::analytic::{self, Calibration, CalibrationRun};
use sealdem_sim::verify::{Curve, Series};

use crate::run_cmd::load_design;
use crate::scene_cmd::write_atomic;

/// A finished job folder: its design, its series by column, its summary.
pub struct Job {
    pub dir: PathBuf,
    pub design: Design,
    pub columns: BTreeMap<String, Vec<f64>>,
    pub summary: serde_json::Value,
}

impl Job {
    /// Reads `design.json`, `series.csv` and `summary.json` of a finished (`done`) job.
    pub fn read(dir: &Path) -> anyhow::Result<Job> {
        let read = |f: &str| {
            std::fs::read_to_string(dir.join(f))
                .with_context(|| format!("{}: cannot read {f}", dir.display()))
        };
        let summary: serde_json::Value = serde_json::from_str(&read("summary.json")?)
            .with_context(|| format!("{}: summary.json is not JSON", dir.display()))?;
        if summary["status"] != "done" {
            bail!(
                "{}: the job's status is {}, not done: its numbers are not to be trusted",
                dir.display(),
                summary["status"]
            );
        }
        let design = Design::from_json(&read("design.json")?)
            .map_err(|e| anyhow::anyhow!("{}: design.json: {e}", dir.display()))?;
        let text = read("series.csv")?;
        let mut lines = text.lines();
        let header: Vec<String> = lines
            .next()
            .with_context(|| format!("{}: series.csv is empty", dir.display()))?
            .split(',')
            .map(str::to_string)
            .collect();
        let mut columns: BTreeMap<String, Vec<f64>> =
            header.iter().map(|h| (h.clone(), Vec::new())).collect();
        for (k, line) in lines.enumerate() {
            let fields: Vec<&str> = line.split(',').collect();
            if fields.len() != header.len() {
                bail!(
                    "{}: series.csv line {} has {} fields, the header {}",
                    dir.display(),
                    k + 2,
                    fields.len(),
                    header.len()
                );
            }
            for (h, f) in header.iter().zip(fields) {
                let v: f64 = f.parse().with_context(|| {
                    format!("{}: series.csv line {}: {h} = {f:?}", dir.display(), k + 2)
                })?;
                columns.get_mut(h).expect("header column").push(v);
            }
        }
        Ok(Job {
            dir: dir.to_path_buf(),
            design,
            columns,
            summary,
        })
    }

    pub fn column(&self, name: &str) -> anyhow::Result<&[f64]> {
        self.columns
            .get(name)
            .map(|v| v.as_slice())
            .with_context(|| format!("{}: series.csv has no column {name}", self.dir.display()))
    }

    /// φ_net = d(gap mass + leakage)/dt over the second half of the run, g/s.
    pub fn net_inflow(&self) -> anyhow::Result<f64> {
        let t = self.column("t_s")?;
        let gap = self.column("gap_mass_g")?;
        let leak = self.column("leakage_g")?;
        let y: Vec<f64> = gap.iter().zip(leak).map(|(a, b)| a + b).collect();
        Ok(analytic::second_half_slope(t, &y))
    }

    /// The sealed section's grains by radial band (series columns `seal_in_grooves` …, in
    /// the order of `Sample::SEAL_BANDS`) over the samples from index `first` on: each band's share of
    /// the grain-samples and its count-weighted mean axial velocity relative to the sheath
    /// (m/s). `None` for a series written before the bands were measured.
    pub fn bands(&self, first: usize) -> Option<[(f64, f64); 3]> {
        let mut n = [0.0f64; 3];
        let mut s = [0.0f64; 3];
        for (b, name) in Sample::SEAL_BANDS.iter().enumerate() {
            let count = self.column(&format!("seal_in_{name}")).ok()?;
            let vz = self.column(&format!("seal_{name}_vz_m_s")).ok()?;
            for (c, v) in count.iter().zip(vz).skip(first) {
                n[b] += c;
                s[b] += c * v;
            }
        }
        let total: f64 = n.iter().sum();
        Some(std::array::from_fn(|b| {
            let share = if total > 0.0 { n[b] / total } else { 0.0 };
            let mean = if n[b] > 0.0 { s[b] / n[b] } else { 0.0 };
            (share, mean)
        }))
    }

    /// The sealed section from `from_s` to the end of the run: its grains on the full ring
    /// at the first sample at or after `from_s` and at the last, and their mean axial and
    /// circumferential velocity over those samples (each sample weighted by its grain
    /// count, as the summary's run means are).
    pub fn window(&self, from_s: f64) -> anyhow::Result<Window> {
        let t = self.column("t_s")?;
        let n = self.column("in_seal")?;
        let vz = self.column("seal_mean_vz_m_s")?;
        let vt = self.column("seal_mean_vtheta_m_s")?;
        let gap = self.column("gap_mass_g")?;
        let first = t
            .iter()
            .position(|&x| x >= from_s)
            .filter(|&k| k + 1 < t.len());
        let Some(first) = first else {
            bail!(
                "{}: --from-s {from_s} leaves fewer than two samples (the run ends at {} s)",
                self.dir.display(),
                t.last().copied().unwrap_or(0.0)
            );
        };
        let last = t.len() - 1;
        let sectors = self.summary["sectors"].as_f64().unwrap_or(1.0);
        let weight: f64 = n[first..].iter().sum();
        let mean = |v: &[f64]| {
            if weight > 0.0 {
                v[first..]
                    .iter()
                    .zip(&n[first..])
                    .map(|(a, w)| a * w)
                    .sum::<f64>()
                    / weight
            } else {
                0.0
            }
        };
        // The section's summed grain height on the full ring (m), where the series has it.
        let height = self.column("seal_mean_height_m").ok().map(|h| {
            let sum = |k: usize| n[k] * h[k] * sectors;
            (sum(first), sum(last))
        });
        Ok(Window {
            bands: self.bands(first),
            seal_height_sum_m: height,
            t0_s: t[first],
            t1_s: t[last],
            seal_grains: (n[first] * sectors, n[last] * sectors),
            seal_mean_vz: mean(vz),
            seal_mean_vtheta: mean(vt),
            gap_mass_g: (gap[first], gap[last]),
        })
    }

    fn calibration_run(&self) -> anyhow::Result<CalibrationRun> {
        Ok(CalibrationRun {
            name: self.design.name.clone(),
            helix_angle_deg: analytic::helix_angle_deg(&self.design),
            duration_s: self.design.run.duration_s,
            net_inflow_g_per_s: self.net_inflow()?,
            final_gap_mass_g: *self.column("gap_mass_g")?.last().unwrap_or(&0.0),
            wall_seconds: self.summary["wall_seconds"].as_f64().unwrap_or(f64::NAN),
        })
    }
}

/// A stretch of a job's series, from `Job::window`.
pub struct Window {
    pub t0_s: f64,
    pub t1_s: f64,
    /// Grains in the sealed section on the full ring, at `t0_s` and `t1_s`.
    pub seal_grains: (f64, f64),
    pub seal_mean_vz: f64,
    pub seal_mean_vtheta: f64,
    /// Gap mass (full ring) at `t0_s` and `t1_s`.
    pub gap_mass_g: (f64, f64),
    /// The sealed section by radial band over the stretch (`Job::bands`).
    pub bands: Option<[(f64, f64); 3]>,
    /// The sealed section's summed grain height on the full ring (m) at `t0_s` and `t1_s`:
    /// it changes only by the grains' axial velocities (and by what leaks or is crushed),
    /// so its fall or rise is the sign of the stretch's mean v_z. `None` for a series
    /// written before the column was measured.
    pub seal_height_sum_m: Option<(f64, f64)>,
}

/// The table's labels of the sealed section's radial bands, in the order of
/// `Sample::SEAL_BANDS` (the series' column stems).
const BAND_LABELS: [&str; 3] = [
    "below the rib tops (grooves)",
    "rib tops or smooth sheath to bore",
    "in the bit's keyways or knurl",
];

/// " (+x.x %)", the change from `a` to `b`; empty when `a` is not positive.
fn change_pct(a: f64, b: f64) -> String {
    if a > 0.0 {
        format!(" ({:+.1} %)", 100.0 * (b - a) / a)
    } else {
        String::new()
    }
}

/// A band's table cell: its share of the grain-samples and its mean v_z.
fn band_cell(bands: &Option<[(f64, f64); 3]>, b: usize) -> String {
    match bands {
        Some(v) => format!("{:.1} %, {:.4e}", 100.0 * v[b].0, v[b].1),
        None => "—".into(),
    }
}

/// `sealdem analytic`.
pub fn analytic(
    file: Option<&Path>,
    preset: Option<&str>,
    calibration: Option<&Path>,
    eta: Option<f64>,
    inflow: Option<f64>,
    json: bool,
) -> anyhow::Result<i32> {
    let d = load_design(file, preset)?;
    let cal: Option<Calibration> = match calibration {
        Some(p) => {
            let text = std::fs::read_to_string(p)
                .with_context(|| format!("cannot read calibration {}", p.display()))?;
            Some(serde_json::from_str(&text).with_context(|| {
                format!(
                    "{}: not a calibration made by sealdem calibrate",
                    p.display()
                )
            })?)
        }
        None => None,
    };
    let (eta, source) = match (eta, &cal) {
        (Some(e), None) => (e, "--eta".to_string()),
        (None, Some(c)) => (
            c.eta_kg_s_per_m3,
            calibration.expect("given").display().to_string(),
        ),
        (Some(_), Some(_)) => bail!("give --eta or --calibration, not both"),
        (None, None) => bail!(
            "no η: give --calibration FILE (made by `sealdem calibrate` from DEM runs, see \
             scripts/reproduce-paper) or --eta KG_S_PER_M3"
        ),
    };
    if !(eta.is_finite() && eta >= 0.0) {
        bail!("--eta must be finite and not negative, got {eta}");
    }
    let Some(phi_a) = inflow.or(cal.as_ref().map(|c| c.inflow_g_per_s)) else {
        bail!("no φ_a: give --inflow-g-per-s (or a --calibration, whose smooth twin measured it)");
    };
    if !(phi_a.is_finite() && phi_a >= 0.0) {
        bail!("--inflow-g-per-s must be finite and not negative, got {phi_a}");
    }
    let e = analytic::estimate(&d, eta, phi_a);
    if json {
        println!(
            "{}",
            serde_json::to_string_pretty(&serde_json::json!({
                "design": d.name,
                "estimate": e,
                "eta_source": source,
                "calibration": cal.as_ref().map(|c| serde_json::json!({
                    "fitted_on": [c.smooth.name, c.spiral.name],
                    "held_out": c.held_out.name,
                    "held_out_relative_error": c.held_out_relative_error,
                    "held_out_discharge_relative_error": c.held_out_discharge_relative_error,
                })),
                "inflow_source": if inflow.is_some() { "--inflow-g-per-s" } else { "calibration (smooth twin's φ_a)" },
            }))?
        );
        return Ok(0);
    }
    println!("{}: the paper's Eq. 1–4", d.name);
    println!(
        "  bit: ω_b = {:.3} rad/s, R_b = {:.2} mm; helix β = {:.1}°; A = π(R_b² − R_g²) = {:.4e} m²",
        e.bit_angular_speed_rad_s,
        e.bit_radius_m * 1e3,
        e.helix_angle_deg,
        e.cross_section_m2
    );
    println!(
        "  Eq. 3  F_d / N = μ_p cos β = {:.4}",
        e.drive_force_per_normal_load
    );
    println!(
        "  Eq. 4  φ_e = η A ω_b² R_b tan β = {:.4e} g/s  (η = {:.4e} kg·s/m³)",
        e.discharge_capacity_g_per_s, e.eta_kg_s_per_m3
    );
    println!(
        "  Eq. 2  φ_l = max(φ_a − φ_e, 0) = {:.4e} g/s with φ_a = {:.4e} g/s{}; over {} s: {:.4e} g",
        e.leakage_rate_g_per_s,
        e.inflow_g_per_s,
        if inflow.is_some() {
            " (given)"
        } else {
            " (the calibration's smooth twin)"
        },
        d.run.duration_s,
        e.leakage_over_duration_g
    );
    if e.reserve_g_per_s > 0.0 {
        println!(
            "         the spiral can return {:.4e} g/s more than enters",
            e.reserve_g_per_s
        );
    }
    match &cal {
        Some(c) => println!(
            "  η from {source}: fitted on {} / {}; on the held-out {} it predicts φ_net within \
             {:+.0} % and the discharge within {:+.0} %",
            c.smooth.name,
            c.spiral.name,
            c.held_out.name,
            100.0 * c.held_out_relative_error,
            100.0 * c.held_out_discharge_relative_error
        ),
        None => println!("  η given on the command line (not calibrated here)"),
    }
    Ok(0)
}

/// `sealdem calibrate`: η from a smooth/spiral pair of finished jobs, checked on a held-out
/// spiral job; writes the calibration JSON.
pub fn calibrate(
    smooth: &Path,
    spiral: &Path,
    held_out: &Path,
    out: &Path,
    command: &str,
) -> anyhow::Result<i32> {
    let sm = Job::read(smooth)?;
    let sp = Job::read(spiral)?;
    let ho = Job::read(held_out)?;
    if analytic::helix_angle_deg(&sm.design) != 0.0 {
        bail!("{}: the smooth twin has ribs", smooth.display());
    }
    for j in [&sp, &ho] {
        if analytic::helix_angle_deg(&j.design) == 0.0 {
            bail!("{}: a spiral job without ribs", j.dir.display());
        }
    }
    let phi_a = sm.net_inflow()?;
    let eta = analytic::fit_eta(&sp.design, phi_a, sp.net_inflow()?);
    let predicted = analytic::predict_net(&ho.design, eta, phi_a);
    let measured = ho.net_inflow()?;
    let machine = format!(
        "{} ({} threads): {}",
        std::env::consts::ARCH,
        sm.summary["threads"],
        std::fs::read_to_string("/proc/cpuinfo")
            .ok()
            .and_then(|s| {
                s.lines()
                    .find(|l| l.starts_with("model name"))
                    .map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string())
            })
            .unwrap_or_default()
    );
    let cal = Calibration {
        eta_kg_s_per_m3: eta,
        inflow_g_per_s: phi_a,
        command: command.to_string(),
        machine,
        smooth: sm.calibration_run()?,
        spiral: sp.calibration_run()?,
        held_out: ho.calibration_run()?,
        held_out_predicted_net_inflow_g_per_s: predicted,
        held_out_relative_error: (predicted - measured) / measured.abs().max(1e-300),
        held_out_predicted_discharge_g_per_s: phi_a - predicted,
        held_out_measured_discharge_g_per_s: phi_a - measured,
        held_out_discharge_relative_error: ((phi_a - predicted) - (phi_a - measured))
            / (phi_a - measured).abs().max(1e-300),
    };
    write_atomic(out, serde_json::to_string_pretty(&cal)?.as_bytes())?;
    println!(
        "η = {:.4e} kg·s/m³ from φ_net {:.4e} g/s (smooth) and {:.4e} g/s (spiral β = {}°); \
         held out ({}, β = {}°): predicted {:.4e} g/s, measured {:.4e} g/s ({:+.0} %)",
        eta,
        phi_a,
        cal.spiral.net_inflow_g_per_s,
        cal.spiral.helix_angle_deg,
        cal.held_out.name,
        cal.held_out.helix_angle_deg,
        predicted,
        measured,
        100.0 * cal.held_out_relative_error
    );
    println!(
        "held-out discharge φ_e = φ_a − φ_net: Eq. 4 predicts {:.4e} g/s, the DEM measured {:.4e} g/s ({:+.0} %)",
        cal.held_out_predicted_discharge_g_per_s,
        cal.held_out_measured_discharge_g_per_s,
        100.0 * cal.held_out_discharge_relative_error
    );
    println!("wrote {}", out.display());
    Ok(0)
}

/// The columns `compare` overlays: (column, chart file stem, title, y label, scale).
const COMPARED: [(&str, &str, &str, &str, f64); 6] = [
    (
        "gap_mass_g",
        "gap_mass",
        "Mass in the gap",
        "gap mass (mg)",
        1e3,
    ),
    (
        "leakage_g",
        "leakage",
        "Cumulative leakage",
        "leakage (mg)",
        1e3,
    ),
    (
        "torque_Nm",
        "torque",
        "Drive torque on the bit",
        "torque (mN·m)",
        1e3,
    ),
    (
        "axial_force_N",
        "axial_force",
        "Axial force on the sheath",
        "axial force (mN)",
        1e3,
    ),
    (
        "seal_mean_vz_m_s",
        "seal_vz",
        "Mean axial velocity of the grains in the sealed section (sheath frame)",
        "mean v_z (mm/s)",
        1e3,
    ),
    (
        "seal_mean_height_m",
        "seal_height",
        "Mean height of the grains in the sealed section above its bottom (sheath frame)",
        "mean height (mm)",
        1e3,
    ),
];

/// Column and legend labels for `compare`: each job's design name, and where names repeat,
/// what tells those jobs apart: the seed if theirs differ, else the folder as given, else
/// the position on the command line.
fn job_labels(jobs: &[(&str, u64, &Path)]) -> Vec<String> {
    jobs.iter()
        .enumerate()
        .map(|(k, &(name, seed, dir))| {
            let group: Vec<_> = jobs.iter().filter(|j| j.0 == name).collect();
            let alone = |same: &dyn Fn(&&(&str, u64, &Path)) -> bool| {
                group.iter().filter(|j| same(j)).count() == 1
            };
            if group.len() == 1 {
                name.to_string()
            } else if alone(&|j| j.1 == seed) {
                format!("{name} (seed {seed})")
            } else if alone(&|j| j.2 == dir) {
                format!("{name} ({})", dir.display())
            } else {
                format!("{name} (#{})", k + 1)
            }
        })
        .collect()
}

/// `sealdem compare`: finished jobs side by side (a Markdown table on stdout, overlaid SVG
/// charts in `out`).
/// With `from_s`, adds rows for the stretch from that time to the end (`Job::window`):
/// what a run's means hide when a start-up transient dominates them.
pub fn compare(dirs: &[PathBuf], out: Option<&Path>, from_s: Option<f64>) -> anyhow::Result<i32> {
    if dirs.len() < 2 {
        bail!("give at least two job folders");
    }
    let jobs: Vec<Job> = dirs
        .iter()
        .map(|d| Job::read(d))
        .collect::<Result<_, _>>()?;
    let keys = [
        ("final_gap_mass_g", "final gap mass (g)"),
        ("leakage_g", "leakage (g)"),
        ("discharge_g", "discharge (g)"),
        ("mean_torque_Nm", "mean torque (N·m)"),
        ("mean_axial_force_N", "mean axial force (N)"),
        ("gap_mean_vz_m_s", "gap mean v_z (m/s)"),
        ("gap_mean_vtheta_m_s", "gap mean v_θ (m/s)"),
        ("seal_mean_vz_m_s", "sealed-section mean v_z (m/s)"),
        ("seal_mean_vtheta_m_s", "sealed-section mean v_θ (m/s)"),
        ("particles", "grains"),
        ("wall_seconds", "wall time (s)"),
    ];
    let labels = job_labels(
        &jobs
            .iter()
            .map(|j| (j.design.name.as_str(), j.design.run.seed, j.dir.as_path()))
            .collect::<Vec<_>>(),
    );
    let mut table = String::from("| | ");
    table.push_str(&labels.join(" | "));
    table.push_str(" |\n|---|");
    table.push_str(&"---|".repeat(jobs.len()));
    table.push('\n');
    let fmt = |v: &serde_json::Value| match v.as_f64() {
        Some(x) if x.fract() == 0.0 && x.abs() < 1e9 => format!("{x:.0}"),
        Some(x) => format!("{x:.4e}"),
        None => "—".into(),
    };
    for (k, label) in keys {
        table.push_str(&format!("| {label} | "));
        table.push_str(
            &jobs
                .iter()
                .map(|j| fmt(&j.summary[k]))
                .collect::<Vec<_>>()
                .join(" | "),
        );
        table.push_str(" |\n");
    }
    table.push_str("| net inflow φ_net (g/s, 2nd half) | ");
    let nets: Vec<String> = jobs
        .iter()
        .map(|j| j.net_inflow().map(|v| format!("{v:.4e}")))
        .collect::<Result<_, _>>()?;
    table.push_str(&nets.join(" | "));
    table.push_str(" |\n");
    // From the second sample on, as the summary's run means (the first has no velocities).
    let bands: Vec<Option<[(f64, f64); 3]>> = jobs.iter().map(|j| j.bands(1)).collect();
    for (b, label) in BAND_LABELS.iter().enumerate() {
        table.push_str(&format!(
            "| sealed section, {label}: share of grain-samples, mean v_z (m/s) | "
        ));
        table.push_str(
            &bands
                .iter()
                .map(|v| band_cell(v, b))
                .collect::<Vec<_>>()
                .join(" | "),
        );
        table.push_str(" |\n");
    }
    if let Some(from) = from_s {
        if !(from.is_finite() && from >= 0.0) {
            bail!("--from-s must be a time ≥ 0 s (got {from})");
        }
        let w: Vec<Window> = jobs
            .iter()
            .map(|j| j.window(from))
            .collect::<Result<_, _>>()?;
        let mut row = |label: &str, cell: &dyn Fn(&Window) -> String| {
            table.push_str(&format!("| {label} | "));
            table.push_str(&w.iter().map(cell).collect::<Vec<_>>().join(" | "));
            table.push_str(" |\n");
        };
        row(&format!("from {from} s: samples (s)"), &|w| {
            format!("{:.4} – {:.4}", w.t0_s, w.t1_s)
        });
        row(
            "from: grains in the sealed section, full ring (first → last)",
            &|w| {
                let (a, b) = w.seal_grains;
                format!("{a:.0} → {b:.0}{}", change_pct(a, b))
            },
        );
        row("from: sealed-section mean v_z (m/s)", &|w| {
            format!("{:.4e}", w.seal_mean_vz)
        });
        row("from: sealed-section mean v_θ (m/s)", &|w| {
            format!("{:.4e}", w.seal_mean_vtheta)
        });
        row(
            "from: summed grain height in the sealed section, full ring (m, first → last)",
            &|w| match w.seal_height_sum_m {
                Some((a, b)) => format!("{a:.4e} → {b:.4e}{}", change_pct(a, b)),
                None => "—".into(),
            },
        );
        row("from: gap mass (g, first → last)", &|w| {
            format!("{:.4e} → {:.4e}", w.gap_mass_g.0, w.gap_mass_g.1)
        });
        for (b, label) in BAND_LABELS.iter().enumerate() {
            row(
                &format!("from: sealed section, {label}: share, mean v_z (m/s)"),
                &|w| band_cell(&w.bands, b),
            );
        }
    }
    print!("{table}");
    if let Some(dir) = out {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
        write_atomic(&dir.join("compare.md"), table.as_bytes())?;
        for (col, stem, title, ylabel, scale) in COMPARED {
            let mut series = Vec::new();
            for (j, label) in jobs.iter().zip(&labels) {
                let (Ok(t), Ok(y)) = (j.column("t_s"), j.column(col)) else {
                    continue;
                };
                series.push(Series::line(
                    label.clone(),
                    t.iter().map(|v| v * 1e3).collect(),
                    y.iter().map(|v| v * scale).collect(),
                ));
            }
            if series.is_empty() {
                continue;
            }
            let curve = Curve::new(stem, title, "simulated time (ms)", ylabel, series);
            write_atomic(
                &dir.join(format!("{stem}.svg")),
                crate::plot::svg(&curve)?.as_bytes(),
            )?;
            write_atomic(
                &dir.join(format!("{stem}.csv")),
                crate::plot::csv(&curve).as_bytes(),
            )?;
        }
        eprintln!("wrote compare.md and charts to {}", dir.display());
    }
    Ok(0)
}

#[cfg(test)]
mod tests {
    use super::job_labels;
    use std::path::Path;

    #[test]
    fn repeated_design_names_are_told_apart() {
        let (a, b, c) = (Path::new("out/a"), Path::new("out/b"), Path::new("out/c"));
        // Distinct names stay as they are.
        assert_eq!(
            job_labels(&[("spiral", 1, a), ("smooth", 1, b)]),
            ["spiral", "smooth"]
        );
        // The same design at two seeds: the seed; the other name untouched.
        assert_eq!(
            job_labels(&[("spiral", 1, a), ("spiral", 2, b), ("smooth", 1, c)]),
            ["spiral (seed 1)", "spiral (seed 2)", "smooth"]
        );
        // The same seed too: the folder; the same folder given twice: the position.
        assert_eq!(
            job_labels(&[("spiral", 1, a), ("spiral", 1, b)]),
            ["spiral (out/a)", "spiral (out/b)"]
        );
        assert_eq!(
            job_labels(&[("spiral", 1, a), ("spiral", 1, a)]),
            ["spiral (#1)", "spiral (#2)"]
        );
        // Two of three share a seed: the seed where it is unique, else the folder.
        assert_eq!(
            job_labels(&[("spiral", 1, a), ("spiral", 1, b), ("spiral", 2, c)]),
            ["spiral (out/a)", "spiral (out/b)", "spiral (seed 2)"]
        );
    }
}
