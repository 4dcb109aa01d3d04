//! The active pairs: those of the Verlet list that can touch before the next refresh.
//!
//! The Verlet list holds every pair closer than r_a + r_b + skin, so that it stays valid
//! until some grain has moved half a skin. In a settled bed a third of its pairs do not
//! touch (72,458 listed against about 45,500 touching in the 20,000-grain bench bed), and
//! the pair pass and the gather paid for each of them. A refresh copies, in list order, the
//! pairs whose gap is under a margin (a fraction of the skin) into a smaller list with its
//! own CSR by `a` and by `b`, and clears the history of the others (they do not touch, so
//! the contact law would clear it at their next evaluation anyway). A pair left out cannot
//! touch until its two grains have together closed its gap, that is until one of them has
//! moved half the margin; the list is refreshed as soon as some grain has moved that far
//! from where it was at the refresh (and after every rebuild).
//!
//! The pairs left out would have added exact zeros to the gather's sums, and a sum that
//! starts at +0.0 is never −0.0, so adding them changes no bit: forces, torques and every
//! result are bitwise those of the full list (`sim/tests/determinism.rs` checks it).

use super::{PAIR_CHUNK, PairList};
use crate::math::Vec3;
use crate::par;
use crate::particles::ParticleSet;

/// Pairs per task of the refresh's gap test.
const GAP_CHUNK: usize = 4096;

/// Steps a refresh should last at least: the margin is widened so that the fastest grain
/// since the last rebuild needs this many steps to use half of it (a refresh costs about
/// half a step of the 20,000-grain bench bed; BENCHMARKS.md, "The active pairs").
const MIN_STEPS_PER_REFRESH: f64 = 20.0;

/// The widest margin used, in skins (beyond it the full list is evaluated).
pub const MAX_MARGIN: f64 = 0.5;

/// The largest share of the full list worth copying: where more of its pairs are within the
/// margin (a bed packed to touching, as the lattice bench), the full list is evaluated until
/// the next rebuild, and the copy's memory is not spent.
pub const MAX_KEPT: f64 = 0.9;

/// The active sublist of a [`PairList`].
#[derive(Clone, Debug, Default)]
pub struct ActivePairs {
    /// `a`, `b`, `img` and the two CSRs of the active pairs (`hist` is empty: the history
    /// stays in the full list, at `idx`).
    pub list: PairList,
    /// Index in the full list of each active pair, ascending.
    pub idx: Vec<u32>,
    /// Where the active pairs of each [`PAIR_CHUNK`] of the full list start (len chunks + 1).
    pub chunk_start: Vec<u32>,
    /// Positions at the refresh.
    x_ref: Vec<Vec3>,
    /// The margin the list was built with, metres.
    margin: f64,
    /// The largest squared displacement since the refresh, if measured since the last
    /// pair pass ([`NeighbourList::note_moves`](super::NeighbourList::note_moves)).
    pub(super) moved2: Option<f64>,
    /// The largest displacement per step since the last rebuild, as last measured, metres.
    per_step: f64,
    /// False until the first refresh, and after every rebuild of the full list.
    pub valid: bool,
    /// The last refresh found more than [`MAX_KEPT`] of the pairs within the margin: the
    /// full list is used until the next rebuild.
    full_until_rebuild: bool,
    /// Refreshes so far.
    pub refreshes: u64,
}

impl ActivePairs {
    /// Marks the list stale (the full list was rebuilt).
    pub fn invalidate(&mut self) {
        self.valid = false;
        self.moved2 = None;
        self.full_until_rebuild = false;
    }

    /// True if the list holds positions of `n` particles to measure moves from.
    pub(super) fn has_reference(&self, n: usize) -> bool {
        self.valid && self.x_ref.len() == n
    }

    /// The positions at the refresh.
    pub(super) fn reference(&self) -> &[Vec3] {
        &self.x_ref
    }

    /// Records, after the drift, the largest squared displacement since the refresh (if
    /// the list has a reference) and the largest displacement per step since the last
    /// rebuild (by [`NeighbourList::note_moves`](super::NeighbourList::note_moves)).
    pub(super) fn note_motion(&mut self, moved2: Option<f64>, per_step: f64) {
        self.moved2 = moved2;
        self.per_step = per_step;
    }

    /// Refreshes the list if it is stale or some grain has moved half its margin since the
    /// refresh. The new margin is `floor`, widened so that a grain moving as fast as the
    /// fastest one since the last rebuild would need [`MIN_STEPS_PER_REFRESH`] steps to
    /// use half of it. Where that margin would exceed [`MAX_MARGIN`] skins the list would
    /// hold nearly every pair and be refreshed nearly as often as the full list is rebuilt:
    /// it is then not used (returns false) until the grains slow down.
    pub fn update(
        &mut self,
        full: &mut PairList,
        images: &[crate::boundary::Image],
        p: &ParticleSet,
        floor: f64,
        skin: f64,
    ) -> bool {
        let measured = self.moved2.take();
        if self.full_until_rebuild {
            return false;
        }
        if self.has_reference(p.len()) {
            // Measured by `NeighbourList::note_moves` or `update_active`; if not, refresh.
            let moved2 = measured.unwrap_or(f64::INFINITY);
            // A pair left out had a gap of at least the margin; it is still open while each
            // grain has moved less than half of it (a hair less, for the rounding of the
            // two sides).
            if 2.0 * moved2.sqrt() < self.margin * (1.0 - 1e-9) {
                return true;
            }
        }
        let margin = (2.0 * MIN_STEPS_PER_REFRESH * self.per_step).max(floor);
        if margin > MAX_MARGIN * skin {
            self.invalidate();
            return false;
        }
        self.refresh(full, images, p, margin)
    }

    /// Rebuilds the active list from `full` with gap `margin`, clearing the history of the
    /// pairs left out. Returns false (and frees the list) where it would keep more than
    /// [`MAX_KEPT`] of the pairs.
    fn refresh(
        &mut self,
        full: &mut PairList,
        images: &[crate::boundary::Image],
        p: &ParticleSet,
        margin: f64,
    ) -> bool {
        let m = full.len();
        let n = p.len();
        // Which pairs stay: gap under the margin.
        let (fa, fb, fimg) = (&full.a, &full.b, &full.img);
        let keep: Vec<Vec<bool>> = par::map_ranges(m, GAP_CHUNK, |_, r| {
            r.map(|k| {
                let (a, b, img) = (fa[k] as usize, fb[k] as usize, fimg[k]);
                let xb = if img == 0 {
                    p.pos[b]
                } else {
                    images[img as usize].apply_point(p.pos[b])
                };
                let cut = p.radius[a] + p.radius[b] + margin;
                (xb - p.pos[a]).length_squared() < cut * cut
            })
            .collect()
        });
        let kept = keep.iter().flatten().filter(|&&k| k).count();
        if kept as f64 > MAX_KEPT * m as f64 {
            *self = ActivePairs {
                per_step: self.per_step,
                refreshes: self.refreshes,
                full_until_rebuild: true,
                ..Default::default()
            };
            return false;
        }
        // Position of each pair in the active list (the count of kept pairs before it).
        let mut pos_of: Vec<u32> = Vec::with_capacity(m + 1);
        self.idx.clear();
        let mut c = 0u32;
        for (k, &kept) in keep.iter().flatten().enumerate() {
            pos_of.push(c);
            if kept {
                self.idx.push(k as u32);
                c += 1;
            } else {
                full.hist[k] = Default::default();
            }
        }
        pos_of.push(c);
        self.chunk_start.clear();
        self.chunk_start
            .extend((0..=m.div_ceil(PAIR_CHUNK)).map(|c| pos_of[(c * PAIR_CHUNK).min(m)]));
        let l = &mut self.list;
        l.a.clear();
        l.b.clear();
        l.img.clear();
        l.hist.clear();
        for &k in &self.idx {
            let k = k as usize;
            l.a.push(full.a[k]);
            l.b.push(full.b[k]);
            l.img.push(full.img[k]);
        }
        // The full list is sorted by `a`, so each particle's active pairs as `a` are the
        // kept ones of its range there.
        l.a_start.clear();
        l.a_start
            .extend(full.a_start.iter().map(|&s| pos_of[s as usize]));
        // Its pairs as `b`, in the full list's order.
        l.b_start.clear();
        l.b_pairs.clear();
        l.b_start.push(0);
        for i in 0..n {
            for &pk in &full.b_pairs[full.b_start[i] as usize..full.b_start[i + 1] as usize] {
                let pk = pk as usize;
                if pos_of[pk + 1] != pos_of[pk] {
                    l.b_pairs.push(pos_of[pk]);
                }
            }
            l.b_start.push(l.b_pairs.len() as u32);
        }
        self.x_ref.clear();
        self.x_ref.extend_from_slice(&p.pos);
        self.margin = margin;
        self.valid = true;
        self.refreshes += 1;
        true
    }
}
