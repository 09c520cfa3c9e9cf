//! Plots of a run (PNG and SVG), after the paper's figures: the vessel position (true, measured,
//! estimated; Figs. 10/12) and the horizontal crane load (true, estimated; Figs. 11/13) with
//! the wire tension and length.
//!
//! Text is drawn with `ab_glyph`, which loads no system fonts: DejaVu Sans (or another TrueType
//! sans-serif font) is read once from `$DP_FONT` or a list of common paths and registered as
//! plotters' `sans-serif` family.

use crate::series::Series;
use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::FontStyle;
use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// Figure size (px).
pub const SIZE: (u32, u32) = (1400, 1200);

/// Most points drawn per line (see [`envelope`]).
pub const MAX_POINTS: usize = 4000;

/// Environment variable naming a TrueType font file to use instead of the default paths.
pub const FONT_ENV: &str = "DP_FONT";

/// Where the font is looked for when `$DP_FONT` is not set, first found wins.
pub const FONT_PATHS: &[&str] = &[
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu-sans-fonts/DejaVuSans.ttf",
    "/usr/share/fonts/truetype/DejaVuSans.ttf",
    "/usr/local/share/fonts/DejaVuSans.ttf",
    "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
    "/usr/share/fonts/liberation-sans/LiberationSans-Regular.ttf",
    "/System/Library/Fonts/Supplemental/Arial.ttf",
    "/Library/Fonts/Arial.ttf",
];

const FONT: &str = "sans-serif";
const TITLE_PX: u32 = 26;
const LABEL_PX: u32 = 15;
const DESC_PX: u32 = 17;
const LEGEND_PX: u32 = 15;
const LEGEND_MARGIN: u32 = 6;
/// Width of a y-axis label area (px).
const AXIS_AREA: u32 = 100;

const TRUE_C: RGBColor = RGBColor(20, 20, 20);
const MEAS_C: RGBColor = RGBColor(150, 185, 225);
const EST_C: RGBColor = RGBColor(214, 39, 40);
const TENSION_C: RGBColor = RGBColor(31, 119, 180);
const DEMAND_C: RGBColor = RGBColor(255, 150, 40);
const LENGTH_C: RGBColor = RGBColor(44, 160, 44);

/// What writing a plot can fail on: the font, the folder, a figure's file.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlotError {
    /// No font to draw the labels with, or one that cannot be used.
    #[error("plots: {0}")]
    Font(String),
    /// A file or folder that could not be written (its path, the system's or plotters' message).
    #[error("{path}: {message}")]
    File { path: String, message: String },
}

impl PlotError {
    /// The error of writing `path`.
    pub fn at(path: &Path, message: impl std::fmt::Display) -> Self {
        PlotError::File {
            path: path.display().to_string(),
            message: message.to_string(),
        }
    }
}

/// Loads and registers the font once per process; later calls return the first outcome.
pub(crate) fn ensure_font() -> Result<(), PlotError> {
    static DONE: OnceLock<Result<(), PlotError>> = OnceLock::new();
    DONE.get_or_init(load_font).clone()
}

/// Registers the plots' font (from `$DP_FONT` or [`FONT_PATHS`]) as plotters' `sans-serif`
/// family, for other plotting code in the workspace (e.g. `dp bench`); once per process.
pub fn register_font() -> Result<(), PlotError> {
    ensure_font()
}

fn load_font() -> Result<(), PlotError> {
    let (path, bytes) = read_font(std::env::var_os(FONT_ENV), FONT_PATHS)?;
    // plotters keeps a `&'static` reference to the font data: leak it (once per process).
    let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
    plotters::style::register_font(FONT, FontStyle::Normal, bytes)
        .map_err(|_| PlotError::Font(format!("`{}` is not a usable TrueType/OpenType font", path.display())))
}

/// The font file named by `env` (the value of `$DP_FONT`) if set, else the first readable of
/// `paths`.
fn read_font(env: Option<std::ffi::OsString>, paths: &[&str]) -> Result<(PathBuf, Vec<u8>), PlotError> {
    match env {
        Some(p) if !p.is_empty() => {
            let path = PathBuf::from(p);
            let bytes = std::fs::read(&path)
                .map_err(|e| PlotError::Font(format!("font from ${FONT_ENV} `{}`: {e}", path.display())))?;
            Ok((path, bytes))
        }
        _ => paths
            .iter()
            .find_map(|p| std::fs::read(p).ok().map(|b| (PathBuf::from(p), b)))
            .ok_or_else(|| {
                PlotError::Font(format!(
                    "no font found (tried {}); install DejaVu Sans (e.g. fonts-dejavu-core) or set \
                     ${FONT_ENV} to a TrueType font file",
                    paths.join(", ")
                ))
            }),
    }
}

/// One line of a panel, already scaled to the panel's unit and downsampled.
struct Line {
    label: String,
    pts: Vec<(f64, f64)>,
    color: RGBColor,
    width: u32,
}

impl Line {
    fn style(&self) -> ShapeStyle {
        ShapeStyle {
            color: self.color.to_rgba(),
            filled: false,
            stroke_width: self.width,
        }
    }
}

/// One panel: a left axis and optionally a right (secondary) axis.
struct Panel {
    ylabel: String,
    lines: Vec<Line>,
    secondary: Option<(String, Vec<Line>)>,
}

struct Figure {
    title: String,
    t: Range<f64>,
    panels: Vec<Panel>,
}

/// Downsamples to at most `max_points` points by a min/max envelope: the samples are cut into
/// `max_points / 2` consecutive buckets and each bucket contributes its smallest and largest
/// value, in time order. A plain stride would alias the measurement noise and the
/// wave-frequency oscillation of the crane load (both far above the stride's Nyquist
/// frequency) into a false slow pattern and would drop the peaks; the envelope keeps the band
/// and the peaks exactly as a full-resolution drawing shows them at this width (2000 buckets
/// is more than one per pixel column of a 1400 px figure). Non-finite samples are skipped.
fn envelope(t: &[f64], y: &[f64], scale: f64, max_points: usize) -> Vec<(f64, f64)> {
    let n = t.len().min(y.len());
    let ok = |i: &usize| t[*i].is_finite() && y[*i].is_finite();
    let pt = |i: usize| (t[i], y[i] * scale);
    if n <= max_points {
        return (0..n).filter(ok).map(pt).collect();
    }
    let buckets = (max_points / 2).max(1);
    let size = n.div_ceil(buckets);
    let mut out = Vec::with_capacity(2 * buckets);
    for lo in (0..n).step_by(size) {
        let hi = (lo + size).min(n);
        let mut ext: Option<(usize, usize)> = None;
        for i in (lo..hi).filter(ok) {
            ext = Some(match ext {
                None => (i, i),
                Some((a, b)) => (if y[i] < y[a] { i } else { a }, if y[i] > y[b] { i } else { b }),
            });
        }
        if let Some((a, b)) = ext {
            let (first, second) = if a <= b { (a, b) } else { (b, a) };
            out.push(pt(first));
            if second != first {
                out.push(pt(second));
            }
        }
    }
    out
}

fn line(label: &str, t: &[f64], y: &[f64], scale: f64, color: RGBColor, width: u32) -> Option<Line> {
    (!y.is_empty()).then(|| Line {
        label: label.to_string(),
        pts: envelope(t, y, scale, MAX_POINTS),
        color,
        width,
    })
}

/// Finite min and max of the lines' values.
fn extent(lines: &[Line]) -> Option<(f64, f64)> {
    lines
        .iter()
        .flat_map(|l| l.pts.iter().map(|p| p.1))
        .filter(|v| v.is_finite())
        .fold(None, |acc, v| match acc {
            None => Some((v, v)),
            Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
        })
}

/// A y-range around the data: 5 % padding below and above, plus `headroom` (fraction of the
/// plot height) free at the top for the legend. Constant, all-zero or empty data get a range of
/// ±5 % of the value (±1 for zero), so plotters always has a non-empty range.
fn y_range(lines: &[Line], headroom: f64) -> Range<f64> {
    let (mut lo, mut hi) = extent(lines).unwrap_or((0.0, 0.0));
    let mag = lo.abs().max(hi.abs());
    if hi - lo <= 1e-9 * mag || hi - lo < f64::MIN_POSITIVE * 1e10 {
        let mid = 0.5 * (lo + hi);
        let d = if mid.abs() > 1e-200 { 0.05 * mid.abs() } else { 1.0 };
        lo = mid - d;
        hi = mid + d;
    }
    let span = hi - lo;
    let lo = lo - 0.05 * span;
    let hi = hi + 0.05 * span;
    let f = headroom.clamp(0.0, 0.6);
    lo..lo + (hi - lo) / (1.0 - f)
}

fn t_range(t: &[f64]) -> Range<f64> {
    let finite = || t.iter().copied().filter(|v| v.is_finite());
    let lo = finite().fold(f64::INFINITY, f64::min);
    let hi = finite().fold(f64::NEG_INFINITY, f64::max);
    if !lo.is_finite() {
        0.0..1.0
    } else if hi <= lo {
        lo..lo + 1.0
    } else {
        lo..hi
    }
}

/// Tick label for a value on an axis spanning `span`: fixed decimals fitted to the tick step,
/// scientific notation for very large or very small magnitudes.
fn tick(v: f64, span: f64, mag: f64) -> String {
    if v.abs() < 1e-12 * mag.max(f64::MIN_POSITIVE) {
        return "0".into();
    }
    if !(1e-3..1e6).contains(&mag) {
        return format!("{v:.2e}");
    }
    let step = span / 8.0;
    let decimals = if step > 0.0 {
        (-step.log10().floor()).clamp(0.0, 8.0) as usize
    } else {
        2
    };
    format!("{v:.decimals$}")
}

fn formatter(r: &Range<f64>) -> impl Fn(&f64) -> String + use<> {
    let span = r.end - r.start;
    let mag = r.start.abs().max(r.end.abs());
    move |v| tick(*v, span, mag)
}

type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

fn draw_lines<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    lines: &[Line],
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    for l in lines {
        let st = l.style();
        let legend = st.stroke_width(l.width.max(2) + 1);
        chart
            .draw_series(LineSeries::new(l.pts.iter().copied(), st))?
            .label(l.label.clone())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 22, y)], legend));
    }
    Ok(())
}

fn render<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    fig: &Figure,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    root.fill(&WHITE)?;
    let body = root.titled(&fig.title, (FONT, TITLE_PX))?;
    let areas = body.split_evenly((fig.panels.len().max(1), 1));
    let n = fig.panels.len();
    // With a right axis in any panel, every panel keeps its width free so the time axes align.
    let any_right = fig.panels.iter().any(|p| p.secondary.is_some());
    for (i, (area, p)) in areas.iter().zip(&fig.panels).enumerate() {
        let last = i + 1 == n;
        let (top, bottom) = (8, 6);
        let x_area = if last { 58 } else { 32 };
        let plot_h = area.dim_in_pixel().1.saturating_sub(top + bottom + x_area).max(1) as f64;
        let entries = p.lines.len() + p.secondary.as_ref().map_or(0, |s| s.1.len());
        let legend_h = entries as f64 * LEGEND_PX as f64 * 1.05 + 2.0 * LEGEND_MARGIN as f64 + 10.0;
        let headroom = legend_h / plot_h;
        let y = y_range(&p.lines, headroom);
        let mut b = ChartBuilder::on(area);
        b.margin_top(top)
            .margin_bottom(bottom)
            .margin_left(12)
            .margin_right(match (p.secondary.is_some(), any_right) {
                (true, _) => 12,
                (false, true) => 12 + AXIS_AREA,
                (false, false) => 30,
            })
            .x_label_area_size(x_area)
            .y_label_area_size(AXIS_AREA);
        if p.secondary.is_some() {
            b.right_y_label_area_size(AXIS_AREA);
        }
        let mut chart = b.build_cartesian_2d(fig.t.clone(), y.clone())?;
        match &p.secondary {
            None => {
                mesh(&mut chart, last, &p.ylabel, &fig.t, &y)?;
                draw_lines(&mut chart, &p.lines)?;
                legend(&mut chart)?;
            }
            Some((label, lines2)) => {
                let y2 = y_range(lines2, headroom);
                let y2fmt = formatter(&y2);
                // The mesh after the conversion: the primary axis then no longer owns the right
                // label area (otherwise its labels would be drawn on both sides).
                let mut chart = chart.set_secondary_coord(fig.t.clone(), y2);
                mesh(&mut chart, last, &p.ylabel, &fig.t, &y)?;
                chart
                    .configure_secondary_axes()
                    .y_labels(6)
                    .y_desc(label.as_str())
                    .y_label_formatter(&y2fmt)
                    .label_style((FONT, LABEL_PX))
                    .axis_desc_style((FONT, DESC_PX))
                    .draw()?;
                draw_lines(&mut chart, &p.lines)?;
                for l in lines2 {
                    let st = l.style();
                    let leg = st.stroke_width(l.width.max(2) + 1);
                    chart
                        .draw_secondary_series(LineSeries::new(l.pts.iter().copied(), st))?
                        .label(format!("{} (right axis)", l.label))
                        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 22, y)], leg));
                }
                legend(&mut chart)?;
            }
        }
    }
    root.present()
}

fn mesh<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    last: bool,
    ylabel: &str,
    x: &Range<f64>,
    y: &Range<f64>,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let xfmt = formatter(x);
    let yfmt = formatter(y);
    chart
        .configure_mesh()
        .x_labels(14)
        .y_labels(6)
        .x_desc(if last { "Time (s)" } else { "" })
        .y_desc(ylabel)
        .x_label_formatter(&xfmt)
        .y_label_formatter(&yfmt)
        .label_style((FONT, LABEL_PX))
        .axis_desc_style((FONT, DESC_PX))
        .bold_line_style(RGBColor(215, 215, 215))
        .light_line_style(RGBColor(240, 240, 240))
        .draw()
}

fn legend<'a, DB: DrawingBackend + 'a>(chart: &mut Chart<'a, DB>) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .label_font((FONT, LEGEND_PX))
        .margin(LEGEND_MARGIN)
        .legend_area_size(30)
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(160, 160, 160))
        .draw()
}

/// Writes `<dir>/<stem>.png` and `<dir>/<stem>.svg`.
fn write_figure(fig: &Figure, dir: &Path, stem: &str) -> Result<Vec<PathBuf>, PlotError> {
    let png = dir.join(format!("{stem}.png"));
    {
        let root = BitMapBackend::new(&png, SIZE).into_drawing_area();
        render(&root, fig).map_err(|e| PlotError::at(&png, e))?;
    }
    let svg = dir.join(format!("{stem}.svg"));
    {
        let root = SVGBackend::new(&svg, SIZE).into_drawing_area();
        render(&root, fig).map_err(|e| PlotError::at(&svg, e))?;
    }
    Ok(vec![png, svg])
}

fn position_figure(s: &Series, title: &str) -> Figure {
    let est = s.has_estimate();
    let t = &s.t;
    let panel = |ylabel: &str, truth: &[f64], meas: &[f64], estimate: &[f64]| Panel {
        ylabel: ylabel.to_string(),
        lines: [
            line("measured", t, meas, 1.0, MEAS_C, 1),
            line("true", t, truth, 1.0, TRUE_C, 2),
            if est {
                line("estimate", t, estimate, 1.0, EST_C, 2)
            } else {
                None
            },
        ]
        .into_iter()
        .flatten()
        .collect(),
        secondary: None,
    };
    Figure {
        title: if est {
            format!("{title}: vessel position, estimate vs truth")
        } else {
            format!("{title}: vessel position (no observer: truth and measurement)")
        },
        t: t_range(t),
        panels: vec![
            panel("North (m)", &s.x, &s.meas_x, &s.est_x),
            panel("East (m)", &s.y, &s.meas_y, &s.est_y),
            panel("Heading (rad)", &s.psi, &s.meas_psi, &s.est_psi),
        ],
    }
}

fn crane_figure(s: &Series, title: &str) -> Figure {
    let t = &s.t;
    let est_ok = |v: &[f64]| s.has_estimate() && v.len() == t.len();
    let est = est_ok(&s.est_crane_fx);
    let panel = |ylabel: &str, truth: &[f64], estimate: &[f64]| Panel {
        ylabel: ylabel.to_string(),
        lines: [
            line("true", t, truth, 1e-3, TRUE_C, 2),
            if est_ok(estimate) {
                line("estimate", t, estimate, 1e-3, EST_C, 2)
            } else {
                None
            },
        ]
        .into_iter()
        .flatten()
        .collect(),
        secondary: None,
    };
    let wire = Panel {
        ylabel: "Wire tension (kN)".into(),
        lines: [
            line("tension", t, &s.tension, 1e-3, TENSION_C, 2),
            line("tension demand", t, &s.tension_demand, 1e-3, DEMAND_C, 1),
        ]
        .into_iter()
        .flatten()
        .collect(),
        secondary: Some((
            "Wire length (m)".into(),
            line("wire length", t, &s.wire_length, 1.0, LENGTH_C, 2)
                .into_iter()
                .collect(),
        )),
    };
    Figure {
        title: if est {
            format!("{title}: horizontal crane load, estimate vs truth (level frame)")
        } else {
            format!("{title}: horizontal crane load (no observer: truth only, level frame)")
        },
        t: t_range(t),
        panels: vec![
            panel("Surge force (kN)", &s.crane_fx, &s.est_crane_fx),
            panel("Sway force (kN)", &s.crane_fy, &s.est_crane_fy),
            panel("Yaw moment (kN m)", &s.crane_mz, &s.est_crane_mz),
            wire,
        ],
    }
}

/// The environmental loads (the paper's Figs. 4–6): wind, first- and second-order waves and
/// current, surge and sway force (kN) with the yaw moment (kN m) on the right axis, and the
/// levelling system's ballast transfer (t) with the pitch (mrad).
fn environment_figure(s: &Series, title: &str) -> Figure {
    let t = &s.t;
    let panel = |name: &str, fx: &[f64], fy: &[f64], mz: &[f64]| Panel {
        ylabel: format!("{name} X, Y (kN)"),
        lines: [
            line("surge X", t, fx, 1e-3, TENSION_C, 1),
            line("sway Y", t, fy, 1e-3, EST_C, 1),
        ]
        .into_iter()
        .flatten()
        .collect(),
        secondary: Some((
            format!("{name} N (kN m)"),
            line("yaw N", t, mz, 1e-3, LENGTH_C, 1).into_iter().collect(),
        )),
    };
    let ballast = Panel {
        ylabel: "Ballast moved forward (t)".into(),
        lines: line("ballast", t, &s.ballast_trim_t, 1.0, TENSION_C, 2)
            .into_iter()
            .collect(),
        secondary: Some((
            "Pitch (mrad)".into(),
            line("pitch", t, &s.theta, 1e3, EST_C, 1).into_iter().collect(),
        )),
    };
    Figure {
        title: format!("{title}: environmental loads (body axes) and ballast levelling"),
        t: t_range(t),
        panels: vec![
            panel("Wind", &s.wind_fx, &s.wind_fy, &s.wind_mz),
            panel("1st-order waves", &s.wave1_fx, &s.wave1_fy, &s.wave1_mz),
            panel("2nd-order waves", &s.wave2_fx, &s.wave2_fy, &s.wave2_mz),
            panel("Current", &s.current_fx, &s.current_fy, &s.current_mz),
            ballast,
        ],
    }
}

/// Writes the run's plots into `dir` and returns their paths: `position.png/.svg` (north, east,
/// heading: true, measured, estimated) and `crane_load.png/.svg` (horizontal crane load surge,
/// sway, yaw: true and estimated; wire tension and length), `environment.png/.svg` (wind,
/// wave and current loads, ballast and pitch). Runs without an observer show the truth (and
/// the measurement) only.
/// Colours for many series in one chart (tab10's first eight, in its order), for plotting code
/// elsewhere in the workspace (e.g. `dp bench`'s latency distributions).
pub const SERIES_COLOURS: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(90, 90, 90),
    RGBColor(23, 190, 207),
    RGBColor(188, 189, 34),
];

/// Colours of the runs in a comparison (tab10).
const RUN_COLOURS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(20, 20, 20),
];

fn comparison_figure(runs: &[(&str, &Series)], title: &str) -> Figure {
    let t = runs
        .iter()
        .max_by_key(|(_, s)| s.len())
        .map(|(_, s)| s.t.as_slice())
        .unwrap_or(&[]);
    let panel = |ylabel: &str, pick: fn(&Series) -> &[f64], scale: f64| Panel {
        ylabel: ylabel.to_string(),
        lines: runs
            .iter()
            .enumerate()
            .filter_map(|(i, (name, s))| line(name, &s.t, pick(s), scale, RUN_COLOURS[i % RUN_COLOURS.len()], 2))
            .collect(),
        secondary: None,
    };
    Figure {
        title: format!("{title}: station keeping of each run"),
        t: t_range(t),
        panels: vec![
            panel("North offset (m)", |s| &s.x, 1.0),
            panel("East offset (m)", |s| &s.y, 1.0),
            panel("Heading (rad)", |s| &s.psi, 1.0),
            panel("Surge thrust (kN)", |s| &s.thr_fx, 1e-3),
            panel("Sway thrust (kN)", |s| &s.thr_fy, 1e-3),
        ],
    }
}

/// Writes `<stem>.png` and `<stem>.svg` into `dir`: the offsets and thrust of several runs
/// overlaid (e.g. with and without crane-force feedforward).
pub fn write_comparison(
    runs: &[(&str, &Series)],
    title: &str,
    dir: &Path,
    stem: &str,
) -> Result<Vec<PathBuf>, PlotError> {
    ensure_font()?;
    std::fs::create_dir_all(dir).map_err(|e| PlotError::at(dir, e))?;
    write_figure(&comparison_figure(runs, title), dir, stem)
}

pub fn write_run_plots(s: &Series, title: &str, dir: &Path) -> Result<Vec<PathBuf>, PlotError> {
    ensure_font()?;
    std::fs::create_dir_all(dir).map_err(|e| PlotError::at(dir, e))?;
    let mut files = write_figure(&position_figure(s, title), dir, "position")?;
    files.extend(write_figure(&crane_figure(s, title), dir, "crane_load")?);
    files.extend(write_figure(&environment_figure(s, title), dir, "environment")?);
    Ok(files)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn synthetic(n: usize, estimate: bool, zeros: bool) -> Series {
        let mut s = Series::default();
        for k in 0..n {
            let t = k as f64 * 0.1;
            let w = if zeros { 0.0 } else { 1.0 };
            s.t.push(t);
            s.x.push(w * 0.1 * (0.01 * t).sin());
            s.y.push(w * 0.05 * (0.02 * t).cos());
            s.psi.push(0.0);
            s.phi.push(0.0);
            s.theta.push(0.0);
            s.meas_x.push(w * (0.1 * (0.01 * t).sin() + 0.02 * (7.3 * t).sin()));
            s.meas_y.push(w * 0.05 * (0.02 * t).cos());
            s.meas_psi.push(0.0);
            s.meas_tension.push(w * 4.9e6);
            s.crane_fx.push(w * 2e4 * (0.01 * t).sin());
            s.crane_fy.push(0.0);
            s.crane_mz.push(w * 1e6 * (0.03 * t).cos());
            s.tension.push(w * 4.9e6);
            s.tension_demand.push(w * 4.9e6);
            s.wire_length.push(60.0);
            if estimate {
                s.est_x.push(w * 0.1 * (0.01 * (t - 0.5)).sin());
                s.est_y.push(w * 0.05 * (0.02 * t).cos());
                s.est_psi.push(0.0);
                s.est_crane_fx.push(w * 2e4 * (0.01 * (t - 2.0)).sin());
                s.est_crane_fy.push(0.0);
                s.est_crane_mz.push(w * 1e6 * (0.03 * t).cos());
            }
        }
        s
    }

    fn check(s: &Series, name: &str) {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join(name).join("plots");
        let files = write_run_plots(s, name, &out).unwrap();
        assert_eq!(files.len(), 6);
        for f in [
            "position.png",
            "position.svg",
            "crane_load.png",
            "crane_load.svg",
            "environment.png",
            "environment.svg",
        ] {
            let p = out.join(f);
            assert!(files.contains(&p), "{f} not returned");
            let len = std::fs::metadata(&p).unwrap().len();
            assert!(len > 1000, "{f}: {len} bytes");
        }
        let png = std::fs::read(out.join("position.png")).unwrap();
        assert_eq!(&png[..4], b"\x89PNG");
        let svg = std::fs::read_to_string(out.join("crane_load.svg")).unwrap();
        assert!(svg.contains("<svg") && svg.contains("Wire length (m)"));
    }

    #[test]
    fn plots_with_estimate_are_written() {
        check(&synthetic(9000, true, false), "with_estimate");
    }

    #[test]
    fn plots_without_estimate_are_written() {
        let s = synthetic(300, false, false);
        assert!(!s.has_estimate());
        check(&s, "truth_only");
    }

    #[test]
    fn plots_of_all_zero_signals_are_written() {
        check(&synthetic(200, true, true), "all_zero");
        check(&synthetic(1, false, true), "one_sample");
    }

    #[test]
    fn plots_of_a_half_hour_run_are_written_quickly() {
        // 18000 ticks = 1800 s at 10 Hz, as `sea_state_2`. The bound is loose for debug builds;
        // release builds take a fraction of a second (printed with --nocapture).
        let s = synthetic(18000, true, false);
        let dir = tempfile::tempdir().unwrap();
        let start = std::time::Instant::now();
        write_run_plots(&s, "long", dir.path()).unwrap();
        let secs = start.elapsed().as_secs_f64();
        println!("write_run_plots, 18000 samples: {secs:.3} s");
        assert!(secs < 30.0, "{secs} s");
    }

    #[test]
    fn a_missing_font_is_a_clear_error() {
        let e = read_font(None, &["/nonexistent/a.ttf", "/nonexistent/b.ttf"])
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("/nonexistent/a.ttf") && e.contains("/nonexistent/b.ttf") && e.contains("DP_FONT"),
            "{e}"
        );
        let e = read_font(Some("/nonexistent/c.ttf".into()), FONT_PATHS)
            .unwrap_err()
            .to_string();
        assert!(e.contains("DP_FONT") && e.contains("/nonexistent/c.ttf"), "{e}");
    }

    #[test]
    fn envelope_keeps_extremes_and_bounds_points() {
        let t: Vec<f64> = (0..18000).map(|k| k as f64 * 0.1).collect();
        let y: Vec<f64> = (0..18000)
            .map(|k| if k == 12345 { 9.0 } else { (k % 7) as f64 })
            .collect();
        let e = envelope(&t, &y, 1.0, MAX_POINTS);
        assert!(e.len() <= MAX_POINTS);
        assert!(e.iter().any(|p| p.1 == 9.0));
        assert!(e.windows(2).all(|w| w[0].0 <= w[1].0));
        assert_eq!(envelope(&t[..10], &y[..10], 2.0, MAX_POINTS).len(), 10);
    }

    #[test]
    fn ranges_of_degenerate_data_are_non_empty() {
        let l = |v: Vec<f64>| Line {
            label: String::new(),
            pts: v.into_iter().map(|y| (0.0, y)).collect(),
            color: TRUE_C,
            width: 1,
        };
        for data in [vec![], vec![0.0, 0.0], vec![5.0; 3], vec![-1e-9, -1e-9]] {
            let r = y_range(&[l(data.clone())], 0.2);
            assert!(
                r.end > r.start && r.start.is_finite() && r.end.is_finite(),
                "{data:?}: {r:?}"
            );
        }
        let r = y_range(&[l(vec![0.0, 1.0])], 0.25);
        assert!(r.start < 0.0 && r.end > 1.0);
        assert!(t_range(&[]).end > t_range(&[]).start);
        assert!(t_range(&[3.0]).end > 3.0);
    }
}
