//! The real-time study of `dp bench --paced`: what a user of a paced run at 1x lives with. At
//! 10 Hz every hop wakes a sleeping process on a CPU that went idle, with cold caches; the study
//! runs the pipeline paced at 1x without and with the two remedies of real-time Linux control —
//! anticipation (each process blocks until shortly before its input is due, then polls for it)
//! and SCHED_FIFO with locked, pre-faulted memory — alone and together, unpinned (pollers on one
//! CPU would starve each other), and reports the end-to-end tick and the observer step against
//! the targets with the CPU time each configuration costs. The floor under a paced tick (a
//! ping-pong whose every hop finds its receiver a tick asleep) is the lab's: `dp-lab cold`.

use super::Args;
use super::machine::{cpu_ns, loadavg};
use anyhow::{Result, anyhow};
use dp_msgs::LatencySource;
use dp_pipeline::launcher::{LaunchOptions, launch};
use dp_pipeline::{Mode, Waiting};
use dp_transport::latency::Stats;
use std::fmt::Write as _;
use std::path::Path;

/// Targets at 1x: end-to-end p99 and observer step p99 (µs).
pub const TARGET_E2E_P99_US: f64 = 100.0;
pub const TARGET_OBSERVER_P99_US: f64 = 1.0;

struct Config {
    label: &'static str,
    anticipate: bool,
    rt: bool,
}

const CONFIGS: [Config; 4] = [
    Config {
        label: "plain (block)",
        anticipate: false,
        rt: false,
    },
    Config {
        label: "anticipation",
        anticipate: true,
        rt: false,
    },
    Config {
        label: "SCHED_FIFO + mlockall",
        anticipate: false,
        rt: true,
    },
    Config {
        label: "both",
        anticipate: true,
        rt: true,
    },
];

struct Row {
    label: &'static str,
    e2e: Stats,
    observer: Stats,
    overruns: u64,
    /// CPU time of the run's processes per wall-clock second (%, of one CPU).
    cpu_percent: f64,
}

/// Runs the study; returns its markdown section (also written to paced.md with paced.json).
pub fn study(a: &Args, scenario: &Path, name: &str) -> Result<String> {
    dp_sim::run::check_duration("--paced-duration", Some(a.paced_duration)).map_err(|e| anyhow!(e))?;
    let mut rows = Vec::new();
    for c in &CONFIGS {
        let out = a.out.join("paced").join(c.label.replace([' ', '+', '(', ')'], "_"));
        let opts = LaunchOptions {
            scenario: scenario.to_path_buf(),
            gains: None,
            out: out.clone(),
            mode: Mode::Paced,
            speed: 1.0,
            seed: None,
            duration: Some(a.paced_duration),
            data_dir: a.data_dir.clone(),
            name: Some(format!("{name}-rt")),
            plots: false,
            output: Default::default(),
            waiting: Waiting::Block,
            spin_us: 0,
            fail: None,
            bin_dir: None,
            pin: false,
            rt_priority: if c.rt { a.rt_priority } else { 0 },
            anticipate_us: if c.anticipate { a.anticipate_us } else { 0 },
            exec: Vec::new(),
        };
        eprintln!("dp bench: paced 1x, {} ({} s)", c.label, a.paced_duration);
        let (_, children0) = cpu_ns();
        let t0 = std::time::Instant::now();
        let o = launch(&opts, &mut |_, _| {})?;
        let wall = t0.elapsed().as_secs_f64();
        let (_, children1) = cpu_ns();
        if let Some(e) = &o.error {
            return Err(anyhow!("the paced run ({}) failed: {e}", c.label));
        }
        let stats = |s| {
            o.latency
                .histogram(s)
                .map(Stats::of)
                .ok_or_else(|| anyhow!("the paced run ({}) recorded no {s:?}", c.label))
        };
        rows.push(Row {
            label: c.label,
            e2e: stats(LatencySource::EndToEnd)?,
            observer: stats(LatencySource::ObserverStep)?,
            overruns: o.metrics.wall_clock.overruns,
            cpu_percent: (children1.saturating_sub(children0)) as f64 / 1e9 / wall * 100.0,
        });
    }
    let md = markdown(a, &rows);
    let json = serde_json::json!({
        "speed": 1.0,
        "duration_s": a.paced_duration,
        "anticipate_us": a.anticipate_us,
        "rt_priority": a.rt_priority,
        "loadavg": loadavg(),
        "targets": {"end_to_end_p99_us": TARGET_E2E_P99_US, "observer_step_p99_us": TARGET_OBSERVER_P99_US},
        "configs": rows.iter().map(|r| serde_json::json!({
            "config": r.label,
            "end_to_end_us": p50_p99_max_us(&r.e2e),
            "observer_step_us": p50_p99_max_us(&r.observer),
            "overruns": r.overruns,
            "cpu_percent_of_one_cpu": r.cpu_percent,
        })).collect::<Vec<_>>(),
    });
    dp_sim::run::write_atomic(&a.out.join("paced.md"), &md).map_err(|e| anyhow!(e))?;
    dp_sim::run::write_atomic(
        &a.out.join("paced.json"),
        &(serde_json::to_string_pretty(&json)? + "\n"),
    )
    .map_err(|e| anyhow!(e))?;
    Ok(md)
}

/// A latency's p50, p99 and max in µs, as paced.json gives each figure.
fn p50_p99_max_us(s: &Stats) -> serde_json::Value {
    serde_json::json!({"p50": us(s.p50_ns), "p99": us(s.p99_ns), "max": us(s.max_ns)})
}

/// ns → µs.
fn us(ns: u64) -> f64 {
    ns as f64 / 1e3
}

fn markdown(a: &Args, rows: &[Row]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "## Real-time latency: paced at 1x ({} s per configuration, unpinned)\n",
        a.paced_duration
    );
    let _ = writeln!(
        s,
        "Anticipation {} µs; SCHED_FIFO priority {} with mlockall. Targets: end-to-end p99 ≤ {TARGET_E2E_P99_US} µs, observer step p99 ≤ {TARGET_OBSERVER_P99_US} µs. CPU: the run's processes, % of one CPU.\n",
        a.anticipate_us, a.rt_priority
    );
    s.push_str("| configuration | end-to-end p50 / p99 / max (µs) | observer step p50 / p99 (µs) | overruns | CPU | targets |\n");
    s.push_str("|---|---|---|---|---|---|\n");
    for r in rows {
        let met = |v: f64, t: f64| if v <= t { "met" } else { "missed" };
        let _ = writeln!(
            s,
            "| {} | {:.1} / {:.1} / {:.1} | {:.2} / {:.2} | {} | {:.1} % | e2e {}, observer {} |",
            r.label,
            us(r.e2e.p50_ns),
            us(r.e2e.p99_ns),
            us(r.e2e.max_ns),
            us(r.observer.p50_ns),
            us(r.observer.p99_ns),
            r.overruns,
            r.cpu_percent,
            met(us(r.e2e.p99_ns), TARGET_E2E_P99_US),
            met(us(r.observer.p99_ns), TARGET_OBSERVER_P99_US),
        );
    }
    s
}
