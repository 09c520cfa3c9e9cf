//! Bad input through the real `dp` binary: every config problem is refused before
//! anything starts with the file, line, column and key; a missing or damaged data directory
//! names the file and field; bad CSV rows name their line and column; a diverging observer
//! stops the run cleanly; SIGINT stops `dp simulate` with complete files; and `dp observe`
//! reproduces a run's estimates.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn dp() -> Command {
    Command::new(env!("CARGO_BIN_EXE_dp"))
}

fn repo(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join(p)
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).to_string()
}

/// A copy of `file` with `edit` applied and every relative path made absolute, in `dir`.
fn edited(dir: &Path, file: &str, edit: impl Fn(String) -> String) -> PathBuf {
    let src = std::fs::read_to_string(repo(file)).unwrap();
    let abs = |s: String| {
        s.replace("\"../vessels/", &format!("\"{}/", repo("config/vessels").display()))
            .replace("\"../gains/", &format!("\"{}/", repo("config/gains").display()))
    };
    let out = dir.join(Path::new(file).file_name().unwrap());
    std::fs::write(&out, edit(abs(src))).unwrap();
    out
}

/// Line (1-based) of the first line of `text` that contains `needle`.
fn line_of(text: &str, needle: &str) -> usize {
    text.lines()
        .position(|l| l.contains(needle))
        .unwrap_or_else(|| panic!("`{needle}` not in the file"))
        + 1
}

fn refused(scenario: &Path, expect: &[&str]) -> String {
    let out = scenario.parent().unwrap().join("out");
    let o = dp()
        .args(["simulate"])
        .arg(scenario)
        .arg("--out")
        .arg(&out)
        .arg("--no-plots")
        .output()
        .unwrap();
    let e = stderr(&o);
    assert!(!o.status.success(), "accepted: {e}");
    for x in expect {
        assert!(e.contains(x), "`{x}` missing from:\n{e}");
    }
    assert!(!out.exists(), "output written for a refused config");
    e
}

#[test]
fn scenario_errors_name_file_line_column_and_key() {
    let cases: Vec<(&str, &str, &str, &str)> = vec![
        (
            "unknown key",
            "max_load_t = 500.0",
            "max_load_t = 500.0\nmax_lode_t = 1.0",
            "unknown field `max_lode_t`",
        ),
        (
            "wrong type",
            "hs_m = 0.5",
            "hs_m = \"high\"",
            "key `environment.waves.hs_m`",
        ),
        ("non-finite", "hs_m = 0.5", "hs_m = nan", "must be a finite number"),
        (
            "rate",
            "control_hz = 10.0",
            "control_hz = 7.0",
            "does not divide the plant rate",
        ),
        (
            "negative noise",
            "tension_noise_fraction = 0.0004",
            "tension_noise_fraction = -0.01",
            "key `sensors.tension_noise_fraction`",
        ),
        (
            "beyond rating",
            "max_load_t = 500.0",
            "max_load_t = 5000.0",
            "exceeds the crane's rating of 1200 t",
        ),
        (
            "ramp",
            "ramp_up_s = [50.0, 800.0]",
            "ramp_up_s = [800.0, 50.0]",
            "key `crane.ramp_up_s`",
        ),
    ];
    for (what, from, to, msg) in cases {
        let dir = tempfile::tempdir().unwrap();
        let f = edited(dir.path(), "config/scenarios/sea_state_2.toml", |s| s.replace(from, to));
        let text = std::fs::read_to_string(&f).unwrap();
        let needle = to.lines().last().unwrap().split(" = ").next().unwrap();
        let line = line_of(&text, &format!("{needle} ="));
        let e = refused(&f, &[msg, &format!("{}:{line}:", f.display())]);
        assert!(
            e.contains("valid") || e.contains("unknown field") || e.contains("expected"),
            "{what}: no hint of what is valid: {e}"
        );
    }
    // A missing required key names the key.
    let dir = tempfile::tempdir().unwrap();
    let f = edited(dir.path(), "config/scenarios/sea_state_2.toml", |s| {
        s.replace("max_load_t = 500.0\n", "")
    });
    refused(&f, &["missing field `max_load_t`", "key `crane`"]);
}

#[test]
fn vessel_and_gain_errors_name_their_file() {
    let dir = tempfile::tempdir().unwrap();
    let vessel = edited(dir.path(), "config/vessels/s175.toml", |s| {
        s.replace("wire_stiffness_n_per_m = 5.0e7", "wire_stiffness_n_per_m = -5.0e7")
    });
    let scen = edited(dir.path(), "config/scenarios/sea_state_2.toml", |s| {
        s.replace(
            &format!("\"{}/s175.toml\"", repo("config/vessels").display()),
            &format!("\"{}\"", vessel.display()),
        )
    });
    let line = line_of(&std::fs::read_to_string(&vessel).unwrap(), "wire_stiffness_n_per_m");
    refused(
        &scen,
        &[
            &format!("{}:{line}:", vessel.display()),
            "key `crane.wire_stiffness_n_per_m`",
            "must be > 0",
        ],
    );

    let dir = tempfile::tempdir().unwrap();
    let gains = edited(dir.path(), "config/gains/default.toml", |s| {
        s.replace(
            "time_constants_s = [1000.0, 1000.0, 1000.0]",
            "time_constants_s = [0.0, 1000.0, 1000.0]",
        )
    });
    let scen = edited(dir.path(), "config/scenarios/sea_state_2.toml", |s| {
        s.replace(
            &format!("\"{}/default.toml\"", repo("config/gains").display()),
            &format!("\"{}\"", gains.display()),
        )
    });
    let line = line_of(&std::fs::read_to_string(&gains).unwrap(), "time_constants_s");
    refused(
        &scen,
        &[
            &format!("{}:{line}:", gains.display()),
            "key `bias.time_constants_s[0]`",
            "T_b > 0",
        ],
    );

    let dir = tempfile::tempdir().unwrap();
    let vessel = edited(dir.path(), "config/vessels/s175.toml", |s| {
        s + "\n[observer_model]\nmass = [[2.6e7, 0.0, 0.0], [0.0, 4.0e7, 0.0], [0.0, 0.0, -7.6e10]]\ndamping = [[4.8e5, 0.0, 0.0], [0.0, 3.6e5, 0.0], [0.0, 0.0, 3.4e9]]\n"
    });
    let scen = edited(dir.path(), "config/scenarios/sea_state_2.toml", |s| {
        s.replace(
            &format!("\"{}/s175.toml\"", repo("config/vessels").display()),
            &format!("\"{}\"", vessel.display()),
        )
    });
    refused(&scen, &["key `observer_model.mass`", "not positive definite"]);
}

/// A data directory with the project's data files, optionally leaving one out or damaging it.
fn data_copy(dir: &Path, skip: Option<&str>, damage: Option<(&str, &dyn Fn(String) -> String)>) -> PathBuf {
    let src = repo("data/s175");
    let dst = dir.join("data");
    std::fs::create_dir_all(&dst).unwrap();
    for f in [
        "s175_hydro.json",
        "s175_force_rao.json",
        "s175_wave_drift.json",
        "wind_coefficients.json",
    ] {
        if Some(f) == skip {
            continue;
        }
        let mut text = std::fs::read_to_string(src.join(f)).unwrap();
        if let Some((name, d)) = damage
            && name == f
        {
            text = d(text);
        }
        std::fs::write(dst.join(f), text).unwrap();
    }
    dst
}

fn simulate_with_data(data: &Path) -> Output {
    let out = tempfile::tempdir().unwrap();
    dp().args(["simulate"])
        .arg(repo("config/scenarios/sea_state_2.toml"))
        .arg("--out")
        .arg(out.path().join("o"))
        .arg("--data-dir")
        .arg(data)
        .args(["--duration", "1", "--no-plots"])
        .output()
        .unwrap()
}

#[test]
fn data_directory_problems_name_the_file_and_field() {
    let o = simulate_with_data(Path::new("/nonexistent/data"));
    let e = stderr(&o);
    assert!(
        !o.status.success() && e.contains("/nonexistent/data") && e.contains("DP_DATA_DIR") && e.contains("--data-dir"),
        "{e}"
    );

    let dir = tempfile::tempdir().unwrap();
    let d = data_copy(dir.path(), Some("s175_force_rao.json"), None);
    let e = stderr(&simulate_with_data(&d));
    assert!(e.contains("s175_force_rao.json") && e.contains("cannot read"), "{e}");

    let dir = tempfile::tempdir().unwrap();
    let nan: &dyn Fn(String) -> String = &|t: String| t.replacen("\"m\": 24609620.0", "\"m\": NaN", 1);
    let d = data_copy(dir.path(), None, Some(("s175_hydro.json", nan)));
    let e = stderr(&simulate_with_data(&d));
    assert!(e.contains("s175_hydro.json") && e.contains("malformed"), "{e}");

    let dir = tempfile::tempdir().unwrap();
    let shape: &dyn Fn(String) -> String =
        &|t: String| t.replacen("\"C_restoring\": [[", "\"C_restoring\": [[[0.0], ", 1);
    let d = data_copy(dir.path(), None, Some(("s175_hydro.json", shape)));
    let e = stderr(&simulate_with_data(&d));
    assert!(e.contains("s175_hydro.json") && e.contains("C_restoring"), "{e}");
}

fn simulate(scenario: &Path, out: &Path, extra: &[&str]) -> Output {
    dp().arg("simulate")
        .arg(scenario)
        .arg("--out")
        .arg(out)
        .args(extra)
        .output()
        .unwrap()
}

#[test]
fn an_unwritable_output_directory_is_named() {
    let o = simulate(
        &repo("config/scenarios/sea_state_2.toml"),
        Path::new("/proc/no-such-dir"),
        &["--duration", "1", "--no-plots"],
    );
    let e = stderr(&o);
    assert!(
        !o.status.success() && e.contains("cannot create the output directory /proc/no-such-dir"),
        "{e}"
    );
    assert!(!e.contains("kept"), "{e}");
}

#[test]
fn a_diverging_observer_stops_the_run_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let o = simulate(&repo("tests/fixtures/diverging.toml"), &out, &["--no-plots"]);
    let e = stderr(&o);
    assert!(!o.status.success(), "{e}");
    assert!(
        e.contains("the observer diverged at tick") && e.contains("innovation"),
        "{e}"
    );
    let csv = std::fs::read_to_string(out.join("timeseries.csv")).unwrap();
    let rows: Vec<&str> = csv.lines().skip(1).collect();
    assert!(!rows.is_empty() && rows.len() < 100, "{} rows", rows.len());
    assert!(
        !csv.contains("NaN") && !csv.contains("inf"),
        "non-finite values were written"
    );
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    assert_eq!(m["complete"], false);
    assert_eq!(m["last_tick"].as_u64(), Some(rows.len() as u64 - 1));
    assert!(m["error"].as_str().unwrap().contains("diverged"));
}

#[test]
fn sigint_stops_dp_simulate_with_complete_files() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let mut child = dp()
        .arg("simulate")
        .arg(repo("config/scenarios/sea_state_2.toml"))
        .arg("--out")
        .arg(&out)
        .args(["--duration", "200000", "--no-plots"])
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(1500));
    let sent = std::time::Instant::now();
    // SAFETY: kill(2) on our own child.
    unsafe { libc::kill(child.id() as i32, libc::SIGINT) };
    let status = child.wait().unwrap();
    assert!(sent.elapsed().as_secs_f64() < 1.0, "took {:?} to stop", sent.elapsed());
    assert!(!status.success());
    let csv = std::fs::read_to_string(out.join("timeseries.csv")).unwrap();
    let mut lines = csv.lines();
    let cols = lines.next().unwrap().split(',').count();
    let mut n = 0;
    for l in lines {
        assert_eq!(l.split(',').count(), cols, "truncated row");
        n += 1;
    }
    assert!(csv.ends_with('\n') && n > 100);
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    assert_eq!(m["complete"], false);
    assert_eq!(m["steps"].as_u64(), Some(n));
    assert!(m["error"].as_str().unwrap().contains("interrupted by signal 2"));
}

#[test]
fn dp_observe_reproduces_the_run_and_reports_bad_rows() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    assert!(
        simulate(
            &repo("config/scenarios/sea_state_2.toml"),
            &run,
            &["--duration", "120", "--no-plots"]
        )
        .status
        .success()
    );
    let est = dir.path().join("est.csv");
    let o = dp()
        .args(["observe", "--input"])
        .arg(run.join("timeseries.csv"))
        .arg("--gains")
        .arg(repo("config/gains/default.toml"))
        .arg("--vessel")
        .arg(repo("config/vessels/s175.toml"))
        .arg("--out")
        .arg(&est)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let mut sim = csv::Reader::from_path(run.join("timeseries.csv")).unwrap();
    let sh = sim.headers().unwrap().clone();
    let mut obs = csv::Reader::from_path(&est).unwrap();
    let oh = obs.headers().unwrap().clone();
    let mut rows = 0;
    for (a, b) in sim.records().zip(obs.records()) {
        let (a, b) = (a.unwrap(), b.unwrap());
        for (i, c) in oh.iter().enumerate() {
            let j = sh.iter().position(|h| h == c).unwrap();
            assert_eq!(&a[j], &b[i], "row {rows}, column {c}");
        }
        rows += 1;
    }
    assert_eq!(rows, 1200);

    // Bad rows: the line and the column, then --skip-bad-rows counts them.
    let text = std::fs::read_to_string(run.join("timeseries.csv")).unwrap();
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let col = lines[0].split(',').position(|h| h == "meas_y").unwrap();
    let mut cells: Vec<String> = lines[10].split(',').map(str::to_string).collect();
    cells[col] = "abc".into();
    lines[10] = cells.join(",");
    let bad = dir.path().join("bad.csv");
    std::fs::write(&bad, lines.join("\n") + "\n").unwrap();
    let o = dp()
        .args(["observe", "--input"])
        .arg(&bad)
        .arg("--gains")
        .arg(repo("config/gains/default.toml"))
        .arg("--out")
        .arg(dir.path().join("e2.csv"))
        .output()
        .unwrap();
    let e = stderr(&o);
    assert!(
        !o.status.success()
            && e.contains("line 11: column `meas_y`: `abc` is not a number")
            && e.contains("--skip-bad-rows"),
        "{e}"
    );
    let o = dp()
        .args(["observe", "--skip-bad-rows", "--input"])
        .arg(&bad)
        .arg("--gains")
        .arg(repo("config/gains/default.toml"))
        .arg("--out")
        .arg(dir.path().join("e3.csv"))
        .output()
        .unwrap();
    assert!(
        o.status.success() && stderr(&o).contains("skipped 1 bad row"),
        "{}",
        stderr(&o)
    );
    let no_cols = dir.path().join("nocols.csv");
    std::fs::write(&no_cols, "t,meas_x\n0,1\n").unwrap();
    let o = dp()
        .args(["observe", "--input"])
        .arg(&no_cols)
        .arg("--gains")
        .arg(repo("config/gains/default.toml"))
        .arg("--out")
        .arg(dir.path().join("e4.csv"))
        .output()
        .unwrap();
    assert!(
        stderr(&o).contains("missing column(s)") && stderr(&o).contains("`meas_tension`"),
        "{}",
        stderr(&o)
    );
}

/// `dp observe` checks every row against the physical bounds the pipeline's readers use (a
/// tension of −1e300 N, a position 1e300 m away), names the file, its own line (the header is
/// line 1) and the column, prints huge numbers in scientific notation, and a divergence names
/// the file's line too.
#[test]
fn dp_observe_refuses_absurd_inputs_naming_the_file_line_and_column() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    assert!(
        simulate(
            &repo("config/scenarios/sea_state_2.toml"),
            &run,
            &["--duration", "20", "--no-plots"]
        )
        .status
        .success()
    );
    let text = std::fs::read_to_string(run.join("timeseries.csv")).unwrap();
    let lines: Vec<String> = text.lines().map(str::to_string).collect();
    let head: Vec<&str> = lines[0].split(',').collect();
    // The file with `value` in `column` on the file's line `line` (1 = the header).
    let with = |name: &str, line: usize, column: &str, value: &str| {
        let col = head.iter().position(|h| *h == column).unwrap();
        let mut l = lines.clone();
        let mut cells: Vec<String> = l[line - 1].split(',').map(str::to_string).collect();
        cells[col] = value.into();
        l[line - 1] = cells.join(",");
        let f = dir.path().join(name);
        std::fs::write(&f, l.join("\n") + "\n").unwrap();
        f
    };
    let observe = |input: &Path, skip: bool| {
        let mut c = dp();
        c.args(["observe", "--scenario", "sea_state_2", "--input"]).arg(input);
        if skip {
            c.arg("--skip-bad-rows");
        }
        c.arg("--out").arg(dir.path().join("est.csv")).output().unwrap()
    };
    for (name, line, column, value, says) in [
        (
            "tension.csv",
            151,
            "meas_tension",
            "-1e300",
            "-1.000000e300 N is outside [0.000000e0",
        ),
        ("north.csv", 101, "meas_x", "1e300", "1.000000e300 m is outside"),
        ("thrust.csv", 42, "ctl_fx", "-3e250", "-3.000000e250 N is outside"),
    ] {
        let f = with(name, line, column, value);
        let o = observe(&f, false);
        let e = stderr(&o);
        let want = format!("{}: line {line}: column `{column}`: {says}", f.display());
        assert!(!o.status.success() && e.contains(&want), "wanted {want:?} in:\n{e}");
        assert!(e.lines().all(|l| l.len() < 400), "a huge number printed in full:\n{e}");
        let o = observe(&f, true);
        assert!(
            o.status.success()
                && stderr(&o).contains(&format!("skipped {}: line {line}: column `{column}`", f.display())),
            "{}",
            stderr(&o)
        );
    }
    // A jump of 500 m (physical, but no observer follows it) diverges: at the file's own line.
    let jump = with("jump.csv", 151, "meas_x", "500");
    let o = observe(&jump, false);
    let e = stderr(&o);
    assert!(
        !o.status.success() && e.contains("input line 151 (t = 14.9): the observer diverged"),
        "{e}"
    );
}

/// docs/protocol.md carries the layouts `dp protocol` reads off the Rust types.
#[test]
fn the_protocol_page_shows_the_current_layouts() {
    let o = dp().arg("protocol").output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let tables = String::from_utf8(o.stdout).unwrap();
    let page = std::fs::read_to_string(repo("docs/protocol.md")).unwrap();
    assert!(
        page.contains(&tables),
        "docs/protocol.md is out of date: paste the output of `dp protocol` into its last section"
    );
    let json = dp().args(["protocol", "--json"]).output().unwrap();
    let v: serde_json::Value = serde_json::from_slice(&json.stdout).unwrap();
    assert_eq!(v["payloads"].as_array().unwrap().len(), 10);
}

#[test]
fn bad_output_options_are_refused_naming_the_option() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("o");
    let o = out.to_str().unwrap();
    for (args, expect) in [
        (
            vec!["simulate", "sea_state_0", "--out", o, "--roll", "1h"],
            "--roll needs --format parquet or both",
        ),
        (
            vec!["simulate", "sea_state_0", "--out", o, "--format", "xlsx"],
            "unknown format `xlsx`; valid: csv, parquet, both",
        ),
        (
            vec![
                "simulate",
                "sea_state_0",
                "--out",
                o,
                "--format",
                "parquet",
                "--roll",
                "5parsecs",
            ],
            "`5parsecs` is not a roll size or time",
        ),
        (
            vec![
                "simulate",
                "sea_state_0",
                "--out",
                o,
                "--format",
                "parquet",
                "--roll",
                "0h",
            ],
            "a roll must be positive",
        ),
        (
            vec!["run", "sea_state_0", "--out", o, "--until-stopped"],
            "--until-stopped needs --mode paced",
        ),
    ] {
        let r = dp().args(&args).output().unwrap();
        assert!(!r.status.success(), "{args:?} succeeded");
        assert!(stderr(&r).contains(expect), "{args:?}: {}", stderr(&r));
        assert!(!out.join("timeseries.csv").exists(), "{args:?} wrote rows");
    }
}
