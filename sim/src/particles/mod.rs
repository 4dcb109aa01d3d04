//! Particles: the [`ParticleSet`] (structure of arrays, one `Vec` per field), size
//! distributions and the generators that fill regions with grains.

pub mod distribution;
pub mod fill;

use crate::math::Vec3;

/// All spheres of a scene, one vector per field. Index order changes when the neighbour
/// search reorders particles for locality; `id` is the stable identity.
#[derive(Clone, Debug, Default)]
pub struct ParticleSet {
    pub pos: Vec<Vec3>,
    pub vel: Vec<Vec3>,
    pub omega: Vec<Vec3>,
    /// Total contact force of the last step (gravity excluded).
    pub force: Vec<Vec3>,
    /// Total contact torque of the last step.
    pub torque: Vec<Vec3>,
    pub radius: Vec<f64>,
    pub mass: Vec<f64>,
    pub inv_mass: Vec<f64>,
    pub inv_inertia: Vec<f64>,
    pub species: Vec<u16>,
    pub id: Vec<u32>,
    next_id: u32,
}

/// Spare arrays for [`ParticleSet::permute_with`], one per element type (38 bytes per
/// particle when filled).
#[derive(Clone, Debug, Default)]
pub struct PermuteScratch {
    vec3: Vec<Vec3>,
    f64: Vec<f64>,
    u16: Vec<u16>,
    u32: Vec<u32>,
}

/// One particle, for building and for reading back.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Particle {
    pub pos: Vec3,
    pub vel: Vec3,
    pub omega: Vec3,
    pub radius: f64,
    pub species: u16,
}

impl ParticleSet {
    pub fn new() -> Self {
        Self::default()
    }

    pub fn len(&self) -> usize {
        self.pos.len()
    }

    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }

    /// Adds a sphere of the given density; returns its stable id.
    pub fn push(&mut self, p: Particle, density: f64) -> u32 {
        let mass = density * 4.0 / 3.0 * std::f64::consts::PI * p.radius.powi(3);
        let inertia = 0.4 * mass * p.radius * p.radius;
        self.pos.push(p.pos);
        self.vel.push(p.vel);
        self.omega.push(p.omega);
        self.force.push(Vec3::ZERO);
        self.torque.push(Vec3::ZERO);
        self.radius.push(p.radius);
        self.mass.push(mass);
        self.inv_mass.push(1.0 / mass);
        self.inv_inertia.push(1.0 / inertia);
        self.species.push(p.species);
        let id = self.next_id;
        self.id.push(id);
        self.next_id += 1;
        id
    }

    /// Moment of inertia of particle `i` about its centre.
    pub fn inertia(&self, i: usize) -> f64 {
        1.0 / self.inv_inertia[i]
    }

    pub fn min_radius(&self) -> f64 {
        self.radius.iter().copied().fold(f64::INFINITY, f64::min)
    }

    pub fn max_radius(&self) -> f64 {
        self.radius.iter().copied().fold(0.0, f64::max)
    }

    /// Reorders (and drops) particles: `order[new] = old`.
    pub fn permute(&mut self, order: &[u32]) {
        self.permute_with(order, &mut PermuteScratch::default());
    }

    /// [`permute`](Self::permute) through spare buffers kept by the caller: each array is
    /// gathered into a spare and swapped with it, so that a reorder of an unchanged count
    /// allocates nothing (with eleven fresh arrays the rebuild's reorder took 0.19 s of 200
    /// rebuilds of the dilute gas on two threads against 0.10 s on one; with the spares 0.13
    /// and 0.08 s).
    pub fn permute_with(&mut self, order: &[u32], s: &mut PermuteScratch) {
        fn apply<T: Copy + Default + Send + Sync>(
            v: &mut Vec<T>,
            order: &[u32],
            spare: &mut Vec<T>,
        ) {
            crate::par::gather_into(v, order, spare);
            std::mem::swap(v, spare);
        }
        apply(&mut self.pos, order, &mut s.vec3);
        apply(&mut self.vel, order, &mut s.vec3);
        apply(&mut self.omega, order, &mut s.vec3);
        apply(&mut self.force, order, &mut s.vec3);
        apply(&mut self.torque, order, &mut s.vec3);
        apply(&mut self.radius, order, &mut s.f64);
        apply(&mut self.mass, order, &mut s.f64);
        apply(&mut self.inv_mass, order, &mut s.f64);
        apply(&mut self.inv_inertia, order, &mut s.f64);
        apply(&mut self.species, order, &mut s.u16);
        apply(&mut self.id, order, &mut s.u32);
    }

    /// Index of the particle with stable id `id`, by linear search (use [`IdIndex`] in loops).
    pub fn index_of(&self, id: u32) -> Option<usize> {
        self.id.iter().position(|&x| x == id)
    }

    /// Total kinetic energy (translation and rotation).
    pub fn kinetic_energy(&self) -> (f64, f64) {
        let mut kt = 0.0;
        let mut kr = 0.0;
        for i in 0..self.len() {
            kt += 0.5 * self.mass[i] * self.vel[i].length_squared();
            kr += 0.5 / self.inv_inertia[i] * self.omega[i].length_squared();
        }
        (kt, kr)
    }

    /// Approximate bytes held per particle by this set.
    pub fn bytes_per_particle() -> usize {
        5 * std::mem::size_of::<Vec3>() + 4 * 8 + 2 + 4
    }
}

/// Maps stable ids to current indices (rebuilt after each reorder).
#[derive(Clone, Debug, Default)]
pub struct IdIndex {
    map: Vec<u32>,
}

impl IdIndex {
    pub fn build(set: &ParticleSet) -> Self {
        let n = set.id.iter().copied().max().map_or(0, |m| m as usize + 1);
        let mut map = vec![u32::MAX; n];
        for (i, &id) in set.id.iter().enumerate() {
            map[id as usize] = i as u32;
        }
        IdIndex { map }
    }
    pub fn get(&self, id: u32) -> Option<usize> {
        self.map
            .get(id as usize)
            .copied()
            .filter(|&i| i != u32::MAX)
            .map(|i| i as usize)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn permute_keeps_identity() {
        let mut s = ParticleSet::new();
        for k in 0..4 {
            s.push(
                Particle {
                    pos: Vec3::splat(k as f64),
                    vel: Vec3::ZERO,
                    omega: Vec3::ZERO,
                    radius: 1.0 + k as f64,
                    species: 0,
                },
                1000.0,
            );
        }
        s.permute(&[3, 1, 0]);
        assert_eq!(s.id, vec![3, 1, 0]);
        assert_eq!(s.radius, vec![4.0, 2.0, 1.0]);
        let idx = IdIndex::build(&s);
        assert_eq!(idx.get(0), Some(2));
        assert_eq!(idx.get(2), None);
    }

    /// The spares carry the previous reorder's arrays: a second reorder through the same
    /// scratch, with fewer particles, must still equal a plain one.
    #[test]
    fn permute_with_reused_spares_equals_permute() {
        let mut a = ParticleSet::new();
        for k in 0..6 {
            a.push(
                Particle {
                    pos: Vec3::new(k as f64, 0.5 * k as f64, -(k as f64)),
                    vel: Vec3::splat(0.1 * k as f64),
                    omega: Vec3::new(0.0, k as f64, 0.0),
                    radius: 1.0 + k as f64,
                    species: (k % 2) as u16,
                },
                1000.0 + k as f64,
            );
        }
        let mut b = a.clone();
        let mut scratch = PermuteScratch::default();
        for order in [&[5u32, 3, 1, 0, 2, 4][..], &[4, 0, 2, 1][..]] {
            a.permute(order);
            b.permute_with(order, &mut scratch);
            assert_eq!(a.pos, b.pos);
            assert_eq!(a.vel, b.vel);
            assert_eq!(a.omega, b.omega);
            assert_eq!(a.radius, b.radius);
            assert_eq!(a.mass, b.mass);
            assert_eq!(a.inv_inertia, b.inv_inertia);
            assert_eq!(a.species, b.species);
            assert_eq!(a.id, b.id);
        }
        assert_eq!(b.len(), 4);
    }
}
