//! Walls: analytic planes and finite cylinders, triangle meshes (from STL), and their rigid
//! motion (constant rotation, sinusoidal translation, or both).

pub mod cylinder;
pub mod mesh;
pub mod plane;
pub mod seal;
pub mod stl;

use std::sync::Arc;

use crate::math::{DMat3, DQuat, Vec3};
pub use cylinder::{Cylinder, SolidSide};
pub use mesh::TriMesh;
pub use plane::Plane;

/// Constant-rate rotation about an axis.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rotation {
    pub origin: Vec3,
    /// Unit axis; positive `omega` is right-handed about it.
    pub axis: Vec3,
    /// Angular speed, rad/s.
    pub omega: f64,
}

/// Sinusoidal translation s(t) = A sin(2π f t + φ) d.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Oscillation {
    pub amplitude: f64,
    pub frequency: f64,
    pub direction: Vec3,
    pub phase: f64,
}

/// A wall's rigid motion. Rotation is about `rotation.origin`, which travels with the
/// translation.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Motion {
    pub rotation: Option<Rotation>,
    pub translation: Option<Oscillation>,
}

/// Where a wall is at one instant: body → world is x_w = o + s + R (x_b − o).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    pub rot: DMat3,
    pub rot_inv: DMat3,
    pub origin: Vec3,
    pub offset: Vec3,
    pub velocity: Vec3,
    pub omega: Vec3,
    /// True when the pose is the identity (no transform needed).
    pub fixed: bool,
}

impl Pose {
    pub const IDENTITY: Pose = Pose {
        rot: DMat3::IDENTITY,
        rot_inv: DMat3::IDENTITY,
        origin: Vec3::ZERO,
        offset: Vec3::ZERO,
        velocity: Vec3::ZERO,
        omega: Vec3::ZERO,
        fixed: true,
    };

    #[inline(always)]
    pub fn to_body(&self, x: Vec3) -> Vec3 {
        if self.fixed {
            x
        } else {
            self.origin + self.rot_inv * (x - self.origin - self.offset)
        }
    }
    #[inline(always)]
    pub fn to_world(&self, x: Vec3) -> Vec3 {
        if self.fixed {
            x
        } else {
            self.origin + self.offset + self.rot * (x - self.origin)
        }
    }
    #[inline(always)]
    pub fn vector_to_world(&self, v: Vec3) -> Vec3 {
        if self.fixed { v } else { self.rot * v }
    }
    /// Velocity of the wall's material at world point `p`.
    #[inline(always)]
    pub fn surface_velocity(&self, p: Vec3) -> Vec3 {
        if self.fixed {
            Vec3::ZERO
        } else {
            self.omega.cross(p - self.origin - self.offset) + self.velocity
        }
    }
}

impl Motion {
    pub fn is_static(&self) -> bool {
        self.rotation.is_none() && self.translation.is_none()
    }

    pub fn pose(&self, t: f64) -> Pose {
        if self.is_static() {
            return Pose::IDENTITY;
        }
        let (rot, origin, omega) = match self.rotation {
            Some(r) => (
                DMat3::from_quat(DQuat::from_axis_angle(r.axis, r.omega * t)),
                r.origin,
                r.axis * r.omega,
            ),
            None => (DMat3::IDENTITY, Vec3::ZERO, Vec3::ZERO),
        };
        let (offset, velocity) = match self.translation {
            Some(o) => {
                let w = std::f64::consts::TAU * o.frequency;
                let arg = w * t + o.phase;
                (
                    o.direction * (o.amplitude * arg.sin()),
                    o.direction * (o.amplitude * w * arg.cos()),
                )
            }
            None => (Vec3::ZERO, Vec3::ZERO),
        };
        Pose {
            rot,
            rot_inv: rot.transpose(),
            origin,
            offset,
            velocity,
            omega,
            fixed: false,
        }
    }

    /// Upper bound on how far any wall point within `reach` of the rotation origin moves
    /// between times `t0` and `t1`.
    pub fn displacement_bound(&self, t0: f64, t1: f64, reach: f64) -> f64 {
        let mut d = 0.0;
        if let Some(r) = self.rotation {
            d += (r.omega * (t1 - t0)).abs().min(std::f64::consts::PI) * reach;
        }
        if let Some(o) = self.translation {
            let w = std::f64::consts::TAU * o.frequency;
            d += (o.amplitude * ((w * t1 + o.phase).sin() - (w * t0 + o.phase).sin())).abs();
        }
        d
    }
}

/// The surface of a wall, in its body frame.
#[derive(Clone, Debug)]
pub enum Shape {
    Plane(Plane),
    Cylinder(Cylinder),
    Mesh(Arc<TriMesh>),
}

/// One contact between a sphere and a wall, in world coordinates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WallHit {
    pub point: Vec3,
    /// Unit normal from the sphere centre towards the wall.
    pub normal: Vec3,
    pub overlap: f64,
    /// Which part of the wall (triangle index for meshes, 0 otherwise).
    pub feature: u32,
}

/// A wall: its shape, material, motion and the axis about which its torque is reported.
#[derive(Clone, Debug)]
pub struct Wall {
    pub name: String,
    pub shape: Shape,
    /// Index into the scene's wall materials.
    pub material: u16,
    pub motion: Motion,
    /// Torque on the wall is reported about this point and axis.
    pub torque_origin: Vec3,
    pub torque_axis: Vec3,
    /// Rotational symmetry of a mesh wall (in its body frame): the mesh needs to cover
    /// only one period (plus a margin); contacts are found by folding the sphere's position
    /// into that period. This lets a rotating periodic part (a keyed bit) serve a fixed
    /// periodic sector of the world at any angle.
    pub symmetry: Option<crate::boundary::Sector>,
}

impl Wall {
    pub fn new(name: &str, shape: Shape, material: u16) -> Self {
        Wall {
            name: name.to_string(),
            shape,
            material,
            motion: Motion::default(),
            torque_origin: Vec3::ZERO,
            torque_axis: Vec3::Z,
            symmetry: None,
        }
    }

    /// Which period (number of symmetry turns) a body-frame point lies in; 0 without symmetry.
    pub fn fold_index(&self, x_body: Vec3) -> i32 {
        match &self.symmetry {
            Some(s) => {
                let (phi, _) = s.polar(x_body);
                (phi / s.angle()).floor() as i32 % s.count as i32
            }
            None => 0,
        }
    }

    /// Rotation by `k` symmetry turns (identity without symmetry).
    pub fn fold_rotation(&self, k: i32) -> DMat3 {
        match (&self.symmetry, k) {
            (Some(s), k) if k != 0 => s.rotation(k),
            _ => DMat3::IDENTITY,
        }
    }

    /// Origin of the symmetry axis.
    pub fn fold_origin(&self) -> Vec3 {
        self.symmetry.map_or(Vec3::ZERO, |s| s.origin)
    }

    pub fn with_motion(mut self, motion: Motion) -> Self {
        if let Some(r) = motion.rotation {
            self.torque_origin = r.origin;
            self.torque_axis = r.axis;
        }
        self.motion = motion;
        self
    }

    pub fn is_mesh(&self) -> bool {
        matches!(self.shape, Shape::Mesh(_))
    }

    /// Largest distance of the wall's surface from its rotation origin (∞ for planes
    /// and cylinders without a bounded extent; used for neighbour-list margins of meshes).
    pub fn reach(&self) -> f64 {
        match &self.shape {
            Shape::Mesh(m) => {
                let o = self.motion.rotation.map_or(Vec3::ZERO, |r| r.origin);
                let (lo, hi) = m.bounding_box();
                let mut r: f64 = 0.0;
                for k in 0..8 {
                    let c = Vec3::new(
                        if k & 1 == 0 { lo.x } else { hi.x },
                        if k & 2 == 0 { lo.y } else { hi.y },
                        if k & 4 == 0 { lo.z } else { hi.z },
                    );
                    r = r.max((c - o).length());
                }
                r
            }
            _ => f64::INFINITY,
        }
    }

    /// True if an analytic wall could touch, or hold the centre of, a sphere of radius up
    /// to `reach` whose centre is within `reach` of `x` (always true for a mesh, whose
    /// candidates are its triangles). The neighbour list keeps the fixed walls near each
    /// particle by this test.
    pub fn near(&self, pose: &Pose, x: Vec3, reach: f64) -> bool {
        let xb = pose.to_body(x);
        match &self.shape {
            Shape::Plane(p) => p.near(xb, reach),
            Shape::Cylinder(c) => c.near(xb, reach),
            Shape::Mesh(_) => true,
        }
    }

    /// Contacts of a sphere (world centre `x`, radius `r`) with an analytic wall.
    /// Meshes are handled by the caller through candidate lists.
    /// Returns `Err(depth)` when the centre is on the solid side (the particle escaped).
    #[inline]
    pub fn analytic_contact(&self, pose: &Pose, x: Vec3, r: f64) -> Result<Option<WallHit>, f64> {
        let xb = pose.to_body(x);
        let hit = match &self.shape {
            Shape::Plane(p) => p.contact(xb, r)?,
            Shape::Cylinder(c) => c.contact(xb, r)?,
            Shape::Mesh(_) => None,
        };
        Ok(hit.map(|h| WallHit {
            point: pose.to_world(h.point),
            normal: pose.vector_to_world(h.normal),
            overlap: h.overlap,
            feature: h.feature,
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Rotation and oscillation together: the pose maps body points by both, and the
    /// surface velocity is ω × (p − o − s) + ṡ, checked against a finite difference.
    #[test]
    fn rotation_and_translation_together() {
        let m = Motion {
            rotation: Some(Rotation {
                origin: Vec3::new(0.1, 0.0, 0.0),
                axis: Vec3::Z,
                omega: 3.0,
            }),
            translation: Some(Oscillation {
                amplitude: 0.002,
                frequency: 5.0,
                direction: Vec3::Z,
                phase: 0.3,
            }),
        };
        let xb = Vec3::new(0.15, 0.02, 0.01);
        let t = 0.0123;
        let h = 1e-7;
        let p0 = m.pose(t);
        let x0 = p0.to_world(xb);
        let x1 = m.pose(t + h).to_world(xb);
        let xm = m.pose(t - h).to_world(xb);
        let fd = (x1 - xm) / (2.0 * h);
        let v = p0.surface_velocity(x0);
        assert!((fd - v).length() < 1e-6 * v.length(), "{fd} vs {v}");
        assert!((p0.to_body(x0) - xb).length() < 1e-15);
        // The displacement bound holds for this point.
        let d = (x1 - x0).length();
        assert!(d <= m.displacement_bound(t, t + h, 0.06) + 1e-18);
    }
}
