//! Monte Carlo sweeps (`dp sweep`, docs/sweep.md): seeded runs of one or more scenarios, in
//! parallel across cores, each evaluated exactly as `dp simulate` evaluates its run (the same
//! `metrics.json` numbers, without the CSV), summarised per metric by mean, standard deviation
//! and worst case (largest |value|).
//!
//! The runs form a grid, scenario-major: run `k` is seed `k mod n` of scenario `k / n` for
//! `n` seeds per scenario (see [`Plan`]). A whole sweep and a sharded one (`--shard I/N`, one
//! partial file per shard, merged by `dp sweep merge`) run the same cells with the same code and
//! build their tables from the runs in the same order, so the merged outputs are the unsharded
//! ones byte for byte; the wall clock, which cannot be, is in `timing.json` only.
//!
//! - [`grid`]: the sweep's identity, its plan and the runs of its cells on a thread pool.
//! - [`vary`]: `--vary key=lo..hi`, a scenario key drawn per run from the run's seed.
//! - [`shard`]: `--shard I/N`, the partial files and their merge.
//! - [`markdown`], [`plots`], [`files`]: `sweep.md`/`summary.md`, the spread figures, and
//!   writing every file.

pub mod exact_json;
mod files;
mod grid;
mod markdown;
mod plots;
pub mod shard;
pub mod vary;

pub use files::{write_outputs, write_sweep};
pub use grid::{GridRun, Identity, Plan, ScenarioId, command_line, run_cells, run_seed};
pub use markdown::{markdown, sort_paper_order, summary_markdown};
pub use plots::write_spread_plot;
pub use shard::{Merged, Partial, Shard, merge, read_partials, run_shard, write_partial};
pub use vary::{Prepared, Vary, draw};

use crate::metrics::Evaluation;
use crate::run::{Metrics, WallClock};
use dp_model::plant::VesselData;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// What a sweep can fail on. Every message names the option, file or run it is about.
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    /// A bad option or plan (`--vary`, `--shard`, the scenarios and seeds), or a partial that
    /// does not fit the others.
    #[error("{0}")]
    Input(String),
    /// A file that cannot be read, or is not what it should be: its path and why.
    #[error("{path}: {message}")]
    File { path: String, message: String },
    /// An output file or folder that cannot be written.
    #[error(transparent)]
    Write(#[from] crate::record::WriteError),
    /// A plot that cannot be written.
    #[error(transparent)]
    Plot(#[from] crate::plots::PlotError),
    /// A scenario's model that cannot be built.
    #[error(transparent)]
    Model(#[from] dp_model::ModelError),
}

impl SweepError {
    /// The error of the file at `path`.
    pub fn file(path: &std::path::Path, message: impl std::fmt::Display) -> Self {
        SweepError::File {
            path: path.display().to_string(),
            message: message.to_string(),
        }
    }
}

/// A run's `metrics.json` in a sweep is [`RunMetrics`]: [`Metrics`] without the wall clock
/// (which goes to `timing.json`), the text of `dp simulate --seed S`'s `metrics.json` with the
/// `wall_clock` object left out.
pub use crate::outcome::RunMetrics;

/// The deterministic part of a run's metrics and its wall clock.
pub fn split(m: Metrics) -> (RunMetrics, WallClock) {
    (m.run, m.wall_clock)
}

/// One run of a sweep.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepRun {
    pub seed: u64,
    /// The varied keys' values of this run.
    pub values: BTreeMap<String, f64>,
    pub metrics: RunMetrics,
}

/// Mean, standard deviation and worst case of one metric over the complete runs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Aggregate {
    /// Runs with a value (a run without one, e.g. a settling time that never came, is left out).
    pub n: usize,
    pub mean: f64,
    /// Sample standard deviation (n − 1; 0 for one run).
    pub std: f64,
    /// The value of largest magnitude and its run's seed.
    pub worst: f64,
    pub worst_seed: u64,
    pub min: f64,
    pub max: f64,
}

/// A whole sweep of one scenario (`sweep.json`): deterministic, no wall clock.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepResult {
    pub scenario: String,
    pub scenario_file: String,
    pub duration_s: f64,
    pub seeds: Vec<u64>,
    pub vary: Vec<Vary>,
    /// Runs that stopped early (excluded from the statistics).
    pub incomplete: Vec<u64>,
    /// Every numeric metric of `metrics.json` (dotted path) over the complete runs.
    pub stats: BTreeMap<String, Aggregate>,
    pub runs: Vec<SweepRun>,
}

/// The wall clock of one shard (or of a whole sweep, shard 1/1): not deterministic.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ShardClock {
    pub shard: Shard,
    /// The partial file it came from (none for a sweep run whole).
    pub file: Option<String>,
    pub runs: usize,
    pub seconds: f64,
    pub jobs: usize,
    pub cpus: usize,
    pub machine: String,
}

/// The wall clock of one run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunClock {
    pub scenario: String,
    pub seed: u64,
    pub seconds: f64,
    /// Simulated seconds per wall-clock second.
    pub realtime_factor: f64,
}

/// `timing.json`: every wall-clock figure of a sweep, per shard and per run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Timing {
    pub shards: Vec<ShardClock>,
    pub runs: Vec<RunClock>,
}

/// The sweep of one scenario from its runs (in seed order): the statistics of every metric over
/// the complete runs.
pub fn summarise(id: &ScenarioId, vary: &[Vary], runs: Vec<SweepRun>) -> SweepResult {
    let mut columns: BTreeMap<String, Vec<(u64, f64)>> = BTreeMap::new();
    for r in runs.iter().filter(|r| r.metrics.complete) {
        for (k, v) in metric_values(&r.metrics.evaluation) {
            columns.entry(k).or_default().push((r.seed, v));
        }
    }
    let stats = columns
        .into_iter()
        .filter_map(|(k, v)| aggregate(&v).map(|a| (k, a)))
        .collect();
    SweepResult {
        scenario: id.name.clone(),
        scenario_file: id.file.clone(),
        duration_s: id.duration_s,
        seeds: id.seeds.clone(),
        vary: vary.to_vec(),
        incomplete: runs.iter().filter(|r| !r.metrics.complete).map(|r| r.seed).collect(),
        stats,
        runs,
    }
}

/// Runs `seeds` of one prepared scenario on `jobs` threads (each thread takes the next seed).
pub fn sweep(
    p: &Prepared,
    data: &VesselData,
    seeds: &[u64],
    duration: Option<f64>,
    jobs: usize,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<SweepResult, SweepError> {
    let command = command_line(
        &[p.path.display().to_string()],
        seeds.len() as u64,
        None,
        &p.vary,
        duration,
        p.gains.as_ref().map(|(g, _)| g.as_path()),
    );
    let plan = Plan::new(
        std::slice::from_ref(p),
        std::slice::from_ref(data),
        vec![seeds.to_vec()],
        duration,
        command,
    )?;
    let cells: Vec<usize> = (0..plan.len()).collect();
    let runs = run_cells(&plan, &cells, jobs, progress)?;
    Ok(summarise(
        &plan.identity.scenarios[0],
        &plan.identity.vary,
        runs.into_iter().map(|r| r.run).collect(),
    ))
}

/// The leaves of a JSON value (numbers, booleans, text and nulls) by dotted path, in the
/// value's own order of keys; `skip` names top-level keys left out.
pub fn leaves(v: &serde_json::Value, skip: &[&str]) -> Vec<(String, serde_json::Value)> {
    fn walk(v: &serde_json::Value, prefix: &str, out: &mut Vec<(String, serde_json::Value)>) {
        match v {
            serde_json::Value::Object(m) => {
                for (k, x) in m {
                    let p = if prefix.is_empty() {
                        k.clone()
                    } else {
                        format!("{prefix}.{k}")
                    };
                    walk(x, &p, out);
                }
            }
            serde_json::Value::Array(a) => {
                for (i, x) in a.iter().enumerate() {
                    walk(x, &format!("{prefix}[{i}]"), out);
                }
            }
            leaf => out.push((prefix.to_string(), leaf.clone())),
        }
    }
    let mut out = Vec::new();
    match v {
        serde_json::Value::Object(m) => {
            for (k, x) in m.iter().filter(|(k, _)| !skip.contains(&k.as_str())) {
                walk(x, k, &mut out);
            }
        }
        other => walk(other, "", &mut out),
    }
    out
}

/// The numeric metrics of one run's evaluation.
pub fn metric_values(e: &Evaluation) -> BTreeMap<String, f64> {
    let Ok(v) = serde_json::to_value(e) else {
        return BTreeMap::new();
    };
    leaves(&v, &[])
        .into_iter()
        .filter_map(|(k, x)| Some((k, x.as_f64()?)))
        .collect()
}

/// Mean, sample standard deviation and worst case of `(seed, value)` pairs.
pub fn aggregate(values: &[(u64, f64)]) -> Option<Aggregate> {
    let n = values.len();
    if n == 0 {
        return None;
    }
    let mean = values.iter().map(|v| v.1).sum::<f64>() / n as f64;
    let var = if n > 1 {
        values.iter().map(|v| (v.1 - mean).powi(2)).sum::<f64>() / (n - 1) as f64
    } else {
        0.0
    };
    let (worst_seed, worst) =
        values.iter().copied().fold(
            (values[0].0, values[0].1),
            |b, v| if v.1.abs() > b.1.abs() { v } else { b },
        );
    Some(Aggregate {
        n,
        mean,
        std: var.sqrt(),
        worst,
        worst_seed,
        min: values.iter().map(|v| v.1).fold(f64::INFINITY, f64::min),
        max: values.iter().map(|v| v.1).fold(f64::NEG_INFINITY, f64::max),
    })
}

/// The processor's name and the number of CPUs (best effort).
pub fn machine() -> (String, usize) {
    let cpus = std::thread::available_parallelism().map_or(1, |n| n.get());
    let name = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split_once(':').map(|(_, v)| v.trim().to_string()))
        })
        .unwrap_or_else(|| std::env::consts::ARCH.to_string());
    (format!("{name}, {cpus} CPUs, {}", std::env::consts::OS), cpus)
}
