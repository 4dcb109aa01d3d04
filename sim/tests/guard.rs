//! The stability guard (spec §4): one scene built to trip each check, and scenes that must
//! not trip any. A failure must name the check, the step, the particle to blame (when one
//! is), and suggest a time step smaller than the one used; rerunning with the suggestion
//! (where the suggestion is the cure) must pass.

use std::f64::consts::PI;
use std::sync::mpsc;
use std::time::Duration;

use sealdem_sim::Vec3;
use sealdem_sim::boundary::Periodicity;
use sealdem_sim::geometry::{
    Cylinder, Motion, Oscillation, Plane, Rotation, Shape, SolidSide, Wall,
};
use sealdem_sim::integrate::{Check, GuardSettings, StabilityFailure};
use sealdem_sim::material::{Interaction, Material, RollingModel};
use sealdem_sim::particles::{Particle, ParticleSet};
use sealdem_sim::world::{MaterialSet, Settings, World};

fn glass() -> Material {
    Material::from_youngs("glass", 4.8e10, 0.2, 2800.0)
}

fn steel() -> Material {
    Material::from_youngs("steel", 2e11, 0.3, 7800.0).rigid()
}

fn it(restitution: f64, friction: f64) -> Interaction {
    Interaction {
        restitution,
        friction,
        rolling_friction: 0.0,
        rolling_model: RollingModel::None,
    }
}

fn grain(pos: Vec3, vel: Vec3, radius: f64) -> Particle {
    Particle {
        pos,
        vel,
        omega: Vec3::ZERO,
        radius,
        species: 0,
    }
}

fn floor() -> Wall {
    Wall::new("floor", Shape::Plane(Plane::new(Vec3::ZERO, Vec3::Z)), 0)
}

/// Particles alone: no walls, no periodicity.
fn free(ps: ParticleSet, mats: &MaterialSet, settings: Settings) -> World {
    World::new(ps, mats, vec![], Periodicity::default(), settings)
}

/// Runs until the guard fires (or `max_steps`), returning the failure.
fn run_to_failure(w: &mut World, max_steps: u64) -> Option<StabilityFailure> {
    for _ in 0..max_steps {
        if let Err(f) = w.step() {
            // The world keeps the failure and refuses to go on (compared field by field:
            // a non-finite value is not equal to itself).
            let same = |g: &StabilityFailure| {
                (g.check, g.step, g.particle) == (f.check, f.step, f.particle)
            };
            assert!(w.failure().is_some_and(same));
            assert!(
                w.step().is_err_and(|g| same(&g)),
                "a failed world stepped again"
            );
            assert_eq!(w.stability_report().status, "failed");
            return Some(f);
        }
    }
    None
}

fn common_checks(f: &StabilityFailure, check: Check, dt: f64) {
    assert_eq!(f.check, check, "wrong check fired: {f}");
    assert_eq!(f.dt, dt);
    assert!(
        f.suggested_dt > 0.0 && f.suggested_dt < dt,
        "suggested dt {} is not smaller than dt {dt}",
        f.suggested_dt
    );
    let text = f.to_string();
    assert!(
        text.contains(check.name()),
        "message does not name the check: {text}"
    );
    assert!(
        text.contains(&format!("step {}", f.step)),
        "message does not name the step: {text}"
    );
}

// ------------------------------------------------------------------------------------
// Overlap
// ------------------------------------------------------------------------------------

fn head_on(dt: f64, v: f64) -> World {
    let r = 0.01;
    let mats = MaterialSet::simple(glass(), glass(), it(0.9, 0.3));
    let mut ps = ParticleSet::new();
    ps.push(
        grain(Vec3::new(-r - 1e-4, 0.0, 0.0), Vec3::X * v, r),
        2800.0,
    );
    ps.push(
        grain(Vec3::new(r + 1e-4, 0.0, 0.0), -Vec3::X * v, r),
        2800.0,
    );
    free(
        ps,
        &mats,
        Settings {
            dt,
            ..Default::default()
        },
    )
}

#[test]
fn overlap_fires_on_fast_head_on_impact_with_huge_dt() {
    // 40 m/s glass on glass: the Hertz peak overlap is ≈ 8 % of the radius, resolved with
    // a small dt; with dt ≈ 1.5 T_R the spheres close 15 % of a radius per step and pass
    // 13 % into each other in the first step of contact.
    let v = 40.0;
    let probe = head_on(1.0, v);
    let tr = probe.rayleigh_dt();
    let dt = 0.15 * 0.01 / (2.0 * v);
    assert!(dt > 1.4 * tr, "dt {dt} T_R {tr}");
    let mut w = head_on(dt, v);
    let f = run_to_failure(&mut w, 1000).expect("overlap guard did not fire");
    common_checks(&f, Check::Overlap, dt);
    assert!(
        matches!(f.particle, Some(0) | Some(1)),
        "blames {:?}",
        f.particle
    );
    assert!(
        f.value > f.limit && f.limit == 0.1,
        "value {} limit {}",
        f.value,
        f.limit
    );
    // The first step with contact is the one that fires.
    let gap = 2e-4;
    let first_contact = (gap / (2.0 * v * dt)).ceil() as u64;
    assert_eq!(f.step, first_contact, "{f}");
    // With the suggested dt the impact is resolved and the peak overlap stays below 10 %.
    let mut ok = head_on(f.suggested_dt, v);
    let steps = (4.0 * gap / (2.0 * v) / f.suggested_dt) as u64 + 2000;
    ok.run_steps(steps).unwrap();
    let peak = ok.guard_stats.max_overlap_fraction;
    assert!(
        peak > 0.05 && peak < 0.1,
        "peak overlap at the suggested dt {peak}"
    );
}

// ------------------------------------------------------------------------------------
// Crushing (GuardSettings::crush): a pinched grain removed instead of a stopped run
// ------------------------------------------------------------------------------------

/// Pairs of soft grains (radii r and 0.7 r) closing head-on along x, one pair every 10 r
/// along y; pair k first touches at step `5 + 2k` with an overlap of `overlap` × 0.7 r (each
/// step closes `closing` × 0.7 r, more than `overlap`, so the step before is clear). The
/// grains are soft enough (G = 0.1 MPa) for that step to be a third of the Rayleigh step:
/// the contact's push on the larger grain is a gentle one.
fn pinch(pairs: usize, overlap: f64, closing: f64, crush: bool) -> World {
    let r = 1e-3;
    let rs = 0.7 * r;
    let v = 0.5;
    let dt = closing * rs / (2.0 * v);
    let soft = Material::from_shear("soft", 1e5, 0.3, 2800.0);
    let mats = MaterialSet::simple(soft.clone(), soft, it(0.5, 0.3));
    let mut ps = ParticleSet::new();
    for k in 0..pairs {
        let steps = (5 + 2 * k) as f64;
        let gap = steps * closing * rs - overlap * rs;
        let y = 10.0 * r * k as f64;
        ps.push(grain(Vec3::new(-r, y, 0.0), Vec3::X * v, r), 2800.0);
        ps.push(grain(Vec3::new(rs + gap, y, 0.0), -Vec3::X * v, rs), 2800.0);
    }
    free(
        ps,
        &mats,
        Settings {
            dt,
            guard: GuardSettings {
                crush,
                ..Default::default()
            },
            ..Default::default()
        },
    )
}

#[test]
fn crushing_removes_the_smaller_pinched_grain_and_the_run_goes_on() {
    // Without crushing the guard stops the run at the first step of contact.
    let mut w = pinch(1, 0.15, 0.2, false);
    let f = run_to_failure(&mut w, 20).expect("overlap guard did not fire");
    assert_eq!((f.check, f.step), (Check::Overlap, 5), "{f}");
    // With it, the smaller grain (id 1) is removed at the next step and counted.
    let mut w = pinch(1, 0.15, 0.2, true);
    w.run_steps(5).expect("crushing keeps the run going");
    assert_eq!(w.crushed.len(), 1);
    let c = w.crushed[0];
    assert_eq!(c.id, 1);
    assert!(
        c.overlap_fraction > 0.1 && c.overlap_fraction < 0.2,
        "{c:?}"
    );
    assert_eq!(c.mass, w.particles.mass[1]);
    assert_eq!(w.particles.len(), 2, "removed only at the next step");
    w.run_steps(20).expect("the large grain flies on");
    assert_eq!(w.particles.len(), 1);
    assert_eq!(w.particles.id[0], 0);
    let r = w.stability_report();
    assert_eq!((r.status, r.crushed_grains), ("ok", 1));
    assert!(r.max_overlap_fraction > 0.1, "{r:?}");
}

#[test]
fn crushing_does_not_hide_an_overlap_past_twice_the_limit() {
    let mut w = pinch(1, 0.25, 0.3, true);
    let f = run_to_failure(&mut w, 20).expect("overlap guard did not fire");
    assert_eq!((f.check, f.step), (Check::Overlap, 5), "{f}");
    assert!(f.message.contains("twice the limit"), "{f}");
    assert!(w.crushed.is_empty());
}

#[test]
fn crushing_stops_once_ten_grains_of_few_are_crushed() {
    // 22 grains: 1 % is less than 10, so ten may be crushed; the eleventh pinch stops the
    // run at pair 10's first contact, step 25.
    let mut w = pinch(11, 0.15, 0.2, true);
    let f = run_to_failure(&mut w, 100).expect("overlap guard did not fire");
    assert_eq!((f.check, f.step), (Check::Overlap, 25), "{f}");
    assert!(
        f.message.contains("10 grains have been crushed already"),
        "{f}"
    );
    assert_eq!(w.crushed.len(), 10);
    let ids: Vec<u32> = w.crushed.iter().map(|c| c.id).collect();
    assert_eq!(ids, (0..10).map(|k| 2 * k + 1).collect::<Vec<u32>>());
}

// ------------------------------------------------------------------------------------
// Move
// ------------------------------------------------------------------------------------

#[test]
fn move_fires_on_a_very_fast_grain() {
    let r = 1e-3;
    let v = 100.0;
    let dt = 2e-5; // 2 radii per step
    let mats = MaterialSet::simple(glass(), steel(), it(0.5, 0.3));
    let mut ps = ParticleSet::new();
    // A slow grain first, so the fast one is not particle 0.
    ps.push(grain(Vec3::new(0.0, 0.0, 0.0), Vec3::X * 0.1, r), 2800.0);
    ps.push(
        grain(Vec3::new(0.0, 0.01, 0.0), Vec3::new(v, 0.0, 0.0), r),
        2800.0,
    );
    let mut w = World::new(
        ps.clone(),
        &mats,
        vec![],
        Periodicity::default(),
        Settings {
            dt,
            ..Default::default()
        },
    );
    let f = run_to_failure(&mut w, 10).expect("move guard did not fire");
    common_checks(&f, Check::Move, dt);
    assert_eq!(f.particle, Some(1), "{f}");
    assert_eq!(f.step, 1, "{f}");
    assert!((f.value - v * dt / r).abs() < 1e-9, "{f}");
    assert!(f.suggested_dt <= 0.5 * r / v * (1.0 + 1e-12), "{f}");
    let mut ok = World::new(
        ps,
        &mats,
        vec![],
        Periodicity::default(),
        Settings {
            dt: f.suggested_dt,
            ..Default::default()
        },
    );
    ok.run_steps(100).unwrap();
}

// ------------------------------------------------------------------------------------
// Escape
// ------------------------------------------------------------------------------------

#[test]
fn escape_fires_when_a_fast_wall_sweeps_through_a_grain() {
    // A piston (plane) that moves 3 mm per step overtakes a resting 1 mm grain in one step:
    // the centre ends up behind the solid face without any overlap having been seen.
    let r = 1e-3;
    let mats = MaterialSet::simple(glass(), steel(), it(0.5, 0.3));
    let mut ps = ParticleSet::new();
    ps.push(grain(Vec3::new(0.0, 0.0, 0.05), Vec3::ZERO, r), 2800.0);
    ps.push(grain(Vec3::new(0.0, 0.0, 0.02), Vec3::ZERO, r), 2800.0);
    let dt = 1e-4;
    let amplitude = 0.05;
    let frequency = 100.0; // peak speed 2π f A ≈ 31 m/s, 3 mm per step
    let piston = Wall::new(
        "piston",
        Shape::Plane(Plane::new(Vec3::new(0.0, 0.0, 0.0), Vec3::Z)),
        0,
    )
    .with_motion(Motion {
        rotation: None,
        translation: Some(Oscillation {
            amplitude,
            frequency,
            direction: Vec3::Z,
            phase: 0.0,
        }),
    });
    let mut w = World::new(
        ps,
        &mats,
        vec![piston],
        Periodicity::default(),
        Settings {
            dt,
            ..Default::default()
        },
    );
    let f = run_to_failure(&mut w, 100).expect("escape guard did not fire");
    common_checks(&f, Check::Escape, dt);
    // The lower grain (id 1) is swept first.
    assert_eq!(f.particle, Some(1), "{f}");
    assert!(f.message.contains("piston"), "{f}");
    // The piston face passes z = 0.02 − r within the first steps: z(t) = A sin(2π f t).
    let t_hit = ((0.02 - r) / amplitude).asin() / (2.0 * PI * frequency);
    let step_hit = (t_hit / dt).ceil() as u64;
    assert!(
        f.step >= step_hit && f.step <= step_hit + 1,
        "{f} (expected about step {step_hit})"
    );
    assert!(f.value > 0.0, "escape depth {}", f.value);
}

#[test]
fn escape_fires_when_a_grain_is_driven_through_a_soft_bore() {
    // A grain fired outwards at a soft bore; the overlap check is switched off (its limit
    // set above one radius) so that the grain's centre reaches the solid.
    let r = 1e-3;
    let soft_wall = Material::from_youngs("rubber", 1e6, 0.45, 1200.0);
    let mats = MaterialSet::simple(glass(), soft_wall, it(0.5, 0.0));
    let mut ps = ParticleSet::new();
    ps.push(
        grain(Vec3::new(0.0, 0.0, 0.01), Vec3::new(0.0, 0.5, 0.0), r),
        2800.0,
    );
    ps.push(
        grain(Vec3::new(5e-3, 0.0, 0.01), Vec3::new(80.0, 0.0, 0.0), r),
        2800.0,
    );
    let bore = Wall::new(
        "bore",
        Shape::Cylinder(Cylinder::new(
            Vec3::ZERO,
            Vec3::Z,
            0.02,
            0.05,
            SolidSide::Outside,
        )),
        0,
    );
    let dt = 1e-7;
    let settings = Settings {
        dt,
        guard: GuardSettings {
            max_overlap_fraction: 5.0,
            ..Default::default()
        },
        ..Default::default()
    };
    let mut w = World::new(ps, &mats, vec![bore], Periodicity::default(), settings);
    let f = run_to_failure(&mut w, 200_000).expect("escape guard did not fire");
    common_checks(&f, Check::Escape, dt);
    assert_eq!(f.particle, Some(1), "{f}");
    assert!(f.message.contains("bore"), "{f}");
    // Centre crossed r_bore = 20 mm: about (20 − 5) mm / 80 m/s after the start.
    let t = f.time;
    assert!(t > 0.015 / 80.0 && t < 1.5 * 0.016 / 80.0, "{f}");
}

// ------------------------------------------------------------------------------------
// Non-finite
// ------------------------------------------------------------------------------------

/// A NaN initial velocity is caught before the first step (step 0), and the grain that
/// carries it is blamed, not the grain it touches (the NaN would reach that one's force
/// first, and it has the lower index).
#[test]
fn non_finite_fires_on_a_nan_initial_velocity() {
    let r = 1e-3;
    let mats = MaterialSet::simple(glass(), steel(), it(0.5, 0.3));
    let mut ps = ParticleSet::new();
    ps.push(grain(Vec3::new(0.0, 0.0, r), Vec3::ZERO, r), 2800.0);
    ps.push(
        grain(
            Vec3::new(2.0 * r - 1e-7, 0.0, r),
            Vec3::new(f64::NAN, 0.0, 0.0),
            r,
        ),
        2800.0,
    );
    ps.push(grain(Vec3::new(0.02, 0.0, r), Vec3::ZERO, r), 2800.0);
    let dt = 1e-6;
    let mut w = World::new(
        ps,
        &mats,
        vec![floor()],
        Periodicity::default(),
        Settings {
            dt,
            gravity: Vec3::new(0.0, 0.0, -9.81),
            ..Default::default()
        },
    );
    let f = run_to_failure(&mut w, 10).expect("non-finite guard did not fire");
    common_checks(&f, Check::NonFinite, dt);
    assert_eq!(f.particle, Some(1), "{f}");
    assert_eq!(f.step, 0, "{f}");
}

/// A NaN born during the run: two grains generated at the same centre have no contact
/// normal; the force is NaN and the step that uses it must stop.
#[test]
fn non_finite_fires_when_a_force_becomes_nan() {
    let r = 1e-3;
    let mats = MaterialSet::simple(glass(), steel(), it(0.5, 0.3));
    let mut ps = ParticleSet::new();
    ps.push(grain(Vec3::new(0.05, 0.0, 0.0), Vec3::ZERO, r), 2800.0);
    ps.push(grain(Vec3::new(0.0, 0.0, 0.0), Vec3::ZERO, r), 2800.0);
    ps.push(grain(Vec3::new(0.0, 0.0, 0.0), Vec3::ZERO, 0.5 * r), 2800.0);
    let dt = 1e-7;
    let settings = Settings {
        dt,
        guard: GuardSettings {
            max_overlap_fraction: f64::INFINITY,
            ..Default::default()
        },
        ..Default::default()
    };
    let mut w = World::new(ps, &mats, vec![], Periodicity::default(), settings);
    let f = run_to_failure(&mut w, 10).expect("non-finite guard did not fire");
    common_checks(&f, Check::NonFinite, dt);
    assert!(matches!(f.particle, Some(1) | Some(2)), "{f}");
    assert_eq!(f.step, 1, "{f}");
}

/// Regression: a non-finite initial position (bad input that slipped past validation)
/// must be reported as non-finite, not hang the first neighbour build (an infinite
/// coordinate made the grid sizing loop forever) or panic.
#[test]
fn non_finite_initial_position_is_reported_not_a_hang() {
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let (tx, rx) = mpsc::channel();
        std::thread::spawn(move || {
            let r = 1e-3;
            let mats = MaterialSet::simple(glass(), steel(), it(0.5, 0.3));
            let mut ps = ParticleSet::new();
            ps.push(grain(Vec3::new(0.0, 0.0, r), Vec3::ZERO, r), 2800.0);
            ps.push(grain(Vec3::new(0.01, bad, r), Vec3::ZERO, r), 2800.0);
            let mut w = World::new(
                ps,
                &mats,
                vec![floor()],
                Periodicity::default(),
                Settings::default(),
            );
            let _ = tx.send(run_to_failure(&mut w, 10));
        });
        let f = rx
            .recv_timeout(Duration::from_secs(20))
            .unwrap_or_else(|e| panic!("a position with y = {bad} hangs or panics the engine: {e}"))
            .expect("non-finite guard did not fire");
        assert_eq!(f.check, Check::NonFinite, "y = {bad}: {f}");
        assert_eq!(f.particle, Some(1), "y = {bad}: {f}");
    }
}

// ------------------------------------------------------------------------------------
// Energy growth
// ------------------------------------------------------------------------------------

/// An elastic (e = 1) glass bead resting on a rigid floor at its static Hertz overlap.
/// Returns the world and ω = √(S/m) of the contact (S = 2 E* √(R δ)).
fn resting_bead(dt_times_omega: f64) -> (World, f64) {
    let r: f64 = 5e-3;
    let m = 2800.0 * 4.0 / 3.0 * PI * r * r * r;
    let e_star = glass().youngs_modulus / (1.0 - 0.04);
    let d = (m * 9.81 / (4.0 / 3.0 * e_star * r.sqrt())).powf(2.0 / 3.0);
    let omega = (2.0 * e_star * (r * d).sqrt() / m).sqrt();
    let mats = MaterialSet::simple(glass(), steel(), it(1.0, 0.0));
    let mut ps = ParticleSet::new();
    // A tiny kick seeds the contact vibration.
    ps.push(
        grain(Vec3::new(0.0, 0.0, r - d), Vec3::new(0.0, 0.0, 1e-6), r),
        2800.0,
    );
    let w = World::new(
        ps,
        &mats,
        vec![floor()],
        Periodicity::default(),
        Settings {
            dt: dt_times_omega / omega,
            gravity: Vec3::new(0.0, 0.0, -9.81),
            ..Default::default()
        },
    );
    (w, omega)
}

/// Velocity Verlet on a contact of frequency ω is stable for ω dt < 2 and amplifies the
/// vibration every step beyond. Just past the limit (ω dt = 2.05) the overlap stays tiny
/// (10⁻⁵ of the radius) and nothing moves far: only the energy check can see it.
#[test]
fn energy_growth_fires_just_past_the_verlet_stability_limit() {
    let (mut w, _) = resting_bead(2.05);
    let dt = w.settings.dt;
    let f = run_to_failure(&mut w, 100_000).expect("energy guard did not fire");
    common_checks(&f, Check::EnergyGrowth, dt);
    assert_eq!(
        f.particle, None,
        "energy growth blames no single particle: {f}"
    );
    assert!(f.value > f.limit && f.limit == 0.1, "{f}");
    assert_eq!(
        f.step % w.settings.guard.energy_every,
        0,
        "fired off the check cadence: {f}"
    );
    assert!(
        w.guard_stats.max_overlap_fraction < 1e-3,
        "overlap {}",
        w.guard_stats.max_overlap_fraction
    );
    assert!(
        w.guard_stats.max_move_fraction < 1e-3,
        "move {}",
        w.guard_stats.max_move_fraction
    );
    // With the suggested dt the bead rests quietly.
    let (mut ok, omega) = resting_bead(1.0);
    ok.settings.dt = f.suggested_dt;
    ok.run_steps(20_000).unwrap();
    assert!(
        ok.energy.worst_growth < 1e-3,
        "growth {} at the suggested dt",
        ok.energy.worst_growth
    );
    assert!(f.suggested_dt * omega < 2.0);
}

/// The false-positive side of the same limit: just below it (ω dt = 1.9, still twelve
/// Rayleigh steps) Verlet is stable and the guard stays quiet for a long run.
#[test]
fn energy_growth_stays_quiet_just_below_the_verlet_stability_limit() {
    let (mut w, _) = resting_bead(1.9);
    assert!(w.settings.dt > 10.0 * w.rayleigh_dt());
    w.run_steps(100_000).unwrap();
    assert!(
        w.energy.worst_growth < 1e-3,
        "growth {}",
        w.energy.worst_growth
    );
}

// ------------------------------------------------------------------------------------
// No false positives
// ------------------------------------------------------------------------------------

/// A bed settling in a bore on a vibrating floor while the bore rotates: the walls do
/// work on the grains all the time; the energy check must not take that for growth.
#[test]
fn settling_bed_with_working_walls_does_not_trip() {
    let g = Material::from_shear("grain", 2e6, 0.3, 2500.0);
    let mats = MaterialSet::simple(g.clone(), steel(), it(0.5, 0.5));
    let mut ps = ParticleSet::new();
    let r: f64 = 0.8e-3;
    let rb: f64 = 10e-3;
    let s = 2.1 * r;
    let mut k = 0u64;
    let mut z = r + 1e-4;
    while ps.len() < 600 {
        let mut y = -rb;
        while y < rb {
            let mut x = -rb;
            while x < rb {
                if (x * x + y * y).sqrt() < rb - 1.2 * r {
                    let jitter = ((k * 7919) % 13) as f64 / 13.0 * 0.05 * r;
                    let rad = r * (0.75 + 0.25 * (((k * 104729) % 17) as f64 / 17.0));
                    ps.push(
                        grain(Vec3::new(x + jitter, y - jitter, z), Vec3::ZERO, rad),
                        2500.0,
                    );
                    k += 1;
                }
                x += s;
            }
            y += s;
        }
        z += s;
    }
    let shaker =
        Wall::new("shaker", Shape::Plane(Plane::new(Vec3::ZERO, Vec3::Z)), 0).with_motion(Motion {
            rotation: None,
            translation: Some(Oscillation {
                amplitude: 0.5e-3,
                frequency: 40.0,
                direction: Vec3::Z,
                phase: 0.0,
            }),
        });
    let bore = Wall::new(
        "bore",
        Shape::Cylinder(Cylinder::new(
            -0.01 * Vec3::Z,
            Vec3::Z,
            rb,
            0.1,
            SolidSide::Outside,
        )),
        0,
    )
    .with_motion(Motion {
        rotation: Some(Rotation {
            origin: Vec3::ZERO,
            axis: Vec3::Z,
            omega: 30.0,
        }),
        translation: None,
    });
    let dt = 0.2 * g.rayleigh_dt(0.75 * r);
    let mut w = World::new(
        ps,
        &mats,
        vec![shaker, bore],
        Periodicity::default(),
        Settings {
            dt,
            gravity: Vec3::new(0.0, 0.0, -9.81),
            ..Default::default()
        },
    );
    let steps = (0.2 / dt) as u64;
    let res = w.run_steps(steps);
    let e = w.energy;
    eprintln!(
        "bed: {steps} steps, wall work {:.3e} J, scale {:.3e} J, worst growth {:.3e}",
        e.wall_work, e.scale, e.worst_growth
    );
    res.unwrap();
    assert!(w.wall_contacts > 50, "the bed is not on its walls");
    // The walls did work comparable to the energy scale, so ignoring it would have fired.
    assert!(
        e.wall_work.abs() > 0.2 * e.scale,
        "wall work {:.3e} vs scale {:.3e}",
        e.wall_work,
        e.scale
    );
    assert!(e.worst_growth < 0.5 * w.settings.guard.energy_tolerance);
}

/// A resolved impact (e = 0.9) at a sensible dt does not trip the energy
/// check either: its accounting error is far below the tolerance.
#[test]
fn impacts_at_a_sound_dt_do_not_trip() {
    let v = 5.0;
    let mut w = head_on(1.0, v);
    let tr = w.rayleigh_dt();
    w.settings.dt = 0.2 * tr;
    w.settings.guard.energy_every = 1;
    w.run_steps(20_000).unwrap();
    assert!(
        w.energy.worst_growth < 1e-3,
        "growth {}",
        w.energy.worst_growth
    );
}

/// A chute: grains on a floor, periodic along the slope, gravity tilted 30° into +x. The
/// grains speed up downhill; the energy they gain is gravity's work along the periodic
/// axis, which has no potential (the wrap would make it jump) but is a source all the same.
#[test]
fn periodic_chute_under_tilted_gravity_does_not_trip() {
    let g = Material::from_shear("grain", 2e6, 0.3, 2500.0);
    let mats = MaterialSet::simple(g.clone(), steel(), it(0.5, 0.3));
    let r = 0.8e-3;
    let s = 2.1 * r;
    let (lx, ly) = (20.0 * s, 8.0 * s);
    let mut ps = ParticleSet::new();
    for iz in 0..4 {
        for iy in 0..8 {
            for ix in 0..20 {
                let k = (ix * 31 + iy * 17 + iz * 7) % 11;
                let rad = r * (0.8 + 0.02 * k as f64);
                let x = Vec3::new(
                    (ix as f64 + 0.5) * s,
                    (iy as f64 + 0.5) * s,
                    r + 1e-5 + iz as f64 * s,
                );
                ps.push(grain(x, Vec3::ZERO, rad), 2500.0);
            }
        }
    }
    let per = Periodicity {
        axes: [Some((0.0, lx)), Some((0.0, ly)), None],
        sector: None,
    };
    let theta = 30f64.to_radians();
    let dt = 0.2 * g.rayleigh_dt(0.8 * r);
    let mut w = World::new(
        ps,
        &mats,
        vec![floor()],
        per,
        Settings {
            dt,
            gravity: Vec3::new(9.81 * theta.sin(), 0.0, -9.81 * theta.cos()),
            ..Default::default()
        },
    );
    let steps = (0.1 / dt) as u64;
    let res = w.run_steps(steps);
    let mean_vx = w.particles.vel.iter().map(|v| v.x).sum::<f64>() / w.particles.len() as f64;
    eprintln!(
        "chute: {steps} steps, mean vx {mean_vx:.3} m/s, worst growth {:.3e}, {:?}",
        w.energy.worst_growth,
        res.as_ref().err().map(|f| f.to_string())
    );
    res.unwrap();
    // The flow did accelerate (so the test would have seen an unaccounted gain).
    assert!(mean_vx > 0.1, "mean downhill speed {mean_vx}");
    assert!(w.energy.worst_growth < 0.5 * w.settings.guard.energy_tolerance);
}

/// A force that overflows the half kick at the step two grains first touch (grains of
/// next to no mass: F/m passes f64's largest value): one `step` at a time, the second half
/// kick of that step fails; in `World::run_steps`, where that half kick is left to the
/// next step's drift loop, the same failure is reported, naming the same step and grain.
#[test]
fn non_finite_in_a_deferred_half_kick_names_the_same_step() {
    let r = 1.0;
    let feather = Material::from_youngs("feather", 4.8e10, 0.2, 1e-300);
    let mats = MaterialSet::simple(feather, steel(), it(0.5, 0.3));
    let dt = 1e-3;
    let make = || {
        let mut ps = ParticleSet::new();
        // 1 mm apart, closing at 200 m/s: 0.2 m (a fifth of a radius) in one step.
        ps.push(
            grain(Vec3::new(-r - 0.5e-3, 0.0, 0.0), Vec3::X * 100.0, r),
            1e-300,
        );
        ps.push(
            grain(Vec3::new(r + 0.5e-3, 0.0, 0.0), -Vec3::X * 100.0, r),
            1e-300,
        );
        let settings = Settings {
            dt,
            gravity: Vec3::ZERO,
            guard: GuardSettings {
                max_overlap_fraction: f64::INFINITY,
                ..Default::default()
            },
            ..Default::default()
        };
        free(ps, &mats, settings)
    };
    let mut w = make();
    assert!(w.particles.inv_mass[0] > 1e299 && w.particles.inv_inertia[0].is_finite());
    let f = run_to_failure(&mut w, 20).expect("non-finite guard did not fire");
    common_checks(&f, Check::NonFinite, dt);
    assert!(
        f.message.starts_with("velocity is not finite"),
        "not the half kick's: {f}"
    );
    let every = GuardSettings::default().energy_every;
    assert!(
        f.step < 19 && f.step % every != 0,
        "a step whose half kick run_steps would not defer: {f}"
    );
    let mut w = make();
    let g = w
        .run_steps(20)
        .expect_err("non-finite guard did not fire in run_steps");
    assert_eq!(
        (g.check, g.step, g.particle, &g.message),
        (f.check, f.step, f.particle, &f.message),
        "{g} against {f}"
    );
    assert!(w.failure().is_some(), "the world does not keep the failure");
}
