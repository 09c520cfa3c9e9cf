//! Key events and messages in, state and effects out.

use super::*;
use crate::state::gains::{CellValue, Field};
use crate::state::{Level, Liveness, STALE_MS};
use crate::tests_support::{ack, app, filled_app, telemetry};
use dp_msgs::{FixedText, ProcessState, Role};
use ratatui::crossterm::event::{KeyCode, KeyEventKind, KeyModifiers};

fn key(code: KeyCode) -> Action {
    Action::Key(KeyEvent::new(code, KeyModifiers::NONE))
}

fn ch(c: char) -> Action {
    key(KeyCode::Char(c))
}

/// Feeds the keys of `s` (one char each); returns the last effect.
fn typed(app: &mut App, s: &str) -> Option<Effect> {
    let mut last = None;
    for c in s.chars() {
        last = update(app, ch(c));
    }
    last
}

fn select(app: &mut App, field: Field, col: usize) {
    update(app, ch('2'));
    while app.editor.field() != field {
        assert!(
            app.editor.row < crate::state::gains::ROWS.len() - 1,
            "{field:?} not in the table"
        );
        update(app, key(KeyCode::Down));
    }
    for _ in 0..col {
        update(app, key(KeyCode::Right));
    }
    assert_eq!(app.editor.col, col);
}

#[test]
fn step_apply_and_ack_adopts_the_gains_at_the_reported_tick() {
    let mut a = app();
    select(&mut a, Field::OmegaC, 0);
    assert_eq!(update(&mut a, ch('+')).map(|_| ()), None);
    assert_eq!(a.editor.draft.value(Field::OmegaC, 0), CellValue::Number(1.1));
    assert!(a.editor.modified(Field::K2(0), 0));
    let Some(Effect::PublishGains(msg)) = update(&mut a, ch('a')) else {
        panic!("apply must publish");
    };
    assert_eq!(msg.version, 1);
    // K2 starts after ω_o (3), λ (3) and K1 (18).
    assert_eq!(msg.values[24], 1.1);
    assert_eq!(msg.to_gains().unwrap(), a.editor.draft.gains);
    assert_eq!(a.editor.sent.len(), 1);
    let sent = a.editor.draft.gains.clone();
    update(&mut a, Action::GainAck(Box::new(ack(1, 1234, true, &sent))));
    assert!(a.editor.sent.is_empty());
    assert_eq!(a.editor.in_use, a.editor.draft);
    assert_eq!((a.editor.in_use_version, a.editor.in_use_tick), (1, Some(1234)));
    assert!(
        a.editor.in_use.design.is_some(),
        "our own record keeps the design parameters"
    );
    let m = a.message.clone().unwrap();
    assert_eq!(m.level, Level::Success);
    assert!(m.text.contains("from tick 1234"), "{m:?}");
    // The next apply uses a higher version.
    let Some(Effect::PublishGains(msg)) = update(&mut a, ch('a')) else {
        panic!()
    };
    assert_eq!(msg.version, 2);
}

#[test]
fn invalid_gains_are_refused_with_a_message_and_never_sent() {
    let mut a = app();
    // Passivity: ω_c below ω_o.
    select(&mut a, Field::K2(0), 0);
    update(&mut a, key(KeyCode::Enter));
    assert!(typed(&mut a, "0.5").is_none());
    update(&mut a, key(KeyCode::Enter));
    assert_eq!(a.editor.draft.gains.k2[0][0], 0.5);
    assert!(update(&mut a, ch('a')).is_none());
    let m = a.message.clone().unwrap();
    assert_eq!(m.level, Level::Error);
    assert!(m.text.starts_with("refused, not sent: surge: passivity"), "{m:?}");
    assert!(a.editor.sent.is_empty());
    assert!(update(&mut a, ch('s')).is_none(), "an invalid set is not saved either");
    // Non-finite typed values never reach the draft.
    update(&mut a, ch('r'));
    update(&mut a, key(KeyCode::Enter));
    typed(&mut a, "1e999");
    update(&mut a, key(KeyCode::Enter));
    assert!(a.editor.typing.is_some(), "stays in typing mode");
    assert!(a.message.as_ref().unwrap().text.contains("not a finite number"));
    assert_eq!(a.editor.draft, a.editor.in_use);
    update(&mut a, key(KeyCode::Esc));
    assert!(a.editor.typing.is_none());
    // Out of range: K4 diagonal 0.
    select(&mut a, Field::K4(1), 1);
    update(&mut a, key(KeyCode::Enter));
    typed(&mut a, "0");
    update(&mut a, key(KeyCode::Enter));
    assert!(
        a.editor.check.errors.iter().any(|e| e.starts_with("bias.k4[1][1]")),
        "{:?}",
        a.editor.check
    );
    assert!(update(&mut a, ch('a')).is_none());
}

#[test]
fn typing_edits_a_buffer_and_keys_do_not_leak() {
    let mut a = app();
    select(&mut a, Field::Lambda, 2);
    update(&mut a, key(KeyCode::Enter));
    typed(&mut a, "0.39");
    update(&mut a, key(KeyCode::Backspace));
    typed(&mut a, "5");
    assert_eq!(a.editor.typing.as_deref(), Some("0.35"));
    // q, Tab and letters other than e do nothing while typing.
    assert!(update(&mut a, ch('q')).is_none());
    update(&mut a, key(KeyCode::Tab));
    assert_eq!(a.tab, crate::input::Tab::Gains);
    assert_eq!(a.editor.typing.as_deref(), Some("0.35"));
    update(&mut a, key(KeyCode::Enter));
    assert_eq!(a.editor.draft.gains.lambda, [0.4, 0.4, 0.35]);
    // Ctrl-C quits even while typing.
    update(&mut a, key(KeyCode::Enter));
    let e = update(
        &mut a,
        Action::Key(KeyEvent::new(KeyCode::Char('c'), KeyModifiers::CONTROL)),
    );
    assert!(matches!(e, Some(Effect::Quit)));
}

#[test]
fn switches_cycle_and_revert_restores_the_gains_in_use() {
    let mut a = app();
    select(&mut a, Field::Scaling, 0);
    update(&mut a, key(KeyCode::Right));
    assert_eq!(a.editor.col, 0, "a switch has one column");
    update(&mut a, key(KeyCode::Enter));
    assert_eq!(a.editor.draft.value(Field::Scaling, 0), CellValue::Switch("literal"));
    assert!(a.editor.is_modified());
    update(&mut a, ch('r'));
    assert!(!a.editor.is_modified());
}

#[test]
fn quit_help_tabs_and_releases() {
    let mut a = app();
    update(&mut a, ch('?'));
    assert!(a.help);
    update(&mut a, key(KeyCode::Esc));
    assert!(!a.help);
    update(&mut a, ch('?'));
    update(&mut a, ch('?'));
    assert!(!a.help);
    update(&mut a, key(KeyCode::Tab));
    assert_eq!(a.tab, crate::input::Tab::Gains);
    update(&mut a, key(KeyCode::BackTab));
    update(&mut a, key(KeyCode::BackTab));
    assert_eq!(a.tab, crate::input::Tab::Latency);
    let mut release = KeyEvent::new(KeyCode::Char('q'), KeyModifiers::NONE);
    release.kind = KeyEventKind::Release;
    assert!(update(&mut a, Action::Key(release)).is_none());
    assert!(!a.quitting);
    assert!(matches!(update(&mut a, ch('q')), Some(Effect::Quit)));
    assert!(a.quitting);
}

#[test]
fn speed_and_pause_become_run_control() {
    let mut a = filled_app(10.0);
    assert_eq!(a.sim.speed, 10.0);
    let e = update(&mut a, ch(']'));
    assert!(matches!(e, Some(Effect::Control { command: RunCommand::SetSpeed, value }) if value == 20.0));
    // A second press builds on the request, not on the stale telemetry.
    let e = update(&mut a, ch(']'));
    assert!(matches!(e, Some(Effect::Control { command: RunCommand::SetSpeed, value }) if value == 40.0));
    let mut m = telemetry(0.0)[0];
    m.t = 10.1;
    m.speed = 40.0;
    update(&mut a, Action::Telemetry(m));
    assert_eq!(a.sim.requested_speed, None);
    for _ in 0..20 {
        update(&mut a, ch('['));
    }
    assert_eq!(a.sim.requested_speed, Some(MIN_SPEED));
    assert!(matches!(
        update(&mut a, ch('p')),
        Some(Effect::Control {
            command: RunCommand::Pause,
            ..
        })
    ));
    assert!(a.sim.paused);
    assert!(matches!(
        update(&mut a, ch('p')),
        Some(Effect::Control {
            command: RunCommand::Resume,
            ..
        })
    ));
}

#[test]
fn freeze_keeps_the_charts_while_data_arrives() {
    let mut a = filled_app(30.0);
    update(&mut a, ch('f'));
    let frozen = a.shown_charts().clone();
    let mut m = telemetry(0.0)[0];
    m.t = 30.1;
    update(&mut a, Action::Telemetry(m));
    assert_eq!(a.shown_charts(), &frozen);
    assert_eq!(a.charts.latest_t, Some(30.1));
    update(&mut a, ch(' '));
    assert_eq!(a.shown_charts().latest_t, Some(30.1));
    update(&mut a, ch('w'));
    assert_eq!(a.window_s, 300.0);
}

#[test]
fn save_is_an_effect_and_its_outcome_a_message() {
    let mut a = app();
    select(&mut a, Field::Tb, 0);
    update(&mut a, ch('-'));
    let Some(Effect::SaveGains { file, to, gains }) = update(&mut a, ch('s')) else {
        panic!("save must be an effect")
    };
    assert_eq!(file, a.editor.file);
    assert_eq!(to, a.editor.save_to);
    assert_eq!(gains.bias.time_constants_s, [900.0, 1000.0, 1000.0]);
    update(&mut a, Action::Saved(Ok("x.toml".into())));
    assert_eq!(a.message.as_ref().unwrap().level, Level::Success);
    update(&mut a, Action::Saved(Err("disk full".into())));
    assert_eq!(a.message.as_ref().unwrap().text, "not saved: disk full");
}

#[test]
fn acks_of_other_clients_and_refusals() {
    let mut a = app();
    let mut other = a.editor.in_use.gains.clone();
    other.q[0][0] = 0.5;
    update(&mut a, Action::GainAck(Box::new(ack(7, 50, true, &other))));
    assert_eq!(a.editor.in_use.gains.q[0][0], 0.5);
    assert_eq!(a.editor.next_version, 8);
    update(&mut a, Action::GainAck(Box::new(ack(8, 60, false, &other))));
    assert_eq!(a.editor.in_use_version, 7);
    let m = a.message.clone().unwrap();
    assert_eq!(
        (m.level, m.text.as_str()),
        (Level::Error, "gains v8 refused by the observer: K4 must be > 0")
    );
    let mut t = telemetry(0.0)[0];
    t.gains_version = 11;
    update(&mut a, Action::Telemetry(t));
    assert_eq!(a.editor.next_version, 12);
}

#[test]
fn process_liveness_from_status_age_pids_and_states() {
    let mut a = app();
    let status = |state, pid| {
        Box::new(dp_msgs::Status {
            role: Role::Observer,
            pid,
            state,
            tick: 5,
            overruns: 0,
            message: FixedText::new("ok"),
        })
    };
    assert_eq!(a.liveness(Role::Observer), Liveness::Waiting);
    update(
        &mut a,
        Action::Status {
            at_ms: 1000,
            status: status(ProcessState::Running, 42),
        },
    );
    assert_eq!(a.liveness(Role::Observer), Liveness::Alive);
    update(
        &mut a,
        Action::Tick {
            now_ms: 1001 + STALE_MS,
        },
    );
    assert_eq!(a.liveness(Role::Observer), Liveness::Silent);
    assert_eq!(a.known_pids(), vec![42]);
    update(&mut a, Action::PidsAlive(vec![(42, true)]));
    assert_eq!(a.liveness(Role::Observer), Liveness::Alive, "paused, but there");
    update(&mut a, Action::PidsAlive(vec![(42, false)]));
    assert_eq!(a.liveness(Role::Observer), Liveness::Dead);
    update(
        &mut a,
        Action::Status {
            at_ms: 5000,
            status: status(ProcessState::Finished, 42),
        },
    );
    assert_eq!(a.liveness(Role::Observer), Liveness::Finished);
    update(&mut a, Action::PipelineExited("exit status: 0".into()));
    assert_eq!(a.sim.pipeline_exit.as_deref(), Some("exit status: 0"));
}

#[test]
fn latency_messages_and_time_feed_the_panes() {
    let a = filled_app(5.0);
    let p = a.latency.pane(LatencySource::ObserverStep);
    assert_eq!(p.cum.stats.count, 1000);
    assert_eq!(
        p.win.stats.count, 900,
        "the interval received at 0 ms left the 10 s window at 10 s"
    );
    assert!(p.cum.stats.p50 >= 9_000 && p.cum.stats.p99 <= 9_000 * 3);
}
