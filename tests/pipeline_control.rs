//! Live control of a running pipeline from another process (as the TUI does): gain updates
//! adopted at a tick boundary, acknowledged, refused with a reason and logged in metrics.json;
//! telemetry; Pause/Resume/SetSpeed/Stop; and the observer's divergence, which stops the run
//! with the same files as `dp simulate`.

mod pipeline_support;

use dp_config::ScenarioBundle;
use dp_msgs::{Channel, GainAck, GainUpdate, RunCommand, RunControl, Telemetry};
use dp_transport::RunIpc;
use dp_transport::ports::{In, Out, node};
use iceoryx2::prelude::SignalHandlingMode;
use pipeline_support::*;
use std::path::Path;
use std::time::{Duration, Instant};

fn paced(out: &Path, name: &str, speed: &str, duration: &str) -> std::process::Child {
    spawn_dp(&[
        "run",
        "config/scenarios/sea_state_2.toml",
        "--out",
        out.to_str().unwrap(),
        "--duration",
        duration,
        "--no-plots",
        "--name",
        name,
        "--mode",
        "paced",
        "--speed",
        speed,
    ])
}

fn lockstep(out: &Path, duration: &str) {
    let (o, _) = dp_cmd(&[
        "run",
        "config/scenarios/sea_state_2.toml",
        "--out",
        out.to_str().unwrap(),
        "--duration",
        duration,
        "--no-plots",
    ]);
    assert_success(&o, "lockstep reference run");
}

/// Column index of `name` in the CSV header.
fn column(header: &str, name: &str) -> usize {
    header.split(',').position(|c| c == name).expect("column")
}

#[test]
fn gain_updates_are_adopted_at_a_tick_acknowledged_refused_and_logged() {
    let _serial = serial();
    let tmp = tempfile::tempdir().unwrap();
    let (reference, out) = (tmp.path().join("reference"), tmp.path().join("run"));
    lockstep(&reference, "30");
    let name = unique("gains");
    let mut dp = paced(&out, &name, "10", "30");
    wait_rows(&out, 5, Duration::from_secs(20));

    let base = ScenarioBundle::load_gains(&workspace().join("config/gains/default.toml"))
        .unwrap()
        .resolve();
    let mut faster = base;
    faster.k2[0][0] = 1.2;
    faster.k2[1][1] = 1.2;
    let mut bad = base;
    bad.t_b[1] = -5.0;
    let (acks, telemetry) = {
        let ipc = RunIpc::for_run(&name).unwrap();
        let n = node(&ipc, "pipeline-test", SignalHandlingMode::Disabled).unwrap();
        let gains: Out<GainUpdate> = Out::open(&n, Channel::Gains).unwrap();
        let ack_in: In<GainAck> = In::open(&n, Channel::GainAck, false).unwrap();
        let tel: In<Telemetry> = In::open(&n, Channel::Telemetry, false).unwrap();
        gains
            .send(GainUpdate {
                version: 1,
                gains: faster,
            })
            .unwrap();
        gains.send(GainUpdate { version: 2, gains: bad }).unwrap();
        gains
            .send(GainUpdate {
                version: 1,
                gains: base,
            })
            .unwrap();
        let mut acks = Vec::new();
        let mut telemetry = Vec::new();
        let t0 = Instant::now();
        while acks.len() < 3 || telemetry.len() < 20 {
            assert!(t0.elapsed() < Duration::from_secs(5), "acks {acks:?}");
            ack_in.drain(|a| acks.push(*a)).unwrap();
            tel.drain(|t| telemetry.push(*t)).unwrap();
            std::thread::sleep(Duration::from_millis(5));
        }
        (acks, telemetry)
        // The test's node goes before the run ends, so the launcher can remove everything.
    };
    let status = wait_timeout(&mut dp, Duration::from_secs(20)).expect("the run did not end");
    let err = read_stderr(&mut dp);
    assert!(status.success(), "{err}");
    assert_clean(&name);

    let (ok, refused, stale) = (&acks[0], &acks[1], &acks[2]);
    assert_eq!((ok.version, ok.accepted), (1, 1), "{ok:?}");
    assert!(ok.message.as_str().contains("adopted from tick"), "{ok:?}");
    assert_eq!(ok.gains.gains, faster);
    assert_eq!((refused.version, refused.accepted), (2, 0));
    assert!(
        refused.message.as_str().contains("bias.time_constants_s[1]"),
        "{:?}",
        refused.message
    );
    assert_eq!(refused.gains.gains, faster, "a refusal leaves the gains");
    assert_eq!(stale.accepted, 0);
    assert!(stale.message.as_str().contains("not newer"), "{:?}", stale.message);

    // The log, and the rows: identical to the reference before the adopted tick, not after.
    let m = metrics(&out);
    let changes = m["gain_changes"].as_array().unwrap();
    assert_eq!(changes.len(), 1, "{m}");
    assert_eq!(changes[0]["tick"].as_u64(), Some(ok.tick));
    assert_eq!(changes[0]["version"], 1);
    let logged: dp_config::Gains = toml::from_str(changes[0]["gains_toml"].as_str().unwrap()).unwrap();
    assert_eq!(logged.resolve(), faster);
    let (header, rows) = csv_lines(&out);
    // Every gain version with its figures while in force: version 0 up to the adopted tick,
    // version 1 from it to the end; each RMSE that of the rows' est − truth over its ticks.
    let versions = m["gain_versions"].as_array().expect("gain_versions");
    let spans: Vec<(u64, u64, u64)> = versions
        .iter()
        .map(|v| {
            (
                v["version"].as_u64().unwrap(),
                v["from_tick"].as_u64().unwrap(),
                v["to_tick"].as_u64().unwrap(),
            )
        })
        .collect();
    assert_eq!(spans, [(0, 0, ok.tick), (1, ok.tick, rows.len() as u64)], "{m}");
    let (ex, x) = (column(&header, "est_x"), column(&header, "x"));
    for v in versions {
        let (a, b) = (
            v["from_tick"].as_u64().unwrap() as usize,
            v["to_tick"].as_u64().unwrap() as usize,
        );
        let sq: f64 = rows[a..b]
            .iter()
            .map(|r| {
                let c: Vec<f64> = r.split(',').map(|c| c.parse().unwrap_or(f64::NAN)).collect();
                (c[ex] - c[x]).powi(2)
            })
            .sum();
        let rmse = (sq / (b - a) as f64).sqrt();
        let got = v["rmse"][0].as_f64().unwrap();
        assert!(
            (got - rmse).abs() <= 1e-9 * rmse.max(1e-6),
            "version {}: {got} vs {rmse} from the rows",
            v["version"]
        );
        assert!(
            rmse > 0.0 && rmse < 1.0,
            "a station-keeping estimate is within a metre: {rmse}"
        );
    }
    let (_, reference_rows) = csv_lines(&reference);
    let k = ok.tick as usize;
    assert!(k > 0 && k < rows.len());
    assert_eq!(rows[..k], reference_rows[..k], "rows before the adopted tick");
    let est_x = column(&header, "est_x");
    let cell = |r: &str| r.split(',').nth(est_x).unwrap().to_string();
    assert_ne!(
        cell(&rows[k]),
        cell(&reference_rows[k]),
        "the estimate of tick {k} used the new K2"
    );

    // Telemetry: one per tick, in order, with the gain version in force.
    assert!(
        telemetry.windows(2).all(|w| w[1].tick == w[0].tick + 1),
        "telemetry ticks"
    );
    for t in &telemetry {
        assert_eq!(t.gains_version, u64::from(t.tick >= ok.tick), "tick {}", t.tick);
        assert_eq!(t.has_estimate, 1);
        assert_eq!(t.speed, 10.0);
    }
}

#[test]
fn pause_resume_speed_and_stop_commands_steer_a_paced_run() {
    let _serial = serial();
    let tmp = tempfile::tempdir().unwrap();
    let (reference, out) = (tmp.path().join("reference"), tmp.path().join("run"));
    lockstep(&reference, "60");
    let name = unique("control");
    let t0 = Instant::now();
    let mut dp = paced(&out, &name, "10", "60");
    wait_rows(&out, 10, Duration::from_secs(20));
    {
        let ipc = RunIpc::for_run(&name).unwrap();
        let n = node(&ipc, "pipeline-test", SignalHandlingMode::Disabled).unwrap();
        let control: Out<RunControl> = Out::open(&n, Channel::Control).unwrap();
        let send =
            |seq: u64, command: RunCommand, value: f64| control.send(RunControl { seq, command, value }).unwrap();
        send(1, RunCommand::Pause, 0.0);
        std::thread::sleep(Duration::from_millis(200));
        let paused_at = rows_so_far(&out);
        std::thread::sleep(Duration::from_millis(800));
        assert_eq!(rows_so_far(&out), paused_at, "rows were added while paused");
        // Resume at 50x: the remaining ~57 s take about 1.2 s.
        send(2, RunCommand::SetSpeed, 50.0);
        send(3, RunCommand::Resume, 0.0);
        let t_resume = Instant::now();
        let status = wait_timeout(&mut dp, Duration::from_secs(10)).expect("the run did not end");
        let err = read_stderr(&mut dp);
        assert!(status.success(), "{err}");
        let after = t_resume.elapsed().as_secs_f64();
        assert!((0.9..3.0).contains(&after), "{after} s after resuming at 50x");
        assert!(t0.elapsed() > Duration::from_secs(1), "the pause did not hold");
    }
    // The launcher could not remove the files while the test's node was attached.
    RunIpc::for_run(&name).unwrap().remove_leftovers().unwrap();
    assert_clean(&name);
    // Pause and speed changes only move releases in time.
    assert!(
        csv_bytes(&out) == csv_bytes(&reference),
        "steered run differs from lockstep"
    );

    // Stop: an orderly end before the run's length, with the files complete.
    let name = unique("stop");
    let out = tmp.path().join("stopped");
    let mut dp = paced(&out, &name, "10", "60");
    wait_rows(&out, 10, Duration::from_secs(20));
    {
        let ipc = RunIpc::for_run(&name).unwrap();
        let n = node(&ipc, "pipeline-test", SignalHandlingMode::Disabled).unwrap();
        let control: Out<RunControl> = Out::open(&n, Channel::Control).unwrap();
        control
            .send(RunControl {
                seq: 1,
                command: RunCommand::Stop,
                value: 0.0,
            })
            .unwrap();
        let status = wait_timeout(&mut dp, Duration::from_secs(3)).expect("Stop did not end the run");
        assert!(!status.success());
    }
    RunIpc::for_run(&name).unwrap().remove_leftovers().unwrap();
    assert_clean(&name);
    let m = metrics(&out);
    assert_eq!(m["complete"], false);
    assert!(
        m["error"].as_str().unwrap().starts_with("stopped by a Stop command"),
        "{m}"
    );
    let n = assert_whole_rows(&out);
    assert!((10..600).contains(&n));
    assert_eq!(csv_lines(&out).1[..], csv_lines(&reference).1[..n]);
}

#[test]
fn a_diverging_observer_stops_the_run_with_the_reference_runners_files() {
    let _serial = serial();
    let tmp = tempfile::tempdir().unwrap();
    // K2 = 25 I: the position estimate overshoots by 150 % per tick and diverges.
    let gains = std::fs::read_to_string(workspace().join("config/gains/default.toml"))
        .unwrap()
        .replace(
            "k2 = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]",
            "k2 = [[25.0, 0.0, 0.0], [0.0, 25.0, 0.0], [0.0, 0.0, 25.0]]",
        );
    assert!(gains.contains("25.0"));
    std::fs::write(tmp.path().join("unstable.toml"), gains).unwrap();
    let scenario = std::fs::read_to_string(ss2())
        .unwrap()
        .lines()
        .map(|l| {
            if l.starts_with("vessel = ") {
                format!(
                    "vessel = {:?}",
                    workspace().join("config/vessels/s175.toml").display().to_string()
                )
            } else if l.starts_with("gains = ") {
                "gains = \"unstable.toml\"".to_string()
            } else {
                l.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n");
    let path = tmp.path().join("diverging.toml");
    std::fs::write(&path, scenario).unwrap();
    let (sim, run) = (tmp.path().join("simulate"), tmp.path().join("run"));
    let (o, _) = dp_cmd(&[
        "simulate",
        path.to_str().unwrap(),
        "--out",
        sim.to_str().unwrap(),
        "--duration",
        "30",
        "--no-plots",
    ]);
    assert!(!o.status.success(), "dp simulate did not report the divergence");
    let name = unique("diverge");
    let (o, _) = dp_cmd(&[
        "run",
        path.to_str().unwrap(),
        "--out",
        run.to_str().unwrap(),
        "--duration",
        "30",
        "--no-plots",
        "--name",
        &name,
    ]);
    let err = stderr(&o);
    assert!(!o.status.success(), "dp run did not fail:\n{err}");
    assert_clean(&name);
    let m = metrics(&run);
    let tick = m["steps"].as_u64().unwrap();
    assert!(tick > 0 && tick < 300, "{m}");
    assert!(
        err.contains(&format!(
            "dp-observer reports a divergence at tick {tick}: the observer diverged at tick {tick}"
        )),
        "{err}"
    );
    assert_eq!(m["complete"], false);
    assert!(csv_bytes(&sim) == csv_bytes(&run), "rows differ from dp simulate");
    assert_eq!(
        metrics_text_without_wall_clock(&sim),
        metrics_text_without_wall_clock(&run),
        "metrics.json (with the error message) differs from dp simulate"
    );
}
