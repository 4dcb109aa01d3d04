//! Criterion benches: the Hertz–Mindlin contact kernel alone, the neighbour-list rebuild on
//! the dense bed, and the integration's loops over the dilute gas's particles.

use criterion::{Criterion, criterion_group, criterion_main};
use sealdem_sim::Vec3;
use sealdem_sim::contact::{ContactHistory, ContactInput, ContactLaw, Epsd, NoRolling, NormalClip};
use sealdem_sim::material::{Interaction, Material, PairParams, RollingModel};
use sealdem_sim::scene::bench;
use std::hint::black_box;

fn contact_kernel(c: &mut Criterion) {
    let m = Material::from_shear("r", 3e6, 0.3, 2500.0);
    let it = Interaction {
        restitution: 0.1,
        friction: 0.8,
        rolling_friction: 0.08,
        rolling_model: RollingModel::Epsd,
    };
    let p = PairParams::new(&m, &m, &it);
    let inputs: Vec<ContactInput> = (0..1024)
        .map(|k| {
            let a = k as f64 * 0.37;
            ContactInput {
                overlap: 1e-6 * (1.0 + (k % 7) as f64),
                normal: Vec3::new(a.cos(), a.sin(), 0.3).normalize(),
                v_rel: Vec3::new(1e-3 * a.sin(), 2e-3, -1e-3 * a.cos()),
                r_eff: 2.5e-4,
                m_eff: 6.5e-7,
                lever_i: 5e-4,
                lever_j: 5e-4,
                omega_i: Vec3::new(0.1, -0.2, 0.3),
                omega_j: Vec3::new(-0.1, 0.0, 0.2),
                roll_inertia_i: 1e-13,
                roll_inertia_j: 1e-13,
                dt: 1e-5,
            }
        })
        .collect();
    let mut hist = vec![ContactHistory::default(); inputs.len()];
    let plain = ContactLaw::new(NormalClip::AllowAttractive, NoRolling);
    c.bench_function("contact_kernel_hertz_mindlin_1024", |b| {
        b.iter(|| {
            let mut f = Vec3::ZERO;
            for (inp, h) in inputs.iter().zip(hist.iter_mut()) {
                f += plain.compute(&p, inp, h).force;
            }
            black_box(f)
        })
    });
    let epsd = ContactLaw::new(NormalClip::AllowAttractive, Epsd);
    c.bench_function("contact_kernel_hertz_mindlin_epsd_1024", |b| {
        b.iter(|| {
            let mut f = Vec3::ZERO;
            for (inp, h) in inputs.iter().zip(hist.iter_mut()) {
                f += epsd.compute(&p, inp, h).torque_i;
            }
            black_box(f)
        })
    });
}

fn neighbour_rebuild(c: &mut Criterion) {
    let mut w = bench::lattice_bed(20_000);
    w.prepare().unwrap();
    let per = w.periodicity.clone();
    c.bench_function("neighbour_rebuild_lattice_bed_20k", |b| {
        b.iter(|| {
            let world = &mut w;
            world
                .neighbours
                .rebuild(
                    &mut world.particles,
                    &mut world.wall_state,
                    &[],
                    &per,
                    &world.walls,
                    &world.poses,
                    world.time,
                )
                .unwrap();
            black_box(world.neighbours.pairs.len())
        })
    });
}

/// The integration's loops over 20,000 particles (the dilute gas after its first forces):
/// the first half kick and drift alone, with the previous step's second half kick fused in
/// (what `World::run_steps` does), and the second half kick alone.
fn integration(c: &mut Criterion) {
    let mut w = bench::dilute_gas(20_000, 1);
    w.prepare().unwrap();
    let (dt, g) = (w.settings.dt, w.settings.gravity);
    let mut p = w.particles.clone();
    // Tiny steps, so that thousands of iterations leave the gas where it was.
    let tiny = dt * 1e-9;
    c.bench_function("integrate_kick_drift_20k", |b| {
        b.iter(|| {
            black_box(sealdem_sim::integrate::kick_drift(
                &mut p, tiny, g, false, None, None,
            ))
        })
    });
    c.bench_function("integrate_kick_kick_drift_20k", |b| {
        b.iter(|| {
            black_box(sealdem_sim::integrate::kick_drift(
                &mut p, tiny, g, true, None, None,
            ))
        })
    });
    c.bench_function("integrate_kick_20k", |b| {
        b.iter(|| black_box(sealdem_sim::integrate::kick(&mut p, tiny, g)))
    });
}

criterion_group!(benches, contact_kernel, neighbour_rebuild, integration);
criterion_main!(benches);
