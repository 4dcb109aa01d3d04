//! Time integration: velocity Verlet for translation and rotation of spheres (second
//! order), with gravity; and the stability guard.

pub mod guard;

use crate::math::Vec3;
use crate::par;
use crate::particles::ParticleSet;
pub use guard::{Check, GuardSettings, StabilityFailure, StabilityReport};

/// First half of a step: half kick with the forces of the previous step, then drift.
/// Returns the worst move (as a fraction of the radius) and the first non-finite particle.
pub fn kick_drift(p: &mut ParticleSet, dt: f64, gravity: Vec3) -> (f64, usize, Option<usize>) {
    let half = 0.5 * dt;
    let ParticleSet {
        pos,
        vel,
        omega,
        force,
        torque,
        radius,
        inv_mass,
        inv_inertia,
        ..
    } = p;
    let (force, torque, radius, inv_mass, inv_inertia) =
        (&*force, &*torque, &*radius, &*inv_mass, &*inv_inertia);
    let res = par::map_chunks3(pos, vel, omega, 2048, |start, x, v, w| {
        let end = start + x.len();
        let (f, t, r, im, ii) = (
            &force[start..end],
            &torque[start..end],
            &radius[start..end],
            &inv_mass[start..end],
            &inv_inertia[start..end],
        );
        let mut worst = 0.0f64;
        let mut worst_i = 0usize;
        let mut bad = None;
        for k in 0..x.len() {
            v[k] += (f[k] * im[k] + gravity) * half;
            w[k] += t[k] * (ii[k] * half);
            let dx = v[k] * dt;
            x[k] += dx;
            // Squared move over squared radius: no square root per particle (the worst
            // one's is taken once, below), and no division unless the move may be the
            // worst so far (the bound is loose by far more than the rounding of either side).
            let d2 = dx.length_squared();
            let r2 = r[k] * r[k];
            if d2 >= worst * r2 * (1.0 - 1e-9) {
                let m = d2 / r2;
                if m > worst {
                    worst = m;
                    worst_i = start + k;
                }
            }
            // Non-short-circuit: one branch per particle for the nine components.
            let finite = x[k].is_finite() & v[k].is_finite() & w[k].is_finite();
            if !finite && bad.is_none() {
                bad = Some(start + k);
            }
        }
        (worst.sqrt(), worst_i, bad)
    });
    res.into_iter().fold((0.0, 0, None), |acc, r| {
        let (w, wi) = if r.0 > acc.0 {
            (r.0, r.1)
        } else {
            (acc.0, acc.1)
        };
        (w, wi, acc.2.or(r.2))
    })
}

/// Second half of a step: half kick with the new forces. Returns the first non-finite one.
pub fn kick(p: &mut ParticleSet, dt: f64, gravity: Vec3) -> Option<usize> {
    let half = 0.5 * dt;
    let ParticleSet {
        vel,
        omega,
        force,
        torque,
        inv_mass,
        inv_inertia,
        ..
    } = p;
    let (force, torque, inv_mass, inv_inertia) = (&*force, &*torque, &*inv_mass, &*inv_inertia);
    par::map_chunks2(vel, omega, 2048, |start, v, w| {
        let end = start + v.len();
        let (f, t, im, ii) = (
            &force[start..end],
            &torque[start..end],
            &inv_mass[start..end],
            &inv_inertia[start..end],
        );
        let mut bad = None;
        for k in 0..v.len() {
            v[k] += (f[k] * im[k] + gravity) * half;
            w[k] += t[k] * (ii[k] * half);
            let finite = v[k].is_finite() & w[k].is_finite();
            if !finite && bad.is_none() {
                bad = Some(start + k);
            }
        }
        bad
    })
    .into_iter()
    .flatten()
    .next()
}
