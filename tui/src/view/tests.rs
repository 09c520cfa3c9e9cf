//! Whole frames on ratatui's TestBackend, compared with insta snapshots (text: colours are not
//! in the snapshot; the NO_COLOR test checks them separately).

use super::*;
use crate::state::gains::Field;
use crate::tests_support::{ack, app, filled_app, tuned_app};
use crate::update::{Action, update};
use ratatui::Terminal;
use ratatui::backend::TestBackend;
use ratatui::crossterm::event::{KeyCode, KeyEvent, KeyModifiers};

fn frame(app: &App, w: u16, h: u16, theme: Theme) -> Terminal<TestBackend> {
    let mut t = Terminal::new(TestBackend::new(w, h)).unwrap();
    t.draw(|f| draw(f, app, &theme)).unwrap();
    t
}

fn press(app: &mut App, code: KeyCode) {
    update(app, Action::Key(KeyEvent::new(code, KeyModifiers::NONE)));
}

const COLOR: Theme = Theme { color: true };

#[test]
fn main_screen() {
    let app = filled_app(180.0);
    insta::assert_snapshot!(frame(&app, 160, 48, COLOR).backend());
}

#[test]
fn main_screen_minimum_size_frozen() {
    let mut app = filled_app(60.0);
    press(&mut app, KeyCode::Char('f'));
    insta::assert_snapshot!(frame(&app, MIN_WIDTH, MIN_HEIGHT, COLOR).backend());
}

#[test]
fn gain_editor() {
    let mut app = filled_app(60.0);
    press(&mut app, KeyCode::Char('2'));
    for _ in 0..3 {
        press(&mut app, KeyCode::Down);
    }
    press(&mut app, KeyCode::Char('+'));
    press(&mut app, KeyCode::Char('a'));
    let sent = app.editor.draft.gains;
    update(&mut app, Action::GainAck(Box::new(ack(1, 412, true, &sent))));
    // A second edit, not applied, that breaks the passivity ordering in sway.
    press(&mut app, KeyCode::Right);
    for _ in 0..8 {
        press(&mut app, KeyCode::Char('-'));
    }
    assert_eq!(app.editor.field(), Field::OmegaC);
    insta::assert_snapshot!(frame(&app, 160, 48, COLOR).backend());
}

#[test]
fn gain_editor_typing() {
    let mut app = filled_app(10.0);
    press(&mut app, KeyCode::Char('2'));
    press(&mut app, KeyCode::Down);
    press(&mut app, KeyCode::Enter);
    for c in "0.45".chars() {
        press(&mut app, KeyCode::Char(c));
    }
    insta::assert_snapshot!(frame(&app, 120, 40, COLOR).backend());
}

#[test]
fn help_overlay() {
    let mut app = filled_app(60.0);
    press(&mut app, KeyCode::Char('?'));
    insta::assert_snapshot!(frame(&app, 160, 48, COLOR).backend());
}

#[test]
fn latency_tab() {
    let mut app = filled_app(60.0);
    press(&mut app, KeyCode::Char('3'));
    insta::assert_snapshot!(frame(&app, 160, 48, COLOR).backend());
}

/// Tab 4 with a shadow that has run 700 s on the gains in use (figures equal, the version
/// table's v0, the spectra with ω̂_p near the rows' 0.8 rad/s wave).
#[test]
fn tuning_tab() {
    let mut app = tuned_app(700.0);
    press(&mut app, KeyCode::Char('4'));
    insta::assert_snapshot!(frame(&app, 160, 48, COLOR).backend());
}

/// The gains tab's frequency-response chart: ω_c surge drafted from 1 to 2.
#[test]
fn gain_editor_frequency_response() {
    let mut app = tuned_app(60.0);
    press(&mut app, KeyCode::Char('2'));
    for _ in 0..3 {
        press(&mut app, KeyCode::Down);
    }
    press(&mut app, KeyCode::Enter);
    press(&mut app, KeyCode::Char('2'));
    press(&mut app, KeyCode::Enter);
    let text = frame(&app, 160, 48, COLOR).backend().to_string();
    assert!(text.contains("in use 0.81 draft 0.58 @ω_o"), "{text}");
    insta::assert_snapshot!(frame(&app, 160, 48, COLOR).backend());
}

#[test]
fn waiting_for_a_run() {
    insta::assert_snapshot!(frame(&app(), 120, 36, COLOR).backend());
}

#[test]
fn terminal_too_small() {
    let t = frame(&filled_app(5.0), 60, 12, COLOR);
    let text = t.backend().to_string();
    assert!(text.contains("terminal too small"), "{text}");
    assert!(text.contains("60×12 here, 100×30 needed"), "{text}");
}

#[test]
fn no_color_uses_no_colour_and_tells_lines_apart_by_marks() {
    let mut app = filled_app(60.0);
    let sent = app.editor.draft.gains;
    update(&mut app, Action::GainAck(Box::new(ack(1, 10, false, &sent))));
    for tab in ['1', '2', '3', '4'] {
        press(&mut app, KeyCode::Char(tab));
        let t = frame(&app, 160, 48, Theme { color: false });
        let buf = t.backend().buffer();
        for cell in buf.content() {
            assert_eq!(cell.fg, Color::Reset, "a colour at {:?} on tab {tab}", cell.symbol());
            assert_eq!(cell.bg, Color::Reset);
        }
        let text = t.backend().to_string();
        if tab == '1' {
            for mark in ["• truth", "· meas", "x est"] {
                assert!(text.contains(mark), "{mark} missing");
            }
        }
    }
    let t = frame(&app, 160, 48, Theme { color: false });
    assert!(t.backend().to_string().contains("error: gains v1 refused"));
}

#[test]
fn resizing_redraws_at_the_new_size() {
    let app = filled_app(30.0);
    let mut t = Terminal::new(TestBackend::new(160, 48)).unwrap();
    t.draw(|f| draw(f, &app, &COLOR)).unwrap();
    t.backend_mut().resize(110, 32);
    t.draw(|f| draw(f, &app, &COLOR)).unwrap();
    let text = t.backend().to_string();
    assert_eq!(text.lines().count(), 32);
    assert!(text.lines().all(|l| l.chars().count() == 112), "{text}");
    assert!(text.contains("North (m)"));
}
