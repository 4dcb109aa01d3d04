//! Finite cylinders (the curved surface only, open at both ends), solid inside or outside.

use serde::{Deserialize, Serialize};

use super::WallHit;
use crate::math::Vec3;

/// Which side of the cylindrical surface is solid material.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SolidSide {
    /// A rod: particles live outside the radius.
    Inside,
    /// A tube or bore: particles live inside the radius.
    Outside,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cylinder {
    /// Centre of the base circle.
    pub base: Vec3,
    /// Unit axis; the surface spans axial coordinate [0, length] from `base`.
    pub axis: Vec3,
    pub radius: f64,
    pub length: f64,
    pub solid: SolidSide,
}

impl Cylinder {
    pub fn new(base: Vec3, axis: Vec3, radius: f64, length: f64, solid: SolidSide) -> Self {
        Cylinder {
            base,
            axis: axis.normalize(),
            radius,
            length,
            solid,
        }
    }

    /// True if [`contact`](Self::contact) can return anything but `Ok(None)` for a sphere
    /// of radius up to `reach` anywhere within `reach` of `x` along the axis: the axial
    /// range is widened by `reach` on each side, so that a grain moving in over an end is
    /// near before it arrives.
    #[inline(always)]
    pub fn near(&self, x: Vec3, reach: f64) -> bool {
        let d = x - self.base;
        let s = d.dot(self.axis);
        if s < -reach || s > self.length + reach {
            return false;
        }
        let rho = (d - self.axis * s).length();
        let gap = match self.solid {
            SolidSide::Outside => self.radius - rho,
            SolidSide::Inside => rho - self.radius,
        };
        gap < reach
    }

    /// Contact with a sphere (body frame); `Err(depth)` if the centre is in the solid.
    #[inline(always)]
    pub fn contact(&self, x: Vec3, r: f64) -> Result<Option<WallHit>, f64> {
        let d = x - self.base;
        let s = d.dot(self.axis);
        if s < 0.0 || s > self.length {
            return Ok(None);
        }
        let radial = d - self.axis * s;
        let rho = radial.length();
        let gap = match self.solid {
            SolidSide::Outside => self.radius - rho,
            SolidSide::Inside => rho - self.radius,
        };
        if gap < 0.0 {
            return Err(-gap);
        }
        if gap >= r {
            return Ok(None);
        }
        if rho == 0.0 {
            // On the axis of a bore narrower than the sphere: no defined direction.
            return Ok(None);
        }
        let e = radial / rho;
        let normal = match self.solid {
            SolidSide::Outside => e,
            SolidSide::Inside => -e,
        };
        Ok(Some(WallHit {
            point: self.base + self.axis * s + e * self.radius,
            normal,
            overlap: r - gap,
            feature: 0,
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// `near(x, r + m)` holds wherever a sphere of radius r within m of x touches the wall
    /// or has its centre in the solid, over the ends too: the neighbour list's fixed-wall
    /// candidates rely on it (a grain moves less than half a skin between rebuilds).
    #[test]
    fn near_is_conservative() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let axis = Vec3::new(0.3, -0.2, 1.0).normalize();
        let base = Vec3::new(0.01, 0.02, -0.01);
        let (mut hits, mut near_only) = (0, 0);
        for solid in [SolidSide::Outside, SolidSide::Inside] {
            let c = Cylinder::new(base, axis, 0.01, 0.02, solid);
            for _ in 0..200_000 {
                let x = base
                    + Vec3::new(
                        rng.random_range(-0.015..0.015),
                        rng.random_range(-0.015..0.015),
                        rng.random_range(-0.01..0.03),
                    );
                let (r, m) = (rng.random_range(1e-4..1e-3), rng.random_range(0.0..5e-4));
                let dir = Vec3::new(
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                );
                let moved = x + dir.normalize_or_zero() * m;
                let near = c.near(x, r + m);
                if !matches!(c.contact(moved, r), Ok(None)) {
                    hits += 1;
                    assert!(near, "{solid:?}: x {x}, r {r}, moved {m} to {moved}");
                } else if near {
                    near_only += 1;
                }
            }
        }
        // Both outcomes happened, and the test is not trivially `near` everywhere.
        assert!(
            hits > 1000 && near_only > 1000,
            "{hits} hits, {near_only} near only"
        );
    }

    #[test]
    fn bore_and_rod() {
        let bore = Cylinder::new(Vec3::ZERO, Vec3::Z, 1.0, 2.0, SolidSide::Outside);
        let h = bore
            .contact(Vec3::new(0.95, 0.0, 1.0), 0.1)
            .unwrap()
            .unwrap();
        assert!((h.overlap - 0.05).abs() < 1e-12);
        assert_eq!(h.normal, Vec3::X);
        assert!(bore.contact(Vec3::new(1.1, 0.0, 1.0), 0.1).is_err());
        assert!(
            bore.contact(Vec3::new(0.95, 0.0, 2.5), 0.1)
                .unwrap()
                .is_none()
        );
        let rod = Cylinder::new(Vec3::ZERO, Vec3::Z, 1.0, 2.0, SolidSide::Inside);
        let h = rod
            .contact(Vec3::new(0.0, 1.05, 1.0), 0.1)
            .unwrap()
            .unwrap();
        assert!((h.overlap - 0.05).abs() < 1e-12);
        assert!((h.normal + Vec3::Y).length() < 1e-15);
    }
}
