//! The application state: data only, no drawing and no I/O. [`crate::update`] changes it;
//! [`crate::view`] draws it.

pub mod charts;
pub mod gains;
pub mod latency;
pub mod tuning;

use crate::input::{Scope, Tab};
use charts::Charts;
use dp_config::gains::Gains;
use dp_msgs::{ProcessState, Role};
use gains::{Check, GainSet};
use latency::LatencyPanes;
use std::path::PathBuf;
use tuning::{TickRow, Tuning};

/// A process that sent no status for this long is shown as silent (ms).
pub const STALE_MS: u64 = 3_000;

/// How a process is doing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Liveness {
    /// No status yet.
    Waiting,
    Alive,
    /// Its process exists but it sent no status lately.
    Silent,
    /// Its process is gone without reporting the end.
    Dead,
    Finished,
    Failed,
    /// Running on a fallback in place of a refused input (the controller's dead reckoning).
    Degraded,
}

impl Liveness {
    pub fn label(self) -> &'static str {
        match self {
            Liveness::Waiting => "waiting",
            Liveness::Alive => "alive",
            Liveness::Silent => "silent",
            Liveness::Dead => "DEAD",
            Liveness::Finished => "finished",
            Liveness::Failed => "FAILED",
            Liveness::Degraded => "HOLDING",
        }
    }
}

/// The latest status of one process.
#[derive(Debug, Clone, PartialEq)]
pub struct Proc {
    pub pid: u32,
    pub state: ProcessState,
    pub tick: u64,
    pub overruns: u64,
    pub message: String,
    pub last_seen_ms: u64,
    /// Whether its pid exists (checked by the loop once a second); `None` before the first check.
    pub pid_alive: Option<bool>,
}

impl Proc {
    pub fn liveness(&self, now_ms: u64) -> Liveness {
        match self.state {
            ProcessState::Finished => Liveness::Finished,
            ProcessState::Failed => Liveness::Failed,
            ProcessState::Degraded => Liveness::Degraded,
            _ if self.pid_alive == Some(false) => Liveness::Dead,
            _ if now_ms.saturating_sub(self.last_seen_ms) > STALE_MS && self.pid_alive != Some(true) => {
                Liveness::Silent
            }
            _ => Liveness::Alive,
        }
    }
}

/// The roles whose status the TUI shows.
pub const SHOWN_ROLES: [Role; 4] = Role::PIPELINE;

/// The run as the telemetry reports it.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Sim {
    pub tick: Option<u64>,
    pub t: f64,
    pub speed: f64,
    pub overruns: u64,
    /// Version of the gain set the observer used at the newest tick.
    pub gains_version: u64,
    pub telemetry_rows: u64,
    /// Pause requested by this TUI.
    pub paused: bool,
    /// Speed requested by this TUI, until the telemetry reports it.
    pub requested_speed: Option<f64>,
    /// Set when the pipeline this TUI started has exited: how.
    pub pipeline_exit: Option<String>,
}

/// The outcome of one gain update, as the observer acknowledged it.
#[derive(Debug, Clone, PartialEq)]
pub struct AckRecord {
    pub version: u64,
    pub tick: u64,
    pub accepted: bool,
    pub message: String,
}

/// The gain editor.
#[derive(Debug, Clone, PartialEq)]
pub struct Editor {
    /// The gain file the gains came from (its comments are kept when saving).
    pub file: PathBuf,
    /// Where `s` writes.
    pub save_to: PathBuf,
    pub description: String,
    /// The gains the observer runs with, as far as this TUI knows.
    pub in_use: GainSet,
    pub in_use_version: u64,
    /// First tick of `in_use` (None: since the start).
    pub in_use_tick: Option<u64>,
    /// The edited gains.
    pub draft: GainSet,
    /// The draft's problems, refreshed after each change.
    pub check: Check,
    /// Selected row (index into [`gains::ROWS`]) and value column.
    pub row: usize,
    pub col: usize,
    /// The text being typed into the selected cell.
    pub typing: Option<String>,
    /// Gain sets sent and not yet acknowledged: (version, set).
    pub sent: Vec<(u64, GainSet)>,
    pub next_version: u64,
    /// Acknowledgements, newest last.
    pub acks: Vec<AckRecord>,
}

impl Editor {
    pub fn new(file: PathBuf, save_to: PathBuf, gains: &Gains) -> Self {
        let set = GainSet::from_file(gains);
        Self {
            file,
            save_to,
            description: gains.description.clone(),
            check: set.check(),
            in_use: set.clone(),
            in_use_version: 0,
            in_use_tick: None,
            draft: set,
            row: 0,
            col: 0,
            typing: None,
            sent: Vec::new(),
            next_version: 1,
            acks: Vec::new(),
        }
    }

    pub fn field(&self) -> gains::Field {
        gains::ROWS[self.row]
    }

    /// Whether a cell of the draft differs from the gains in use.
    pub fn modified(&self, field: gains::Field, col: usize) -> bool {
        self.draft.value(field, col) != self.in_use.value(field, col)
    }

    pub fn is_modified(&self) -> bool {
        self.draft != self.in_use
    }
}

/// A one-line message in the footer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Level {
    Info,
    Success,
    Error,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Message {
    pub level: Level,
    pub text: String,
}

/// How the TUI was started.
#[derive(Debug, Clone)]
pub struct Setup {
    pub run_name: String,
    /// Attached to a run someone else started (quitting leaves it running).
    pub attached: bool,
    /// The run's output directory, when known.
    pub out_dir: Option<PathBuf>,
    /// Pid of the `dp run` this TUI started.
    pub launcher_pid: Option<u32>,
    pub gains_file: PathBuf,
    pub save_to: PathBuf,
    pub gains: Gains,
    /// Chart window (s of simulated time).
    pub window_s: f64,
    /// Sliding window of the latency panes (ms).
    pub latency_window_ms: u64,
    /// The shadow observer's set-up ([`Tuning::none`] without one).
    pub tuning: Tuning,
    /// Replay of a logged run instead of a live one (`dp tui --replay`).
    pub replay: Option<Replay>,
}

/// A logged run played back (`dp tui --replay`): the rows, where the playback is, its speed.
#[derive(Debug, Clone, PartialEq)]
pub struct Replay {
    /// What was loaded (shown in the header).
    pub source: String,
    pub rows: Vec<TickRow>,
    /// Next row to play.
    pub pos: usize,
    /// Simulated seconds per wall-clock second.
    pub speed: f64,
    pub paused: bool,
    /// Wall-clock time of the last advance (ms since the TUI started).
    pub last_ms: Option<u64>,
    /// Simulated time reached (s), fractional rows included.
    pub t: f64,
}

impl Replay {
    pub fn new(source: String, rows: Vec<TickRow>, speed: f64) -> Self {
        Self {
            source,
            rows,
            pos: 0,
            speed,
            paused: false,
            last_ms: None,
            t: 0.0,
        }
    }

    /// Index of the first row after simulated time `t` (s).
    pub fn pos_at(&self, t: f64) -> usize {
        self.rows.partition_point(|r| r.t <= t)
    }
}

/// Everything the screen shows.
#[derive(Debug, Clone)]
pub struct App {
    pub run_name: String,
    pub attached: bool,
    pub out_dir: Option<PathBuf>,
    pub tab: Tab,
    pub help: bool,
    pub charts: Charts,
    /// While frozen, the charts show this copy.
    pub frozen: Option<Charts>,
    pub window_s: f64,
    pub latency: LatencyPanes,
    /// Bars of the latency panes: cumulative (true) or the last N seconds.
    pub bars_cumulative: bool,
    /// Status per role of [`SHOWN_ROLES`].
    pub procs: [Option<Proc>; 4],
    /// Pid of the `dp run` this TUI started.
    pub launcher_pid: Option<u32>,
    pub sim: Sim,
    pub editor: Editor,
    pub message: Option<Message>,
    /// Wall-clock time since the TUI started (ms).
    pub now_ms: u64,
    /// Quit was asked for; the loop is shutting down.
    pub quitting: bool,
    /// The shadow observer and the tuning figures.
    pub tuning: Tuning,
    pub replay: Option<Replay>,
    /// When the figures and the sea's peak were last recomputed (ms).
    pub figures_at_ms: Option<u64>,
    pub peaks_at_ms: Option<u64>,
    /// A remote TUI's link to its run (`None`: the run is on this host).
    pub link: Option<LinkState>,
}

/// The state of a remote TUI's link (a Zenoh bridge) to its run.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LinkState {
    pub up: bool,
    /// The peer while up; why while down.
    pub text: String,
}

impl App {
    pub fn new(setup: Setup) -> Self {
        let mut app = Self {
            run_name: setup.run_name,
            attached: setup.attached,
            out_dir: setup.out_dir,
            tab: Tab::Main,
            help: false,
            charts: Charts::default(),
            frozen: None,
            window_s: setup.window_s,
            latency: LatencyPanes::new(setup.latency_window_ms),
            bars_cumulative: false,
            procs: Default::default(),
            launcher_pid: setup.launcher_pid,
            sim: Sim::default(),
            editor: Editor::new(setup.gains_file, setup.save_to, &setup.gains),
            message: None,
            now_ms: 0,
            quitting: false,
            tuning: setup.tuning,
            replay: setup.replay,
            figures_at_ms: None,
            peaks_at_ms: None,
            link: None,
        };
        // The shadow starts with the draft, the replay's active observer with the gains in use.
        let (in_use, draft) = (app.editor.in_use.gains, app.editor.draft.gains);
        app.tuning.set_in_use(&in_use);
        app.tuning.set_draft(&draft);
        app
    }

    /// The scopes whose bindings are active now, in dispatch order.
    pub fn scopes(&self) -> Vec<Scope> {
        if self.editor.typing.is_some() && self.tab == Tab::Gains && !self.help {
            return vec![Scope::Always, Scope::Typing];
        }
        if self.help {
            return vec![Scope::Always, Scope::Help, Scope::Global];
        }
        match self.tab {
            Tab::Main => vec![Scope::Always, Scope::Global],
            Tab::Gains => vec![Scope::Always, Scope::Gains, Scope::Global],
            Tab::Latency => vec![Scope::Always, Scope::Latency, Scope::Global],
            Tab::Tuning => vec![Scope::Always, Scope::Global],
        }
    }

    /// The charts to draw: the frozen copy or the live data.
    pub fn shown_charts(&self) -> &Charts {
        self.frozen.as_ref().unwrap_or(&self.charts)
    }

    pub fn proc(&self, role: Role) -> Option<&Proc> {
        SHOWN_ROLES
            .iter()
            .position(|r| *r == role)
            .and_then(|i| self.procs[i].as_ref())
    }

    pub fn liveness(&self, role: Role) -> Liveness {
        self.proc(role).map_or(Liveness::Waiting, |p| p.liveness(self.now_ms))
    }

    /// The pids the loop should check.
    pub fn known_pids(&self) -> Vec<u32> {
        if self.link.is_some() {
            // A remote run's pids are another host's.
            return Vec::new();
        }
        self.procs.iter().flatten().map(|p| p.pid).filter(|p| *p != 0).collect()
    }

    pub fn say(&mut self, level: Level, text: impl Into<String>) {
        self.message = Some(Message {
            level,
            text: text.into(),
        });
    }
}
