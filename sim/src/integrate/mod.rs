//! Time integration: velocity Verlet for translation and rotation of spheres (second
//! order), with gravity; and the stability guard.

pub mod guard;

use crate::math::Vec3;
use crate::neighbour::MoveRefs;
use crate::par;
use crate::particles::ParticleSet;
pub use guard::{Check, GuardSettings, StabilityFailure, StabilityReport};

/// What [`kick_drift`] found.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct DriftReport {
    /// The worst move of the drift, as a fraction of the particle's radius, and that
    /// particle's index.
    pub worst_move: f64,
    pub worst_i: usize,
    /// The first particle whose position, velocity or spin is not finite after the drift.
    pub bad: Option<usize>,
    /// With `finish_kick`: the first particle whose velocity or spin was not finite after
    /// the previous step's deferred half kick (that particle is left as the half kick left
    /// it, undrifted; the others have drifted).
    pub bad_kick: Option<usize>,
    /// With reference positions given: the largest squared displacement from them since
    /// the rebuild, and since the active pairs' refresh (where that reference was given).
    pub moved2: Option<(f64, Option<f64>)>,
    /// With a domain box given: some particle is now outside it.
    pub outside: bool,
}

/// First half of a step: half kick with the forces of the previous step, then drift.
///
/// With `finish_kick` the previous step's second half kick (with the same forces) is done
/// first, in the same loop: the same operations on the same values, in the same order, as
/// [`kick`] followed by this function, so the same bits, with one pass over the particles
/// fewer ([`World::run_steps`](crate::world::World::run_steps) defers a step's last half
/// kick when nothing looks at the velocities before the next step).
///
/// In the same sweep, with `refs`, it measures the particles' largest displacements from
/// the neighbour list's reference positions (for `NeighbourList::note_moves`), and with
/// `domain` (low and high corners) tells whether any particle has left that box: two
/// passes over the positions fewer, one of them sequential.
pub fn kick_drift(
    p: &mut ParticleSet,
    dt: f64,
    gravity: Vec3,
    finish_kick: bool,
    refs: Option<MoveRefs<'_>>,
    domain: Option<(Vec3, Vec3)>,
) -> DriftReport {
    // One loop for each combination, so that none tests at each particle what it need not.
    let (xr, xa) = match refs {
        Some(r) => (r.since_build, r.since_refresh.unwrap_or(&[])),
        None => (&[][..], &[][..]),
    };
    let (finish, by_refresh) = (finish_kick, refs.is_some_and(|r| r.since_refresh.is_some()));
    match (finish, refs.is_some(), by_refresh) {
        (false, false, _) => kick_drift_with::<false, 0>(p, dt, gravity, xr, xa, domain),
        (false, true, false) => kick_drift_with::<false, 1>(p, dt, gravity, xr, xa, domain),
        (false, true, true) => kick_drift_with::<false, 2>(p, dt, gravity, xr, xa, domain),
        (true, false, _) => kick_drift_with::<true, 0>(p, dt, gravity, xr, xa, domain),
        (true, true, false) => kick_drift_with::<true, 1>(p, dt, gravity, xr, xa, domain),
        (true, true, true) => kick_drift_with::<true, 2>(p, dt, gravity, xr, xa, domain),
    }
}

/// [`kick_drift`]'s loop; `REFS` is how many reference positions it measures from (0, 1:
/// the rebuild's, 2: also the refresh's).
fn kick_drift_with<const FINISH: bool, const REFS: u8>(
    p: &mut ParticleSet,
    dt: f64,
    gravity: Vec3,
    x_build: &[Vec3],
    x_refresh: &[Vec3],
    domain: Option<(Vec3, Vec3)>,
) -> DriftReport {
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
        let n = x.len();
        let end = start + n;
        // One length for all: no bounds check in the loop.
        let (v, w) = (&mut v[..n], &mut w[..n]);
        let (f, t, r, im, ii) = (
            &force[start..end],
            &torque[start..end],
            &radius[start..end],
            &inv_mass[start..end],
            &inv_inertia[start..end],
        );
        let xr = if REFS >= 1 {
            &x_build[start..end]
        } else {
            &[][..]
        };
        let xa = if REFS >= 2 {
            &x_refresh[start..end]
        } else {
            &[][..]
        };
        let mut worst = 0.0f64;
        let mut worst_i = 0usize;
        let mut bad = None;
        let mut bad_kick = None;
        let (mut m, mut ma) = (0.0f64, 0.0f64);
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
                let q = d2 / r2;
                if q > worst {
                    worst = q;
                    worst_i = start + k;
                }
            }
            // The displacements since the references (a maximum is the same whatever the
            // order it is taken in).
            if REFS >= 1 {
                m = m.max((xk - xr[k]).length_squared());
            }
            if REFS >= 2 {
                ma = ma.max((xk - xa[k]).length_squared());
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
        // Over the positions just written, still in cache.
        let outside =
            domain.is_some_and(|(lo, hi)| x.iter().any(|x| x.cmplt(lo).any() || x.cmpgt(hi).any()));
        let chunk = DriftReport {
            worst_move: worst.sqrt(),
            worst_i,
            bad,
            bad_kick,
            moved2: None,
            outside,
        };
        (chunk, (m, ma))
    });
    let mut rep = DriftReport::default();
    let (mut m, mut ma) = (0.0f64, 0.0f64);
    for (r, (cm, cma)) in res {
        if r.worst_move > rep.worst_move {
            rep.worst_move = r.worst_move;
            rep.worst_i = r.worst_i;
        }
        rep.bad = rep.bad.or(r.bad);
        rep.bad_kick = rep.bad_kick.or(r.bad_kick);
        m = m.max(cm);
        ma = ma.max(cma);
        rep.outside |= r.outside;
    }
    rep.moved2 = match REFS {
        0 => None,
        1 => Some((m, None)),
        _ => Some((m, Some(ma))),
    };
    rep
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::particles::Particle;

    fn gas(n: usize) -> ParticleSet {
        let mut seed = 12345u64;
        let mut rnd = move || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let mut p = ParticleSet::new();
        for _ in 0..n {
            let mut v3 = |s: f64| Vec3::new(rnd() * s, rnd() * s, rnd() * s);
            let q = Particle {
                pos: v3(1.0),
                vel: v3(2.0),
                omega: v3(10.0),
                radius: 0.01,
                species: 0,
            };
            let (f, t) = (v3(1e-3), v3(1e-6));
            let k = p.len();
            p.push(q, 2500.0);
            p.force[k] = f;
            p.torque[k] = t;
        }
        p
    }

    fn max_from(p: &ParticleSet, r: &[Vec3]) -> f64 {
        p.pos
            .iter()
            .zip(r)
            .map(|(&x, &y)| (x - y).length_squared())
            .fold(0.0, f64::max)
    }

    /// The displacements measured in the drift are those of a separate sweep after it, over
    /// several chunks, with and without the active pairs' reference, with and without the
    /// deferred half kick; and the drift is the same either way.
    #[test]
    fn drift_measures_the_largest_moves() {
        let p = gas(5000);
        let shift = |s: f64| -> Vec<Vec3> {
            p.pos
                .iter()
                .enumerate()
                .map(|(k, &x)| x + Vec3::new(s * (k % 7) as f64, -s, 0.5 * s))
                .collect()
        };
        let (build, refresh) = (shift(1e-3), shift(1e-4));
        let g = Vec3::new(0.0, 0.0, -9.81);
        for finish in [false, true] {
            let mut q = p.clone();
            let none = kick_drift(&mut q, 1e-5, g, finish, None, None);
            assert!(none.moved2.is_none());
            assert!(!none.outside);
            let refs = MoveRefs {
                since_build: &build,
                since_refresh: Some(&refresh),
            };
            let mut q2 = p.clone();
            let both = kick_drift(&mut q2, 1e-5, g, finish, Some(refs), None);
            assert_eq!(q.pos, q2.pos);
            assert_eq!(q.vel, q2.vel);
            assert_eq!(q.omega, q2.omega);
            assert_eq!(
                (none.worst_move, none.worst_i),
                (both.worst_move, both.worst_i)
            );
            let (m, ma) = both.moved2.unwrap();
            assert_eq!(m, max_from(&q2, &build));
            assert_eq!(ma, Some(max_from(&q2, &refresh)));
            assert!(m > 0.0 && ma.unwrap() > 0.0);
            let mut q3 = p.clone();
            let refs = MoveRefs {
                since_build: &build,
                since_refresh: None,
            };
            let only = kick_drift(&mut q3, 1e-5, g, finish, Some(refs), None);
            assert_eq!(only.moved2, Some((m, None)));
        }
    }

    /// The fused loop is `kick` then `kick_drift`, to the bit.
    #[test]
    fn finishing_the_kick_in_the_drift_is_kick_then_drift() {
        let p = gas(5000);
        let g = Vec3::new(0.0, 0.0, -1.62);
        let mut a = p.clone();
        assert!(kick(&mut a, 1e-5, g).is_none());
        let ra = kick_drift(&mut a, 1e-5, g, false, None, None);
        let mut b = p.clone();
        let rb = kick_drift(&mut b, 1e-5, g, true, None, None);
        assert_eq!((a.pos, a.vel, a.omega), (b.pos, b.vel, b.omega));
        assert_eq!(ra, rb);
    }

    /// The domain test in the drift finds a particle outside the box in any chunk, and none
    /// where all are inside.
    #[test]
    fn drift_finds_a_particle_outside_the_domain() {
        let mut p = ParticleSet::new();
        for k in 0..5000 {
            let q = Particle {
                pos: Vec3::new(k as f64 * 1e-4, 0.0, 0.0),
                vel: Vec3::ZERO,
                omega: Vec3::ZERO,
                radius: 0.01,
                species: 0,
            };
            p.push(q, 2500.0);
        }
        let (lo, hi) = (Vec3::splat(-1.0), Vec3::splat(1.0));
        let box_ = Some((lo, hi));
        let mut q = p.clone();
        assert!(!kick_drift(&mut q, 1e-5, Vec3::ZERO, false, None, box_).outside);
        for k in [0, 2047, 2048, 4999] {
            let mut q = p.clone();
            q.pos[k].y = if k % 2 == 0 { 1.5 } else { -1.5 };
            assert!(kick_drift(&mut q, 1e-5, Vec3::ZERO, false, None, box_).outside);
            assert!(!kick_drift(&mut q, 1e-5, Vec3::ZERO, false, None, None).outside);
        }
    }

    /// A non-finite component anywhere is found, by the one-sum test, in any of the nine;
    /// and huge finite values whose sum overflows are not reported.
    #[test]
    fn the_finite_test_finds_each_component_and_only_those() {
        let p = gas(3000);
        let mut q = p.clone();
        for k in 0..q.len() {
            q.pos[k] = Vec3::splat(1e308);
            q.vel[k] = Vec3::ZERO;
        }
        let r = kick_drift(&mut q, 1e-30, Vec3::ZERO, false, None, None);
        assert_eq!(
            r.bad, None,
            "finite values whose sum overflows reported as not finite"
        );
        for (field, comp) in [(0, 0), (0, 2), (1, 1), (2, 0), (2, 2)] {
            for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                let mut q = p.clone();
                let k = 2100;
                let target = match field {
                    0 => &mut q.pos[k],
                    1 => &mut q.vel[k],
                    _ => &mut q.omega[k],
                };
                target[comp] = bad;
                let r = kick_drift(&mut q, 1e-5, Vec3::ZERO, false, None, None);
                assert_eq!(r.bad, Some(k), "field {field}, component {comp}, {bad}");
                let mut q2 = p.clone();
                match field {
                    0 => q2.pos[k][comp] = bad,
                    1 => q2.vel[k][comp] = bad,
                    _ => q2.omega[k][comp] = bad,
                }
                if field != 0 {
                    assert_eq!(
                        kick(&mut q2, 1e-5, Vec3::ZERO),
                        Some(k),
                        "kick: {field}, {comp}"
                    );
                }
            }
        }
    }
}
