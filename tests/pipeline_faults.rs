//! Faults: a pipeline process killed (SIGKILL) mid-run, one that panics, the launcher killed,
//! and SIGINT. `dp run` must notice within 1 s, stop the others, name the process, exit
//! non-zero, keep every row already written (whole rows, equal to the reference run's), write
//! metrics.json saying incomplete and up to which tick, and leave no shared memory; the next
//! run with the same name must start cleanly.

mod pipeline_support;

use pipeline_support::*;
use std::path::Path;
use std::time::{Duration, Instant};

const ROLES: [&str; 4] = ["dp-plant", "dp-sensors", "dp-observer", "dp-controller"];

/// The reference rows (lockstep, same seed) of a run of `duration` s.
fn reference(dir: &Path, duration: &str) -> Vec<String> {
    let (o, _) = dp_cmd(&[
        "simulate",
        ss2().to_str().unwrap(),
        "--out",
        dir.to_str().unwrap(),
        "--duration",
        duration,
        "--no-plots",
    ]);
    assert_success(&o, "dp simulate");
    csv_lines(dir).1
}

/// Rows kept by a stopped run: whole, a prefix of the reference, counted in metrics.json.
fn assert_kept_rows(out: &Path, reference: &[String]) -> usize {
    let n = assert_whole_rows(out);
    let (_, rows) = csv_lines(out);
    assert!(n <= reference.len());
    for (i, (a, b)) in rows.iter().zip(reference).enumerate() {
        assert_eq!(a, b, "row {i} differs from the reference run");
    }
    let m = metrics(out);
    assert_eq!(m["complete"], false, "{m}");
    assert_eq!(m["steps"].as_u64(), Some(n as u64));
    if n > 0 {
        assert_eq!(m["last_tick"].as_u64(), Some(n as u64 - 1));
    }
    n
}

fn paced_args<'a>(out: &'a str, name: &'a str) -> Vec<&'a str> {
    vec![
        "run",
        "config/scenarios/sea_state_2.toml",
        "--out",
        out,
        "--duration",
        "600",
        "--no-plots",
        "--name",
        name,
        "--mode",
        "paced",
        "--speed",
        "50",
    ]
}

#[test]
fn killing_any_process_stops_the_run_names_it_and_leaves_nothing() {
    let _serial = serial();
    let tmp = tempfile::tempdir().unwrap();
    let reference = reference(&tmp.path().join("reference"), "600");
    for role in ROLES {
        let name = unique(&format!("kill-{}", &role[3..]));
        let out = tmp.path().join(role);
        let mut dp = spawn_dp(&paced_args(out.to_str().unwrap(), &name));
        let kids = pipeline_pids(dp.id(), Duration::from_secs(20));
        wait_rows(&out, 40, Duration::from_secs(20));
        let victim = kids.iter().find(|(_, n)| n == role).expect("the process").0;
        kill(victim, libc::SIGKILL);
        let t0 = Instant::now();
        let status = wait_timeout(&mut dp, Duration::from_secs(10)).expect("dp run did not end after the kill");
        let took = t0.elapsed();
        let err = read_stderr(&mut dp);
        eprintln!("{role} killed: dp run ended {:.0} ms later", took.as_secs_f64() * 1e3);
        assert!(
            took < Duration::from_secs(1),
            "dp run took {took:?} to end after {role} was killed"
        );
        assert!(!status.success(), "dp run exited with success after {role} was killed");
        let named = format!("{role} (pid {victim}) was killed by signal 9 (SIGKILL)");
        assert!(err.contains(&named), "stderr does not say {named:?}:\n{err}");
        for (pid, n) in &kids {
            assert!(!alive(*pid), "{n} (pid {pid}) outlived the run");
        }
        let n = assert_kept_rows(&out, &reference);
        assert!(n >= 40, "{n} rows kept");
        let m = metrics(&out);
        assert!(m["error"].as_str().unwrap().contains(&named), "{m}");
        assert_clean(&name);
        assert_next_run_is_clean(tmp.path(), &name);
    }
}

#[test]
fn a_panicking_process_keeps_every_row_before_its_tick() {
    let _serial = serial();
    let tmp = tempfile::tempdir().unwrap();
    let reference = reference(&tmp.path().join("reference"), "20");
    for role in ["plant", "sensors", "observer", "controller"] {
        let name = unique(&format!("panic-{role}"));
        let out = tmp.path().join(role);
        let hook = format!("{role}:30");
        let (o, took) = dp_cmd(&[
            "run",
            "config/scenarios/sea_state_2.toml",
            "--out",
            out.to_str().unwrap(),
            "--duration",
            "20",
            "--no-plots",
            "--name",
            &name,
            "--fail-at-tick",
            &hook,
        ]);
        let err = stderr(&o);
        assert!(!o.status.success(), "dp run succeeded with {hook}");
        assert!(
            err.contains(&format!("dp-{role} (pid")) && err.contains("exited with code 101 (it panicked"),
            "{err}"
        );
        assert!(err.contains("--fail-at-tick 30 reached"), "{err}");
        // Ticks 0 to 29 were complete before tick 30 was handled; nothing of tick 30 is a row.
        assert_eq!(assert_kept_rows(&out, &reference), 30, "{role}");
        assert_eq!(metrics(&out)["last_tick"], 29);
        assert!(took < Duration::from_secs(10));
        assert_clean(&name);
    }
}

#[test]
fn the_processes_die_with_the_launcher_and_the_next_run_cleans_up() {
    let _serial = serial();
    let tmp = tempfile::tempdir().unwrap();
    let name = unique("kill-launcher");
    let out = tmp.path().join("run");
    let mut dp = spawn_dp(&paced_args(out.to_str().unwrap(), &name));
    let kids = pipeline_pids(dp.id(), Duration::from_secs(20));
    wait_rows(&out, 20, Duration::from_secs(20));
    kill(dp.id(), libc::SIGKILL);
    dp.wait().unwrap();
    let t0 = Instant::now();
    while kids.iter().any(|(p, _)| alive(*p)) {
        assert!(
            t0.elapsed() < Duration::from_secs(2),
            "pipeline processes outlived their launcher: {kids:?}"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    // Killed processes clean nothing up: the stale files are there until the next run.
    assert!(!leftovers(&name).is_empty(), "expected stale files after kill -9");
    assert_next_run_is_clean(tmp.path(), &name);
}

#[test]
fn sigint_stops_the_run_in_order() {
    let _serial = serial();
    let tmp = tempfile::tempdir().unwrap();
    let reference = reference(&tmp.path().join("reference"), "600");
    let name = unique("sigint");
    let out = tmp.path().join("run");
    let mut dp = spawn_dp(&paced_args(out.to_str().unwrap(), &name));
    let kids = pipeline_pids(dp.id(), Duration::from_secs(20));
    wait_rows(&out, 30, Duration::from_secs(20));
    kill(dp.id(), libc::SIGINT);
    let status = wait_timeout(&mut dp, Duration::from_secs(3)).expect("dp run did not stop on SIGINT");
    let err = read_stderr(&mut dp);
    assert!(!status.success());
    assert!(err.contains("SIGINT received: stopping the run in order"), "{err}");
    for (pid, n) in &kids {
        assert!(!alive(*pid), "{n} (pid {pid}) outlived the run");
    }
    let n = assert_kept_rows(&out, &reference);
    assert!(n >= 30);
    let m = metrics(&out);
    assert!(m["error"].as_str().unwrap().starts_with("interrupted by SIGINT"), "{m}");
    assert!(out.join("report.md").is_file() && out.join("latency.json").is_file());
    assert_clean(&name);
}
