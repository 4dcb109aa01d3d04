//! The paper's DEM result, reduced to what CI can afford: the first `DURATION_S` of
//! `paper-sim-spiral` and `paper-sim-smooth` (the full 60 ms comparison is
//! docs/paper-sim/, made by scripts/reproduce-paper). What holds, and is asserted: over the
//! same simulated time the spiral holds clearly less mass in the gap, and the smooth gap's
//! grains co-rotate with the bit and climb. What the paper also reports and this model does
//! not reproduce (docs/paper-sim/README.md): the spiral's grains moving down on average —
//! here they climb too, so that is printed, not asserted. Also asserted: the sealed
//! section's mean axial velocity and its grains' mean height agree (∫ Σ v_z dt = Δ Σ h,
//! both in the sheath's frame), the identity that keeps a gap which starts empty from
//! having a negative mean axial velocity over its run.

use sealdem_sim::measure::seal::{Sample, SealObserver};
use sealdem_sim::scene::seal::build::build;
use sealdem_sim::scene::seal::design::SheathSurface;
use sealdem_sim::scene::seal::presets::preset;

const DURATION_S: f64 = 0.03;
/// Steps between the samples of the kinematic check.
const FINE: u64 = 10;

struct Outcome {
    last: Sample,
    /// Means over the samples, weighted by the grains in the sealed section.
    seal_vz: f64,
    seal_vtheta: f64,
    seal_grain_samples: u64,
    /// The kinematic check: the time integral of the sealed section's summed axial
    /// velocity (relative to the sheath) and the change of its grains' summed height.
    vz_integral: f64,
    height_change: f64,
}

/// Sum of the sealed section's grain heights above its bottom (sheath frame), m.
fn height_sum(s: &Sample) -> f64 {
    s.in_seal as f64 * s.seal_mean_height
}

fn run(name: &str) -> Outcome {
    let mut d = preset(name).expect("preset exists");
    d.run.duration_s = DURATION_S;
    let has_ribs = !matches!(d.sheath.surface, SheathSurface::Smooth);
    let mut scene = build(&d).expect("builds");
    let dt = scene.world.settings.dt;
    let total = (d.run.duration_s / dt).ceil() as u64;
    let every = ((d.run.sample_interval_s / dt).round() as u64).max(1);
    let mut obs = SealObserver::new(&scene);
    scene.world.prepare().expect("starts stable");
    // A second observer, sampled every `FINE` steps, for the kinematic check (its
    // accumulated loads and maps are not used).
    let mut fine = obs.clone();
    let first = fine.sample(&scene.world);
    let (mut vz_integral, mut prev, mut prev_t) = (0.0, first, scene.world.time);
    let mut samples = vec![obs.sample(&scene.world)];
    while scene.world.steps < total {
        if let Err(f) = scene.world.step() {
            panic!("{name}: the guard stopped the run: {f}");
        }
        obs.after_step(&mut scene.world);
        let step = scene.world.steps;
        if step.is_multiple_of(FINE) || step == total {
            let f = fine.sample(&scene.world);
            let t = scene.world.time;
            // Trapezoid rule on Σ v_z; no grain leaks or is crushed in these runs (the
            // last sample's counts say so), so nothing leaves the section but downwards.
            let sum_vz = |s: &Sample| s.in_seal as f64 * s.seal_mean_vz;
            vz_integral += 0.5 * (sum_vz(&prev) + sum_vz(&f)) * (t - prev_t);
            (prev, prev_t) = (f, t);
        }
        if step.is_multiple_of(every) || step == total {
            let s = obs.sample(&scene.world);
            assert!(s.balance_closes(), "{name}: count does not close: {s:?}");
            assert_eq!(
                s.seal_in_grooves + s.seal_in_clearance + s.seal_in_texture,
                s.in_seal,
                "{name}: the radial bands do not sum to the sealed section: {s:?}"
            );
            if !has_ribs {
                assert_eq!(s.seal_in_grooves, 0, "{name}: grooves without ribs: {s:?}");
            }
            samples.push(s);
        }
    }
    let n: u64 = samples.iter().map(|s| s.in_seal).sum();
    let w = |f: &dyn Fn(&Sample) -> f64| {
        samples.iter().map(|s| f(s) * s.in_seal as f64).sum::<f64>() / n.max(1) as f64
    };
    let last = *samples.last().unwrap();
    assert_eq!(
        last.leaked + last.crushed,
        0,
        "{name}: a grain leaked or was crushed"
    );
    Outcome {
        last,
        vz_integral,
        height_change: height_sum(&prev) - height_sum(&first),
        seal_vz: w(&|s| s.seal_mean_vz),
        seal_vtheta: w(&|s| s.seal_mean_vtheta),
        seal_grain_samples: n,
    }
}

#[test]
fn spiral_holds_less_in_the_gap_and_smooth_grains_co_rotate_and_climb() {
    let spiral = run("paper-sim-spiral");
    let smooth = run("paper-sim-smooth");
    eprintln!(
        "after {DURATION_S} s: gap mass spiral {:.4e} g, smooth {:.4e} g (ratio {:.3}); \
         sealed-section mean v_z spiral {:.4e} m/s, smooth {:.4e} m/s; \
         mean v_θ spiral {:.4e} m/s, smooth {:.4e} m/s; grain-samples {} / {}",
        spiral.last.gap_mass_g,
        smooth.last.gap_mass_g,
        spiral.last.gap_mass_g / smooth.last.gap_mass_g,
        spiral.seal_vz,
        smooth.seal_vz,
        spiral.seal_vtheta,
        smooth.seal_vtheta,
        spiral.seal_grain_samples,
        smooth.seal_grain_samples
    );
    // The sealed section's mean height and its mean axial velocity agree (both in the
    // sheath's frame): ∫ Σ v_z dt = Δ Σ h, to the trapezoid rule's error.
    for (name, o) in [("spiral", &spiral), ("smooth", &smooth)] {
        eprintln!(
            "{name}: ∫ Σ v_z dt = {:.6e} m, Δ Σ h = {:.6e} m",
            o.vz_integral, o.height_change
        );
        assert!(
            o.height_change > 0.0,
            "{name}: the section's grains did not rise"
        );
        assert!(
            (o.vz_integral - o.height_change).abs() < HEIGHT_TOLERANCE * o.height_change,
            "{name}: ∫ Σ v_z dt {:.6e} m against Δ Σ h {:.6e} m",
            o.vz_integral,
            o.height_change
        );
    }
    // Both gaps take grains in.
    assert!(smooth.last.gap_mass_g > 0.0 && spiral.last.gap_mass_g > 0.0);
    assert!(smooth.seal_grain_samples > 0 && spiral.seal_grain_samples > 0);
    // Clearly less mass in the gap with the spiral.
    assert!(
        spiral.last.gap_mass_g < SPIRAL_GAP_MASS_RATIO * smooth.last.gap_mass_g,
        "spiral {:.4e} g against smooth {:.4e} g",
        spiral.last.gap_mass_g,
        smooth.last.gap_mass_g
    );
    // Without ribs the grains in the sealed section climb and co-rotate with the bit.
    assert!(smooth.seal_vz > 0.0, "smooth v_z {:.4e}", smooth.seal_vz);
    assert!(
        smooth.seal_vtheta > 0.0,
        "smooth v_θ {:.4e}",
        smooth.seal_vtheta
    );
}

/// Largest spiral/smooth gap-mass ratio that counts as "clearly less" (measured at 30 ms:
/// 0.716, docs/paper-sim/gap_mass.csv).
const SPIRAL_GAP_MASS_RATIO: f64 = 0.8;

/// Largest relative difference between ∫ Σ v_z dt and Δ Σ h that the trapezoid rule at
/// `FINE` steps explains.
const HEIGHT_TOLERANCE: f64 = 1e-3;
