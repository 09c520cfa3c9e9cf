//! The help overlay, generated from the key table ([`crate::input::BINDINGS`]).

use super::{Theme, block};
use crate::input;
use ratatui::Frame;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::text::{Line, Span};
use ratatui::widgets::{Clear, Paragraph};

const KEY_WIDTH: usize = 13;

fn section_lines<'a>(title: &'a str, items: &[(String, &'a str)], theme: &Theme) -> Vec<Line<'a>> {
    let mut lines = vec![Line::from(Span::styled(
        title,
        theme.bold().add_modifier(ratatui::style::Modifier::UNDERLINED),
    ))];
    for (keys, what) in items {
        lines.push(Line::from(vec![
            Span::styled(format!("  {keys:<KEY_WIDTH$}"), theme.bold()),
            Span::raw(*what),
        ]));
    }
    lines.push(Line::from(""));
    lines
}

pub fn draw(frame: &mut Frame, area: Rect, theme: &Theme) {
    let sections = input::help_sections();
    let width_of = |lines: &[Line]| lines.iter().map(Line::width).max().unwrap_or(0) as u16;
    // Two columns: the global keys and the rest on the left, the gain editor's on the right.
    let (mut left, mut right) = (Vec::new(), Vec::new());
    for (title, items) in &sections {
        let lines = section_lines(title, items, theme);
        if *title == input::Scope::Gains.title() || *title == input::Scope::Typing.title() {
            right.extend(lines);
        } else {
            left.extend(lines);
        }
    }
    let (lw, rw) = (width_of(&left), width_of(&right));
    let two_columns = lw + rw + 5 <= area.width;
    let (w, h) = if two_columns {
        (lw + rw + 5, left.len().max(right.len()) as u16 + 2)
    } else {
        (lw.max(rw) + 2, (left.len() + right.len()) as u16 + 2)
    };
    let popup = area.centered(
        Constraint::Length(w.min(area.width)),
        Constraint::Length(h.min(area.height)),
    );
    frame.render_widget(Clear, popup);
    let outer = block("Keys (? or Esc closes)");
    let inner = outer.inner(popup);
    frame.render_widget(outer, popup);
    if two_columns {
        let [l, r] = inner.layout(&Layout::horizontal([Constraint::Length(lw + 2), Constraint::Fill(1)]));
        frame.render_widget(Paragraph::new(left), l);
        frame.render_widget(Paragraph::new(right), r);
    } else {
        left.extend(right);
        frame.render_widget(Paragraph::new(left), inner);
    }
}
