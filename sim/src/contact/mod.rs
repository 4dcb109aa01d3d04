//! Contact laws: Hertz–Mindlin (no slip) as EDEM defines it, composed from a normal, a
//! tangential and a rolling model in the fixed order normal → tangential → rolling.
//!
//! The models talk through one input struct ([`ContactInput`]) and one output struct
//! ([`ContactOutput`]); per-contact memory lives in [`ContactHistory`], owned by the
//! neighbour list (particle pairs) or by each particle's wall-contact list.

#[cfg(target_arch = "x86_64")]
pub mod lanes;
pub mod normal;
pub mod rolling;
pub mod tangential;

use crate::material::PairParams;
use crate::math::Vec3;

pub use normal::{HertzNormal, NormalOut};
pub use rolling::{ConstantTorque, Epsd, MixedRolling, NoRolling, RollingLaw};
pub use tangential::MindlinTangential;

/// Everything a contact law needs about one contact at one instant.
#[derive(Clone, Copy, Debug)]
pub struct ContactInput {
    /// Overlap δ_n > 0.
    pub overlap: f64,
    /// Unit normal from body i towards body j.
    pub normal: Vec3,
    /// Velocity of i relative to j at the contact point.
    pub v_rel: Vec3,
    /// Effective radius R*.
    pub r_eff: f64,
    /// Effective mass m*.
    pub m_eff: f64,
    /// Distance from i's centre to the contact point.
    pub lever_i: f64,
    /// Distance from j's centre to the contact point (0 for a wall).
    pub lever_j: f64,
    /// Angular velocities of i and j (a wall's own rotation rate for j).
    pub omega_i: Vec3,
    pub omega_j: Vec3,
    /// Rolling inertia of each side about the contact point, I + m l² (∞ for a wall).
    pub roll_inertia_i: f64,
    pub roll_inertia_j: f64,
    pub dt: f64,
}

/// The contact's result: the force on i (j gets the opposite) and the torques on each.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ContactOutput {
    pub force: Vec3,
    pub torque_i: Vec3,
    pub torque_j: Vec3,
    /// Elastic normal force (for the energy account and the overlap report).
    pub normal_elastic: f64,
    /// Tangential force on i (part of `force`), exposed for measurement and tests.
    pub tangential: Vec3,
}

/// Per-contact memory, kept for the life of the contact.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ContactHistory {
    /// Accumulated tangential displacement δ_t (in the current tangent plane).
    pub tangential: Vec3,
    /// EPSD rolling spring moment M_r^k.
    pub rolling: Vec3,
}

impl ContactHistory {
    pub fn is_zero(&self) -> bool {
        self.tangential == Vec3::ZERO && self.rolling == Vec3::ZERO
    }
    /// Rotates the stored vectors (a particle crossing a rotational-periodic seam).
    pub fn rotated(&self, rot: &glam::DMat3) -> Self {
        ContactHistory {
            tangential: *rot * self.tangential,
            rolling: *rot * self.rolling,
        }
    }
}

/// Whether the total normal force may become attractive near the end of a damped contact.
///
/// The engine's default is `AllowAttractive`: with the EDEM damping the measured coefficient
/// of restitution then equals the input one (verified by `sealdem validate`,
/// `restitution_*` rows). `ClipAtZero` forbids tension and raises the measured restitution
/// (input 0.2 gives about 0.33).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NormalClip {
    #[default]
    AllowAttractive,
    ClipAtZero,
}

/// Hertz–Mindlin (no slip) with the rolling law `R`, chosen once per run.
#[derive(Clone, Copy, Debug, Default)]
pub struct ContactLaw<R: RollingLaw> {
    pub normal: HertzNormal,
    pub tangential: MindlinTangential,
    pub rolling: R,
}

impl<R: RollingLaw> ContactLaw<R> {
    pub fn new(clip: NormalClip, rolling: R) -> Self {
        ContactLaw {
            normal: HertzNormal { clip },
            tangential: MindlinTangential,
            rolling,
        }
    }

    /// Evaluates one contact and updates its history.
    #[inline(always)]
    pub fn compute(
        &self,
        p: &PairParams,
        inp: &ContactInput,
        hist: &mut ContactHistory,
    ) -> ContactOutput {
        let n = self.normal.compute(p, inp);
        let ft = self.tangential.compute(p, inp, &n, &mut hist.tangential);
        // Force on i: the normal force pushes i away from j (−n).
        let force = ft - inp.normal * n.total;
        let nxf = inp.normal.cross(ft);
        let mut torque_i = nxf * inp.lever_i;
        let mut torque_j = nxf * inp.lever_j;
        let (ri, rj) = self.rolling.compute(p, inp, &n, &mut hist.rolling);
        torque_i += ri;
        torque_j += rj;
        ContactOutput {
            force,
            torque_i,
            torque_j,
            normal_elastic: n.elastic,
            tangential: ft,
        }
    }
}

/// Memory of one sphere–wall contact, kept by the sphere.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct WallContact {
    pub wall: u16,
    /// Triangle index for meshes, 0 for analytic walls.
    pub feature: u32,
    /// Contact point (world) at the last step, to carry history across mesh triangles.
    pub point: Vec3,
    pub hist: ContactHistory,
}

/// A sphere's wall contacts. A plain `Vec` (24 bytes, no allocation for the many grains
/// that touch no wall); its capacity is reused from step to step.
pub type WallContactList = Vec<WallContact>;
