//! `sealdem study`: what each reduction of the seal model costs in accuracy. One reference
//! run (every reduction at its finest), then variants that each coarsen one reduction — time
//! step fraction, stiffness scale, sector, truncated size distribution — plus the presets'
//! combination; each is judged by its error in leakage rate, gap mass and mean torque
//! against the reference, and plotted against its cost (grains × steps, with the CPU
//! seconds it took beside it) with the Pareto front marked.
//!
//! Every run is an ordinary job folder under `OUT/runs/<variant>/` (design, series,
//! summary; no recording) plus `cpu.json`, so a study that was interrupted continues where
//! it stopped: a variant whose folder holds a finished run of the same design is read, not
//! run again.

use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};

use anyhow::Context;
use sealdem_sim::scene::seal::Design;
use sealdem_sim::scene::seal::build::build;
use sealdem_sim::verify::{Curve, Series};
use serde::Serialize;

use crate::run_cmd::{Progress, apply_overrides, load_design, override_design, run_scene};
use crate::scene_cmd::write_atomic;

/// The study case when no design or preset is given: `paper-sim-smooth` made short enough
/// that grains cross it in milliseconds, so that leakage, gap mass and torque are all
/// measured within a run of CPU-minutes; the feed at 15 Pa, which the softened regolith of
/// the presets carries too, so that the stiffness variants differ in stiffness alone (at
/// the presets' 500 Pa the unsoftened reference crushes grains at the entrance past the
/// overlap guard).
const BASE_PRESET: &str = "paper-sim-smooth";
const BASE_SETS: &[&str] = &[
    "run.duration_s=0.01",
    "gap.seal_length_mm=0.2",
    "feed.pressure_pa=15",
    "gap.entrance_slot_mm=0.1",
    "run.max_diameter_um=50",
    "run.min_diameter_um=25",
];

/// The reference's settings along each axis (the finest the study runs; dt 10 % of Rayleigh,
/// half the presets' 20 %, which the stability map finds as accurate as 5 %).
const REFERENCE: &[(&str, &str)] = &[("run.dt_fraction", "0.1"), ("run.stiffness_scale", "1.0")];

/// One run of the study: a name, the axis it coarsens, and its overrides of the reference.
#[derive(Clone, Debug, Serialize)]
pub struct Variant {
    pub name: String,
    /// The reduction this variant makes ("reference", "dt fraction", …).
    pub axis: String,
    /// The overrides on top of the reference, as `path=value`.
    pub overrides: Vec<String>,
}

/// The variants of a study of `base`, whose sector is the one the builder chooses (the
/// smallest exactly periodic one); the sector variant halves it, which for a design that is
/// not axisymmetric is an approximation the run reports.
pub fn variants(base: &Design) -> anyhow::Result<Vec<Variant>> {
    let sectors = build_layout_sectors(base)?;
    let v = |name: &str, axis: &str, sets: &[String]| Variant {
        name: name.into(),
        axis: axis.into(),
        overrides: sets.to_vec(),
    };
    let mut out = vec![v("reference", "reference", &[])];
    out.push(v(
        "reference-seed-2",
        "reference (another seed)",
        &[format!("run.seed={}", base.run.seed + 1)],
    ));
    for f in ["0.2", "0.3", "0.4"] {
        out.push(v(
            &format!("dt-{f}"),
            "dt fraction",
            &[format!("run.dt_fraction={f}")],
        ));
    }
    for s in ["0.2", "0.05", "0.01"] {
        out.push(v(
            &format!("stiffness-{s}"),
            "stiffness scale",
            &[format!("run.stiffness_scale={s}")],
        ));
    }
    out.push(v(
        "sector-half",
        "sector",
        &[format!("run.sectors={}", 2 * sectors)],
    ));
    let (lo, hi) = base.grain_range_um();
    for frac in [0.25, 0.5] {
        let cut = lo + frac * (hi - lo);
        out.push(v(
            &format!("min-diameter-{cut:.0}um"),
            "size distribution",
            &[format!("run.min_diameter_um={cut:.1}")],
        ));
    }
    out.push(v(
        "presets-default",
        "presets' defaults",
        &[
            "run.dt_fraction=0.2".into(),
            "run.stiffness_scale=0.05".into(),
        ],
    ));
    Ok(out)
}

/// The sector count the builder chooses for a design (its own, or the smallest exactly
/// periodic one).
fn build_layout_sectors(d: &Design) -> anyhow::Result<u32> {
    let (sectors, _, _) = sealdem_sim::scene::seal::build::choose_sectors(d)
        .map_err(|e| anyhow::anyhow!("{}", e[0]))?;
    Ok(sectors)
}

/// What one run measured and what that costs.
#[derive(Clone, Debug, Serialize)]
pub struct Point {
    pub variant: Variant,
    pub status: String,
    pub grains: u64,
    pub steps: u64,
    pub dt_s: f64,
    pub sector_deg: f64,
    /// The run's cost: grains × steps. Deterministic, so the chart is the same on any
    /// machine and under any load; on one core, time is nearly proportional to it (the
    /// CPU seconds beside it say how nearly).
    pub particle_steps: f64,
    /// CPU seconds of the whole run (user + system, every thread), building included; NaN
    /// where not measured.
    pub cpu_s: f64,
    pub wall_s: f64,
    pub leakage_rate_g_per_s: f64,
    pub final_gap_mass_g: f64,
    pub mean_torque_nm: f64,
    /// Relative errors against the reference (NaN where the reference's value is zero or
    /// the run did not finish).
    pub leakage_rate_error: f64,
    pub gap_mass_error: f64,
    pub torque_error: f64,
    /// The largest of the defined errors: what the chart plots.
    pub error: f64,
    pub pareto: bool,
    pub failure: Option<String>,
    /// Read back from an earlier run of the study rather than run again.
    pub reused: bool,
}

struct Quiet;
impl Progress for Quiet {}

/// CPU seconds of this process so far, user + system, threads that have ended included
/// (`/proc/self/stat`, in clock ticks of 10 ms): a run's pool and the builder's threads come
/// and go, and a sum over the live threads would lose what they used.
fn cpu_seconds_total() -> f64 {
    let Ok(stat) = std::fs::read_to_string("/proc/self/stat") else {
        return f64::NAN;
    };
    // The fields after the command name, which is in parentheses and may hold spaces:
    // utime and stime are the 12th and 13th of them.
    let rest = stat.rsplit_once(')').map_or("", |(_, r)| r);
    let f: Vec<f64> = rest
        .split_whitespace()
        .map(|v| v.parse().unwrap_or(f64::NAN))
        .collect();
    match (f.get(11), f.get(12)) {
        (Some(u), Some(s)) => (u + s) / 100.0,
        _ => f64::NAN,
    }
}

#[derive(Serialize, serde::Deserialize)]
struct Cost {
    cpu_s: f64,
}

/// Runs (or reads back) one variant into `dir`.
fn run_variant(design: &Design, dir: &Path) -> anyhow::Result<(serde_json::Value, f64, bool)> {
    let finished = dir.join("summary.json");
    if let (Ok(d), Ok(s)) = (
        std::fs::read_to_string(dir.join("design.json")),
        std::fs::read_to_string(&finished),
    ) && Design::from_json(&d).ok().as_ref() == Some(design)
    {
        let s: serde_json::Value = serde_json::from_str(&s)?;
        let cpu_s = std::fs::read_to_string(dir.join("cpu.json"))
            .ok()
            .and_then(|c| serde_json::from_str::<Cost>(&c).ok())
            .map_or(f64::NAN, |c| c.cpu_s);
        return Ok((s, cpu_s, true));
    }
    let cpu0 = cpu_seconds_total();
    let scene = build(design).map_err(|e| anyhow::anyhow!("{}", e[0]))?;
    let outcome = run_scene(scene, dir, &mut Quiet)?;
    let cpu_s = cpu_seconds_total() - cpu0;
    write_atomic(
        &dir.join("cpu.json"),
        serde_json::to_string(&Cost { cpu_s })?.as_bytes(),
    )?;
    Ok((outcome.summary, cpu_s, false))
}

fn num(v: &serde_json::Value) -> f64 {
    v.as_f64().unwrap_or(f64::NAN)
}

fn rel_error(x: f64, reference: f64) -> f64 {
    if reference != 0.0 && reference.is_finite() && x.is_finite() {
        ((x - reference) / reference).abs()
    } else {
        f64::NAN
    }
}

/// Marks the points no other finished point beats in both CPU time and error.
fn mark_pareto(points: &mut [Point]) {
    let judged: Vec<(f64, f64)> = points.iter().map(|p| (p.particle_steps, p.error)).collect();
    for (i, p) in points.iter_mut().enumerate() {
        if !p.error.is_finite() || p.variant.axis.starts_with("reference") {
            continue;
        }
        p.pareto = !judged.iter().enumerate().any(|(j, &(c, e))| {
            j != i
                && e.is_finite()
                && c <= p.particle_steps
                && e <= p.error
                && (c < p.particle_steps || e < p.error)
        });
    }
}

pub struct StudyArgs<'a> {
    pub design: Option<&'a Path>,
    pub preset: Option<&'a str>,
    pub sets: &'a [String],
    pub out: &'a Path,
    pub threads: Option<usize>,
    pub only: Option<&'a str>,
}

pub fn run(a: StudyArgs) -> anyhow::Result<i32> {
    let base = if a.design.is_none() && a.preset.is_none() {
        let sets: Vec<String> = BASE_SETS.iter().map(|s| s.to_string()).collect();
        apply_overrides(load_design(None, Some(BASE_PRESET))?, &sets)?
    } else {
        load_design(a.design, a.preset)?
    };
    let base = apply_overrides(base, a.sets)?;
    let reference_sets: Vec<(String, serde_json::Value)> = REFERENCE
        .iter()
        .map(|(p, v)| (p.to_string(), serde_json::from_str(v).expect("JSON value")))
        .collect();
    let mut reference = override_design(base.clone(), &reference_sets)
        .map_err(|e| anyhow::anyhow!("the reference: {}", e[0]))?;
    let ref_sectors = build_layout_sectors(&reference)?;
    reference.run.sectors = Some(ref_sectors);
    let mut list = variants(&reference)?;
    if let Some(only) = a.only {
        list.retain(|v| v.axis.starts_with("reference") || v.name.contains(only));
    }
    std::fs::create_dir_all(a.out)
        .with_context(|| format!("--out: cannot create {}", a.out.display()))?;
    println!(
        "study of {}: reference dt {} of Rayleigh, stiffness scale {}, {} sectors ({:.0}°), {} s; {} runs into {}",
        reference.name,
        reference.run.dt_fraction,
        reference.run.stiffness_scale,
        ref_sectors,
        360.0 / ref_sectors as f64,
        reference.run.duration_s,
        list.len(),
        a.out.join("runs").display()
    );
    println!(
        "{:<22} {:<18} {:>8} {:>10} {:>9} {:>8} {:>11} {:>11} {:>11}  status",
        "variant",
        "reduction",
        "grains",
        "grain-steps",
        "CPU (s)",
        "dt (µs)",
        "leak err",
        "gap err",
        "torque err"
    );
    // One pool for every run (the runs go one after another).
    let mut points = crate::cli::with_threads(a.threads, || -> anyhow::Result<Vec<Point>> {
        let mut points: Vec<Point> = Vec::new();
        for v in &list {
            let sets: Vec<(String, serde_json::Value)> = v
                .overrides
                .iter()
                .map(|s| {
                    let (p, val) = s.split_once('=').expect("path=value");
                    (
                        p.to_string(),
                        serde_json::from_str(val).expect("JSON value"),
                    )
                })
                .collect();
            let mut design = override_design(reference.clone(), &sets)
                .map_err(|e| anyhow::anyhow!("variant {}: {}", v.name, e[0]))?;
            design.name = format!("{}-{}", reference.name, v.name);
            let dir: PathBuf = a.out.join("runs").join(&v.name);
            let (s, cpu_s, reused) =
                crate::cli::with_threads(a.threads, || run_variant(&design, &dir))??;
            let status = s["status"].as_str().unwrap_or("?").to_string();
            let failure = s["stability"]["failure"]
                .as_object()
                .map(|f| format!("{} at t = {}", f["check"], f["time"]));
            let p = Point {
                variant: v.clone(),
                status,
                grains: s["particles"].as_u64().unwrap_or(0),
                steps: s["steps"].as_u64().unwrap_or(0),
                dt_s: num(&s["dt"]),
                sector_deg: num(&s["sector_deg"]),
                particle_steps: s["particles"].as_f64().unwrap_or(f64::NAN)
                    * s["steps"].as_f64().unwrap_or(f64::NAN),
                cpu_s,
                wall_s: num(&s["wall_seconds"]),
                leakage_rate_g_per_s: num(&s["leakage_rate_g_per_s"]),
                final_gap_mass_g: num(&s["final_gap_mass_g"]),
                mean_torque_nm: num(&s["mean_torque_Nm"]),
                leakage_rate_error: f64::NAN,
                gap_mass_error: f64::NAN,
                torque_error: f64::NAN,
                error: f64::NAN,
                pareto: false,
                failure,
                reused,
            };
            points.push(p);
            let r = points[0].clone();
            let p = points.last_mut().expect("pushed");
            if r.status != "done" {
                anyhow::bail!(
                    "the reference run failed ({}): nothing can be judged against it (see {})",
                    r.failure.as_deref().unwrap_or("?"),
                    a.out.join("runs/reference/summary.json").display()
                );
            }
            if p.status == "done" && p.variant.name != "reference" {
                p.leakage_rate_error = rel_error(p.leakage_rate_g_per_s, r.leakage_rate_g_per_s);
                p.gap_mass_error = rel_error(p.final_gap_mass_g, r.final_gap_mass_g);
                p.torque_error = rel_error(p.mean_torque_nm, r.mean_torque_nm);
                p.error = [p.leakage_rate_error, p.gap_mass_error, p.torque_error]
                    .into_iter()
                    .filter(|e| e.is_finite())
                    .fold(f64::NAN, f64::max);
            }
            println!("{}", row(p));
            let _ = std::io::stdout().flush();
        }
        Ok(points)
    })??;
    mark_pareto(&mut points);
    write_files(a.out, &reference, &points)?;
    let front: Vec<&str> = points
        .iter()
        .filter(|p| p.pareto)
        .map(|p| p.variant.name.as_str())
        .collect();
    println!("Pareto front: {}", front.join(", "));
    println!("wrote {}", a.out.display());
    Ok(0)
}

fn pct(e: f64) -> String {
    if e.is_finite() {
        format!("{:.1} %", 100.0 * e)
    } else {
        "-".into()
    }
}

fn row(p: &Point) -> String {
    format!(
        "{:<22} {:<18} {:>8} {:>10.3e} {:>9.1} {:>8.3} {:>11} {:>11} {:>11}  {}{}{}",
        p.variant.name,
        p.variant.axis,
        p.grains,
        p.particle_steps,
        p.cpu_s,
        p.dt_s * 1e6,
        pct(p.leakage_rate_error),
        pct(p.gap_mass_error),
        pct(p.torque_error),
        p.status,
        p.failure
            .as_ref()
            .map_or(String::new(), |f| format!(" ({f})")),
        if p.reused { " (reused)" } else { "" }
    )
}

fn write_files(dir: &Path, reference: &Design, points: &[Point]) -> anyhow::Result<()> {
    let mut csv = String::from(
        "variant,reduction,overrides,status,failure,grains,steps,particle_steps,dt_s,sector_deg,cpu_s,wall_s,leakage_rate_g_per_s,final_gap_mass_g,mean_torque_Nm,leakage_rate_error,gap_mass_error,torque_error,error,pareto\n",
    );
    let n = crate::plot::csv_number;
    for p in points {
        let _ = writeln!(
            csv,
            "{},{},{},{},{},{},{},{},{},{},{:.2},{:.2},{},{},{},{},{},{},{},{}",
            p.variant.name,
            crate::plot::csv_field(&p.variant.axis),
            crate::plot::csv_field(&p.variant.overrides.join(" ")),
            p.status,
            crate::plot::csv_field(p.failure.as_deref().unwrap_or("")),
            p.grains,
            p.steps,
            p.particle_steps,
            p.dt_s,
            p.sector_deg,
            p.cpu_s,
            p.wall_s,
            n(p.leakage_rate_g_per_s),
            n(p.final_gap_mass_g),
            n(p.mean_torque_nm),
            n(p.leakage_rate_error),
            n(p.gap_mass_error),
            n(p.torque_error),
            n(p.error),
            p.pareto
        );
    }
    write_atomic(&dir.join("study.csv"), csv.as_bytes())?;
    let json = serde_json::json!({
        "reference": reference,
        "machine": crate::bench::machine(),
        "points": points,
    });
    write_atomic(
        &dir.join("study.json"),
        serde_json::to_string_pretty(&json)?.as_bytes(),
    )?;
    write_atomic(
        &dir.join("study.svg"),
        crate::plot::svg(&chart(reference, points))?.as_bytes(),
    )?;
    Ok(())
}

/// Error against cost (grains × steps): one series per reduction, the runs the guard stopped at 100 %,
/// the Pareto front as a line.
fn chart(reference: &Design, points: &[Point]) -> Curve {
    let mut series = Vec::new();
    let mut axes: Vec<&str> = Vec::new();
    for p in points {
        if !axes.contains(&p.variant.axis.as_str()) {
            axes.push(&p.variant.axis);
        }
    }
    for axis in axes {
        let sel: Vec<&Point> = points
            .iter()
            .filter(|p| p.variant.axis == axis && (p.error.is_finite() || p.status != "done"))
            .collect();
        if sel.is_empty() {
            continue;
        }
        let label = format!(
            "{axis}: {}",
            sel.iter()
                .map(|p| p.variant.name.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        );
        series.push(Series::points(
            label,
            sel.iter().map(|p| p.particle_steps).collect(),
            sel.iter()
                .map(|p| {
                    if p.status == "done" {
                        p.error.max(1e-4)
                    } else {
                        1.0
                    }
                })
                .collect(),
        ));
    }
    let mut front: Vec<&Point> = points.iter().filter(|p| p.pareto).collect();
    front.sort_by(|a, b| a.particle_steps.total_cmp(&b.particle_steps));
    if !front.is_empty() {
        series.push(Series::line(
            "Pareto front (no run is both cheaper and more accurate)",
            front.iter().map(|p| p.particle_steps).collect(),
            front.iter().map(|p| p.error.max(1e-4)).collect(),
        ));
    }
    let mut c = Curve::new(
        "study",
        &format!(
            "{}: largest error in leakage rate, gap mass, mean torque vs cost (guard-stopped runs at 100 %)",
            reference.name
        ),
        "cost of the run: grains × steps",
        "relative error against the reference",
        series,
    );
    c.log_x = true;
    c.log_y = true;
    c
}

#[cfg(test)]
mod tests {
    use super::*;

    fn point(name: &str, particle_steps: f64, error: f64) -> Point {
        Point {
            variant: Variant {
                name: name.into(),
                axis: "x".into(),
                overrides: vec![],
            },
            status: "done".into(),
            grains: 0,
            steps: 0,
            dt_s: 0.0,
            sector_deg: 0.0,
            particle_steps,
            cpu_s: f64::NAN,
            wall_s: 0.0,
            leakage_rate_g_per_s: 0.0,
            final_gap_mass_g: 0.0,
            mean_torque_nm: 0.0,
            leakage_rate_error: f64::NAN,
            gap_mass_error: f64::NAN,
            torque_error: f64::NAN,
            error,
            pareto: false,
            failure: None,
            reused: false,
        }
    }

    #[test]
    fn the_front_holds_exactly_the_points_nothing_beats_in_both_cost_and_error() {
        let mut p = vec![
            point("cheap-bad", 1.0, 0.5),
            point("mid", 2.0, 0.1),
            point("dominated", 3.0, 0.2),
            point("dear-good", 10.0, 0.01),
            point("failed", 0.5, f64::NAN),
        ];
        mark_pareto(&mut p);
        let front: Vec<&str> = p
            .iter()
            .filter(|p| p.pareto)
            .map(|p| p.variant.name.as_str())
            .collect();
        assert_eq!(front, ["cheap-bad", "mid", "dear-good"]);
    }

    #[test]
    fn a_zero_reference_gives_no_relative_error() {
        assert!(rel_error(1.0, 0.0).is_nan());
        assert!((rel_error(1.1, 1.0) - 0.1).abs() < 1e-12);
    }
}
