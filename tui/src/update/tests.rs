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
    assert_eq!(msg.gains.k2[0][0], 1.1);
    assert_eq!(msg.gains, a.editor.draft.gains);
    assert_eq!(a.editor.sent.len(), 1);
    let sent = a.editor.draft.gains;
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
    assert_eq!(a.tab, crate::input::Tab::Tuning);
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
    let mut other = a.editor.in_use.gains;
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

/// The shadow observer on rows made by an "active" observer stepped here as the
/// observer process would: a set-up like the S-175's (the low-frequency M, D of the S-175 data set, no crane).
mod shadow {
    use super::*;
    use crate::state::tuning::{TickRow, Tuning};
    use dp_model::observer::Observer;
    use dp_model::sensors::Measurement;
    use dp_model::{Mat3, Vec3};

    fn template(gains: &dp_config::gains::ObserverGains) -> Observer {
        let m = Mat3::new(2.6415e7, 0.0, 0.0, 0.0, 3.9720e7, 1.2129e7, 0.0, 1.2129e7, 7.6400e10);
        let d = Mat3::from_diagonal(&Vec3::new(4.759e5, 3.588e5, 3.442e9));
        Observer::new(gains, m, d, Vec3::zeros(), None).unwrap()
    }

    /// An app with a shadow, and its "observer process".
    fn setup() -> (App, Observer) {
        let mut a = app();
        let g = a.editor.in_use.gains;
        a.tuning = Tuning::new(Some(template(&g)), 0.1, Some(0.8), false);
        a.tuning.set_in_use(&g);
        a.tuning.set_draft(&g);
        (a, template(&g))
    }

    /// Tick k: a measured position with a slow drift, a wave at 0.8 rad/s and a deterministic
    /// "noise"; the truth is the drift plus the wave.
    fn row(active: &mut Observer, k: u64, version: u64) -> TickRow {
        let t = k as f64 * 0.1;
        let truth = [
            0.5 * (t / 40.0).sin(),
            -0.3 * (t / 55.0).cos(),
            0.003 * (t / 70.0).sin(),
        ];
        let wave = 0.08 * (0.8 * t).sin();
        let noise = 0.01 * ((k * 7919 % 101) as f64 / 50.0 - 1.0);
        let meas = Measurement {
            north: truth[0] + wave + noise,
            east: truth[1] + 0.5 * wave - noise,
            heading: truth[2] + 0.001 * wave,
            roll: 0.0,
            pitch: 0.0,
            tension: 0.0,
            ..Measurement::default()
        };
        let ctl = Vec3::new(1.0e4 * (t / 30.0).sin(), 0.0, 0.0);
        let e = active.step(&meas, &ctl, 0.1).unwrap();
        TickRow {
            tick: k,
            t,
            meas,
            ctl_prev: ctl,
            active: Some((e, version)),
            truth: Some([truth[0], truth[1], truth[2], 0.0, 0.0, 0.0]),
        }
    }

    fn feed(a: &mut App, o: &mut Observer, ticks: std::ops::Range<u64>, version: u64) {
        let rows = ticks.map(|k| row(o, k, version)).collect();
        update(a, Action::Rows(rows));
    }

    #[test]
    fn with_the_gains_in_use_the_shadow_is_the_active_observer() {
        let (mut a, mut o) = setup();
        feed(&mut a, &mut o, 0..600, 0);
        let t = &mut a.tuning;
        t.refresh_figures();
        assert_eq!(t.shadow_steps, 600);
        let (af, sf) = (t.active_fig.clone().unwrap(), t.shadow_fig.clone().unwrap());
        assert_eq!(af.n, 300);
        // Same inputs, same gains, same state: the same numbers, bit for bit.
        assert_eq!(af.dof, sf.dof);
        assert!(af.dof[0].rmse.unwrap() > 0.0);
        // The chart has the shadow's line.
        assert_eq!(a.charts.series[crate::state::charts::SHADOW_SERIES].len(), 600);
    }

    #[test]
    fn an_edit_changes_the_shadow_only_and_apply_brings_the_active_to_it() {
        let (mut a, mut o) = setup();
        feed(&mut a, &mut o, 0..300, 0);
        // ω_c in surge 1 → 2 (on the gain rule: K1, K2 follow).
        select(&mut a, Field::OmegaC, 0);
        update(&mut a, key(KeyCode::Enter));
        typed(&mut a, "2");
        update(&mut a, key(KeyCode::Enter));
        assert!(a.editor.check.is_ok(), "{:?}", a.editor.check.errors);
        feed(&mut a, &mut o, 300..900, 0);
        a.tuning.refresh_figures();
        let (af, sf) = (
            a.tuning.active_fig.clone().unwrap(),
            a.tuning.shadow_fig.clone().unwrap(),
        );
        let (ra, rs) = (af.dof[0].rmse.unwrap(), sf.dof[0].rmse.unwrap());
        assert!((ra - rs).abs() > 0.02 * ra, "surge RMSE active {ra}, shadow {rs}");
        // Sway and yaw gains are the same, but surge no longer is; the sway figures stay close.
        let (sa, ss) = (af.dof[1].rmse.unwrap(), sf.dof[1].rmse.unwrap());
        assert!((sa - ss).abs() < 0.02 * sa, "sway RMSE active {sa}, shadow {ss}");
        // Apply: the observer process adopts the draft from tick 900 (the ack), and runs it.
        let Some(Effect::PublishGains(msg)) = update(&mut a, ch('a')) else {
            panic!("nothing sent")
        };
        let sent = msg.gains;
        o.set_gains(&sent).unwrap();
        update(&mut a, Action::GainAck(Box::new(ack(msg.version, 900, true, &sent))));
        feed(&mut a, &mut o, 900..1500, msg.version);
        a.tuning.refresh_figures();
        let (af, sf) = (
            a.tuning.active_fig.clone().unwrap(),
            a.tuning.shadow_fig.clone().unwrap(),
        );
        let (ra2, rs2) = (af.dof[0].rmse.unwrap(), sf.dof[0].rmse.unwrap());
        // One window (30 s) after the change both run the same gains from states that have
        // converged: within 1 %.
        assert!(
            (ra2 - rs2).abs() < 0.01 * rs2,
            "after apply: active {ra2}, shadow {rs2}"
        );
        // The version table has v0 and v1.
        let v: Vec<u64> = a.tuning.versions.iter().map(|v| v.version).collect();
        assert_eq!(v, vec![0, msg.version]);
        assert_eq!(a.tuning.versions[1].from_tick, 900);
        assert!(a.tuning.versions_json().contains("\"from_tick\": 900"));
    }

    #[test]
    fn a_missing_tick_restarts_the_shadow_from_the_active_state_and_says_so() {
        let (mut a, mut o) = setup();
        select(&mut a, Field::OmegaC, 1);
        update(&mut a, ch('-'));
        feed(&mut a, &mut o, 0..100, 0);
        assert_eq!(a.tuning.restarts, 1);
        // Ticks 100–104 lost (the observer process still stepped them).
        for k in 100..105 {
            row(&mut o, k, 0);
        }
        let r = row(&mut o, 105, 0);
        update(&mut a, Action::Rows(vec![r]));
        assert_eq!(a.tuning.restarts, 2);
        let msg = a.message.clone().unwrap().text;
        assert!(msg.contains("ticks 100–104 missing"), "{msg}");
        // The restarted shadow holds the active state: its next step uses it.
        let s = a.tuning.shadow.clone().unwrap();
        let e = r.active.unwrap().0;
        let mut same = template(&a.editor.draft.gains);
        same.restore(&e);
        let next = row(&mut o, 106, 0);
        assert_eq!(
            s.clone().step(&next.meas, &next.ctl_prev, 0.1).unwrap(),
            same.step(&next.meas, &next.ctl_prev, 0.1).unwrap()
        );
        // Revert: the shadow takes the gains in use and the newest active state.
        update(&mut a, Action::Rows(vec![next]));
        update(&mut a, ch('r'));
        assert_eq!(a.tuning.restarts, 3);
        assert_eq!(a.tuning.shadow_gains.as_ref(), Some(&a.editor.in_use.gains));
        feed(&mut a, &mut o, 107..200, 0);
        let last = a.tuning.last_active.unwrap();
        let srow = a.charts.series[crate::state::charts::SHADOW_SERIES].since(19.9);
        assert_eq!(srow.last().map(|p| p.1), Some(last.eta[0]));
    }
}

/// `o` drafts ω_o = ω̂_p where the sea's peak is significant; applied, the version table shows it.
#[test]
fn the_sea_peak_becomes_a_draft_and_its_version_carries_it() {
    let mut a = crate::tests_support::tuned_app(700.0);
    let peaks = a.tuning.suggestion();
    // The rows' motion has its largest wave-frequency component at 0.8 rad/s.
    for w in peaks.iter().flatten() {
        assert!((w - 0.8).abs() < 0.05 * 0.8, "ω̂_p {w}");
    }
    assert!(peaks[0].is_some() && peaks[1].is_some(), "{peaks:?}");
    update(&mut a, ch('o'));
    let d = a.editor.draft.gains.omega_o;
    for i in 0..3 {
        match peaks[i] {
            Some(w) => assert_eq!(d[i], crate::state::gains::round_sig(w)),
            None => assert_eq!(d[i], 0.8),
        }
    }
    assert_eq!(a.tuning.shadow_gains.as_ref().map(|g| g.omega_o), Some(d));
    update(&mut a, ch('2'));
    let Some(Effect::PublishGains(msg)) = update(&mut a, ch('a')) else {
        panic!("nothing sent: {:?}", a.message)
    };
    let sent = msg.gains;
    update(&mut a, Action::GainAck(Box::new(ack(msg.version, 7000, true, &sent))));
    // The first row of the new version, after the ack.
    let e = a.tuning.last_active.unwrap();
    let r = crate::state::tuning::TickRow {
        tick: 7000,
        t: 700.0,
        meas: dp_model::sensors::Measurement {
            north: e.eta[0],
            east: e.eta[1],
            heading: e.eta[2],
            roll: 0.0,
            pitch: 0.0,
            tension: 0.0,
            ..Default::default()
        },
        ctl_prev: dp_model::Vec3::zeros(),
        active: Some((e, msg.version)),
        truth: None,
    };
    update(&mut a, Action::Rows(vec![r]));
    let v = a.tuning.versions.last().unwrap();
    assert_eq!((v.version, v.omega_o), (msg.version, d));
}

/// A replay plays its rows at the speed the wall clock and `--speed` give, pauses, and a seek
/// back replays from the first row, so the figures are those of playing straight to that time.
#[test]
fn replay_plays_pauses_and_seeks() {
    use crate::state::Replay;
    use crate::state::tuning::Tuning;
    use crate::tests_support::{s175_observer, tick_rows};
    let replay_app = || {
        let mut a = app();
        let g = a.editor.in_use.gains;
        a.tuning = Tuning::new(Some(s175_observer(&g)), 0.1, Some(0.8), true);
        a.tuning.set_in_use(&g);
        a.tuning.set_draft(&g);
        a.replay = Some(Replay::new("log.csv".into(), tick_rows(200.0, None), 10.0));
        a
    };
    let mut a = replay_app();
    update(&mut a, Action::Tick { now_ms: 0 });
    update(&mut a, Action::Tick { now_ms: 10_000 });
    // 10 s of wall clock at 10×: rows with t ≤ 100 s.
    assert_eq!(a.replay.as_ref().unwrap().pos, 1001);
    assert_eq!(a.tuning.rows, 1001);
    assert!(a.tuning.shadow_steps == 1001 && a.charts.series[0].len() == 1001);
    // The replay's active observer is the one `dp observe` would run: the same estimate.
    let mut o = s175_observer(&a.editor.in_use.gains);
    let rows = tick_rows(200.0, None);
    let mut last = None;
    for r in &rows[..1001] {
        last = Some(o.step(&r.meas, &r.ctl_prev, 0.1).unwrap());
    }
    assert_eq!(a.tuning.last_active, last);
    update(&mut a, ch('p'));
    update(&mut a, Action::Tick { now_ms: 20_000 });
    assert_eq!(a.replay.as_ref().unwrap().pos, 1001, "paused");
    update(&mut a, ch('p'));
    update(&mut a, Action::Tick { now_ms: 20_100 });
    assert_eq!(a.replay.as_ref().unwrap().pos, 1011);
    // Seek back 60 s (to 41 s): the same figures as a fresh replay played straight to 41 s.
    update(&mut a, ch('{'));
    let mut b = replay_app();
    update(&mut b, Action::Tick { now_ms: 0 });
    update(&mut b, Action::Tick { now_ms: 4_100 });
    assert_eq!(a.replay.as_ref().unwrap().pos, b.replay.as_ref().unwrap().pos);
    a.tuning.refresh_figures();
    b.tuning.refresh_figures();
    assert_eq!(a.tuning.active_fig, b.tuning.active_fig);
    assert_eq!(a.tuning.shadow_fig, b.tuning.shadow_fig);
    assert_eq!(a.tuning.last_active, b.tuning.last_active);
    // Applying in a replay needs no observer process: the replay's active observer adopts it.
    select(&mut a, Field::OmegaC, 0);
    update(&mut a, ch('+'));
    assert!(update(&mut a, ch('a')).is_none(), "nothing is published in a replay");
    assert_eq!(a.editor.in_use_version, 1);
    update(&mut a, Action::Tick { now_ms: 30_000 });
    assert_eq!(a.tuning.versions.last().map(|v| v.version), Some(1));
}

#[test]
fn a_remote_link_that_is_down_refuses_gains_and_names_why_and_up_again_sends_them() {
    let mut a = app();
    select(&mut a, Field::OmegaC, 0);
    update(&mut a, ch('+'));
    update(
        &mut a,
        Action::Link {
            up: false,
            text: "the peer bridge dp run lab on vessel (abc) of run lab is gone".into(),
        },
    );
    let m = a.message.clone().unwrap();
    assert_eq!(m.level, Level::Error);
    assert!(
        m.text.contains("LINK DOWN") && m.text.contains("dp run lab on vessel"),
        "{m:?}"
    );
    assert!(
        update(&mut a, ch('a')).is_none(),
        "nothing is published while the link is down"
    );
    let m = a.message.clone().unwrap();
    assert!(m.text.starts_with("refused, not sent: the link to run"), "{m:?}");
    assert!(a.editor.sent.is_empty(), "a refused set is not waiting for an ack");
    assert!(a.known_pids().is_empty(), "a remote run's pids are not checked here");
    update(
        &mut a,
        Action::Link {
            up: true,
            text: "dp run lab on vessel (abd)".into(),
        },
    );
    let Some(Effect::PublishGains(msg)) = update(&mut a, ch('a')) else {
        panic!("apply publishes once the link is back");
    };
    assert_eq!(msg.version, 1, "the refused apply used no version");
}
