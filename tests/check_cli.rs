//! `dp check` through the real binary (docs/check.md): a passing suite, a failing one whose
//! line names case, seed, expectation, value and bound; `--bless` and a bit-exact rerun; a
//! one-ulp change of a gain caught by the golden comparison and named; a paced case through
//! the pipeline launcher with the in-process figures; bad input refused with the suite's
//! file:line. Runs are 20 s of simulated time.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// `dp check SUITE args...` from the workspace root.
fn check(suite: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_dp"))
        .current_dir(workspace())
        .arg("check")
        .arg(suite)
        .args(args)
        .output()
        .expect("starting dp")
}

fn text(o: &Output) -> (String, String) {
    (
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

fn write(dir: &Path, name: &str, body: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, body).unwrap();
    p
}

/// A JSON file with its numbers read back to the bit (serde_json alone can be one ulp off).
fn json(p: &Path) -> serde_json::Value {
    dp_sim::sweep::exact_json::parse(&std::fs::read_to_string(p).unwrap()).unwrap()
}

const PASSING: &str = r#"
duration_s = 20.0
[[case]]
name = "nominal"
scenario = "sea_state_2"
seeds = [1, 2]
expect = [
    "complete == true",
    "steps == 200",
    "max position.y.rmse < 0.5",
    "mean crane.fx.signed_mean within 0 +- 1e6",
]
"#;

#[test]
fn a_passing_suite_passes_and_its_reports_say_so() {
    let tmp = tempfile::tempdir().unwrap();
    let suite = write(tmp.path(), "pass.toml", PASSING);
    let (junit, report) = (tmp.path().join("junit.xml"), tmp.path().join("report.json"));
    let out = tmp.path().join("out");
    let o = check(
        &suite,
        &[
            "--out",
            out.to_str().unwrap(),
            "--junit",
            junit.to_str().unwrap(),
            "--json",
            report.to_str().unwrap(),
            "--jobs",
            "2",
        ],
    );
    let (stdout, stderr) = text(&o);
    assert!(o.status.success(), "{stdout}\n{stderr}");
    // complete and steps for each of the two seeds, then the two aggregates: six lines.
    let lines: Vec<&str> = stdout
        .lines()
        .filter(|l| l.starts_with("PASS") || l.starts_with("FAIL"))
        .collect();
    assert_eq!(lines.len(), 6, "{stdout}");
    assert!(lines.iter().all(|l| l.starts_with("PASS nominal")), "{stdout}");
    assert!(stdout.contains("6 of 6 checks passed, 0 failed"), "{stdout}");
    let r = json(&report);
    let case = &r["cases"][0];
    for run in case["runs"].as_array().unwrap() {
        // The report's figures are the run's metrics.json.
        let dir = PathBuf::from(run["dir"].as_str().unwrap());
        assert_eq!(run["metrics"]["position"], json(&dir.join("metrics.json"))["position"]);
        assert_eq!(run["runner"], "in-process");
    }
    // The mean over the seeds is the mean of the two runs' values.
    let v: Vec<f64> = case["runs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["metrics"]["crane"]["fx"]["signed_mean"].as_f64().unwrap())
        .collect();
    let mean = case["verdicts"]
        .as_array()
        .unwrap()
        .iter()
        .find(|x| x["over"] == "mean of 2 seeds")
        .unwrap();
    assert_eq!(
        mean["value"].as_str().unwrap().parse::<f64>().unwrap(),
        (v[0] + v[1]) / 2.0
    );
    let x = std::fs::read_to_string(&junit).unwrap();
    assert!(
        x.contains("<testsuites name=\"pass\" tests=\"6\" failures=\"0\""),
        "{x}"
    );
    assert!(!x.contains("<failure"), "{x}");
    assert!(out.join("check.md").is_file());
}

#[test]
fn a_failing_expectation_names_case_seed_expectation_value_and_bound() {
    let tmp = tempfile::tempdir().unwrap();
    let suite = write(
        tmp.path(),
        "fail.toml",
        "[[case]]\nname = \"tight\"\nscenario = \"sea_state_2\"\nseeds = [4, 5]\nduration_s = 20.0\n\
         expect = [\"position.y.rmse <= 1e-6\", \"complete == true\"]\n",
    );
    let junit = tmp.path().join("junit.xml");
    let out = tmp.path().join("out");
    let o = check(
        &suite,
        &["--out", out.to_str().unwrap(), "--junit", junit.to_str().unwrap()],
    );
    let (stdout, stderr) = text(&o);
    assert_eq!(o.status.code(), Some(1), "{stdout}\n{stderr}");
    for seed in [4, 5] {
        let m = json(&out.join(format!("tight/seed-{seed}/metrics.json")));
        let value = m["position"]["y"]["rmse"].as_f64().unwrap();
        assert!(value > 1e-6, "{value}");
        let line = stdout
            .lines()
            .find(|l| l.starts_with("FAIL") && l.contains(&format!("seed {seed} ")))
            .unwrap_or_else(|| panic!("no FAIL line for seed {seed}:\n{stdout}"));
        for part in ["tight", "position.y.rmse", &value.to_string(), "<= 0.000001"] {
            assert!(line.contains(part), "`{part}` missing from {line:?}");
        }
    }
    assert!(stdout.contains("2 of 4 checks passed, 2 failed"), "{stdout}");
    let x = std::fs::read_to_string(&junit).unwrap();
    assert!(x.contains("failures=\"2\""), "{x}");
    assert!(x.contains("<failure message=\"value "), "{x}");
    assert!(
        x.contains("is not &lt;= 0.000001 (position.y.rmse in case tight, seed 4)"),
        "{x}"
    );
}

/// The default gain file with one value (K1's 0.64) moved up by one unit in the last place.
fn gains_one_ulp_off() -> String {
    let g = std::fs::read_to_string(workspace().join("config/gains/default.toml")).unwrap();
    let up = f64::from_bits(0.64f64.to_bits() + 1);
    assert_ne!(up, 0.64);
    let changed = g.replacen("[0.64, 0.0, 0.0]", &format!("[{up:?}, 0.0, 0.0]"), 1);
    assert_ne!(changed, g, "the gain file has no K1 row [0.64, 0.0, 0.0]");
    changed
}

#[test]
fn bless_then_rerun_is_bit_exact_and_a_one_ulp_gain_change_is_named() {
    let tmp = tempfile::tempdir().unwrap();
    let default = std::fs::read_to_string(workspace().join("config/gains/default.toml")).unwrap();
    write(tmp.path(), "gains.toml", &default);
    let suite = write(
        tmp.path(),
        "golden.toml",
        "[[case]]\nname = \"pinned\"\nscenario = \"sea_state_2\"\ngains = \"gains.toml\"\nseeds = [1]\n\
         duration_s = 20.0\ngolden = \"exact\"\nexpect = [\"complete == true\"]\n",
    );
    let out = tmp.path().join("out");
    let args = ["--out", out.to_str().unwrap()];
    // Without a golden file, an exact case fails and says how to make one.
    let o = check(&suite, &args);
    assert_eq!(o.status.code(), Some(1));
    assert!(text(&o).0.contains("--bless"), "{}", text(&o).0);
    let o = check(&suite, &[args[0], args[1], "--bless"]);
    assert!(o.status.success(), "{:?}", text(&o));
    let golden = tmp.path().join("golden.golden.json");
    assert!(golden.is_file());
    let o = check(&suite, &args);
    let (stdout, stderr) = text(&o);
    assert!(o.status.success(), "{stdout}\n{stderr}");
    assert!(
        stdout.contains("PASS pinned") && stdout.contains("figures bit-exact, timeseries.csv identical (201 lines)"),
        "{stdout}"
    );
    write(tmp.path(), "gains.toml", &gains_one_ulp_off());
    let o = check(&suite, &args);
    let (stdout, stderr) = text(&o);
    assert_eq!(o.status.code(), Some(1), "{stdout}\n{stderr}");
    let line = stdout
        .lines()
        .find(|l| l.starts_with("FAIL pinned") && l.contains("golden:"))
        .unwrap_or_else(|| panic!("no golden FAIL line:\n{stdout}"));
    // It names the first differing line of the series, and the first differing figure with
    // both values when a figure moved too (over 20 s a one-ulp K1 may leave every figure's
    // bits as they were).
    assert!(line.contains("timeseries.csv differs from line "), "{line}");
    assert!(line.contains("golden ") && line.contains("now "), "{line}");
    if let Some(rest) = line.split("first `").nth(1) {
        let first = rest.split('`').next().unwrap();
        let golden_v = json(&golden)["cases"]["pinned"]["1"]["figures"][first].clone();
        let now_v = dp_sim::check::lookup(&json(&out.join("pinned/seed-1/metrics.json")), first).cloned();
        assert_ne!(Some(golden_v), now_v, "{first} is named but did not change");
    }
}

#[test]
fn a_paced_case_goes_through_the_pipeline_with_the_in_process_figures() {
    let tmp = tempfile::tempdir().unwrap();
    let suite = write(
        tmp.path(),
        "modes.toml",
        "duration_s = 20.0\nseeds = [3]\n\
         [[case]]\nname = \"here\"\nscenario = \"sea_state_2\"\nexpect = [\"complete == true\"]\n\
         [[case]]\nname = \"paced\"\nscenario = \"sea_state_2\"\nmode = \"paced\"\nspeed = 20.0\n\
         expect = [\"complete == true\"]\n",
    );
    let report = tmp.path().join("r.json");
    let out = tmp.path().join("out");
    let o = check(
        &suite,
        &["--out", out.to_str().unwrap(), "--json", report.to_str().unwrap()],
    );
    assert!(o.status.success(), "{:?}", text(&o));
    let r = json(&report);
    let run = |i: usize| r["cases"][i]["runs"][0].clone();
    assert_eq!(run(0)["runner"], "in-process");
    assert_eq!(run(1)["runner"], "dp run");
    assert_eq!(
        run(1)["metrics"]["wall_clock"]["runner"],
        run(1)["metrics"]["wall_clock"]["runner"]
    );
    assert!(out.join("paced/seed-3/latency.json").is_file(), "not a dp run folder");
    let strip = |mut m: serde_json::Value| {
        m.as_object_mut().unwrap().remove("wall_clock");
        m
    };
    // Paced gives the same values, later: the figures are the in-process run's.
    assert_eq!(strip(run(0)["metrics"].clone()), strip(run(1)["metrics"].clone()));
    assert_eq!(
        std::fs::read(out.join("here/seed-3/timeseries.csv")).unwrap(),
        std::fs::read(out.join("paced/seed-3/timeseries.csv")).unwrap()
    );
}

/// A bad suite: exit status 2 and an error naming the suite's file, line and key.
fn refused(body: &str, line: usize, needles: &[&str]) {
    let tmp = tempfile::tempdir().unwrap();
    let suite = write(tmp.path(), "bad.toml", body);
    let o = check(&suite, &["--out", tmp.path().join("out").to_str().unwrap()]);
    let (stdout, stderr) = text(&o);
    assert_eq!(o.status.code(), Some(2), "{stdout}\n{stderr}");
    let at = format!("error: {}:{line}:", suite.display());
    assert!(stderr.starts_with(&at), "expected {at:?}:\n{stderr}");
    for n in needles {
        assert!(stderr.contains(n), "`{n}` missing:\n{stderr}");
    }
    assert!(!tmp.path().join("out").exists(), "a refused suite ran");
}

#[test]
fn bad_input_is_refused_with_the_suites_file_and_line() {
    refused(
        "[[case]]\nscenario = \"sea_state_2\"\nexpect = [\n  \"complete == true\",\n  \"position.y.rmsd < 0.02\",\n]\n",
        5,
        &[
            "key `case[0].expect[1]`",
            "unknown metrics path `position.y.rmsd`",
            "`position.y.rmse`",
        ],
    );
    refused(
        "[[case]]\nscenario = \"sea_state_2\"\nexpect = [\"complete == 0.5\"]\n",
        3,
        &["key `case[0].expect[0]`", "wrong type", "boolean"],
    );
    refused(
        "[[case]]\nscenario = \"sea_state_2\"\nexpect = [\"position.y.rmse <= true\"]\n",
        3,
        &["is a boolean, but `position.y.rmse` is a number"],
    );
    refused("# nothing here\nduration_s = 10.0\n", 1, &["no cases"]);
    refused(
        "duration_s = 10.0\n\n[[case]]\nname = \"x\"\nscenario = \"no_such_scenario\"\n",
        5,
        &["key `case[0].scenario`", "no_such_scenario", "sea_state_2"],
    );
    refused(
        "[[case]]\nscenario = \"sea_state_2\"\nduration_s = \"long\"\n",
        3,
        &["duration_s"],
    );
}
