//! Results are bitwise identical for 1, 2 and 4 threads: a polydisperse bed of a few
//! thousand spheres settling onto a rotating floor with friction and rolling friction
//! (constant-torque and EPSD models, and both mixed), periodic in x and y, run for a few
//! hundred steps including several neighbour rebuilds with reordering. Every position,
//! velocity, angular velocity, contact force and torque, every wall load and the energy
//! account are compared with `to_bits`.
#![cfg(feature = "parallel")]

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sealdem_sim::Vec3;
use sealdem_sim::boundary::Periodicity;
use sealdem_sim::contact::NormalClip;
use sealdem_sim::geometry::{Motion, Plane, Rotation, Shape, Wall};
use sealdem_sim::material::{Interaction, Material, RollingModel};
use sealdem_sim::particles::{Particle, ParticleSet};
use sealdem_sim::world::{MaterialSet, Settings, World};

const STEPS: u64 = 400;

/// Two species so that per-pair parameters differ; `models` gives the rolling model of
/// species 0 and 1 (pairs and walls alike).
fn materials(models: [RollingModel; 2]) -> MaterialSet {
    let grain = Material::from_shear("grain", 1e7, 0.3, 2500.0);
    let floor = Material::from_youngs("steel", 2e11, 0.3, 7800.0);
    let it = |m: RollingModel, mu_r: f64| Interaction {
        restitution: 0.4,
        friction: 0.5,
        rolling_friction: mu_r,
        rolling_model: m,
    };
    let a = it(models[0], 0.1);
    let b = it(models[1], 0.05);
    MaterialSet {
        species: vec![grain.clone(), grain],
        wall_materials: vec![floor],
        pp: vec![a, a, a, b],
        pw: vec![a, b],
    }
}

fn scene(models: [RollingModel; 2], clip: NormalClip) -> World {
    let mut rng = ChaCha8Rng::seed_from_u64(2024);
    // Large grains (0.9–1 mm) on a cubic lattice with small gaps, smaller ones (0.55–0.7 mm)
    // in the cube centres: polydisperse, dense, many pairs within the skin from the start.
    let s = 2.02e-3;
    let (nx, ny) = (12, 10);
    let (lx, ly) = (nx as f64 * s, ny as f64 * s);
    let mut ps = ParticleSet::new();
    let add = |ps: &mut ParticleSet, rng: &mut ChaCha8Rng, pos: Vec3, r: f64| {
        let v = Vec3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.5..0.5),
        );
        let w = Vec3::new(
            rng.random_range(-300.0..300.0),
            rng.random_range(-300.0..300.0),
            rng.random_range(-300.0..300.0),
        );
        ps.push(
            Particle {
                pos,
                vel: v,
                omega: w,
                radius: r,
                species: (rng.random::<f64>() < 0.4) as u16,
            },
            2500.0,
        );
    };
    let mut iz = 0;
    while ps.len() < 3000 {
        for iy in 0..ny {
            for ix in 0..nx {
                let r = rng.random_range(0.9e-3..1.0e-3);
                // The bottom layer starts pressed into the floor.
                let z = if iz == 0 {
                    0.98 * r
                } else {
                    1e-3 + iz as f64 * s
                };
                let x = Vec3::new((ix as f64 + 0.5) * s, (iy as f64 + 0.5) * s, z);
                add(&mut ps, &mut rng, x, r);
                let r = rng.random_range(0.55e-3..0.7e-3);
                let x = Vec3::new(ix as f64 * s, iy as f64 * s, 1e-3 + (iz as f64 + 0.5) * s);
                add(&mut ps, &mut rng, x, r);
            }
        }
        iz += 1;
    }
    let floor =
        Wall::new("floor", Shape::Plane(Plane::new(Vec3::ZERO, Vec3::Z)), 0).with_motion(Motion {
            rotation: Some(Rotation {
                origin: Vec3::new(0.5 * lx, 0.5 * ly, 0.0),
                axis: Vec3::Z,
                omega: 40.0,
            }),
            translation: None,
        });
    let per = Periodicity {
        axes: [Some((0.0, lx)), Some((0.0, ly)), None],
        sector: None,
    };
    let mats = materials(models);
    let g = Material::from_shear("grain", 1e7, 0.3, 2500.0);
    let settings = Settings {
        dt: 0.2 * g.rayleigh_dt(0.55e-3),
        gravity: Vec3::new(0.0, 0.0, -9.81),
        clip,
        ..Default::default()
    };
    World::new(ps, &mats, vec![floor], per, settings)
}

/// Everything a run produces, as bits.
#[derive(PartialEq, Debug)]
struct Snapshot {
    id: Vec<u32>,
    vectors: Vec<[u64; 3]>,
    scalars: Vec<u64>,
    builds: u64,
    pairs: usize,
}

fn bits(v: Vec3) -> [u64; 3] {
    [v.x.to_bits(), v.y.to_bits(), v.z.to_bits()]
}

fn run(threads: usize, models: [RollingModel; 2]) -> Snapshot {
    run_with(threads, models, &Options::default()).0
}

/// How [`run_with`] departs from the defaults.
#[derive(Clone, Copy, Debug, Default)]
struct Options {
    /// The active pairs' margin, a fraction of the skin.
    margin: Option<f64>,
    /// Every grain's velocity and spin cut a thousandfold halfway.
    calm: bool,
    /// The scalar pair kernel instead of the four-lane one.
    scalar: bool,
    clip: NormalClip,
    /// Steps taken `stretch` at a time by `World::run_steps` (0: one `step` at a time).
    stretch: u64,
}

/// How a run used the active pairs: steps that evaluated them, refreshes, and the fewest
/// active pairs against the full list's pairs at that step.
#[derive(Debug, Default)]
struct ActiveUse {
    steps: u64,
    refreshes: u64,
    fewest: Option<(usize, usize)>,
}

/// Every grain's velocity and spin cut a thousandfold.
fn calm_down(w: &mut World) {
    let p = &mut w.particles;
    for v in p.vel.iter_mut().chain(p.omega.iter_mut()) {
        *v *= 1e-3;
    }
}

/// A run on `threads` threads with the options `o`.
fn run_with(threads: usize, models: [RollingModel; 2], o: &Options) -> (Snapshot, ActiveUse) {
    let (margin, calm) = (o.margin, o.calm);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        assert_eq!(rayon::current_num_threads(), threads);
        let mut w = scene(models, o.clip);
        w.lanes = !o.scalar;
        if let Some(m) = margin {
            w.neighbours.active_margin = m;
        }
        let mut used = ActiveUse::default();
        let mut k = 0;
        while o.stretch > 0 && k < STEPS {
            // Stretches end at the calming, and at the end.
            let until = if calm && k < STEPS / 2 {
                STEPS / 2
            } else {
                STEPS
            };
            let n = o.stretch.min(until - k);
            w.run_steps(n).unwrap();
            k += n;
            if calm && k == STEPS / 2 {
                calm_down(&mut w);
            }
        }
        for k in 0..if o.stretch > 0 { 0 } else { STEPS } {
            if calm && k == STEPS / 2 {
                calm_down(&mut w);
            }
            w.step().unwrap();
            let a = &w.neighbours.active;
            if a.valid {
                used.steps += 1;
                let now = (a.list.len(), w.neighbours.pairs.len());
                if used.fewest.is_none_or(|f| now.0 < f.0) {
                    used.fewest = Some(now);
                }
            }
        }
        used.refreshes = w.neighbours.active.refreshes;
        let p = &w.particles;
        let mut vectors = Vec::new();
        for field in [&p.pos, &p.vel, &p.omega, &p.force, &p.torque] {
            vectors.extend(field.iter().map(|&v| bits(v)));
        }
        for l in &w.wall_loads {
            vectors.push(bits(l.force));
            vectors.push(bits(l.torque));
        }
        let e = &w.energy;
        let mut scalars: Vec<u64> = [
            e.kinetic,
            e.rotational,
            e.elastic,
            e.potential,
            e.wall_work,
            e.worst_growth,
            w.guard_stats.max_overlap_fraction,
            w.guard_stats.max_move_fraction,
        ]
        .iter()
        .map(|x| x.to_bits())
        .collect();
        scalars.extend(w.wall_loads.iter().map(|l| l.axial_torque.to_bits()));
        scalars.push(w.pair_contacts as u64);
        scalars.push(w.wall_contacts as u64);
        (
            Snapshot {
                id: p.id.clone(),
                vectors,
                scalars,
                builds: w.neighbours.builds,
                pairs: w.neighbours.pairs.len(),
            },
            used,
        )
    })
}

/// Asserts two snapshots equal, naming the first vector entry or the scalars that differ
/// (a whole snapshot is too long to print).
fn assert_same(one: &Snapshot, other: &Snapshot, what: &str) {
    let first = one
        .vectors
        .iter()
        .zip(&other.vectors)
        .position(|(a, b)| a != b);
    assert!(
        first.is_none(),
        "{what}: vector entry {} of {} differs",
        first.unwrap_or(0),
        one.vectors.len()
    );
    assert_eq!(one.scalars, other.scalars, "{what}: scalars differ");
    assert!(one == other, "{what}: the snapshots differ");
}

fn check(models: [RollingModel; 2]) {
    let t0 = std::time::Instant::now();
    let one = run(1, models);
    eprintln!(
        "{models:?}: {} grains, {} pairs listed, {} touching, {} wall contacts, {} builds ({:.1} s for one run)",
        one.id.len(),
        one.pairs,
        one.scalars[one.scalars.len() - 2],
        one.scalars[one.scalars.len() - 1],
        one.builds,
        t0.elapsed().as_secs_f64()
    );
    // The scene is big enough to be split: several particle and pair chunks, several
    // rebuilds (each reorders).
    assert!(one.id.len() >= 3000);
    assert!(
        one.pairs > 3 * sealdem_sim::world::PAIR_CHUNK,
        "only {} pairs",
        one.pairs
    );
    assert!(one.builds >= 4, "only {} neighbour builds", one.builds);
    assert!(
        one.scalars[one.scalars.len() - 2] > 1000,
        "too few touching pairs"
    );
    for threads in [2, 4] {
        let other = run(threads, models);
        assert_eq!(
            one.id, other.id,
            "{models:?}: particle order differs with {threads} threads"
        );
        assert_eq!(
            one.builds, other.builds,
            "{models:?}: rebuild count differs with {threads} threads"
        );
        assert_same(&one, &other, &format!("{models:?} with {threads} threads"));
    }
}

#[test]
fn constant_torque_bed_is_bitwise_identical_for_1_2_4_threads() {
    check([RollingModel::ConstantTorque; 2]);
}

#[test]
fn epsd_bed_is_bitwise_identical_for_1_2_4_threads() {
    check([RollingModel::Epsd; 2]);
}

#[test]
fn mixed_rolling_bed_is_bitwise_identical_for_1_2_4_threads() {
    check([RollingModel::ConstantTorque, RollingModel::Epsd]);
}

/// The active pairs (`NeighbourList::active_margin`) change no bit: every margin gives the
/// results of the full list, on one thread and on two, while the list is refreshed, and is
/// off while the grains move fast and on once they have been calmed halfway.
#[test]
fn active_pairs_change_no_bit() {
    let models = [RollingModel::ConstantTorque, RollingModel::Epsd];
    let calm = |margin| Options {
        margin: Some(margin),
        calm: true,
        ..Default::default()
    };
    let (full, unused) = run_with(1, models, &calm(0.0));
    assert_eq!(unused.steps, 0, "margin 0 must evaluate the full list");
    for (threads, margin) in [(1, 0.1), (2, 0.1), (1, 0.02), (2, 0.5)] {
        let (got, used) = run_with(threads, models, &calm(margin));
        eprintln!("margin {margin}, {threads} threads: {used:?} of {STEPS} steps");
        assert!(
            used.refreshes >= 3 && used.steps >= 20,
            "margin {margin}: the active pairs were hardly used ({used:?})"
        );
        let (fewest, listed) = used.fewest.expect("used");
        assert!(
            (fewest as f64) < 0.9 * listed as f64,
            "margin {margin}: the active list never left out a tenth of the pairs ({used:?})"
        );
        if margin <= 0.1 {
            assert!(
                used.steps < STEPS,
                "margin {margin}: the full list was never evaluated for fast grains ({used:?})"
            );
        }
        assert_eq!(full.id, got.id, "margin {margin}, {threads} threads: order");
        assert_same(
            &full,
            &got,
            &format!("margin {margin}, {threads} threads, against the full list"),
        );
    }
}

/// The four-lane pair kernel (`World::lanes`, AVX) changes no bit against the scalar one:
/// without rolling resistance, with both models mixed, with tension clipped, on the full
/// list and on the active pairs, on one thread and on two.
#[test]
fn lane_kernel_changes_no_bit() {
    if !sealdem_sim::force_pass::lanes_available() {
        eprintln!("this CPU has no AVX: the lane kernel never runs here");
        return;
    }
    let none = [RollingModel::None; 2];
    let mixed = [RollingModel::ConstantTorque, RollingModel::Epsd];
    let cases = [
        (none, NormalClip::AllowAttractive, Some(0.0), 1),
        (none, NormalClip::AllowAttractive, Some(0.1), 2),
        (mixed, NormalClip::AllowAttractive, Some(0.1), 1),
        (mixed, NormalClip::ClipAtZero, Some(0.0), 2),
    ];
    for (models, clip, margin, threads) in cases {
        let o = Options {
            margin,
            calm: true,
            clip,
            ..Default::default()
        };
        let (scalar, _) = run_with(threads, models, &Options { scalar: true, ..o });
        let (lanes, _) = run_with(threads, models, &o);
        let what = format!("{models:?}, {clip:?}, margin {margin:?}, {threads} threads");
        assert!(
            scalar.scalars[scalar.scalars.len() - 2] > 300,
            "{what}: too few touching pairs ({})",
            scalar.scalars[scalar.scalars.len() - 2]
        );
        assert_eq!(scalar.id, lanes.id, "{what}: order");
        assert_same(&scalar, &lanes, &format!("{what}: lanes against scalar"));
    }
}

/// `World::run_steps` leaves each step's second half kick to the next step's drift loop:
/// the same bits as one `step` at a time, for stretches that do and do not end at the
/// energy checks (every 50th step), on one thread and on two, with the calming halfway.
#[test]
fn run_steps_changes_no_bit() {
    let models = [RollingModel::ConstantTorque, RollingModel::Epsd];
    let base = Options {
        margin: Some(0.1),
        calm: true,
        ..Default::default()
    };
    let one_by_one = run_with(1, models, &base).0;
    for (threads, stretch) in [(1, 7), (2, 7), (1, 64), (2, 200)] {
        let got = run_with(threads, models, &Options { stretch, ..base }).0;
        assert_eq!(one_by_one.id, got.id, "stretch {stretch}: order");
        assert_same(
            &one_by_one,
            &got,
            &format!("stretches of {stretch} steps on {threads} threads"),
        );
    }
}

/// A gas without walls gathers its pairs' results pair by pair (`scatter_pair_results`),
/// not particle by particle: the same bits as the same gas with a plane far below it, which
/// no grain reaches but which sends every grain through the per-particle gather and its
/// wall loop; on one thread and on two.
#[test]
fn wall_less_gather_changes_no_bit() {
    use sealdem_sim::scene::bench;
    let run = |threads: usize, with_wall: bool| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let gas = bench::dilute_gas(6000, 11);
            let walls = if with_wall {
                let far = Plane::new(Vec3::new(0.0, 0.0, -1.0), Vec3::Z);
                vec![Wall::new("far", Shape::Plane(far), 0)]
            } else {
                vec![]
            };
            let mut w = World::new(
                gas.particles.clone(),
                &bench::materials(),
                walls,
                gas.periodicity.clone(),
                gas.settings.clone(),
            );
            let mut touching = 0;
            for _ in 0..30 {
                w.run_steps(10).unwrap();
                touching += w.pair_contacts;
            }
            assert!(touching > 30, "too few touching pairs ({touching})");
            assert!(w.neighbours.builds >= 4, "{} builds", w.neighbours.builds);
            let p = &w.particles;
            let mut v = Vec::new();
            for field in [&p.pos, &p.vel, &p.omega, &p.force, &p.torque] {
                v.extend(field.iter().map(|&x| bits(x)));
            }
            (p.id.clone(), v)
        })
    };
    let walled = run(1, true);
    for threads in [1, 2] {
        let free = run(threads, false);
        assert_eq!(walled.0, free.0, "{threads} threads: order");
        let first = walled.1.iter().zip(&free.1).position(|(a, b)| a != b);
        assert!(
            first.is_none(),
            "{threads} threads: vector entry {first:?} of {} differs",
            free.1.len()
        );
    }
}
