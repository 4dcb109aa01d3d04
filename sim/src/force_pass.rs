//! Pass 1 of the force computation: one result per listed pair, in list order, by chunk.
//!
//! Two kernels compute it. The scalar one takes a pair at a time. The lane kernel
//! (x86-64 with AVX) takes four consecutive pairs at a time through
//! [`hertz_mindlin4`](crate::contact::lanes::hertz_mindlin4), then runs the rolling law and
//! the chunk's sums lane by lane in pair order, and the last pairs of a chunk (fewer than
//! four) through the scalar kernel. Both give the same bits: `active_pairs_change_no_bit`'s
//! sibling `lane_kernel_changes_no_bit` (sim/tests/determinism.rs) compares them.

use crate::boundary::Image;
use crate::contact::{ContactHistory, ContactInput, ContactLaw, ContactOutput, RollingLaw};
use crate::material::PairTable;
use crate::math::Vec3;
use crate::particles::ParticleSet;

/// A pair's force on `a` (`b` gets the opposite) and its torques on each.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct PairResult {
    pub force: Vec3,
    pub torque_a: Vec3,
    pub torque_b: Vec3,
}

/// A chunk's reductions, taken in pair order.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct PassSums {
    /// The deepest overlap, as a fraction of the smaller radius, and its pair's index in
    /// the full list (the first such pair on a tie).
    pub worst: f64,
    pub worst_k: usize,
    pub touching: usize,
    pub elastic: f64,
}

/// Whether the four-lane kernel can run here.
pub fn lanes_available() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        crate::contact::lanes::available()
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// What the pass reads.
pub(crate) struct PairPass<'a, R: RollingLaw> {
    pub a: &'a [u32],
    pub b: &'a [u32],
    pub img: &'a [u8],
    /// Index of each evaluated pair in the full list (the active pairs), or `None` when
    /// the full list is evaluated.
    pub idx: Option<&'a [u32]>,
    pub particles: &'a ParticleSet,
    pub images: &'a [Image],
    pub table: &'a PairTable,
    pub law: ContactLaw<R>,
    pub dt: f64,
    /// Use the lane kernel; true only where [`lanes_available`] is.
    pub lanes: bool,
}

impl<R: RollingLaw> PairPass<'_, R> {
    /// Pairs `start..start + out.len()`; `hist` is the full list's history from index
    /// `hist_off` on.
    pub fn run(
        &self,
        start: usize,
        out: &mut [PairResult],
        hist: &mut [ContactHistory],
        hist_off: usize,
    ) -> PassSums {
        let mut sums = PassSums::default();
        #[cfg(target_arch = "x86_64")]
        if self.lanes {
            // SAFETY: `lanes` is set only where `lanes_available()` found AVX on this CPU.
            unsafe { self.run_lanes(start, out, hist, hist_off, &mut sums) };
            return sums;
        }
        for k in 0..out.len() {
            self.pair(start, k, out, hist, hist_off, &mut sums);
        }
        sums
    }

    #[inline(always)]
    fn hist_index(&self, pk: usize, k: usize, hist_off: usize) -> usize {
        match self.idx {
            Some(ix) => ix[pk] as usize - hist_off,
            None => k,
        }
    }

    #[inline(always)]
    fn full_index(&self, pk: usize) -> usize {
        match self.idx {
            Some(ix) => ix[pk] as usize,
            None => pk,
        }
    }

    /// Particle b's position, velocity and spin as its image near a.
    #[inline(always)]
    fn b_state(&self, pk: usize, b: usize) -> (Vec3, Vec3, Vec3) {
        let p = self.particles;
        let img = self.img[pk];
        if img == 0 {
            (p.pos[b], p.vel[b], p.omega[b])
        } else {
            let im = &self.images[img as usize];
            (
                im.apply_point(p.pos[b]),
                im.apply_vector(p.vel[b]),
                im.apply_vector(p.omega[b]),
            )
        }
    }

    /// Adds a touching pair's energy and overlap to the sums.
    #[inline(always)]
    fn account(
        &self,
        sums: &mut PassSums,
        pk: usize,
        elastic: f64,
        overlap: f64,
        ra: f64,
        rb: f64,
    ) {
        sums.touching += 1;
        sums.elastic += crate::contact::normal::hertz_energy(elastic, overlap);
        let frac = overlap / ra.min(rb);
        if frac > sums.worst {
            sums.worst = frac;
            sums.worst_k = self.full_index(pk);
        }
    }

    /// The scalar kernel: pair `start + k`.
    #[inline(always)]
    fn pair(
        &self,
        start: usize,
        k: usize,
        out: &mut [PairResult],
        hist: &mut [ContactHistory],
        hist_off: usize,
        sums: &mut PassSums,
    ) {
        let p = self.particles;
        let pk = start + k;
        let hk = self.hist_index(pk, k, hist_off);
        let a = self.a[pk] as usize;
        let b = self.b[pk] as usize;
        let (xb, vb, wb) = self.b_state(pk, b);
        let d = xb - p.pos[a];
        let ra = p.radius[a];
        let rb = p.radius[b];
        let sum = ra + rb;
        let d2 = d.length_squared();
        if d2 >= sum * sum {
            out[k] = PairResult::default();
            hist[hk] = ContactHistory::default();
            return;
        }
        let dist = d2.sqrt();
        let n = d / dist;
        let overlap = sum - dist;
        let la = ra - 0.5 * overlap;
        let lb = rb - 0.5 * overlap;
        let wa = p.omega[a];
        let v_rel = (p.vel[a] + wa.cross(n * la)) - (vb + wb.cross(n * -lb));
        let ma = p.mass[a];
        let mb = p.mass[b];
        let inp = ContactInput {
            overlap,
            normal: n,
            v_rel,
            r_eff: ra * rb / sum,
            m_eff: ma * mb / (ma + mb),
            lever_i: la,
            lever_j: lb,
            omega_i: wa,
            omega_j: wb,
            roll_inertia_i: 1.0 / p.inv_inertia[a] + ma * la * la,
            roll_inertia_j: 1.0 / p.inv_inertia[b] + mb * lb * lb,
            dt: self.dt,
        };
        let pp = self.table.pp(p.species[a], p.species[b]);
        let o: ContactOutput = self.law.compute(pp, &inp, &mut hist[hk]);
        out[k] = PairResult {
            force: o.force,
            torque_a: o.torque_i,
            torque_b: o.torque_j,
        };
        self.account(sums, pk, o.normal_elastic, overlap, ra, rb);
    }

    /// The lane kernel: groups of four pairs, then the rest one by one.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    fn run_lanes(
        &self,
        start: usize,
        out: &mut [PairResult],
        hist: &mut [ContactHistory],
        hist_off: usize,
        sums: &mut PassSums,
    ) {
        use crate::contact::lanes::{F4, PairIn4, Reach4, V4, hertz_mindlin4};
        let p = self.particles;
        let n = out.len();
        let full = n - n % 4;
        // Four entries of a particle array, by index.
        let v4 = |f: &[Vec3], i: &[usize; 4]| V4::load([&f[i[0]], &f[i[1]], &f[i[2]], &f[i[3]]]);
        let f4 = |f: &[f64], i: &[usize; 4]| F4::new([f[i[0]], f[i[1]], f[i[2]], f[i[3]]]);
        for k0 in (0..full).step_by(4) {
            let pk0 = start + k0;
            let a: [usize; 4] = core::array::from_fn(|l| self.a[pk0 + l] as usize);
            let b: [usize; 4] = core::array::from_fn(|l| self.b[pk0 + l] as usize);
            let hk: [usize; 4] =
                core::array::from_fn(|l| self.hist_index(pk0 + l, k0 + l, hist_off));
            // b as it is, or as its periodic images.
            let imaged: Option<[(Vec3, Vec3, Vec3); 4]> = (self.img[pk0..pk0 + 4] != [0; 4])
                .then(|| core::array::from_fn(|l| self.b_state(pk0 + l, b[l])));
            let xa = v4(&p.pos, &a);
            let xb = match &imaged {
                None => v4(&p.pos, &b),
                Some(s) => V4::new(s.map(|s| s.0)),
            };
            let (ra, rb) = (f4(&p.radius, &a), f4(&p.radius, &b));
            let reach = Reach4::new(xa, xb, ra, rb);
            let touching = reach.touching.bits();
            if touching == 0 {
                // No lane touches (most groups of a dilute gas): nothing else is loaded.
                for l in 0..4 {
                    out[k0 + l] = PairResult::default();
                    hist[hk[l]] = ContactHistory::default();
                }
                continue;
            }
            let (vb, wb) = match &imaged {
                None => (v4(&p.vel, &b), v4(&p.omega, &b)),
                Some(s) => (V4::new(s.map(|s| s.1)), V4::new(s.map(|s| s.2))),
            };
            // One species (most scenes): one set of constants for every pair.
            let (pp, params) = if let [q] = &self.table.particle_particle[..] {
                (
                    [q; 4],
                    [
                        F4::splat(q.e_star),
                        F4::splat(q.g_star),
                        F4::splat(q.damp),
                        F4::splat(q.friction),
                    ],
                )
            } else {
                let pp = core::array::from_fn::<_, 4, _>(|l| {
                    self.table.pp(p.species[a[l]], p.species[b[l]])
                });
                let params = [
                    F4::new(pp.map(|q| q.e_star)),
                    F4::new(pp.map(|q| q.g_star)),
                    F4::new(pp.map(|q| q.damp)),
                    F4::new(pp.map(|q| q.friction)),
                ];
                (pp, params)
            };
            let th = |l: usize| &hist[hk[l]].tangential;
            let inp = PairIn4 {
                va: v4(&p.vel, &a),
                vb,
                wa: v4(&p.omega, &a),
                wb,
                ra,
                rb,
                ma: f4(&p.mass, &a),
                mb: f4(&p.mass, &b),
                hist: V4::load([th(0), th(1), th(2), th(3)]),
                e_star: params[0],
                g_star: params[1],
                damp: params[2],
                friction: params[3],
            };
            let o = hertz_mindlin4(&reach, &inp, self.law.normal.clip, self.dt);
            let g = Group {
                a,
                b,
                hk,
                wb,
                pp,
                o,
                start,
                k0,
            };
            // One lane at a time, in pair order, each with a constant lane index.
            self.lane::<0>(&g, touching, out, hist, sums);
            self.lane::<1>(&g, touching, out, hist, sums);
            self.lane::<2>(&g, touching, out, hist, sums);
            self.lane::<3>(&g, touching, out, hist, sums);
        }
        for k in full..n {
            self.pair(start, k, out, hist, hist_off, sums);
        }
    }

    /// Lane `L` of a group: its rolling law, its result and history, its share of the sums.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    fn lane<const L: usize>(
        &self,
        g: &Group<'_>,
        touching: i32,
        out: &mut [PairResult],
        hist: &mut [ContactHistory],
        sums: &mut PassSums,
    ) {
        use crate::contact::NormalOut;
        let k = g.k0 + L;
        let h = &mut hist[g.hk[L]];
        if touching & (1 << L) == 0 {
            out[k] = PairResult::default();
            *h = ContactHistory::default();
            return;
        }
        let p = self.particles;
        let o = &g.o;
        let (ai, bi) = (g.a[L], g.b[L]);
        h.tangential = o.hist.lane(L);
        let overlap = o.overlap.to_array()[L];
        let elastic = o.elastic.to_array()[L];
        let (la, lb) = (o.lever_a.to_array()[L], o.lever_b.to_array()[L]);
        let inp = ContactInput {
            overlap,
            normal: o.normal.lane(L),
            v_rel: o.v_rel.lane(L),
            r_eff: o.r_eff.to_array()[L],
            m_eff: o.m_eff.to_array()[L],
            lever_i: la,
            lever_j: lb,
            omega_i: p.omega[ai],
            omega_j: g.wb.lane(L),
            roll_inertia_i: 1.0 / p.inv_inertia[ai] + p.mass[ai] * la * la,
            roll_inertia_j: 1.0 / p.inv_inertia[bi] + p.mass[bi] * lb * lb,
            dt: self.dt,
        };
        let nout = NormalOut {
            elastic,
            total: o.total.to_array()[L],
            sqrt_rd: o.sqrt_rd.to_array()[L],
            stiffness: o.stiffness.to_array()[L],
        };
        let (ri, rj) = self
            .law
            .rolling
            .compute(g.pp[L], &inp, &nout, &mut h.rolling);
        out[k] = PairResult {
            force: o.force.lane(L),
            torque_a: o.torque_a.lane(L) + ri,
            torque_b: o.torque_b.lane(L) + rj,
        };
        sums.touching += 1;
        sums.elastic += o.energy.to_array()[L];
        let frac = o.overlap_fraction.to_array()[L];
        if frac > sums.worst {
            sums.worst = frac;
            sums.worst_k = self.full_index(g.start + k);
        }
    }
}

/// A group of four pairs between the lane kernel's two halves.
#[cfg(target_arch = "x86_64")]
struct Group<'t> {
    a: [usize; 4],
    b: [usize; 4],
    hk: [usize; 4],
    wb: crate::contact::lanes::V4,
    pp: [&'t crate::material::PairParams; 4],
    o: crate::contact::lanes::PairOut4,
    start: usize,
    k0: usize,
}
