//! The capability polar filling in: `dp capability … --watch` (the study running beside it) and
//! `dp capability watch DIR` (a study elsewhere, e.g. Slurm shards writing into one directory).
//! Reads the study's progress files ([`Watch::read`]) four times a second and draws the static
//! curve, each case's answered directions, and the bracket [held, failed] of each cell being
//! bisected; `q` closes the view.

use anyhow::{Context as _, Result};
use dp_sim::capability::{CellState, Watch};
use ratatui::Frame;
use ratatui::crossterm::event::{self, Event, KeyCode, KeyEventKind, KeyModifiers};
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Color, Modifier, Style};
use ratatui::symbols::Marker;
use ratatui::text::{Line, Span};
use ratatui::widgets::canvas::{Canvas, Circle, Context, Line as Segment};
use ratatui::widgets::{Block, Cell, Gauge, Paragraph, Row, Table};
use std::path::Path;
use std::time::Duration;

/// The static curve's colour, then the cases' (intact first).
const STATIC: Color = Color::Gray;
const CASES: [Color; 8] = [
    Color::Green,
    Color::Yellow,
    Color::Cyan,
    Color::Magenta,
    Color::LightRed,
    Color::LightBlue,
    Color::LightGreen,
    Color::White,
];

fn case_color(i: usize) -> Color {
    CASES[i % CASES.len()]
}

/// What the view shows besides the files: the directory, and how the study beside it ended.
pub struct Status<'a> {
    pub dir: &'a Path,
    /// Set once the study this process runs has ended (its last line, or its error).
    pub outcome: Option<String>,
    pub now_unix_s: f64,
}

/// (x, y) on the polar of a speed from `direction_deg` (relative to the heading, 0 = from
/// ahead, 90 = from starboard): ahead is up, starboard right.
fn at(direction_deg: f64, speed: f64) -> (f64, f64) {
    let a = direction_deg.to_radians();
    (speed * a.sin(), speed * a.cos())
}

/// The speed a cell's curve passes through: its answer, or the speed held so far.
fn shown(c: &CellState) -> Option<f64> {
    match c {
        CellState::Done { limit_m_s, .. } => Some(*limit_m_s),
        _ => None,
    }
}

/// Joins consecutive directions that both have a point (around the circle when the
/// directions go all the way round).
fn curve(ctx: &mut Context, dirs: &[f64], speeds: &[Option<f64>], color: Color) {
    let n = dirs.len();
    let closed = n > 2 && dirs[n - 1] - dirs[0] + (360.0 / n as f64) >= 359.0;
    for i in 0..n {
        let j = if i + 1 < n {
            i + 1
        } else if closed {
            0
        } else {
            break;
        };
        if let (Some(a), Some(b)) = (speeds[i], speeds[j]) {
            let (x1, y1) = at(dirs[i], a);
            let (x2, y2) = at(dirs[j], b);
            ctx.draw(&Segment::new(x1, y1, x2, y2, color));
        }
    }
    for (d, s) in dirs.iter().zip(speeds) {
        if let Some(s) = s {
            let (x, y) = at(*d, *s);
            ctx.draw(&Circle::new(x, y, 0.25, color));
        }
    }
}

fn polar(frame: &mut Frame, area: Rect, w: &Watch) {
    let top = (w.top_m_s / 5.0).ceil().max(1.0) * 5.0;
    // A cell is about twice as tall as wide: scale x so that circles look round.
    let inner_w = area.width.saturating_sub(2).max(1) as f64;
    let inner_h = area.height.saturating_sub(2).max(1) as f64;
    let half_x = (top * 1.1 * inner_w / (2.0 * inner_h)).max(top * 1.1);
    let half_y = (top * 1.1 * 2.0 * inner_h / inner_w).max(top * 1.1);
    let ndir = w.directions_deg.len();
    let canvas = Canvas::default()
        .block(Block::bordered().title(" limiting wind speed (m/s) · up = from ahead, right = from starboard "))
        .marker(Marker::Braille)
        .x_bounds([-half_x, half_x])
        .y_bounds([-half_y, half_y])
        .paint(move |ctx| {
            for r in (1..=(top / 5.0) as usize).map(|k| k as f64 * 5.0) {
                ctx.draw(&Circle::new(0.0, 0.0, r, Color::DarkGray));
                ctx.print(
                    0.3,
                    r,
                    Span::styled(format!("{r:.0}"), Style::new().fg(Color::DarkGray)),
                );
            }
            ctx.layer();
            let statics: Vec<Option<f64>> = w
                .directions_deg
                .iter()
                .map(|d| {
                    w.statics
                        .iter()
                        .find(|s| s.case == w.cases[0] && s.direction_deg == *d)
                        .map(|s| s.limit_m_s)
                })
                .collect();
            curve(ctx, &w.directions_deg, &statics, STATIC);
            for ci in 0..w.cases.len() {
                let color = case_color(ci);
                let speeds: Vec<Option<f64>> = (0..ndir).map(|di| shown(w.cell(ci, di))).collect();
                curve(ctx, &w.directions_deg, &speeds, color);
                // A cell being bisected: its bracket, a radial segment from held to failed.
                for (di, d) in w.directions_deg.iter().enumerate() {
                    if let CellState::Running { held, failed, .. } = w.cell(ci, di) {
                        let lo = held.unwrap_or(0.0);
                        let hi = failed.unwrap_or(w.top_m_s);
                        let (x1, y1) = at(*d, lo);
                        let (x2, y2) = at(*d, hi);
                        ctx.draw(&Segment::new(x1, y1, x2, y2, color));
                    }
                }
            }
        });
    frame.render_widget(canvas, area);
}

/// The per-direction table: the static answer and each case's limit, bracket or dot.
fn table(frame: &mut Frame, area: Rect, w: &Watch) {
    let mut header = vec![Cell::from("dir °"), Cell::from("static").style(Style::new().fg(STATIC))];
    for i in 0..w.cases.len() {
        header.push(Cell::from(key(w, i)).style(Style::new().fg(case_color(i))));
    }
    let rows = w.directions_deg.iter().enumerate().map(|(di, d)| {
        let stat = w
            .statics
            .iter()
            .find(|s| s.case == w.cases[0] && s.direction_deg == *d)
            .map_or("·".to_string(), |s| format!("{:.2}", s.limit_m_s));
        let mut cells = vec![Cell::from(format!("{d:>5.0}")), Cell::from(stat)];
        for ci in 0..w.cases.len() {
            cells.push(Cell::from(match w.cell(ci, di) {
                CellState::Pending => "·".to_string(),
                CellState::Running { held, failed, .. } => format!(
                    "{}–{}",
                    held.map_or("0".into(), |h| format!("{h:.1}")),
                    failed.map_or("…".into(), |f| format!("{f:.1}"))
                ),
                CellState::Done { limit_m_s, .. } => format!("{limit_m_s:.2}"),
            }));
        }
        Row::new(cells)
    });
    let widths: Vec<Constraint> = std::iter::once(Constraint::Length(5))
        .chain((0..=w.cases.len()).map(|_| Constraint::Length(10)))
        .collect();
    let t = Table::new(rows, widths)
        .header(Row::new(header).style(Style::new().add_modifier(Modifier::BOLD)))
        .block(Block::bordered().title(" m/s by direction "));
    frame.render_widget(t, area);
}

fn footer(frame: &mut Frame, area: Rect, w: &Watch, s: &Status) {
    let [gauge, text] = Layout::vertical([Constraint::Length(1), Constraint::Length(1)]).areas(area);
    let all = w.steps_total_expected().max(1);
    let ratio = (w.steps_done as f64 / all as f64).clamp(0.0, 1.0);
    let eta = match (w.finished(), w.eta_s(s.now_unix_s)) {
        (true, _) => "done".to_string(),
        (false, Some(e)) => format!("ETA {}", hms(e)),
        (false, None) => "ETA …".to_string(),
    };
    let label = format!(
        "{}/{} cells · {}/{} bisection steps · shards {}/{} · {eta}",
        w.cells_done(),
        w.cells.len(),
        w.steps_done,
        all,
        w.shards_ended,
        w.shard_count.max(w.shards_seen),
    );
    frame.render_widget(
        Gauge::default()
            .gauge_style(Style::new().fg(Color::Green).bg(Color::Black))
            .ratio(ratio)
            .label(label),
        gauge,
    );
    let line = match &s.outcome {
        Some(o) => format!("{o} · q: close"),
        None => format!("{} · q: close", s.dir.display()),
    };
    frame.render_widget(Paragraph::new(line), text);
}

fn hms(s: f64) -> String {
    let s = s.round() as u64;
    format!("{}:{:02}:{:02}", s / 3600, s / 60 % 60, s % 60)
}

/// One frame: the polar on the left, the table on the right, progress below.
pub fn draw(frame: &mut Frame, w: &Watch, s: &Status) {
    let [main, foot] = Layout::vertical([Constraint::Min(8), Constraint::Length(2)]).areas(frame.area());
    let longest = w.cases.iter().map(|c| c.chars().count()).max().unwrap_or(0) as u16;
    let table_w = (5 + 11 * (w.cases.len() as u16 + 1) + 4)
        .max(longest + 15)
        .min(main.width / 2);
    let [left, right] = Layout::horizontal([Constraint::Min(20), Constraint::Length(table_w)]).areas(main);
    let [top, bottom] =
        Layout::vertical([Constraint::Min(4), Constraint::Length(w.cases.len() as u16 + 3)]).areas(right);
    polar(frame, left, w);
    table(frame, top, w);
    legend(frame, bottom, w);
    footer(frame, foot, w, s);
}

/// A case's column key: `intact`, else F1, F2, … (the legend names them).
fn key(w: &Watch, i: usize) -> String {
    if w.cases[i] == "intact" {
        "intact".into()
    } else {
        format!("F{}", i + usize::from(w.cases[0] != "intact"))
    }
}

/// The colours and keys of the curves, a line each.
fn legend(frame: &mut Frame, area: Rect, w: &Watch) {
    let mut lines = vec![Line::from(Span::styled(
        "━ static   Level 1 static, intact",
        Style::new().fg(STATIC),
    ))];
    for (i, c) in w.cases.iter().enumerate() {
        let k = key(w, i);
        let text = if k == *c {
            format!("━ {k}")
        } else {
            format!("━ {k:<8} {c}")
        };
        lines.push(Line::from(Span::styled(text, Style::new().fg(case_color(i)))));
    }
    frame.render_widget(Paragraph::new(lines).block(Block::bordered().title(" curves ")), area);
}

pub fn now_unix_s() -> f64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}

/// The study so far; None until its progress files appear (it may not have started yet).
fn read(dir: &Path) -> Result<Option<Watch>> {
    if !dir.is_dir() || dp_sim::capability::progress::progress_files(dir)?.is_empty() {
        return Ok(None);
    }
    Ok(Some(Watch::read(dir)?))
}

/// What ended the view.
pub enum Closed {
    /// `q` or Esc.
    Quit,
    /// Ctrl-C: the caller stops the study.
    Interrupt,
}

/// Runs the view on the terminal until `q`; `outcome()` says how a study beside it ended
/// (None while it runs). The terminal is restored on return and on a panic.
pub fn run(dir: &Path, outcome: &dyn Fn() -> Option<String>) -> Result<Closed> {
    let mut terminal = ratatui::init();
    let r = (|| -> Result<Closed> {
        loop {
            let w = read(dir)?;
            let status = Status {
                dir,
                outcome: outcome(),
                now_unix_s: now_unix_s(),
            };
            terminal
                .draw(|f| match &w {
                    Some(w) => draw(f, w, &status),
                    None => f.render_widget(
                        Paragraph::new(format!(
                            "waiting for a study's progress files in {} · q: close",
                            dir.display()
                        )),
                        f.area(),
                    ),
                })
                .context("drawing the capability view")?;
            if event::poll(Duration::from_millis(250)).context("reading the terminal")?
                && let Event::Key(k) = event::read().context("reading the terminal")?
                && k.kind == KeyEventKind::Press
            {
                match k.code {
                    KeyCode::Char('q') | KeyCode::Esc => return Ok(Closed::Quit),
                    KeyCode::Char('c') if k.modifiers.contains(KeyModifiers::CONTROL) => return Ok(Closed::Interrupt),
                    _ => {}
                }
            }
        }
    })();
    ratatui::restore();
    r
}

/// The table as text (`dp capability watch DIR --print`): for a log, a script or a job's
/// output.
pub fn text(w: &Watch, now_unix_s: f64) -> String {
    let mut out = format!("{:>6} {:>8}", "dir", "static");
    for c in &w.cases {
        out.push_str(&format!("  {c:>22}"));
    }
    out.push('\n');
    for (di, d) in w.directions_deg.iter().enumerate() {
        let stat = w
            .statics
            .iter()
            .find(|s| s.case == w.cases[0] && s.direction_deg == *d)
            .map_or("-".to_string(), |s| format!("{:.2}", s.limit_m_s));
        out.push_str(&format!("{d:>6} {stat:>8}"));
        for ci in 0..w.cases.len() {
            let cell = match w.cell(ci, di) {
                CellState::Pending => "pending".to_string(),
                CellState::Running { held, failed, .. } => format!(
                    "bisecting {}..{}",
                    held.map_or("0".into(), |h| format!("{h:.2}")),
                    failed.map_or("?".into(), |f| format!("{f:.2}"))
                ),
                CellState::Done { limit_m_s, limited_by } => format!("{limit_m_s:.2} ({limited_by})"),
            };
            out.push_str(&format!("  {cell:>22}"));
        }
        out.push('\n');
    }
    let eta = match (w.finished(), w.eta_s(now_unix_s)) {
        (true, _) => "done".to_string(),
        (false, Some(e)) => format!("ETA {}", hms(e)),
        (false, None) => "ETA unknown".to_string(),
    };
    out.push_str(&format!(
        "{}/{} cells, {}/{} bisection steps, shards ended {}/{}, {eta}\n",
        w.cells_done(),
        w.cells.len(),
        w.steps_done,
        w.steps_total_expected(),
        w.shards_ended,
        w.shard_count
    ));
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use dp_sim::capability::progress::{Event as P, PROGRESS_FORMAT};
    use dp_sim::sweep::Shard;
    use ratatui::Terminal;
    use ratatui::backend::TestBackend;

    fn write(dir: &Path, name: &str, events: &[P], tail: &str) {
        let mut s: String = events
            .iter()
            .map(|e| serde_json::to_string(e).unwrap() + "\n")
            .collect();
        s.push_str(tail);
        std::fs::write(dir.join(name), s).unwrap();
    }

    fn start(shard: Shard, cells: Vec<usize>) -> P {
        P::Start {
            format: PROGRESS_FORMAT.into(),
            shard,
            cases: vec!["intact".into(), "lost tunnel 1".into()],
            directions_deg: vec![0.0, 90.0, 180.0, 270.0],
            cells,
            steps_per_cell: 4,
            top_m_s: 20.0,
            started_unix_s: 1000.0,
        }
    }

    fn trial(cell: usize, wind: f64, held: bool) -> P {
        P::Trial {
            cell,
            wind_m_s: wind,
            held,
            limited_by: (!held).then(|| "footprint".into()),
        }
    }

    /// Two shards of one study, one ended and one mid-way with a half-written last line: the
    /// fold gives each cell's state, the steps and the ETA, and the view draws them.
    #[test]
    fn two_shards_fold_into_one_polar_and_the_view_draws_it() {
        let tmp = tempfile::tempdir().unwrap();
        let s1 = Shard { index: 1, count: 2 };
        let s2 = Shard { index: 2, count: 2 };
        write(
            tmp.path(),
            "progress-shard-1-of-2.jsonl",
            &[
                start(s1, vec![0, 2, 4, 6]),
                trial(0, 20.0, false),
                trial(0, 10.0, true),
                trial(0, 15.0, false),
                P::Cell {
                    cell: 0,
                    limit_m_s: 12.5,
                    limited_by: "footprint".into(),
                },
                trial(2, 20.0, false),
                P::Cell {
                    cell: 2,
                    limit_m_s: 0.0,
                    limited_by: "heading".into(),
                },
                trial(4, 20.0, true),
                P::Cell {
                    cell: 4,
                    limit_m_s: 20.0,
                    limited_by: "none".into(),
                },
                trial(6, 20.0, true),
                P::Cell {
                    cell: 6,
                    limit_m_s: 20.0,
                    limited_by: "none".into(),
                },
                P::End { wall_clock_s: 50.0 },
            ],
            "",
        );
        write(
            tmp.path(),
            "progress-shard-2-of-2.jsonl",
            &[start(s2, vec![1, 3, 5, 7]), trial(1, 20.0, false), trial(1, 10.0, true)],
            r#"{"event":"trial","cell":1,"wind_m_s":15"#,
        );
        let w = Watch::read(tmp.path()).unwrap();
        assert_eq!(
            w.cell(0, 0),
            &CellState::Done {
                limit_m_s: 12.5,
                limited_by: "footprint".into()
            }
        );
        assert_eq!(
            w.cell(0, 1),
            &CellState::Running {
                held: Some(10.0),
                failed: Some(20.0),
                trials: 2
            }
        );
        assert_eq!(w.cell(0, 3), &CellState::Pending);
        assert_eq!(w.cells_done(), 4);
        // 4 answered cells count 4 steps each, plus 2 trials of cell 1: 18 of 8 × 4.
        assert_eq!((w.steps_done, w.steps_total_expected()), (18, 32));
        assert_eq!((w.shards_seen, w.shards_ended, w.finished()), (2, 1, false));
        // 18 steps in 90 s: 14 left take 70 s.
        assert!((w.eta_s(1090.0).unwrap() - 70.0).abs() < 1e-9);

        let mut term = Terminal::new(TestBackend::new(120, 30)).unwrap();
        let status = Status {
            dir: tmp.path(),
            outcome: None,
            now_unix_s: 1090.0,
        };
        term.draw(|f| draw(f, &w, &status)).unwrap();
        let screen: String = term
            .backend()
            .buffer()
            .content()
            .chunks(120)
            .map(|r| r.iter().map(|c| c.symbol()).collect::<String>() + "\n")
            .collect();
        assert!(screen.contains("limiting wind speed"), "{screen}");
        assert!(screen.contains("12.50"), "the answered cell: {screen}");
        assert!(
            screen.contains("10.0–20.0"),
            "the bracket of the cell being bisected: {screen}"
        );
        assert!(screen.contains("4/8 cells"), "{screen}");
        assert!(screen.contains("ETA 0:01:10"), "{screen}");
        // The braille polar has dots in it (the rings and the curves).
        assert!(
            screen.chars().any(|c| ('\u{2801}'..='\u{28ff}').contains(&c)),
            "{screen}"
        );

        let t = text(&w, 1090.0);
        assert!(
            t.contains("12.50 (footprint)") && t.contains("bisecting 10.00..20.00"),
            "{t}"
        );
    }

    #[test]
    fn a_broken_line_is_named_by_file_and_line() {
        let tmp = tempfile::tempdir().unwrap();
        write(
            tmp.path(),
            "progress.jsonl",
            &[start(Shard::WHOLE, (0..8).collect())],
            "{\"event\":\"bogus\"}\n",
        );
        let e = Watch::read(tmp.path()).unwrap_err().to_string();
        assert!(e.contains("progress.jsonl") && e.contains("line 2"), "{e}");
        // A trial of a cell the study does not have.
        write(
            tmp.path(),
            "progress.jsonl",
            &[start(Shard::WHOLE, (0..8).collect()), trial(99, 5.0, true)],
            "",
        );
        let e = Watch::read(tmp.path()).unwrap_err().to_string();
        assert!(e.contains("line 2") && e.contains("cell 99"), "{e}");
    }
}
