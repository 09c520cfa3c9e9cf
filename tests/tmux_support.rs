//! The real `dp tui` in tmux, for the TUI end-to-end tests (`mod tmux_support;`): a tmux
//! server of its own per session (socket `-L`, killed on drop), the screen, keys, and waiting
//! for what the screen shows.

#![allow(dead_code)]

use std::path::Path;
use std::process::{Command, Output};
use std::time::{Duration, Instant};

/// A CSV file's header and rows, as text cells (the recorder's timeseries.csv).
pub fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    let header = lines.next().expect("a header").split(',').map(String::from).collect();
    let rows = lines.map(|l| l.split(',').map(String::from).collect()).collect();
    (header, rows)
}

/// Waits (10 s at most, looking every 200 ms) until `left()` finds nothing of a run that ended
/// — processes, shared-memory files — and fails the test naming what is still there.
pub fn wait_until_nothing_left(mut left: impl FnMut() -> Vec<String>) {
    let t0 = Instant::now();
    loop {
        let l = left();
        if l.is_empty() {
            return;
        }
        assert!(t0.elapsed() < Duration::from_secs(10), "left after quitting: {l:?}");
        std::thread::sleep(Duration::from_millis(200));
    }
}

pub fn has_tmux() -> bool {
    Command::new("tmux")
        .arg("-V")
        .output()
        .is_ok_and(|o| o.status.success())
}

/// A tmux server of its own with one session, `tui`.
pub struct Tmux {
    socket: String,
    /// Join wrapped lines in [`Tmux::capture`] (`capture-pane -J`).
    join: bool,
    /// How often [`Tmux::wait_for`] looks at the screen.
    poll: Duration,
}

impl Tmux {
    /// Starts the detached session `tui`, `cols` × 48 characters, in the workspace, running
    /// `command` and then printing `TUI-EXIT=<status>` (kept on the screen for two minutes).
    pub fn start(socket: String, cols: u16, command: &str) -> Tmux {
        let t = Tmux {
            socket,
            join: false,
            poll: Duration::from_millis(100),
        };
        let workspace = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
        let shell = format!("{command}; echo TUI-EXIT=$?; sleep 120");
        let o = t.run(&[
            "new-session",
            "-d",
            "-s",
            "tui",
            "-x",
            &cols.to_string(),
            "-y",
            "48",
            "-c",
            &workspace.display().to_string(),
            &shell,
        ]);
        assert!(o.status.success(), "tmux: {}", String::from_utf8_lossy(&o.stderr));
        t
    }

    /// Captures join wrapped lines.
    pub fn joined(mut self) -> Self {
        self.join = true;
        self
    }

    /// Looks at the screen every `poll` while waiting (default 100 ms).
    pub fn polling(mut self, poll: Duration) -> Self {
        self.poll = poll;
        self
    }

    pub fn run(&self, args: &[&str]) -> Output {
        Command::new("tmux")
            .arg("-L")
            .arg(&self.socket)
            .args(args)
            .output()
            .expect("running tmux")
    }

    pub fn capture(&self) -> String {
        let args: &[&str] = if self.join {
            &["capture-pane", "-p", "-J", "-t", "tui"]
        } else {
            &["capture-pane", "-p", "-t", "tui"]
        };
        String::from_utf8_lossy(&self.run(args).stdout).into_owned()
    }

    /// Sends each key as its own press (crossterm then sees separate presses).
    pub fn keys(&self, keys: &[&str]) {
        for k in keys {
            let o = self.run(&["send-keys", "-t", "tui", k]);
            assert!(
                o.status.success(),
                "send-keys {k}: {}",
                String::from_utf8_lossy(&o.stderr)
            );
            std::thread::sleep(Duration::from_millis(60));
        }
    }

    /// Waits until the screen satisfies `f`, returning what `f` found; panics with the screen
    /// after `timeout`.
    pub fn wait_for<T>(&self, what: &str, timeout: Duration, f: impl Fn(&str) -> Option<T>) -> T {
        let t0 = Instant::now();
        loop {
            let screen = self.capture();
            if let Some(v) = f(&screen) {
                return v;
            }
            if t0.elapsed() > timeout {
                panic!("timed out after {timeout:?} waiting for {what}; the screen:\n{screen}");
            }
            std::thread::sleep(self.poll);
        }
    }

    /// Presses `q` and waits for the TUI to exit with status 0.
    pub fn quit(&self) {
        self.keys(&["q"]);
        let screen = self.wait_for("the TUI to exit", Duration::from_secs(60), |s| {
            s.contains("TUI-EXIT=").then(|| s.to_string())
        });
        assert!(screen.contains("TUI-EXIT=0"), "{screen}");
    }
}

impl Drop for Tmux {
    fn drop(&mut self) {
        self.run(&["kill-server"]);
    }
}

/// The number after `prefix` on the screen.
pub fn number_after(screen: &str, prefix: &str) -> Option<u64> {
    let rest = &screen[screen.find(prefix)? + prefix.len()..];
    let digits: String = rest.chars().take_while(|c| c.is_ascii_digit()).collect();
    digits.parse().ok()
}
