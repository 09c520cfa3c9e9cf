//! Paced mode: the plant is released on an absolute wall-clock grid at `--speed` × real time.
//! At speed 10, 60 simulated seconds take 6 to 7 s of wall time, overruns are counted and
//! reported, and — since pacing only delays releases and never changes an input — the values
//! are bit-identical to the lockstep run (the tolerance is zero; we assert byte equality of
//! timeseries.csv). A speed the pipeline cannot follow shows the overrun count at work.

mod pipeline_support;

use pipeline_support::*;

/// Overruns tolerated at speed 10: 5 % of the 600 ticks of 10 ms. An idle machine gives 0; a
/// 2-core CI host running other test binaries alongside has shown up to 7, because a tick is
/// late whenever the scheduler holds one of the four processes off the CPU for more than the
/// period's slack. What this test proves is that the absolute grid absorbs those late ticks
/// (the run still ends at 6.0–7.0 s) and that every one is counted and reported; a pipeline
/// that could not keep up at 10x would overrun on most ticks, far above this bound.
const MAX_OVERRUNS_AT_10X: u64 = 30;

/// `dp run` of SS2 paced at `speed` for `duration` simulated seconds (plus `extra` flags) into
/// `out` under the run name `name`: its output, wall time and metrics.json, checked to succeed
/// and to leave nothing in /dev/shm.
fn paced_run(
    out: &std::path::Path,
    name: &str,
    duration: &str,
    speed: &str,
    extra: &[&str],
) -> (std::process::Output, std::time::Duration, serde_json::Value) {
    let scenario = ss2();
    let mut args = vec![
        "run",
        scenario.to_str().unwrap(),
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
    ];
    args.extend_from_slice(extra);
    let (o, wall) = dp_cmd(&args);
    assert_success(&o, &format!("dp run paced at {speed}x {extra:?}"));
    assert_clean(name);
    let m = metrics(out);
    (o, wall, m)
}

#[test]
fn paced_run_keeps_pace_and_gives_the_lockstep_values() {
    let _serial = serial();
    let tmp = tempfile::tempdir().unwrap();
    let ss2 = ss2();
    let scenario = ss2.to_str().unwrap();
    let (lock, paced) = (tmp.path().join("lockstep"), tmp.path().join("paced"));
    let name = unique("paced");
    let (o, _) = dp_cmd(&[
        "run",
        scenario,
        "--out",
        lock.to_str().unwrap(),
        "--duration",
        "60",
        "--no-plots",
        "--name",
        &name,
    ]);
    assert_success(&o, "dp run lockstep");
    let (o, wall, m) = paced_run(&paced, &name, "60", "10", &[]);
    let run_s = m["wall_clock"]["seconds"].as_f64().unwrap();
    let overruns = m["wall_clock"]["overruns"].as_u64().unwrap();
    eprintln!(
        "paced 60 s at 10x: {:.3} s in the run, {:.3} s for the whole dp run, {overruns} overruns",
        run_s,
        wall.as_secs_f64()
    );
    // The grid: 600 ticks of 10 ms, the last ending at 6.0 s after the start.
    assert!((6.0..7.0).contains(&run_s), "the run took {run_s} s");
    assert!((6.0..7.0).contains(&wall.as_secs_f64()), "dp run took {wall:?} in all");
    assert_eq!(m["wall_clock"]["runner"], "run paced");
    assert!(overruns <= MAX_OVERRUNS_AT_10X, "{overruns} overruns at 10x");
    let err = stderr(&o);
    assert!(
        err.contains(&format!("{overruns} overrun")),
        "the overruns are not reported on stderr:\n{err}"
    );
    assert_eq!(m["complete"], true);
    // Pacing delays releases only: same inputs, same operations, same bytes.
    assert!(
        csv_bytes(&lock) == csv_bytes(&paced),
        "paced values differ from lockstep"
    );
    assert_eq!(
        metrics_text_without_wall_clock(&lock),
        metrics_text_without_wall_clock(&paced)
    );
}

#[test]
fn a_speed_the_pipeline_cannot_follow_counts_overruns() {
    let _serial = serial();
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("fast");
    let name = unique("overrun");
    // 5000x: 20 µs per tick, less than the pipeline's round trip of a tick.
    let (o, _, m) = paced_run(&out, &name, "20", "5000", &[]);
    let overruns = m["wall_clock"]["overruns"].as_u64().unwrap();
    assert!(overruns > 20, "only {overruns} overruns of 200 ticks at 5000x");
    let err = stderr(&o);
    assert!(err.contains("dp-plant: overrun 1: tick"), "{err}");
    assert!(err.contains(&format!("{overruns} overruns at 5000x")), "{err}");
}

/// Anticipation (`--anticipate-us`): every process blocks until shortly before its
/// input is due, then polls, and the observer runs a warm-up step on a scratch copy
/// (`Stage::warm`). Neither may change a value: the paced run with both is byte-identical to
/// `dp simulate`, keeps the grid like the plain paced run, and every warm-up leaves the
/// observer's state alone (a warm-up that stepped the real observer would shift every
/// estimate by one step).
#[test]
fn anticipation_and_the_warm_up_step_change_no_value() {
    anticipated_run_matches_simulate("2000");
}

/// An anticipation shorter than a timer's lateness: most inputs arrive before their process's
/// poll begins, or after it gave up. Each must still wake its process at once, and the times a
/// process expects its inputs at must not drift: a wait that left the input's listener out
/// (tried, to spare the sender's notification) made the plant sleep past each answer, its
/// round-trip estimate grew by a timer's lateness every tick, and this run took 16 s with 292
/// overruns instead of 3 s.
#[test]
fn an_anticipation_shorter_than_a_timer_still_wakes_for_every_input() {
    anticipated_run_matches_simulate("1");
}

fn anticipated_run_matches_simulate(anticipate_us: &str) {
    let _serial = serial();
    let tmp = tempfile::tempdir().unwrap();
    let ss2 = ss2();
    let scenario = ss2.to_str().unwrap();
    let (sim, paced) = (tmp.path().join("simulate"), tmp.path().join("paced"));
    let (o, _) = dp_cmd(&[
        "simulate",
        scenario,
        "--out",
        sim.to_str().unwrap(),
        "--duration",
        "30",
        "--no-plots",
    ]);
    assert_success(&o, "dp simulate");
    let name = unique("anticipate");
    let (o, _, m) = paced_run(&paced, &name, "30", "10", &["--anticipate-us", anticipate_us]);
    let run_s = m["wall_clock"]["seconds"].as_f64().unwrap();
    let overruns = m["wall_clock"]["overruns"].as_u64().unwrap();
    eprintln!("paced 30 s at 10x with {anticipate_us} µs anticipation: {run_s:.3} s, {overruns} overruns");
    assert!((3.0..3.5).contains(&run_s), "the run took {run_s} s");
    assert!(overruns <= MAX_OVERRUNS_AT_10X / 2, "{overruns} overruns at 10x");
    assert!(
        csv_bytes(&sim) == csv_bytes(&paced),
        "anticipation or the warm-up step changed a value"
    );
    // Pollers on one CPU would take it from the one with work: the run is not pinned.
    let err = stderr(&o);
    assert!(err.contains("note: --anticipate-us runs without --pin"), "{err}");
}
