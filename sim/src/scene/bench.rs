//! The benchmark scenes (spec §6): the dense bed of 1 mm spheres settled on a floor,
//! periodic in x and y, and the dilute periodic gas. Shared by `sealdem bench`, the
//! criterion benches and the peer comparisons.

use crate::boundary::Periodicity;
use crate::geometry::{Plane, Shape, Wall};
use crate::material::{Interaction, Material, RollingModel};
use crate::math::Vec3;
use crate::particles::distribution::SizeDistribution;
use crate::particles::fill::{FillSpec, Region, fill};
use crate::particles::{Particle, ParticleSet};
use crate::world::{MaterialSet, Settings, World};

/// Physics of the benchmark: 1.0 mm spheres, ρ 2500 kg/m³, G 3 MPa, ν 0.3, e 0.1, μ 0.8,
/// no rolling friction; the floor is the same material.
pub const DIAMETER: f64 = 1.0e-3;
pub const DENSITY: f64 = 2500.0;
pub const SHEAR_MODULUS: f64 = 3.0e6;
pub const POISSON: f64 = 0.3;
pub const RESTITUTION: f64 = 0.1;
pub const FRICTION: f64 = 0.8;
/// Time step as a fraction of the Rayleigh step.
pub const DT_FRACTION: f64 = 0.2;
/// Target number of layers of the settled bed.
pub const LAYERS: f64 = 15.0;

pub fn materials() -> MaterialSet {
    materials_with(interaction())
}

/// The benchmark's interaction (no rolling resistance).
pub fn interaction() -> Interaction {
    Interaction {
        restitution: RESTITUTION,
        friction: FRICTION,
        rolling_friction: 0.0,
        rolling_model: RollingModel::None,
    }
}

/// The benchmark's material with another interaction (for example a rolling model).
pub fn materials_with(it: Interaction) -> MaterialSet {
    let m = Material::from_shear("bench", SHEAR_MODULUS, POISSON, DENSITY);
    MaterialSet::simple(m.clone(), m, it)
}

/// Side of the square periodic footprint that holds `n` spheres in about 15 layers at a
/// solid fraction of 0.6.
pub fn footprint(n: usize) -> f64 {
    footprint_for(n, LAYERS)
}

fn footprint_for(n: usize, layers: f64) -> f64 {
    let per_layer = n as f64 / layers;
    (per_layer * std::f64::consts::PI * DIAMETER * DIAMETER / (6.0 * 0.6)).sqrt()
}

/// The Rayleigh time step of the benchmark's spheres.
pub fn rayleigh_dt() -> f64 {
    Material::from_shear("bench", SHEAR_MODULUS, POISSON, DENSITY).rayleigh_dt(0.5 * DIAMETER)
}

fn dt() -> f64 {
    DT_FRACTION * rayleigh_dt()
}

/// A world of the benchmark's physics: the spheres `ps` on a floor at z = 0, in a square
/// footprint of side `l` periodic in x and y, under Earth gravity.
fn bed_on_floor(ps: ParticleSet, l: f64) -> World {
    bed_on_floor_with(ps, l, &materials(), dt())
}

fn bed_on_floor_with(ps: ParticleSet, l: f64, materials: &MaterialSet, dt: f64) -> World {
    let floor = Wall::new("floor", Shape::Plane(Plane::new(Vec3::ZERO, Vec3::Z)), 0);
    let per = Periodicity {
        axes: [Some((0.0, l)), Some((0.0, l)), None],
        sector: None,
    };
    World::new(
        ps,
        materials,
        vec![floor],
        per,
        Settings {
            dt,
            gravity: Vec3::new(0.0, 0.0, -9.81),
            ..Default::default()
        },
    )
}

/// The dense bed before settling: `n` spheres inserted at random (solid fraction 0.25)
/// above the floor, in a footprint periodic in x and y.
pub fn dense_bed(n: usize, seed: u64) -> World {
    bed_with(n, seed, LAYERS, 0.25, &materials(), dt())
}

/// A bed like the dense bed before settling, with a footprint for `layers` settled layers,
/// inserted at `insert_fraction` solids, with other materials and time step.
pub fn bed_with(
    n: usize,
    seed: u64,
    layers: f64,
    insert_fraction: f64,
    materials: &MaterialSet,
    dt: f64,
) -> World {
    let l = footprint_for(n, layers);
    let vp = std::f64::consts::PI / 6.0 * DIAMETER.powi(3);
    let h = n as f64 * vp / (insert_fraction * l * l);
    let spec = FillSpec {
        region: Region::Box {
            min: [0.0, 0.0, 0.0],
            max: [l, l, h],
        },
        distribution: SizeDistribution::Constant {
            radius: 0.5 * DIAMETER,
        },
        count: Some(n),
        solid_fraction: None,
        seed,
        max_attempts_per_particle: 1000,
        material: "bench".into(),
        velocity: [0.0; 3],
    };
    let placed = fill(&spec, &[]).expect("a 0.25 solid fraction is reachable by random insertion");
    let mut ps = ParticleSet::new();
    for (c, r) in placed {
        ps.push(
            Particle {
                pos: c,
                vel: Vec3::ZERO,
                omega: Vec3::ZERO,
                radius: r,
                species: 0,
            },
            DENSITY,
        );
    }
    bed_on_floor_with(ps, l, materials, dt)
}

/// A dense bed placed directly on a simple-cubic lattice of spacing 0.9995 d (solid
/// fraction 0.52, six contacts each, the bottom layer pressed on the floor): no settling, for memory measurements at large counts.
pub fn lattice_bed(n: usize) -> World {
    let l = footprint(n);
    // Spacing slightly below one diameter: every sphere presses on its six neighbours.
    let a = 0.9995 * DIAMETER;
    let side = (l / a).floor().max(3.0) as usize;
    let l = side as f64 * a;
    let mut ps = ParticleSet::new();
    let r = 0.5 * DIAMETER;
    'outer: for k in 0.. {
        for j in 0..side {
            for i in 0..side {
                if ps.len() == n {
                    break 'outer;
                }
                ps.push(
                    Particle {
                        pos: Vec3::new(
                            (i as f64 + 0.5) * a,
                            (j as f64 + 0.5) * a,
                            r + k as f64 * a - 0.0005 * DIAMETER,
                        ),
                        vel: Vec3::ZERO,
                        omega: Vec3::ZERO,
                        radius: r,
                        species: 0,
                    },
                    DENSITY,
                );
            }
        }
    }
    bed_on_floor(ps, l)
}

/// Settles a bed under gravity until its mean kinetic energy per particle is below
/// `1e-6 m g d` (or `max_steps`); returns the steps taken.
pub fn settle(
    world: &mut World,
    max_steps: u64,
) -> Result<u64, crate::integrate::StabilityFailure> {
    let n = world.particles.len().max(1) as f64;
    let m = DENSITY * std::f64::consts::PI / 6.0 * DIAMETER.powi(3);
    let threshold = 1e-6 * m * 9.81 * DIAMETER * n;
    let start = world.steps;
    while world.steps - start < max_steps {
        world.run_steps(200)?;
        let (kt, kr) = world.particles.kinetic_energy();
        if world.steps - start > 2000 && kt + kr < threshold {
            break;
        }
    }
    Ok(world.steps - start)
}

/// The dilute case: `n` spheres at 5 % solids in a fully periodic cube, no gravity,
/// random velocities of 0.5 m/s in random directions.
pub fn dilute_gas(n: usize, seed: u64) -> World {
    use rand::{Rng, SeedableRng};
    let vp = std::f64::consts::PI / 6.0 * DIAMETER.powi(3);
    let l = (n as f64 * vp / 0.05).cbrt();
    let spec = FillSpec {
        region: Region::Box {
            min: [0.0; 3],
            max: [l; 3],
        },
        distribution: SizeDistribution::Constant {
            radius: 0.5 * DIAMETER,
        },
        count: Some(n),
        solid_fraction: None,
        seed,
        max_attempts_per_particle: 1000,
        material: "bench".into(),
        velocity: [0.0; 3],
    };
    let placed = fill(&spec, &[]).expect("5 % solids is reachable");
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed ^ 0x5eed);
    let mut ps = ParticleSet::new();
    for (c, r) in placed {
        let z: f64 = rng.random_range(-1.0..1.0);
        let phi: f64 = rng.random_range(0.0..std::f64::consts::TAU);
        let s = (1.0 - z * z).sqrt();
        ps.push(
            Particle {
                pos: c,
                vel: Vec3::new(s * phi.cos(), s * phi.sin(), z) * 0.5,
                omega: Vec3::ZERO,
                radius: r,
                species: 0,
            },
            DENSITY,
        );
    }
    let per = Periodicity {
        axes: [Some((0.0, l)); 3],
        sector: None,
    };
    World::new(
        ps,
        &materials(),
        vec![],
        per,
        Settings {
            dt: dt(),
            ..Default::default()
        },
    )
}

/// Height statistics of a bed: mean centre height and the bulk solid fraction below the
/// height that 95 % of the centres lie under.
pub fn bed_stats(world: &World) -> (f64, f64, f64) {
    let p = &world.particles;
    let n = p.len();
    if n == 0 {
        return (0.0, 0.0, 0.0);
    }
    let mut z: Vec<f64> = p.pos.iter().map(|x| x.z).collect();
    z.sort_by(f64::total_cmp);
    let mean = z.iter().sum::<f64>() / n as f64;
    let h95 = z[(0.95 * (n - 1) as f64) as usize];
    let (lo, hi) = (world.periodicity.axes[0], world.periodicity.axes[1]);
    let area = match (lo, hi) {
        (Some((a, b)), Some((c, d))) => (b - a) * (d - c),
        _ => f64::NAN,
    };
    let vol: f64 = (0..n)
        .filter(|&i| p.pos[i].z <= h95)
        .map(|i| 4.0 / 3.0 * std::f64::consts::PI * p.radius[i].powi(3))
        .sum();
    (mean, h95, vol / (area * h95))
}
