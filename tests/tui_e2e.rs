//! End to end: the real `dp tui` in tmux against the real paced pipeline it starts. One gain
//! is stepped and applied through the keyboard; the observer's own output (the run's
//! metrics.json and timeseries.csv) must show the change from the tick the TUI reported, and
//! nothing of the run (processes, shared memory) may be left after `q`.

mod tmux_support;

use dp_transport::RunIpc;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};
use tmux_support::{Tmux, has_tmux, number_after, read_csv, wait_until_nothing_left};

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// Processes whose command line mentions `needle` (other than this test).
fn processes_mentioning(needle: &str) -> Vec<String> {
    let mut found = Vec::new();
    let me = std::process::id().to_string();
    for e in std::fs::read_dir("/proc").unwrap().filter_map(|e| e.ok()) {
        let name = e.file_name().to_string_lossy().to_string();
        if !name.chars().all(|c| c.is_ascii_digit()) || name == me {
            continue;
        }
        if let Ok(cmd) = std::fs::read(e.path().join("cmdline")) {
            let cmd = String::from_utf8_lossy(&cmd).replace('\0', " ");
            if cmd.contains(needle) && !cmd.starts_with("tmux") {
                found.push(format!("{name}: {cmd}"));
            }
        }
    }
    found
}

#[test]
fn tui_applies_a_gain_that_the_observer_adopts_at_the_reported_tick_and_leaves_nothing() {
    if !has_tmux() {
        eprintln!("SKIPPED: tmux is not installed (CI installs it; `apt-get install tmux`)");
        return;
    }
    let id = std::process::id();
    let name = format!("tuie2e{id}");
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let saved = dir.path().join("tuned.toml");
    let scenario = workspace().join("config/scenarios/sea_state_2.toml");
    let dp = env!("CARGO_BIN_EXE_dp");
    let duration = 600;
    let tui = format!(
        "{dp} tui {} --speed 20 --duration {duration} --name {name} --out {} --save-gains {}",
        scenario.display(),
        out.display(),
        saved.display()
    );
    let tmux = Tmux::start(format!("dp-tui-e2e-{id}"), 160, &tui);

    // The pipeline runs and its telemetry arrives.
    tmux.wait_for("telemetry", Duration::from_secs(60), |s| {
        (s.contains("connected to run") && number_after(s, "│ tick ").is_some_and(|t| t > 0)).then_some(())
    });

    // Gains tab, ω_c surge: +10 % (1 → 1.1, K1 and K2 follow the design rule), apply.
    tmux.keys(&["2", "Down", "Down", "Down", "+"]);
    tmux.wait_for("the edited cell", Duration::from_secs(10), |s| {
        s.contains("[1.1*]").then_some(())
    });
    tmux.keys(&["a"]);
    let tick = tmux.wait_for("the GainAck", Duration::from_secs(20), |s| {
        number_after(s, "gains v1 adopted by the observer from tick ")
    });
    tmux.keys(&["s"]);
    tmux.wait_for("the save", Duration::from_secs(10), |s| {
        s.contains("ok: saved the gains to").then_some(())
    });
    // Let the run go on past the change, then quit.
    tmux.wait_for("ticks after the change", Duration::from_secs(60), |s| {
        number_after(s, "│ tick ").filter(|t| *t > tick + 50).map(|_| ())
    });
    tmux.keys(&["q"]);
    let screen = tmux.wait_for("the TUI to exit", Duration::from_secs(60), |s| {
        s.contains("TUI-EXIT=").then(|| s.to_string())
    });
    assert!(screen.contains("TUI-EXIT=0"), "{screen}");
    assert!(
        !screen.contains("1 Main │ 2 Gains"),
        "the terminal is restored:\n{screen}"
    );
    assert!(screen.contains(&format!("dp tui: pipeline {name}")), "{screen}");

    // The observer's log: metrics.json names version 1 from the reported tick.
    let metrics: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    let changes = metrics["gain_changes"].as_array().expect("gain_changes");
    assert_eq!(changes.len(), 1, "{changes:?}");
    assert_eq!(changes[0]["version"], 1);
    assert_eq!(changes[0]["tick"].as_u64(), Some(tick), "{changes:?}");
    let toml = changes[0]["gains_toml"].as_str().unwrap();
    assert!(toml.contains("[1.1, 0.0, 0.0]"), "K2 row 1 in the logged set:\n{toml}");

    // Its estimates: identical to the reference runner (same seed, old gains) before the tick,
    // different from the tick on.
    let reference = dir.path().join("reference");
    let o = Command::new(dp)
        .current_dir(workspace())
        .args(["simulate", &scenario.display().to_string(), "--no-plots", "--duration"])
        .arg(duration.to_string())
        .arg("--out")
        .arg(&reference)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "dp simulate: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let (header, rows) = read_csv(&out.join("timeseries.csv"));
    let (ref_header, ref_rows) = read_csv(&reference.join("timeseries.csv"));
    assert_eq!(header, ref_header);
    let est: Vec<usize> = (0..header.len()).filter(|&i| header[i].starts_with("est_")).collect();
    let x = header.iter().position(|h| h == "est_x").unwrap();
    let k = tick as usize;
    assert!(rows.len() > k + 50, "{} rows", rows.len());
    for (i, (a, b)) in rows.iter().zip(&ref_rows).take(k).enumerate() {
        for &c in &est {
            assert_eq!(a[c], b[c], "row {i} {} before the change", header[c]);
        }
    }
    assert_ne!(
        rows[k][x], ref_rows[k][x],
        "est_x at the reported tick {k} uses the new K2"
    );

    // The saved file: the new design parameters, and every comment of the original.
    let text = std::fs::read_to_string(&saved).unwrap();
    assert!(text.contains("omega_c_rad_s = [1.1, 1.0, 1.0]"), "{text}");
    let original = std::fs::read_to_string(workspace().join("config/gains/default.toml")).unwrap();
    let comments = |s: &str| {
        s.lines()
            .filter(|l| l.starts_with('#'))
            .map(String::from)
            .collect::<Vec<_>>()
    };
    assert_eq!(comments(&text), comments(&original));

    // Nothing of the run is left: no process, no shared memory, no iceoryx2 root. (The pane's
    // shell mentions the name too: end tmux first.)
    drop(tmux);
    let ipc = RunIpc::for_run(&name).unwrap();
    wait_until_nothing_left(|| {
        let mut left = processes_mentioning(&name);
        left.extend(ipc.leftovers().iter().map(|f| f.display().to_string()));
        left
    });
}

#[test]
fn sigterm_to_the_tui_restores_the_terminal_and_stops_its_pipeline() {
    if !has_tmux() {
        eprintln!("SKIPPED: tmux is not installed (CI installs it; `apt-get install tmux`)");
        return;
    }
    let id = std::process::id();
    let name = format!("tuiterm{id}");
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let dp = env!("CARGO_BIN_EXE_dp");
    let scenario = workspace().join("config/scenarios/sea_state_2.toml");
    let tui = format!(
        "{dp} tui {} --speed 20 --duration 600 --name {name} --out {}",
        scenario.display(),
        out.display()
    );
    let tmux = Tmux::start(format!("dp-tui-term-{id}"), 160, &tui);
    tmux.wait_for("telemetry", Duration::from_secs(60), |s| {
        number_after(s, "│ tick ").filter(|t| *t > 20).map(|_| ())
    });
    let pids: Vec<i32> = processes_mentioning(&format!("tui {}", scenario.display()))
        .iter()
        .filter(|p| p.contains(&name) && p.split_once(": ").is_some_and(|(_, cmd)| cmd.starts_with(dp)))
        .filter_map(|p| p.split(':').next()?.parse().ok())
        .collect();
    assert_eq!(pids.len(), 1, "the dp tui process: {pids:?}");
    // SAFETY: kill(2) on the TUI process this test started.
    unsafe { libc::kill(pids[0], libc::SIGTERM) };
    let screen = tmux.wait_for("the TUI to exit", Duration::from_secs(20), |s| {
        s.contains("TUI-EXIT=").then(|| s.to_string())
    });
    assert!(
        !screen.contains("1 Main │ 2 Gains"),
        "the terminal is not restored:\n{screen}"
    );
    // The pipeline it started stopped in order: complete files, whole rows.
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    assert_eq!(m["complete"], false);
    let (header, rows) = read_csv(&out.join("timeseries.csv"));
    assert!(rows.len() as u64 == m["steps"].as_u64().unwrap() && rows.iter().all(|r| r.len() == header.len()));
    drop(tmux);
    let ipc = RunIpc::for_run(&name).unwrap();
    let t0 = Instant::now();
    while !(processes_mentioning(&name).is_empty() && ipc.leftovers().is_empty()) {
        assert!(
            t0.elapsed() < Duration::from_secs(10),
            "left after SIGTERM: {:?} {:?}",
            processes_mentioning(&name),
            ipc.leftovers()
        );
        std::thread::sleep(Duration::from_millis(200));
    }
}
