//! Tab 4, tuning you can judge: the quality figures of the active and the shadow
//! observer per DOF over the chosen window, every gain version with its figures while it was in
//! force, and the sea's spectrum per measured DOF with ω̂_p, ω_o and the scenario's ω_p. Also
//! the frequency-response chart the gains tab shows.

use super::{Theme, block};
use crate::format::num;
use crate::state::App;
use crate::state::tuning::Tuning;
use dp_model::tuning::{DofFigures, Figures, Response};
use ratatui::Frame;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Color, Style};
use ratatui::symbols::Marker;
use ratatui::text::{Line, Span};
use ratatui::widgets::{Axis, Chart, Dataset, GraphType, Paragraph, Row, Table};

const DOFS: [&str; 3] = ["N", "E", "ψ"];

pub fn draw(frame: &mut Frame, area: Rect, app: &App, theme: &Theme) {
    let [quality, versions, spectra] = area.layout(&Layout::vertical([
        Constraint::Length(13),
        Constraint::Length(9),
        Constraint::Fill(1),
    ]));
    draw_quality(frame, quality, app, theme);
    draw_versions(frame, versions, app, theme);
    let cols: [Rect; 3] = spectra.layout(&Layout::horizontal([Constraint::Fill(1); 3]));
    for (i, r) in cols.into_iter().enumerate() {
        draw_spectrum(frame, r, app, theme, i);
    }
}

/// Millimetres or millidegrees: the figures' scale on a DP vessel.
fn scaled(v: Option<f64>, dof: usize) -> String {
    match v {
        Some(v) if dof == 2 => format!("{:.3}", v.to_degrees() * 1000.0),
        Some(v) => format!("{:.2}", v * 1000.0),
        None => "–".into(),
    }
}

fn dof_cells(d: &DofFigures, dof: usize) -> Vec<String> {
    let w = d.innovation.as_ref();
    let acf = w.map_or("–".to_string(), |w| {
        w.acf.iter().map(|r| format!("{r:+.2}")).collect::<Vec<_>>().join(" ")
    });
    vec![
        scaled(d.mean_error, dof),
        scaled(d.rmse, dof),
        scaled(w.map(|w| w.mean), dof),
        scaled(w.map(|w| w.std), dof),
        acf,
        w.map_or("–".into(), |w| {
            format!(
                "{} (Q {:.0})",
                if w.is_white() { "white" } else { "coloured" },
                w.ljung_box()
            )
        }),
    ]
}

fn draw_quality(frame: &mut Frame, area: Rect, app: &App, theme: &Theme) {
    let t = &app.tuning;
    let mut rows = Vec::new();
    let mut add = |who: &str, f: &Option<Figures>, style: Style| {
        for dof in 0..3 {
            let mut cells = vec![format!("{who} {}", DOFS[dof])];
            match f {
                Some(f) => cells.extend(dof_cells(&f.dof[dof], dof)),
                None => cells.extend(std::iter::repeat_n("–".to_string(), 6)),
            }
            rows.push(Row::new(cells).style(style));
        }
    };
    add("active", &t.active_fig, theme.fg(Color::Yellow));
    add("shadow", &t.shadow_fig, theme.fg(Color::Magenta));
    let span = |f: &Option<Figures>| {
        f.as_ref().map_or("no data".to_string(), |f| {
            format!("{:.0} s{}", f.span_s, if f.full { "" } else { " so far" })
        })
    };
    let title = format!(
        "Quality over the last {:.0} s (v cycles; active {}, shadow {}) — mm / mdeg; lags {:?} steps, band ±{}",
        t.window_s(),
        span(&t.active_fig),
        span(&t.shadow_fig),
        dp_model::tuning::LAGS,
        t.active_fig
            .as_ref()
            .and_then(|f| f.dof[0].innovation.as_ref())
            .map_or("–".to_string(), |w| format!("{:.2}", w.band)),
    );
    let table = Table::new(
        rows,
        [
            Constraint::Length(9),
            Constraint::Length(9),
            Constraint::Length(9),
            Constraint::Length(10),
            Constraint::Length(10),
            Constraint::Length(30),
            Constraint::Fill(1),
        ],
    )
    .header(
        Row::new([
            "",
            "mean err",
            "RMSE",
            "innov mean",
            "innov std",
            "innov autocorrelation",
            "whiteness",
        ])
        .style(theme.bold()),
    )
    .block(block(title));
    let [table_area, note_area] = area.layout(&Layout::vertical([Constraint::Fill(1), Constraint::Length(1)]));
    frame.render_widget(table, table_area);
    let note = match (&t.shadow_note, &t.restart) {
        (Some(n), _) => Line::from(Span::styled(format!("shadow: {n}"), theme.fg(Color::Red))),
        (None, Some(r)) => Line::from(Span::styled(
            format!(
                "shadow: {} at tick {} ({} start(s)); {} steps on the draft",
                r.why, r.tick, t.restarts, t.shadow_steps
            ),
            theme.dim(),
        )),
        (None, None) => Line::from(Span::styled("shadow: waiting for the first tick", theme.dim())),
    };
    frame.render_widget(Paragraph::new(note), note_area);
}

fn draw_versions(frame: &mut Frame, area: Rect, app: &App, theme: &Theme) {
    let t = &app.tuning;
    let shown = area.height.saturating_sub(3) as usize;
    let skip = t.versions.len().saturating_sub(shown);
    let tri = |a: Option<[f64; 3]>| match a {
        Some(a) => (0..3).map(|i| scaled(Some(a[i]), i)).collect::<Vec<_>>().join(" / "),
        None => "–".into(),
    };
    let rows = t.versions.iter().skip(skip).map(|v| {
        Row::new(vec![
            format!("v{}", v.version),
            format!("{:.0}–{:.0} s", v.from_t, v.to_t),
            v.omega_o.iter().map(|w| num(*w)).collect::<Vec<_>>().join(" "),
            tri(v.running.mean_error()),
            tri(v.running.rmse()),
            tri(v.running.innovation_std()),
        ])
    });
    let where_ = app
        .out_dir
        .as_ref()
        .map_or(String::new(), |d| format!(" → {}", d.join("tuning.json").display()));
    let table = Table::new(
        rows,
        [
            Constraint::Length(5),
            Constraint::Length(14),
            Constraint::Length(16),
            Constraint::Length(24),
            Constraint::Length(24),
            Constraint::Fill(1),
        ],
    )
    .header(Row::new(["", "in force", "ω_o", "mean err N/E/ψ", "RMSE N/E/ψ", "innov std N/E/ψ"]).style(theme.bold()))
    .block(block(format!(
        "Gain versions of the active observer (mm / mdeg){where_}"
    )));
    frame.render_widget(table, area);
}

/// A vertical marker from `lo` to `hi` at x.
fn marker(x: f64, lo: f64, hi: f64) -> [(f64, f64); 2] {
    [(x, lo), (x, hi)]
}

fn draw_spectrum(frame: &mut Frame, area: Rect, app: &App, theme: &Theme, dof: usize) {
    let t = &app.tuning;
    let Some(p) = &t.peaks[dof] else {
        let have = t.sea[dof].len() as f64 * t.dt;
        frame.render_widget(
            Paragraph::new(format!(
                "{have:.0} s of measurements; the spectrum needs {:.0} s",
                crate::state::tuning::SEA_SEGMENT_S
            ))
            .block(block(format!("Spectrum {}", DOFS[dof]))),
            area,
        );
        return;
    };
    let s = &p.spectrum;
    let pts: Vec<(f64, f64)> = s
        .omega
        .iter()
        .zip(&s.density)
        .filter(|(w, _)| **w >= 0.1 && **w <= dp_model::tuning::SEA_BAND_TO)
        .map(|(w, d)| (*w, *d))
        .collect();
    let hi = pts.iter().map(|p| p.1).fold(0.0f64, f64::max).max(1e-30);
    let omega_o = app.editor.in_use.gains.omega_o[dof];
    let m_peak = marker(p.omega, 0.0, hi);
    let m_o = marker(omega_o, 0.0, hi);
    let m_p = t.scenario_omega_p.map(|w| marker(w, 0.0, hi));
    let mut sets = vec![
        trace(&pts, theme.fg(Color::Gray)),
        trace(&m_peak, theme.fg(Color::Magenta)),
        trace(&m_o, theme.fg(Color::Yellow)),
    ];
    if let Some(m) = &m_p {
        sets.push(trace(m, theme.fg(Color::Green)));
    }
    let title = Line::from(vec![
        Span::styled(format!("Spectrum {} ", DOFS[dof]), theme.bold()),
        Span::styled(
            format!(
                "ω̂_p {:.3}±{:.3}{}",
                p.omega,
                p.half_width,
                if p.significant { "" } else { " (not significant)" }
            ),
            theme.fg(Color::Magenta),
        ),
        Span::styled(format!(" ω_o {}", num(omega_o)), theme.fg(Color::Yellow)),
        Span::styled(
            t.scenario_omega_p.map_or(String::new(), |w| format!(" ω_p {}", num(w))),
            theme.fg(Color::Green),
        ),
    ]);
    let chart = Chart::new(sets)
        .block(block(title))
        .legend_position(None)
        .x_axis(
            Axis::default()
                .bounds([0.1, dp_model::tuning::SEA_BAND_TO])
                .labels(vec![Line::from("0.1"), Line::from("1.55"), Line::from("3 rad/s")])
                .style(theme.dim()),
        )
        .y_axis(
            Axis::default()
                .bounds([0.0, hi * 1.05])
                .labels(vec![Line::from("0"), Line::from(format!("{hi:.1e}"))])
                .style(theme.dim()),
        );
    frame.render_widget(chart, area);
}

/// |η̂/y| and the wave filter |ŷ_w/y| of the gains in use and the draft, for the DOF of the
/// selected column, against log10 ω over 0.01–3 rad/s, with ω_o, ω_c and ω_p marked.
pub fn draw_response(frame: &mut Frame, area: Rect, app: &App, theme: &Theme) {
    let t = &app.tuning;
    let ed = &app.editor;
    let dof = if ed.field().columns() == 3 { ed.col.min(2) } else { 0 };
    if t.response_active.is_empty() {
        frame.render_widget(
            Paragraph::new("no observer set-up known: no response").block(block("Frequency response")),
            area,
        );
        return;
    }
    let line = |r: &[Response], wave: bool| -> Vec<(f64, f64)> {
        r.iter()
            .map(|x| (x.omega.log10(), if wave { x.wave[dof] } else { x.position[dof] }))
            .collect()
    };
    let (a_pos, a_wave) = (line(&t.response_active, false), line(&t.response_active, true));
    let (d_pos, d_wave) = (line(&t.response_draft, false), line(&t.response_draft, true));
    let hi = a_pos
        .iter()
        .chain(&d_pos)
        .chain(&a_wave)
        .chain(&d_wave)
        .map(|p| p.1)
        .fold(1.0f64, f64::max);
    let wo = ed.draft.gains.omega_o[dof];
    let wc = ed.draft.shown_design().map(|d| d.omega_c[dof]);
    let m_o = marker(wo.log10(), 0.0, hi);
    let m_c = wc.map(|w| marker(w.log10(), 0.0, hi));
    let m_p = t.scenario_omega_p.map(|w| marker(w.log10(), 0.0, hi));
    let mut sets = vec![
        trace(&a_pos, theme.fg(Color::Yellow)),
        trace(&a_wave, theme.fg(Color::Yellow)),
        trace(&d_pos, theme.fg(Color::Magenta)),
        trace(&d_wave, theme.fg(Color::Magenta)),
        trace(&m_o, theme.fg(Color::Cyan)),
    ];
    if let Some(m) = &m_c {
        sets.push(trace(m, theme.fg(Color::Blue)));
    }
    if let Some(m) = &m_p {
        sets.push(trace(m, theme.fg(Color::Green)));
    }
    let title = response_title(t, dof, wo, wc, theme);
    let chart = Chart::new(sets)
        .block(block(title))
        .legend_position(None)
        .x_axis(
            Axis::default()
                .bounds([(0.01f64).log10(), 3f64.log10()])
                .labels(vec![
                    Line::from("0.01"),
                    Line::from(format!("{:.2}", 10f64.powf((-2.0 + 3f64.log10()) / 2.0))),
                    Line::from("3 rad/s"),
                ])
                .style(theme.dim()),
        )
        .y_axis(
            Axis::default()
                .bounds([0.0, hi * 1.05])
                .labels(vec![Line::from("0"), Line::from(format!("{hi:.1}"))])
                .style(theme.dim()),
        );
    frame.render_widget(chart, area);
}

/// One line of a chart.
fn trace(data: &[(f64, f64)], style: Style) -> Dataset<'_> {
    Dataset::default()
        .marker(Marker::Braille)
        .graph_type(GraphType::Line)
        .style(style)
        .data(data)
}

/// The response chart's title: |η̂/y| at ω_o for the gains in use and the draft, and the
/// marked frequencies.
fn response_title(t: &Tuning, dof: usize, wo: f64, wc: Option<f64>, theme: &Theme) -> Line<'static> {
    let at = |r: &[Response]| {
        r.iter()
            .min_by(|a, b| (a.omega - wo).abs().total_cmp(&(b.omega - wo).abs()))
            .map_or("–".into(), |x| format!("{:.2}", x.position[dof]))
    };
    Line::from(vec![
        Span::styled(format!("|η̂/y|, |ŷw/y| {} ", DOFS[dof]), theme.bold()),
        Span::styled(format!("in use {}", at(&t.response_active)), theme.fg(Color::Yellow)),
        Span::styled(
            format!(" draft {} @ω_o", at(&t.response_draft)),
            theme.fg(Color::Magenta),
        ),
        Span::styled(format!(" ω_o {}", num(wo)), theme.fg(Color::Cyan)),
        Span::styled(
            wc.map_or(String::new(), |w| format!(" ω_c {}", num(w))),
            theme.fg(Color::Blue),
        ),
        Span::styled(
            t.scenario_omega_p.map_or(String::new(), |w| format!(" ω_p {}", num(w))),
            theme.fg(Color::Green),
        ),
    ])
}
