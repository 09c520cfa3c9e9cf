//! `dp run` in lockstep over real iceoryx2 between the four real processes writes the same
//! bytes as the in-process `dp simulate` (timeseries.csv, and metrics.json but for its
//! `wall_clock` object), the same again on a second run, and different bytes for another seed.

mod pipeline_support;

use pipeline_support::*;

const DURATION: &str = "120";

#[test]
fn lockstep_run_is_byte_identical_to_simulate_and_to_a_second_run() {
    let _serial = serial();
    let tmp = tempfile::tempdir().unwrap();
    let ss2 = ss2();
    let scenario = ss2.to_str().unwrap();
    let dir = |n: &str| tmp.path().join(n);
    let sim = dir("simulate");
    let (o, _) = dp_cmd(&[
        "simulate",
        scenario,
        "--out",
        sim.to_str().unwrap(),
        "--duration",
        DURATION,
        "--no-plots",
    ]);
    assert_success(&o, "dp simulate");
    let run = |out: &std::path::Path, name: &str, extra: &[&str]| {
        let mut args = vec![
            "run",
            scenario,
            "--out",
            out.to_str().unwrap(),
            "--duration",
            DURATION,
            "--no-plots",
            "--name",
            name,
        ];
        args.extend_from_slice(extra);
        let (o, t) = dp_cmd(&args);
        assert_success(&o, &format!("dp run {extra:?}"));
        assert_clean(name);
        eprintln!("dp run {extra:?}: {:.2} s", t.as_secs_f64());
        o
    };
    let (r1, r2, r3) = (dir("run1"), dir("run2"), dir("run_seed2"));
    let o1 = run(&r1, &unique("ls1"), &[]);
    run(&r2, &unique("ls2"), &["--mode", "lockstep"]);
    run(&r3, &unique("ls3"), &["--seed", "2"]);

    let rows = assert_whole_rows(&sim);
    assert_eq!(rows, 1200, "120 s at 10 Hz");
    assert!(
        csv_bytes(&sim) == csv_bytes(&r1),
        "timeseries.csv of dp run differs from dp simulate"
    );
    assert!(csv_bytes(&r1) == csv_bytes(&r2), "two dp runs differ");
    let m_sim = metrics_text_without_wall_clock(&sim);
    assert_eq!(
        m_sim,
        metrics_text_without_wall_clock(&r1),
        "metrics.json (without wall_clock)"
    );
    assert_eq!(m_sim, metrics_text_without_wall_clock(&r2));

    // Another seed gives other noise, hence other rows and metrics.
    assert!(csv_bytes(&r3) != csv_bytes(&r1), "seed 2 gave the same rows as seed 1");
    assert_ne!(metrics_text_without_wall_clock(&r3), m_sim);
    assert_eq!(metrics(&r3)["seed"], 2);

    // The run's own parts: its wall clock, latency.json, the summary on stderr.
    let m1 = metrics(&r1);
    assert_eq!(m1["complete"], true);
    assert_eq!(m1["wall_clock"]["runner"], "run lockstep");
    assert_eq!(m1["wall_clock"]["overruns"], 0);
    let lat: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(r1.join("latency.json")).unwrap()).unwrap();
    for source in [
        "plant_tick",
        "observer_step",
        "truth_channel",
        "meas_channel",
        "est_channel",
        "ctl_channel",
        "end_to_end",
    ] {
        let s = &lat["sources"][source];
        assert_eq!(s["count"], 1200, "latency.json {source}: {s}");
        let (p50, p99, max) = (
            s["p50_ns"].as_u64().unwrap(),
            s["p99_ns"].as_u64().unwrap(),
            s["max_ns"].as_u64().unwrap(),
        );
        assert!(0 < p50 && p50 <= p99 && p99 <= max, "{source}: {s}");
    }
    let err = stderr(&o1);
    assert!(err.contains("end_to_end") && err.contains("1200 ticks"), "{err}");
}

/// `--gains` replaces the scenario's gain file in every process as in `dp simulate` (here a
/// built-in name), and the paper's gains give another run than the default ones.
#[test]
fn run_with_other_gains_equals_simulate_with_them() {
    let _serial = serial();
    let tmp = tempfile::tempdir().unwrap();
    let out = |n: &str| tmp.path().join(n);
    let common = ["--duration", "30", "--no-plots", "--gains", "paper"];
    let (o, _) = dp_cmd(
        &[
            &["simulate", "sea_state_2", "--out", out("sim").to_str().unwrap()][..],
            &common,
        ]
        .concat(),
    );
    assert_success(&o, "dp simulate --gains paper");
    let (o, _) = dp_cmd(
        &[
            &["run", "sea_state_2", "--out", out("run").to_str().unwrap()][..],
            &common,
        ]
        .concat(),
    );
    assert_success(&o, "dp run --gains paper");
    assert!(
        csv_bytes(&out("sim")) == csv_bytes(&out("run")),
        "dp run --gains differs from dp simulate --gains"
    );
    let (o, _) = dp_cmd(&[
        "run",
        "sea_state_2",
        "--out",
        out("default").to_str().unwrap(),
        "--duration",
        "30",
        "--no-plots",
    ]);
    assert_success(&o, "dp run");
    assert!(
        csv_bytes(&out("default")) != csv_bytes(&out("run")),
        "the paper's gains changed nothing"
    );
}

/// A run whose vessel heels past its deck edge stops there in both runners with the same rows:
/// `high_load` with a 140 m wire (70 m in the paper), whose roll becomes unstable at ≈ 600 t on
/// the unlevelled hull (docs/reproduction.md). dp-plant does not publish the truth past the deck
/// edge; `dp simulate` ends on the same tick.
#[test]
fn a_vessel_past_its_deck_edge_stops_both_runners_on_the_same_tick() {
    let _serial = serial();
    let tmp = tempfile::tempdir().unwrap();
    let cfg = workspace().join("config");
    let vessel = std::fs::read_to_string(cfg.join("vessels/s175.toml"))
        .unwrap()
        .replace("wire_length_m = 70.0", "wire_length_m = 140.0");
    std::fs::write(tmp.path().join("s175_long_wire.toml"), vessel).unwrap();
    let scenario = std::fs::read_to_string(cfg.join("scenarios/high_load.toml"))
        .unwrap()
        .replace("../vessels/s175.toml", "s175_long_wire.toml")
        .replace("../gains/", &format!("{}/gains/", cfg.display()));
    let path = tmp.path().join("long_wire.toml");
    std::fs::write(&path, scenario).unwrap();
    let out = |n: &str| tmp.path().join(n);
    let args = |cmd: &'static str, o: &std::path::Path| {
        vec![
            cmd.to_string(),
            path.display().to_string(),
            "--out".into(),
            o.display().to_string(),
            "--no-plots".into(),
        ]
    };
    let run = |a: Vec<String>| {
        let a: Vec<&str> = a.iter().map(String::as_str).collect();
        dp_cmd(&a).0
    };
    let sim = run(args("simulate", &out("sim")));
    let name = unique("deck");
    let mut a = args("run", &out("run"));
    a.extend(["--name".to_string(), name.clone()]);
    let piped = run(a);
    for (what, o) in [("dp simulate", &sim), ("dp run", &piped)] {
        assert!(!o.status.success(), "{what} ran on past the deck edge");
        let err = stderr(o);
        assert!(
            err.contains("the vessel's roll reached") && err.contains("past the deck-edge immersion at 0.435 rad"),
            "{what}: {err}"
        );
    }
    assert_clean(&name);
    // The roll diverges once the hook load passes ≈ 600 t: between 500 and 650 s.
    let rows = assert_whole_rows(&out("sim"));
    assert!((5000..6500).contains(&rows), "{rows} rows");
    assert!(csv_bytes(&out("sim")) == csv_bytes(&out("run")), "the rows differ");
    assert_eq!(metrics(&out("run"))["last_tick"], rows as u64 - 1);
}
