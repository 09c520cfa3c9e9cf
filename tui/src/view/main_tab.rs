//! The main screen: position and crane-load charts, the run's state, a latency summary and the
//! gains in use.

use super::{Theme, block};
use crate::format::{self, num};
use crate::state::charts::{CHARTS, ChartSpec, Charts, LineKind};
use crate::state::gains::GainSet;
use crate::state::{App, Liveness, SHOWN_ROLES};
use dp_msgs::{LatencySource, Role};
use ratatui::Frame;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Color, Style};
use ratatui::symbols::Marker;
use ratatui::text::{Line, Span};
use ratatui::widgets::{Axis, Chart, Dataset, GraphType, Paragraph, Row, Table};

/// Width of the panel right of the charts.
const SIDE_WIDTH: u16 = 46;

pub fn draw(frame: &mut Frame, area: Rect, app: &App, theme: &Theme) {
    let [charts, side] = area.layout(&Layout::horizontal([
        Constraint::Fill(1),
        Constraint::Length(SIDE_WIDTH),
    ]));
    draw_charts(frame, charts, app, theme);
    let [run, latency, gains] = side.layout(&Layout::vertical([
        Constraint::Length(12),
        Constraint::Length(10),
        Constraint::Fill(1),
    ]));
    draw_run(frame, run, app, theme);
    draw_latency_summary(frame, latency, app, theme);
    draw_gains_in_use(frame, gains, app, theme);
}

fn draw_charts(frame: &mut Frame, area: Rect, app: &App, theme: &Theme) {
    let rows: [Rect; 4] = area.layout(&Layout::vertical([Constraint::Fill(1); 4]));
    let charts = app.shown_charts();
    for r in 0..3 {
        let [left, right] = rows[r].layout(&Layout::horizontal([Constraint::Fill(1); 2]));
        chart(frame, left, &CHARTS[r], charts, app.window_s, theme);
        chart(frame, right, &CHARTS[r + 3], charts, app.window_s, theme);
    }
    chart(frame, rows[3], &CHARTS[6], charts, app.window_s, theme);
}

pub(crate) fn line_style(kind: LineKind, theme: &Theme) -> (Marker, Style, &'static str) {
    // Without colour the lines differ by their marks: `·` measurement, `•` truth, `x` estimate.
    match (kind, theme.color) {
        (LineKind::Truth, true) => (Marker::Braille, theme.fg(Color::Green), "─"),
        (LineKind::Measurement, true) => (Marker::Braille, theme.fg(Color::DarkGray), "─"),
        (LineKind::Estimate, true) => (Marker::Braille, theme.fg(Color::Yellow), "─"),
        (LineKind::Shadow, true) => (Marker::Braille, theme.fg(Color::Magenta), "─"),
        (LineKind::Truth, false) => (Marker::Dot, Style::new(), "•"),
        (LineKind::Measurement, false) => (Marker::Custom('·'), Style::new(), "·"),
        (LineKind::Estimate, false) => (Marker::Custom('x'), Style::new(), "x"),
        (LineKind::Shadow, false) => (Marker::Custom('+'), Style::new(), "+"),
    }
}

/// Decimals that resolve about a hundredth of `range`.
fn decimals(range: f64) -> usize {
    if !(range.is_finite() && range > 0.0) {
        return 2;
    }
    (2 - range.log10().floor() as i32).clamp(0, 4) as usize
}

/// At most four points per x column — the first, lowest, highest and last, in time order —
/// so that a line drawn through them looks the same as through all of them.
fn decimate(data: &[(f64, f64)], t_start: f64, t_end: f64, columns: usize) -> Vec<(f64, f64)> {
    if data.len() <= 4 * columns || t_end <= t_start {
        return data.to_vec();
    }
    let scale = columns as f64 / (t_end - t_start);
    // Points are at or after t_start: truncation is the floor.
    let column = |t: f64| ((t - t_start) * scale) as i64;
    let mut out = Vec::with_capacity(4 * columns + 4);
    let mut i = 0;
    while i < data.len() {
        let c = column(data[i].0);
        let mut j = i;
        let (mut lo, mut hi) = (i, i);
        while j < data.len() && column(data[j].0) == c {
            if data[j].1 < data[lo].1 {
                lo = j;
            }
            if data[j].1 > data[hi].1 {
                hi = j;
            }
            j += 1;
        }
        let mut picks = [i, lo, hi, j - 1];
        picks.sort_unstable();
        let mut last = usize::MAX;
        for k in picks {
            if k != last {
                out.push(data[k]);
                last = k;
            }
        }
        i = j;
    }
    out
}

fn chart(frame: &mut Frame, area: Rect, spec: &ChartSpec, charts: &Charts, window_s: f64, theme: &Theme) {
    let t_end = charts.latest_t.unwrap_or(window_s).max(window_s);
    let t_start = t_end - window_s;
    let mut title = vec![Span::styled(format!("{} ({}) ", spec.title, spec.unit), theme.bold())];
    let mut datasets = Vec::new();
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    let mut lines = Vec::new();
    // Braille: two dots per column; more points than that only cost drawing time.
    let columns = 2 * area.width as usize;
    for &(kind, idx) in spec.lines {
        let data = charts.series[idx].since(t_start);
        if kind == LineKind::Estimate && !charts.has_estimate && data.is_empty() {
            continue;
        }
        if kind == LineKind::Shadow && data.is_empty() {
            continue;
        }
        for &(_, v) in data {
            lo = lo.min(v);
            hi = hi.max(v);
        }
        lines.push((kind, decimate(data, t_start, t_end, columns)));
    }
    if !lo.is_finite() {
        (lo, hi) = (-1.0, 1.0);
    }
    let pad = ((hi - lo) * 0.05).max(1e-3 * lo.abs().max(hi.abs())).max(1e-6);
    let (lo, hi) = (lo - pad, hi + pad);
    let d = decimals(hi - lo);
    for (kind, data) in &lines {
        let (kind, data) = (*kind, data.as_slice());
        let (marker, style, mark) = line_style(kind, theme);
        let latest = data.last().map_or("–".to_string(), |p| format::fixed(p.1, d));
        title.push(Span::styled(format!(" {mark} {} {latest}", kind.name()), style));
        datasets.push(
            Dataset::default()
                .marker(marker)
                .graph_type(GraphType::Line)
                .style(style)
                .data(data),
        );
    }
    let y_labels = vec![
        Line::from(format::fixed(lo, d)),
        Line::from(format::fixed((lo + hi) / 2.0, d)),
        Line::from(format::fixed(hi, d)),
    ];
    let x_labels = vec![
        Line::from(format!("{t_start:.0} s")),
        Line::from(format!("{t_end:.0} s")),
    ];
    let chart = Chart::new(datasets)
        .block(block(Line::from(title)))
        .legend_position(None)
        .x_axis(
            Axis::default()
                .bounds([t_start, t_end])
                .labels(x_labels)
                .style(theme.dim()),
        )
        .y_axis(Axis::default().bounds([lo, hi]).labels(y_labels).style(theme.dim()));
    frame.render_widget(chart, area);
}

fn draw_run(frame: &mut Frame, area: Rect, app: &App, theme: &Theme) {
    let s = &app.sim;
    let mut lines = Vec::new();
    let origin = if app.attached {
        "attached"
    } else {
        "started by this TUI"
    };
    lines.push(Line::from(vec![
        Span::styled(app.run_name.clone(), theme.bold()),
        Span::raw(format!(" ({origin})")),
    ]));
    if let Some(out) = &app.out_dir {
        lines.push(Line::from(Span::styled(format!("out {}", out.display()), theme.dim())));
    }
    let speed = match s.requested_speed {
        Some(r) => format!("{}× (→ {}×)", num(s.speed), num(r)),
        None => format!("{}×", num(s.speed)),
    };
    lines.push(Line::from(match s.tick {
        Some(_) => format!("t {:.1} s  speed {speed}  overruns {}", s.t, s.overruns),
        None => "waiting for telemetry".to_string(),
    }));
    if let Some(pid) = app.launcher_pid {
        let (label, style) = match &s.pipeline_exit {
            Some(_) => ("exited", theme.liveness(Liveness::Finished)),
            None => ("alive", theme.liveness(Liveness::Alive)),
        };
        lines.push(Line::from(vec![
            Span::raw(format!("{:<14}", Role::Launcher.name())),
            Span::styled(format!("{label:<9}"), style),
            Span::styled(format!(" pid {pid}"), theme.dim()),
        ]));
    }
    for (i, role) in SHOWN_ROLES.iter().enumerate() {
        let l = app.liveness(*role);
        let detail = app.procs[i]
            .as_ref()
            .map(|p| match l {
                // What the process holds, and why (e.g. the controller's dead reckoning).
                Liveness::Degraded => format!(" pid {} tick {}: {}", p.pid, p.tick, p.message),
                _ => format!(" pid {} tick {}", p.pid, p.tick),
            })
            .unwrap_or_default();
        lines.push(Line::from(vec![
            Span::raw(format!("{:<14}", role.name())),
            Span::styled(format!("{:<9}", l.label()), theme.liveness(l)),
            Span::styled(detail, theme.dim()),
        ]));
    }
    if let Some(how) = &s.pipeline_exit {
        lines.push(Line::from(Span::styled(
            format!("pipeline exited: {how}"),
            theme.bold(),
        )));
    }
    frame.render_widget(Paragraph::new(lines).block(block("Run")), area);
}

fn short_name(s: LatencySource) -> &'static str {
    match s {
        LatencySource::ObserverStep => "observer step",
        LatencySource::EndToEnd => "end-to-end",
        LatencySource::PlantTick => "plant tick",
        LatencySource::TruthChannel => "truth channel",
        LatencySource::MeasChannel => "meas channel",
        LatencySource::EstChannel => "est channel",
        LatencySource::CtlChannel => "cmd channel",
    }
}

fn draw_latency_summary(frame: &mut Frame, area: Rect, app: &App, theme: &Theme) {
    let rows = app.latency.panes.iter().map(|p| {
        let st = &p.cum.stats;
        let cells = if st.count == 0 {
            vec!["–".to_string(), "–".to_string(), "–".to_string()]
        } else {
            vec![format::ns(st.p50), format::ns(st.p99), format::ns(st.max)]
        };
        let mut row = vec![short_name(p.source).to_string()];
        row.extend(cells);
        Row::new(row)
    });
    let table = Table::new(
        rows,
        [
            Constraint::Length(14),
            Constraint::Length(8),
            Constraint::Length(8),
            Constraint::Length(8),
        ],
    )
    .header(Row::new(["source", "p50", "p99", "max"]).style(theme.bold()))
    .block(block("Latency, cumulative (tab 3: histograms)"));
    frame.render_widget(table, area);
}

fn diag(m: &[[f64; 3]; 3]) -> String {
    format!("{} {} {}", num(m[0][0]), num(m[1][1]), num(m[2][2]))
}

fn vec3(v: &[f64; 3]) -> String {
    format!("{} {} {}", num(v[0]), num(v[1]), num(v[2]))
}

/// The lines describing a gain set compactly (diagonals; the full matrices are on tab 2).
pub(super) fn gain_lines(set: &GainSet) -> Vec<(String, String)> {
    let g = &set.gains;
    let mut v = vec![("ω_o".into(), vec3(&g.omega_o)), ("λ".into(), vec3(&g.lambda))];
    match set.shown_design() {
        Some(d) => {
            v.push(("ζ_n".into(), vec3(&d.zeta_n)));
            v.push(("ω_c".into(), vec3(&d.omega_c)));
        }
        None => {
            v.push(("K1 diag".into(), diag(&[g.k1[0], g.k1[1], g.k1[2]])));
            v.push(("K1 diag 4-6".into(), diag(&[g.k1[3], g.k1[4], g.k1[5]])));
            v.push(("K2 diag".into(), diag(&g.k2)));
        }
    }
    let (scaling, k5_form) = (g.scaling.name(), g.k5_form.name());
    v.push(("T_b".into(), vec3(&g.t_b)));
    v.push(("K3 diag".into(), format!("{} ({scaling})", diag(&g.k3))));
    v.push(("K4 diag".into(), diag(&g.k4)));
    v.push(("K5 diag".into(), format!("{} ({k5_form})", diag(&g.k5))));
    v.push(("q diag".into(), diag(&g.q)));
    v
}

fn draw_gains_in_use(frame: &mut Frame, area: Rect, app: &App, theme: &Theme) {
    let ed = &app.editor;
    let since = match ed.in_use_tick {
        Some(t) => format!("v{} from tick {t}", ed.in_use_version),
        None => format!("v{} from the start", ed.in_use_version),
    };
    let mut lines = vec![Line::from(Span::styled(since, theme.bold()))];
    if app.sim.tick.is_some() && app.sim.gains_version != ed.in_use_version {
        lines.push(Line::from(Span::styled(
            format!("observer reports v{}", app.sim.gains_version),
            theme.fg(Color::Yellow),
        )));
    }
    for (k, v) in gain_lines(&ed.in_use) {
        lines.push(Line::from(vec![
            Span::styled(format!("{k:<12}"), theme.dim()),
            Span::raw(v),
        ]));
    }
    if ed.is_modified() {
        lines.push(Line::from(Span::styled(
            "draft edited on tab 2, not applied",
            theme.modified(),
        )));
    }
    if let Some(a) = ed.acks.last() {
        let what = if a.accepted { "adopted" } else { "refused" };
        lines.push(Line::from(format!(
            "last ack: v{} {what} at tick {}",
            a.version, a.tick
        )));
    }
    frame.render_widget(Paragraph::new(lines).block(block("Gains in use")), area);
}

#[cfg(test)]
mod tests {
    use super::decimate;

    #[test]
    fn decimation_keeps_the_extremes_of_every_column_in_order() {
        let data: Vec<(f64, f64)> = (0..10_000)
            .map(|k| (k as f64 * 0.01, (k as f64 * 0.37).sin()))
            .collect();
        let d = decimate(&data, 0.0, 100.0, 50);
        assert!(d.len() <= 200, "{}", d.len());
        assert!(d.windows(2).all(|w| w[0].0 < w[1].0));
        for c in 0..50 {
            let (a, b) = (c as f64 * 2.0, (c + 1) as f64 * 2.0);
            let inside = |p: &&(f64, f64)| p.0 >= a && p.0 < b;
            let max_all = data.iter().filter(inside).map(|p| p.1).fold(f64::MIN, f64::max);
            let max_dec = d.iter().filter(inside).map(|p| p.1).fold(f64::MIN, f64::max);
            assert_eq!(max_all, max_dec, "column {c}");
        }
        assert_eq!(d.first(), data.first());
        assert_eq!(d.last(), data.last());
        let few = &data[..100];
        assert_eq!(decimate(few, 0.0, 100.0, 50), few);
    }
}
