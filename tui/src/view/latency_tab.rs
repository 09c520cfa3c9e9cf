//! The latency histograms: one pane per source with its quantiles, cumulative and over the last
//! N seconds, and a bar histogram in powers of two of nanoseconds.

use super::{Theme, block};
use crate::format;
use crate::state::App;
use crate::state::latency::{LatencyPane, Stats, source_name};
use ratatui::Frame;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::Color;
use ratatui::text::Line;
use ratatui::widgets::{Bar, BarChart, BarGroup, Paragraph, Row, Table};

pub fn draw(frame: &mut Frame, area: Rect, app: &App, theme: &Theme) {
    let rows: [Rect; 4] = area.layout(&Layout::vertical([Constraint::Fill(1); 4]));
    let mut cells = Vec::new();
    for r in rows {
        let [a, b] = r.layout(&Layout::horizontal([Constraint::Fill(1); 2]));
        cells.push(a);
        cells.push(b);
    }
    for (pane, cell) in app.latency.panes.iter().zip(&cells) {
        draw_pane(frame, *cell, pane, app, theme);
    }
    if let Some(last) = cells.get(app.latency.panes.len()) {
        let secs = app.latency.window_ms / 1000;
        let shown = if app.bars_cumulative {
            "cumulative"
        } else {
            "last N seconds"
        };
        let lines = vec![
            Line::from("Interval histograms (ns) from the processes,"),
            Line::from("added into a cumulative and a sliding window."),
            Line::from(format!("all: since the TUI started; last: {secs} s.")),
            Line::from(format!("Bars show: {shown} (c switches).")),
            Line::from("A bar counts samples in [x, 2x);"),
            Line::from("its height is the log of the count."),
        ];
        frame.render_widget(Paragraph::new(lines).style(theme.dim()).block(block("About")), *last);
    }
}

fn stats_row<'a>(name: String, s: &Stats) -> Row<'a> {
    if s.count == 0 {
        return Row::new([
            name,
            "0".into(),
            "–".into(),
            "–".into(),
            "–".into(),
            "–".into(),
            "–".into(),
        ]);
    }
    Row::new([
        name,
        s.count.to_string(),
        format::ns(s.p50),
        format::ns(s.p90),
        format::ns(s.p99),
        format::ns(s.p999),
        format::ns(s.max),
    ])
}

fn draw_pane(frame: &mut Frame, area: Rect, pane: &LatencyPane, app: &App, theme: &Theme) {
    let mut title = source_name(pane.source).to_string();
    if let Some(t) = pane.last_tick {
        title.push_str(&format!(" (to tick {t})"));
    }
    if pane.bad_messages > 0 {
        title.push_str(&format!(" {} undecodable", pane.bad_messages));
    }
    let outer = block(title);
    let inner = outer.inner(area);
    frame.render_widget(outer, area);
    let [table_area, bars_area] = inner.layout(&Layout::vertical([Constraint::Length(3), Constraint::Fill(1)]));
    let secs = app.latency.window_ms / 1000;
    let table = Table::new(
        [
            stats_row("all".into(), &pane.cum.stats),
            stats_row(format!("last {secs} s"), &pane.win.stats),
        ],
        [
            Constraint::Length(9),
            Constraint::Length(8),
            Constraint::Length(8),
            Constraint::Length(8),
            Constraint::Length(8),
            Constraint::Length(8),
            Constraint::Length(8),
        ],
    )
    .header(Row::new(["", "n", "p50", "p90", "p99", "p99.9", "max"]).style(theme.bold()));
    frame.render_widget(table, table_area);

    let summary = if app.bars_cumulative { &pane.cum } else { &pane.win };
    if summary.bars.is_empty() {
        frame.render_widget(Paragraph::new("no samples").style(theme.dim()), bars_area);
        return;
    }
    let bars: Vec<Bar> = summary
        .bars
        .iter()
        .map(|b| {
            // Log heights: the tail, where latency problems live, stays visible next to the mode.
            Bar::default()
                .value(((1.0 + b.count as f64).log10() * 1000.0) as u64)
                .label(Line::from(format::ns_short(b.lower_ns)))
                .text_value(String::new())
        })
        .collect();
    let n = bars.len() as u16;
    // As wide as the pane allows, 1 to 6 columns per bar with a gap of 1.
    let width = (bars_area.width / n.max(1)).saturating_sub(1).clamp(1, 6);
    let chart = BarChart::default()
        .data(BarGroup::default().bars(&bars))
        .bar_width(width)
        .bar_gap(1)
        .bar_style(theme.fg(Color::Cyan));
    frame.render_widget(chart, bars_area);
}
