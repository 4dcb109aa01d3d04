//! The Verlet pair list against brute force: random polydisperse packings (size ratio 10),
//! open, planar periodic in one, two and three axes, and rotational sectors (4 and 6
//! sectors about z, with and without z periodic, one about an off-origin axis).
//!
//! For every configuration:
//! - the list holds exactly the pairs with centre distance < r_a + r_b + skin (gap < skin),
//!   each once, with the periodic image of b that is near a (brute force over every lattice
//!   shift and every sector turn, not only the ones the engine's image table knows);
//! - after random moves shorter than skin/2 (without a rebuild) every touching pair is in
//!   the list with the image it touches through, and `needs_rebuild` stays false (and turns
//!   true just past skin/2);
//! - reordering on and off gives the same pairs (by stable id);
//! - contact history survives a rebuild that wraps particles across faces and seams and
//!   reorders them: the stored vectors transform with the particle frames and flip sign
//!   with the pair's orientation.

use std::collections::BTreeMap;
use std::f64::consts::TAU;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sealdem_sim::Vec3;
use sealdem_sim::boundary::{Periodicity, Sector};
use sealdem_sim::contact::ContactHistory;
use sealdem_sim::integrate::GuardSettings;
use sealdem_sim::material::{Interaction, Material};
use sealdem_sim::particles::{Particle, ParticleSet};
use sealdem_sim::world::{MaterialSet, Settings, World};

const R_MIN: f64 = 0.1e-3;
const R_MAX: f64 = 1.0e-3;
const SKIN: f64 = 0.25e-3;

/// Where the random particles go.
#[derive(Clone, Copy)]
enum Region {
    /// Axis-aligned box.
    Box(Vec3, Vec3),
    /// Annular wedge of a sector: ρ in [ρ0, ρ1], angle in [0, 2π/k), axial [z0, z1).
    Wedge { rho: (f64, f64), z: (f64, f64) },
}

struct Case {
    name: &'static str,
    per: Periodicity,
    region: Region,
    n: usize,
    seed: u64,
}

/// Radii with ratio exactly 10 between the extremes: most grains small, a few large.
fn radius(rng: &mut ChaCha8Rng, k: usize) -> f64 {
    match k {
        0 => R_MIN,
        1 => R_MAX,
        _ => {
            if rng.random::<f64>() < 0.9 {
                R_MIN * (1.0 + 1.5 * rng.random::<f64>())
            } else {
                R_MAX * (0.5 + 0.5 * rng.random::<f64>())
            }
        }
    }
}

fn sector_point(s: &Sector, rho: f64, phi: f64, z: f64) -> Vec3 {
    let e2 = s.axis.cross(s.reference);
    s.origin + s.reference * (rho * phi.cos()) + e2 * (rho * phi.sin()) + s.axis * z
}

/// Random centres (overlaps allowed: the list is geometry only) plus grains placed exactly
/// on periodic faces and seams.
fn configuration(case: &Case) -> Vec<(Vec3, f64)> {
    let mut rng = ChaCha8Rng::seed_from_u64(case.seed);
    let mut out = Vec::with_capacity(case.n + 8);
    for k in 0..case.n {
        let r = radius(&mut rng, k);
        let x = match case.region {
            Region::Box(lo, hi) => Vec3::new(
                rng.random_range(lo.x..hi.x),
                rng.random_range(lo.y..hi.y),
                rng.random_range(lo.z..hi.z),
            ),
            Region::Wedge { rho, z } => {
                let s = case.per.sector.unwrap();
                let rr = (rng.random_range(rho.0 * rho.0..rho.1 * rho.1)).sqrt();
                let phi = rng.random_range(0.0..s.angle());
                sector_point(&s, rr, phi, rng.random_range(z.0..z.1))
            }
        };
        out.push((x, r));
    }
    // Edge cases: exactly on the low face / the zero seam, and a hair below the high one.
    match case.region {
        Region::Box(lo, hi) => {
            let mid = 0.5 * (lo + hi);
            for a in 0..3 {
                if let Some((l, h)) = case.per.axes[a] {
                    let mut x = mid;
                    x[a] = l;
                    out.push((x, R_MAX));
                    let mut x = mid + Vec3::splat(0.3 * R_MAX);
                    x[a] = h - 1e-15;
                    out.push((x, R_MIN));
                }
            }
        }
        Region::Wedge { rho, z } => {
            let s = case.per.sector.unwrap();
            let zm = 0.5 * (z.0 + z.1);
            out.push((sector_point(&s, rho.0 + 2.0 * R_MAX, 0.0, zm), R_MAX));
            out.push((
                sector_point(&s, rho.1 - R_MIN, s.angle() - 1e-13, zm),
                R_MIN,
            ));
        }
    }
    out
}

fn build(parts: &[(Vec3, f64)], per: &Periodicity, reorder: bool) -> World {
    let mut ps = ParticleSet::new();
    for &(pos, radius) in parts {
        ps.push(
            Particle {
                pos,
                vel: Vec3::ZERO,
                omega: Vec3::ZERO,
                radius,
                species: 0,
            },
            2500.0,
        );
    }
    let soft = Material::from_shear("soft", 1e6, 0.3, 2500.0);
    let mats = MaterialSet::simple(soft.clone(), soft, Interaction::default());
    let settings = Settings {
        dt: 1e-7,
        skin: SKIN,
        // Random centres overlap: the guard must not stop the (geometry-only) checks.
        guard: GuardSettings {
            max_overlap_fraction: f64::INFINITY,
            ..Default::default()
        },
        ..Default::default()
    };
    let mut w = World::new(ps, &mats, vec![], per.clone(), settings);
    w.neighbours.reorder = reorder;
    // prepare() may report overlaps of the random centres; the list is built either way.
    let _ = w.prepare();
    assert!(w.neighbours.builds >= 1);
    w
}

/// One candidate image: x' = origin + R(x − origin) + shift, with its (cell, turn) label.
struct BruteImage {
    cell: [i8; 3],
    turn: i32,
    rot: glam::DMat3,
    shift: Vec3,
    origin: Vec3,
}

/// Every lattice shift in {−1, 0, 1} per periodic axis and every sector turn (all k of them,
/// so that a pair the engine cannot represent would show up as a failure).
fn brute_images(per: &Periodicity) -> Vec<BruteImage> {
    let mut out = Vec::new();
    let turns: Vec<i32> = match per.sector {
        Some(s) => {
            let k = s.count as i32;
            (0..k).map(|t| if t > k / 2 { t - k } else { t }).collect()
        }
        None => vec![0],
    };
    let range = |a: usize| -> Vec<i8> {
        if per.axes[a].is_some() {
            vec![-1, 0, 1]
        } else {
            vec![0]
        }
    };
    for &t in &turns {
        for &cx in &range(0) {
            for &cy in &range(1) {
                for &cz in &range(2) {
                    let cell = [cx, cy, cz];
                    let mut shift = Vec3::ZERO;
                    for a in 0..3 {
                        if let Some((lo, hi)) = per.axes[a] {
                            shift[a] = cell[a] as f64 * (hi - lo);
                        }
                    }
                    let (rot, origin) = match per.sector {
                        Some(s) => (
                            glam::DMat3::from_axis_angle(s.axis, t as f64 * s.angle()),
                            s.origin,
                        ),
                        None => (glam::DMat3::IDENTITY, Vec3::ZERO),
                    };
                    out.push(BruteImage {
                        cell,
                        turn: t,
                        rot,
                        shift,
                        origin,
                    });
                }
            }
        }
    }
    out
}

impl BruteImage {
    fn apply(&self, x: Vec3) -> Vec3 {
        self.origin + self.rot * (x - self.origin) + self.shift
    }
}

/// Pair key by stable ids: (lower id, higher id, engine image index mapping the higher-id
/// particle next to the lower-id one).
type Key = (u32, u32, u8);

fn list_keys(w: &World) -> Vec<Key> {
    let p = &w.particles;
    let l = &w.neighbours.pairs;
    let inv = &w.neighbours.images.inverse;
    let mut keys: Vec<Key> = (0..l.len())
        .map(|k| {
            let (a, b, img) = (l.a[k] as usize, l.b[k] as usize, l.img[k]);
            if p.id[a] < p.id[b] {
                (p.id[a], p.id[b], img)
            } else {
                (p.id[b], p.id[a], inv[img as usize])
            }
        })
        .collect();
    keys.sort_unstable();
    keys
}

/// Brute force: all pairs (by id, with engine image index) whose centres are closer than
/// r_a + r_b + `extra` through some image.
fn brute_keys(w: &World, extra: f64, images: &[BruteImage]) -> Vec<Key> {
    let p = &w.particles;
    let n = p.len();
    let mut keys = Vec::new();
    for i in 0..n {
        for j in i + 1..n {
            let cut = p.radius[i] + p.radius[j] + extra;
            for im in images {
                let d2 = (im.apply(p.pos[j]) - p.pos[i]).length_squared();
                if d2 < cut * cut {
                    let turn = i8::try_from(im.turn).ok().filter(|t| t.abs() <= 1);
                    let idx = turn
                        .and_then(|t| w.neighbours.images.find(im.cell, t))
                        .unwrap_or_else(|| {
                            panic!(
                                "pair ids {} {} within cutoff through image cell {:?} turn {}, \
                                 which the engine cannot represent",
                                p.id[i], p.id[j], im.cell, im.turn
                            )
                        });
                    let key = if p.id[i] < p.id[j] {
                        (p.id[i], p.id[j], idx)
                    } else {
                        (p.id[j], p.id[i], w.neighbours.images.inverse[idx as usize])
                    };
                    keys.push(key);
                }
            }
        }
    }
    keys.sort_unstable();
    keys
}

/// The list's own invariants: a < b, sorted by (a, b), CSR offsets consistent.
fn check_structure(w: &World, name: &str) {
    let l = &w.neighbours.pairs;
    let n = w.particles.len();
    assert_eq!(l.a_start.len(), n + 1, "{name}: a_start length");
    assert_eq!(l.b_start.len(), n + 1, "{name}: b_start length");
    for k in 0..l.len() {
        assert!(l.a[k] < l.b[k], "{name}: pair {k} not a < b");
        if k > 0 {
            assert!(
                (l.a[k - 1], l.b[k - 1]) < (l.a[k], l.b[k]),
                "{name}: pairs not sorted at {k}"
            );
        }
    }
    for i in 0..n {
        for k in l.a_start[i] as usize..l.a_start[i + 1] as usize {
            assert_eq!(l.a[k] as usize, i, "{name}: a_start of {i}");
        }
        for &k in &l.b_pairs[l.b_start[i] as usize..l.b_start[i + 1] as usize] {
            assert_eq!(l.b[k as usize] as usize, i, "{name}: b_pairs of {i}");
        }
    }
    assert_eq!(l.a_start[n] as usize, l.len());
    assert_eq!(l.b_start[n] as usize, l.len());
}

fn ids_unique(keys: &[Key], name: &str) {
    for w in keys.windows(2) {
        assert!(
            (w[0].0, w[0].1) != (w[1].0, w[1].1),
            "{name}: pair ids {} {} listed twice (images {} and {})",
            w[0].0,
            w[0].1,
            w[0].2,
            w[1].2
        );
    }
}

fn report_difference(name: &str, what: &str, got: &[Key], want: &[Key]) -> String {
    let g: std::collections::BTreeSet<_> = got.iter().collect();
    let e: std::collections::BTreeSet<_> = want.iter().collect();
    let missing: Vec<_> = e.difference(&g).take(5).collect();
    let extra: Vec<_> = g.difference(&e).take(5).collect();
    format!(
        "{name}: {what}: list has {} pairs, brute force {}; missing {:?}, extra {:?}",
        got.len(),
        want.len(),
        missing,
        extra
    )
}

fn check_case(case: &Case) {
    let name = case.name;
    let parts = configuration(case);
    let images = brute_images(&case.per);
    let mut w = build(&parts, &case.per, true);
    check_structure(&w, name);

    // 1. Exactly the pairs within the cutoff rule, once each, with the right image.
    let got = list_keys(&w);
    ids_unique(&got, name);
    let want = brute_keys(&w, SKIN, &images);
    ids_unique(&want, name);
    assert!(
        got == want,
        "{}",
        report_difference(name, "after build", &got, &want)
    );
    let n_image_pairs = got.iter().filter(|k| k.2 != 0).count();
    eprintln!(
        "{name}: {} grains, {} pairs ({} through images)",
        w.particles.len(),
        got.len(),
        n_image_pairs
    );
    if !case.per.is_none() {
        assert!(
            n_image_pairs > 20,
            "{name}: only {n_image_pairs} pairs through images"
        );
    }
    // Some pairs must be near the cut (gap in (0, skin)), so the rule is really exercised.
    let touching = brute_keys(&w, 0.0, &images);
    assert!(
        got.len() > touching.len() + 100,
        "{name}: too few near pairs to test the skin"
    );

    // 2. Reorder off: the same pairs by id.
    let w_plain = build(&parts, &case.per, false);
    check_structure(&w_plain, name);
    let plain = list_keys(&w_plain);
    assert!(
        plain == got,
        "{}",
        report_difference(name, "reorder off vs on", &plain, &got)
    );
    // Reordering did happen (else the comparison would be vacuous).
    assert!(
        w.particles
            .id
            .iter()
            .enumerate()
            .any(|(k, &id)| k as u32 != id),
        "{name}: reorder left the order unchanged"
    );

    // 3. Random moves shorter than skin/2: no touching pair missed, no rebuild requested.
    let mut rng = ChaCha8Rng::seed_from_u64(case.seed ^ 0x5eed);
    let before_touch: std::collections::BTreeSet<(u32, u32)> =
        touching.iter().map(|k| (k.0, k.1)).collect();
    let mut first_dir = Vec3::ZERO;
    let first_pos = w.particles.pos[0];
    for (i, x) in w.particles.pos.iter_mut().enumerate() {
        let dir = loop {
            let v = Vec3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            );
            let l2 = v.length_squared();
            if l2 > 1e-6 && l2 <= 1.0 {
                break v / l2.sqrt();
            }
        };
        if i == 0 {
            first_dir = dir;
        }
        *x += dir * (0.4999 * SKIN * rng.random_range(0.9..1.0));
    }
    assert!(
        !w.neighbours.needs_rebuild(&w.particles, &w.walls, 0.0),
        "{name}: moves below skin/2 requested a rebuild"
    );
    let now_touch = brute_keys(&w, 0.0, &images);
    let listed: std::collections::BTreeSet<Key> = got.iter().copied().collect();
    let mut fresh = 0;
    for k in &now_touch {
        assert!(
            listed.contains(k),
            "{name}: pair ids {} {} (image {}) touches after moves below skin/2 but is not listed",
            k.0,
            k.1,
            k.2
        );
        if !before_touch.contains(&(k.0, k.1)) {
            fresh += 1;
        }
    }
    assert!(
        fresh > 10,
        "{name}: only {fresh} pairs came into contact; the move test is too weak"
    );
    // Just past skin/2 a rebuild is due.
    w.particles.pos[0] = first_pos + first_dir * (0.5001 * SKIN);
    assert!(
        w.neighbours.needs_rebuild(&w.particles, &w.walls, 0.0),
        "{name}: a move past skin/2 (twice the move ≥ skin) did not request a rebuild"
    );
}

fn box_case(name: &'static str, axes: [bool; 3], seed: u64) -> Case {
    let lo = Vec3::new(-4e-3, -3e-3, -3e-3);
    let hi = Vec3::new(5e-3, 4e-3, 4e-3);
    let mut per = Periodicity::default();
    for a in 0..3 {
        if axes[a] {
            per.axes[a] = Some((lo[a], hi[a]));
        }
    }
    Case {
        name,
        per,
        region: Region::Box(lo, hi),
        n: 3000,
        seed,
    }
}

fn sector_case(name: &'static str, count: u32, z_periodic: bool, origin: Vec3, seed: u64) -> Case {
    let z = (0.0, 7e-3);
    let mut per = Periodicity {
        axes: [None; 3],
        sector: Some(Sector::new(origin, Vec3::Z, count)),
    };
    if z_periodic {
        per.axes[2] = Some((origin.z + z.0, origin.z + z.1));
    }
    let a = TAU / count as f64;
    // About 3000 grains per sector at the same density whatever k.
    let n = (3000.0 * a / (TAU / 4.0)) as usize;
    Case {
        name,
        per,
        region: Region::Wedge {
            rho: (10e-3, 16e-3),
            z,
        },
        n,
        seed,
    }
}

#[test]
fn open_box_matches_brute_force() {
    check_case(&box_case("open", [false; 3], 1));
}

#[test]
fn periodic_x_matches_brute_force() {
    check_case(&box_case("periodic x", [true, false, false], 2));
}

#[test]
fn periodic_xy_matches_brute_force() {
    check_case(&box_case("periodic xy", [true, true, false], 3));
}

#[test]
fn periodic_xz_matches_brute_force() {
    check_case(&box_case("periodic xz", [true, false, true], 4));
}

#[test]
fn periodic_xyz_matches_brute_force() {
    check_case(&box_case("periodic xyz", [true, true, true], 5));
}

#[test]
fn sector_4_matches_brute_force() {
    check_case(&sector_case("sector 4", 4, false, Vec3::ZERO, 6));
}

#[test]
fn sector_4_periodic_z_matches_brute_force() {
    check_case(&sector_case("sector 4 + z", 4, true, Vec3::ZERO, 7));
}

#[test]
fn sector_6_matches_brute_force() {
    check_case(&sector_case("sector 6", 6, false, Vec3::ZERO, 8));
}

#[test]
fn sector_6_off_origin_periodic_z_matches_brute_force() {
    check_case(&sector_case(
        "sector 6 off-origin + z",
        6,
        true,
        Vec3::new(3e-3, -2e-3, 1e-3),
        9,
    ));
}

/// History as a function of the pair's geometry that transforms like the engine's stored
/// vectors: in the frame of `a`, with n the unit normal from a to b's image,
/// h = c1 (n × ẑ) ± c2 (n × (n × ẑ)), + when a is the lower id. Rotating both particles
/// about the sector axis ẑ rotates h with them; swapping a and b (n → −n in the other
/// frame) must flip h, which the sign on the even c2 term checks.
fn covariant_history(
    n: Vec3,
    axis: Vec3,
    c: (f64, f64, f64, f64),
    a_is_low: bool,
) -> ContactHistory {
    let t1 = n.cross(axis);
    let t2 = n.cross(t1);
    let s = if a_is_low { 1.0 } else { -1.0 };
    ContactHistory {
        tangential: t1 * c.0 + t2 * (s * c.1),
        rolling: t1 * c.2 + t2 * (s * c.3),
    }
}

fn pair_coefficients(lo: u32, hi: u32) -> (f64, f64, f64, f64) {
    let h = (lo as f64 * 7919.0 + hi as f64 * 104729.0).sin();
    (
        1e-6 * (1.0 + h),
        2e-6 * (1.5 - h),
        3e-9 * (2.0 + h),
        1e-9 * (1.0 - 0.5 * h),
    )
}

fn normal_of(w: &World, k: usize) -> Vec3 {
    let l = &w.neighbours.pairs;
    let (a, b) = (l.a[k] as usize, l.b[k] as usize);
    let im = &w.neighbours.images.images[l.img[k] as usize];
    (im.apply_point(w.particles.pos[b]) - w.particles.pos[a]).normalize()
}

fn check_history_carry(case: &Case) {
    let name = case.name;
    let parts = configuration(case);
    let mut w = build(&parts, &case.per, true);
    let axis = case.per.sector.map_or(Vec3::Z, |s| s.axis);
    // Move every grain (below skin/2) with a drift that pushes many across faces and seams.
    let mut rng = ChaCha8Rng::seed_from_u64(case.seed ^ 0xc0ffee);
    for i in 0..w.particles.len() {
        let x = w.particles.pos[i];
        let drift = match case.per.sector {
            Some(s) => s.axis.cross(x - s.origin).normalize() * 0.45 * SKIN,
            None => Vec3::new(0.3, -0.25, 0.2) * SKIN,
        };
        let jitter = Vec3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        ) * (0.1 * SKIN);
        w.particles.pos[i] = x + drift + jitter;
    }
    // Stamp a covariant history on every listed pair.
    let n_pairs = w.neighbours.pairs.len();
    for k in 0..n_pairs {
        let l = &w.neighbours.pairs;
        let (ia, ib) = (l.a[k] as usize, l.b[k] as usize);
        let (ida, idb) = (w.particles.id[ia], w.particles.id[ib]);
        let c = pair_coefficients(ida.min(idb), ida.max(idb));
        let h = covariant_history(normal_of(&w, k), axis, c, ida < idb);
        w.neighbours.pairs.hist[k] = h;
    }
    // Which grains will be wrapped by the rebuild.
    let wrapped: std::collections::BTreeSet<u32> = (0..w.particles.len())
        .filter(|&i| {
            let (_, cell, turn) = w.periodicity.wrap(w.particles.pos[i]);
            turn != 0 || cell != [0; 3]
        })
        .map(|i| w.particles.id[i])
        .collect();
    assert!(
        wrapped.len() > 10,
        "{name}: only {} grains cross a face or seam",
        wrapped.len()
    );
    let order_before = w.particles.id.clone();
    let old_a_is_low: BTreeMap<(u32, u32), bool> = {
        let l = &w.neighbours.pairs;
        let id = &w.particles.id;
        (0..l.len())
            .map(|k| {
                let (ida, idb) = (id[l.a[k] as usize], id[l.b[k] as usize]);
                ((ida.min(idb), ida.max(idb)), ida < idb)
            })
            .collect()
    };
    let per = w.periodicity.clone();
    let report = w
        .neighbours
        .rebuild(
            &mut w.particles,
            &mut w.wall_state,
            &[],
            &per,
            &w.walls,
            &w.poses,
            0.0,
        )
        .unwrap();
    assert!(
        w.particles.id != order_before,
        "{name}: rebuild did not reorder"
    );
    // Every pair that persisted carries its history, transformed.
    let mut checked = 0;
    let mut checked_wrapped = 0;
    let mut checked_flipped = 0;
    for k in 0..w.neighbours.pairs.len() {
        let l = &w.neighbours.pairs;
        let (ia, ib) = (l.a[k] as usize, l.b[k] as usize);
        let (ida, idb) = (w.particles.id[ia], w.particles.id[ib]);
        let h = l.hist[k];
        if h.is_zero() {
            continue; // a pair new to the list
        }
        let c = pair_coefficients(ida.min(idb), ida.max(idb));
        let want = covariant_history(normal_of(&w, k), axis, c, ida < idb);
        let tol = 1e-9 * want.tangential.length().max(1e-12);
        assert!(
            (h.tangential - want.tangential).length() < tol,
            "{name}: tangential history of ids {ida} {idb} is {:?}, expected {:?}",
            h.tangential,
            want.tangential
        );
        let tol = 1e-9 * want.rolling.length().max(1e-15);
        assert!(
            (h.rolling - want.rolling).length() < tol,
            "{name}: rolling history of ids {ida} {idb} is {:?}, expected {:?}",
            h.rolling,
            want.rolling
        );
        checked += 1;
        if wrapped.contains(&ida) || wrapped.contains(&idb) {
            checked_wrapped += 1;
        }
        if old_a_is_low.get(&(ida.min(idb), ida.max(idb))) != Some(&(ida < idb)) {
            checked_flipped += 1;
        }
    }
    assert_eq!(checked, report.carried, "{name}: carried count");
    assert!(
        checked > n_pairs / 2,
        "{name}: only {checked} of {n_pairs} histories carried"
    );
    assert!(
        checked_wrapped > 20,
        "{name}: only {checked_wrapped} carried pairs had a wrapped grain"
    );
    assert!(
        checked_flipped > 20,
        "{name}: only {checked_flipped} carried pairs changed orientation"
    );
}

#[test]
fn history_survives_wrap_and_reorder_periodic_xyz() {
    check_history_carry(&box_case("history xyz", [true, true, true], 11));
}

#[test]
fn history_survives_wrap_and_reorder_sector_4_periodic_z() {
    check_history_carry(&sector_case(
        "history sector 4 + z",
        4,
        true,
        Vec3::ZERO,
        12,
    ));
}

#[test]
fn history_survives_wrap_and_reorder_sector_6_off_origin() {
    check_history_carry(&sector_case(
        "history sector 6 off-origin",
        6,
        false,
        Vec3::new(-2e-3, 1e-3, 0.0),
        13,
    ));
}

/// `reorder_every`: in a fast dilute gas the particle order changes at a rebuild only when
/// the rebuilds before it are a multiple of K (the first one always reorders); with K = 1
/// nearly every rebuild reorders, with a K beyond the run none after the first does.
#[test]
fn reorder_only_at_every_k_th_rebuild() {
    for k in [1u32, 3, 1_000_000] {
        let mut w = sealdem_sim::scene::bench::dilute_gas(2000, 5);
        w.neighbours.reorder_every = k;
        w.prepare().unwrap();
        let mut last = w.particles.id.clone();
        let mut builds = w.neighbours.builds;
        let (mut rebuilds, mut reorders) = (0, 0);
        for _ in 0..400 {
            w.step().unwrap();
            if w.neighbours.builds == builds {
                continue;
            }
            assert_eq!(
                w.neighbours.builds,
                builds + 1,
                "K={k}: two rebuilds in a step"
            );
            rebuilds += 1;
            if w.particles.id != last {
                assert_eq!(builds % k as u64, 0, "K={k}: reordered at rebuild {builds}");
                reorders += 1;
            }
            last = w.particles.id.clone();
            builds = w.neighbours.builds;
        }
        assert!(rebuilds >= 20, "K={k}: only {rebuilds} rebuilds");
        match k {
            1 => assert!(reorders * 2 > rebuilds, "K=1: {reorders} of {rebuilds}"),
            3 => assert!(reorders >= rebuilds / 6, "K=3: {reorders} of {rebuilds}"),
            _ => assert_eq!(reorders, 0, "K={k}"),
        }
    }
}

/// Where nearly every listed pair touches (the lattice bench bed, packed to 0.9995 d), the
/// active pairs would be a copy of the list: it is not made, and the full list is used
/// until the next rebuild. With gaps between the grains it is made.
#[test]
fn active_pairs_are_not_copied_where_every_pair_touches() {
    let mut w = sealdem_sim::scene::bench::lattice_bed(2000);
    w.run_steps(3).unwrap();
    let a = &w.neighbours.active;
    assert!(
        !a.valid && a.list.is_empty() && a.idx.is_empty(),
        "the lattice bed's {} pairs were copied into {} active ones",
        w.neighbours.pairs.len(),
        a.list.len()
    );
    assert!(w.pair_contacts as f64 > 0.9 * w.neighbours.pairs.len() as f64);
    // The same bed with every grain 2 % smaller: the gaps (2 % of a diameter, a fifth of
    // the skin, twice the least margin) keep the pairs in the list and out of the active
    // pairs.
    let mut w = sealdem_sim::scene::bench::lattice_bed(2000);
    for r in w.particles.radius.iter_mut() {
        *r *= 0.98;
    }
    w.run_steps(3).unwrap();
    let a = &w.neighbours.active;
    assert!(a.valid, "the active pairs were not used");
    assert!(
        (a.list.len() as f64) < 0.1 * w.neighbours.pairs.len() as f64,
        "{} of {} pairs active with every gap at a fifth of the skin",
        a.list.len(),
        w.neighbours.pairs.len()
    );
}
