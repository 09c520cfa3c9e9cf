//! The spread figure of a sweep (`sweep.png`/`.svg`, `summary.png`/`.svg`).

use super::markdown::paper_row;
use super::{SweepResult, aggregate, metric_values};
use crate::plots::PlotError;
use crate::report::{PAPER_TABLE_I, PAPER_TABLE_II, PaperRow};
use plotters::prelude::*;
use std::path::{Path, PathBuf};

const FONT: &str = "sans-serif";
const POINT_C: RGBColor = RGBColor(31, 119, 180);
const BAND_C: RGBColor = RGBColor(160, 200, 235);
const MEAN_C: RGBColor = RGBColor(20, 20, 20);
const PAPER_C: RGBColor = RGBColor(214, 39, 40);

/// One panel of the spread figure: a metric of every sweep.
struct SpreadPanel {
    title: String,
    /// Per sweep: the values (in the panel's unit) and the paper's value, if any.
    cats: Vec<(String, Vec<f64>, Option<f64>)>,
}

fn spread_panels(all: &[&SweepResult]) -> Vec<SpreadPanel> {
    let dofs = [
        ("position.x", "N", "m", 1.0, 0usize, true),
        ("position.y", "E", "m", 1.0, 1, true),
        ("position.psi", "ψ", "rad", 1.0, 2, true),
        ("crane.fx", "surge", "kN", 1e-3, 0, false),
        ("crane.fy", "sway", "kN", 1e-3, 1, false),
        ("crane.mz", "yaw", "kN m", 1e-3, 2, false),
    ];
    let mut panels = Vec::new();
    for measure in ["signed_mean", "rmse"] {
        for (key, name, unit, scale, k, pos) in dofs {
            let cats = all
                .iter()
                .map(|s| {
                    let vals: Vec<f64> = s
                        .runs
                        .iter()
                        .filter(|r| r.metrics.complete)
                        .filter_map(|r| {
                            metric_values(&r.metrics.evaluation)
                                .get(&format!("{key}.{measure}"))
                                .map(|v| v * scale)
                        })
                        .collect();
                    let rows: &[PaperRow] = if pos { &PAPER_TABLE_I } else { &PAPER_TABLE_II };
                    let paper = (measure == "signed_mean")
                        .then(|| paper_row(rows, &s.scenario).map(|p| p.si()[k] * scale))
                        .flatten();
                    (s.scenario.clone(), vals, paper)
                })
                .collect();
            let what = if measure == "rmse" { "RMSE" } else { "ē (eq. 67)" };
            panels.push(SpreadPanel {
                title: format!("{what} {name} [{unit}]"),
                cats,
            });
        }
    }
    panels
}

fn draw_spread<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    title: &str,
    panels: &[SpreadPanel],
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    root.fill(&WHITE)?;
    let (head, body) = root.split_vertically(62);
    head.draw(&Text::new(title.to_string(), (16, 6), (FONT, 24)))?;
    head.draw(&Text::new(
        "dots: runs (one per seed) · black bar: mean · blue band: mean ± 1 std · grey line: range · red: the paper's value",
        (16, 36),
        (FONT, 16),
    ))?;
    let areas = body.split_evenly((4, 3));
    for (area, p) in areas.iter().zip(panels) {
        let n = p.cats.len().max(1);
        let all: Vec<f64> = p
            .cats
            .iter()
            .flat_map(|c| c.1.iter().copied().chain(c.2))
            .filter(|v| v.is_finite())
            .collect();
        let (mut lo, mut hi) = all
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(*v), b.max(*v)));
        if !lo.is_finite() {
            (lo, hi) = (-1.0, 1.0);
        }
        if p.title.starts_with("ē") {
            lo = lo.min(0.0);
            hi = hi.max(0.0);
        }
        let span = (hi - lo).max(1e-12 * lo.abs().max(hi.abs())).max(1e-300);
        let y = (lo - 0.08 * span)..(hi + 0.08 * span);
        let names: Vec<String> = p.cats.iter().map(|c| c.0.clone()).collect();
        let xfmt = move |v: &f64| {
            let i = v.round();
            if (v - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < names.len() {
                names[i as usize].replace('_', " ")
            } else {
                String::new()
            }
        };
        let yspan = y.end - y.start;
        let ymag = y.start.abs().max(y.end.abs());
        let yfmt = move |v: &f64| {
            let step = yspan / 6.0;
            if v.abs() < 1e-9 * ymag {
                "0".to_string()
            } else if !(1e-2..1e5).contains(&ymag) {
                // Scientific with the mantissa's decimals fitted to the tick step.
                let e = ymag.log10().floor() as i32;
                let d = (e - step.log10().floor() as i32).clamp(0, 4) as usize;
                format!("{:.d$}e{e}", v / 10f64.powi(e))
            } else {
                let d = (-step.log10().floor()).clamp(0.0, 6.0) as usize;
                format!("{v:.d$}")
            }
        };
        let mut chart = ChartBuilder::on(area)
            .caption(&p.title, (FONT, 17))
            .margin(8)
            .x_label_area_size(if n > 1 { 40 } else { 24 })
            .y_label_area_size(78)
            .build_cartesian_2d(-0.5..(n as f64 - 0.5), y)?;
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(2 * n + 1)
            .y_labels(6)
            .x_label_formatter(&xfmt)
            .y_label_formatter(&yfmt)
            .label_style((FONT, if n > 4 { 11 } else { 13 }))
            .light_line_style(WHITE)
            .bold_line_style(RGBColor(220, 220, 220))
            .draw()?;
        for (c, (_, vals, paper)) in p.cats.iter().enumerate() {
            let x = c as f64;
            if let Some(a) = aggregate(&vals.iter().map(|v| (0, *v)).collect::<Vec<_>>()) {
                chart.draw_series(std::iter::once(Rectangle::new(
                    [(x - 0.32, a.mean - a.std), (x + 0.32, a.mean + a.std)],
                    BAND_C.mix(0.55).filled(),
                )))?;
                chart.draw_series(std::iter::once(PathElement::new(
                    vec![(x - 0.36, a.mean), (x + 0.36, a.mean)],
                    MEAN_C.stroke_width(2),
                )))?;
                chart.draw_series(std::iter::once(PathElement::new(
                    vec![(x, a.min), (x, a.max)],
                    MEAN_C.mix(0.5).stroke_width(1),
                )))?;
            }
            let m = vals.len();
            chart.draw_series(vals.iter().enumerate().map(|(i, v)| {
                let dx = if m > 1 {
                    -0.28 + 0.56 * i as f64 / (m - 1) as f64
                } else {
                    0.0
                };
                Circle::new((x + dx, *v), 3, POINT_C.mix(0.8).filled())
            }))?;
            if let Some(pv) = paper {
                chart.draw_series(std::iter::once(PathElement::new(
                    vec![(x - 0.42, *pv), (x + 0.42, *pv)],
                    PAPER_C.stroke_width(2),
                )))?;
                chart.draw_series(std::iter::once(Cross::new((x + 0.42, *pv), 5, PAPER_C.stroke_width(2))))?;
            }
        }
    }
    root.present()
}

/// Writes `<dir>/<stem>.png` and `.svg`: per-seed points, mean ± std band and range of the
/// signed means and RMSEs of position and crane load, one column per sweep, the paper's value
/// in red on the signed means.
pub fn write_spread_plot(all: &[&SweepResult], title: &str, dir: &Path, stem: &str) -> Result<Vec<PathBuf>, PlotError> {
    crate::plots::ensure_font()?;
    std::fs::create_dir_all(dir).map_err(|e| PlotError::at(dir, e))?;
    let panels = spread_panels(all);
    let width = (1500 + 120 * all.len().saturating_sub(3)) as u32;
    let size = (width.min(2400), 1500);
    let png = dir.join(format!("{stem}.png"));
    draw_spread(&BitMapBackend::new(&png, size).into_drawing_area(), title, &panels)
        .map_err(|e| PlotError::at(&png, e))?;
    let svg = dir.join(format!("{stem}.svg"));
    draw_spread(&SVGBackend::new(&svg, size).into_drawing_area(), title, &panels)
        .map_err(|e| PlotError::at(&svg, e))?;
    Ok(vec![png, svg])
}
