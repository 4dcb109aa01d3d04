//! Normal impacts: Chung & Ooi tests 1–3, the restitution sweep with both normal-force
//! clipping choices, and the convergence of tests 1 and 3 with the time step.

use super::setup::{
    Hertz, Impact, Sphere, e_star, impact_settings, interaction, mat, pair_overlap, pair_world,
    plane_overlap, plane_world, rigid_wall, run_impact,
};
use super::{Curve, Report, Row, Series, sweep};
use crate::contact::NormalClip;
use crate::material::Material;
use crate::math::Vec3;

/// Time step of the impact benchmarks, as a fraction of the Rayleigh step: there the
/// references are converged (physics.md §6).
pub const DT_FRACTION: f64 = 0.01;

/// Steps of free flight before the first touch.
const APPROACH_STEPS: f64 = 3.0;

/// Outcome of one head-on impact.
struct HeadOn {
    imp: Impact,
    hertz: Hertz,
    /// Rebound speed over impact speed.
    restitution: f64,
}

/// Test 1: two identical spheres of radius `r`, each at speed `v` towards the other.
fn two_spheres(m: &Material, r: f64, v: f64, frac: f64, samples: bool) -> Result<HeadOn, String> {
    let dt = frac * m.rayleigh_dt(r);
    let gap = APPROACH_STEPS * dt * 2.0 * v;
    let a = Sphere::new(m, r, Vec3::new(-r - 0.5 * gap, 0.0, 0.0)).moving(Vec3::X * v, Vec3::ZERO);
    let b = Sphere::new(m, r, Vec3::new(r + 0.5 * gap, 0.0, 0.0)).moving(-Vec3::X * v, Vec3::ZERO);
    let hertz = Hertz::new(e_star(m, m), r / 2.0, a.mass() / 2.0, 2.0 * v);
    let mut w = pair_world(
        &a,
        &b,
        interaction(1.0, 0.35),
        impact_settings(dt, NormalClip::AllowAttractive),
    );
    let max_steps = (20.0 * hertz.t_c / dt) as u64 + 100;
    let imp = run_impact(&mut w, 0, pair_overlap(r, r), max_steps, samples)?;
    let i0 = super::idx(&w, 0);
    let i1 = super::idx(&w, 1);
    let restitution = (w.particles.vel[i1].x - w.particles.vel[i0].x) / (2.0 * v);
    Ok(HeadOn {
        imp,
        hertz,
        restitution,
    })
}

/// Tests 2 and 3: a sphere of radius `r` onto the rigid plane at speed `v`.
fn sphere_on_plane(
    m: &Material,
    r: f64,
    v: f64,
    e: f64,
    frac: f64,
    clip: NormalClip,
    samples: bool,
) -> Result<HeadOn, String> {
    let dt = frac * m.rayleigh_dt(r);
    let s = Sphere::new(m, r, Vec3::new(0.0, 0.0, r + APPROACH_STEPS * dt * v))
        .moving(-Vec3::Z * v, Vec3::ZERO);
    let hertz = Hertz::new(e_star(m, &rigid_wall()), r, s.mass(), v);
    let mut w = plane_world(&s, interaction(e, 0.0), impact_settings(dt, clip));
    let max_steps = (20.0 * hertz.t_c / dt) as u64 + 100;
    let imp = run_impact(&mut w, 0, plane_overlap(0, r), max_steps, samples)?;
    let restitution = w.particles.vel[super::idx(&w, 0)].z / v;
    Ok(HeadOn {
        imp,
        hertz,
        restitution,
    })
}

/// Rows δ_max, F_max, t_c and the rebound ratio of an elastic impact.
fn elastic_rows(rep: &mut Report, prefix: &str, res: &Result<HeadOn, String>) {
    let names = ["delta_max", "f_max", "t_c", "restitution"];
    match res {
        Ok(h) => {
            rep.rows.push(Row::check(
                format!("{prefix}.delta_max"),
                h.imp.max_overlap,
                h.hertz.delta_max,
                0.01,
                "m",
                "Hertz: (15 m* v² / (16 E* √R*))^(2/5)",
            ));
            rep.rows.push(Row::check(
                format!("{prefix}.f_max"),
                h.imp.max_force,
                h.hertz.f_max,
                0.01,
                "N",
                "Hertz: (4/3) E* √R* δ_max^(3/2)",
            ));
            rep.rows.push(Row::check(
                format!("{prefix}.t_c"),
                h.imp.duration(),
                h.hertz.t_c,
                0.01,
                "s",
                "Hertz: 2.8683 (m*² / (R* E*² v))^(1/5)",
            ));
            rep.rows.push(Row::check(
                format!("{prefix}.restitution"),
                h.restitution,
                1.0,
                0.01,
                "",
                "elastic: rebound speed equals impact speed",
            ));
        }
        Err(e) => {
            for n in names {
                rep.rows
                    .push(Row::failed(format!("{prefix}.{n}"), 0.01, e.clone()));
            }
        }
    }
}

/// Normalised force–overlap samples of an impact (about `n` of them).
fn force_overlap_points(label: &str, h: &HeadOn, n: usize) -> Series {
    let every = (h.imp.samples.len() / n).max(1);
    let (x, y): (Vec<f64>, Vec<f64>) = h
        .imp
        .samples
        .iter()
        .step_by(every)
        .map(|&(d, f)| (d / h.hertz.delta_max, f / h.hertz.f_max))
        .unzip();
    Series::points(label, x, y)
}

fn hertz_line() -> Series {
    Series::function("Hertz: F/F_max = (δ/δ_max)^1.5", 0.0, 1.0, 101, |x| {
        x.powf(1.5)
    })
}

/// Test 1: elastic head-on impact of two identical spheres (glass, limestone).
pub fn test1() -> Report {
    let mut rep = Report::default();
    let mats = [mat::glass(), mat::limestone()];
    let res = sweep(mats.len(), |k| {
        two_spheres(&mats[k], 0.01, 10.0, DT_FRACTION, true)
    });
    let mut series = vec![hertz_line()];
    for (m, r) in mats.iter().zip(&res) {
        elastic_rows(&mut rep, &format!("chung_ooi_1.{}", m.name), r);
        if let Ok(h) = r {
            series.push(force_overlap_points(
                &format!("{} (loading and unloading)", m.name),
                h,
                60,
            ));
        }
    }
    rep.curves.push(Curve::new(
        "chung_ooi_1",
        "Chung & Ooi test 1: two spheres head-on, ±10 m/s, elastic",
        "overlap δ / δ_max (Hertz)",
        "contact force F / F_max (Hertz)",
        series,
    ));
    rep
}

/// Test 2: elastic normal impact of a sphere on a rigid plane (Al alloy, Mg alloy).
pub fn test2() -> Report {
    let mut rep = Report::default();
    let mats = [mat::al_alloy_t2(), mat::mg_alloy()];
    let res = sweep(mats.len(), |k| {
        sphere_on_plane(
            &mats[k],
            0.1,
            0.2,
            1.0,
            DT_FRACTION,
            NormalClip::AllowAttractive,
            true,
        )
    });
    let mut series = vec![hertz_line()];
    for (m, r) in mats.iter().zip(&res) {
        elastic_rows(&mut rep, &format!("chung_ooi_2.{}", m.name), r);
        if let Ok(h) = r {
            series.push(force_overlap_points(
                &format!("{} (loading and unloading)", m.name),
                h,
                60,
            ));
        }
    }
    rep.curves.push(Curve::new(
        "chung_ooi_2",
        "Chung & Ooi test 2: sphere on a rigid plane, 0.2 m/s, elastic",
        "overlap δ / δ_max (Hertz)",
        "contact force F / F_max (Hertz)",
        series,
    ));
    rep
}

/// Test 3: damped normal impact on a rigid plane, restitution 0.2 … 1.0 (Al oxide, cast iron).
pub fn test3() -> Report {
    let mut rep = Report::default();
    let mats = [mat::al_oxide(), mat::cast_iron()];
    let es = [0.2, 0.4, 0.6, 0.8, 1.0];
    let n = mats.len() * es.len();
    let res = sweep(n, |k| {
        sphere_on_plane(
            &mats[k / es.len()],
            2.5e-3,
            3.9,
            es[k % es.len()],
            DT_FRACTION,
            NormalClip::AllowAttractive,
            false,
        )
    });
    let mut series = vec![Series::function("measured = input", 0.0, 1.0, 2, |x| x)];
    for (mi, m) in mats.iter().enumerate() {
        let mut xs = Vec::new();
        let mut ys = Vec::new();
        for (ei, &e) in es.iter().enumerate() {
            let name = format!("chung_ooi_3.{}.e_{e:.1}", m.name);
            match &res[mi * es.len() + ei] {
                Ok(h) => {
                    rep.rows.push(Row::check(name, h.restitution, e, 0.01, "", "rebound / impact speed equals the input e (attractive normal force allowed)"));
                    xs.push(e);
                    ys.push(h.restitution);
                }
                Err(err) => rep.rows.push(Row::failed(name, 0.01, err.clone())),
            }
        }
        series.push(Series::points(&m.name, xs, ys));
    }
    rep.curves.push(Curve::new(
        "chung_ooi_3",
        "Chung & Ooi test 3: restitution on a rigid plane, 3.9 m/s",
        "input coefficient of restitution e",
        "measured rebound / impact speed",
        series,
    ));
    rep
}

/// Restitution 0.1 … 0.9 with the engine's default (attractive normal force allowed) and
/// with the normal force clipped at zero, which raises the measured value.
pub fn restitution_clipping() -> Report {
    let mut rep = Report::default();
    let m = mat::al_oxide();
    let es: Vec<f64> = (1..=9).map(|k| k as f64 / 10.0).collect();
    let clips = [NormalClip::AllowAttractive, NormalClip::ClipAtZero];
    let n = es.len() * clips.len();
    let res = sweep(n, |k| {
        sphere_on_plane(
            &m,
            2.5e-3,
            3.9,
            es[k % es.len()],
            DT_FRACTION,
            clips[k / es.len()],
            false,
        )
    });
    let mut series = vec![Series::function("measured = input", 0.0, 1.0, 2, |x| x)];
    for (ci, clip) in clips.iter().enumerate() {
        let tag = match clip {
            NormalClip::AllowAttractive => "allow_attractive",
            NormalClip::ClipAtZero => "clip_at_zero",
        };
        let mut xs = Vec::new();
        let mut ys = Vec::new();
        for (ei, &e) in es.iter().enumerate() {
            let name = format!("restitution_clipping.{tag}.e_{e:.1}");
            match (&res[ci * es.len() + ei], clip) {
                (Ok(h), NormalClip::AllowAttractive) => {
                    rep.rows.push(Row::check(name, h.restitution, e, 0.01, "", "engine default: the total normal force may turn attractive at the end of the contact"));
                    xs.push(e);
                    ys.push(h.restitution);
                }
                (Ok(h), NormalClip::ClipAtZero) => {
                    rep.rows.push(Row::info(
                        name,
                        h.restitution,
                        e,
                        "",
                        "F_n clipped at zero: restitution raised above the input (no closed form)",
                    ));
                    xs.push(e);
                    ys.push(h.restitution);
                }
                (Err(err), NormalClip::AllowAttractive) => {
                    rep.rows.push(Row::failed(name, 0.01, err.clone()))
                }
                (Err(err), NormalClip::ClipAtZero) => {
                    rep.rows.push(Row::failed(name, f64::NAN, err.clone()))
                }
            }
        }
        let label = match clip {
            NormalClip::AllowAttractive => "attractive F_n allowed (engine default)",
            NormalClip::ClipAtZero => "F_n clipped at zero",
        };
        series.push(Series::points(label, xs, ys));
    }
    rep.curves.push(Curve::new(
        "restitution_clipping",
        "Restitution of Al oxide on a rigid plane, 3.9 m/s: normal-force clipping",
        "input coefficient of restitution e",
        "measured rebound / impact speed",
        series,
    ));
    rep
}

/// Errors of tests 1 (glass) and 3 (Al oxide, e = 0.5) against dt as a fraction of the
/// Rayleigh step.
pub fn dt_convergence() -> Report {
    let mut rep = Report::default();
    let fracs = [0.01, 0.02, 0.05, 0.1, 0.2, 0.4];
    let glass = mat::glass();
    let oxide = mat::al_oxide();
    let res = sweep(2 * fracs.len(), |k| {
        let f = fracs[k % fracs.len()];
        if k < fracs.len() {
            two_spheres(&glass, 0.01, 10.0, f, false)
        } else {
            sphere_on_plane(
                &oxide,
                2.5e-3,
                3.9,
                0.5,
                f,
                NormalClip::AllowAttractive,
                false,
            )
        }
    });
    let labels = [
        "test 1 glass: δ_max",
        "test 1 glass: F_max",
        "test 1 glass: t_c",
        "test 3 Al oxide: e (input 0.5)",
    ];
    let keys = [
        "chung_ooi_1.glass.delta_max",
        "chung_ooi_1.glass.f_max",
        "chung_ooi_1.glass.t_c",
        "chung_ooi_3.al_oxide.e_0.5",
    ];
    let units = ["m", "N", "s", ""];
    let mut xs: Vec<Vec<f64>> = vec![Vec::new(); 4];
    let mut ys: Vec<Vec<f64>> = vec![Vec::new(); 4];
    // The cost of each point: the steps the contact took (its duration over dt), what a
    // simulation pays per collision for that accuracy.
    let mut costs: Vec<Vec<f64>> = vec![Vec::new(); 4];
    for (fi, &f) in fracs.iter().enumerate() {
        let pct = 100.0 * f;
        let steps = |q: usize, h: &HeadOn| {
            let dt = if q < 3 {
                f * glass.rayleigh_dt(0.01)
            } else {
                f * oxide.rayleigh_dt(2.5e-3)
            };
            h.imp.duration() / dt
        };
        let mut push = |q: usize, measured: f64, reference: f64, cost: f64| {
            let name = format!("dt_convergence.{}.dt_{pct:.0}pct", keys[q]);
            let row = Row::info(
                name,
                measured,
                reference,
                units[q],
                format!("dt = {pct:.0} % of the Rayleigh step"),
            );
            let err = row.error();
            if err.is_finite() {
                xs[q].push(pct);
                ys[q].push((100.0 * err).max(1e-6));
                costs[q].push(cost);
            }
            row
        };
        match &res[fi] {
            Ok(h) => {
                let c = steps(0, h);
                rep.rows
                    .push(push(0, h.imp.max_overlap, h.hertz.delta_max, c));
                rep.rows.push(push(1, h.imp.max_force, h.hertz.f_max, c));
                rep.rows.push(push(2, h.imp.duration(), h.hertz.t_c, c));
            }
            Err(e) => {
                for key in &keys[..3] {
                    rep.rows.push(Row::failed(
                        format!("dt_convergence.{key}.dt_{pct:.0}pct"),
                        f64::NAN,
                        e.clone(),
                    ));
                }
            }
        }
        match &res[fracs.len() + fi] {
            Ok(h) => {
                let c = steps(3, h);
                rep.rows.push(push(3, h.restitution, 0.5, c))
            }
            Err(e) => rep.rows.push(Row::failed(
                format!("dt_convergence.{}.dt_{pct:.0}pct", keys[3]),
                f64::NAN,
                e.clone(),
            )),
        }
    }
    let series = (0..4)
        .map(|q| Series::points(labels[q], xs[q].clone(), ys[q].clone()))
        .collect();
    rep.curves.push(
        Curve::new(
            "dt_convergence",
            "Impact benchmarks: error against time step",
            "time step dt, % of the Rayleigh step",
            "relative error, % (floored at 1e-6 %)",
            series,
        )
        .log_log(),
    );
    let series = (0..4)
        .map(|q| Series::points(labels[q], costs[q].clone(), ys[q].clone()))
        .collect();
    rep.curves.push(
        Curve::new(
            "dt_convergence_cost",
            "Impact benchmarks: error against cost (steps per contact) as dt grows",
            "steps the contact takes (its duration / dt)",
            "relative error, % (floored at 1e-6 %)",
            series,
        )
        .log_log(),
    );
    rep
}
