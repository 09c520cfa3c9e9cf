//! The `dp run` child a TUI starts: spawned bound to the TUI (it gets SIGTERM, and stops the run
//! in order, if the TUI dies), in its own process group, with its output in a log file; stopped
//! by the caller's `Stop` message first, then by SIGTERM, and SIGKILL to its group last.

use anyhow::{Context, Result};
use std::fs::File;
use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// What `dp run` is started with.
#[derive(Debug, Clone, PartialEq)]
pub struct Launch {
    /// The `dp` executable.
    pub exe: PathBuf,
    pub scenario: PathBuf,
    pub name: String,
    pub out: PathBuf,
    pub speed: f64,
    pub duration: Option<f64>,
    pub seed: Option<u64>,
    pub data_dir: Option<PathBuf>,
    /// The observer's gain file (`dp tui --gains`), passed on as `dp run --gains`.
    pub gains: Option<PathBuf>,
}

impl Launch {
    /// The arguments after the executable.
    pub fn args(&self) -> Vec<std::ffi::OsString> {
        let mut a: Vec<std::ffi::OsString> = vec!["run".into(), self.scenario.clone().into()];
        for (k, v) in [
            ("--mode", "paced".to_string()),
            ("--speed", self.speed.to_string()),
            ("--name", self.name.clone()),
        ] {
            a.push(k.into());
            a.push(v.into());
        }
        a.push("--out".into());
        a.push(self.out.clone().into());
        if let Some(d) = self.duration {
            a.push("--duration".into());
            a.push(d.to_string().into());
        }
        if let Some(s) = self.seed {
            a.push("--seed".into());
            a.push(s.to_string().into());
        }
        if let Some(d) = &self.data_dir {
            a.push("--data-dir".into());
            a.push(d.clone().into());
        }
        if let Some(g) = &self.gains {
            a.push("--gains".into());
            a.push(g.clone().into());
        }
        a
    }
}

/// A running (or finished) `dp run`.
#[derive(Debug)]
pub struct Pipeline {
    child: Child,
    exit: Option<ExitStatus>,
    /// Where its stdout and stderr go.
    pub log: PathBuf,
}

/// "exit status 0", "exit status 1", "killed by signal 9".
pub fn describe(st: &ExitStatus) -> String {
    match (st.code(), st.signal()) {
        (Some(c), _) => format!("exit status {c}"),
        (None, Some(s)) => format!("killed by signal {s}"),
        _ => format!("{st}"),
    }
}

fn signal(pid: i32, sig: i32) {
    // SAFETY: kill has no memory-safety preconditions; errors (no such process) are harmless.
    unsafe {
        libc::kill(pid, sig);
    }
}

impl Pipeline {
    /// Starts `dp run` with `l`; its output goes to `<out>/dp-run.log`.
    pub fn spawn(l: &Launch) -> Result<Self> {
        std::fs::create_dir_all(&l.out).with_context(|| format!("creating {}", l.out.display()))?;
        let log = l.out.join("dp-run.log");
        let f = File::create(&log).with_context(|| format!("creating {}", log.display()))?;
        let mut cmd = Command::new(&l.exe);
        cmd.args(l.args()).stdin(Stdio::null()).stdout(f.try_clone()?).stderr(f);
        // SAFETY: getpid has no preconditions.
        let parent = unsafe { libc::getpid() };
        // SAFETY: between fork and exec only async-signal-safe calls are made.
        unsafe {
            cmd.pre_exec(move || {
                libc::setpgid(0, 0);
                if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM as libc::c_ulong, 0, 0, 0) != 0 {
                    return Err(std::io::Error::last_os_error());
                }
                if libc::getppid() != parent {
                    libc::_exit(1);
                }
                Ok(())
            });
        }
        let child = cmd
            .spawn()
            .with_context(|| format!("starting {} run", l.exe.display()))?;
        Ok(Self { child, exit: None, log })
    }

    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// How it ended, once it has.
    pub fn poll(&mut self) -> Option<ExitStatus> {
        if self.exit.is_none() {
            self.exit = self.child.try_wait().ok().flatten();
        }
        self.exit
    }

    fn wait_until(&mut self, deadline: Instant) -> Option<ExitStatus> {
        while Instant::now() < deadline {
            if let Some(st) = self.poll() {
                return Some(st);
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        self.poll()
    }

    /// Waits `grace` for it to leave (after a `Stop` the caller sent), then SIGTERM and another
    /// `grace`, then SIGKILL to its whole process group.
    pub fn stop(&mut self, grace: Duration) -> ExitStatus {
        if let Some(st) = self.wait_until(Instant::now() + grace) {
            return st;
        }
        let pid = self.child.id() as i32;
        signal(pid, libc::SIGTERM);
        if let Some(st) = self.wait_until(Instant::now() + grace) {
            return st;
        }
        signal(-pid, libc::SIGKILL);
        let st = self.child.wait().unwrap_or_else(|_| ExitStatus::from_raw(9));
        self.exit = Some(st);
        st
    }
}

impl Drop for Pipeline {
    /// On every way out (also a panic): the run does not outlive the TUI.
    fn drop(&mut self) {
        if self.poll().is_none() {
            signal(self.child.id() as i32, libc::SIGTERM);
            self.stop(Duration::from_secs(3));
        }
    }
}

/// Whether a process exists and is not a zombie (reads /proc/<pid>/stat).
pub fn pid_alive(pid: u32) -> bool {
    let Ok(stat) = std::fs::read_to_string(Path::new("/proc").join(pid.to_string()).join("stat")) else {
        return false;
    };
    // The state follows the command name in parentheses, which may itself hold spaces.
    match stat
        .rsplit_once(')')
        .and_then(|(_, rest)| rest.split_whitespace().next())
    {
        Some(state) => !matches!(state, "Z" | "X" | "x"),
        None => false,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn launch_arguments_name_the_paced_run() {
        let l = Launch {
            exe: "dp".into(),
            scenario: "s.toml".into(),
            name: "tui-1".into(),
            out: "out/x".into(),
            speed: 20.0,
            duration: Some(60.0),
            seed: None,
            data_dir: Some("/data".into()),
            gains: Some("g.toml".into()),
        };
        let a: Vec<String> = l.args().iter().map(|s| s.to_string_lossy().into_owned()).collect();
        assert_eq!(
            a,
            [
                "run",
                "s.toml",
                "--mode",
                "paced",
                "--speed",
                "20",
                "--name",
                "tui-1",
                "--out",
                "out/x",
                "--duration",
                "60",
                "--data-dir",
                "/data",
                "--gains",
                "g.toml"
            ]
        );
    }

    fn script(dir: &Path, body: &str) -> Launch {
        use std::os::unix::fs::PermissionsExt;
        let exe = dir.join("fake-dp");
        std::fs::write(&exe, format!("#!/bin/sh\n{body}\n")).unwrap();
        std::fs::set_permissions(&exe, std::fs::Permissions::from_mode(0o755)).unwrap();
        Launch {
            exe,
            scenario: "s.toml".into(),
            name: "x".into(),
            out: dir.join("out"),
            speed: 1.0,
            duration: None,
            seed: None,
            data_dir: None,
            gains: None,
        }
    }

    #[test]
    fn a_child_that_leaves_is_reported_and_its_output_logged() {
        let dir = tempfile::tempdir().unwrap();
        let mut p = Pipeline::spawn(&script(dir.path(), "echo \"$@\"; exit 3")).unwrap();
        let st = p.stop(Duration::from_secs(5));
        assert_eq!(describe(&st), "exit status 3");
        let log = std::fs::read_to_string(&p.log).unwrap();
        assert!(
            log.starts_with("run s.toml --mode paced --speed 1 --name x --out"),
            "{log}"
        );
    }

    #[test]
    fn a_child_that_ignores_stop_and_sigterm_is_killed_with_its_group() {
        let dir = tempfile::tempdir().unwrap();
        let mut p = Pipeline::spawn(&script(dir.path(), "trap '' TERM\nsleep 30 & wait")).unwrap();
        let t0 = Instant::now();
        let st = p.stop(Duration::from_millis(300));
        assert_eq!(describe(&st), "killed by signal 9");
        assert!(t0.elapsed() < Duration::from_secs(5));
        assert!(!pid_alive(p.pid()));
        assert!(pid_alive(std::process::id()));
    }
}
