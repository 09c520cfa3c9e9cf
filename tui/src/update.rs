//! `update(&mut app, action) -> Option<Effect>`: the only place the state changes. Pure: no I/O,
//! no clock; whatever must touch the world (publish, write a file, stop) is returned as an
//! [`Effect`] for the loop to run, and its outcome comes back as an [`Action`].

use crate::format;
use crate::input::{self, Command, Tab};
use crate::state::charts::WINDOWS_S;
use crate::state::gains::{GainSet, ROWS};
use crate::state::tuning::TickRow;
use crate::state::{AckRecord, App, Level, Proc, SHOWN_ROLES};
use dp_config::gains::Gains;
use dp_msgs::{GainAck, GainUpdate, LatencySource, RunCommand, Status, Telemetry};
use ratatui::crossterm::event::{KeyCode, KeyEvent};
use std::path::PathBuf;

/// Coarse and fine steps of a gain (fractions of its magnitude).
pub const COARSE_STEP: f64 = 0.10;
pub const FINE_STEP: f64 = 0.01;

/// Slowest and fastest speed factor `[` and `]` ask for.
pub const MIN_SPEED: f64 = 1.0 / 16.0;
pub const MAX_SPEED: f64 = 1024.0;

/// Acknowledgements kept for display.
const MAX_ACKS: usize = 20;

/// Something that happened.
#[derive(Debug, Clone)]
pub enum Action {
    Key(KeyEvent),
    Telemetry(Telemetry),
    /// An interval histogram received at `at_ms` (ms since the TUI started).
    Latency {
        at_ms: u64,
        source: LatencySource,
        tick: u64,
        bytes: Vec<u8>,
    },
    Status {
        at_ms: u64,
        status: Box<Status>,
    },
    GainAck(Box<GainAck>),
    /// Time has passed (ms since the TUI started).
    Tick {
        now_ms: u64,
    },
    /// Which of the known pids exist.
    PidsAlive(Vec<(u32, bool)>),
    /// The pipeline this TUI started has exited.
    PipelineExited(String),
    /// Outcome of [`Effect::SaveGains`].
    Saved(Result<PathBuf, String>),
    /// An effect or the IPC thread failed.
    Failed(String),
    /// Something worth a line in the footer (e.g. "connected").
    Note(String),
    /// Tick rows of the run (measurement, command, estimate, truth), in tick order: the
    /// shadow observer's input.
    Rows(Vec<TickRow>),
    /// A remote TUI's link to its run changed: up (`text`: the peer), or down (`text`: why).
    Link {
        up: bool,
        text: String,
    },
}

/// Something the loop must do.
#[derive(Debug, Clone)]
pub enum Effect {
    Quit,
    PublishGains(Box<GainUpdate>),
    SaveGains {
        /// The file whose comments and layout are kept.
        file: PathBuf,
        to: PathBuf,
        gains: Box<Gains>,
    },
    Control {
        command: RunCommand,
        value: f64,
    },
    /// Write the table of gain versions (`<out>/tuning.json`).
    WriteTuning {
        path: PathBuf,
        text: String,
    },
}

/// How often the quality figures are recomputed (ms of wall-clock time).
pub const FIGURES_EVERY_MS: u64 = 500;
/// How often the sea's peak is re-estimated (ms).
pub const PEAKS_EVERY_MS: u64 = 5_000;
/// Replay seek step (s of simulated time).
pub const SEEK_S: f64 = 60.0;

pub fn update(app: &mut App, action: Action) -> Option<Effect> {
    match action {
        Action::Key(ev) => key(app, &ev),
        Action::Telemetry(m) => {
            telemetry(app, &m);
            None
        }
        Action::Latency {
            at_ms,
            source,
            tick,
            bytes,
        } => {
            if let Err(e) = app.latency.add(at_ms, source, tick, &bytes) {
                app.say(Level::Error, format!("bad latency histogram ({source:?}): {e}"));
            }
            None
        }
        Action::Status { at_ms, status } => {
            status_message(app, at_ms, &status);
            None
        }
        Action::GainAck(ack) => {
            gain_ack(app, &ack);
            None
        }
        Action::Tick { now_ms } => {
            app.now_ms = now_ms;
            app.latency.expire(now_ms);
            advance_replay(app, now_ms);
            refresh_tuning(app, now_ms);
            tuning_file(app)
        }
        Action::Rows(rows) => {
            for r in &rows {
                row(app, r);
            }
            None
        }
        Action::PidsAlive(list) => {
            for p in app.procs.iter_mut().flatten() {
                if let Some((_, alive)) = list.iter().find(|(pid, _)| *pid == p.pid) {
                    p.pid_alive = Some(*alive);
                }
            }
            None
        }
        Action::PipelineExited(how) => {
            app.say(Level::Info, format!("the pipeline has exited: {how}"));
            app.sim.pipeline_exit = Some(how);
            None
        }
        Action::Saved(Ok(path)) => {
            app.say(Level::Success, format!("saved the gains to {}", path.display()));
            None
        }
        Action::Saved(Err(e)) => {
            app.say(Level::Error, format!("not saved: {e}"));
            None
        }
        Action::Failed(e) => {
            app.say(Level::Error, e);
            None
        }
        Action::Note(text) => {
            app.say(Level::Info, text);
            None
        }
        Action::Link { up, text } => {
            if up {
                app.say(Level::Success, format!("link to run {} up: {text}", app.run_name));
            } else {
                app.say(Level::Error, format!("LINK DOWN to run {}: {text}", app.run_name));
            }
            app.link = Some(crate::state::LinkState { up, text });
            None
        }
    }
}

fn telemetry(app: &mut App, m: &Telemetry) {
    app.charts.push(m);
    let s = &mut app.sim;
    s.tick = Some(m.tick);
    s.t = m.t;
    s.speed = m.speed;
    s.overruns = m.overruns;
    s.gains_version = m.gains_version;
    s.telemetry_rows += 1;
    if s.requested_speed.is_some_and(|r| (r - m.speed).abs() <= 1e-6 * r) {
        s.requested_speed = None;
    }
    let ed = &mut app.editor;
    ed.next_version = ed.next_version.max(m.gains_version + 1);
}

fn status_message(app: &mut App, at_ms: u64, s: &Status) {
    let Some(i) = SHOWN_ROLES.iter().position(|r| *r == s.role) else {
        return;
    };
    let pid_alive = app.procs[i]
        .as_ref()
        .filter(|p| p.pid == s.pid)
        .and_then(|p| p.pid_alive);
    app.procs[i] = Some(Proc {
        pid: s.pid,
        state: s.state,
        tick: s.tick,
        overruns: s.overruns,
        message: s.message.as_str().to_string(),
        last_seen_ms: at_ms,
        pid_alive,
    });
}

fn gain_ack(app: &mut App, ack: &GainAck) {
    let ed = &mut app.editor;
    let ours = ed
        .sent
        .iter()
        .position(|(v, _)| *v == ack.version)
        .map(|i| ed.sent.remove(i).1);
    let accepted = ack.accepted != 0;
    let text = ack.message.as_str().to_string();
    ed.next_version = ed.next_version.max(ack.version + 1);
    ed.acks.push(AckRecord {
        version: ack.version,
        tick: ack.tick,
        accepted,
        message: text.clone(),
    });
    if ed.acks.len() > MAX_ACKS {
        ed.acks.remove(0);
    }
    if accepted {
        let set = match ours {
            Some(s) => Some(s),
            None => Some(GainSet::from_resolved(ack.gains.gains)),
        };
        if let Some(set) = set {
            ed.in_use = set;
        }
        ed.in_use_version = ack.version;
        ed.in_use_tick = Some(ack.tick);
        let g = ed.in_use.gains;
        app.tuning.set_in_use(&g);
        app.tuning.note_version_gains(ack.version, g.omega_o);
        app.say(
            Level::Success,
            format!("gains v{} adopted by the observer from tick {}", ack.version, ack.tick),
        );
    } else {
        app.say(
            Level::Error,
            format!("gains v{} refused by the observer: {text}", ack.version),
        );
    }
}

fn key(app: &mut App, ev: &KeyEvent) -> Option<Effect> {
    let scopes = app.scopes();
    let command = input::dispatch(&scopes, ev)?.command;
    match command {
        Command::Quit => Some(quit(app)),
        Command::PauseSim | Command::Faster | Command::Slower if app.replay.is_some() => {
            replay_control(app, command);
            None
        }
        Command::PauseSim | Command::Faster | Command::Slower => Some(run_control(app, command)),
        Command::SeekBack => {
            seek(app, -SEEK_S);
            None
        }
        Command::SeekForward => {
            seek(app, SEEK_S);
            None
        }
        Command::SuggestOmega => {
            suggest_omega(app);
            None
        }
        Command::Up | Command::Down | Command::Left | Command::Right => {
            move_selection(app, command);
            None
        }
        Command::StepUp
        | Command::StepDown
        | Command::FineUp
        | Command::FineDown
        | Command::Edit
        | Command::Type
        | Command::Erase
        | Command::Cancel
        | Command::Commit => {
            edit(app, command, ev.code);
            None
        }
        Command::Apply => apply(app),
        Command::Save => save(app),
        Command::Revert => {
            revert(app);
            None
        }
        Command::ToggleHelp
        | Command::CloseHelp
        | Command::NextTab
        | Command::PrevTab
        | Command::ShowTab(_)
        | Command::Freeze
        | Command::ChartWindow
        | Command::BarsSource
        | Command::QualityWindow => {
            view(app, command);
            None
        }
    }
}

fn quit(app: &mut App) -> Effect {
    app.quitting = true;
    let what = if app.attached {
        "quitting (the run keeps going)"
    } else {
        "stopping the pipeline…"
    };
    app.say(Level::Info, what);
    Effect::Quit
}

/// What the screen shows: help, tab, frozen charts, windows, bar source.
fn view(app: &mut App, command: Command) {
    match command {
        Command::ToggleHelp => app.help = !app.help,
        Command::CloseHelp => app.help = false,
        Command::NextTab | Command::PrevTab => {
            let n = Tab::ALL.len();
            let i = app.tab.index();
            let j = if command == Command::NextTab {
                (i + 1) % n
            } else {
                (i + n - 1) % n
            };
            app.tab = Tab::ALL[j];
        }
        Command::ShowTab(t) => app.tab = t,
        Command::Freeze => {
            app.frozen = match app.frozen.take() {
                Some(_) => None,
                None => Some(app.charts.snapshot(crate::state::charts::MAX_WINDOW_S)),
            };
        }
        Command::ChartWindow => {
            let i = WINDOWS_S.iter().position(|w| *w >= app.window_s).unwrap_or(0);
            app.window_s = WINDOWS_S[(i + 1) % WINDOWS_S.len()];
        }
        Command::BarsSource => app.bars_cumulative = !app.bars_cumulative,
        Command::QualityWindow => {
            let t = &mut app.tuning;
            t.window = (t.window + 1) % dp_model::tuning::WINDOWS_S.len();
            t.refresh_figures();
            let w = t.window_s();
            app.say(Level::Info, format!("quality figures over the last {w:.0} s"));
        }
        _ => {}
    }
}

/// Pause/resume and speed of a replay (no pipeline to ask).
fn replay_control(app: &mut App, command: Command) {
    let Some(r) = app.replay.as_mut() else { return };
    let text = if command == Command::PauseSim {
        r.paused = !r.paused;
        app.sim.paused = r.paused;
        if r.paused { "replay paused" } else { "replay resumed" }.to_string()
    } else {
        let factor = if command == Command::Faster { 2.0 } else { 0.5 };
        r.speed = (r.speed * factor).clamp(MIN_SPEED, MAX_SPEED);
        app.sim.speed = r.speed;
        format!("replay at {}×", format::num(r.speed))
    };
    app.say(Level::Info, text);
}

/// Pause/resume and speed of the running pipeline: a run-control command.
fn run_control(app: &mut App, command: Command) -> Effect {
    if command == Command::PauseSim {
        app.sim.paused = !app.sim.paused;
        let (command, text) = if app.sim.paused {
            (RunCommand::Pause, "pause requested")
        } else {
            (RunCommand::Resume, "resume requested")
        };
        app.say(Level::Info, text);
        return Effect::Control { command, value: 0.0 };
    }
    let current = app
        .sim
        .requested_speed
        .unwrap_or(if app.sim.speed > 0.0 { app.sim.speed } else { 1.0 });
    let factor = if command == Command::Faster { 2.0 } else { 0.5 };
    let target = (current * factor).clamp(MIN_SPEED, MAX_SPEED);
    app.sim.requested_speed = Some(target);
    app.say(Level::Info, format!("speed {}× requested", format::num(target)));
    Effect::Control {
        command: RunCommand::SetSpeed,
        value: target,
    }
}

/// The gain editor's keys: step the selected cell, edit or type into it, commit or cancel.
fn edit(app: &mut App, command: Command, code: KeyCode) {
    match command {
        Command::StepUp | Command::StepDown | Command::FineUp | Command::FineDown => {
            let fraction = match command {
                Command::StepUp | Command::StepDown => COARSE_STEP,
                _ => FINE_STEP,
            };
            let up = matches!(command, Command::StepUp | Command::FineUp);
            let ed = &mut app.editor;
            let (f, c) = (ed.field(), ed.col);
            ed.draft.step(f, c, fraction, up);
            draft_changed(app);
        }
        Command::Edit => {
            let ed = &mut app.editor;
            let f = ed.field();
            if f.is_switch() {
                ed.draft.cycle(f, true);
                draft_changed(app);
            } else {
                ed.typing = Some(String::new());
            }
        }
        Command::Type => {
            if let (Some(t), KeyCode::Char(c)) = (app.editor.typing.as_mut(), code)
                && t.len() < 32
            {
                t.push(c);
            }
        }
        Command::Erase => {
            if let Some(t) = app.editor.typing.as_mut() {
                t.pop();
            }
        }
        Command::Cancel => app.editor.typing = None,
        Command::Commit => commit(app),
        _ => {}
    }
}

/// Drops the edits: the draft back to the gains in use.
fn revert(app: &mut App) {
    let ed = &mut app.editor;
    ed.draft = ed.in_use.clone();
    ed.typing = None;
    draft_changed(app);
    let in_use = app.editor.in_use.gains;
    app.tuning.revert(&in_use);
    let text = if app.tuning.shadow.is_some() {
        "edits reverted to the gains in use; the shadow restarts from the active observer"
    } else {
        "edits reverted to the gains in use"
    };
    app.say(Level::Info, text);
}

fn move_selection(app: &mut App, command: Command) {
    let ed = &mut app.editor;
    match command {
        Command::Up => ed.row = ed.row.saturating_sub(1),
        Command::Down => ed.row = (ed.row + 1).min(ROWS.len() - 1),
        Command::Left => ed.col = ed.col.saturating_sub(1),
        Command::Right => ed.col += 1,
        _ => {}
    }
    ed.col = ed.col.min(ed.field().columns() - 1);
}

fn draft_changed(app: &mut App) {
    app.editor.check = app.editor.draft.check();
    if app.editor.check.is_ok() {
        let g = app.editor.draft.gains;
        app.tuning.set_draft(&g);
    }
}

fn commit(app: &mut App) {
    let ed = &mut app.editor;
    let Some(text) = ed.typing.clone() else {
        return;
    };
    let text = text.trim();
    match text.parse::<f64>() {
        Ok(v) if v.is_finite() => {
            let (f, c) = (ed.field(), ed.col);
            ed.draft.set(f, c, v);
            ed.typing = None;
            draft_changed(app);
            let problems = app.editor.check.errors.len();
            if problems == 0 {
                app.say(Level::Info, format!("set to {}; `a` applies", format::num(v)));
            } else {
                app.say(
                    Level::Error,
                    format!(
                        "set to {}, but the gain set now has {problems} problem(s)",
                        format::num(v)
                    ),
                );
            }
        }
        Ok(v) => app.say(Level::Error, format!("refused: {v} is not a finite number")),
        Err(_) => app.say(Level::Error, format!("refused: `{text}` is not a number")),
    }
}

fn refusal(what: &str, errors: &[String]) -> String {
    let more = if errors.len() > 1 {
        format!(" (+{} more, see the Gains tab)", errors.len() - 1)
    } else {
        String::new()
    };
    format!("{what}: {}{more}", errors.first().map(String::as_str).unwrap_or(""))
}

fn apply(app: &mut App) -> Option<Effect> {
    let ed = &mut app.editor;
    if ed.typing.is_some() {
        return None;
    }
    if !ed.check.is_ok() {
        let text = refusal("refused, not sent", &ed.check.errors);
        app.say(Level::Error, text);
        return None;
    }
    if let Some(l) = app.link.as_ref().filter(|l| !l.up) {
        let text = format!(
            "refused, not sent: the link to run {} is down ({}); apply again once it is back",
            app.run_name, l.text
        );
        app.say(Level::Error, text);
        return None;
    }
    let ed = &mut app.editor;
    let version = ed.next_version;
    ed.next_version += 1;
    ed.sent.push((version, ed.draft.clone()));
    let msg = GainUpdate {
        version,
        gains: ed.draft.gains,
    };
    if app.replay.is_some() {
        // No observer process: the replay's active observer adopts the set from the next row.
        let tick = app.tuning.last_tick.map_or(0, |k| k + 1);
        let ack = GainAck {
            version,
            tick,
            accepted: 1,
            message: dp_msgs::FixedText::new("adopted by the replay's active observer"),
            gains: msg,
        };
        app.tuning.active_version = version;
        gain_ack(app, &ack);
        return None;
    }
    app.say(Level::Info, format!("gains v{version} sent; waiting for the observer"));
    Some(Effect::PublishGains(Box::new(msg)))
}

fn save(app: &mut App) -> Option<Effect> {
    let ed = &app.editor;
    if !ed.check.is_ok() {
        let text = refusal("refused, not saved", &ed.check.errors);
        app.say(Level::Error, text);
        return None;
    }
    let gains = match ed.draft.to_file(&ed.description) {
        Ok(g) => g,
        Err(e) => {
            app.say(Level::Error, format!("refused, not saved: {e}"));
            return None;
        }
    };
    let effect = Effect::SaveGains {
        file: ed.file.clone(),
        to: ed.save_to.clone(),
        gains: Box::new(gains),
    };
    app.say(Level::Info, format!("saving to {}…", ed.save_to.display()));
    Some(effect)
}

/// One tick row: the shadow (and in replay the active observer) steps, the quality windows and
/// the charts take its estimates.
fn row(app: &mut App, r: &TickRow) {
    let (active, shadow, note) = app.tuning.row(r);
    if let Some(e) = &shadow {
        app.charts.push_shadow(
            r.t,
            [e.eta[0], e.eta[1], e.eta[2]],
            [e.crane[0], e.crane[1], e.crane[2]],
        );
    }
    if app.replay.is_some() {
        // The replay has no telemetry: the row is the telemetry.
        let truth = r.truth.unwrap_or([f64::NAN; 6]);
        let m = Telemetry {
            tick: r.tick,
            t: r.t,
            truth: [truth[0], truth[1], truth[2]],
            meas: [r.meas.north, r.meas.east, r.meas.heading],
            est: active.map_or([f64::NAN; 3], |e| [e.eta[0], e.eta[1], e.eta[2]]),
            crane: [truth[3], truth[4], truth[5]],
            est_crane: active.map_or([f64::NAN; 3], |e| [e.crane[0], e.crane[1], e.crane[2]]),
            tension: r.meas.tension,
            wire_length: f64::NAN,
            speed: app.replay.as_ref().map_or(1.0, |p| p.speed),
            overruns: 0,
            gains_version: app.tuning.active_version,
            has_estimate: u32::from(active.is_some()),
        };
        telemetry(app, &m);
    }
    if let Some(n) = note {
        app.say(Level::Info, n);
    }
}

/// Recomputes the quality figures and the sea's peak when they are due.
fn refresh_tuning(app: &mut App, now_ms: u64) {
    if app.figures_at_ms.is_none_or(|t| now_ms >= t + FIGURES_EVERY_MS) {
        app.figures_at_ms = Some(now_ms);
        app.tuning.refresh_figures();
    }
    if app.peaks_at_ms.is_none_or(|t| now_ms >= t + PEAKS_EVERY_MS) {
        app.peaks_at_ms = Some(now_ms);
        app.tuning.refresh_peaks();
    }
}

/// The version table, when it changed and the run has an output directory.
fn tuning_file(app: &mut App) -> Option<Effect> {
    if !app.tuning.versions_dirty {
        return None;
    }
    let dir = app.out_dir.clone()?;
    app.tuning.versions_dirty = false;
    Some(Effect::WriteTuning {
        path: dir.join("tuning.json"),
        text: app.tuning.versions_json(),
    })
}

/// Plays the replay's rows up to the simulated time the wall clock has reached.
fn advance_replay(app: &mut App, now_ms: u64) {
    let Some(rp) = app.replay.as_mut() else {
        return;
    };
    let last = rp.last_ms.replace(now_ms).unwrap_or(now_ms);
    if rp.paused || rp.pos >= rp.rows.len() {
        return;
    }
    if rp.pos == 0 && rp.t == 0.0 {
        rp.t = rp.rows[0].t;
    }
    rp.t += now_ms.saturating_sub(last) as f64 / 1000.0 * rp.speed;
    let end = rp.pos + rp.rows[rp.pos..].partition_point(|r| r.t <= rp.t);
    let rows: Vec<TickRow> = rp.rows[rp.pos..end].to_vec();
    rp.pos = end;
    let finished = end >= rp.rows.len() && !rows.is_empty();
    for r in &rows {
        row(app, r);
    }
    if finished {
        app.tuning.refresh_figures();
        app.tuning.refresh_peaks();
        app.say(Level::Info, "replay: end of the log (`{` seeks back)");
    }
}

/// Moves the replay by `by_s` s: forward plays the rows in between at once; backward starts the
/// observers over from the log's first row and plays up to the new time (the figures are then
/// the same as if it had played there).
fn seek(app: &mut App, by_s: f64) {
    let Some(rp) = app.replay.as_mut() else {
        app.say(Level::Error, "seeking needs a replay (dp tui --replay LOG)");
        return;
    };
    let target = rp.t + by_s;
    let start = if by_s < 0.0 { 0 } else { rp.pos };
    let end = rp.pos_at(target);
    let rows: Vec<TickRow> = rp.rows[start..end].to_vec();
    rp.pos = end;
    rp.t = target.max(rp.rows.first().map_or(0.0, |r| r.t));
    if by_s < 0.0 {
        let t = &app.tuning;
        let mut fresh = crate::state::tuning::Tuning::new(t.template.clone(), t.dt, t.scenario_omega_p, true);
        fresh.window = t.window;
        let (in_use, draft) = (app.editor.in_use.gains, app.editor.draft.gains);
        fresh.set_in_use(&in_use);
        fresh.set_draft(&draft);
        fresh.active_version = app.editor.in_use_version;
        app.tuning = fresh;
        app.charts = Default::default();
    }
    for r in &rows {
        row(app, r);
    }
    app.tuning.refresh_figures();
    let t = app.replay.as_ref().map_or(0.0, |r| r.t);
    app.say(Level::Info, format!("replay at t {t:.1} s"));
}

/// Offers ω_o = ω̂_p as the draft in every DOF with a significant sea peak.
fn suggest_omega(app: &mut App) {
    app.tuning.refresh_peaks();
    let s = app.tuning.suggestion();
    if s.iter().all(Option::is_none) {
        app.say(
            Level::Error,
            "no significant sea peak yet (10 min of measurements give the best estimate)",
        );
        return;
    }
    let mut parts = Vec::new();
    for (i, w) in s.iter().enumerate() {
        if let Some(w) = w {
            let w = crate::state::gains::round_sig(*w);
            app.editor.draft.set(crate::state::gains::Field::OmegaO, i, w);
            parts.push(format!("{} {}", ["surge", "sway", "yaw"][i], format::num(w)));
        }
    }
    draft_changed(app);
    let problems = app.editor.check.errors.len();
    let text = format!(
        "draft ω_o = ω̂_p: {} rad/s{}; the shadow runs it, `a` applies",
        parts.join(", "),
        if problems > 0 {
            format!(" ({problems} problem(s): see the Gains tab)")
        } else {
            String::new()
        }
    );
    app.say(if problems > 0 { Level::Error } else { Level::Info }, text);
}

#[cfg(test)]
mod tests;
