//! Drawing: reads the state, never changes it. `draw` lays out the frame: a header with the tabs
//! and the run's state, the selected tab, a footer with the last message and key hints, and the
//! help overlay on top.

mod gains_tab;
mod help;
mod latency_tab;
mod main_tab;
mod tuning_tab;

use crate::input::{self, Tab};
use crate::state::{App, Level, Liveness};
use ratatui::Frame;
use ratatui::layout::{Alignment, Constraint, Layout, Rect};
use ratatui::style::{Color, Modifier, Style};
use ratatui::text::{Line, Span};
use ratatui::widgets::{Paragraph, Tabs, Wrap};

/// Smallest terminal the screens are laid out for.
pub const MIN_WIDTH: u16 = 100;
pub const MIN_HEIGHT: u16 = 30;

/// Colours, or none (`NO_COLOR`): then everything is told apart by text and modifiers alone.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Theme {
    pub color: bool,
}

impl Theme {
    /// Colour unless `NO_COLOR` is set to a non-empty value (https://no-color.org).
    pub fn from_env() -> Self {
        let no_color = std::env::var_os("NO_COLOR").is_some_and(|v| !v.is_empty());
        Self { color: !no_color }
    }

    pub fn fg(&self, c: Color) -> Style {
        if self.color { Style::new().fg(c) } else { Style::new() }
    }

    pub fn bold(&self) -> Style {
        Style::new().add_modifier(Modifier::BOLD)
    }

    pub fn dim(&self) -> Style {
        if self.color {
            Style::new().fg(Color::DarkGray)
        } else {
            Style::new()
        }
    }

    pub fn selected(&self) -> Style {
        Style::new().add_modifier(Modifier::REVERSED)
    }

    pub fn modified(&self) -> Style {
        self.fg(Color::Cyan).add_modifier(Modifier::BOLD)
    }

    pub fn level(&self, l: Level) -> Style {
        match l {
            Level::Info => Style::new(),
            Level::Success => self.fg(Color::Green),
            Level::Error => self.fg(Color::Red).add_modifier(Modifier::BOLD),
        }
    }

    pub fn liveness(&self, l: Liveness) -> Style {
        match l {
            Liveness::Alive => self.fg(Color::Green),
            Liveness::Finished => self.fg(Color::Blue),
            Liveness::Waiting | Liveness::Silent => self.fg(Color::Yellow),
            Liveness::Degraded => self.fg(Color::Yellow).add_modifier(Modifier::BOLD),
            Liveness::Dead | Liveness::Failed => self.fg(Color::Red).add_modifier(Modifier::BOLD),
        }
    }
}

pub fn draw(frame: &mut Frame, app: &App, theme: &Theme) {
    let area = frame.area();
    if area.width < MIN_WIDTH || area.height < MIN_HEIGHT {
        too_small(frame, area);
        return;
    }
    let [header, body, footer] = area.layout(&Layout::vertical([
        Constraint::Length(1),
        Constraint::Fill(1),
        Constraint::Length(2),
    ]));
    draw_header(frame, header, app, theme);
    match app.tab {
        Tab::Main => main_tab::draw(frame, body, app, theme),
        Tab::Gains => gains_tab::draw(frame, body, app, theme),
        Tab::Latency => latency_tab::draw(frame, body, app, theme),
        Tab::Tuning => tuning_tab::draw(frame, body, app, theme),
    }
    draw_footer(frame, footer, app, theme);
    if app.help {
        help::draw(frame, area, theme);
    }
}

fn too_small(frame: &mut Frame, area: Rect) {
    let text = vec![
        Line::from("terminal too small"),
        Line::from(format!(
            "{}×{} here, {MIN_WIDTH}×{MIN_HEIGHT} needed",
            area.width, area.height
        )),
        Line::from("enlarge the window, or q to quit"),
    ];
    let y = area.height.saturating_sub(3) / 2;
    let r = Rect::new(area.x, area.y + y, area.width, 3.min(area.height));
    frame.render_widget(
        Paragraph::new(text)
            .alignment(Alignment::Center)
            .wrap(Wrap { trim: true }),
        r,
    );
}

fn draw_header(frame: &mut Frame, area: Rect, app: &App, theme: &Theme) {
    let [tabs_area, state_area] = area.layout(&Layout::horizontal([Constraint::Length(45), Constraint::Fill(1)]));
    let tabs = Tabs::new(Tab::ALL.iter().map(|t| t.title()))
        .select(app.tab.index())
        .highlight_style(theme.selected().add_modifier(Modifier::BOLD))
        .divider("│");
    frame.render_widget(tabs, tabs_area);

    let mut spans = match &app.replay {
        Some(r) => vec![Span::styled(format!("replay {}", r.source), theme.bold())],
        None => vec![Span::styled(format!("run {}", app.run_name), theme.bold())],
    };
    if app.attached {
        spans.push(Span::raw(" (attached)"));
    }
    if let Some(l) = &app.link {
        spans.push(Span::raw(" │ "));
        if l.up {
            spans.push(Span::styled("link up", theme.fg(Color::Green)));
        } else {
            spans.push(Span::styled(
                "LINK DOWN",
                theme.fg(Color::Red).add_modifier(Modifier::BOLD),
            ));
        }
    }
    match app.sim.tick {
        Some(tick) => spans.push(Span::raw(format!(
            " │ t {:.1} s │ tick {tick} │ {}×",
            app.sim.t,
            crate::format::num(app.sim.speed)
        ))),
        None => spans.push(Span::raw(" │ waiting for telemetry")),
    }
    if app.frozen.is_some() {
        spans.push(Span::raw(" │ "));
        spans.push(Span::styled(
            "FROZEN",
            theme.fg(Color::Cyan).add_modifier(Modifier::BOLD),
        ));
    }
    if app.sim.paused {
        spans.push(Span::raw(" │ "));
        spans.push(Span::styled(
            "PAUSED",
            theme.fg(Color::Yellow).add_modifier(Modifier::BOLD),
        ));
    }
    frame.render_widget(
        Paragraph::new(Line::from(spans)).alignment(Alignment::Right),
        state_area,
    );
}

fn draw_footer(frame: &mut Frame, area: Rect, app: &App, theme: &Theme) {
    let [msg_area, hint_area] = area.layout(&Layout::vertical([Constraint::Length(1), Constraint::Length(1)]));
    if let Some(m) = &app.message {
        let prefix = match m.level {
            Level::Error => "error: ",
            Level::Success => "ok: ",
            Level::Info => "",
        };
        frame.render_widget(
            Paragraph::new(Line::from(Span::styled(
                format!("{prefix}{}", m.text),
                theme.level(m.level),
            ))),
            msg_area,
        );
    }
    let mut spans = Vec::new();
    for (key, what) in input::hints(&app.scopes()) {
        spans.push(Span::styled(key, theme.bold()));
        spans.push(Span::styled(format!(" {what}  "), theme.dim()));
    }
    frame.render_widget(Paragraph::new(Line::from(spans)), hint_area);
}

/// A bordered block with a title, as every pane uses.
pub(crate) fn block<'a>(title: impl Into<Line<'a>>) -> ratatui::widgets::Block<'a> {
    ratatui::widgets::Block::bordered().title(title)
}

#[cfg(test)]
mod tests;
