//! `dp-lab nice`: a lockstep pipeline run with the launcher (which records the rows) at a higher
//! nice value while it supervises, so that the scheduler runs the process a hand-over woke
//! before the launcher's recording turn; each hop's p50 / p99 beside an unchanged run's. The
//! launcher raises its nice value at its first progress report (after about one simulated
//! second; the processes, spawned before, keep theirs) and tries to restore it after the run.

use crate::acc::{machine, machine_line};
use crate::{Transport, scenario, us, write_study};
use anyhow::{Result, anyhow, bail};
use dp_msgs::LatencySource;
use dp_pipeline::launcher::{LaunchOptions, launch};
use dp_pipeline::{Mode, Outcome};
use dp_transport::latency::{Stats, source_key};
use serde_json::json;
use std::path::{Path, PathBuf};

const HOPS: [LatencySource; 4] = [
    LatencySource::TruthChannel,
    LatencySource::MeasChannel,
    LatencySource::EstChannel,
    LatencySource::CtlChannel,
];

#[derive(clap::Args)]
pub struct Args {
    /// Scenario file (TOML); relative paths also resolve from the repository root.
    #[arg(default_value = "sea_state_2")]
    pub scenario: PathBuf,
    #[command(flatten)]
    pub transport: Transport,
    /// Added to the launcher's nice value while it supervises.
    #[arg(long, default_value_t = 19)]
    pub nice: i32,
    /// Simulated seconds of each pipeline run.
    #[arg(long, default_value_t = 900.0)]
    pub duration: f64,
    /// Output directory (created if missing).
    #[arg(long, default_value = "out/lab")]
    pub out: PathBuf,
}

/// One lockstep run; with `nice` the launcher raises its nice value at its first progress
/// report.
fn one_run(a: &Args, path: &Path, name: &str, nice: i32) -> Result<Outcome> {
    let (waiting, spin_us) = a.transport.waiting();
    let opts = LaunchOptions {
        scenario: path.to_path_buf(),
        gains: None,
        out: a.out.join(format!("nice{nice}")),
        mode: Mode::Lockstep,
        speed: 1.0,
        seed: None,
        duration: Some(a.duration),
        data_dir: None,
        name: Some(name.to_string()),
        plots: false,
        output: Default::default(),
        waiting,
        spin_us,
        fail: None,
        bin_dir: None,
        pin: a.transport.cpu().is_some(),
        rt_priority: 0,
        anticipate_us: 0,
        exec: Vec::new(),
    };
    let saved_cpus = dp_transport::sys::allowed_cpus();
    let old = dp_transport::sys::nice();
    let mut raised = false;
    let r = launch(&opts, &mut |_, _| {
        if nice != 0 && !raised {
            raised = true;
            if let Err(e) = dp_transport::sys::set_nice(old + nice) {
                eprintln!("warning: cannot change the launcher's nice value by {nice}: {e}");
            }
        }
    });
    if raised && let Err(e) = dp_transport::sys::set_nice(old) {
        eprintln!("note: the launcher's nice value stays raised ({e})");
    }
    if !saved_cpus.is_empty() {
        let _ = dp_transport::sys::pin_self(&saved_cpus);
    }
    let o = r?;
    if let Some(e) = &o.error {
        bail!("the pipeline run {name:?} failed: {e}");
    }
    Ok(o)
}

pub fn run(a: &Args) -> Result<()> {
    let name = a.transport.name()?;
    let path = scenario(&a.scenario)?;
    dp_sim::run::check_duration("--duration", Some(a.duration)).map_err(|e| anyhow!(e))?;
    let mut rows = Vec::new();
    for nice in [0, a.nice] {
        eprintln!(
            "dp-lab: pipeline, lockstep, launcher at nice +{nice}, {} s simulated ...",
            a.duration
        );
        let o = one_run(a, &path, &name, nice)?;
        let hops: Vec<(LatencySource, Stats)> = HOPS
            .iter()
            .map(|&s| {
                o.latency
                    .histogram(s)
                    .map(|h| (s, Stats::of(h)))
                    .ok_or_else(|| anyhow!("the run recorded no {} latency", source_key(s)))
            })
            .collect::<Result<_>>()?;
        rows.push((nice, hops));
    }
    let m = machine();
    let mut md = format!(
        "# The launcher at a higher nice value (dp-lab nice)\n\n{}Waiting: {}.\n\n| launcher nice | hop | p50 (µs) | p99 (µs) |\n|---|---|---|---|\n",
        machine_line(&m),
        a.transport.waiting().0.name()
    );
    for (nice, hops) in &rows {
        for (s, st) in hops {
            md.push_str(&format!(
                "| +{nice} | {} | {:.1} | {:.1} |\n",
                source_key(*s),
                us(st.p50_ns),
                us(st.p99_ns)
            ));
        }
    }
    let json = json!({
        "machine": m,
        "waiting": a.transport.waiting().0.name(),
        "runs": rows.iter().map(|(nice, hops)| json!({
            "launcher_nice": nice,
            "hops": hops.iter().map(|(s, st)| json!({"source": source_key(*s), "stats": st})).collect::<Vec<_>>(),
        })).collect::<Vec<_>>(),
    });
    eprint!("{md}");
    write_study(&a.out, "nice", &md, &json)
}
