//! The runtime: one loop owns the state. One channel carries every [`Action`] — key presses from
//! the input thread, samples from the IPC thread — and the loop drains it, runs the effects
//! `update` returns, and draws at a fixed rate (never once per message). On the way out it stops
//! the pipeline it started, closes its iceoryx2 node and restores the terminal ([`Screen`]
//! also restores it on a panic of the loop's thread, and keeps stderr off the frames).

use crate::gainfile;
use crate::ipc::{self, Outgoing};
use crate::pipeline::{Pipeline, describe, pid_alive};
use crate::state::{App, Level};
use crate::terminal::Screen;
use crate::update::{Action, Effect, update};
use crate::view::{self, Theme};
use anyhow::{Result, anyhow};
use dp_msgs::RunCommand;
use ratatui::Terminal;
use ratatui::backend::Backend;
use ratatui::crossterm::event::{self, Event, KeyEventKind};
use std::sync::atomic::{AtomicI32, Ordering};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, Sender};
use std::time::{Duration, Instant};

/// How long `dp run` may take to stop after `Stop` before it gets SIGTERM (and as long again
/// before SIGKILL).
pub const STOP_GRACE: Duration = Duration::from_secs(10);

/// A signal that asks the TUI to quit (SIGTERM, SIGHUP, SIGINT), 0 if none.
static QUIT_SIGNAL: AtomicI32 = AtomicI32::new(0);

extern "C" fn on_signal(sig: libc::c_int) {
    QUIT_SIGNAL.store(sig, Ordering::SeqCst);
}

fn install_signal_handlers() {
    for sig in [libc::SIGTERM, libc::SIGHUP, libc::SIGINT] {
        // SAFETY: the handler only stores to an atomic, which is async-signal-safe.
        unsafe {
            libc::signal(sig, on_signal as *const () as libc::sighandler_t);
        }
    }
}

/// A TUI session.
pub struct Session {
    pub app: App,
    pub theme: Theme,
    /// Redraws per second.
    pub fps: f64,
    /// The pipeline this TUI started (None: attached).
    pub pipeline: Option<Pipeline>,
    /// Where the run is: `None` is the run `app.run_name` on this host; a remote TUI gives its
    /// private domain and its link.
    pub target: Option<ipc::Target>,
}

/// Runs the effect and whatever its outcome leads to; true when the loop must quit.
fn execute(app: &mut App, effect: Effect, out: &Sender<Outgoing>) -> bool {
    let mut next = Some(effect);
    while let Some(e) = next.take() {
        let outcome = match e {
            Effect::Quit => return true,
            Effect::PublishGains(g) => out.send(Outgoing::Gains(g)).err().map(|_| "the IPC thread has stopped"),
            Effect::Control { command, value } => out
                .send(Outgoing::Control(command, value))
                .err()
                .map(|_| "the IPC thread has stopped"),
            Effect::WriteTuning { path, text } => {
                if let Err(e) = std::fs::write(&path, text) {
                    next = update(app, Action::Failed(format!("writing {}: {e}", path.display())));
                }
                None
            }
            Effect::SaveGains { file, to, gains } => {
                let r = gainfile::save(&file, &to, &gains)
                    .map(|()| to)
                    .map_err(|e| e.to_string());
                next = update(app, Action::Saved(r));
                None
            }
        };
        if let Some(why) = outcome {
            next = update(app, Action::Failed(format!("not sent: {why}")));
        }
    }
    false
}

/// What the loop needs besides the state.
pub struct LoopIo<'a> {
    pub actions: &'a Receiver<Action>,
    pub out: &'a Sender<Outgoing>,
    pub start: Instant,
}

/// The loop: returns when quit was asked for (a key, a signal) or the action channel closed.
pub fn run_loop<B: Backend>(
    terminal: &mut Terminal<B>,
    app: &mut App,
    theme: &Theme,
    fps: f64,
    io: &LoopIo,
    mut pipeline: Option<&mut Pipeline>,
) -> Result<()> {
    let period = Duration::from_secs_f64(1.0 / fps);
    let mut next_draw = Instant::now();
    let mut next_pid_check = Instant::now();
    loop {
        let timeout = next_draw.saturating_duration_since(Instant::now());
        let first = match io.actions.recv_timeout(timeout) {
            Ok(a) => Some(a),
            Err(RecvTimeoutError::Timeout) => None,
            Err(RecvTimeoutError::Disconnected) => return Ok(()),
        };
        // Everything already waiting, then draw: a burst of samples costs one frame.
        for a in first.into_iter().chain(io.actions.try_iter()) {
            if let Some(e) = update(app, a)
                && execute(app, e, io.out)
            {
                return Ok(());
            }
        }
        let sig = QUIT_SIGNAL.load(Ordering::SeqCst);
        if sig != 0 {
            app.quitting = true;
            app.say(Level::Info, format!("signal {sig}: quitting"));
            return Ok(());
        }
        let now = Instant::now();
        if now < next_draw {
            continue;
        }
        update(
            app,
            Action::Tick {
                now_ms: io.start.elapsed().as_millis() as u64,
            },
        );
        if now >= next_pid_check {
            next_pid_check = now + Duration::from_secs(1);
            let alive = app.known_pids().into_iter().map(|p| (p, pid_alive(p))).collect();
            update(app, Action::PidsAlive(alive));
            if let Some(p) = pipeline.as_deref_mut()
                && app.sim.pipeline_exit.is_none()
                && let Some(st) = p.poll()
            {
                update(app, Action::PipelineExited(describe(&st)));
            }
        }
        terminal
            .draw(|f| view::draw(f, app, theme))
            .map_err(|e| anyhow!("drawing: {e}"))?;
        next_draw += period;
        if next_draw < now {
            next_draw = now + period;
        }
    }
}

fn spawn_input_thread(tx: Sender<Action>) {
    std::thread::Builder::new()
        .name("dp-tui-input".into())
        .spawn(move || {
            loop {
                match event::read() {
                    // Key presses only: some terminals also report repeats and releases.
                    Ok(Event::Key(k)) if k.kind == KeyEventKind::Press => {
                        if tx.send(Action::Key(k)).is_err() {
                            return;
                        }
                    }
                    // Resizes need nothing: the next frame is drawn at the new size.
                    Ok(_) => {}
                    Err(e) => {
                        let _ = tx.send(Action::Failed(format!("terminal input: {e}")));
                        return;
                    }
                }
            }
        })
        .expect("spawning the input thread");
}

/// The TUI's screen, with its session log in the run's output directory when there is one
/// (kept), else in the temporary directory (removed once its lines are on stderr).
fn enter_screen(app: &App, tx: Sender<Action>) -> Result<(Screen, ratatui::DefaultTerminal)> {
    let (log, keep) = match &app.out_dir {
        Some(dir) if dir.is_dir() => (dir.join("tui.log"), true),
        _ => (
            std::env::temp_dir().join(format!("dp-tui-{}.log", std::process::id())),
            false,
        ),
    };
    Screen::enter(&log, keep, tx)
}

/// Runs the TUI until quit. Whatever ends the loop (a key, a signal, an error), the pipeline it
/// started is stopped and the terminal restored.
pub fn run(session: Session) -> Result<()> {
    let Session {
        mut app,
        theme,
        fps,
        mut pipeline,
        target,
    } = session;
    install_signal_handlers();
    let start = Instant::now();
    let (tx, rx) = mpsc::channel();
    let (out_tx, out_rx) = mpsc::channel();
    // A replay has no run to talk to.
    let ipc_thread = match app.replay {
        None => {
            let target = match target {
                Some(t) => t,
                None => ipc::Target::local(&app.run_name)?,
            };
            Some(ipc::spawn(target, app.run_name.clone(), start, tx.clone(), out_rx)?)
        }
        Some(_) => None,
    };
    let (screen, mut terminal) = enter_screen(&app, tx.clone())?;
    spawn_input_thread(tx);
    let io = LoopIo {
        actions: &rx,
        out: &out_tx,
        start,
    };
    let result = run_loop(&mut terminal, &mut app, &theme, fps, &io, pipeline.as_mut());

    // Stop the run this TUI started (the launcher stops its processes in order), then close
    // this node before the launcher cleans up: it cannot while another node is alive.
    let running = pipeline.as_mut().is_some_and(|p| p.poll().is_none());
    if running {
        let _ = out_tx.send(Outgoing::Control(RunCommand::Stop, 0.0));
        app.quitting = true;
        app.say(Level::Info, "stopping the pipeline…");
        let _ = terminal.draw(|f| view::draw(f, &app, &theme));
    }
    let _ = out_tx.send(Outgoing::Close);
    if let Some(t) = ipc_thread {
        let _ = t.join();
    }
    if let Some(dir) = &app.out_dir
        && !app.tuning.versions.is_empty()
    {
        let path = dir.join("tuning.json");
        if let Err(e) = std::fs::write(&path, app.tuning.versions_json()) {
            eprintln!("dp tui: warning: writing {}: {e}", path.display());
        }
    }
    let mut exit = None;
    if running && let Some(p) = pipeline.as_mut() {
        exit = Some(p.stop(STOP_GRACE));
    }
    drop(screen);
    if let Some(p) = pipeline.as_mut() {
        let st = exit.or_else(|| p.poll());
        eprintln!(
            "dp tui: pipeline {} {} (its output: {})",
            app.run_name,
            st.map_or("state unknown".to_string(), |s| describe(&s)),
            p.log.display()
        );
        if let Err(e) = ipc::remove_leftovers(&app.run_name) {
            eprintln!("dp tui: warning: {e:#}");
        }
    }
    result
}
