//! SVG charts of curves (validation, benchmarks) and their CSV form. Reference curves are
//! drawn as lines, measurements as markers; the legend sits below the plot so it never hides
//! data. Text is emitted as SVG `<text>` (no fonts needed to write the file).

use std::fmt::Write as _;

use anyhow::{Result, anyhow};
use plotters::coord::Shift;
use plotters::coord::ranged1d::{AsRangedCoord, Ranged, ValueFormatter};
use plotters::prelude::*;
use sealdem_sim::verify::{Curve, Style};

const WIDTH: u32 = 820;
const PLOT_HEIGHT: u32 = 540;
const LEGEND_ROW: u32 = 22;
const FONT: &str = "sans-serif";

/// Colours of measured series (markers) and of reference lines.
const POINT_COLOURS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
];
const LINE_COLOURS: [RGBColor; 4] = [
    RGBColor(0, 0, 0),
    RGBColor(110, 110, 110),
    RGBColor(170, 60, 0),
    RGBColor(0, 90, 140),
];

/// How one series is drawn: its colour and, for markers, the shape (0 circle, 1 triangle,
/// 2 square, 3 cross).
#[derive(Clone, Copy)]
struct Look {
    colour: RGBColor,
    shape: usize,
    line: bool,
}

fn looks(curve: &Curve) -> Vec<Look> {
    let (mut nl, mut np) = (0, 0);
    curve
        .series
        .iter()
        .map(|s| match s.style {
            Style::Line => {
                nl += 1;
                Look {
                    colour: LINE_COLOURS[(nl - 1) % LINE_COLOURS.len()],
                    shape: 0,
                    line: true,
                }
            }
            Style::Points => {
                np += 1;
                Look {
                    colour: POINT_COLOURS[(np - 1) % POINT_COLOURS.len()],
                    shape: (np - 1) % 4,
                    line: false,
                }
            }
        })
        .collect()
}

/// A tick label: plain decimals for ordinary magnitudes, scientific notation otherwise.
pub fn tick(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return if v == 0.0 { "0".into() } else { format!("{v}") };
    }
    let a = v.abs();
    if !(1e-3..1e6).contains(&a) {
        let s = format!("{v:.1e}");
        return s.replace(".0e", "e");
    }
    let s = format!("{v:.4}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" { "0".into() } else { s.to_string() }
}

/// Data range of the drawable values on one axis, padded; positive values only on a log axis.
fn range(values: impl Iterator<Item = f64>, log: bool) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite() && (!log || *v > 0.0)) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return if log { (0.1, 10.0) } else { (-1.0, 1.0) };
    }
    if log {
        let (l, h) = (lo.log10(), hi.log10());
        let pad = ((h - l) * 0.05).max(0.15);
        (10f64.powf(l - pad), 10f64.powf(h + pad))
    } else {
        let span = hi - lo;
        // A constant series (e.g. all zeros) gets a unit-wide axis around its value.
        let pad = if span > 0.0 {
            0.05 * span
        } else if lo != 0.0 {
            0.05 * lo.abs()
        } else {
            1.0
        };
        (lo - pad, hi + pad)
    }
}

/// A tick label on a linear axis spanning `span`: rounding noise next to zero reads "0".
fn tick_on(v: f64, span: f64) -> String {
    if v.abs() < 1e-9 * span {
        "0".into()
    } else {
        tick(v)
    }
}

fn err<E: std::fmt::Debug>(e: E) -> anyhow::Error {
    anyhow!("drawing the chart: {e:?}")
}

/// Draws a marker of `look` centred at the pixel `(x, y)` on `area`.
fn marker<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    (x, y): (i32, i32),
    size: i32,
    look: Look,
) -> Result<()> {
    let style = look.colour.filled();
    let stroke = look.colour.stroke_width(2);
    match look.shape {
        0 => area.draw(&Circle::new((x, y), size, style)).map_err(err),
        1 => area
            .draw(&TriangleMarker::new((x, y), size + 1, style))
            .map_err(err),
        2 => area
            .draw(&Rectangle::new(
                [(x - size, y - size), (x + size, y + size)],
                style,
            ))
            .map_err(err),
        _ => area
            .draw(&Cross::new((x, y), size + 1, stroke))
            .map_err(err),
    }
}

/// Draws the axes and series of `curve` on `area`; `span` is the extent of each axis (for
/// the tick labels of linear axes).
fn plot<DB, X, Y>(
    area: &DrawingArea<DB, Shift>,
    curve: &Curve,
    (xr, yr): (X, Y),
    span: (f64, f64),
) -> Result<()>
where
    DB: DrawingBackend,
    X: AsRangedCoord<Value = f64>,
    Y: AsRangedCoord<Value = f64>,
    X::CoordDescType: Ranged<ValueType = f64> + ValueFormatter<f64>,
    Y::CoordDescType: Ranged<ValueType = f64> + ValueFormatter<f64>,
{
    let mut chart = ChartBuilder::on(area)
        .caption(&curve.title, (FONT, 17))
        .margin(14)
        .x_label_area_size(50)
        .y_label_area_size(78)
        .build_cartesian_2d(xr, yr)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc(curve.x_label.as_str())
        .y_desc(curve.y_label.as_str())
        .x_labels(9)
        .y_labels(9)
        .x_label_formatter(&|v| tick_on(*v, span.0))
        .y_label_formatter(&|v| tick_on(*v, span.1))
        .label_style((FONT, 13))
        .axis_desc_style((FONT, 14))
        .light_line_style(RGBColor(238, 238, 238))
        .bold_line_style(RGBColor(215, 215, 215))
        .draw()
        .map_err(err)?;
    let ok = |x: f64, y: f64| {
        x.is_finite() && y.is_finite() && (!curve.log_x || x > 0.0) && (!curve.log_y || y > 0.0)
    };
    // Lines first, so markers stay on top.
    let looks = looks(curve);
    for (s, look) in curve
        .series
        .iter()
        .zip(&looks)
        .filter(|(s, _)| s.style == Style::Line)
    {
        let pts: Vec<(f64, f64)> =
            s.x.iter()
                .zip(&s.y)
                .map(|(&x, &y)| (x, y))
                .filter(|&(x, y)| ok(x, y))
                .collect();
        chart
            .draw_series(LineSeries::new(pts, look.colour.stroke_width(2)))
            .map_err(err)?;
    }
    for (s, look) in curve
        .series
        .iter()
        .zip(&looks)
        .filter(|(s, _)| s.style == Style::Points)
    {
        let size = if s.x.len() > 150 { 2 } else { 4 };
        let look = *look;
        let pts: Vec<(f64, f64)> =
            s.x.iter()
                .zip(&s.y)
                .map(|(&x, &y)| (x, y))
                .filter(|&(x, y)| ok(x, y))
                .collect();
        let c = look.colour;
        match look.shape {
            0 => chart
                .draw_series(pts.iter().map(|&p| Circle::new(p, size, c.filled())))
                .map(|_| ()),
            1 => chart
                .draw_series(
                    pts.iter()
                        .map(|&p| TriangleMarker::new(p, size + 1, c.filled())),
                )
                .map(|_| ()),
            2 => chart
                .draw_series(pts.iter().map(|&p| {
                    EmptyElement::at(p) + Rectangle::new([(-size, -size), (size, size)], c.filled())
                }))
                .map(|_| ()),
            _ => chart
                .draw_series(
                    pts.iter()
                        .map(|&p| Cross::new(p, size + 1, c.stroke_width(2))),
                )
                .map(|_| ()),
        }
        .map_err(err)?;
    }
    Ok(())
}

/// The legend: one row per series, a line or a marker and its label.
fn legend<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, curve: &Curve) -> Result<()> {
    let looks = looks(curve);
    for (k, (s, look)) in curve.series.iter().zip(&looks).enumerate() {
        let y = (k as u32 * LEGEND_ROW + LEGEND_ROW / 2) as i32;
        let x0 = 96;
        if look.line {
            area.draw(&PathElement::new(
                vec![(x0 - 14, y), (x0 + 14, y)],
                look.colour.stroke_width(2),
            ))
            .map_err(err)?;
        } else {
            marker(area, (x0, y), 4, *look)?;
        }
        let text =
            (FONT, 14)
                .into_font()
                .color(&BLACK)
                .pos(plotters::style::text_anchor::Pos::new(
                    plotters::style::text_anchor::HPos::Left,
                    plotters::style::text_anchor::VPos::Center,
                ));
        area.draw(&Text::new(s.label.clone(), (x0 + 24, y), text))
            .map_err(err)?;
    }
    Ok(())
}

/// The chart of `curve` as an SVG document.
pub fn svg(curve: &Curve) -> Result<String> {
    let legend_h = LEGEND_ROW * curve.series.len() as u32 + 10;
    let height = PLOT_HEIGHT + legend_h;
    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, (WIDTH, height)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let (top, bottom) = root.split_vertically(PLOT_HEIGHT);
        let xs = curve.series.iter().flat_map(|s| s.x.iter().copied());
        let ys = curve.series.iter().flat_map(|s| s.y.iter().copied());
        let (x0, x1) = range(xs, curve.log_x);
        let (y0, y1) = range(ys, curve.log_y);
        let span = (x1 - x0, y1 - y0);
        match (curve.log_x, curve.log_y) {
            (false, false) => plot(&top, curve, (x0..x1, y0..y1), span)?,
            (true, false) => plot(&top, curve, ((x0..x1).log_scale(), y0..y1), span)?,
            (false, true) => plot(&top, curve, (x0..x1, (y0..y1).log_scale()), span)?,
            (true, true) => plot(
                &top,
                curve,
                ((x0..x1).log_scale(), (y0..y1).log_scale()),
                span,
            )?,
        }
        legend(&bottom, curve)?;
        root.present().map_err(err)?;
    }
    Ok(out)
}

/// A number as a CSV field: empty when it is not finite (not measured, not defined).
pub fn csv_number(v: f64) -> String {
    if v.is_finite() {
        format!("{v}")
    } else {
        String::new()
    }
}

/// A CSV field, quoted when it holds a comma, a quote or a line break.
pub fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// The curve's data as CSV: header `series,x,y`, one row per point (long format), x and y
/// in the units of the chart's axis labels.
pub fn csv(curve: &Curve) -> String {
    let mut out = String::from("series,x,y\n");
    for s in &curve.series {
        let label = csv_field(&s.label);
        for (x, y) in s.x.iter().zip(&s.y) {
            let _ = writeln!(out, "{label},{x},{y}");
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use sealdem_sim::verify::Series;

    fn curve() -> Curve {
        Curve::new(
            "t",
            "A title",
            "x (m)",
            "y (s)",
            vec![
                Series::function("line, y = x²", 0.0, 2.0, 21, |x| x * x),
                Series::points("measured \"a\"", vec![0.5, 1.0, 1.5], vec![0.26, 1.01, 2.2]),
            ],
        )
    }

    #[test]
    fn svg_has_title_labels_and_legend() {
        let s = svg(&curve()).unwrap();
        assert!(s.starts_with("<svg"), "{}", &s[..60]);
        for text in [
            "A title",
            "x (m)",
            "y (s)",
            "line, y = x²",
            "measured &quot;a&quot;",
        ] {
            assert!(
                s.contains(text) || s.contains(&text.replace("&quot;", "\"")),
                "missing {text}"
            );
        }
        assert!(s.contains("<circle"));
        assert!(s.contains("<polyline") || s.contains("<path"));
    }

    #[test]
    fn log_axes_skip_non_positive_values() {
        let mut c = curve().log_log();
        c.series[1].y[0] = 0.0;
        let s = svg(&c).unwrap();
        assert_eq!(
            s.matches("<circle").count(),
            2 + 1,
            "two data markers and the legend's"
        );
    }

    #[test]
    fn csv_is_long_format_with_quoted_labels() {
        let c = csv(&curve());
        let lines: Vec<&str> = c.lines().collect();
        assert_eq!(lines[0], "series,x,y");
        assert_eq!(lines.len(), 1 + 21 + 3);
        assert!(lines[1].starts_with("\"line, y = x²\",0,0"));
        assert_eq!(lines[22], "\"measured \"\"a\"\"\",0.5,0.26");
    }

    #[test]
    fn ticks_are_short() {
        assert_eq!(tick(0.25), "0.25");
        assert_eq!(tick(100.0), "100");
        assert_eq!(tick(1.5e-6), "1.5e-6");
        assert_eq!(tick(2e7), "2e7");
        assert_eq!(tick(1e5), "100000");
        assert_eq!(tick_on(-2.2e-16, 1.2), "0");
        assert_eq!(tick(0.0), "0");
    }
}

/// A velocity map as an SVG file: each cell coloured by the mean axial velocity (blue
/// down, red up, white still; cells without grains grey) with an arrow of the mean
/// in-plane velocity (circumferential or radial, axial).
pub fn velocity_map_svg(
    path: &std::path::Path,
    title: &str,
    x_label: &str,
    cells: &[sealdem_sim::measure::seal::MapCell],
) -> Result<()> {
    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, (WIDTH, PLOT_HEIGHT)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let xs: Vec<f64> = cells.iter().map(|c| c.a).collect();
        let zs: Vec<f64> = cells.iter().map(|c| c.z_mm).collect();
        let (x0, x1) = (
            xs.iter().copied().fold(f64::INFINITY, f64::min),
            xs.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        );
        let (z0, z1) = (
            zs.iter().copied().fold(f64::INFINITY, f64::min),
            zs.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        );
        let nx = {
            let mut v = xs.clone();
            v.sort_by(f64::total_cmp);
            v.dedup();
            v.len().max(1)
        };
        let nz = cells.len() / nx.max(1);
        let dx = if nx > 1 {
            (x1 - x0) / (nx - 1) as f64
        } else {
            1.0
        };
        let dz = if nz > 1 {
            (z1 - z0) / (nz - 1) as f64
        } else {
            1.0
        };
        let vmax = cells
            .iter()
            .filter(|c| c.count > 0)
            .map(|c| c.mean_vz.abs().max(c.mean_va.abs()))
            .fold(0.0, f64::max)
            .max(1e-12);
        let mut chart = ChartBuilder::on(&root)
            .caption(
                format!("{title} (max {:.2e} m/s)", vmax),
                ("sans-serif", 16),
            )
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(
                (x0 - 0.5 * dx)..(x1 + 0.5 * dx),
                (z0 - 0.5 * dz)..(z1 + 0.5 * dz),
            )
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc(x_label)
            .y_desc("z (mm)")
            .disable_mesh()
            .draw()
            .map_err(err)?;
        let colour = |v: f64| -> RGBColor {
            let s = (v / vmax).clamp(-1.0, 1.0);
            if s >= 0.0 {
                RGBColor(255, (255.0 * (1.0 - s)) as u8, (255.0 * (1.0 - s)) as u8)
            } else {
                RGBColor((255.0 * (1.0 + s)) as u8, (255.0 * (1.0 + s)) as u8, 255)
            }
        };
        chart
            .draw_series(cells.iter().map(|c| {
                let fill = if c.count == 0 {
                    RGBColor(225, 225, 225)
                } else {
                    colour(c.mean_vz)
                };
                Rectangle::new(
                    [
                        (c.a - 0.5 * dx, c.z_mm - 0.5 * dz),
                        (c.a + 0.5 * dx, c.z_mm + 0.5 * dz),
                    ],
                    fill.filled(),
                )
            }))
            .map_err(err)?;
        chart
            .draw_series(cells.iter().filter(|c| c.count > 0).map(|c| {
                let ax = 0.45 * dx * c.mean_va / vmax;
                let az = 0.45 * dz * c.mean_vz / vmax;
                PathElement::new(
                    vec![(c.a, c.z_mm), (c.a + ax, c.z_mm + az)],
                    BLACK.stroke_width(1),
                )
            }))
            .map_err(err)?;
        root.present().map_err(err)?;
    }
    crate::scene_cmd::write_atomic(path, out.as_bytes()).map_err(|e| anyhow!("{e}"))
}
