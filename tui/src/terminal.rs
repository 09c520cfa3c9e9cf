//! The terminal while the TUI draws on it.
//!
//! Whatever else the process writes to the terminal lands on the frames: Zenoh's warnings, the
//! bridge's lines when a remote link comes back, the message and backtrace of a background
//! thread's panic. And `ratatui::init`'s panic hook restores the terminal on a panic of *any*
//! thread, after which the TUI goes on drawing on the normal screen. So, while a [`Screen`]
//! lives:
//!
//! - the process's stderr (fd 2) goes to a session log (the frames go to stdout); when the
//!   screen is left, the log's lines are written to the real stderr, nothing lost;
//! - a panic of the UI thread restores the terminal and the real stderr before it is reported,
//!   as `ratatui::init`'s hook does;
//! - a panic of any other thread is reported into the log and named in the footer (an
//!   [`Action::Failed`]); the terminal stays the TUI's.

use crate::update::Action;
use anyhow::{Context, Result, bail};
use ratatui::DefaultTerminal;
use std::fs::{File, OpenOptions};
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd};
use std::panic::{self, PanicHookInfo};
use std::path::{Path, PathBuf};
use std::sync::mpsc::Sender;
use std::sync::{Arc, Mutex};
use std::thread::{self, ThreadId};

type Hook = dyn Fn(&PanicHookInfo<'_>) + Sync + Send + 'static;

/// The process's stderr sent to a file until dropped; then written to the real stderr.
pub struct StderrLog {
    real: OwnedFd,
    path: PathBuf,
    keep: bool,
}

impl StderrLog {
    /// Sends fd 2 to `path` (created or truncated). `keep`: leave the file when done (a run's
    /// output directory) unless it stayed empty; otherwise it is removed once its lines are on
    /// the real stderr.
    pub fn start(path: &Path, keep: bool) -> Result<StderrLog> {
        let file = OpenOptions::new()
            .create(true)
            .write(true)
            .truncate(true)
            .open(path)
            .with_context(|| format!("opening the TUI's session log {}", path.display()))?;
        // SAFETY: dup of fd 2, whose result is owned here.
        let saved = unsafe { libc::dup(libc::STDERR_FILENO) };
        if saved < 0 {
            bail!("duplicating stderr: {}", std::io::Error::last_os_error());
        }
        // SAFETY: `saved` is a fresh descriptor nothing else owns.
        let real = unsafe { OwnedFd::from_raw_fd(saved) };
        redirect(&file)?;
        Ok(StderrLog {
            real,
            path: path.to_path_buf(),
            keep,
        })
    }

    fn restore(&self) {
        // SAFETY: both descriptors are open; dup2 onto fd 2 only replaces what fd 2 points at.
        unsafe {
            libc::dup2(self.real.as_raw_fd(), libc::STDERR_FILENO);
        }
    }
}

fn redirect(to: &File) -> Result<()> {
    // SAFETY: as in `StderrLog::restore`.
    if unsafe { libc::dup2(to.as_raw_fd(), libc::STDERR_FILENO) } < 0 {
        bail!("sending stderr to the session log: {}", std::io::Error::last_os_error());
    }
    Ok(())
}

impl Drop for StderrLog {
    fn drop(&mut self) {
        self.restore();
        let text = std::fs::read_to_string(&self.path).unwrap_or_default();
        if !text.is_empty() {
            eprint!("{text}");
            if !text.ends_with('\n') {
                eprintln!();
            }
            if self.keep {
                eprintln!("dp tui: (these lines are also in {})", self.path.display());
            }
        }
        // An empty log is not worth a file, kept or not.
        if !self.keep || text.is_empty() {
            let _ = std::fs::remove_file(&self.path);
        }
    }
}

/// Routes panics while the TUI draws (see the module's doc); the previous hook is back when
/// dropped.
pub struct PanicRoute {
    previous: Arc<Hook>,
}

impl PanicRoute {
    /// `ui`: the thread that draws; `on_ui` runs before a UI-thread panic is reported (restores
    /// the terminal and stderr). Other threads' panics are reported where stderr goes and
    /// sent to `notify`.
    pub fn install(ui: ThreadId, on_ui: impl Fn() + Sync + Send + 'static, notify: Sender<Action>) -> PanicRoute {
        let previous: Arc<Hook> = Arc::from(panic::take_hook());
        let report = previous.clone();
        let notify = Mutex::new(notify);
        panic::set_hook(Box::new(move |info| {
            if thread::current().id() == ui {
                on_ui();
                report(info);
                return;
            }
            report(info);
            let name = thread::current().name().unwrap_or("unnamed").to_string();
            let what = info.payload_as_str().unwrap_or("(no message)");
            let at = info.location().map(|l| format!(" at {l}")).unwrap_or_default();
            if let Ok(tx) = notify.lock() {
                let _ = tx.send(Action::Failed(format!(
                    "internal error: thread '{name}' panicked{at}: {what} (details on stderr when the TUI exits)"
                )));
            }
        }));
        PanicRoute { previous }
    }
}

impl Drop for PanicRoute {
    fn drop(&mut self) {
        let previous = self.previous.clone();
        panic::set_hook(Box::new(move |info| previous(info)));
    }
}

/// The terminal in the TUI's hands: the alternate screen in raw mode, stderr in the session
/// log, panics routed. Dropping it gives everything back (the terminal first).
pub struct Screen {
    // Field order is drop order: the hook goes, the terminal is restored, then stderr.
    _route: PanicRoute,
    _restore: Restore,
    _log: Arc<StderrLog>,
}

struct Restore;

impl Drop for Restore {
    fn drop(&mut self) {
        ratatui::restore();
    }
}

impl Screen {
    /// Enters the TUI's screen with the session log at `log` (kept when `keep`). `notify`
    /// hears of background threads' panics.
    pub fn enter(log: &Path, keep: bool, notify: Sender<Action>) -> Result<(Screen, DefaultTerminal)> {
        let stderr = Arc::new(StderrLog::start(log, keep)?);
        let before = panic::take_hook();
        let terminal = ratatui::init();
        // `ratatui::init` installed a hook that restores the terminal on any thread's panic:
        // the route replaces it and reports through the hook from before.
        drop(panic::take_hook());
        panic::set_hook(before);
        let route = PanicRoute::install(
            thread::current().id(),
            {
                let stderr = stderr.clone();
                move || {
                    ratatui::restore();
                    stderr.restore();
                }
            },
            notify,
        );
        Ok((
            Screen {
                _route: route,
                _restore: Restore,
                _log: stderr,
            },
            terminal,
        ))
    }
}
