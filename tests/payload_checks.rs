//! Every payload is checked where it is read: an outside stage (Python, `dp run --exec`) that
//! sends NaN, ±inf or an absurd value from some tick on is refused by the process that reads it
//! — the run stops in order with every row before that tick kept, and its outcome names the
//! role that sent it, the channel, the field and the tick — or, for a bad estimate, the
//! controller rides through on its last valid estimate for at most 3 s (dead reckoning) and
//! says so. In every case no bad value reaches the plant: every cell of timeseries.csv is finite.
//!
//! Needs a Python with the package `iceoryx2` (0.10.0) and `numpy`, as tests/python_stage.rs.

mod pipeline_support;

use pipeline_support::*;
use std::path::{Path, PathBuf};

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

/// A 20 s lockstep run of SS2 with `role` taken by the bad stage (`args`: FIELD INDEX VALUE
/// FROM [UNTIL]); its output folder and stderr.
fn run_bad(py: &str, tmp: &Path, tag: &str, role: &str, args: &str) -> (PathBuf, bool, String) {
    let out = tmp.join(tag);
    let script = workspace().join("tests/fixtures/bad_stage.py");
    let exec = format!("{role}={py} {} {args}", script.display());
    let (o, _) = dp_cmd(&[
        "run",
        "sea_state_2",
        "--out",
        out.to_str().unwrap(),
        "--duration",
        "20",
        "--no-plots",
        "--exec",
        &exec,
    ]);
    (out, o.status.success(), stderr(&o))
}

/// Every non-empty cell of every row is a finite number (an estimate the recorder refused is
/// written as no estimate: empty cells); the number of rows.
fn assert_all_finite(dir: &Path) -> usize {
    let (header, rows) = csv_lines(dir);
    let names: Vec<&str> = header.split(',').collect();
    for (k, r) in rows.iter().enumerate() {
        for (name, cell) in names.iter().zip(r.split(',')) {
            if cell.is_empty() {
                assert!(name.starts_with("est_"), "row {k}: {name} is empty");
                continue;
            }
            let v: f64 = cell.parse().unwrap_or_else(|_| panic!("row {k}: {name} = {cell:?}"));
            assert!(v.is_finite(), "row {k}: {name} = {v}");
        }
    }
    rows.len()
}

/// The run was refused: it failed, kept exactly `rows` rows (those before the refused tick),
/// and its error (metrics.json and stderr) names each of `names`.
fn assert_refused(out: &Path, ok: bool, err: &str, rows: usize, names: &[&str]) {
    assert!(!ok, "the run succeeded:\n{err}");
    assert_eq!(assert_all_finite(out), rows, "{err}");
    let m = metrics(out);
    assert_eq!(m["complete"], false);
    let e = m["error"].as_str().expect("an error");
    for n in names {
        assert!(e.contains(n), "metrics.json's error does not name {n:?}: {e}");
        assert!(err.contains(n), "stderr does not name {n:?}:\n{err}");
    }
}

#[test]
fn bad_measurements_from_an_outside_sensors_stage_are_refused_and_named() {
    let Some(py) = python() else { return };
    let _serial = serial();
    let tmp = tempfile::tempdir().unwrap();
    for (tag, args, field) in [
        ("nan", "body.north -1 nan 50", "north is NaN"),
        ("neg-inf", "body.tension -1 -inf 50", "tension is -inf"),
        ("absurd", "body.tension -1 -1e300 50", "tension = -1.000000e300 N"),
    ] {
        let (out, ok, err) = run_bad(&py, tmp.path(), tag, "sensors", args);
        assert_refused(
            &out,
            ok,
            &err,
            50,
            &["Meas of tick 50", "dp/measurement", "from the sensors role", field],
        );
    }
}

#[test]
fn bad_commands_from_an_outside_controller_are_refused_before_the_plant_takes_them() {
    let Some(py) = python() else { return };
    let _serial = serial();
    let tmp = tempfile::tempdir().unwrap();
    for (tag, args, field) in [
        ("nan", "body.demands 0 nan 50", "demands[0] is NaN"),
        ("inf", "body.command.tau 1 inf 50", "command.tau[1] is inf"),
        ("absurd", "body.demands 2 1e300 50", "demands[2] = 1.000000e300 N"),
    ] {
        let (out, ok, err) = run_bad(&py, tmp.path(), tag, "controller", args);
        assert_refused(
            &out,
            ok,
            &err,
            50,
            &["Ctl of tick 50", "dp/command", "from the controller role", field],
        );
    }
}

/// A bad estimate: the controller holds the last valid one (tick 49) for 3 s (30 ticks), then
/// refuses at tick 80; the 30 held rows have no estimate and finite truth.
#[test]
fn bad_estimates_are_ridden_through_for_three_seconds_then_refused() {
    let Some(py) = python() else { return };
    let _serial = serial();
    let tmp = tempfile::tempdir().unwrap();
    for (tag, args, field) in [
        ("nan", "body.estimate.eta 0 nan 50", "estimate.eta[0] (η̂ north) is NaN"),
        ("inf", "body.estimate.nu 0 inf 50", "estimate.nu[0] (ν̂ surge) is inf"),
        (
            "absurd",
            "body.estimate.eta 1 1e300 50",
            "estimate.eta[1] (η̂ east) = 1.000000e300 m",
        ),
        ("code", "body.status -1 7 50", "status = 7 is not a valid code"),
    ] {
        let (out, ok, err) = run_bad(&py, tmp.path(), tag, "observer", args);
        assert_refused(
            &out,
            ok,
            &err,
            80,
            &[
                "Est of tick 80",
                "dp/estimate",
                "from the observer role",
                field,
                "dead reckoning on the estimate of tick 49 since tick 50 reached its limit of 3 s",
            ],
        );
        let fallbacks = metrics(&out)["fallbacks"].to_string();
        assert!(
            fallbacks.contains("dp-controller: dead reckoning from tick 50: holding the estimate of tick 49"),
            "{fallbacks}"
        );
    }
}

/// A glitch of five ticks: held through, said in the outcome, and the run completes.
#[test]
fn a_short_glitch_in_the_estimates_is_held_through_and_reported() {
    let Some(py) = python() else { return };
    let _serial = serial();
    let tmp = tempfile::tempdir().unwrap();
    let (out, ok, err) = run_bad(&py, tmp.path(), "glitch", "observer", "body.estimate.eta 2 nan 50 55");
    assert!(ok, "{err}");
    assert_eq!(assert_all_finite(&out), 200);
    assert!(
        err.contains("dp-controller: dead reckoning from tick 50")
            && err
                .contains("dp-controller: estimate valid again at tick 55: dead reckoning ended after 5 ticks (0.5 s)"),
        "{err}"
    );
    let m = metrics(&out);
    assert_eq!(m["complete"], true);
    let f = m["fallbacks"].as_array().expect("fallbacks in metrics.json");
    assert_eq!(f.len(), 1, "{f:?}");
    assert!(
        f[0].as_str().unwrap().contains("estimate.eta[2] (η̂ heading) is NaN"),
        "{f:?}"
    );
    // The rows of the held ticks carry no estimate; the others do.
    let (header, rows) = csv_lines(&out);
    let i = header.split(',').position(|c| c == "est_x").unwrap();
    let est = |k: usize| rows[k].split(',').nth(i).unwrap().to_string();
    assert!(!est(49).is_empty() && !est(55).is_empty());
    assert!((50..55).all(|k| est(k).is_empty()));
}
