//! The stability map: a bed of the benchmark's physics (1 mm spheres falling onto a floor
//! and settling into about five layers, periodic in x and y) run for the same simulated time at time steps from a few
//! per cent to twice the Rayleigh step, with each rolling-resistance model. Each run either
//! finishes or is stopped by the stability guard; a finished run is compared with the same
//! bed at the smallest time step (mean centre height and mean coordination number). The map
//! answers two questions: where does the explicit method fail, and does the guard stop
//! every run that would otherwise report a wrong number ("missed" below)?

use serde::Serialize;

use crate::material::{Interaction, RollingModel};
use crate::scene::bench;

/// What the map runs.
#[derive(Clone, Debug, Serialize)]
pub struct MapSettings {
    /// Spheres in the bed, and the settled layers its footprint is made for.
    pub particles: usize,
    pub layers: f64,
    pub seed: u64,
    /// Simulated time of every run (the bed falls and settles within it).
    pub duration_s: f64,
    /// Rolling friction coefficient μ_r (the rolling models differ only when it is not 0).
    pub rolling_friction: f64,
    /// Largest relative error of the mean height, and of the coordination number, for a
    /// finished run to count as accurate.
    pub height_tolerance: f64,
    pub coordination_tolerance: f64,
}

impl Default for MapSettings {
    fn default() -> Self {
        MapSettings {
            particles: 300,
            layers: 5.0,
            seed: 7,
            duration_s: 0.25,
            rolling_friction: 0.1,
            height_tolerance: 0.02,
            coordination_tolerance: 0.05,
        }
    }
}

/// How one run ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    /// It finished and agrees with the reference.
    Accurate,
    /// The guard stopped it: no number is reported.
    Caught,
    /// It finished, the guard saw nothing, and its numbers are wrong.
    Missed,
}

impl Verdict {
    pub fn name(self) -> &'static str {
        match self {
            Verdict::Accurate => "accurate",
            Verdict::Caught => "caught",
            Verdict::Missed => "missed",
        }
    }
}

/// One run of the map.
#[derive(Clone, Debug, Serialize)]
pub struct MapPoint {
    pub rolling_model: RollingModel,
    /// dt / dt_Rayleigh.
    pub dt_fraction: f64,
    pub dt_s: f64,
    pub steps: u64,
    pub finished: bool,
    /// The guard's check that stopped the run, and when.
    pub check: Option<&'static str>,
    pub failed_at_s: Option<f64>,
    pub failure: Option<String>,
    /// Mean centre height and mean coordination number at the end (finished runs).
    pub mean_height_m: f64,
    pub coordination: f64,
    pub max_overlap_fraction: f64,
    /// Relative errors against the reference (NaN for runs that did not finish).
    pub height_error: f64,
    pub coordination_error: f64,
    pub verdict: Verdict,
    pub wall_seconds: f64,
}

/// Runs the bed once with `model` at `dt_fraction` of the Rayleigh step.
pub fn run_point(s: &MapSettings, model: RollingModel, dt_fraction: f64) -> MapPoint {
    let it = Interaction {
        rolling_friction: s.rolling_friction,
        rolling_model: model,
        ..bench::interaction()
    };
    let dt = dt_fraction * bench::rayleigh_dt();
    let mut w = bench::bed_with(
        s.particles,
        s.seed,
        s.layers,
        0.15,
        &bench::materials_with(it),
        dt,
    );
    let start = std::time::Instant::now();
    let steps = (s.duration_s / dt).ceil() as u64;
    // The measures are averaged over the last fifth of the run (40 samples), so that a
    // contact that flickers at the last step does not decide the verdict.
    let averaged_from = steps - steps / 5;
    let every = (steps / 5 / 40).max(1);
    let mut result = w.run_steps(averaged_from);
    let (mut sum_h, mut sum_z, mut samples) = (0.0, 0.0, 0u32);
    let n = w.particles.len().max(1) as f64;
    while result.is_ok() && w.steps < steps {
        result = w.run_steps(every.min(steps - w.steps));
        sum_h += bench::bed_stats(&w).0;
        sum_z += 2.0 * w.pair_contacts as f64 / n;
        samples += 1;
    }
    let wall_seconds = start.elapsed().as_secs_f64();
    let report = w.stability_report();
    let k = f64::from(samples.max(1));
    let (mean_height_m, coordination) = if samples > 0 {
        (sum_h / k, sum_z / k)
    } else {
        (bench::bed_stats(&w).0, 2.0 * w.pair_contacts as f64 / n)
    };
    let (finished, check, failed_at_s, failure) = match &result {
        Ok(()) => (true, None, None, None),
        Err(f) => (
            false,
            Some(f.check.name()),
            Some(f.time),
            Some(f.to_string()),
        ),
    };
    MapPoint {
        rolling_model: model,
        dt_fraction,
        dt_s: dt,
        steps: w.steps,
        finished,
        check,
        failed_at_s,
        failure,
        mean_height_m,
        coordination,
        max_overlap_fraction: report.max_overlap_fraction,
        height_error: f64::NAN,
        coordination_error: f64::NAN,
        verdict: if finished {
            Verdict::Accurate
        } else {
            Verdict::Caught
        },
        wall_seconds,
    }
}

/// The reference a run is judged against: the mean of the smallest-step runs of several
/// seeds, and the tolerances — the stated ones, or twice the seeds' own relative scatter
/// (standard deviation) where that is larger, since a different time step makes a
/// different (chaotic) packing just as a different seed does.
#[derive(Clone, Debug, Serialize)]
pub struct Reference {
    pub dt_fraction: f64,
    pub seeds: Vec<u64>,
    pub mean_height_m: f64,
    pub coordination: f64,
    pub height_scatter: f64,
    pub coordination_scatter: f64,
    pub height_tolerance: f64,
    pub coordination_tolerance: f64,
}

impl Reference {
    pub fn from_runs(s: &MapSettings, runs: &[MapPoint], seeds: Vec<u64>) -> Reference {
        let n = runs.len().max(1) as f64;
        let mean = |f: &dyn Fn(&MapPoint) -> f64| runs.iter().map(f).sum::<f64>() / n;
        let h = mean(&|p| p.mean_height_m);
        let z = mean(&|p| p.coordination);
        let scatter = |f: &dyn Fn(&MapPoint) -> f64, m: f64| {
            if runs.len() < 2 {
                return 0.0;
            }
            let var = runs.iter().map(|p| (f(p) - m).powi(2)).sum::<f64>() / (n - 1.0);
            var.sqrt() / m.abs()
        };
        let hs = scatter(&|p| p.mean_height_m, h);
        let zs = scatter(&|p| p.coordination, z);
        Reference {
            dt_fraction: runs.first().map_or(f64::NAN, |p| p.dt_fraction),
            seeds,
            mean_height_m: h,
            coordination: z,
            height_scatter: hs,
            coordination_scatter: zs,
            height_tolerance: s.height_tolerance.max(2.0 * hs),
            coordination_tolerance: s.coordination_tolerance.max(2.0 * zs),
        }
    }
}

/// Runs the reference: the smallest step with `seeds` seeds (an error if one fails).
pub fn reference(
    s: &MapSettings,
    model: RollingModel,
    dt_fraction: f64,
    seeds: u64,
) -> Result<(Reference, Vec<MapPoint>), String> {
    let mut runs = Vec::new();
    let mut used = Vec::new();
    for k in 0..seeds.max(1) {
        let sk = MapSettings {
            seed: s.seed + k,
            ..s.clone()
        };
        let p = run_point(&sk, model, dt_fraction);
        if !p.finished {
            return Err(format!(
                "the reference run ({model:?}, dt = {dt_fraction} dt_Rayleigh, seed {}) failed: {}",
                sk.seed,
                p.failure.as_deref().unwrap_or("?")
            ));
        }
        used.push(sk.seed);
        runs.push(p);
    }
    Ok((Reference::from_runs(s, &runs, used), runs))
}

/// Compares a run with the reference and gives its verdict.
pub fn judge(reference: &Reference, p: &mut MapPoint) {
    if !p.finished {
        p.verdict = Verdict::Caught;
        return;
    }
    let rel = |a: f64, b: f64| ((a - b) / b).abs();
    p.height_error = rel(p.mean_height_m, reference.mean_height_m);
    p.coordination_error = rel(p.coordination, reference.coordination);
    // A non-finite measure is wrong too (the comparisons below are false for NaN).
    let ok = p.height_error <= reference.height_tolerance
        && p.coordination_error <= reference.coordination_tolerance;
    p.verdict = if ok {
        Verdict::Accurate
    } else {
        Verdict::Missed
    };
}

/// The map: for each model, the reference (the smallest fraction, `seeds` seeds), then
/// every fraction (with the first seed) judged against it. `progress` is called after each
/// run.
pub fn stability_map(
    s: &MapSettings,
    models: &[RollingModel],
    fractions: &[f64],
    seeds: u64,
    mut progress: impl FnMut(&MapPoint),
) -> Result<(Vec<Reference>, Vec<MapPoint>), String> {
    let mut fr = fractions.to_vec();
    fr.sort_by(f64::total_cmp);
    let Some(&smallest) = fr.first() else {
        return Err("no time steps to run".into());
    };
    let mut out = Vec::new();
    let mut refs = Vec::new();
    for &m in models {
        let (r, runs) = reference(s, m, smallest, seeds)?;
        for &f in &fr {
            let mut p = if f == smallest {
                runs[0].clone()
            } else {
                run_point(s, m, f)
            };
            judge(&r, &mut p);
            progress(&p);
            out.push(p);
        }
        refs.push(r);
    }
    Ok((refs, out))
}

/// The time steps of the map: 5 % to 200 % of the Rayleigh step.
pub const FRACTIONS: [f64; 13] = [
    0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.8, 1.0, 1.2, 1.4, 1.7, 2.0,
];

/// The rolling models the map compares.
pub const MODELS: [RollingModel; 2] = [RollingModel::ConstantTorque, RollingModel::Epsd];
