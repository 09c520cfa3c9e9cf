//! The capability polar: limiting wind speed against direction, one curve per case (static and
//! time-domain intact, each failure), 0° (from ahead) at the top, clockwise.

use super::{CapabilityError, StudyResult};
use plotters::prelude::*;
use std::path::{Path, PathBuf};

const FONT: &str = "sans-serif";

/// Colours of the time-domain curves (the static ones are dashed grey / black).
const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(23, 190, 207),
];

/// One curve: its label, colour, dashed, and the (direction deg, speed m/s) points.
struct Curve {
    label: String,
    colour: RGBColor,
    dashed: bool,
    points: Vec<(f64, f64)>,
}

fn curves(r: &StudyResult) -> Vec<Curve> {
    let mut out = Vec::new();
    let mut cases: Vec<String> = Vec::new();
    for c in &r.cells {
        if !cases.contains(&c.case) {
            cases.push(c.case.clone());
        }
    }
    for (i, case) in cases.iter().enumerate() {
        let colour = PALETTE[i % PALETTE.len()];
        let st: Vec<(f64, f64)> = r
            .statics
            .iter()
            .filter(|s| &s.case == case)
            .map(|s| (s.direction_deg, s.limit_m_s))
            .collect();
        if i == 0 {
            out.push(Curve {
                label: format!("static {case}"),
                colour: RGBColor(60, 60, 60),
                dashed: true,
                points: st,
            });
        }
        out.push(Curve {
            label: format!("time domain {case}"),
            colour,
            dashed: false,
            points: r
                .cells
                .iter()
                .filter(|c| &c.case == case)
                .map(|c| (c.direction_deg, c.limit_m_s))
                .collect(),
        });
    }
    out
}

fn xy(deg: f64, r: f64) -> (f64, f64) {
    let a = deg.to_radians();
    (r * a.sin(), r * a.cos())
}

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    r: &StudyResult,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let cs = curves(r);
    let top = r.identity.spec.env.max_wind().max(1.0);
    let ring = if top > 20.0 { 5.0 } else { 2.0 };
    let rmax = (top / ring).ceil() * ring;
    let (plot, legend) = root.split_horizontally(620);
    let mut chart = ChartBuilder::on(&plot)
        .caption(
            format!("DP capability: {} (wind speed, m/s)", r.identity.scenario),
            (FONT, 22),
        )
        .margin(20)
        .build_cartesian_2d(-rmax * 1.1..rmax * 1.1, -rmax * 1.1..rmax * 1.1)?;
    let grey = RGBColor(200, 200, 200);
    let mut k = ring;
    while k <= rmax + 1e-9 {
        let circle: Vec<(f64, f64)> = (0..=360).map(|d| xy(d as f64, k)).collect();
        chart.draw_series(LineSeries::new(circle, grey))?;
        chart.draw_series(std::iter::once(Text::new(format!("{k}"), xy(3.0, k), (FONT, 12))))?;
        k += ring;
    }
    for d in (0..360).step_by(30) {
        chart.draw_series(LineSeries::new(vec![(0.0, 0.0), xy(d as f64, rmax)], grey))?;
        let (x, y) = xy(d as f64, rmax * 1.06);
        chart.draw_series(std::iter::once(Text::new(
            format!("{d}°"),
            (x - rmax * 0.03, y),
            (FONT, 13),
        )))?;
    }
    for c in &cs {
        let mut pts: Vec<(f64, f64)> = c.points.iter().map(|&(d, v)| xy(d, v)).collect();
        if c.points.len() > 2 {
            pts.push(pts[0]);
        }
        let style = ShapeStyle::from(&c.colour).stroke_width(2);
        if c.dashed {
            chart.draw_series(DashedLineSeries::new(pts, 6, 4, style))?;
        } else {
            chart.draw_series(LineSeries::new(pts.clone(), style))?;
            chart.draw_series(pts.iter().map(|&p| Circle::new(p, 3, c.colour.filled())))?;
        }
    }
    for (i, c) in cs.iter().enumerate() {
        let y = 60 + 24 * i as i32;
        legend.draw(&PathElement::new(
            vec![(10, y), (40, y)],
            ShapeStyle::from(&c.colour).stroke_width(3),
        ))?;
        legend.draw(&Text::new(c.label.clone(), (48, y - 8), (FONT, 14)))?;
    }
    legend.draw(&Text::new(
        "0° = from ahead, 90° = from starboard".to_string(),
        (10, 30),
        (FONT, 13),
    ))?;
    root.present()?;
    Ok(())
}

/// Writes `<stem>.png` and `<stem>.svg` of `size` into `dir`, each drawn by `draw`.
macro_rules! write_pair {
    ($dir:expr, $stem:expr, $size:expr, $draw:expr) => {{
        let (dir, size): (&Path, (u32, u32)) = ($dir, $size);
        let err = |p: &Path, m: String| CapabilityError::file(p, m);
        crate::plots::ensure_font().map_err(|m| err(dir, m.to_string()))?;
        let png = dir.join(format!("{}.png", $stem));
        let svg = dir.join(format!("{}.svg", $stem));
        $draw(&BitMapBackend::new(&png, size).into_drawing_area()).map_err(|m| err(&png, m.to_string()))?;
        $draw(&SVGBackend::new(&svg, size).into_drawing_area()).map_err(|m| err(&svg, m.to_string()))?;
        Ok(vec![png, svg])
    }};
}

/// Writes capability.png and capability.svg into `dir`.
pub fn polar(r: &StudyResult, dir: &Path) -> Result<Vec<PathBuf>, CapabilityError> {
    write_pair!(dir, "capability", (1000, 640), |a| draw(a, r))
}

/// The limiting run of every cell of one case: its track (the true position's offset from the
/// set-point, every second) inside the footprint circle, one colour per direction.
fn draw_footprints<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    r: &StudyResult,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let mut cases: Vec<&str> = Vec::new();
    for c in &r.cells {
        if !cases.contains(&c.case.as_str()) {
            cases.push(&c.case);
        }
    }
    let radius = r.identity.spec.criteria.footprint_m;
    let cols = cases.len().clamp(1, 3);
    let rows = cases.len().div_ceil(cols).max(1);
    let panels = root.split_evenly((rows, cols));
    let lim = 1.5 * radius;
    for (case, area) in cases.iter().zip(panels.iter()) {
        let mut chart = ChartBuilder::on(area)
            .caption(format!("{case}: limiting runs"), (FONT, 16))
            .margin(8)
            .x_label_area_size(30)
            .y_label_area_size(40)
            .build_cartesian_2d(-lim..lim, -lim..lim)?;
        chart
            .configure_mesh()
            .x_desc("East offset (m)")
            .y_desc("North offset (m)")
            .draw()?;
        let circle: Vec<(f64, f64)> = (0..=72)
            .map(|k| {
                let a = k as f64 * 5f64.to_radians();
                (radius * a.sin(), radius * a.cos())
            })
            .collect();
        chart.draw_series(LineSeries::new(circle, BLACK.stroke_width(2)))?;
        let cells: Vec<_> = r.cells.iter().filter(|c| c.case == *case).collect();
        for (i, c) in cells.iter().enumerate() {
            let Some(run) = c.runs.iter().find(|u| !u.track.is_empty()) else {
                continue;
            };
            let colour = HSLColor(i as f64 / cells.len().max(1) as f64, 0.7, 0.45);
            // Clipped to the panel: a track that leaves it ends at its edge.
            let pts = run
                .track
                .iter()
                .map(|[n, east]| (east.clamp(-lim, lim), n.clamp(-lim, lim)));
            chart
                .draw_series(LineSeries::new(pts, colour.stroke_width(1)))?
                .label(format!("{:.0}° at {} m/s", c.direction_deg, run.wind_m_s))
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], colour.stroke_width(2)));
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font((FONT, 11))
            .draw()?;
    }
    root.present()?;
    Ok(())
}

/// Writes footprints.png and footprints.svg into `dir`.
pub fn footprints(r: &StudyResult, dir: &Path) -> Result<Vec<PathBuf>, CapabilityError> {
    // Square panels, at most three a row (the footprint circle stays round).
    let mut cases: Vec<&str> = r.cells.iter().map(|c| c.case.as_str()).collect();
    cases.dedup();
    let cols = cases.len().clamp(1, 3) as u32;
    let rows = (cases.len() as u32).div_ceil(cols).max(1);
    write_pair!(dir, "footprints", (460 * cols, 460 * rows), |a| draw_footprints(a, r))
}
