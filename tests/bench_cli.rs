//! `dp bench` through the real binary: a short run in each waiting mode writes bench.md,
//! bench.json and latency.png with every pipeline source, a positive ping-pong baseline for
//! every hop, and leaves no /dev/shm files of any of its run prefixes. The timing targets are
//! checked and reported by the benchmark itself, never asserted here. The lab's studies (the
//! floors, the instrumented ping-pongs, the warm steps) are tested in lab/tests/lab_cli.rs.

mod pipeline_support;

use pipeline_support::*;
use std::path::Path;

const SOURCES: [&str; 7] = [
    "observer_step",
    "plant_tick",
    "truth_channel",
    "meas_channel",
    "est_channel",
    "ctl_channel",
    "end_to_end",
];
const PAYLOADS: [&str; 4] = ["truth", "meas", "est", "ctl"];
const ROUND_TRIPS: u64 = 400;

/// Files in /dev/shm of any prefix of the bench run `name` (dp_<name>. and dp_<name>-….).
fn bench_leftovers(name: &str) -> Vec<String> {
    shm_files(&format!("dp_{name}"))
}

fn bench(mode: &str, name: &str, out: &Path, extra: &[&str]) -> serde_json::Value {
    let out_s = out.to_str().unwrap();
    let rt = ROUND_TRIPS.to_string();
    let mut args = vec![
        "bench",
        "--mode",
        mode,
        "--duration",
        "5",
        "--round-trips",
        &rt,
        "--name",
        name,
        "--out",
        out_s,
    ];
    args.extend_from_slice(extra);
    let (o, _) = dp_cmd(&args);
    assert_success(&o, &format!("dp bench --mode {mode}"));
    let l = bench_leftovers(name);
    assert!(l.is_empty(), "dp bench {name} left files in /dev/shm: {l:?}");
    let md = std::fs::read_to_string(out.join("bench.md")).expect("bench.md");
    for s in SOURCES {
        assert!(md.contains(s), "bench.md lacks {s}:\n{md}");
    }
    for p in PAYLOADS {
        assert!(
            md.contains(&format!("baseline {p} (")),
            "bench.md lacks the {p} baseline:\n{md}"
        );
    }
    assert!(out.join("latency.png").is_file(), "no latency.png");
    let text = std::fs::read_to_string(out.join("bench.json")).expect("bench.json");
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("bench.json: {e}\n{text}"))
}

fn check_common(v: &serde_json::Value, ticks: u64) {
    let sources = &v["pipeline"]["sources"];
    for s in SOURCES {
        let st = &sources[s]["stats"];
        assert_eq!(st["count"].as_u64(), Some(ticks), "{s}: {st}");
        assert!(st["p50_ns"].as_u64().unwrap() > 0, "{s}: {st}");
        assert!(
            st["max_ns"].as_u64().unwrap() >= st["p99_ns"].as_u64().unwrap(),
            "{s}: {st}"
        );
    }
    for p in PAYLOADS {
        let b = &v["baseline"]["payloads"][p];
        let st = &b["one_way_rtt_half"];
        assert_eq!(st["count"].as_u64(), Some(ROUND_TRIPS), "{p}: {b}");
        assert!(st["p50_ns"].as_u64().unwrap() > 0, "{p}: {b}");
        assert!(b["payload_bytes"].as_u64().unwrap() > 0, "{p}: {b}");
    }
    let hops = v["hops"].as_array().expect("hops");
    assert_eq!(hops.len(), 4);
    for h in hops {
        assert!(h["baseline_p50_ns"].as_u64().unwrap() > 0, "{h}");
        assert!(h["pipeline_p50_ns"].as_u64().unwrap() > 0, "{h}");
        assert!(h["ratio_p50"].as_f64().unwrap() > 0.0, "{h}");
        // Reported either way, never asserted.
        assert!(h["within_target_p50"].is_boolean(), "{h}");
    }
    assert!(v["machine"]["cores"].as_u64().unwrap() >= 1);
    assert!(v["machine"]["loadavg_before"][0].as_f64().is_some());
}

/// The whole-scenario throughput: dp simulate and dp run, each against its target.
fn check_throughput(v: &serde_json::Value, md: &str) {
    let tp = v["throughput"].as_array().expect("throughput");
    let runners: Vec<&str> = tp.iter().map(|t| t["runner"].as_str().unwrap()).collect();
    assert_eq!(runners, ["dp simulate", "dp run"]);
    for t in tp {
        assert_eq!(t["simulated_s"].as_f64(), Some(5.0), "{t}");
        assert!(t["simulated_s_per_wall_s"].as_f64().unwrap() > 0.0, "{t}");
        // Each runner is printed against its target, whether it meets it or not.
        assert!(t["within_target"].is_boolean(), "{t}");
    }
    assert_eq!(tp[0]["target"], "≥ 4000× real time", "{tp:?}");
    assert!(
        tp[1]["target"].as_str().unwrap().ends_with("dp simulate (≤ 1.3×)"),
        "{tp:?}"
    );
    assert!(md.contains("Whole-scenario throughput"), "{md}");
    assert!(md.contains("| target | met? |"), "{md}");
}

#[test]
fn bench_blocking_reports_every_source_a_baseline_and_the_throughput() {
    let _serial = serial();
    let tmp = tempfile::tempdir().unwrap();
    let name = unique("bb");
    let out = tmp.path().join("bench");
    let v = bench("blocking", &name, &out, &["--throughput", "--throughput-duration", "5"]);
    check_common(&v, 50);
    assert_eq!(v["waiting"], "block");
    assert_eq!(v["pinned"], true);
    let md = std::fs::read_to_string(out.join("bench.md")).unwrap();
    check_throughput(&v, &md);
}

#[test]
fn bench_spin_reports_every_source_a_baseline_and_the_throughput() {
    let _serial = serial();
    let tmp = tempfile::tempdir().unwrap();
    let name = unique("bs");
    let out = tmp.path().join("bench");
    let v = bench("spin", &name, &out, &["--throughput", "--throughput-duration", "5"]);
    check_common(&v, 50);
    assert_eq!(v["waiting"], "spin");
    assert_eq!(v["pinned"], false);
    let md = std::fs::read_to_string(out.join("bench.md")).unwrap();
    check_throughput(&v, &md);
}

#[test]
fn bench_has_no_lab_options() {
    for opt in ["--steps", "--pingpong-work-kb", "--recorder-nice"] {
        let (o, _) = dp_cmd(&["bench", opt, "1", "--out", "/nonexistent/x"]);
        assert!(!o.status.success(), "dp bench took {opt}");
        assert!(
            stderr(&o).contains(&format!("unexpected argument '{opt}'")),
            "{}",
            stderr(&o)
        );
    }
}

#[test]
fn bench_refuses_a_name_too_long_for_its_prefixes() {
    let (o, _) = dp_cmd(&["bench", "--name", "a_name_of_16_chr", "--out", "/nonexistent/x"]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("at most 15 characters"), "{}", stderr(&o));
}

/// A paced.json latency's (p50, p99, max) in µs.
fn p50_p99_max(v: &serde_json::Value) -> (f64, f64, f64) {
    let get = |k: &str| v[k].as_f64().unwrap_or_else(|| panic!("no {k} in {v}"));
    (get("p50"), get("p99"), get("max"))
}

#[test]
fn bench_paced_runs_the_real_time_study_in_four_configurations() {
    let _serial = serial();
    let tmp = tempfile::tempdir().unwrap();
    let name = unique("bp");
    let out = tmp.path().join("bench");
    bench("blocking", &name, &out, &["--paced", "--paced-duration", "3"]);
    let l = bench_leftovers(&name);
    assert!(l.is_empty(), "the paced study left files in /dev/shm: {l:?}");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("paced.json")).expect("paced.json")).unwrap();
    let configs = v["configs"].as_array().expect("configs");
    let names: Vec<&str> = configs.iter().map(|c| c["config"].as_str().unwrap()).collect();
    assert_eq!(
        names,
        ["plain (block)", "anticipation", "SCHED_FIFO + mlockall", "both"]
    );
    for c in configs {
        // 3 s at 10 Hz, paced at 1x: every tick's round trip is timed, each within the run.
        let (p50, p99, max) = p50_p99_max(&c["end_to_end_us"]);
        assert!(p50 > 0.0 && p50 <= p99 && p99 <= max && max < 3e6, "{c}");
        assert!(c["observer_step_us"]["p50"].as_f64().unwrap() > 0.0, "{c}");
        // A paced run at 1x sleeps most of the time: its processes use far less than a CPU.
        let cpu = c["cpu_percent_of_one_cpu"].as_f64().unwrap();
        assert!(cpu > 0.0 && cpu < 100.0, "{c}");
    }
    assert!(v.get("cold_ping_pong").is_none(), "the cold floor is the lab's: {v}");
    let md = std::fs::read_to_string(out.join("bench.md")).unwrap();
    assert!(md.contains("Real-time latency: paced at 1x"), "{md}");
}
