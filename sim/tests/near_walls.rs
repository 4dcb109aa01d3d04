//! The fixed walls near each grain (`NeighbourList::near_walls`): testing a fixed wall only
//! for the grains listed near it at the last rebuild changes no bit against testing every
//! wall for every grain. The scene has a floor, a bore and a rod, all fixed, grains thrown
//! about between them, rebuilds with reordering, and contacts on each wall; and the same
//! with the rod spinning, where nothing is listed.
#![cfg(feature = "parallel")]

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sealdem_sim::Vec3;
use sealdem_sim::boundary::Periodicity;
use sealdem_sim::geometry::{Cylinder, Motion, Plane, Rotation, Shape, SolidSide, Wall};
use sealdem_sim::material::{Interaction, Material, RollingModel};
use sealdem_sim::particles::{Particle, ParticleSet};
use sealdem_sim::world::{MaterialSet, Settings, World};

const STEPS: u64 = 3000;

fn scene(spin: bool) -> World {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let grain = Material::from_shear("grain", 1e7, 0.3, 2500.0);
    let steel = Material::from_youngs("steel", 2e11, 0.3, 7800.0);
    let it = Interaction {
        restitution: 0.5,
        friction: 0.5,
        rolling_friction: 0.1,
        rolling_model: RollingModel::Epsd,
    };
    let mats = MaterialSet {
        species: vec![grain.clone()],
        wall_materials: vec![steel],
        pp: vec![it],
        pw: vec![it],
    };
    // Grains in the annulus between a rod of 4 mm and a bore of 12 mm, on a floor.
    let (r_rod, r_bore) = (4e-3, 12e-3);
    let mut ps = ParticleSet::new();
    while ps.len() < 1200 {
        let r = rng.random_range(0.4e-3..0.5e-3);
        let x = Vec3::new(
            rng.random_range(-r_bore..r_bore),
            rng.random_range(-r_bore..r_bore),
            rng.random_range(r..0.008),
        );
        let rho = (x.x * x.x + x.y * x.y).sqrt();
        if rho < r_rod + r || rho > r_bore - r {
            continue;
        }
        if ps
            .pos
            .iter()
            .zip(&ps.radius)
            .any(|(&y, &ry)| (y - x).length() < r + ry)
        {
            continue;
        }
        let v = Vec3::new(
            rng.random_range(-0.8..0.8),
            rng.random_range(-0.8..0.8),
            rng.random_range(-0.8..0.3),
        );
        ps.push(
            Particle {
                pos: x,
                vel: v,
                omega: Vec3::ZERO,
                radius: r,
                species: 0,
            },
            2500.0,
        );
    }
    let floor = Wall::new("floor", Shape::Plane(Plane::new(Vec3::ZERO, Vec3::Z)), 0);
    let bore = Wall::new(
        "bore",
        Shape::Cylinder(Cylinder::new(
            Vec3::ZERO,
            Vec3::Z,
            r_bore,
            0.04,
            SolidSide::Outside,
        )),
        0,
    );
    let rod = Wall::new(
        "rod",
        Shape::Cylinder(Cylinder::new(
            Vec3::ZERO,
            Vec3::Z,
            r_rod,
            0.04,
            SolidSide::Inside,
        )),
        0,
    )
    .with_motion(if !spin {
        Motion::default()
    } else {
        Motion {
            rotation: Some(Rotation {
                origin: Vec3::ZERO,
                axis: Vec3::Z,
                omega: if spin { 100.0 } else { 0.0 },
            }),
            translation: None,
        }
    });
    let settings = Settings {
        dt: 0.2 * grain.rayleigh_dt(0.4e-3),
        gravity: Vec3::new(0.0, 0.0, -9.81),
        ..Default::default()
    };
    World::new(
        ps,
        &mats,
        vec![floor, bore, rod],
        Periodicity::default(),
        settings,
    )
}

/// Everything the run produces, as bits, with the contacts each wall had over the run and
/// how many grains were listed near no wall at the end.
fn run(threads: usize, spin: bool, list_walls: bool) -> (Vec<u64>, [u64; 3], u64, usize) {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        let mut w = scene(spin);
        w.neighbours.list_walls = list_walls;
        let mut contacts = [0u64; 3];
        for _ in 0..STEPS {
            w.step().unwrap();
            for (c, l) in contacts.iter_mut().zip(&w.wall_loads) {
                *c += l.contacts as u64;
            }
        }
        let p = &w.particles;
        let mut bits: Vec<u64> = Vec::new();
        for field in [&p.pos, &p.vel, &p.omega, &p.force, &p.torque] {
            bits.extend(field.iter().flat_map(|v| [v.x, v.y, v.z]).map(f64::to_bits));
        }
        for l in &w.wall_loads {
            bits.extend([l.force.x, l.force.y, l.force.z, l.axial_torque].map(f64::to_bits));
        }
        bits.extend(p.id.iter().map(|&i| i as u64));
        let e = &w.energy;
        bits.extend([e.kinetic, e.elastic, e.wall_work].map(f64::to_bits));
        let nw = &w.neighbours.near_walls;
        let free = (0..p.len())
            .filter(|&i| nw.range(i).0 == nw.range(i).1)
            .count();
        (bits, contacts, w.neighbours.builds, free)
    })
}

#[test]
fn near_walls_change_no_bit() {
    for (threads, spin) in [(1, false), (2, false), (1, true)] {
        let (all, c_all, builds, free_all) = run(threads, spin, false);
        let (listed, c_listed, _, free) = run(threads, spin, true);
        let what = format!("{threads} threads, rod spinning {spin}");
        eprintln!(
            "{what}: wall contacts over the run {c_listed:?}, {builds} builds, \
             {free} of 1200 grains near no fixed wall at the end"
        );
        // The test means something only if every wall was touched, the list was rebuilt
        // a few times, and the listing (with the rod fixed) left most grains out.
        assert!(
            c_all.iter().all(|&c| c > 2_000),
            "{what}: too few wall contacts: {c_all:?}"
        );
        assert!(builds >= 5, "{what}: only {builds} rebuilds");
        assert_eq!(
            free_all, 1200,
            "{what}: with the listing off no grain has candidates"
        );
        if spin {
            assert_eq!(free, 1200, "{what}: a moving wall, yet walls were listed");
        } else {
            assert!(
                free > 300 && free < 1200,
                "{what}: {free} grains near no fixed wall"
            );
        }
        assert_eq!(c_all, c_listed, "{what}: wall contacts differ");
        let first = all.iter().zip(&listed).position(|(a, b)| a != b);
        assert!(
            first.is_none() && all.len() == listed.len(),
            "{what}: entry {first:?} of {} differs",
            all.len()
        );
    }
}
