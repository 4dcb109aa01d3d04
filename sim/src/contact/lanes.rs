//! Hertz–Mindlin for four particle pairs at once, in the 256-bit lanes of AVX.
//!
//! [`hertz_mindlin4`] does, lane by lane, the same floating-point operations in the same
//! order as the scalar path: the pair geometry of the force pass, [`HertzNormal`] and
//! [`MindlinTangential`], and the force and lever torques of [`ContactLaw::compute`]. Each
//! lane's result is therefore the scalar result to the last bit (additions, products,
//! quotients and square roots are correctly rounded in both, and neither forms fused
//! multiply-adds). The branches of the scalar laws become blends of both outcomes, except
//! the Coulomb cap, which the group skips when none of its lanes slides; a lane whose pair
//! does not touch computes garbage that the caller discards.
//!
//! The rolling laws stay scalar: the caller runs them per lane on what this returns.
//! Everything here requires AVX; the caller checks the CPU once
//! ([`available`]) and otherwise uses the scalar path.
//!
//! [`HertzNormal`]: super::HertzNormal
//! [`MindlinTangential`]: super::MindlinTangential
//! [`ContactLaw::compute`]: super::ContactLaw::compute

use core::arch::x86_64::*;

use super::NormalClip;

/// Whether this CPU has AVX (checked once by the standard library, then cached).
pub fn available() -> bool {
    std::arch::is_x86_feature_detected!("avx")
}

/// Four `f64`, one per pair.
#[derive(Clone, Copy)]
pub struct F4(__m256d);

impl F4 {
    #[inline]
    #[target_feature(enable = "avx")]
    pub fn new(v: [f64; 4]) -> F4 {
        F4(_mm256_set_pd(v[3], v[2], v[1], v[0]))
    }
    #[inline]
    #[target_feature(enable = "avx")]
    pub fn splat(x: f64) -> F4 {
        F4(_mm256_set1_pd(x))
    }
    #[inline]
    #[target_feature(enable = "avx")]
    pub fn to_array(self) -> [f64; 4] {
        // SAFETY: __m256d and [f64; 4] have the same size, and every bit pattern is valid
        // for both.
        unsafe { core::mem::transmute::<__m256d, [f64; 4]>(self.0) }
    }
    #[inline]
    #[target_feature(enable = "avx")]
    fn add(self, o: F4) -> F4 {
        F4(_mm256_add_pd(self.0, o.0))
    }
    #[inline]
    #[target_feature(enable = "avx")]
    fn sub(self, o: F4) -> F4 {
        F4(_mm256_sub_pd(self.0, o.0))
    }
    #[inline]
    #[target_feature(enable = "avx")]
    fn mul(self, o: F4) -> F4 {
        F4(_mm256_mul_pd(self.0, o.0))
    }
    #[inline]
    #[target_feature(enable = "avx")]
    fn div(self, o: F4) -> F4 {
        F4(_mm256_div_pd(self.0, o.0))
    }
    #[inline]
    #[target_feature(enable = "avx")]
    fn sqrt(self) -> F4 {
        F4(_mm256_sqrt_pd(self.0))
    }
    /// −x: the sign bit flipped, as the scalar negation does.
    #[inline]
    #[target_feature(enable = "avx")]
    fn neg(self) -> F4 {
        F4(_mm256_xor_pd(self.0, _mm256_set1_pd(-0.0)))
    }
    /// `f64::max(self, 0.0)` for the values that reach it (a NaN gives 0 in both).
    #[inline]
    #[target_feature(enable = "avx")]
    fn max_zero(self) -> F4 {
        // maxpd returns its second operand when either is NaN.
        F4(_mm256_max_pd(self.0, _mm256_setzero_pd()))
    }
    /// `f64::min` for the values that reach it (no NaN).
    #[inline]
    #[target_feature(enable = "avx")]
    fn min(self, o: F4) -> F4 {
        F4(_mm256_min_pd(self.0, o.0))
    }
    /// Lanes where `self > o` (false where either is NaN, as the scalar `>`).
    #[inline]
    #[target_feature(enable = "avx")]
    fn gt(self, o: F4) -> M4 {
        M4(_mm256_cmp_pd::<_CMP_GT_OQ>(self.0, o.0))
    }
    /// Lanes where `self < o`.
    #[inline]
    #[target_feature(enable = "avx")]
    fn lt(self, o: F4) -> M4 {
        M4(_mm256_cmp_pd::<_CMP_LT_OQ>(self.0, o.0))
    }
    /// Lanes where `!(self >= o)` (true where either is NaN).
    #[inline]
    #[target_feature(enable = "avx")]
    fn not_ge(self, o: F4) -> M4 {
        M4(_mm256_cmp_pd::<_CMP_NGE_UQ>(self.0, o.0))
    }
}

/// A lane mask.
#[derive(Clone, Copy)]
pub struct M4(__m256d);

impl M4 {
    /// Bit `l` set where lane `l` is true.
    #[inline]
    #[target_feature(enable = "avx")]
    pub fn bits(self) -> i32 {
        _mm256_movemask_pd(self.0)
    }
    #[inline]
    #[target_feature(enable = "avx")]
    fn and(self, o: M4) -> M4 {
        M4(_mm256_and_pd(self.0, o.0))
    }
    /// `then` where the lane is true, else `other`.
    #[inline]
    #[target_feature(enable = "avx")]
    fn select(self, then: F4, other: F4) -> F4 {
        F4(_mm256_blendv_pd(other.0, then.0, self.0))
    }
    #[inline]
    #[target_feature(enable = "avx")]
    fn select3(self, then: V4, other: V4) -> V4 {
        V4 {
            x: self.select(then.x, other.x),
            y: self.select(then.y, other.y),
            z: self.select(then.z, other.z),
        }
    }
}

/// Four 3-vectors, one per pair, by component. The operations are glam's `DVec3` ones,
/// term for term.
#[derive(Clone, Copy)]
pub struct V4 {
    pub x: F4,
    pub y: F4,
    pub z: F4,
}

impl V4 {
    #[inline]
    #[target_feature(enable = "avx")]
    pub fn new(v: [crate::math::Vec3; 4]) -> V4 {
        V4 {
            x: F4::new([v[0].x, v[1].x, v[2].x, v[3].x]),
            y: F4::new([v[0].y, v[1].y, v[2].y, v[3].y]),
            z: F4::new([v[0].z, v[1].z, v[2].z, v[3].z]),
        }
    }
    /// Four vectors, transposed into lanes: four 128-bit loads of their (x, y), four 64-bit
    /// loads of their z and five shuffles, where [`V4::new`] of the values loads each of
    /// the twelve on its own. The same bits as [`V4::new`].
    #[inline]
    #[target_feature(enable = "avx")]
    pub fn load(v: [&crate::math::Vec3; 4]) -> V4 {
        // Vec3 (glam's DVec3, `repr(C)`) is three f64 in a row, x, y, z; its size is
        // checked here at compile time.
        const _: () = assert!(core::mem::size_of::<crate::math::Vec3>() == 24);
        let f = v.map(|r| r as *const crate::math::Vec3 as *const f64);
        // SAFETY: each pointer is to a live Vec3, so its first two f64 (16 bytes) and its
        // third (at offset 16) are readable; the loads need no alignment.
        unsafe {
            let a = _mm256_insertf128_pd::<1>(
                _mm256_castpd128_pd256(_mm_loadu_pd(f[0])),
                _mm_loadu_pd(f[2]),
            );
            let b = _mm256_insertf128_pd::<1>(
                _mm256_castpd128_pd256(_mm_loadu_pd(f[1])),
                _mm_loadu_pd(f[3]),
            );
            let z01 = _mm_loadh_pd(_mm_load_sd(f[0].add(2)), f[1].add(2));
            let z23 = _mm_loadh_pd(_mm_load_sd(f[2].add(2)), f[3].add(2));
            V4 {
                // a = [x0 y0 x2 y2], b = [x1 y1 x3 y3]; unpacking works within 128-bit halves.
                x: F4(_mm256_unpacklo_pd(a, b)),
                y: F4(_mm256_unpackhi_pd(a, b)),
                z: F4(_mm256_insertf128_pd::<1>(_mm256_castpd128_pd256(z01), z23)),
            }
        }
    }
    /// The four vectors.
    #[inline]
    #[target_feature(enable = "avx")]
    pub fn to_array(self) -> [crate::math::Vec3; 4] {
        let (x, y, z) = (self.x.to_array(), self.y.to_array(), self.z.to_array());
        core::array::from_fn(|l| crate::math::Vec3::new(x[l], y[l], z[l]))
    }
    /// Lane `l`'s vector.
    #[inline]
    #[target_feature(enable = "avx")]
    pub fn lane(self, l: usize) -> crate::math::Vec3 {
        crate::math::Vec3::new(
            self.x.to_array()[l],
            self.y.to_array()[l],
            self.z.to_array()[l],
        )
    }
    #[inline]
    #[target_feature(enable = "avx")]
    fn add(self, o: V4) -> V4 {
        V4 {
            x: self.x.add(o.x),
            y: self.y.add(o.y),
            z: self.z.add(o.z),
        }
    }
    #[inline]
    #[target_feature(enable = "avx")]
    fn sub(self, o: V4) -> V4 {
        V4 {
            x: self.x.sub(o.x),
            y: self.y.sub(o.y),
            z: self.z.sub(o.z),
        }
    }
    #[inline]
    #[target_feature(enable = "avx")]
    fn scale(self, s: F4) -> V4 {
        V4 {
            x: self.x.mul(s),
            y: self.y.mul(s),
            z: self.z.mul(s),
        }
    }
    #[inline]
    #[target_feature(enable = "avx")]
    fn div(self, s: F4) -> V4 {
        V4 {
            x: self.x.div(s),
            y: self.y.div(s),
            z: self.z.div(s),
        }
    }
    #[inline]
    #[target_feature(enable = "avx")]
    fn neg(self) -> V4 {
        V4 {
            x: self.x.neg(),
            y: self.y.neg(),
            z: self.z.neg(),
        }
    }
    /// (x x') + (y y') + (z z').
    #[inline]
    #[target_feature(enable = "avx")]
    fn dot(self, o: V4) -> F4 {
        self.x.mul(o.x).add(self.y.mul(o.y)).add(self.z.mul(o.z))
    }
    #[inline]
    #[target_feature(enable = "avx")]
    fn cross(self, o: V4) -> V4 {
        V4 {
            x: self.y.mul(o.z).sub(o.y.mul(self.z)),
            y: self.z.mul(o.x).sub(o.z.mul(self.x)),
            z: self.x.mul(o.y).sub(o.x.mul(self.y)),
        }
    }
    /// `crate::math::perp`: v − n (v·n).
    #[inline]
    #[target_feature(enable = "avx")]
    fn perp(self, n: V4) -> V4 {
        self.sub(n.scale(self.dot(n)))
    }
}

/// What the force pass knows of four pairs beyond their [`Reach4`]: both particles' state
/// (b's already turned into its image near a) and the pairs' material constants.
#[derive(Clone, Copy)]
pub struct PairIn4 {
    pub va: V4,
    pub vb: V4,
    pub wa: V4,
    pub wb: V4,
    pub ra: F4,
    pub rb: F4,
    pub ma: F4,
    pub mb: F4,
    /// The stored tangential displacement δ_t.
    pub hist: V4,
    pub e_star: F4,
    pub g_star: F4,
    pub damp: F4,
    pub friction: F4,
}

/// The four results, valid only in the lanes that their [`Reach4`] marks touching.
#[derive(Clone, Copy)]
pub struct PairOut4 {
    /// Force on a, and the torques of the tangential force on a and on b (the rolling
    /// torques are the caller's to add).
    pub force: V4,
    pub torque_a: V4,
    pub torque_b: V4,
    /// The new tangential displacement.
    pub hist: V4,
    pub overlap: F4,
    pub normal: V4,
    pub v_rel: V4,
    pub r_eff: F4,
    pub m_eff: F4,
    pub lever_a: F4,
    pub lever_b: F4,
    /// The elastic energy 0.4 F_el δ (`hertz_energy`) and the overlap as a fraction of the
    /// smaller radius, for the guard.
    pub energy: F4,
    pub overlap_fraction: F4,
    /// The normal model's outputs (`NormalOut`).
    pub elastic: F4,
    pub total: F4,
    pub sqrt_rd: F4,
    pub stiffness: F4,
}

/// The first part of the pass's geometry: the centres' offset and whether the spheres
/// touch, made before the rest of the pairs' state is loaded, so that a group where no lane
/// touches (most of a dilute gas's) loads and computes nothing more.
#[derive(Clone, Copy)]
pub struct Reach4 {
    /// b's centre minus a's.
    pub d: V4,
    /// |d|² and r_a + r_b.
    pub d2: F4,
    pub sum: F4,
    pub touching: M4,
}

impl Reach4 {
    #[inline]
    #[target_feature(enable = "avx")]
    pub fn new(xa: V4, xb: V4, ra: F4, rb: F4) -> Reach4 {
        let d = xb.sub(xa);
        let sum = ra.add(rb);
        let d2 = d.dot(d);
        Reach4 {
            d,
            d2,
            sum,
            touching: d2.not_ge(sum.mul(sum)),
        }
    }
}

/// Four pairs: the geometry of the force pass, then Hertz–Mindlin. See the module notes.
#[inline]
#[target_feature(enable = "avx")]
pub fn hertz_mindlin4(g: &Reach4, p: &PairIn4, clip: NormalClip, dt: f64) -> PairOut4 {
    let zero = F4::splat(0.0);
    // The rest of the pass's geometry.
    let Reach4 { d, d2, sum, .. } = *g;
    let dist = d2.sqrt();
    let n = d.div(dist);
    let overlap = sum.sub(dist);
    let half = F4::splat(0.5);
    let la = p.ra.sub(half.mul(overlap));
    let lb = p.rb.sub(half.mul(overlap));
    let v_rel = (p.va.add(p.wa.cross(n.scale(la)))).sub(p.vb.add(p.wb.cross(n.scale(lb.neg()))));
    let r_eff = p.ra.mul(p.rb).div(sum);
    let m_eff = p.ma.mul(p.mb).div(p.ma.add(p.mb));
    // HertzNormal::compute.
    let sqrt_rd = r_eff.mul(overlap).sqrt();
    let stiffness = F4::splat(2.0).mul(p.e_star).mul(sqrt_rd);
    let elastic = F4::splat(4.0 / 3.0).mul(p.e_star).mul(sqrt_rd).mul(overlap);
    let vn = v_rel.dot(n);
    let damping = p.damp.mul(stiffness.mul(m_eff).sqrt()).mul(vn);
    let mut total = elastic.add(damping);
    if clip == NormalClip::ClipAtZero {
        total = total.lt(zero).select(zero, total);
    }
    // MindlinTangential::compute.
    let vt = v_rel.perp(n);
    let old2 = p.hist.dot(p.hist);
    let mut dt_vec = p.hist.perp(n);
    let new2 = dt_vec.dot(dt_vec);
    let turned = dt_vec.scale(old2.div(new2).sqrt());
    dt_vec = old2.gt(zero).and(new2.gt(zero)).select3(turned, dt_vec);
    dt_vec = dt_vec.add(vt.scale(F4::splat(dt)));
    let st = F4::splat(8.0).mul(p.g_star).mul(sqrt_rd);
    let gt = p.damp.mul(st.mul(m_eff).sqrt());
    let mut ft = dt_vec.scale(st).neg().sub(vt.scale(gt));
    let cap = p.friction.mul(total.max_zero());
    let f2 = ft.dot(ft);
    let capped = f2.gt(cap.mul(cap));
    // The cap and the reset, only where a lane slides: a settled bed's contacts mostly
    // stick, and these are four of the group's quotients and one of its roots.
    if capped.bits() != 0 {
        let ft_capped = ft.scale(cap.div(f2.sqrt()));
        ft = capped.select3(ft_capped, ft);
        let reset = ft.neg().div(st);
        dt_vec = capped.and(st.gt(zero)).select3(reset, dt_vec);
    }
    // ContactLaw::compute, before the rolling torques.
    let force = ft.sub(n.scale(total));
    let nxf = n.cross(ft);
    PairOut4 {
        force,
        torque_a: nxf.scale(la),
        torque_b: nxf.scale(lb),
        hist: dt_vec,
        overlap,
        normal: n,
        v_rel,
        r_eff,
        m_eff,
        lever_a: la,
        lever_b: lb,
        energy: F4::splat(0.4).mul(elastic).mul(overlap),
        overlap_fraction: overlap.div(p.ra.min(p.rb)),
        elastic,
        total,
        sqrt_rd,
        stiffness,
    }
}
