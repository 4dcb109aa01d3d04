//! The [`World`]: every piece of a simulation's state in one bundle (particles, walls,
//! materials and pair table, boundaries, neighbour list, contact history) and the step
//! pipeline that advances it: kick–drift, neighbour rebuild, pair forces, gather with wall
//! contacts, kick, guard.

use std::time::Instant;

use smallvec::SmallVec;

use crate::boundary::Periodicity;
use crate::contact::{
    ConstantTorque, ContactHistory, ContactInput, ContactLaw, Epsd, MixedRolling, NoRolling,
    NormalClip, RollingLaw, WallContact, WallContactList,
};
use crate::force_pass::{PairPass, PairResult, lanes_available};
use crate::geometry::{Pose, Shape, Wall, WallHit};
use crate::integrate::{self, Check, GuardSettings, StabilityFailure, StabilityReport};
use crate::material::{Interaction, Material, PairParams, PairTable, RollingModel};
use crate::math::Vec3;
use crate::neighbour::{NeighbourError, NeighbourList, PARTICLE_CHUNK};
use crate::par;
use crate::particles::ParticleSet;

pub use crate::neighbour::PAIR_CHUNK;

/// Run settings of a world.
#[derive(Clone, Debug, PartialEq)]
pub struct Settings {
    pub dt: f64,
    pub gravity: Vec3,
    /// Verlet skin, metres.
    pub skin: f64,
    pub clip: NormalClip,
    pub guard: GuardSettings,
    /// Particles whose centre leaves this box are removed (counted as outflow).
    pub domain: Option<(Vec3, Vec3)>,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            dt: 1e-6,
            gravity: Vec3::ZERO,
            skin: 0.0,
            clip: NormalClip::AllowAttractive,
            guard: GuardSettings::default(),
            domain: None,
        }
    }
}

/// Force and torque on one wall, summed over its contacts in the last step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct WallLoad {
    pub force: Vec3,
    /// Torque about the wall's `torque_origin`.
    pub torque: Vec3,
    /// Component of `torque` along the wall's `torque_axis`.
    pub axial_torque: f64,
    pub contacts: u32,
    /// Servo walls only (0 on the others): the normal tangent stiffness Σ S_n (n·d)² and
    /// the normal viscous coefficient Σ c_n (n·d)² of the wall's contacts along the servo
    /// direction d, i.e. how the felt force answers a displacement and a speed of the wall.
    pub stiffness: f64,
    pub damping: f64,
}

/// Wall-clock seconds spent in each stage.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct StageTimes {
    pub neighbour_s: f64,
    pub contacts_s: f64,
    pub integration_s: f64,
    pub measurement_s: f64,
}

/// Energy account for the energy-growth check.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct EnergyAccount {
    pub kinetic: f64,
    pub rotational: f64,
    pub elastic: f64,
    pub potential: f64,
    /// Work done on the particles by moving walls since the start.
    pub wall_work: f64,
    /// Work done by gravity along periodic axes since the start (there it has no
    /// potential: a wrap would make the potential jump), a source like `wall_work`.
    pub gravity_work: f64,
    /// Energy (kinetic + potential) of the particles that left the simulation.
    pub removed: f64,
    pub initial: Option<f64>,
    /// Largest energy scale seen (kinetic + elastic, and potential drop).
    pub scale: f64,
    /// Largest (E − E₀ − W − W_g) / scale seen.
    pub worst_growth: f64,
}

impl EnergyAccount {
    pub fn total(&self) -> f64 {
        self.kinetic + self.rotational + self.elastic + self.potential
    }
}

/// Running statistics of the guard (reported even when nothing fired).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct GuardStats {
    pub max_overlap_fraction: f64,
    pub max_move_fraction: f64,
}

/// A wall whose position along `direction` is servo-controlled so that the particles push
/// back on it with `target_force` (a piston holding a confining pressure).
///
/// The law is speed = gain × (target − felt), with the part of the felt force that the
/// wall's own speed causes through its contacts treated implicitly: a step of the wall's
/// speed v changes the felt force at once by C v (normal damping of its contacts) and over
/// the step by K v dt (their stiffness), so the speed solves
/// v = gain (target − (felt − C v_old) − (C + K dt) v), i.e.
/// v = gain (target − felt + C v_old) / (1 + gain (C + K dt)).
/// An explicit law with gain × C ≳ 1 flips the wall's speed every step and pumps energy into
/// the contacts; this form is stable for any gain and reduces to the explicit law when
/// gain (C + K dt) ≪ 1. The speed is then clamped to ±`max_speed`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Servo {
    pub wall: usize,
    /// Unit direction in which the wall pushes the particles.
    pub direction: Vec3,
    /// Force the particles should exert on the wall against `direction`, N.
    pub target_force: f64,
    /// Speed per newton of force error, m/(s N).
    pub gain: f64,
    /// Largest speed of the wall, m/s.
    pub max_speed: f64,
    /// Current displacement and speed along `direction`.
    pub offset: f64,
    pub speed: f64,
}

/// A whole simulation.
#[derive(Clone, Debug)]
pub struct World {
    pub particles: ParticleSet,
    /// Particle materials, indexed by species.
    pub species: Vec<Material>,
    pub wall_materials: Vec<Material>,
    pub table: PairTable,
    pub walls: Vec<Wall>,
    pub poses: Vec<Pose>,
    pub periodicity: Periodicity,
    pub neighbours: NeighbourList,
    pub wall_state: Vec<WallContactList>,
    pub settings: Settings,
    pub time: f64,
    pub steps: u64,
    pub wall_loads: Vec<WallLoad>,
    pub timers: StageTimes,
    pub energy: EnergyAccount,
    pub guard_stats: GuardStats,
    /// Number of particles removed by the domain box so far, and their mass.
    pub outflow_count: u64,
    pub outflow_mass: f64,
    /// Touching particle–particle contacts in the last step.
    pub pair_contacts: usize,
    /// Touching particle–wall contacts in the last step.
    pub wall_contacts: usize,
    /// Servo-controlled walls.
    pub servos: Vec<Servo>,
    /// Evaluate the pairs four at a time where the CPU has AVX (the same bits as one at a
    /// time; see [`crate::force_pass`]). True by default; false forces the scalar kernel.
    pub lanes: bool,
    /// Grains removed as crushed so far, in the order they were crushed
    /// ([`GuardSettings::crush`](crate::integrate::guard::GuardSettings::crush)).
    pub crushed: Vec<CrushedGrain>,
    /// Particles at the start (the crushing bound is 1 % of them).
    start_count: usize,
    /// Particles flagged for removal at the next step (see [`World::remove`]).
    pending_removal: Vec<bool>,
    pair_out: Vec<PairResult>,
    elastic_pairs: f64,
    prepared: bool,
    failure: Option<StabilityFailure>,
    /// The last step left its second half kick to the next step ([`World::run_steps`]).
    kick_pending: bool,
}

/// The sum of particle `i`'s pair results: its pairs as `a` in list order, then its pairs
/// as `b` (the reaction, turned back from b's image) in `b_pairs` order.
///
/// Kept out of line so that the two sums stay in registers: inlined into the wall loop
/// they were spilled to the stack, and each addition waited on a store and a reload.
#[inline(never)]
fn gather_pair_results(
    pairs: &crate::neighbour::PairList,
    out: &[PairResult],
    images: &[crate::boundary::Image],
    i: usize,
) -> (Vec3, Vec3) {
    let mut f = Vec3::ZERO;
    let mut t = Vec3::ZERO;
    for r in &out[pairs.a_start[i] as usize..pairs.a_start[i + 1] as usize] {
        f += r.force;
        t += r.torque_a;
    }
    for &pk in &pairs.b_pairs[pairs.b_start[i] as usize..pairs.b_start[i + 1] as usize] {
        let pk = pk as usize;
        let r = &out[pk];
        let img = pairs.img[pk];
        if img == 0 {
            f -= r.force;
            t += r.torque_b;
        } else {
            let rot_t = images[img as usize].rot.transpose();
            f -= rot_t * r.force;
            t += rot_t * r.torque_b;
        }
    }
    (f, t)
}

/// [`gather_pair_results`] for the particles `start..start + f_out.len()` at once: their
/// sums set to zero, then each pair as `a` added to its particle in list order, then each
/// as `b` in `b_pairs` order. Each particle's sum takes the same terms in the same order as
/// there, so it has the same bits; but the loops run over the pairs, not the particles, so
/// a dilute gas's grains without pairs cost a store each, not a test and a branch.
fn scatter_pair_results(
    pairs: &crate::neighbour::PairList,
    out: &[PairResult],
    images: &[crate::boundary::Image],
    start: usize,
    f_out: &mut [Vec3],
    t_out: &mut [Vec3],
) {
    let end = start + f_out.len();
    f_out.fill(Vec3::ZERO);
    t_out.fill(Vec3::ZERO);
    let (a0, a1) = (pairs.a_start[start] as usize, pairs.a_start[end] as usize);
    for (&a, r) in pairs.a[a0..a1].iter().zip(&out[a0..a1]) {
        let k = a as usize - start;
        f_out[k] += r.force;
        t_out[k] += r.torque_a;
    }
    let (b0, b1) = (pairs.b_start[start] as usize, pairs.b_start[end] as usize);
    for &pk in &pairs.b_pairs[b0..b1] {
        let pk = pk as usize;
        let k = pairs.b[pk] as usize - start;
        let r = &out[pk];
        let img = pairs.img[pk];
        if img == 0 {
            f_out[k] -= r.force;
            t_out[k] += r.torque_b;
        } else {
            let rot_t = images[img as usize].rot.transpose();
            f_out[k] -= rot_t * r.force;
            t_out[k] += rot_t * r.torque_b;
        }
    }
}

/// A grain removed as crushed: its stable id, mass, where and when.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CrushedGrain {
    pub id: u32,
    pub mass: f64,
    pub pos: Vec3,
    pub time: f64,
    /// Its overlap, as a fraction of the smaller radius of the contact, when it was crushed.
    pub overlap_fraction: f64,
}

/// Builder input: materials and the interaction table.
#[derive(Clone, Debug, Default)]
pub struct MaterialSet {
    pub species: Vec<Material>,
    pub wall_materials: Vec<Material>,
    /// Particle–particle interactions, `species × species` (symmetric).
    pub pp: Vec<Interaction>,
    /// Particle–wall interactions, `species × wall_materials`.
    pub pw: Vec<Interaction>,
}

impl MaterialSet {
    /// One particle material, one wall material, the same interaction for both pairs.
    pub fn simple(particle: Material, wall: Material, it: Interaction) -> Self {
        MaterialSet {
            species: vec![particle],
            wall_materials: vec![wall],
            pp: vec![it],
            pw: vec![it],
        }
    }

    pub fn table(&self) -> PairTable {
        let ns = self.species.len();
        let nw = self.wall_materials.len();
        let mut pp = Vec::with_capacity(ns * ns);
        for a in 0..ns {
            for b in 0..ns {
                pp.push(PairParams::new(
                    &self.species[a],
                    &self.species[b],
                    &self.pp[a * ns + b],
                ));
            }
        }
        let mut pw = Vec::with_capacity(ns * nw);
        for a in 0..ns {
            for w in 0..nw {
                pw.push(PairParams::new(
                    &self.species[a],
                    &self.wall_materials[w],
                    &self.pw[a * nw + w],
                ));
            }
        }
        PairTable {
            n_species: ns,
            n_wall_materials: nw,
            particle_particle: pp,
            particle_wall: pw,
        }
    }
}

impl World {
    pub fn new(
        particles: ParticleSet,
        materials: &MaterialSet,
        walls: Vec<Wall>,
        periodicity: Periodicity,
        settings: Settings,
    ) -> Self {
        let n = particles.len();
        let nw = walls.len();
        let skin = if settings.skin > 0.0 {
            settings.skin
        } else {
            0.2 * particles.max_radius().max(1e-12)
        };
        let mut settings = settings;
        settings.skin = skin;
        World {
            neighbours: NeighbourList::new(skin, &periodicity),
            table: materials.table(),
            species: materials.species.clone(),
            wall_materials: materials.wall_materials.clone(),
            particles,
            poses: walls.iter().map(|w| w.motion.pose(0.0)).collect(),
            walls,
            periodicity,
            wall_state: vec![WallContactList::new(); n],
            settings,
            time: 0.0,
            steps: 0,
            wall_loads: vec![WallLoad::default(); nw],
            timers: StageTimes::default(),
            energy: EnergyAccount::default(),
            guard_stats: GuardStats::default(),
            outflow_count: 0,
            outflow_mass: 0.0,
            pair_contacts: 0,
            wall_contacts: 0,
            servos: Vec::new(),
            crushed: Vec::new(),
            start_count: n,
            pending_removal: Vec::new(),
            pair_out: Vec::new(),
            lanes: true,
            elastic_pairs: 0.0,
            prepared: false,
            failure: None,
            kick_pending: false,
        }
    }

    /// Smallest Rayleigh time step over the particles present.
    pub fn rayleigh_dt(&self) -> f64 {
        let mut dt = f64::INFINITY;
        for i in 0..self.particles.len() {
            let m = &self.species[self.particles.species[i] as usize];
            dt = dt.min(m.rayleigh_dt(self.particles.radius[i]));
        }
        dt
    }

    /// The failure that stopped the run, if any.
    pub fn failure(&self) -> Option<&StabilityFailure> {
        self.failure.as_ref()
    }

    /// The `stability` entry of a summary.
    pub fn stability_report(&self) -> StabilityReport {
        StabilityReport {
            status: if self.failure.is_some() {
                "failed"
            } else {
                "ok"
            },
            checks: vec!["non_finite", "overlap", "move", "escape", "energy_growth"],
            max_overlap_fraction: self.guard_stats.max_overlap_fraction,
            max_move_fraction: self.guard_stats.max_move_fraction,
            energy_growth_fraction: self.energy.worst_growth,
            crushed_grains: self.crushed.len(),
            failure: self.failure.clone(),
        }
    }

    fn fail(
        &mut self,
        check: Check,
        particle: Option<usize>,
        value: f64,
        limit: f64,
        message: String,
    ) -> StabilityFailure {
        let dt = self.settings.dt;
        let tr = self.rayleigh_dt();
        let mut suggested = (0.5 * dt).min(0.2 * tr);
        if check == Check::Move {
            if let Some(i) = particle {
                let v = self.particles.vel[i].length();
                if v > 0.0 {
                    suggested = suggested.min(0.5 * self.particles.radius[i] / v);
                }
            }
        }
        let message = match particle {
            Some(i) if i < self.particles.len() => {
                let x = self.particles.pos[i];
                format!("{message} (at x = {:.6e}, {:.6e}, {:.6e} m)", x.x, x.y, x.z)
            }
            _ => message,
        };
        let f = StabilityFailure {
            check,
            step: self.steps,
            time: self.time,
            particle: particle.and_then(|i| self.particles.id.get(i).copied()),
            value,
            limit,
            dt,
            suggested_dt: suggested,
            message,
        };
        self.failure = Some(f.clone());
        f
    }

    fn update_poses(&mut self) {
        for (k, w) in self.walls.iter().enumerate() {
            self.poses[k] = w.motion.pose(self.time);
        }
        for s in &self.servos {
            let p = &mut self.poses[s.wall];
            p.offset += s.direction * s.offset;
            p.velocity += s.direction * s.speed;
            p.fixed = false;
        }
    }

    /// Moves each servo wall for the next step from the force it felt in this one.
    fn update_servos(&mut self) {
        let dt = self.settings.dt;
        for s in self.servos.iter_mut() {
            let l = &self.wall_loads[s.wall];
            let felt = -l.force.dot(s.direction);
            let response = l.damping + l.stiffness * dt;
            let v =
                s.gain * (s.target_force - felt + l.damping * s.speed) / (1.0 + s.gain * response);
            let v = if v.is_finite() {
                v.clamp(-s.max_speed, s.max_speed)
            } else {
                // An infinite gain: the speed that cancels the error in one step.
                let e = s.target_force - felt + l.damping * s.speed;
                if response > 0.0 {
                    (e / response).clamp(-s.max_speed, s.max_speed)
                } else {
                    s.max_speed.copysign(e)
                }
            };
            s.speed = v;
            s.offset += v * dt;
        }
    }

    /// Flags the particles at the given current indices for removal at the start of the next
    /// step (they leave the simulation like outflow, but are not counted as outflow).
    pub fn remove(&mut self, indices: &[usize]) {
        if indices.is_empty() {
            return;
        }
        if self.pending_removal.len() != self.particles.len() {
            self.pending_removal = vec![false; self.particles.len()];
        }
        for &i in indices {
            self.pending_removal[i] = true;
        }
    }

    /// True when particle `i` is flagged by [`World::remove`] and goes at the next step.
    pub fn is_pending_removal(&self, i: usize) -> bool {
        self.pending_removal.get(i).copied().unwrap_or(false)
    }

    /// Gravity split into the part with a potential (along non-periodic axes) and the part
    /// along periodic axes, whose work the energy account counts as a source instead.
    fn gravity_split(&self) -> (Vec3, Vec3) {
        let g = self.settings.gravity;
        let mut with_potential = g;
        let mut periodic = Vec3::ZERO;
        for a in 0..3 {
            if self.periodicity.axes[a].is_some() {
                with_potential[a] = 0.0;
                periodic[a] = g[a];
            }
        }
        (with_potential, periodic)
    }

    /// Energy carried out of the account by particles that leave the simulation.
    fn account_removed(&mut self, remove: &[bool]) {
        let (g_eff, _) = self.gravity_split();
        let p = &self.particles;
        let mut e = 0.0;
        for (i, &r) in remove.iter().enumerate() {
            if r {
                e += 0.5 * p.mass[i] * p.vel[i].length_squared()
                    + 0.5 / p.inv_inertia[i] * p.omega[i].length_squared()
                    - p.mass[i] * g_eff.dot(p.pos[i]);
            }
        }
        self.energy.removed += e;
    }

    fn rebuild(&mut self, remove: &[bool]) -> Result<(), StabilityFailure> {
        let t0 = Instant::now();
        // The per-pair results are scratch: free them so that the old and new lists are not
        // held together with them at the rebuild's peak.
        self.pair_out = Vec::new();
        let r = self.neighbours.rebuild(
            &mut self.particles,
            &mut self.wall_state,
            remove,
            &self.periodicity,
            &self.walls,
            &self.poses,
            self.time,
        );
        self.timers.neighbour_s += t0.elapsed().as_secs_f64();
        match r {
            Ok(_) => Ok(()),
            Err(e) => {
                let msg = e.to_string();
                let pid = match e {
                    NeighbourError::DuplicateImage { id, .. } => self.particles.index_of(id),
                    _ => None,
                };
                Err(self.fail(Check::Escape, pid, 0.0, 0.0, msg))
            }
        }
    }

    /// Computes the forces of the current state (done once before the first step).
    pub fn prepare(&mut self) -> Result<(), StabilityFailure> {
        if self.prepared {
            return Ok(());
        }
        // A non-finite initial state (bad input) is reported before the first neighbour
        // build: an infinite coordinate would stall the grid sizing, and a NaN would spread
        // through the pair forces so that a neighbour, not the culprit, got the blame.
        let p = &self.particles;
        if let Some(i) = (0..p.len())
            .find(|&i| !(p.pos[i].is_finite() && p.vel[i].is_finite() && p.omega[i].is_finite()))
        {
            return Err(self.fail(
                Check::NonFinite,
                Some(i),
                f64::NAN,
                0.0,
                "initial position or velocity is not finite".into(),
            ));
        }
        self.update_poses();
        self.rebuild(&[])?;
        self.compute_forces()?;
        self.prepared = true;
        self.check_energy(true)?;
        Ok(())
    }

    /// Advances one time step.
    pub fn step(&mut self) -> Result<(), StabilityFailure> {
        self.step_deferring(false)
    }

    /// One step; with `defer_kick`, its second half kick is left to the next step's drift
    /// loop when no energy check is due (the caller must take that step next:
    /// [`World::run_steps`]).
    fn step_deferring(&mut self, defer_kick: bool) -> Result<(), StabilityFailure> {
        if let Some(f) = &self.failure {
            return Err(f.clone());
        }
        self.prepare()?;
        let dt = self.settings.dt;
        let g = self.settings.gravity;
        let t0 = Instant::now();
        let finish_kick = std::mem::take(&mut self.kick_pending);
        let refs = self.neighbours.move_refs(self.particles.len());
        let domain = self.settings.domain;
        let drift = integrate::kick_drift(&mut self.particles, dt, g, finish_kick, refs, domain);
        self.timers.integration_s += t0.elapsed().as_secs_f64();
        if let Some(i) = drift.bad_kick {
            // The previous step's half kick failed: reported as that step's, as `kick`
            // would have (the step is not counted; the grain to blame is left undrifted,
            // the others have drifted).
            return Err(self.kick_failed(i));
        }
        let (worst_move, wi, bad) = (drift.worst_move, drift.worst_i, drift.bad);
        // The drift has taken the state to t + dt: count the step now, so that a failure
        // found by the move and non-finite checks names the step being taken, as the
        // overlap, escape and energy checks (which run after this point) do.
        self.time += dt;
        self.steps += 1;
        self.guard_stats.max_move_fraction = self.guard_stats.max_move_fraction.max(worst_move);
        if let Some(i) = bad {
            return Err(self.fail(
                Check::NonFinite,
                Some(i),
                f64::NAN,
                0.0,
                "position or velocity is not finite".into(),
            ));
        }
        let lim = self.settings.guard.max_move_fraction;
        if worst_move > lim {
            return Err(self.fail(
                Check::Move,
                Some(wi),
                worst_move,
                lim,
                format!("moved {worst_move:.3} radii in one step (limit {lim})"),
            ));
        }
        // Gravity's work along periodic axes in this drift (x moved by v dt with the
        // half-kicked v, exactly the displacement the drift used), for the energy check.
        let (_, g_per) = self.gravity_split();
        if g_per != Vec3::ZERO {
            let p = &self.particles;
            let w: f64 = (0..p.len()).map(|i| p.mass[i] * g_per.dot(p.vel[i])).sum();
            self.energy.gravity_work += w * dt;
        }
        self.update_poses();
        // Outflow through the domain box, and particles removed by the caller.
        let mut remove = std::mem::take(&mut self.pending_removal);
        if remove.len() != self.particles.len() {
            remove.clear();
        }
        if let Some((lo, hi)) = self.settings.domain {
            let p = &self.particles;
            // The drift has looked for particles outside the box.
            if drift.outside {
                if remove.is_empty() {
                    remove = vec![false; p.len()];
                }
                for (i, x) in p.pos.iter().enumerate() {
                    if x.cmplt(lo).any() || x.cmpgt(hi).any() {
                        if !remove[i] {
                            self.outflow_count += 1;
                            self.outflow_mass += p.mass[i];
                        }
                        remove[i] = true;
                    }
                }
            }
        }
        if !remove.is_empty() {
            self.account_removed(&remove);
        }
        // The rebuild test, from the displacements the drift measured (the particles have
        // not moved since).
        if !remove.is_empty()
            || match drift.moved2 {
                Some((m, ma)) => self.neighbours.note_moves(m, ma, &self.walls, self.time),
                None => true,
            }
        {
            self.rebuild(&remove)?;
        }
        self.compute_forces()?;
        if !self.servos.is_empty() {
            self.update_servos();
        }
        let every = self.settings.guard.energy_every;
        let energy_due = every > 0 && self.steps % every == 0;
        if defer_kick && !energy_due {
            // Nothing reads the velocities before the next step's drift, which does this
            // half kick in its own loop (the same bits).
            self.kick_pending = true;
            return Ok(());
        }
        let t0 = Instant::now();
        let bad = integrate::kick(&mut self.particles, dt, g);
        self.timers.integration_s += t0.elapsed().as_secs_f64();
        if let Some(i) = bad {
            return Err(self.kick_failed(i));
        }
        if energy_due {
            self.check_energy(false)?;
        }
        Ok(())
    }

    /// The failure of a step's second half kick: particle `i`'s velocity or spin is not
    /// finite.
    fn kick_failed(&mut self, i: usize) -> StabilityFailure {
        self.fail(
            Check::NonFinite,
            Some(i),
            f64::NAN,
            0.0,
            "velocity is not finite".into(),
        )
    }

    /// Runs `n` steps (stops at the first failure). The same results as `n` calls of
    /// [`World::step`], a little faster: each step but the last leaves its second half kick
    /// to the next step's drift loop, one pass over the particles fewer per step.
    pub fn run_steps(&mut self, n: u64) -> Result<(), StabilityFailure> {
        for k in 0..n {
            self.step_deferring(k + 1 < n)?;
        }
        debug_assert!(!self.kick_pending);
        Ok(())
    }

    fn check_energy(&mut self, initial: bool) -> Result<(), StabilityFailure> {
        let t0 = Instant::now();
        let (kt, kr) = self.particles.kinetic_energy();
        let (g_eff, _) = self.gravity_split();
        let mut pe = 0.0;
        for i in 0..self.particles.len() {
            pe -= self.particles.mass[i] * g_eff.dot(self.particles.pos[i]);
        }
        let e = &mut self.energy;
        e.kinetic = kt;
        e.rotational = kr;
        e.potential = pe;
        e.elastic = self.elastic_pairs;
        let total = e.total();
        self.timers.measurement_s += t0.elapsed().as_secs_f64();
        if initial || e.initial.is_none() {
            e.initial = Some(total - e.wall_work - e.gravity_work + e.removed);
            e.scale = e.scale.max(kt + kr + e.elastic);
            return Ok(());
        }
        let e0 = e.initial.unwrap();
        // Potential energy released counts towards the scale (a settling bed).
        e.scale = e
            .scale
            .max(kt + kr + e.elastic)
            .max((e0 - pe + e.gravity_work).abs().min(1e300));
        let scale = e.scale.max(1e-300);
        // Gravity's work along periodic axes is a source (a periodic chute speeds up
        // downhill); without it such flows tripped the check.
        let growth = (total + e.removed - e0 - e.wall_work - e.gravity_work) / scale;
        e.worst_growth = e.worst_growth.max(growth);
        let tol = self.settings.guard.energy_tolerance;
        if growth > tol {
            return Err(self.fail(
                Check::EnergyGrowth,
                None,
                growth,
                tol,
                format!("energy grew by {:.3} of its scale without a source", growth),
            ));
        }
        Ok(())
    }

    fn compute_forces(&mut self) -> Result<(), StabilityFailure> {
        let t0 = Instant::now();
        let law_clip = self.settings.clip;
        let res = match self.table.common_rolling_model() {
            Some(RollingModel::None) => self.forces_with(ContactLaw::new(law_clip, NoRolling)),
            Some(RollingModel::ConstantTorque) => {
                self.forces_with(ContactLaw::new(law_clip, ConstantTorque))
            }
            Some(RollingModel::Epsd) => self.forces_with(ContactLaw::new(law_clip, Epsd)),
            None => self.forces_with(ContactLaw::new(law_clip, MixedRolling)),
        };
        self.timers.contacts_s += t0.elapsed().as_secs_f64();
        res
    }

    fn forces_with<R: RollingLaw>(&mut self, law: ContactLaw<R>) -> Result<(), StabilityFailure> {
        let dt = self.settings.dt;
        let t0 = Instant::now();
        let use_active = self.neighbours.update_active(&self.particles);
        self.timers.neighbour_s += t0.elapsed().as_secs_f64();
        // The pairs evaluated: the active ones, or the whole list. Their history is the
        // full list's, at `idx` (the active list) or in place.
        let NeighbourList {
            pairs: full,
            active,
            images,
            ..
        } = &mut self.neighbours;
        let crate::neighbour::PairList {
            a: full_a,
            b: full_b,
            img: full_img,
            hist: full_hist,
            ..
        } = full;
        let (pa, pb, pimg, idx) = if use_active {
            let l = &active.list;
            (&l.a[..], &l.b[..], &l.img[..], Some(&active.idx[..]))
        } else {
            (&full_a[..], &full_b[..], &full_img[..], None)
        };
        let n_eval = pa.len();
        if self.pair_out.len() != n_eval {
            self.pair_out.resize(n_eval, PairResult::default());
        }
        // Pass 1: one result per pair.
        let pass = PairPass {
            a: pa,
            b: pb,
            img: pimg,
            idx,
            particles: &self.particles,
            images: &images.images,
            table: &self.table,
            law,
            dt,
            lanes: self.lanes && lanes_available(),
        };
        let pass = |start: usize,
                    out: &mut [PairResult],
                    hist: &mut [ContactHistory],
                    off: usize| { pass.run(start, out, hist, off) };
        let chunk_res = match idx {
            None => par::map_chunks2(
                &mut self.pair_out,
                &mut full_hist[..],
                PAIR_CHUNK,
                |s, o, h| pass(s, o, h, s),
            ),
            Some(_) => {
                // The full list's chunks, each with its active pairs (`chunk_start`) and its
                // stretch of the history.
                let cs = &active.chunk_start;
                let mut items = Vec::with_capacity(cs.len().saturating_sub(1));
                let mut out_rest = &mut self.pair_out[..];
                let mut hist_rest = &mut full_hist[..];
                for c in 0..cs.len().saturating_sub(1) {
                    let (s, e) = (cs[c] as usize, cs[c + 1] as usize);
                    let h_len = PAIR_CHUNK.min(hist_rest.len());
                    let (o, or) = std::mem::take(&mut out_rest).split_at_mut(e - s);
                    let (h, hr) = std::mem::take(&mut hist_rest).split_at_mut(h_len);
                    out_rest = or;
                    hist_rest = hr;
                    items.push((s, o, h, c * PAIR_CHUNK));
                }
                par::map_items(items, |_, (s, o, h, off)| pass(s, o, h, off))
            }
        };
        let mut worst = 0.0;
        let mut worst_k = 0;
        let mut touching = 0;
        let mut elastic = 0.0;
        for c in chunk_res {
            if c.worst > worst {
                worst = c.worst;
                worst_k = c.worst_k;
            }
            touching += c.touching;
            elastic += c.elastic;
        }
        self.pair_contacts = touching;
        // Pass 2: each particle gathers its pairs, then its wall contacts.
        let images = &self.neighbours.images.images;
        let pairs = if use_active {
            &self.neighbours.active.list
        } else {
            &self.neighbours.pairs
        };
        let mesh = &self.neighbours.mesh;
        let near = &self.neighbours.near_walls;
        let table = &self.table;
        let out = &self.pair_out;
        let walls = &self.walls;
        let poses = &self.poses;
        let nw = walls.len();
        let ParticleSet {
            pos,
            vel,
            omega,
            force,
            torque,
            radius,
            mass,
            inv_inertia,
            species,
            ..
        } = &mut self.particles;
        let (pos, vel, omega, radius, mass, inv_inertia, species) = (
            &*pos,
            &*vel,
            &*omega,
            &*radius,
            &*mass,
            &*inv_inertia,
            &*species,
        );
        // Servo directions by wall, for the stiffness and damping the servos need.
        let mut servo_dir: SmallVec<[Option<Vec3>; 8]> = SmallVec::from_elem(None, nw);
        for s in &self.servos {
            if let Some(d) = servo_dir.get_mut(s.wall) {
                *d = Some(s.direction);
            }
        }
        let servo_dir = &servo_dir;
        // The walls tested only for the grains listed near them (fixed then and now), and
        // whether a grain with no candidates can skip the walls (its contact list was
        // emptied at the rebuild).
        let by_list: SmallVec<[bool; 8]> = (0..nw)
            .map(|wi| near.listed.get(wi).copied().unwrap_or(false) && poses[wi].fixed)
            .collect();
        let skip_free =
            !near.listed.is_empty() && walls.iter().zip(&by_list).all(|(w, &l)| l || w.is_mesh());
        let by_list = &by_list;
        let wall_res = par::map_chunks3(
            force,
            torque,
            &mut self.wall_state,
            PARTICLE_CHUNK,
            |start, f_out, t_out, ws| {
                let mut loads: SmallVec<[WallLoad; 8]> =
                    SmallVec::from_elem(WallLoad::default(), nw);
                let mut power = 0.0;
                let mut escape: Option<(usize, f64, usize)> = None;
                let mut worst_w = 0.0f64;
                let mut worst_wi = 0usize;
                let mut worst_wall = 0usize;
                let mut elastic_w = 0.0;
                if nw == 0 {
                    // No walls (a periodic gas): the pairs' sums are the whole force.
                    scatter_pair_results(pairs, out, images, start, f_out, t_out);
                    for l in ws.iter_mut() {
                        if !l.is_empty() {
                            l.clear();
                        }
                    }
                    return (
                        loads, power, escape, worst_w, worst_wi, elastic_w, worst_wall,
                    );
                }
                let mut hits: SmallVec<[(u16, WallHit); 4]> = SmallVec::new();
                let mut mesh_hits: Vec<crate::geometry::mesh::MeshContact> = Vec::new();
                let mut cand: Vec<u32> = Vec::new();
                let mut old = WallContactList::new();
                for k in 0..f_out.len() {
                    let i = start + k;
                    let (mut f, mut t) = if pairs.a_start[i] == pairs.a_start[i + 1]
                        && pairs.b_start[i] == pairs.b_start[i + 1]
                    {
                        // No pairs (most grains of a dilute gas): no call.
                        (Vec3::ZERO, Vec3::ZERO)
                    } else {
                        gather_pair_results(pairs, out, images, i)
                    };
                    // Wall contacts.
                    let (mut c, ce) = near.range(i);
                    if skip_free && c == ce && mesh.start.get(i) == mesh.start.get(i + 1) {
                        // Near no wall since the rebuild, which emptied its contact list.
                        debug_assert!(ws[k].is_empty());
                        f_out[k] = f;
                        t_out[k] = t;
                        continue;
                    }
                    hits.clear();
                    let xi = pos[i];
                    let ri = radius[i];
                    for (wi, w) in walls.iter().enumerate() {
                        while c < ce && (near.wall[c] as usize) < wi {
                            c += 1;
                        }
                        if by_list[wi] && !(c < ce && near.wall[c] as usize == wi) {
                            continue;
                        }
                        match &w.shape {
                            Shape::Mesh(_) => {}
                            _ => match w.analytic_contact(&poses[wi], xi, ri) {
                                Ok(Some(h)) => hits.push((wi as u16, h)),
                                Ok(None) => {}
                                Err(depth) => {
                                    if escape.is_none() {
                                        escape = Some((i, depth, wi));
                                    }
                                }
                            },
                        }
                    }
                    if !mesh.tri.is_empty() {
                        let (s, e) = (mesh.start[i] as usize, mesh.start[i + 1] as usize);
                        let mut c = s;
                        while c < e {
                            let wi = mesh.wall[c] as usize;
                            cand.clear();
                            while c < e && mesh.wall[c] as usize == wi {
                                cand.push(mesh.tri[c]);
                                c += 1;
                            }
                            if let Shape::Mesh(m) = &walls[wi].shape {
                                let pose = &poses[wi];
                                let w = &walls[wi];
                                let fold = mesh.fold[c - 1] as i32;
                                let xb = pose.to_body(xi);
                                let (xq, rot, o) = if fold == 0 {
                                    (xb, crate::math::DMat3::IDENTITY, Vec3::ZERO)
                                } else {
                                    let o = w.fold_origin();
                                    (
                                        o + w.fold_rotation(-fold) * (xb - o),
                                        w.fold_rotation(fold),
                                        o,
                                    )
                                };
                                mesh_hits.clear();
                                m.contacts(xq, ri, &cand, &mut mesh_hits);
                                for h in &mesh_hits {
                                    let (pt, nb) = if fold == 0 {
                                        (h.point, h.normal)
                                    } else {
                                        (o + rot * (h.point - o), rot * h.normal)
                                    };
                                    hits.push((
                                        wi as u16,
                                        WallHit {
                                            point: pose.to_world(pt),
                                            normal: pose.vector_to_world(nb),
                                            overlap: h.overlap,
                                            feature: h.triangle,
                                        },
                                    ));
                                }
                            }
                        }
                    }
                    if hits.is_empty() {
                        if !ws[k].is_empty() {
                            ws[k].clear();
                        }
                    } else {
                        // The old contacts move to `old`, the list gets the chunk's empty
                        // spare (a swap: nothing is copied); `old` becomes the spare
                        // afterwards. The spare starts unallocated in each chunk, so the
                        // chunk's first grain with wall contacts allocates once per step.
                        std::mem::swap(&mut old, &mut ws[k]);
                        let mi = mass[i];
                        let wi_i = omega[i];
                        for &(wi, h) in &hits {
                            let w = &walls[wi as usize];
                            // History: same wall and feature, else the nearest old contact on the
                            // same wall (a sphere rolling from one triangle onto the next).
                            let mut hist = ContactHistory::default();
                            let mut best = f64::INFINITY;
                            for oc in old.iter().filter(|c| c.wall == wi) {
                                let dd = if oc.feature == h.feature {
                                    -1.0
                                } else {
                                    (oc.point - h.point).length()
                                };
                                if dd < best && dd < ri {
                                    best = dd;
                                    hist = oc.hist;
                                }
                            }
                            let pose = &poses[wi as usize];
                            let lever = ri - h.overlap;
                            let v_wall = pose.surface_velocity(h.point);
                            let v_rel = vel[i] + wi_i.cross(h.normal * lever) - v_wall;
                            let inp = ContactInput {
                                overlap: h.overlap,
                                normal: h.normal,
                                v_rel,
                                r_eff: ri,
                                m_eff: mi,
                                lever_i: lever,
                                lever_j: 0.0,
                                omega_i: wi_i,
                                omega_j: pose.omega,
                                roll_inertia_i: 1.0 / inv_inertia[i] + mi * lever * lever,
                                roll_inertia_j: f64::INFINITY,
                                dt,
                            };
                            let pp = table.pw(species[i], w.material);
                            let o = law.compute(pp, &inp, &mut hist);
                            f += o.force;
                            t += o.torque_i;
                            let l = &mut loads[wi as usize];
                            l.force -= o.force;
                            let tw = (h.point - w.torque_origin).cross(-o.force) + o.torque_j;
                            l.torque += tw;
                            l.axial_torque += tw.dot(w.torque_axis);
                            l.contacts += 1;
                            if let Some(dir) = servo_dir[wi as usize] {
                                let c = h.normal.dot(dir);
                                // Hertz tangent stiffness 2 E* √(R δ) and the coefficient of
                                // the normal damping (contact::normal).
                                let s_n = 2.0 * pp.e_star * (ri * h.overlap).sqrt();
                                l.stiffness += s_n * c * c;
                                l.damping += pp.damp * (s_n * mi).sqrt() * c * c;
                            }
                            power += o.force.dot(v_wall);
                            elastic_w +=
                                crate::contact::normal::hertz_energy(o.normal_elastic, h.overlap);
                            let frac = h.overlap / ri;
                            if frac > worst_w {
                                worst_w = frac;
                                worst_wi = i;
                                worst_wall = wi as usize;
                            }
                            ws[k].push(WallContact {
                                wall: wi,
                                feature: h.feature,
                                point: h.point,
                                hist,
                            });
                        }
                        old.clear();
                    }
                    f_out[k] = f;
                    t_out[k] = t;
                }
                (
                    loads, power, escape, worst_w, worst_wi, elastic_w, worst_wall,
                )
            },
        );
        for l in self.wall_loads.iter_mut() {
            *l = WallLoad::default();
        }
        let mut escape = None;
        let mut worst_w = 0.0;
        let mut worst_wi = 0;
        let mut wall_contacts = 0;
        let mut worst_wall = 0;
        for (loads, power, esc, ww, wwi, ew, wwall) in wall_res {
            for (acc, l) in self.wall_loads.iter_mut().zip(loads.iter()) {
                acc.force += l.force;
                acc.torque += l.torque;
                acc.axial_torque += l.axial_torque;
                acc.contacts += l.contacts;
                acc.stiffness += l.stiffness;
                acc.damping += l.damping;
                wall_contacts += l.contacts as usize;
            }
            self.energy.wall_work += power * dt;
            if escape.is_none() {
                escape = esc;
            }
            if ww > worst_w {
                worst_w = ww;
                worst_wi = wwi;
                worst_wall = wwall;
            }
            elastic += ew;
        }
        self.wall_contacts = wall_contacts;
        self.elastic_pairs = elastic;
        if let Some((i, depth, wi)) = escape {
            let name = self.walls[wi].name.clone();
            return Err(self.fail(
                Check::Escape,
                Some(i),
                depth,
                0.0,
                format!("centre is {depth:.3e} m inside wall '{name}'"),
            ));
        }
        let lim = self.settings.guard.max_overlap_fraction;
        let (wp, wpi, with) = if worst > worst_w {
            let other = self
                .neighbours
                .pairs
                .b
                .get(worst_k)
                .map(|&b| self.particles.id[b as usize]);
            (
                worst,
                self.neighbours.pairs.a.get(worst_k).map(|&a| a as usize),
                format!("particle {}", other.unwrap_or(0)),
            )
        } else {
            (
                worst_w,
                Some(worst_wi),
                format!(
                    "wall '{}'",
                    self.walls.get(worst_wall).map_or("", |w| w.name.as_str())
                ),
            )
        };
        self.guard_stats.max_overlap_fraction = self.guard_stats.max_overlap_fraction.max(wp);
        if wp <= lim {
            return Ok(());
        }
        // Past the limit: crushed (with `crush`, within its bounds) or the run stops.
        let cap = (self.start_count / 100).max(10);
        let refused = if !self.settings.guard.crush {
            Some(String::new())
        } else if wp > 2.0 * lim {
            Some(", more than twice the limit: crushing removes grains only below that".into())
        } else if self.crushed.len() >= cap {
            Some(format!(
                ", and {} grains have been crushed already, the most crushing allows (1 % of \
                 the grains, at least 10): no longer a grain pinched here and there",
                self.crushed.len()
            ))
        } else {
            None
        };
        if let Some(why) = refused {
            return Err(self.fail(
                Check::Overlap,
                wpi,
                wp,
                lim,
                format!("overlap with {with} is {wp:.3} of the smaller radius (limit {lim}){why}"),
            ));
        }
        // The victim: the smaller grain of the pair, or the grain against the wall.
        let victim = if worst > worst_w {
            let a = self.neighbours.pairs.a[worst_k] as usize;
            let b = self.neighbours.pairs.b[worst_k] as usize;
            if self.particles.radius[b] < self.particles.radius[a] {
                b
            } else {
                a
            }
        } else {
            worst_wi
        };
        if !self.is_pending_removal(victim) {
            self.crushed.push(CrushedGrain {
                id: self.particles.id[victim],
                mass: self.particles.mass[victim],
                pos: self.particles.pos[victim],
                time: self.time,
                overlap_fraction: wp,
            });
            self.remove(&[victim]);
        }
        Ok(())
    }
}
