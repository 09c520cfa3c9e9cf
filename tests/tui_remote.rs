//! The remote TUI end to end: a paced `dp run --tui-listen` on one iceoryx2 domain,
//! the real `dp tui --attach --zenoh-connect` in tmux on another (its private domain), joined
//! only through Zenoh over loopback with mutual TLS + user/password from
//! `dp_bridge::certs::write`. A gain typed in the TUI is adopted by the run's observer from the
//! acknowledged tick (the run's own timeseries.csv shows it); a link that goes silent
//! (SIGSTOP of the run's host process) is shown in the TUI, named, within the lease, gains typed
//! meanwhile are refused, and the link comes back after SIGCONT; a TUI without credentials, or
//! with a wrong password, is refused with an error that names its config file.

mod pipeline_support;
mod tmux_support;

use pipeline_support::{kill, serial, shm_files, ss2, unique, wait_timeout, workspace};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};
use tmux_support::{Tmux, has_tmux, number_after, read_csv, wait_until_nothing_left};

/// `dp run` in the background, its stderr into `log`.
fn spawn_run(args: &[String], log: &Path) -> Child {
    Command::new(env!("CARGO_BIN_EXE_dp"))
        .args(args)
        .current_dir(workspace())
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(log).unwrap())
        .spawn()
        .expect("starting dp run")
}

fn wait_log(log: &Path, needle: &str, timeout: Duration) -> String {
    let t0 = Instant::now();
    loop {
        let text = std::fs::read_to_string(log).unwrap_or_default();
        if text.contains(needle) {
            return text;
        }
        assert!(
            t0.elapsed() < timeout,
            "timed out waiting for {needle:?} in the run's log:\n{text}"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// The remote TUIs' private domains in /dev/shm.
fn tui_domains() -> Vec<String> {
    shm_files("dp_rtui-")
}

struct Certs {
    _dir: tempfile::TempDir,
    listen: PathBuf,
    connect: PathBuf,
    dir: PathBuf,
    endpoint: String,
}

fn certs() -> Certs {
    let dir = tempfile::tempdir().unwrap();
    let port = dp_bridge::bench::free_port().unwrap();
    let set = dp_bridge::certs::write(
        &dir.path().join("certs"),
        &dp_bridge::certs::default_names(),
        &format!("quic/127.0.0.1:{port}"),
    )
    .unwrap();
    Certs {
        listen: set.listen,
        connect: set.connect,
        dir: dir.path().to_path_buf(),
        endpoint: format!("quic/127.0.0.1:{port}"),
        _dir: dir,
    }
}

fn run_args(name: &str, out: &Path, c: &Certs, duration: u32, speed: u32) -> Vec<String> {
    [
        "run",
        &ss2().display().to_string(),
        "--mode",
        "paced",
        "--speed",
        &speed.to_string(),
        "--duration",
        &duration.to_string(),
        "--name",
        name,
        "--no-plots",
        "--out",
        &out.display().to_string(),
        "--tui-listen",
        &c.endpoint,
        "--tui-zenoh-config",
        &c.listen.display().to_string(),
    ]
    .iter()
    .map(|s| s.to_string())
    .collect()
}

#[test]
fn a_remote_tui_applies_a_gain_over_zenoh_and_shows_a_lost_link() {
    if !has_tmux() {
        eprintln!("SKIPPED: tmux is not installed (CI installs it; `apt-get install tmux`)");
        return;
    }
    let _serial = serial();
    let before = tui_domains();
    let c = certs();
    let name = unique("remote");
    let out = c.dir.join("run");
    let log = c.dir.join("run.log");
    let duration = 400;
    let mut run = spawn_run(&run_args(&name, &out, &c, duration, 10), &log);
    wait_log(&log, "serving remote TUIs", Duration::from_secs(60));

    let dp = env!("CARGO_BIN_EXE_dp");
    let tui = format!(
        "{dp} tui {} --attach {name} --zenoh-connect {} --zenoh-config {}",
        ss2().display(),
        c.endpoint,
        c.connect.display()
    );
    let tmux = Tmux::start(format!("dp-tui-remote-{}", std::process::id()), 170, &tui)
        .joined()
        .polling(Duration::from_millis(25));
    tmux.wait_for("telemetry over Zenoh", Duration::from_secs(60), |s| {
        (s.contains("link up") && number_after(s, "│ tick ").is_some_and(|t| t > 0)).then_some(())
    });
    wait_log(&log, "remote TUI dp tui on", Duration::from_secs(10));

    // ω_c surge +10 %, apply: the run's observer adopts it and says from which tick.
    tmux.keys(&["2", "Down", "Down", "Down", "+"]);
    tmux.wait_for("the edited cell", Duration::from_secs(10), |s| {
        s.contains("[1.1*]").then_some(())
    });
    tmux.keys(&["a"]);
    let tick = tmux.wait_for("the GainAck over Zenoh", Duration::from_secs(20), |s| {
        number_after(s, "gains v1 adopted by the observer from tick ")
    });

    // The run's host goes silent (a hung host, a cut link: the TCP connection stays open).
    let pid = run.id();
    kill(pid, libc::SIGSTOP);
    let t0 = Instant::now();
    let screen = tmux.wait_for("the lost link", Duration::from_secs(5), |s| {
        s.contains("LINK DOWN").then(|| s.to_string())
    });
    let noticed = t0.elapsed();
    eprintln!(
        "the remote TUI showed the lost link {:.0} ms after SIGSTOP",
        noticed.as_secs_f64() * 1e3
    );
    // The lease is 800 ms; the screen is redrawn at 25 Hz and read here every 25 ms.
    assert!(noticed < Duration::from_millis(1200), "noticed after {noticed:?}");
    assert!(
        screen.contains(&format!("dp run {name} on")),
        "the lost peer is named:\n{screen}"
    );
    // A gain typed now is refused, not queued.
    tmux.keys(&["+", "a"]);
    tmux.wait_for("the refusal", Duration::from_secs(5), |s| {
        s.contains(&format!("refused, not sent: the link to run {name} is down"))
            .then_some(())
    });
    kill(pid, libc::SIGCONT);
    let screen = tmux.wait_for("the link back", Duration::from_secs(20), |s| {
        (s.contains("link up") && !s.contains("LINK DOWN")).then(|| s.to_string())
    });
    // The new bridge's lines ("peer bridge … checked") go to the session log, not the frames.
    assert!(!screen.contains("dp-bridge:"), "stderr on the TUI's screen:\n{screen}");
    wait_log(&log, "left run", Duration::from_secs(10));
    // The rest of the run at 80×, asked for over Zenoh (the run's speed is the TUI's too).
    tmux.keys(&["]", "]", "]"]);
    tmux.wait_for("the speed-up", Duration::from_secs(10), |s| {
        s.contains("speed 80× requested").then_some(())
    });

    tmux.keys(&["q"]);
    let screen = tmux.wait_for("the TUI to exit", Duration::from_secs(30), |s| {
        s.contains("TUI-EXIT=").then(|| s.to_string())
    });
    assert!(screen.contains("TUI-EXIT=0"), "{screen}");
    // ... and to the terminal once the TUI has left it.
    assert!(
        screen.contains("peer bridge dp run"),
        "the session log's lines:\n{screen}"
    );
    let status = wait_timeout(&mut run, Duration::from_secs(120)).expect("dp run ends");
    let log_text = std::fs::read_to_string(&log).unwrap();
    assert!(status.success(), "dp run: {status}\n{log_text}");

    // The observer's own log: version 1 from the acknowledged tick, and only that.
    let metrics: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    let changes = metrics["gain_changes"].as_array().expect("gain_changes");
    assert_eq!(changes.len(), 1, "{changes:?}");
    assert_eq!(changes[0]["version"], 1);
    assert_eq!(changes[0]["tick"].as_u64(), Some(tick), "{changes:?}");
    // Its estimates: the reference runner's (old gains) before the tick, different from it on.
    let reference = c.dir.join("reference");
    let o = Command::new(dp)
        .current_dir(workspace())
        .args(["simulate", &ss2().display().to_string(), "--no-plots", "--duration"])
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
    assert_eq!(rows.len(), ref_rows.len(), "every row of the run, the pause included");
    let est: Vec<usize> = (0..header.len()).filter(|&i| header[i].starts_with("est_")).collect();
    let x = header.iter().position(|h| h == "est_x").unwrap();
    let k = tick as usize;
    for (i, (a, b)) in rows.iter().zip(&ref_rows).take(k).enumerate() {
        for &col in &est {
            assert_eq!(a[col], b[col], "row {i} {} before the change", header[col]);
        }
    }
    assert_ne!(
        rows[k][x], ref_rows[k][x],
        "est_x at the acknowledged tick {k} uses the new gains"
    );

    // Nothing left: neither the run's domain nor the TUI's.
    drop(tmux);
    wait_until_nothing_left(|| {
        let mut left = shm_files(&format!("dp_{name}."));
        left.extend(tui_domains().into_iter().filter(|f| !before.contains(f)));
        left
    });
}

#[test]
fn a_remote_tui_without_credentials_or_with_a_wrong_password_is_refused() {
    if !has_tmux() {
        eprintln!("SKIPPED: tmux is not installed (CI installs it; `apt-get install tmux`)");
        return;
    }
    let _serial = serial();
    let before = tui_domains();
    let c = certs();
    let name = unique("refuse");
    let out = c.dir.join("run");
    let log = c.dir.join("run.log");
    let mut run = spawn_run(&run_args(&name, &out, &c, 600, 5), &log);
    wait_log(&log, "serving remote TUIs", Duration::from_secs(60));

    // No client certificate, no password: refused before anything is sent.
    let ca = c.dir.join("certs/ca.pem");
    let bare = c.dir.join("bare.json5");
    std::fs::write(
        &bare,
        format!(
            "{{ mode: \"peer\", listen: {{ endpoints: [] }}, transport: {{ link: {{ tls: {{ root_ca_certificate: {:?} }} }} }} }}",
            ca.display().to_string()
        ),
    )
    .unwrap();
    // The right certificate, the wrong password: refused by the run's host in the handshake.
    let wrong = c.dir.join("wrong.json5");
    let text = std::fs::read_to_string(&c.connect).unwrap();
    let pw = text
        .split("password: \"")
        .nth(1)
        .and_then(|r| r.split('"').next())
        .unwrap()
        .to_string();
    std::fs::write(&wrong, text.replace(&pw, "not-the-password")).unwrap();

    let dp = env!("CARGO_BIN_EXE_dp");
    for (i, (file, what)) in [(&bare, "no credentials"), (&wrong, "a wrong password")]
        .into_iter()
        .enumerate()
    {
        let tui = format!(
            "{dp} tui {} --attach {name} --zenoh-connect {} --zenoh-config {}",
            ss2().display(),
            c.endpoint,
            file.display()
        );
        let tmux = Tmux::start(format!("dp-tui-refuse-{}-{i}", std::process::id()), 170, &tui)
            .joined()
            .polling(Duration::from_millis(25));
        let screen = tmux.wait_for("the refusal", Duration::from_secs(30), |s| {
            s.contains("TUI-EXIT=").then(|| s.to_string())
        });
        assert!(screen.contains("TUI-EXIT=1"), "{what}:\n{screen}");
        assert!(
            screen.contains(&file.display().to_string()),
            "{what}: the error names the config file:\n{screen}"
        );
        assert!(!screen.contains("link up"), "{what}:\n{screen}");
    }
    let text = wait_log(&log, "refused an incoming Zenoh connection", Duration::from_secs(10));
    assert!(!text.contains("remote TUI dp tui on"), "no TUI attached:\n{text}");
    kill(run.id(), libc::SIGINT);
    let status = wait_timeout(&mut run, Duration::from_secs(30)).expect("dp run ends on SIGINT");
    assert!(!status.success());
    let t0 = Instant::now();
    while !shm_files(&format!("dp_{name}.")).is_empty() {
        assert!(
            t0.elapsed() < Duration::from_secs(10),
            "left: {:?}",
            shm_files(&format!("dp_{name}."))
        );
        std::thread::sleep(Duration::from_millis(200));
    }
    // A refused TUI leaves nothing of its private domain either (its services' holder was
    // once dropped without waiting for it, and the TUI exited before its node was gone).
    wait_until_nothing_left(|| tui_domains().into_iter().filter(|f| !before.contains(f)).collect());
}
