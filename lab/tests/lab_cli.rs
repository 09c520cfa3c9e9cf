//! The lab's studies through the real `dp-lab` binary, each short: the floor under dp run
//! (the ring waited as the pipeline waits, both floors following from the figures beside
//! them), the ping-pongs with idle pollers and with a step's memory traffic, the warm step
//! replay, the cold ping-pong under a paced tick and the launcher at a higher nice value. Every
//! study leaves no /dev/shm files of its run prefixes. Timing targets are reported, never
//! asserted.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::sync::{Mutex, MutexGuard};

const PAYLOADS: [&str; 4] = ["truth", "meas", "est", "ctl"];
const ROUND_TRIPS: u64 = 400;

static SERIAL: Mutex<()> = Mutex::new(());

/// One study at a time: several processes each on a 2-core machine.
fn serial() -> MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn unique(tag: &str) -> String {
    format!("l{}-{tag}", std::process::id())
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Files in /dev/shm of any prefix of the run `name` (dp_<name>-….).
fn leftovers(name: &str) -> Vec<String> {
    std::fs::read_dir("/dev/shm")
        .map(|d| {
            d.filter_map(|e| e.ok())
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .filter(|f| f.starts_with(&format!("dp_{name}")))
                .collect()
        })
        .unwrap_or_default()
}

/// Runs `dp-lab STUDY ARGS --out OUT` (with --name NAME if given) to success; returns its
/// `<study>.json` and `<study>.md`.
fn lab(study: &str, name: Option<&str>, out: &Path, args: &[&str]) -> (serde_json::Value, String) {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_dp-lab"));
    cmd.arg(study).args(args).arg("--out").arg(out);
    if let Some(n) = name {
        cmd.args(["--name", n]);
    }
    let o = cmd
        .current_dir(workspace())
        .stdin(Stdio::null())
        .output()
        .expect("starting dp-lab");
    assert!(
        o.status.success(),
        "dp-lab {study} failed ({}):\n{}",
        o.status,
        stderr(&o)
    );
    if let Some(n) = name {
        let l = leftovers(n);
        assert!(l.is_empty(), "dp-lab {study} left files in /dev/shm: {l:?}");
    }
    let json = std::fs::read_to_string(out.join(format!("{study}.json"))).expect("the study's json");
    let md = std::fs::read_to_string(out.join(format!("{study}.md"))).expect("the study's md");
    (
        serde_json::from_str(&json).unwrap_or_else(|e| panic!("{e}: {json}")),
        md,
    )
}

/// The floor (5 s of dp simulate): the ring of four waited as `wait`, and both floors follow
/// from the figures beside them (a lower bound: more than dp simulate alone).
fn check_floor(v: &serde_json::Value, wait: &str, md: &str) {
    let ring = &v["ring"];
    assert_eq!(ring["processes"].as_f64(), Some(4.0), "{v}");
    assert_eq!(ring["wait"], wait, "{v}");
    assert_eq!(ring["rounds"].as_u64(), Some(ROUND_TRIPS), "{v}");
    let hop = ring["hop_p50_ns"].as_f64().unwrap();
    assert!(hop > 0.0 && ring["hop_max_ns"].as_f64().unwrap() >= hop, "{v}");
    let sim_wall = v["simulate_wall_s"].as_f64().unwrap();
    assert!(sim_wall > 0.0, "{v}");
    assert_eq!(v["ticks"].as_f64(), Some(50.0), "5 s at 10 Hz: {v}");
    let base: f64 = PAYLOADS
        .iter()
        .map(|p| {
            let st = &v["baseline"][p]["one_way_rtt_half"];
            assert_eq!(st["count"].as_u64(), Some(ROUND_TRIPS), "{p}: {st}");
            st["p50_ns"].as_f64().unwrap()
        })
        .sum();
    assert_eq!(v["transport_hops_ns"].as_f64(), Some(base), "{v}");
    for (hops, key) in [(base, &v["transport_ratio_floor"]), (4.0 * hop, &ring["ratio_floor"])] {
        let want = (sim_wall + 50.0 * hops * 1e-9) / sim_wall;
        let got = key.as_f64().unwrap();
        assert!((got - want).abs() <= 1e-9 * want && got > 1.0, "{got} vs {want}: {v}");
    }
    assert!(md.contains("## The floor under dp run / dp simulate"), "{md}");
    assert!(md.contains("a ring of 4 processes passing a token"), "{md}");
}

#[test]
fn floor_blocking_rings_futex_waiters_on_the_runs_cpu() {
    let _serial = serial();
    let tmp = tempfile::tempdir().unwrap();
    let name = unique("fb");
    let rt = ROUND_TRIPS.to_string();
    let (v, md) = lab(
        "floor",
        Some(&name),
        tmp.path(),
        &["--mode", "blocking", "--duration", "5", "--round-trips", &rt],
    );
    check_floor(&v, "futex", &md);
    assert!(v["ring"]["cpu"].is_u64(), "pinned like the run: {v}");
}

#[test]
fn floor_spin_rings_yielding_pollers_unpinned() {
    let _serial = serial();
    let tmp = tempfile::tempdir().unwrap();
    let name = unique("fs");
    let rt = ROUND_TRIPS.to_string();
    let (v, md) = lab(
        "floor",
        Some(&name),
        tmp.path(),
        &["--mode", "spin", "--duration", "5", "--round-trips", &rt],
    );
    check_floor(&v, "yield", &md);
    assert!(v["ring"]["cpu"].is_null(), "unpinned like the run: {v}");
}

#[test]
fn pingpong_variants_stand_beside_the_baseline() {
    let _serial = serial();
    let tmp = tempfile::tempdir().unwrap();
    let rt = ROUND_TRIPS.to_string();
    for (mode, args, key, n) in [
        ("blocking", ["--work-kb", "64"], "work", ("kb", 64)),
        ("spin", ["--idle-pollers", "2"], "idle_pollers", ("n", 2)),
    ] {
        let name = unique(&format!("p{}", &mode[..1]));
        let out = tmp.path().join(mode);
        let mut all = vec!["--mode", mode, "--round-trips", &rt];
        all.extend(args);
        let (v, md) = lab("pingpong", Some(&name), &out, &all);
        for p in PAYLOADS {
            let st = &v["baseline"][p]["one_way_rtt_half"];
            assert_eq!(st["count"].as_u64(), Some(ROUND_TRIPS), "{p}: {v}");
        }
        let dx = v["diagnostics"].as_array().expect("diagnostics");
        assert_eq!(dx.len(), 4, "one variant per payload: {dx:?}");
        for d in dx {
            assert_eq!(d["extra"][key][n.0], n.1, "{d}");
            assert_eq!(d["one_way_rtt_half"]["count"].as_u64(), Some(ROUND_TRIPS), "{d}");
            assert!(d["echo_delivery_stamp"]["p50_ns"].as_u64().unwrap() > 0, "{d}");
        }
        if key == "work" {
            assert!(md.contains("+ 64 KB touched by each side before its send"), "{md}");
        } else {
            assert!(md.contains("+ 2 idle pollers"), "{md}");
        }
    }
}

#[test]
fn pingpong_without_a_variant_is_refused() {
    let o = Command::new(env!("CARGO_BIN_EXE_dp-lab"))
        .args(["pingpong", "--out", "/nonexistent/x"])
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("give --idle-pollers N or --work-kb N"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn steps_times_both_steps_in_every_round_against_their_targets() {
    let _serial = serial();
    let tmp = tempfile::tempdir().unwrap();
    let (v, md) = lab("steps", None, tmp.path(), &[]);
    for (part, target) in [("plant", 1500.0), ("observer", 45.0)] {
        let st = &v[part];
        let rounds = st["rounds_ns_per_step"].as_array().expect("rounds");
        assert!(
            rounds.len() >= 10 && rounds.iter().all(|r| r.as_f64().unwrap() > 0.0),
            "{st}"
        );
        assert_eq!(st["target_median_ns"].as_f64(), Some(target), "{st}");
        assert!(st["within_target"].is_boolean(), "{st}");
    }
    assert!(md.contains("# Plant and observer step"), "{md}");
}

/// A latency's (p50, p99, max) in µs.
fn p50_p99_max(v: &serde_json::Value) -> (f64, f64, f64) {
    let get = |k: &str| v[k].as_f64().unwrap_or_else(|| panic!("no {k} in {v}"));
    (get("p50"), get("p99"), get("max"))
}

#[test]
fn cold_ping_pong_times_every_hop_in_three_placements() {
    let _serial = serial();
    let tmp = tempfile::tempdir().unwrap();
    let name = unique("c");
    let (v, md) = lab("cold", Some(&name), tmp.path(), &["--duration", "3"]);
    let floors = v["placements"].as_array().expect("placements");
    let placements: Vec<&str> = floors.iter().map(|f| f["placement"].as_str().unwrap()).collect();
    assert_eq!(placements, ["unpinned", "one CPU", "unpinned, polling"]);
    for f in floors {
        // 3 s at 100 ms: every round trip timed, each hop shorter than the tick it slept.
        assert_eq!(f["round_trips"].as_u64(), Some(30), "{f}");
        let (p50, p99, max) = p50_p99_max(&f["forward_us"]);
        assert!(p50 > 0.0 && p50 <= p99 && p99 <= max && max < 100e3, "{f}");
        assert_eq!(f["four_hops_p50_us"].as_f64().unwrap(), 4.0 * p50, "{f}");
    }
    assert!(md.contains("| one CPU ("), "{md}");
}

#[test]
fn nice_runs_the_pipeline_with_and_without_the_launcher_niced() {
    // The pipeline's programs are the product's (dp-plant, ...), built beside dp-lab by
    // `cargo build` / `cargo test --workspace`.
    let bin = Path::new(env!("CARGO_BIN_EXE_dp-lab")).parent().unwrap().to_path_buf();
    assert!(
        bin.join("dp-plant").is_file(),
        "{} has no dp-plant: build the product first (cargo build -p dp-processes --bins)",
        bin.display()
    );
    let _serial = serial();
    let tmp = tempfile::tempdir().unwrap();
    let name = unique("n");
    let (v, md) = lab("nice", Some(&name), tmp.path(), &["--duration", "5", "--nice", "5"]);
    let runs = v["runs"].as_array().expect("runs");
    let nices: Vec<i64> = runs.iter().map(|r| r["launcher_nice"].as_i64().unwrap()).collect();
    assert_eq!(nices, [0, 5]);
    for r in runs {
        let hops = r["hops"].as_array().unwrap();
        assert_eq!(hops.len(), 4, "{r}");
        for h in hops {
            // 5 s at 10 Hz: every tick's hop timed.
            assert_eq!(h["stats"]["count"].as_u64(), Some(50), "{h}");
        }
    }
    assert!(md.contains("| +5 | ctl_channel |"), "{md}");
}
