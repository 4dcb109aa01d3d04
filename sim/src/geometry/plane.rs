//! Infinite planes: solid behind the plane, particles on the side the normal points to.

use super::WallHit;
use crate::math::Vec3;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Plane {
    pub point: Vec3,
    /// Unit normal pointing out of the solid, towards the particles.
    pub normal: Vec3,
}

impl Plane {
    pub fn new(point: Vec3, normal: Vec3) -> Self {
        Plane {
            point,
            normal: normal.normalize(),
        }
    }

    /// True if a sphere of radius `reach` at `x` touches the plane or its centre is in the
    /// solid: where [`contact`](Self::contact) can return anything but `Ok(None)` for a
    /// sphere of radius up to `reach`.
    #[inline(always)]
    pub fn near(&self, x: Vec3, reach: f64) -> bool {
        (x - self.point).dot(self.normal) < reach
    }

    /// Contact with a sphere (body frame); `Err(depth)` if the centre is behind the plane.
    #[inline(always)]
    pub fn contact(&self, x: Vec3, r: f64) -> Result<Option<WallHit>, f64> {
        let d = (x - self.point).dot(self.normal);
        if d < 0.0 {
            return Err(-d);
        }
        if d >= r {
            return Ok(None);
        }
        Ok(Some(WallHit {
            point: x - self.normal * d,
            normal: -self.normal,
            overlap: r - d,
            feature: 0,
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A sphere that can reach the plane within `reach`, or whose centre is behind it, is
    /// near; one beyond is not.
    #[test]
    fn near_plane() {
        let p = Plane::new(Vec3::new(0.0, 0.0, 1.0), Vec3::Z);
        assert!(p.near(Vec3::new(5.0, 0.0, 1.4), 0.5));
        assert!(p.near(Vec3::new(0.0, 0.0, 0.2), 0.5));
        assert!(!p.near(Vec3::new(0.0, 3.0, 1.5), 0.5));
    }

    #[test]
    fn floor_contact() {
        let p = Plane::new(Vec3::ZERO, Vec3::Z);
        let h = p.contact(Vec3::new(1.0, 2.0, 0.9), 1.0).unwrap().unwrap();
        assert!((h.overlap - 0.1).abs() < 1e-15);
        assert_eq!(h.normal, -Vec3::Z);
        assert_eq!(h.point, Vec3::new(1.0, 2.0, 0.0));
        assert!(p.contact(Vec3::new(0.0, 0.0, 1.5), 1.0).unwrap().is_none());
        assert!(p.contact(Vec3::new(0.0, 0.0, -0.1), 1.0).is_err());
    }
}
