//! `update(&mut app, action) -> Option<Effect>`: the only place the state changes. Pure: no I/O,
//! no clock; whatever must touch the world (publish, write a file, stop) is returned as an
//! [`Effect`] for the loop to run, and its outcome comes back as an [`Action`].

use crate::format;
use crate::input::{self, Command, Tab};
use crate::state::charts::WINDOWS_S;
use crate::state::gains::{GainSet, ROWS};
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
}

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
            None => ack.gains.to_gains().ok().map(GainSet::from_resolved),
        };
        if let Some(set) = set {
            ed.in_use = set;
        }
        ed.in_use_version = ack.version;
        ed.in_use_tick = Some(ack.tick);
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
    let binding = input::dispatch(&scopes, ev)?;
    match binding.command {
        Command::Quit => {
            app.quitting = true;
            let what = if app.attached {
                "quitting (the run keeps going)"
            } else {
                "stopping the pipeline…"
            };
            app.say(Level::Info, what);
            Some(Effect::Quit)
        }
        Command::ToggleHelp => {
            app.help = !app.help;
            None
        }
        Command::CloseHelp => {
            app.help = false;
            None
        }
        Command::NextTab | Command::PrevTab => {
            let n = Tab::ALL.len();
            let i = app.tab.index();
            let j = if binding.command == Command::NextTab {
                (i + 1) % n
            } else {
                (i + n - 1) % n
            };
            app.tab = Tab::ALL[j];
            None
        }
        Command::ShowTab(t) => {
            app.tab = t;
            None
        }
        Command::Freeze => {
            if app.frozen.take().is_none() {
                app.frozen = Some(app.charts.snapshot(crate::state::charts::MAX_WINDOW_S));
            }
            None
        }
        Command::ChartWindow => {
            let i = WINDOWS_S.iter().position(|w| *w >= app.window_s).unwrap_or(0);
            app.window_s = WINDOWS_S[(i + 1) % WINDOWS_S.len()];
            None
        }
        Command::PauseSim => {
            app.sim.paused = !app.sim.paused;
            let (command, text) = if app.sim.paused {
                (RunCommand::Pause, "pause requested")
            } else {
                (RunCommand::Resume, "resume requested")
            };
            app.say(Level::Info, text);
            Some(Effect::Control { command, value: 0.0 })
        }
        Command::Faster | Command::Slower => {
            let current = app
                .sim
                .requested_speed
                .unwrap_or(if app.sim.speed > 0.0 { app.sim.speed } else { 1.0 });
            let factor = if binding.command == Command::Faster { 2.0 } else { 0.5 };
            let target = (current * factor).clamp(MIN_SPEED, MAX_SPEED);
            app.sim.requested_speed = Some(target);
            app.say(Level::Info, format!("speed {}× requested", format::num(target)));
            Some(Effect::Control {
                command: RunCommand::SetSpeed,
                value: target,
            })
        }
        Command::BarsSource => {
            app.bars_cumulative = !app.bars_cumulative;
            None
        }
        Command::Up | Command::Down | Command::Left | Command::Right => {
            move_selection(app, binding.command);
            None
        }
        Command::StepUp | Command::StepDown | Command::FineUp | Command::FineDown => {
            let fraction = match binding.command {
                Command::StepUp | Command::StepDown => COARSE_STEP,
                _ => FINE_STEP,
            };
            let up = matches!(binding.command, Command::StepUp | Command::FineUp);
            let ed = &mut app.editor;
            let (f, c) = (ed.field(), ed.col);
            ed.draft.step(f, c, fraction, up);
            draft_changed(app);
            None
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
            None
        }
        Command::Type => {
            if let (Some(t), KeyCode::Char(c)) = (app.editor.typing.as_mut(), ev.code)
                && t.len() < 32
            {
                t.push(c);
            }
            None
        }
        Command::Erase => {
            if let Some(t) = app.editor.typing.as_mut() {
                t.pop();
            }
            None
        }
        Command::Cancel => {
            app.editor.typing = None;
            None
        }
        Command::Commit => {
            commit(app);
            None
        }
        Command::Apply => apply(app),
        Command::Save => save(app),
        Command::Revert => {
            let ed = &mut app.editor;
            ed.draft = ed.in_use.clone();
            ed.typing = None;
            draft_changed(app);
            app.say(Level::Info, "edits reverted to the gains in use");
            None
        }
    }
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
    let version = ed.next_version;
    ed.next_version += 1;
    ed.sent.push((version, ed.draft.clone()));
    let msg = GainUpdate::from_gains(version, &ed.draft.gains);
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
    let effect = Effect::SaveGains {
        file: ed.file.clone(),
        to: ed.save_to.clone(),
        gains: Box::new(ed.draft.to_file(&ed.description)),
    };
    app.say(Level::Info, format!("saving to {}…", ed.save_to.display()));
    Some(effect)
}

#[cfg(test)]
mod tests;
