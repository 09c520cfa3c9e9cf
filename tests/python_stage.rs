//! An outside process in the loop: the numpy passive observer of
//! `clients/python/examples/observer.py` takes the observer role of a real pipeline over real
//! iceoryx2 (`dp run --exec observer=...`). Two lockstep runs give the same bytes; it keeps the
//! vessel on station as the Rust observer does (its estimate agrees with the Rust one to
//! rounding); a killed Python stage is noticed within 1 s and named.
//!
//! Needs a Python with the packages `iceoryx2` (0.10.0) and `numpy`: `$DP_PYTHON`, else
//! `python3`. Without them the tests say so and pass, unless `$DP_REQUIRE_PYTHON` is set (as
//! `.ci/run` does, after installing them in a virtual environment), when they fail.

mod pipeline_support;

use pipeline_support::*;
use std::path::Path;
use std::time::{Duration, Instant};

fn python() -> Option<String> {
    let py = std::env::var("DP_PYTHON").unwrap_or_else(|_| "python3".into());
    let ok = std::process::Command::new(&py)
        .args(["-c", "import iceoryx2, numpy"])
        .output()
        .is_ok_and(|o| o.status.success());
    if ok {
        return Some(py);
    }
    assert!(
        std::env::var_os("DP_REQUIRE_PYTHON").is_none(),
        "{py} lacks the packages iceoryx2 and numpy, and DP_REQUIRE_PYTHON is set"
    );
    eprintln!("skipped: {py} lacks the packages iceoryx2 and numpy (pip install iceoryx2==0.10.0 numpy)");
    None
}

fn exec_observer(py: &str) -> String {
    format!(
        "observer={py} {}",
        workspace().join("clients/python/examples/observer.py").display()
    )
}

fn column(dir: &Path, name: &str) -> Vec<f64> {
    let (header, rows) = csv_lines(dir);
    let i = header
        .split(',')
        .position(|c| c == name)
        .unwrap_or_else(|| panic!("no column {name}"));
    rows.iter()
        .map(|r| r.split(',').nth(i).unwrap().parse().unwrap())
        .collect()
}

fn max_offset(dir: &Path) -> f64 {
    column(dir, "x")
        .iter()
        .zip(column(dir, "y"))
        .map(|(x, y)| x.hypot(y))
        .fold(0.0, f64::max)
}

#[test]
fn the_python_observer_runs_the_loop_deterministically_and_keeps_station() {
    let Some(py) = python() else { return };
    let _serial = serial();
    let tmp = tempfile::tempdir().unwrap();
    let exec = exec_observer(&py);
    let run = |tag: &str| {
        let out = tmp.path().join(tag);
        let (o, _) = dp_cmd(&[
            "run",
            "sea_state_2",
            "--out",
            out.to_str().unwrap(),
            "--duration",
            "120",
            "--no-plots",
            "--exec",
            &exec,
        ]);
        assert_success(&o, &format!("dp run --exec ({tag})"));
        out
    };
    let (a, b) = (run("py1"), run("py2"));
    assert!(
        csv_bytes(&a) == csv_bytes(&b),
        "two runs with the Python observer differ"
    );
    assert_eq!(metrics(&a)["complete"], true);

    let rust = tmp.path().join("rust");
    let (o, _) = dp_cmd(&[
        "run",
        "sea_state_2",
        "--out",
        rust.to_str().unwrap(),
        "--duration",
        "120",
        "--no-plots",
    ]);
    assert_success(&o, "dp run");
    let (off_py, off_rust) = (max_offset(&a), max_offset(&rust));
    eprintln!("max horizontal offset: Python observer {off_py:.4} m, Rust observer {off_rust:.4} m");
    assert!(off_py <= 2.0 * off_rust, "{off_py} m against {off_rust} m");
    // The same equations: the estimates agree to rounding (numpy sums in another order).
    for col in ["est_x", "est_y", "est_psi", "est_crane_fx", "est_crane_fy"] {
        let scale = column(&rust, col).iter().fold(1e-3, |m, v| f64::max(m, v.abs()));
        let diff = column(&a, col)
            .iter()
            .zip(column(&rust, col))
            .map(|(p, r)| (p - r).abs())
            .fold(0.0, f64::max);
        assert!(diff <= 1e-9 * scale, "{col}: differs by {diff} (scale {scale})");
    }
}

#[test]
fn a_killed_python_stage_is_noticed_and_named_within_a_second() {
    let Some(py) = python() else { return };
    let _serial = serial();
    let tmp = tempfile::tempdir().unwrap();
    let name = unique("kill-py");
    let out = tmp.path().join("run");
    let exec = exec_observer(&py);
    let mut dp = spawn_dp(&[
        "run",
        "sea_state_2",
        "--out",
        out.to_str().unwrap(),
        "--duration",
        "600",
        "--no-plots",
        "--name",
        &name,
        "--mode",
        "paced",
        "--speed",
        "50",
        "--exec",
        &exec,
    ]);
    wait_rows(&out, 40, Duration::from_secs(30));
    let kids = children_of(dp.id());
    let (victim, _) = *kids
        .iter()
        .find(|(_, n)| n.starts_with("python"))
        .unwrap_or_else(|| panic!("no Python stage among {kids:?}"));
    kill(victim, libc::SIGKILL);
    let t0 = Instant::now();
    let status = wait_timeout(&mut dp, Duration::from_secs(10)).expect("dp run did not end after the kill");
    let took = t0.elapsed();
    let err = read_stderr(&mut dp);
    eprintln!(
        "Python stage killed: dp run ended {:.0} ms later",
        took.as_secs_f64() * 1e3
    );
    assert!(took < Duration::from_secs(1), "dp run took {took:?}");
    assert!(!status.success());
    let named = format!(
        "the observer role's `{}` (pid {victim}) was killed by signal 9",
        &exec["observer=".len()..]
    );
    assert!(err.contains(&named), "stderr does not say {named:?}:\n{err}");
    assert!(assert_whole_rows(&out) >= 40);
    assert_eq!(metrics(&out)["complete"], false);
    for (pid, n) in &kids {
        assert!(!alive(*pid), "{n} (pid {pid}) outlived the run");
    }
    assert_clean(&name);
}

/// `dp bench --exec`: the hop the outside observer sends on (Est, received and timed by the
/// Rust controller) beside the ping-pong baseline of the same payload; the hop it receives on is
/// reported as not measured.
#[test]
fn dp_bench_reports_the_outside_stages_hop() {
    let Some(py) = python() else { return };
    let _serial = serial();
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("bench");
    let name = format!("bpy{}", std::process::id() % 100_000);
    let exec = exec_observer(&py);
    let (o, _) = dp_cmd(&[
        "bench",
        "--duration",
        "5",
        "--round-trips",
        "400",
        "--name",
        &name,
        "--out",
        out.to_str().unwrap(),
        "--no-plots",
        "--exec",
        &exec,
    ]);
    assert_success(&o, "dp bench --exec");
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("bench.json")).unwrap()).unwrap();
    let hops = v["hops"].as_array().unwrap();
    let est = hops.iter().find(|h| h["source"] == "est_channel").expect("the Est hop");
    assert!(
        est["pipeline_p50_ns"].as_u64().unwrap() > 0 && est["baseline_p50_ns"].as_u64().unwrap() > 0,
        "{est}"
    );
    assert_eq!(v["unmeasured_hops"], serde_json::json!(["meas_channel"]));
    assert!(
        shm_files(&format!("dp_{name}")).is_empty(),
        "dp bench left files in /dev/shm"
    );
    let md = std::fs::read_to_string(out.join("bench.md")).unwrap();
    assert!(md.contains("not measured here: meas_channel"), "{md}");
}
