//! `sealdem stability`: the stability map (sealdem_sim::verify::stability) — the dense bed
//! at time steps from 5 % to 200 % of the Rayleigh step with each rolling model; prints one
//! row per run as it finishes and writes stability.csv, stability.json and a chart.

use std::fmt::Write as _;
use std::io::Write as _;
use std::path::Path;

use anyhow::Context;
use sealdem_sim::verify::stability::{self, MapPoint, MapSettings, Reference, Verdict};
use sealdem_sim::verify::{Curve, Series};

/// Seeds of the smallest-step reference (their scatter bounds what counts as an error).
const SEEDS: u64 = 3;

pub fn run(
    particles: usize,
    duration_s: f64,
    fractions: Option<&str>,
    out: Option<&Path>,
    threads: Option<usize>,
) -> anyhow::Result<i32> {
    if particles < 20 {
        anyhow::bail!("--particles: at least 20 (a bed of several layers)");
    }
    if !(duration_s > 0.0 && duration_s.is_finite()) {
        anyhow::bail!("--duration-s: must be a positive number of seconds");
    }
    let fractions: Vec<f64> = match fractions {
        None => stability::FRACTIONS.to_vec(),
        Some(list) => list
            .split(',')
            .map(|f| match f.trim().parse::<f64>() {
                Ok(v) if v > 0.0 && v.is_finite() => Ok(v),
                _ => Err(anyhow::anyhow!(
                    "--fractions: '{f}' is not a positive number (give e.g. 0.05,0.2,1.2)"
                )),
            })
            .collect::<Result<_, _>>()?,
    };
    let settings = MapSettings {
        particles,
        duration_s,
        ..MapSettings::default()
    };
    println!(
        "dense bed of {particles} spheres, {duration_s} s, μ_r = {}; reference: the smallest dt",
        settings.rolling_friction
    );
    println!(
        "{:<16} {:>8} {:>9} {:>9} {:>9} {:>9}  {:<9} check",
        "rolling model", "dt/dt_R", "height", "err", "coord.", "err", "verdict"
    );
    let (refs, points) = crate::cli::with_threads(threads, || {
        stability::stability_map(&settings, &stability::MODELS, &fractions, SEEDS, |p| {
            println!("{}", row(p));
            let _ = std::io::stdout().flush();
        })
    })?
    .map_err(|e| anyhow::anyhow!(e))?;
    for r in &refs {
        println!(
            "reference (dt = {} dt_R, seeds {:?}): height {:.4} mm ± {:.2} %, coordination {:.3} ± {:.2} %; tolerances {:.1} % and {:.1} %",
            r.dt_fraction,
            r.seeds,
            r.mean_height_m * 1e3,
            100.0 * r.height_scatter,
            r.coordination,
            100.0 * r.coordination_scatter,
            100.0 * r.height_tolerance,
            100.0 * r.coordination_tolerance
        );
    }
    let missed = points
        .iter()
        .filter(|p| p.verdict == Verdict::Missed)
        .count();
    println!(
        "{} runs: {} accurate, {} caught by the guard, {} missed (finished with a wrong number)",
        points.len(),
        points
            .iter()
            .filter(|p| p.verdict == Verdict::Accurate)
            .count(),
        points
            .iter()
            .filter(|p| p.verdict == Verdict::Caught)
            .count(),
        missed
    );
    if let Some(dir) = out {
        write_files(dir, &settings, &refs, &points)?;
        println!("wrote {}", dir.display());
    }
    Ok(if missed > 0 { 1 } else { 0 })
}

fn row(p: &MapPoint) -> String {
    let model = format!("{:?}", p.rolling_model);
    let pct = |e: f64| {
        if e.is_finite() {
            format!("{:.2} %", 100.0 * e)
        } else {
            "-".into()
        }
    };
    format!(
        "{model:<16} {:>8} {:>7.3}mm {:>9} {:>9.3} {:>9}  {:<9} {}",
        p.dt_fraction,
        p.mean_height_m * 1e3,
        pct(p.height_error),
        p.coordination,
        pct(p.coordination_error),
        p.verdict.name(),
        match (p.check, p.failed_at_s) {
            (Some(c), Some(t)) => format!("{c} at t = {t:.4} s"),
            _ => String::new(),
        }
    )
}

fn write_files(
    dir: &Path,
    settings: &MapSettings,
    refs: &[Reference],
    points: &[MapPoint],
) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir)
        .with_context(|| format!("--out: cannot create {}", dir.display()))?;
    let mut csv = String::from(
        "rolling_model,dt_fraction,dt_s,steps,finished,check,failed_at_s,mean_height_m,coordination,height_error,coordination_error,max_overlap_fraction,verdict,wall_seconds\n",
    );
    let num = crate::plot::csv_number;
    for p in points {
        let _ = writeln!(
            csv,
            "{:?},{},{},{},{},{},{},{},{},{},{},{},{},{:.3}",
            p.rolling_model,
            p.dt_fraction,
            p.dt_s,
            p.steps,
            p.finished,
            p.check.unwrap_or(""),
            p.failed_at_s.map_or(String::new(), |t| t.to_string()),
            num(p.mean_height_m),
            num(p.coordination),
            num(p.height_error),
            num(p.coordination_error),
            num(p.max_overlap_fraction),
            p.verdict.name(),
            p.wall_seconds
        );
    }
    std::fs::write(dir.join("stability.csv"), csv)?;
    let json = serde_json::json!({"settings": settings, "references": refs, "points": points});
    std::fs::write(
        dir.join("stability.json"),
        serde_json::to_string_pretty(&json)?,
    )?;
    let curve = chart(points);
    std::fs::write(dir.join("stability.svg"), crate::plot::svg(&curve)?)?;
    Ok(())
}

/// Error of the finished runs against the time step, one series per model and verdict;
/// runs the guard stopped are drawn at 100 %.
fn chart(points: &[MapPoint]) -> Curve {
    let mut series = Vec::new();
    for m in stability::MODELS {
        for v in [Verdict::Accurate, Verdict::Missed, Verdict::Caught] {
            let sel: Vec<&MapPoint> = points
                .iter()
                .filter(|p| p.rolling_model == m && p.verdict == v && p.dt_fraction > 0.0)
                .collect();
            if sel.is_empty() {
                continue;
            }
            let y = sel
                .iter()
                .map(|p| match v {
                    Verdict::Caught => 1.0,
                    _ => p.height_error.max(p.coordination_error).max(1e-5),
                })
                .collect();
            let label = match v {
                Verdict::Accurate => format!("{m:?}: finished, accurate"),
                Verdict::Missed => format!("{m:?}: finished with a WRONG result (guard missed)"),
                Verdict::Caught => format!("{m:?}: stopped by the guard (drawn at 100 %)"),
            };
            series.push(Series::points(
                label,
                sel.iter().map(|p| p.dt_fraction).collect(),
                y,
            ));
        }
    }
    Curve::new(
        "stability",
        "Stability map: dense bed, error against the smallest time step",
        "time step / Rayleigh time step",
        "larger of height and coordination error (relative)",
        series,
    )
    .log_log()
}
