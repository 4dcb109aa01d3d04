//! Neighbour search: a cell grid (with ghost images for periodic boundaries) builds Verlet
//! pair lists with a skin; lists are rebuilt when particles (or moving meshes) have moved
//! far enough, and contact history is carried from the old list to the new one.
//!
//! Pairs are stored once (a < b, sorted by (a, b)), with the periodic image of b that is
//! near a. The force pass writes one result per pair; each particle then gathers its own
//! pairs in a fixed order (its `a` range, then its `b` list), so sums are bitwise the same
//! for any number of threads.

use crate::boundary::{ImageTable, Periodicity};
use crate::contact::{ContactHistory, WallContactList};
use crate::geometry::{Pose, Shape, Wall};
use crate::math::Vec3;
use crate::par;
use crate::particles::ParticleSet;

mod active;
pub use active::ActivePairs;

/// The default margin of the active pairs, as a fraction of the skin (BENCHMARKS.md, "The
/// active pairs").
pub const ACTIVE_MARGIN: f64 = 0.1;

/// Chunk of particles per task (fixed, independent of the thread count).
pub const PARTICLE_CHUNK: usize = 512;

/// Pairs of the full list per force task (fixed, independent of the thread count). The
/// active pairs are split along the same boundaries, so that each task's sums (the elastic
/// energy) are those of the full list's task.
pub const PAIR_CHUNK: usize = 2048;

/// Particles per task of the wrap, the ghost images and the search cells (small enough that
/// 20,000 particles make 20 tasks, which two threads share evenly; BENCHMARKS.md).
const WRAP_CHUNK: usize = 1024;

/// Cells of the search grid allowed per entry (real or ghost): enough for cells of one
/// cut-off in a gas of a few per cent solids, 64 bytes of cell offsets per entry at most.
const SEARCH_CELLS_PER_ENTRY: usize = 16;

/// Chunk of the search grid's cell counts for their clearing and prefix sum (a dilute gas of
/// 20,000 has some 200,000 cells: about 12 chunks).
const SCAN_CHUNK: usize = 16_384;

/// Ranges of cells whose entries are placed in parallel in the search grid's counting sort.
const SCATTER_RANGES: usize = 4;

/// The pair list and its per-pair contact history.
#[derive(Clone, Debug, Default)]
pub struct PairList {
    pub a: Vec<u32>,
    pub b: Vec<u32>,
    /// Image of b (index into the image table) that is near a.
    pub img: Vec<u8>,
    pub hist: Vec<ContactHistory>,
    /// CSR offsets of each particle's pairs as `a` (len n + 1).
    pub a_start: Vec<u32>,
    /// CSR offsets into `b_pairs` of each particle's pairs as `b` (len n + 1).
    pub b_start: Vec<u32>,
    pub b_pairs: Vec<u32>,
}

impl PairList {
    pub fn len(&self) -> usize {
        self.a.len()
    }
    pub fn is_empty(&self) -> bool {
        self.a.is_empty()
    }
}

/// Candidate triangles of mesh walls near each particle (CSR by particle).
#[derive(Clone, Debug, Default)]
pub struct MeshCandidates {
    pub start: Vec<u32>,
    pub wall: Vec<u16>,
    pub tri: Vec<u32>,
    /// Symmetry turns by which the particle was folded into the mesh's period (see
    /// `Wall::symmetry`), fixed until the next rebuild.
    pub fold: Vec<i16>,
}

/// The fixed analytic walls near each particle (CSR by particle, walls ascending): those
/// within r + skin of it at the last rebuild ([`Wall::near`]). A fixed wall does not move,
/// and until the next rebuild no grain moves half a skin, so no other grain can touch one.
/// The force pass tests a listed wall only for the grains it is listed for, and a grain
/// with no candidate skips the walls altogether. The walls are listed only where every
/// analytic wall is fixed (a bed on a floor, a box); with a moving or servo-driven one
/// none is, and the force pass tests every analytic wall for every grain.
#[derive(Clone, Debug, Default)]
pub struct WallCandidates {
    pub start: Vec<u32>,
    pub wall: Vec<u16>,
    /// Which walls were listed (analytic, with a fixed pose at the rebuild); empty when
    /// none was. When they were, the rebuild emptied the wall-contact lists of the grains
    /// with no candidate of either kind (they cannot touch a wall before the next rebuild,
    /// and the first force pass would have emptied them anyway).
    pub listed: Vec<bool>,
}

impl WallCandidates {
    /// The candidates of particle `i` (an empty range before the first rebuild).
    #[inline(always)]
    pub fn range(&self, i: usize) -> (usize, usize) {
        match self.start.get(i + 1) {
            Some(&e) => (self.start[i] as usize, e as usize),
            None => (0, 0),
        }
    }
}

/// Why a list could not be built.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum NeighbourError {
    #[error(
        "periodic box along {axis} is {length:.3e} m, less than 3 neighbour cut-offs ({cutoff:.3e} m)"
    )]
    PeriodicBoxTooSmall {
        axis: char,
        length: f64,
        cutoff: f64,
    },
    #[error(
        "particle {id} meets two periodic images of particle {other}: the sector is too narrow near the axis"
    )]
    DuplicateImage { id: u32, other: u32 },
}

/// What a rebuild did (for the run statistics).
#[derive(Clone, Copy, Debug, Default)]
pub struct RebuildReport {
    pub pairs: usize,
    pub ghosts: usize,
    pub carried: usize,
}

/// The Verlet neighbour list of a world.
#[derive(Clone, Debug)]
pub struct NeighbourList {
    pub skin: f64,
    pub reorder: bool,
    /// Reorder the particles at every this-many-th rebuild only (1, the default: at every
    /// rebuild; the first rebuild always reorders). In a dilute gas, where a rebuild comes
    /// every few steps, reordering every 10th rebuild was 10 % faster on two threads
    /// (BENCHMARKS.md); other values give other particle orders and hence results that
    /// differ in the last digits, and then more (the dynamics are chaotic).
    pub reorder_every: u32,
    pub pairs: PairList,
    /// The pairs the force pass evaluates: those of `pairs` whose gap was under
    /// `active_margin` × skin at the last refresh ([`ActivePairs`]).
    pub active: ActivePairs,
    /// Least margin of the active pairs, as a fraction of the skin (it is widened where
    /// grains move fast; [`ActivePairs::update`]); 0 evaluates every listed pair. Any value
    /// gives the same results to the last bit: it only changes the speed.
    pub active_margin: f64,
    pub mesh: MeshCandidates,
    /// The fixed analytic walls near each particle, found at each rebuild while
    /// `list_walls` is on (the default); off, the force pass tests every analytic wall for
    /// every grain, which gives the same bits, slower (`near_walls_change_no_bit`).
    pub near_walls: WallCandidates,
    /// Find `near_walls` at each rebuild (true by default; false for the test that compares).
    pub list_walls: bool,
    pub images: ImageTable,
    x_ref: Vec<Vec3>,
    t_ref: f64,
    /// Drifts measured by [`note_moves`](Self::note_moves) since the last rebuild.
    drifts: u64,
    pub builds: u64,
    scratch: SearchScratch,
}

/// Reference positions to measure the particles' displacements from
/// ([`NeighbourList::move_refs`]).
#[derive(Clone, Copy)]
pub struct MoveRefs<'a> {
    /// Where the particles were at the last rebuild.
    pub since_build: &'a [Vec3],
    /// Where they were at the active pairs' last refresh, if the active pairs are in use.
    pub since_refresh: Option<&'a [Vec3]>,
}

impl NeighbourList {
    pub fn new(skin: f64, per: &Periodicity) -> Self {
        NeighbourList {
            skin,
            reorder: true,
            reorder_every: 1,
            pairs: PairList::default(),
            active: ActivePairs::default(),
            active_margin: ACTIVE_MARGIN,
            mesh: MeshCandidates::default(),
            near_walls: WallCandidates::default(),
            list_walls: true,
            images: ImageTable::new(per),
            x_ref: Vec::new(),
            t_ref: 0.0,
            drifts: 0,
            builds: 0,
            scratch: SearchScratch::default(),
        }
    }

    /// Refreshes the active pairs where needed. Returns true if the force pass should
    /// evaluate them, false if it should evaluate the whole list (`active_margin` 0).
    pub fn update_active(&mut self, p: &ParticleSet) -> bool {
        let margin = self.active_margin * self.skin;
        if margin <= 0.0 {
            self.active.invalidate();
            return false;
        }
        if self.active.has_reference(p.len()) && self.active.moved2.is_none() {
            // Not measured by the drift (`note_moves`) this step (the first pass, or a caller that
            // moved grains itself): measure now.
            self.active.moved2 = Some(self.max_moves(p, true).1);
        }
        self.active
            .update(&mut self.pairs, &self.images.images, p, margin, self.skin)
    }

    /// True if some pair or mesh contact could have been missed by the current list.
    pub fn needs_rebuild(&self, p: &ParticleSet, walls: &[Wall], t: f64) -> bool {
        if self.x_ref.len() != p.len() || self.builds == 0 {
            return true;
        }
        let (maxd2, _) = self.max_moves(p, false);
        self.rebuild_due(maxd2, walls, t)
    }

    /// The positions that [`note_moves`](Self::note_moves) wants displacements from, for
    /// `n` particles: those of the last rebuild and, where the active pairs have them, of
    /// their refresh. `None` where the list must be rebuilt anyway (never built, or built
    /// for another number of particles).
    pub fn move_refs(&self, n: usize) -> Option<MoveRefs<'_>> {
        if self.x_ref.len() != n || self.builds == 0 {
            return None;
        }
        Some(MoveRefs {
            since_build: &self.x_ref,
            since_refresh: self
                .active
                .has_reference(n)
                .then(|| self.active.reference()),
        })
    }

    /// As [`needs_rebuild`](Self::needs_rebuild), from the largest squared displacements
    /// from [`move_refs`](Self::move_refs) that the caller measured (the drift measures
    /// them as it moves the particles: `integrate::kick_drift`), and records the one since
    /// the active pairs' refresh for the next [`update_active`](Self::update_active).
    /// `since_refresh2` must be given exactly where `move_refs` gave that reference.
    pub fn note_moves(
        &mut self,
        since_build2: f64,
        since_refresh2: Option<f64>,
        walls: &[Wall],
        t: f64,
    ) -> bool {
        self.drifts += 1;
        self.active
            .note_motion(since_refresh2, since_build2.sqrt() / self.drifts as f64);
        self.rebuild_due(since_build2, walls, t)
    }

    /// The largest squared displacement since the rebuild, and (if `active`) since the
    /// active pairs' refresh.
    fn max_moves(&self, p: &ParticleSet, active: bool) -> (f64, f64) {
        let xa = self.active.reference();
        // Chunks of 1,024: 20 for 20,000 particles, which two threads share evenly (at
        // 4,096 they were five, three against two; BENCHMARKS.md).
        par::map_ranges(p.len(), 1024, |_, r| {
            let mut m: f64 = 0.0;
            let mut ma: f64 = 0.0;
            if active {
                for i in r {
                    let x = p.pos[i];
                    m = m.max((x - self.x_ref[i]).length_squared());
                    ma = ma.max((x - xa[i]).length_squared());
                }
            } else {
                for i in r {
                    m = m.max((p.pos[i] - self.x_ref[i]).length_squared());
                }
            }
            (m, ma)
        })
        .into_iter()
        .fold((0.0, 0.0), |(m, ma), (x, y)| {
            (f64::max(m, x), f64::max(ma, y))
        })
    }

    fn rebuild_due(&self, maxd2: f64, walls: &[Wall], t: f64) -> bool {
        let maxd = maxd2.sqrt();
        let mut wall_d: f64 = 0.0;
        for w in walls.iter().filter(|w| w.is_mesh()) {
            wall_d = wall_d.max(w.motion.displacement_bound(self.t_ref, t, w.reach()));
        }
        let wall_term = if wall_d > 0.0 { maxd + wall_d } else { 0.0 };
        (2.0 * maxd).max(wall_term) >= self.skin
    }

    /// Rebuilds the lists: wraps particles into the periodic cell (rotating velocities and
    /// contact history across sector seams), drops particles flagged in `remove`, reorders
    /// particles along the cell grid for locality, finds all pairs closer than
    /// r_a + r_b + skin and carries the history of persisting contacts.
    #[allow(clippy::too_many_arguments)]
    pub fn rebuild(
        &mut self,
        p: &mut ParticleSet,
        wall_state: &mut Vec<WallContactList>,
        remove: &[bool],
        per: &Periodicity,
        walls: &[Wall],
        poses: &[Pose],
        t: f64,
    ) -> Result<RebuildReport, NeighbourError> {
        self.active.invalidate();
        self.drifts = 0;
        let n_old = p.len();
        let cutoff = 2.0 * p.max_radius() + self.skin;
        for a in 0..3 {
            if let Some((lo, hi)) = per.axes[a] {
                if hi - lo < 3.0 * cutoff {
                    return Err(NeighbourError::PeriodicBoxTooSmall {
                        axis: ['x', 'y', 'z'][a],
                        length: hi - lo,
                        cutoff,
                    });
                }
            }
        }
        // 1. Wrap into the primary cell. Without a sector a wrap moves a position and
        // nothing else, which the chunks do in parallel.
        let mut turn = Vec::new();
        if per.sector.is_none() && !per.is_none() {
            par::map_chunks1(&mut p.pos, WRAP_CHUNK, |_, xs| {
                for x in xs {
                    *x = per.wrap(*x).0;
                }
            });
        } else if !per.is_none() {
            // With a sector, a wrap may turn a particle across a seam: its position,
            // velocity and spin in the chunks, then the few turned particles' wall contacts.
            turn = vec![0i8; n_old];
            let turned = par::map_chunks3(
                &mut p.pos,
                &mut p.vel,
                &mut p.omega,
                WRAP_CHUNK,
                |start, xs, vs, ws| {
                    let mut out = Vec::new();
                    for k in 0..xs.len() {
                        let (x, _, t) = per.wrap(xs[k]);
                        xs[k] = x;
                        if t != 0 {
                            let rot = per
                                .sector
                                .expect("a turn implies a sector")
                                .rotation(t as i32);
                            vs[k] = rot * vs[k];
                            ws[k] = rot * ws[k];
                            out.push((start + k, t));
                        }
                    }
                    out
                },
            );
            for (i, k) in turned.into_iter().flatten() {
                let s = per.sector.expect("a turn implies a sector");
                let rot = s.rotation(k as i32);
                for c in wall_state[i].iter_mut() {
                    c.hist = c.hist.rotated(&rot);
                    c.point = s.origin + rot * (c.point - s.origin);
                }
                turn[i] = k;
            }
        }
        // 2. Ghost images near periodic faces and seams (by old index).
        let ghosts: Vec<(u32, u8, Vec3)> = if per.is_none() {
            Vec::new()
        } else {
            let pos = &p.pos;
            let this = &*self;
            par::map_ranges(n_old, WRAP_CHUNK, |_, range| {
                let mut out = Vec::new();
                for i in range {
                    if !remove.get(i).copied().unwrap_or(false) {
                        this.ghosts_of(i as u32, pos[i], per, cutoff, &mut out);
                    }
                }
                out
            })
            .concat()
        };
        // 3. Grid over reals and ghosts.
        let keep: Vec<u32> = (0..n_old as u32)
            .filter(|&i| !remove.get(i as usize).copied().unwrap_or(false))
            .collect();
        // The bounds in chunks (min and max are exact in any order).
        let (mut lo, mut hi) = {
            let (pos, keep) = (&p.pos, &keep);
            par::map_ranges(keep.len(), WRAP_CHUNK, |_, r| {
                let mut lo = Vec3::splat(f64::INFINITY);
                let mut hi = Vec3::splat(f64::NEG_INFINITY);
                for &i in &keep[r] {
                    lo = lo.min(pos[i as usize]);
                    hi = hi.max(pos[i as usize]);
                }
                (lo, hi)
            })
            .into_iter()
            .fold(
                (Vec3::splat(f64::INFINITY), Vec3::splat(f64::NEG_INFINITY)),
                |(lo, hi), (a, b)| (lo.min(a), hi.max(b)),
            )
        };
        for g in &ghosts {
            lo = lo.min(g.2);
            hi = hi.max(g.2);
        }
        if keep.is_empty() {
            lo = Vec3::ZERO;
            hi = Vec3::ZERO;
        }
        let grid = Grid::new(lo, hi, cutoff, 2 * (keep.len() + ghosts.len()));
        // The search grid of step 6, and its cells of the kept reals (by their index in
        // `keep`) and of the ghosts: these do not depend on the order, so that they are
        // found beside the reorder's sort.
        let n_entries = keep.len() + ghosts.len();
        let sgrid = Grid::new(lo, hi, cutoff, SEARCH_CELLS_PER_ENTRY * n_entries);
        let search_cells = |cells: &mut Vec<u32>| {
            cells.clear();
            cells.resize(n_entries, 0);
            let (pos, keep, ghosts) = (&p.pos, &keep, &ghosts);
            par::map_chunks1(cells, WRAP_CHUNK, |start, cs| {
                for (k, c) in cs.iter_mut().enumerate() {
                    let e = start + k;
                    *c = sgrid.cell_of(match keep.get(e) {
                        Some(&i) => pos[i as usize],
                        None => ghosts[e - keep.len()].2,
                    });
                }
            });
        };
        // 4. Reorder reals by cell.
        let scratch = &mut self.scratch;
        let order: Vec<u32> = if self.reorder && self.builds % self.reorder_every.max(1) as u64 == 0
        {
            let mut cells = vec![0u32; keep.len()];
            {
                let (pos, keep) = (&p.pos, &keep);
                par::map_chunks1(&mut cells, WRAP_CHUNK, |start, cs| {
                    for (c, &i) in cs.iter_mut().zip(&keep[start..]) {
                        *c = grid.cell_of(pos[i as usize]);
                    }
                });
            }
            let (sorted, ()) = par::join(
                || counting_sort(&cells, grid.cells).0,
                || search_cells(&mut scratch.cells_by_keep),
            );
            // The reals' search cells in the new order, then the ghosts'.
            par::gather_into(&scratch.cells_by_keep, &sorted, &mut scratch.cells);
            scratch
                .cells
                .extend_from_slice(&scratch.cells_by_keep[keep.len()..]);
            sorted.into_iter().map(|k| keep[k as usize]).collect()
        } else {
            search_cells(&mut scratch.cells);
            keep.clone()
        };
        let identity =
            order.len() == n_old && order.iter().enumerate().all(|(k, &o)| k as u32 == o);
        // The index map beside the permutation (neither reads what the other writes).
        let permute = &mut scratch.permute;
        let (new_of_old, ()) = par::join(
            || {
                let mut new_of_old = vec![u32::MAX; n_old];
                for (new, &old) in order.iter().enumerate() {
                    new_of_old[old as usize] = new as u32;
                }
                new_of_old
            },
            || {
                if identity {
                    return;
                }
                p.permute_with(&order, permute);
                if walls.is_empty() {
                    // No walls, no wall contacts (the gather clears them): nothing to move.
                    debug_assert!(wall_state.iter().all(|w| w.is_empty()));
                    wall_state.truncate(order.len());
                } else {
                    let ws: Vec<WallContactList> = order
                        .iter()
                        .map(|&o| std::mem::take(&mut wall_state[o as usize]))
                        .collect();
                    *wall_state = ws;
                }
            },
        );
        let n = p.len();
        let old = std::mem::take(&mut self.pairs);
        let images = &self.images;
        // Steps 5 and 6 side by side (5 reads the old list, 6 writes the search grid).
        let (carried, ()) = par::join(
            || {
                // 5. Old contacts with history, re-keyed to new indices and orientation.
                let mut carried: Vec<(u32, u32, ContactHistory)> = Vec::new();
                for k in 0..old.len() {
                    let h = old.hist[k];
                    if h.is_zero() {
                        continue;
                    }
                    let (ao, bo) = (old.a[k] as usize, old.b[k] as usize);
                    let (an, bn) = (new_of_old[ao], new_of_old[bo]);
                    if an == u32::MAX || bn == u32::MAX {
                        continue;
                    }
                    let im = &images.images[old.img[k] as usize];
                    let mut h = h;
                    let mut t_new = im.turn as i32;
                    if let Some(s) = per.sector {
                        if turn[ao] != 0 {
                            h = h.rotated(&s.rotation(turn[ao] as i32));
                        }
                        t_new += turn[ao] as i32 - turn[bo] as i32;
                    }
                    if an < bn {
                        carried.push((an, bn, h));
                    } else {
                        // Seen from the other side: opposite sign, in the other particle's
                        // frame.
                        let rot = per.sector.map(|s| s.rotation(-t_new));
                        let h2 = match rot {
                            Some(r) => h.rotated(&r),
                            None => h,
                        };
                        carried.push((
                            bn,
                            an,
                            ContactHistory {
                                tangential: -h2.tangential,
                                rolling: -h2.rolling,
                            },
                        ));
                    }
                }
                drop(old);
                // Keys are unique (one entry per pair), so an unstable sort gives the one
                // order; it is linear on the already sorted list of a rebuild that kept the
                // particle order.
                carried.sort_unstable_by_key(|c| (c.0, c.1));
                carried
            },
            || {
                // 6. Entries (reals + ghosts) sorted by the cells of the search grid. The
                // search grid has the finest cells (no smaller than the cut-off) that memory
                // allows, so that the 27 cells around a particle hold few candidates even in a
                // dilute gas; the coarser grid above only sets the particle order.
                // Counting sort: each cell's count two slots on, whose prefix sums put each
                // cell's start one slot on; those are the cursors the entries are placed at,
                // which leaves each cell's start at its own slot (`cell_start[c]`,
                // `cell_start[nc]` the total). The entries are placed in SCATTER_RANGES ranges
                // of cells of about equal numbers of entries, each range its own contiguous
                // part of `entries` (every range reads all keys and places its own, in
                // ascending order within a cell: the same order on any number of threads).
                let nc = sgrid.cells;
                let cell_start = &mut scratch.cell_start;
                cell_start.resize(nc + 2, 0);
                par::map_chunks1(cell_start, SCAN_CHUNK, |_, c| c.fill(0));
                for &c in &scratch.cells {
                    cell_start[c as usize + 2] += 1;
                }
                par::inclusive_scan(cell_start, SCAN_CHUNK);
                scratch.entries.resize(n_entries, Entry::default());
                {
                    // Before the placing, cell c starts at cell_start[c + 1].
                    let starts = &cell_start[1..];
                    // Non-decreasing: the starts are sorted and the thresholds grow; the last
                    // is nc.
                    let bounds: Vec<usize> = (0..=SCATTER_RANGES)
                        .map(|r| {
                            if r == SCATTER_RANGES {
                                nc
                            } else {
                                starts[..nc].partition_point(|&s| {
                                    (s as usize) * SCATTER_RANGES < r * n_entries
                                })
                            }
                        })
                        .collect();
                    let spans: Vec<(usize, usize, u32, usize)> = (0..SCATTER_RANGES)
                        .map(|r| {
                            let (c0, c1) = (bounds[r], bounds[r + 1]);
                            (c0, c1, starts[c0], (starts[c1] - starts[c0]) as usize)
                        })
                        .collect();
                    let mut tasks = Vec::with_capacity(SCATTER_RANGES);
                    let (mut ent, mut next): (&mut [Entry], &mut [u32]) =
                        (&mut scratch.entries, &mut cell_start[1..=nc]);
                    for &(c0, c1, base, len) in &spans {
                        let (e_here, e_rest) = std::mem::take(&mut ent).split_at_mut(len);
                        let (n_here, n_rest) = std::mem::take(&mut next).split_at_mut(c1 - c0);
                        tasks.push((c0, c1, base, e_here, n_here));
                        ent = e_rest;
                        next = n_rest;
                    }
                    let (cells, pos, rad, ghosts, new_of_old) =
                        (&scratch.cells, &p.pos, &p.radius, &ghosts, &new_of_old);
                    par::map_items(tasks, |_, (c0, c1, base, ents, next)| {
                        for (k, &c) in cells.iter().enumerate() {
                            let c = c as usize;
                            if c < c0 || c >= c1 {
                                continue;
                            }
                            let e = if k < n {
                                Entry {
                                    x: pos[k],
                                    r: rad[k],
                                    real: k as u32,
                                    img: 0,
                                }
                            } else {
                                let g = &ghosts[k - n];
                                let real = new_of_old[g.0 as usize];
                                Entry {
                                    x: g.2,
                                    r: rad[real as usize],
                                    real,
                                    img: g.1,
                                }
                            };
                            let slot = &mut next[c - c0];
                            ents[(*slot - base) as usize] = e;
                            *slot += 1;
                        }
                    });
                }
            },
        );
        let entries = &scratch.entries;
        let cell_start = &scratch.cell_start;
        // 7. Pair search, per particle, in fixed chunks. The three cells of a row along x
        // are adjacent in the sorted entries: one range per row.
        let skin = self.skin;
        let pos = &p.pos;
        let rad = &p.radius;
        let ids = &p.id;
        let found = par::map_ranges(n, PARTICLE_CHUNK, |_, range| {
            let mut out: Vec<(u32, u32, u8)> = Vec::new();
            let mut local: Vec<(u32, u8)> = Vec::new();
            for i in range {
                local.clear();
                let xi = pos[i];
                let ri = rad[i];
                let (cx, cy, cz) = sgrid.coords(xi);
                let x0 = cx.saturating_sub(1);
                let x1 = (cx + 1).min(sgrid.dims[0] - 1);
                for z in cz.saturating_sub(1)..=(cz + 1).min(sgrid.dims[2] - 1) {
                    for y in cy.saturating_sub(1)..=(cy + 1).min(sgrid.dims[1] - 1) {
                        let (c0, c1) = (sgrid.linear(x0, y, z), sgrid.linear(x1, y, z) + 1);
                        let row = &entries[cell_start[c0] as usize..cell_start[c1] as usize];
                        for e in row {
                            let j = e.real;
                            if j as usize <= i && !(j as usize == i && e.img != 0) {
                                continue;
                            }
                            let cut = ri + e.r + skin;
                            if (e.x - xi).length_squared() < cut * cut {
                                local.push((j, e.img));
                            }
                        }
                    }
                }
                if local.len() > 1 {
                    local.sort_unstable();
                    for w in local.windows(2) {
                        if w[0].0 == w[1].0 {
                            return Err(NeighbourError::DuplicateImage {
                                id: ids[i],
                                other: ids[w[0].0 as usize],
                            });
                        }
                    }
                }
                for &(j, img) in &local {
                    if j as usize == i {
                        return Err(NeighbourError::DuplicateImage {
                            id: ids[i],
                            other: ids[i],
                        });
                    }
                    out.push((i as u32, j, img));
                }
            }
            Ok(out)
        });
        // The first error in chunk order is the one reported, as a sequential search would.
        let found: Vec<Vec<(u32, u32, u8)>> = found.into_iter().collect::<Result<_, _>>()?;
        // 8. The list and its carried history, each search chunk writing its own part: the
        // chunks' pairs follow each other in (a, b) order, and `carried` (sorted the same
        // way) splits at the chunks' first particles.
        let total: usize = found.iter().map(Vec::len).sum();
        let mut list = PairList {
            a: vec![0; total],
            b: vec![0; total],
            img: vec![0; total],
            hist: vec![ContactHistory::default(); total],
            a_start: vec![0; n + 1],
            ..Default::default()
        };
        let n_carried: usize = {
            let mut tasks = Vec::with_capacity(found.len());
            let (mut a, mut b, mut img, mut hist) = (
                &mut list.a[..],
                &mut list.b[..],
                &mut list.img[..],
                &mut list.hist[..],
            );
            let mut a_next = &mut list.a_start[1..];
            let mut base = 0;
            for (c, pairs) in found.iter().enumerate() {
                let first = c * PARTICLE_CHUNK;
                let last = ((c + 1) * PARTICLE_CHUNK).min(n);
                let len = pairs.len();
                let (a_here, a_rest) = std::mem::take(&mut a).split_at_mut(len);
                let (b_here, b_rest) = std::mem::take(&mut b).split_at_mut(len);
                let (i_here, i_rest) = std::mem::take(&mut img).split_at_mut(len);
                let (h_here, h_rest) = std::mem::take(&mut hist).split_at_mut(len);
                let (s_here, s_rest) = std::mem::take(&mut a_next).split_at_mut(last - first);
                let c0 = carried.partition_point(|h| (h.0 as usize) < first);
                let c1 = carried.partition_point(|h| (h.0 as usize) < last);
                tasks.push(ListPart {
                    base,
                    first,
                    pairs,
                    a: a_here,
                    b: b_here,
                    img: i_here,
                    hist: h_here,
                    a_next: s_here,
                    carried: &carried[c0..c1],
                });
                (a, b, img, hist, a_next) = (a_rest, b_rest, i_rest, h_rest, s_rest);
                base += len;
            }
            par::map_items(tasks, |_, part| {
                let ListPart {
                    base,
                    first,
                    pairs,
                    a,
                    b,
                    img,
                    hist,
                    a_next,
                    carried,
                } = part;
                let mut c = 0;
                let mut n_carried = 0;
                for (k, &(pa, pb, pi)) in pairs.iter().enumerate() {
                    (a[k], b[k], img[k]) = (pa, pb, pi);
                    while c < carried.len() && (carried[c].0, carried[c].1) < (pa, pb) {
                        c += 1;
                    }
                    if c < carried.len() && (carried[c].0, carried[c].1) == (pa, pb) {
                        hist[k] = carried[c].2;
                        n_carried += 1;
                    }
                }
                // a_start[i + 1]: the pairs whose a is at most i.
                let mut k = 0;
                for (j, s) in a_next.iter_mut().enumerate() {
                    while k < pairs.len() && pairs[k].0 as usize <= first + j {
                        k += 1;
                    }
                    *s = (base + k) as u32;
                }
                n_carried
            })
            .into_iter()
            .sum()
        };
        drop(found);
        // Step 9 beside steps 10 and 11 and the reference positions (9 writes the list,
        // they read the particles and walls).
        let by_b = &mut list;
        par::join(
            || {
                // 9. Pairs by b.
                by_b.b_start = vec![0; n + 1];
                for &b in &by_b.b {
                    by_b.b_start[b as usize + 1] += 1;
                }
                for i in 0..n {
                    by_b.b_start[i + 1] += by_b.b_start[i];
                }
                let mut fill = by_b.b_start.clone();
                by_b.b_pairs = vec![0; by_b.b.len()];
                for k in 0..by_b.b.len() {
                    let b = by_b.b[k] as usize;
                    by_b.b_pairs[fill[b] as usize] = k as u32;
                    fill[b] += 1;
                }
            },
            || {
                // 10. Mesh candidates, in chunks of particles joined in order.
                let has_mesh = walls.iter().any(|w| w.is_mesh());
                self.mesh = if has_mesh {
                    let found = par::map_ranges(n, WRAP_CHUNK, |_, range| {
                        // `start` holds each particle's end within the chunk.
                        let mut c = MeshCandidates::default();
                        let mut tris = Vec::new();
                        for i in range {
                            for (wi, w) in walls.iter().enumerate() {
                                if let Shape::Mesh(m) = &w.shape {
                                    tris.clear();
                                    let xb = poses[wi].to_body(p.pos[i]);
                                    let k = w.fold_index(xb);
                                    let o = w.fold_origin();
                                    let xq = o + w.fold_rotation(-k) * (xb - o);
                                    m.triangles_near(xq, p.radius[i] + skin, &mut tris);
                                    for &t in &tris {
                                        c.wall.push(wi as u16);
                                        c.tri.push(t);
                                        c.fold.push(k as i16);
                                    }
                                }
                            }
                            c.start.push(c.tri.len() as u32);
                        }
                        c
                    });
                    let total: usize = found.iter().map(|c| c.tri.len()).sum();
                    let mut m = MeshCandidates {
                        start: Vec::with_capacity(n + 1),
                        wall: Vec::with_capacity(total),
                        tri: Vec::with_capacity(total),
                        fold: Vec::with_capacity(total),
                    };
                    m.start.push(0);
                    for c in found {
                        let base = m.tri.len() as u32;
                        m.start.extend(c.start.iter().map(|&e| base + e));
                        m.wall.extend_from_slice(&c.wall);
                        m.tri.extend_from_slice(&c.tri);
                        m.fold.extend_from_slice(&c.fold);
                    }
                    m
                } else {
                    MeshCandidates {
                        start: vec![0; n + 1],
                        ..Default::default()
                    }
                };
                // 11. Fixed analytic walls near each particle.
                self.near_walls = if self.list_walls {
                    near_walls(p, walls, poses, skin, &self.mesh, wall_state)
                } else {
                    WallCandidates::default()
                };
                self.x_ref.resize(p.len(), Vec3::ZERO);
                par::map_chunks1(&mut self.x_ref, WRAP_CHUNK, |start, x| {
                    x.copy_from_slice(&p.pos[start..start + x.len()]);
                });
            },
        );
        self.pairs = list;
        self.t_ref = t;
        self.builds += 1;
        Ok(RebuildReport {
            pairs: self.pairs.len(),
            ghosts: ghosts.len(),
            carried: n_carried,
        })
    }

    fn ghosts_of(
        &self,
        i: u32,
        x: Vec3,
        per: &Periodicity,
        cutoff: f64,
        out: &mut Vec<(u32, u8, Vec3)>,
    ) {
        let mut opts: [[i8; 3]; 3] = [[0, 0, 0]; 3];
        let mut n_opts = [1usize; 3];
        for a in 0..3 {
            if let Some((lo, hi)) = per.axes[a] {
                if x[a] - lo < cutoff {
                    opts[a][n_opts[a]] = 1;
                    n_opts[a] += 1;
                }
                if hi - x[a] < cutoff {
                    opts[a][n_opts[a]] = -1;
                    n_opts[a] += 1;
                }
            }
        }
        let mut turns = [0i8; 3];
        let mut n_turns = 1;
        if let Some(s) = per.sector {
            let (phi, rho) = s.polar(x);
            let a = s.angle();
            let d0 = if phi < std::f64::consts::FRAC_PI_2 {
                rho * phi.sin()
            } else {
                rho
            };
            let da = if a - phi < std::f64::consts::FRAC_PI_2 {
                rho * (a - phi).sin()
            } else {
                rho
            };
            if d0 < cutoff {
                turns[n_turns] = 1;
                n_turns += 1;
            }
            if da < cutoff {
                turns[n_turns] = -1;
                n_turns += 1;
            }
        }
        for &tn in &turns[..n_turns] {
            for &cx in &opts[0][..n_opts[0]] {
                for &cy in &opts[1][..n_opts[1]] {
                    for &cz in &opts[2][..n_opts[2]] {
                        if tn == 0 && cx == 0 && cy == 0 && cz == 0 {
                            continue;
                        }
                        let img = self
                            .images
                            .find([cx, cy, cz], tn)
                            .expect("every combination is in the image table");
                        out.push((i, img, self.images.images[img as usize].apply_point(x)));
                    }
                }
            }
        }
    }
}

/// The fixed analytic walls within r + skin of each particle ([`WallCandidates`]); empties
/// the wall-contact lists of grains near no wall when every analytic wall is listed.
fn near_walls(
    p: &ParticleSet,
    walls: &[Wall],
    poses: &[Pose],
    skin: f64,
    mesh: &MeshCandidates,
    wall_state: &mut [WallContactList],
) -> WallCandidates {
    let n = p.len();
    let listed: Vec<bool> = walls
        .iter()
        .zip(poses)
        .map(|(w, pose)| !w.is_mesh() && pose.fixed)
        .collect();
    let all_listed = walls.iter().zip(&listed).all(|(w, &l)| l || w.is_mesh());
    // Listing pays only where it lets the grains near no wall skip the walls: with a
    // moving analytic wall every grain tests that one anyway. On the seal scene (a
    // rotating bit, a servo piston) listing the fixed lid read 4 % slower in two paired
    // rounds, about the noise of that spell (BENCHMARKS.md).
    if !all_listed || !listed.iter().any(|&l| l) {
        return WallCandidates::default();
    }
    let mut c = WallCandidates {
        start: vec![0; n + 1],
        wall: Vec::new(),
        listed,
    };
    let listed = &c.listed;
    let found = par::map_ranges(n, WRAP_CHUNK, |_, range| {
        let mut out: Vec<(u32, u16)> = Vec::new();
        for i in range {
            let (x, reach) = (p.pos[i], p.radius[i] + skin);
            for (wi, w) in walls.iter().enumerate() {
                if listed[wi] && w.near(&poses[wi], x, reach) {
                    out.push((i as u32, wi as u16));
                }
            }
        }
        out
    });
    for (i, wi) in found.into_iter().flatten() {
        c.wall.push(wi);
        c.start[i as usize + 1] += 1;
    }
    for i in 0..n {
        c.start[i + 1] += c.start[i];
    }
    let mesh_none = mesh.start.len() != n + 1;
    for (i, ws) in wall_state.iter_mut().enumerate().take(n) {
        let no_mesh = mesh_none || mesh.start[i] == mesh.start[i + 1];
        if c.start[i] == c.start[i + 1] && no_mesh && !ws.is_empty() {
            ws.clear();
        }
    }
    c
}

/// Stable counting sort of `keys` (each below `n_keys`): the permutation that sorts them
/// (the order `sort_by_key` would give, in linear time) and the start of each key's run
/// (len `n_keys + 1`).
fn counting_sort(keys: &[u32], n_keys: usize) -> (Vec<u32>, Vec<u32>) {
    let mut start = vec![0u32; n_keys + 1];
    for &c in keys {
        start[c as usize + 1] += 1;
    }
    for c in 0..n_keys {
        start[c + 1] += start[c];
    }
    let mut next = start.clone();
    let mut perm = vec![0u32; keys.len()];
    for (k, &c) in keys.iter().enumerate() {
        perm[next[c as usize] as usize] = k as u32;
        next[c as usize] += 1;
    }
    (perm, start)
}

/// One search chunk's part of a new pair list, filled by its own task: the chunk's pairs
/// (from particle `first` on) go to `base..` of the list, with the history found for them
/// in `carried` (the carried contacts whose `a` is in the chunk).
struct ListPart<'a> {
    base: usize,
    first: usize,
    pairs: &'a [(u32, u32, u8)],
    a: &'a mut [u32],
    b: &'a mut [u32],
    img: &'a mut [u8],
    hist: &'a mut [ContactHistory],
    /// `a_start[first + 1..]` for the chunk's particles.
    a_next: &'a mut [u32],
    carried: &'a [(u32, u32, ContactHistory)],
}

/// One real particle or ghost image in the search grid.
#[derive(Clone, Copy, Debug, Default)]
struct Entry {
    x: Vec3,
    r: f64,
    /// Index of the real particle (new order).
    real: u32,
    img: u8,
}

/// Buffers of the pair search, kept from one rebuild to the next.
#[derive(Clone, Debug, Default)]
struct SearchScratch {
    permute: crate::particles::PermuteScratch,
    /// The search grid's cell of each entry (the reals in the new order, then the ghosts).
    cells: Vec<u32>,
    /// The same, the reals in the order of the kept old indices (before the reorder).
    cells_by_keep: Vec<u32>,
    cell_start: Vec<u32>,
    entries: Vec<Entry>,
}

/// A dense uniform grid over a box.
#[derive(Clone, Copy, Debug)]
struct Grid {
    lo: Vec3,
    inv_h: f64,
    dims: [usize; 3],
    cells: usize,
}

impl Grid {
    /// The grid of the smallest cells no smaller than `cutoff` with at most `max_cells`
    /// cells (64 at least).
    fn new(lo: Vec3, hi: Vec3, cutoff: f64, max_cells: usize) -> Self {
        let ext = (hi - lo).max(Vec3::splat(0.0));
        // A non-finite extent (a non-finite coordinate reached the list) would make the
        // sizing loop below spin forever: fall back to one cell, which is slow but correct.
        let ext = if ext.is_finite() { ext } else { Vec3::ZERO };
        let mut h = cutoff.max(1e-300);
        let max_cells = max_cells.max(64) as f64;
        loop {
            let d = (ext / h).floor() + Vec3::ONE;
            if d.x * d.y * d.z <= max_cells {
                let dims = [d.x as usize, d.y as usize, d.z as usize];
                return Grid {
                    lo,
                    inv_h: 1.0 / h,
                    dims,
                    cells: dims[0] * dims[1] * dims[2],
                };
            }
            h *= 1.25;
        }
    }
    #[inline(always)]
    fn coords(&self, x: Vec3) -> (usize, usize, usize) {
        // No `floor`: the conversion truncates, which is the floor for c ≥ 0, and the
        // clamp at 0 has already mapped anything below 0 (and NaN) to cell 0.
        let c = (x - self.lo) * self.inv_h;
        (
            (c.x.max(0.0) as usize).min(self.dims[0] - 1),
            (c.y.max(0.0) as usize).min(self.dims[1] - 1),
            (c.z.max(0.0) as usize).min(self.dims[2] - 1),
        )
    }
    #[inline(always)]
    fn linear(&self, x: usize, y: usize, z: usize) -> usize {
        x + self.dims[0] * (y + self.dims[1] * z)
    }
    #[inline(always)]
    fn cell_of(&self, x: Vec3) -> u32 {
        let (a, b, c) = self.coords(x);
        self.linear(a, b, c) as u32
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn counting_sort_is_the_stable_sort() {
        let keys = [3u32, 1, 3, 0, 1, 1, 4, 0];
        let (perm, start) = super::counting_sort(&keys, 5);
        let mut want: Vec<u32> = (0..keys.len() as u32).collect();
        want.sort_by_key(|&k| keys[k as usize]);
        assert_eq!(perm, want);
        assert_eq!(start, vec![0, 2, 5, 5, 7, 8]);
    }
}
