//! The verification suite: Chung & Ooi (2011) tests 1–8, restitution and clipping, rolling
//! resistance, inclines, energy conservation and resting piles, and the time-step
//! convergence of the impact tests. Each case builds a [`World`], runs it and returns rows
//! (measured against a closed form, with a tolerance) and curves (for charts). Pure
//! computation: printing and plotting are the caller's.
//!
//! Conventions for every row: the error is |measured − reference| / scale, where the scale
//! is |reference| (a relative error) unless the row says otherwise: quantities that are
//! already ratios to an incident value and pass through zero (Chung & Ooi's β) use scale 1,
//! i.e. the error relative to that incident value; where the reference is zero the measured
//! quantity is normalised (its note says by what) and the scale is 1. A NaN tolerance marks
//! a row that is only printed (regimes without a closed form, shown beside their
//! rigid-body limit).

mod energy;
mod impact;
mod oblique;
mod rolling;
mod setup;
pub mod stability;

use crate::World;

pub use setup::{Sphere, pair_world, plane_world, rigid_wall};

/// One check: a measured value beside its reference.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Row {
    pub name: String,
    pub measured: f64,
    pub reference: f64,
    /// Tolerance on [`Row::error`], or NaN for rows that are only printed.
    pub tolerance: f64,
    pub unit: String,
    pub pass: bool,
    pub note: String,
    /// The error is |measured − reference| / scale; scale = |reference| (or 1 when the
    /// reference is 0) unless set otherwise.
    pub scale: f64,
}

impl Row {
    /// A checked row: passes when [`Row::error`] is within `tolerance`.
    pub fn check(
        name: impl Into<String>,
        measured: f64,
        reference: f64,
        tolerance: f64,
        unit: &str,
        note: impl Into<String>,
    ) -> Row {
        let mut r = Row {
            name: name.into(),
            measured,
            reference,
            tolerance,
            unit: unit.to_string(),
            pass: false,
            note: note.into(),
            scale: if reference == 0.0 {
                1.0
            } else {
                reference.abs()
            },
        };
        r.pass = r.error() <= tolerance;
        r
    }

    /// The same row with the error measured on another scale (see the module docs).
    pub fn with_scale(mut self, scale: f64) -> Row {
        self.scale = scale;
        self.pass = if self.is_checked() {
            self.error() <= self.tolerance
        } else {
            self.pass
        };
        self
    }

    /// A row that is only printed (NaN tolerance, always passes).
    pub fn info(
        name: impl Into<String>,
        measured: f64,
        reference: f64,
        unit: &str,
        note: impl Into<String>,
    ) -> Row {
        Row {
            name: name.into(),
            measured,
            reference,
            tolerance: f64::NAN,
            unit: unit.to_string(),
            pass: measured.is_finite() || reference.is_nan(),
            note: note.into(),
            scale: if reference == 0.0 || !reference.is_finite() {
                1.0
            } else {
                reference.abs()
            },
        }
    }

    /// A row for a case that could not be run (fails when it was meant to be checked).
    pub fn failed(name: impl Into<String>, tolerance: f64, message: impl Into<String>) -> Row {
        Row {
            name: name.into(),
            measured: f64::NAN,
            reference: f64::NAN,
            tolerance,
            unit: String::new(),
            pass: tolerance.is_nan(),
            note: message.into(),
            scale: 1.0,
        }
    }

    /// |measured − reference| / scale (NaN if unmeasured).
    pub fn error(&self) -> f64 {
        (self.measured - self.reference).abs() / self.scale
    }

    /// True for rows with a finite tolerance.
    pub fn is_checked(&self) -> bool {
        self.tolerance.is_finite()
    }
}

/// How a series is drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Style {
    /// A closed-form reference: a line.
    Line,
    /// Measured values: markers.
    Points,
}

/// One series of a chart.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Series {
    pub label: String,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub style: Style,
}

impl Series {
    pub fn line(label: impl Into<String>, x: Vec<f64>, y: Vec<f64>) -> Series {
        Series {
            label: label.into(),
            x,
            y,
            style: Style::Line,
        }
    }
    pub fn points(label: impl Into<String>, x: Vec<f64>, y: Vec<f64>) -> Series {
        Series {
            label: label.into(),
            x,
            y,
            style: Style::Points,
        }
    }
    /// A line through `f` sampled at `n` points of [a, b].
    pub fn function(
        label: impl Into<String>,
        a: f64,
        b: f64,
        n: usize,
        f: impl Fn(f64) -> f64,
    ) -> Series {
        let x: Vec<f64> = (0..n)
            .map(|k| a + (b - a) * k as f64 / (n - 1).max(1) as f64)
            .collect();
        let y = x.iter().map(|&x| f(x)).collect();
        Series::line(label, x, y)
    }
}

/// A chart: reference curves as lines, measurements as points.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Curve {
    /// File stem (`<name>.csv`, `<name>.svg`).
    pub name: String,
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub series: Vec<Series>,
    /// Logarithmic axes (values ≤ 0 are not drawn on a log axis).
    pub log_x: bool,
    pub log_y: bool,
}

impl Curve {
    pub fn new(
        name: &str,
        title: &str,
        x_label: &str,
        y_label: &str,
        series: Vec<Series>,
    ) -> Curve {
        Curve {
            name: name.to_string(),
            title: title.to_string(),
            x_label: x_label.to_string(),
            y_label: y_label.to_string(),
            series,
            log_x: false,
            log_y: false,
        }
    }
    pub fn log_log(mut self) -> Curve {
        self.log_x = true;
        self.log_y = true;
        self
    }
}

/// Everything one run of the suite produced.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct Report {
    pub rows: Vec<Row>,
    pub curves: Vec<Curve>,
}

impl Report {
    /// True when every checked row passes.
    pub fn all_pass(&self) -> bool {
        self.rows.iter().all(|r| r.pass)
    }
    pub fn failures(&self) -> impl Iterator<Item = &Row> {
        self.rows.iter().filter(|r| !r.pass)
    }
    fn extend(&mut self, other: Report) {
        self.rows.extend(other.rows);
        self.curves.extend(other.curves);
    }
}

type CaseFn = fn() -> Report;

/// The cases, in the order they are run and printed.
const CASES: &[(&str, CaseFn)] = &[
    ("chung_ooi_1", impact::test1),
    ("chung_ooi_2", impact::test2),
    ("chung_ooi_3", impact::test3),
    ("restitution_clipping", impact::restitution_clipping),
    ("chung_ooi_4", oblique::test4),
    ("chung_ooi_5", oblique::test5),
    ("chung_ooi_6", oblique::test6),
    ("chung_ooi_7", oblique::test7),
    ("chung_ooi_8", oblique::test8),
    ("rolling_deceleration", rolling::deceleration),
    ("incline", rolling::incline),
    (
        "rolling_friction_incline",
        rolling::rolling_friction_incline,
    ),
    ("energy_gas", energy::elastic_gas),
    ("resting_pile", energy::resting_pile),
    ("dt_convergence", impact::dt_convergence),
];

/// Names of all cases.
pub fn case_names() -> Vec<&'static str> {
    CASES.iter().map(|c| c.0).collect()
}

/// Runs the cases whose name contains `filter` (all when `None`). A filter that names a
/// row (it starts with a case name, e.g. `chung_ooi_4.al_oxide`) runs that case and keeps
/// the rows whose name contains it. Cases run in parallel; the order of the report is fixed.
pub fn run_all(filter: Option<&str>) -> Report {
    let selected: Vec<(&str, CaseFn, bool)> = CASES
        .iter()
        .filter_map(|&(name, f)| match filter {
            None => Some((name, f, false)),
            Some(s) if name.contains(s) => Some((name, f, false)),
            Some(s) if s.starts_with(name) => Some((name, f, true)),
            _ => None,
        })
        .collect();
    let parts = crate::par::map_ranges(selected.len(), 1, |c, _| {
        let (_, f, narrow) = selected[c];
        let mut rep = f();
        if narrow {
            let s = filter.unwrap_or("");
            rep.rows.retain(|r| r.name.contains(s));
            rep.curves
                .retain(|c| c.name.contains(s) || s.starts_with(&c.name));
        }
        rep
    });
    let mut out = Report::default();
    for p in parts {
        out.extend(p);
    }
    out
}

/// Runs `n` independent sweep points in parallel, results in order.
pub(crate) fn sweep<T: Send>(n: usize, f: impl Fn(usize) -> T + Sync + Send) -> Vec<T> {
    crate::par::map_ranges(n, 1, |k, _| f(k))
}

/// Index of the particle with stable id `id`.
pub(crate) fn idx(w: &World, id: u32) -> usize {
    w.particles
        .index_of(id)
        .expect("verification particles are never removed")
}

/// Least-squares slope of y against x.
pub(crate) fn slope(x: &[f64], y: &[f64]) -> f64 {
    let n = x.len() as f64;
    let mx = x.iter().sum::<f64>() / n;
    let my = y.iter().sum::<f64>() / n;
    let mut sxy = 0.0;
    let mut sxx = 0.0;
    for (a, b) in x.iter().zip(y) {
        sxy += (a - mx) * (b - my);
        sxx += (a - mx) * (a - mx);
    }
    sxy / sxx
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zero_reference_bounds_the_measured_value() {
        assert!(Row::check("a", 0.004, 0.0, 0.01, "", "").pass);
        assert!(!Row::check("a", -0.02, 0.0, 0.01, "", "").pass);
        assert!(Row::check("b", 1.009, 1.0, 0.01, "", "").pass);
        assert!(!Row::check("b", f64::NAN, 1.0, 0.01, "", "").pass);
        assert!(!Row::failed("c", 0.01, "boom").pass);
    }

    #[test]
    fn case_names_are_unique() {
        let mut n = case_names();
        n.sort();
        n.dedup();
        assert_eq!(n.len(), CASES.len());
    }

    #[test]
    fn slope_of_a_line() {
        let x = [0.0, 1.0, 2.0, 3.0];
        let y = [1.0, 3.0, 5.0, 7.0];
        assert!((slope(&x, &y) - 2.0).abs() < 1e-12);
    }
}
