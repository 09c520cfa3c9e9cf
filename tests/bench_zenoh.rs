//! `dp bench --zenoh` through the real binary: a short bench with the Zenoh section
//! writes it into bench.md (with the target column) and bench.json (`zenoh`): the three hops
//! (Truth A → B, Command B → A, the round trip), bridged and raw Zenoh, each with finite,
//! positive, ordered percentiles, the ratios their quotient, and no /dev/shm file left of the
//! bench's domains; the split run timed against the one-host run, host A's rows byte-identical
//! to the one-host run's. The 1.5× target is reported by the benchmark, never asserted here.

mod pipeline_support;

use pipeline_support::*;

#[test]
fn bench_zenoh_writes_the_bridged_and_raw_hops_with_the_target() {
    let _serial = serial();
    let tmp = tempfile::tempdir().unwrap();
    let name = unique("bz");
    let out = tmp.path().join("bench");
    let out_s = out.to_str().unwrap();
    let (o, _) = dp_cmd(&[
        "bench",
        "--duration",
        "5",
        "--round-trips",
        "200",
        "--no-plots",
        "--name",
        &name,
        "--out",
        out_s,
        "--zenoh",
        "--tls",
        "--zenoh-round-trips",
        "300",
        "--zenoh-split-duration",
        "20",
    ]);
    assert_success(&o, "dp bench --zenoh --tls");
    let md = std::fs::read_to_string(out.join("bench.md")).expect("bench.md");
    assert!(md.contains("## Across machines: the Zenoh bridge"), "{md}");
    assert!(md.contains("target ≤ 1.5×"), "{md}");
    assert!(md.contains("quic/127.0.0.1 (mutual TLS"), "{md}");
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("bench.json")).unwrap()).unwrap();
    let z = &v["zenoh"];
    assert_eq!(z["round_trips"].as_u64(), Some(300), "{z}");
    assert_eq!(z["target_ratio"].as_f64(), Some(1.5));
    let hops = z["hops"].as_array().expect("zenoh hops");
    let names: Vec<&str> = hops.iter().map(|h| h["hop"].as_str().unwrap()).collect();
    assert_eq!(names, ["dp/truth A → B", "dp/command B → A", "round trip"]);
    for h in hops {
        for side in ["bridged", "raw_zenoh"] {
            let s = &h[side];
            assert_eq!(s["n"].as_u64(), Some(300), "{side}: {h}");
            let (p50, p99, max) = (
                s["p50_us"].as_f64().unwrap(),
                s["p99_us"].as_f64().unwrap(),
                s["max_us"].as_f64().unwrap(),
            );
            assert!(p50.is_finite() && p50 > 0.0 && p50 <= p99 && p99 <= max, "{side}: {h}");
            // One way on loopback: more than a microsecond, less than a second.
            assert!(p50 > 1.0 && p50 < 1e6, "{side}: {h}");
        }
        let r50 = h["ratio_p50"].as_f64().unwrap();
        let want = h["bridged"]["p50_us"].as_f64().unwrap() / h["raw_zenoh"]["p50_us"].as_f64().unwrap();
        assert!((r50 - want).abs() <= 1e-9 * want, "{h}");
        assert!(
            h["within_target_p50"].is_boolean() && h["within_target_p99"].is_boolean(),
            "{h}"
        );
    }
    assert!(z["loadavg_before"][0].as_f64().is_some(), "{z}");
    // The split run against the one-host run: both ran the 20 s, host A recorded exactly what
    // the one-host run recorded, and both take a positive time.
    let sr = &z["split_run"];
    assert_eq!(sr["simulated_s"].as_f64(), Some(20.0), "{sr}");
    assert_eq!(sr["byte_identical"], true, "{sr}");
    let (one, split) = (
        sr["one_host_wall_s"].as_f64().unwrap(),
        sr["split_wall_s"].as_f64().unwrap(),
    );
    assert!(
        one > 0.0 && split > 0.0 && (sr["ratio"].as_f64().unwrap() - split / one).abs() < 1e-12,
        "{sr}"
    );
    assert!(md.contains("Split / one host:"), "{md}");
    for n in ["1h", "a", "b"] {
        let left = shm_files(&format!("dp_{name}-{n}"));
        assert!(left.is_empty(), "the split timing left files: {left:?}");
    }
    let left = shm_files(&format!("dp_{name}"));
    assert!(left.is_empty(), "dp bench left files: {left:?}");
    let bz = shm_files("dp_bzb");
    assert!(bz.is_empty(), "the bridge bench left files: {bz:?}");
}
