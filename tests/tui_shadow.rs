//! End to end: the real `dp tui` in tmux. Live: with the gains in use the shadow's
//! figures are the active observer's; an edit changes the shadow's figures before anything is
//! applied; after applying, the active figures take the shadow's values within a window or
//! two. Replay: the figures of a logged run are those computed from `dp observe`'s output on
//! the same log with the same gains (the gains in use for the active observer, the edited
//! draft for the shadow).

mod tmux_support;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};
use tmux_support::{Tmux, has_tmux, number_after};

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The quality row of `who` ("active N", "shadow E", …) on tab 4: signed mean error, RMSE,
/// innovation mean and std (mm or mdeg), as printed.
fn figures(screen: &str, who: &str) -> Option<[f64; 4]> {
    let line = screen.lines().find(|l| l.contains(&format!("│{who} ")))?;
    let rest = &line[line.find(who)? + who.len()..];
    let v: Vec<f64> = rest.split_whitespace().take(4).map_while(|w| w.parse().ok()).collect();
    (v.len() == 4).then(|| [v[0], v[1], v[2], v[3]])
}

fn tick(screen: &str) -> Option<u64> {
    number_after(screen, "│ tick ")
}

#[test]
fn an_edit_moves_the_shadow_first_and_applying_brings_the_active_to_it() {
    if !has_tmux() {
        eprintln!("SKIPPED: tmux is not installed (CI installs it; `apt-get install tmux`)");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let name = format!("tuishadow{}", std::process::id());
    let dp = env!("CARGO_BIN_EXE_dp");
    let out = dir.path().join("run");
    let tmux = Tmux::start(
        format!("dp-tui-shadow-live-{}", std::process::id()),
        160,
        &format!(
            "{dp} tui config/scenarios/sea_state_2.toml --speed 20 --duration 1200 --name {name} --out {}",
            out.display()
        ),
    );
    tmux.wait_for("telemetry", Duration::from_secs(60), |s| {
        (s.contains("connected to run") && tick(s).is_some_and(|t| t > 400)).then_some(())
    });
    // Tab 4: with the gains in use the shadow is the active observer, figure for figure.
    tmux.keys(&["4"]);
    tmux.wait_for("equal figures", Duration::from_secs(20), |s| {
        let (a, b) = (figures(s, "active N")?, figures(s, "shadow N")?);
        (a == b && a[1] > 0.0).then_some(())
    });
    // ω_c in surge 1 → 2 (K1, K2 follow the rule), not applied.
    tmux.keys(&["2", "Down", "Down", "Down", "Enter", "2", "Enter"]);
    tmux.wait_for("the edited cell", Duration::from_secs(10), |s| {
        s.contains("[2*]").then_some(())
    });
    let edit_tick = tick(&tmux.capture()).unwrap();
    tmux.keys(&["4"]);
    // A window (300 ticks) after the edit the shadow's surge RMSE is no longer the active one's,
    // while nothing was sent: the observer still runs v0.
    let (a, b) = tmux.wait_for("the shadow's figures to move", Duration::from_secs(60), |s| {
        let (a, b) = (figures(s, "active N")?, figures(s, "shadow N")?);
        (tick(s)? > edit_tick + 400 && (a[1] - b[1]).abs() > 0.03 * a[1]).then_some((a, b))
    });
    let screen = tmux.capture();
    assert!(screen.contains("│v0 "), "{screen}");
    assert!(!screen.contains("│v1 "), "nothing applied yet:\n{screen}");
    eprintln!("before apply: active N {a:?}, shadow N {b:?}");
    // Apply: the observer adopts it, and a window or two later the active surge figures are
    // the shadow's (same gains on the same inputs; the states converge).
    tmux.keys(&["2", "a"]);
    let adopted = tmux.wait_for("the GainAck", Duration::from_secs(20), |s| {
        number_after(s, "gains v1 adopted by the observer from tick ")
    });
    tmux.keys(&["4"]);
    let (at, a, b) = tmux.wait_for(
        "the active figures to take the shadow's",
        Duration::from_secs(90),
        |s| {
            let (a, b) = (figures(s, "active N")?, figures(s, "shadow N")?);
            let t = tick(s)?;
            (t > adopted + 300 && (a[1] - b[1]).abs() <= 0.01 * b[1] && (a[0] - b[0]).abs() <= 0.05 * b[1].abs())
                .then_some((t, a, b))
        },
    );
    eprintln!("v1 from tick {adopted}; at tick {at}: active N {a:?}, shadow N {b:?}");
    assert!(
        at <= adopted + 900,
        "the active figures took the shadow's only at tick {at} (v1 from {adopted})"
    );
    let screen = tmux.capture();
    assert!(screen.contains("│v1 "), "the version table has v1:\n{screen}");
    tmux.quit();
    let table = std::fs::read_to_string(out.join("tuning.json")).unwrap();
    assert!(
        table.contains(&format!("\"version\": 1, \"from_tick\": {adopted}")),
        "{table}"
    );
}

/// Mean and RMSE (mm) of est − truth over the last `n` rows of `est` (a `dp observe` output)
/// against the truth column `truth` of the log.
fn direct(log: &Path, est: &Path, est_col: &str, truth_col: &str, n: usize) -> (f64, f64) {
    let read = |p: &Path| {
        let text = std::fs::read_to_string(p).unwrap();
        let mut lines = text.lines();
        let head: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
        let rows: Vec<Vec<f64>> = lines
            .map(|l| l.split(',').map(|v| v.parse().unwrap_or(f64::NAN)).collect())
            .collect();
        (head, rows)
    };
    let (lh, lr) = read(log);
    let (eh, er) = read(est);
    let (ti, ei) = (
        lh.iter().position(|h| h == truth_col).unwrap(),
        eh.iter().position(|h| h == est_col).unwrap(),
    );
    assert_eq!(lr.len(), er.len());
    let errs: Vec<f64> = lr[lr.len() - n..]
        .iter()
        .zip(&er[er.len() - n..])
        .map(|(l, e)| e[ei] - l[ti])
        .collect();
    let mean = errs.iter().sum::<f64>() / n as f64;
    let rmse = (errs.iter().map(|e| e * e).sum::<f64>() / n as f64).sqrt();
    (mean * 1000.0, rmse * 1000.0)
}

#[test]
fn replay_reaches_the_figures_of_dp_observe_on_the_same_log() {
    if !has_tmux() {
        eprintln!("SKIPPED: tmux is not installed (CI installs it; `apt-get install tmux`)");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let dp = env!("CARGO_BIN_EXE_dp");
    let sim = dir.path().join("sim");
    let ok = |o: Output, what: &str| assert!(o.status.success(), "{what}: {}", String::from_utf8_lossy(&o.stderr));
    ok(
        Command::new(dp)
            .current_dir(workspace())
            .args([
                "simulate",
                "config/scenarios/sea_state_2.toml",
                "--no-plots",
                "--duration",
                "180",
                "--out",
            ])
            .arg(&sim)
            .output()
            .unwrap(),
        "dp simulate",
    );
    let log = sim.join("timeseries.csv");
    // The draft of the TUI below as a gain file: ω_c surge 2 on the rule (K1 row 1 −2, K2 2).
    let base = std::fs::read_to_string(workspace().join("config/gains/default.toml")).unwrap();
    let edited = base
        .replacen("    [-1.0, 0.0, 0.0],", "    [-2.0, 0.0, 0.0],", 1)
        .replacen("k2 = [[1.0, 0.0, 0.0],", "k2 = [[2.0, 0.0, 0.0],", 1);
    assert_ne!(edited, base);
    let edited_file = dir.path().join("edited.toml");
    std::fs::write(&edited_file, edited).unwrap();
    let observe = |gains: &Path, out: &Path| {
        ok(
            Command::new(dp)
                .current_dir(workspace())
                .args(["observe", "--scenario", "config/scenarios/sea_state_2.toml", "--input"])
                .arg(&log)
                .arg("--gains")
                .arg(gains)
                .arg("--out")
                .arg(out)
                .output()
                .unwrap(),
            "dp observe",
        )
    };
    let (est_in_use, est_edited) = (dir.path().join("est0.csv"), dir.path().join("est1.csv"));
    observe(&workspace().join("config/gains/default.toml"), &est_in_use);
    observe(&edited_file, &est_edited);

    let tmux = Tmux::start(
        format!("dp-tui-shadow-replay-{}", std::process::id()),
        160,
        &format!(
            "{dp} tui config/scenarios/sea_state_2.toml --replay {} --speed 1024",
            sim.display()
        ),
    );
    tmux.keys(&["4"]);
    let screen = tmux.wait_for("the end of the log", Duration::from_secs(60), |s| {
        s.contains("replay: end of the log").then(|| s.to_string())
    });
    // Printed with two decimals (mm): equal to the direct figures within the rounding.
    let close = |shown: f64, direct: f64| (shown - direct).abs() <= 0.0051;
    for (who, est, truth) in [("active N", "est_x", "x"), ("active E", "est_y", "y")] {
        let f = figures(&screen, who).unwrap_or_else(|| panic!("{who}:\n{screen}"));
        let (mean, rmse) = direct(&log, &est_in_use, est, truth, 300);
        assert!(
            close(f[0], mean) && close(f[1], rmse),
            "{who}: shown {f:?}, dp observe {mean} {rmse}\n{screen}"
        );
    }
    // The draft ω_c = 2 in surge, then back to the start of the log: the shadow replays it from
    // the first row, and ends on dp observe's figures with the edited gain file.
    tmux.keys(&["2", "Down", "Down", "Down", "Enter", "2", "Enter"]);
    tmux.wait_for("the edited cell", Duration::from_secs(10), |s| {
        s.contains("[2*]").then_some(())
    });
    tmux.keys(&["4", "{", "{", "{", "{"]);
    let screen = tmux.wait_for("the end of the log again", Duration::from_secs(60), |s| {
        s.contains("replay: end of the log").then(|| s.to_string())
    });
    let f = figures(&screen, "shadow N").unwrap();
    let (mean, rmse) = direct(&log, &est_edited, "est_x", "x", 300);
    assert!(
        close(f[0], mean) && close(f[1], rmse),
        "shadow N: shown {f:?}, dp observe (edited gains) {mean} {rmse}\n{screen}"
    );
    let a = figures(&screen, "active N").unwrap();
    let (mean0, rmse0) = direct(&log, &est_in_use, "est_x", "x", 300);
    assert!(
        close(a[0], mean0) && close(a[1], rmse0),
        "active N after the seek: {a:?}"
    );
    assert!(
        (rmse - rmse0).abs() > 0.02,
        "the edit changes the figures: {rmse} vs {rmse0}"
    );
    tmux.quit();
}

/// The TUI's process (the child of the tmux pane's shell).
fn tui_pid(tmux: &Tmux) -> u32 {
    let shell = String::from_utf8_lossy(&tmux.run(&["list-panes", "-t", "tui", "-F", "#{pane_pid}"]).stdout)
        .trim()
        .to_string();
    let o = Command::new("pgrep").args(["-P", &shell]).output().expect("pgrep");
    String::from_utf8_lossy(&o.stdout)
        .lines()
        .next()
        .and_then(|l| l.trim().parse().ok())
        .unwrap_or_else(|| panic!("no child of the pane's shell {shell}"))
}

#[test]
fn a_suspended_tui_with_its_shadow_does_not_hold_the_run() {
    if !has_tmux() {
        eprintln!("SKIPPED: tmux is not installed (CI installs it; `apt-get install tmux`)");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let name = format!("tuisusp{}", std::process::id());
    let dp = env!("CARGO_BIN_EXE_dp");
    let out = dir.path().join("run");
    // 1200 ticks at 20x: 6 s of wall clock, more than four times the taps' 256-sample buffers.
    let mut run = Command::new(dp)
        .args([
            "run",
            "config/scenarios/sea_state_2.toml",
            "--mode",
            "paced",
            "--speed",
            "20",
        ])
        .args(["--duration", "120", "--no-plots", "--name", &name, "--out"])
        .arg(&out)
        .current_dir(workspace())
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("dp run starts");
    let tmux = Tmux::start(
        format!("dp-tui-shadow-suspend-{}", std::process::id()),
        160,
        &format!("{dp} tui --attach {name} config/scenarios/sea_state_2.toml"),
    );
    tmux.wait_for("the shadow's rows", Duration::from_secs(60), |s| {
        tick(s).filter(|&k| k > 20)
    });
    let pid = tui_pid(&tmux);
    assert!(
        Command::new("kill")
            .args(["-STOP", &pid.to_string()])
            .status()
            .unwrap()
            .success()
    );
    let t0 = Instant::now();
    let status = loop {
        if let Some(st) = run.try_wait().unwrap() {
            break st;
        }
        if t0.elapsed() > Duration::from_secs(60) {
            let _ = run.kill();
            let _ = Command::new("kill").args(["-CONT", &pid.to_string()]).status();
            panic!("dp run was held by the suspended TUI for 60 s");
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    let _ = Command::new("kill").args(["-CONT", &pid.to_string()]).status();
    let mut err = String::new();
    std::io::Read::read_to_string(run.stderr.as_mut().unwrap(), &mut err).unwrap();
    assert!(status.success(), "dp run: {err}");
    let rows = std::fs::read_to_string(out.join("timeseries.csv"))
        .unwrap()
        .lines()
        .count()
        - 1;
    assert_eq!(rows, 1200, "every row is written while the TUI is suspended");
    tmux.quit();
}
