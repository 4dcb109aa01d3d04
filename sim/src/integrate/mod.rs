//! Time integration: velocity Verlet for translation and rotation of spheres (second
//! order), with gravity; and the stability guard.

pub mod guard;

use crate::math::Vec3;
use crate::par;
use crate::particles::ParticleSet;
pub use guard::{Check, GuardSettings, StabilityFailure, StabilityReport};

/// What [`kick_drift`] found: the worst move (as a fraction of the radius) and the
/// particle that made it, the first particle whose position or velocity is not finite
/// after the drift, and with `finish_kick`, the first whose velocity was not finite after
/// the previous step's deferred half kick (that particle is left as the half kick left it,
/// undrifted; the others have drifted).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DriftReport {
    pub worst_move: f64,
    pub worst_i: usize,
    pub bad: Option<usize>,
    pub bad_kick: Option<usize>,
}

/// First half of a step: half kick with the forces of the previous step, then drift.
///
/// With `finish_kick` the previous step's second half kick (with the same forces) is done
/// first, in the same loop: the same operations on the same values, in the same order, as
/// [`kick`] followed by this function, so the same bits, with one pass over the particles
/// fewer ([`World::run_steps`](crate::world::World::run_steps) defers a step's last half
/// kick when nothing looks at the velocities before the next step).
pub fn kick_drift(p: &mut ParticleSet, dt: f64, gravity: Vec3, finish_kick: bool) -> DriftReport {
    if finish_kick {
        kick_drift_with::<true>(p, dt, gravity)
    } else {
        kick_drift_with::<false>(p, dt, gravity)
    }
}

fn kick_drift_with<const FINISH: bool>(p: &mut ParticleSet, dt: f64, gravity: Vec3) -> DriftReport {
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
        let n = x.len();
        // One length for all: no bounds check in the loop.
        let (v, w, f, t, r, im, ii) = (
            &mut v[..n],
            &mut w[..n],
            &f[..n],
            &t[..n],
            &r[..n],
            &im[..n],
            &ii[..n],
        );
        let mut worst = 0.0f64;
        let mut worst_i = 0usize;
        let mut bad = None;
        let mut bad_kick = None;
        for k in 0..n {
            let (x0, v0, w0) = (x[k], v[k], w[k]);
            let dv = (f[k] * im[k] + gravity) * half;
            let dw = t[k] * (ii[k] * half);
            let (mut vk, mut wk) = (v0, w0);
            if FINISH {
                // The previous step's second half kick, as `kick` does it.
                vk += dv;
                wk += dw;
            }
            vk += dv;
            wk += dw;
            let dx = vk * dt;
            let xk = x0 + dx;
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
            // All nine components finite: then their sum times zero is zero. A NaN or an
            // infinity makes it NaN; so may a sum of finite values that overflows, which the
            // exact test below then clears. One test and one branch per particle.
            let sum = (xk.x + xk.y + xk.z) + (vk.x + vk.y + vk.z) + (wk.x + wk.y + wk.z);
            if sum * 0.0 != 0.0 {
                if FINISH {
                    let (v1, w1) = (v0 + dv, w0 + dw);
                    if !(v1.is_finite() & w1.is_finite()) {
                        // Left where `kick` would have left it, for the failure's report.
                        bad_kick = bad_kick.or(Some(start + k));
                        v[k] = v1;
                        w[k] = w1;
                        continue;
                    }
                }
                let finite = xk.is_finite() & vk.is_finite() & wk.is_finite();
                if !finite && bad.is_none() {
                    bad = Some(start + k);
                }
            }
            x[k] = xk;
            v[k] = vk;
            w[k] = wk;
        }
        DriftReport {
            worst_move: worst.sqrt(),
            worst_i,
            bad,
            bad_kick,
        }
    });
    let none = DriftReport {
        worst_move: 0.0,
        worst_i: 0,
        bad: None,
        bad_kick: None,
    };
    res.into_iter().fold(none, |acc, r| {
        let (w, wi) = if r.worst_move > acc.worst_move {
            (r.worst_move, r.worst_i)
        } else {
            (acc.worst_move, acc.worst_i)
        };
        DriftReport {
            worst_move: w,
            worst_i: wi,
            bad: acc.bad.or(r.bad),
            bad_kick: acc.bad_kick.or(r.bad_kick),
        }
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
        let n = v.len();
        let (w, f, t, im, ii) = (&mut w[..n], &f[..n], &t[..n], &im[..n], &ii[..n]);
        let mut bad = None;
        for k in 0..n {
            let vk = v[k] + (f[k] * im[k] + gravity) * half;
            let wk = w[k] + t[k] * (ii[k] * half);
            v[k] = vk;
            w[k] = wk;
            // As in `kick_drift_with`: the sum times zero is zero when all six are finite.
            let sum = (vk.x + vk.y + vk.z) + (wk.x + wk.y + wk.z);
            if sum * 0.0 != 0.0 && !(vk.is_finite() & wk.is_finite()) && bad.is_none() {
                bad = Some(start + k);
            }
        }
        bad
    })
    .into_iter()
    .flatten()
    .next()
}
