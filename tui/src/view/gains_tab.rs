//! The gain editor: the draft gain set as a table, the selected cell, the draft's problems, the
//! observer's acknowledgements and the gain file.

use super::{Theme, block};
use crate::format::num;
use crate::state::App;
use crate::state::gains::{CellValue, Field, ROWS};
use ratatui::Frame;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::Color;
use ratatui::text::{Line, Span};
use ratatui::widgets::{Cell, Paragraph, Row, Table, TableState, Wrap};

const COLUMNS: [&str; 3] = ["surge / N", "sway / E", "yaw / ψ"];
const TABLE_WIDTH: u16 = 74;

fn cell_text(v: CellValue) -> String {
    match v {
        CellValue::Number(x) => num(x),
        CellValue::Switch(s) => s.to_string(),
        CellValue::Missing => "—".to_string(),
    }
}

pub fn draw(frame: &mut Frame, area: Rect, app: &App, theme: &Theme) {
    let [table_area, side] = area.layout(&Layout::horizontal([
        Constraint::Length(TABLE_WIDTH),
        Constraint::Fill(1),
    ]));
    draw_table(frame, table_area, app, theme);
    let [selected, check, response, acks, files] = side.layout(&Layout::vertical([
        Constraint::Length(5),
        Constraint::Length(7),
        Constraint::Fill(1),
        Constraint::Length(7),
        Constraint::Length(4),
    ]));
    draw_selected(frame, selected, app, theme);
    draw_check(frame, check, app, theme);
    super::tuning_tab::draw_response(frame, response, app, theme);
    draw_acks(frame, acks, app, theme);
    let ed = &app.editor;
    let lines = vec![
        Line::from(format!("from    {}", ed.file.display())),
        Line::from(format!("save to {}", ed.save_to.display())),
    ];
    frame.render_widget(Paragraph::new(lines).block(block("Gain file")), files);
}

fn draw_table(frame: &mut Frame, area: Rect, app: &App, theme: &Theme) {
    let ed = &app.editor;
    let rows = ROWS.iter().enumerate().map(|(r, &field)| {
        let mut cells = vec![Cell::from(field.label())];
        for c in 0..field.columns() {
            let mut text = cell_text(ed.draft.value(field, c));
            let modified = ed.modified(field, c);
            if modified {
                text.push('*');
            }
            let selected = r == ed.row && c == ed.col;
            let style = if selected {
                text = format!("[{text}]");
                theme.selected()
            } else if modified {
                theme.modified()
            } else {
                ratatui::style::Style::new()
            };
            cells.push(Cell::from(Span::styled(text, style)));
        }
        Row::new(cells)
    });
    let title = if ed.is_modified() {
        format!("Gains: draft (* edited; v{} in use)", ed.in_use_version)
    } else {
        format!("Gains: v{} in use", ed.in_use_version)
    };
    let table = Table::new(
        rows,
        [
            Constraint::Length(24),
            Constraint::Length(14),
            Constraint::Length(14),
            Constraint::Length(14),
        ],
    )
    .header(Row::new(std::iter::once("").chain(COLUMNS)).style(theme.bold()))
    .highlight_symbol("▶ ")
    .block(block(title));
    let mut state = TableState::default().with_selected(Some(ed.row));
    frame.render_stateful_widget(table, area, &mut state);
}

fn column_name(field: Field, col: usize) -> &'static str {
    if field.columns() == 1 { "" } else { COLUMNS[col] }
}

fn draw_selected(frame: &mut Frame, area: Rect, app: &App, theme: &Theme) {
    let ed = &app.editor;
    let field = ed.field();
    let col = ed.col;
    let mut lines = vec![Line::from(vec![
        Span::styled(field.label(), theme.bold()),
        Span::raw(format!("  {}", column_name(field, col))),
    ])];
    lines.push(Line::from(format!(
        "draft {}   in use {}",
        cell_text(ed.draft.value(field, col)),
        cell_text(ed.in_use.value(field, col))
    )));
    match &ed.typing {
        Some(t) => lines.push(Line::from(vec![
            Span::raw("new value: "),
            Span::styled(format!("{t}▏"), theme.selected()),
        ])),
        None if field.is_switch() => lines.push(Line::from(Span::styled(
            "Enter or +/- changes the setting",
            theme.dim(),
        ))),
        None => lines.push(Line::from(Span::styled(
            "Enter types a value; +/- step 10 %, >/< 1 %",
            theme.dim(),
        ))),
    }
    frame.render_widget(Paragraph::new(lines).block(block("Selected cell")), area);
}

fn draw_check(frame: &mut Frame, area: Rect, app: &App, theme: &Theme) {
    let c = &app.editor.check;
    let mut lines = Vec::new();
    if c.errors.is_empty() {
        let text = if app.editor.is_modified() {
            "valid: a applies, s saves"
        } else {
            "valid (no edits)"
        };
        lines.push(Line::from(Span::styled(text, theme.fg(Color::Green))));
    }
    for e in &c.errors {
        lines.push(Line::from(Span::styled(
            format!("error: {e}"),
            theme.level(crate::state::Level::Error),
        )));
    }
    for w in &c.warnings {
        lines.push(Line::from(Span::styled(
            format!("warning: {w}"),
            theme.fg(Color::Yellow),
        )));
    }
    frame.render_widget(
        Paragraph::new(lines)
            .wrap(Wrap { trim: false })
            .block(block("Check (errors refuse apply and save)")),
        area,
    );
}

fn draw_acks(frame: &mut Frame, area: Rect, app: &App, theme: &Theme) {
    let ed = &app.editor;
    let mut lines = vec![Line::from(match ed.in_use_tick {
        Some(t) => format!("observer uses v{} from tick {t}", ed.in_use_version),
        None => format!("observer uses v{} (the run's gain file)", ed.in_use_version),
    })];
    for (v, _) in &ed.sent {
        lines.push(Line::from(Span::styled(
            format!("v{v} sent, no answer yet"),
            theme.fg(Color::Yellow),
        )));
    }
    let shown = area.height.saturating_sub(3 + ed.sent.len() as u16) as usize;
    let skip = ed.acks.len().saturating_sub(shown);
    for a in ed.acks.iter().skip(skip).rev() {
        let line = if a.accepted {
            Line::from(Span::styled(
                format!("v{} adopted from tick {}", a.version, a.tick),
                theme.fg(Color::Green),
            ))
        } else {
            Line::from(Span::styled(
                format!("v{} refused: {}", a.version, a.message),
                theme.level(crate::state::Level::Error),
            ))
        };
        lines.push(line);
    }
    frame.render_widget(Paragraph::new(lines).block(block("Observer")), area);
}
