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
        let mut worst = 0.0f64;
        let mut worst_i = 0usize;
        let mut bad = None;
        for k in 0..x.len() {
            let i = start + k;
            v[k] += (force[i] * inv_mass[i] + gravity) * half;
            w[k] += torque[i] * (inv_inertia[i] * half);
            let dx = v[k] * dt;
            x[k] += dx;
            // Squared move over squared radius: no square root per particle (the worst
            // one's is taken once, below).
            let r = radius[i];
            let m = dx.length_squared() / (r * r);
            if m > worst {
                worst = m;
                worst_i = i;
            }
            if bad.is_none() && !(x[k].is_finite() && v[k].is_finite() && w[k].is_finite()) {
                bad = Some(i);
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
        let mut bad = None;
        for k in 0..v.len() {
            let i = start + k;
            v[k] += (force[i] * inv_mass[i] + gravity) * half;
            w[k] += torque[i] * (inv_inertia[i] * half);
            if bad.is_none() && !(v[k].is_finite() && w[k].is_finite()) {
                bad = Some(i);
            }
        }
        bad
    })
    .into_iter()
    .flatten()
    .next()
}
