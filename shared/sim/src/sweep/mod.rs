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
//! - [`vary`]: `--vary key=lo..hi`, a scenario key drawn per run from the run's seed.
//! - [`shard`]: `--shard I/N`, the partial files and their merge.
//! - [`markdown`], [`plots`]: `sweep.md`/`summary.md` and the spread figures.

mod markdown;
mod plots;
pub mod shard;
pub mod vary;

pub use markdown::{markdown, sort_paper_order, summary_markdown};
pub use plots::write_spread_plot;
pub use shard::{Merged, Partial, Shard, merge, read_partials, run_shard, write_partial};
pub use vary::{Prepared, Vary, draw};

use crate::closed_loop::ClosedLoop;
use crate::metrics::{Evaluation, evaluate};
use crate::run::{GainChange, Metrics, RunInfo, WallClock};
use crate::series::Series;
use dp_config::ScenarioBundle;
use dp_model::plant::VesselData;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

/// Runs one seed in process (no files) and evaluates it as `dp simulate` does.
pub fn run_seed(
    bundle: &ScenarioBundle,
    data: &VesselData,
    seed: u64,
    duration: Option<f64>,
) -> Result<Metrics, String> {
    let duration = duration.unwrap_or(bundle.scenario.duration_s);
    let info = RunInfo::new(bundle, seed, duration);
    let start = Instant::now();
    let mut lp = ClosedLoop::new(bundle, data, seed)?;
    let mut series = Series {
        setpoint: info.setpoint,
        profile: info.profile,
        ..Series::default()
    };
    let mut error = None;
    let mut last_tick = None;
    for _ in 0..info.ticks() {
        match lp.tick() {
            Ok(r) => {
                last_tick = Some(r.tick);
                series.push(&r);
            }
            Err(e) => {
                error = Some(e.to_string());
                break;
            }
        }
    }
    let rows = series.len() as u64;
    let seconds = start.elapsed().as_secs_f64();
    let simulated = rows as f64 / info.control_hz;
    Ok(Metrics {
        scenario: info.scenario.clone(),
        seed,
        t_end: series.t.last().copied().unwrap_or(0.0),
        steps: rows,
        complete: error.is_none() && rows >= info.ticks(),
        last_tick,
        error,
        evaluation: evaluate(&series),
        gain_changes: Vec::new(),
        wall_clock: WallClock {
            runner: "sweep".into(),
            seconds,
            realtime_factor: if seconds > 0.0 { simulated / seconds } else { 0.0 },
            overruns: 0,
        },
    })
}

/// A run's `metrics.json` in a sweep: [`Metrics`] without the wall clock (which goes to
/// `timing.json`), so that the file has the same bytes however the sweep was split. Its text is
/// `dp simulate --seed S`'s `metrics.json` with the `wall_clock` object left out.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunMetrics {
    pub scenario: String,
    pub seed: u64,
    /// Simulated time of the last row (s).
    pub t_end: f64,
    /// Control ticks (rows) of the run.
    pub steps: u64,
    /// Did the run reach its requested length?
    pub complete: bool,
    pub last_tick: Option<u64>,
    /// Why the run stopped early.
    pub error: Option<String>,
    #[serde(flatten)]
    pub evaluation: Evaluation,
    pub gain_changes: Vec<GainChange>,
}

impl RunMetrics {
    /// The deterministic part of a run's metrics and its wall clock.
    pub fn split(m: Metrics) -> (Self, WallClock) {
        // Every field by name: a field added to `Metrics` must be placed here.
        let Metrics {
            scenario,
            seed,
            t_end,
            steps,
            complete,
            last_tick,
            error,
            evaluation,
            gain_changes,
            wall_clock,
        } = m;
        (
            Self {
                scenario,
                seed,
                t_end,
                steps,
                complete,
                last_tick,
                error,
                evaluation,
                gain_changes,
            },
            wall_clock,
        )
    }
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

/// One scenario of a sweep as its partials identify it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScenarioId {
    /// The scenario file as given on the command line.
    pub file: String,
    pub name: String,
    /// SHA-256 of the parsed scenario, vessel and gain files and the loaded vessel data
    /// (without their paths): what the runs depend on besides the seeds and `--vary`.
    pub sha256: String,
    /// Simulated time per run (s).
    pub duration_s: f64,
    pub seeds: Vec<u64>,
}

/// What makes two partials parts of the same sweep.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Identity {
    /// The `dp` version that ran it (the tables are this version's code).
    pub dp_version: String,
    /// The unsharded command (`dp sweep ... --seeds N ...`), as summary.md quotes it.
    pub command: String,
    pub scenarios: Vec<ScenarioId>,
    pub vary: Vec<Vary>,
}

impl Identity {
    /// Runs in the grid.
    pub fn len(&self) -> usize {
        self.scenarios.iter().map(|s| s.seeds.len()).sum()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// (scenario, seed) of grid cell `k` (scenario-major).
    pub fn cell(&self, mut k: usize) -> Option<(usize, u64)> {
        for (i, s) in self.scenarios.iter().enumerate() {
            if k < s.seeds.len() {
                return Some((i, s.seeds[k]));
            }
            k -= s.seeds.len();
        }
        None
    }
}

/// The unsharded command line of a sweep (summary.md quotes it).
pub fn command_line(
    files: &[String],
    seeds: u64,
    first_seed: Option<u64>,
    vary: &[Vary],
    duration: Option<f64>,
) -> String {
    format!(
        "dp sweep {} --seeds {seeds}{}{}{}",
        files.join(" "),
        first_seed.map_or(String::new(), |s| format!(" --first-seed {s}")),
        vary.iter().map(|v| format!(" --vary {}", v.spec())).collect::<String>(),
        duration.map_or(String::new(), |d| format!(" --duration {d}")),
    )
}

/// A sweep ready to run: the prepared scenarios, their vessel data and seeds, and its identity.
pub struct Plan<'a> {
    pub scenarios: &'a [Prepared],
    pub data: &'a [VesselData],
    pub duration: Option<f64>,
    pub identity: Identity,
}

impl<'a> Plan<'a> {
    /// `seeds[i]` are scenario `i`'s seeds; `command` the unsharded command line.
    pub fn new(
        scenarios: &'a [Prepared],
        data: &'a [VesselData],
        seeds: Vec<Vec<u64>>,
        duration: Option<f64>,
        command: String,
    ) -> Result<Self, String> {
        if scenarios.len() != data.len() || scenarios.len() != seeds.len() {
            return Err("a sweep needs one data set and one seed list per scenario".into());
        }
        if scenarios.is_empty() || seeds.iter().any(Vec::is_empty) {
            return Err("a sweep needs at least one scenario and one seed".into());
        }
        let vary = scenarios[0].vary.clone();
        if scenarios.iter().any(|p| p.vary != vary) {
            return Err("every scenario of a sweep has the same --vary list".into());
        }
        let ids = scenarios
            .iter()
            .zip(data)
            .zip(seeds)
            .map(|((p, d), seeds)| ScenarioId {
                file: p.path.display().to_string(),
                name: p.base.scenario.name.clone(),
                sha256: shard::content_hash(&p.base, d),
                duration_s: duration.unwrap_or(p.base.scenario.duration_s),
                seeds,
            })
            .collect();
        Ok(Self {
            scenarios,
            data,
            duration,
            identity: Identity {
                dp_version: env!("CARGO_PKG_VERSION").to_string(),
                command,
                scenarios: ids,
                vary,
            },
        })
    }

    /// Runs in the grid.
    pub fn len(&self) -> usize {
        self.identity.len()
    }

    pub fn is_empty(&self) -> bool {
        self.identity.is_empty()
    }
}

/// One cell of the grid, run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GridRun {
    /// The cell's number in the grid.
    pub index: usize,
    /// The scenario's position in the sweep.
    pub scenario: usize,
    pub run: SweepRun,
    pub wall_clock: RunClock,
}

/// Runs the grid cells `cells` of the plan on `jobs` threads (each thread takes the next cell);
/// the result is in the order of `cells`. `progress(done, total)` after each run.
pub fn run_cells(
    plan: &Plan,
    cells: &[usize],
    jobs: usize,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<Vec<GridRun>, String> {
    let jobs = jobs.clamp(1, cells.len().max(1));
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let one = |index: usize| -> Result<GridRun, String> {
        let (scenario, seed) = plan
            .identity
            .cell(index)
            .ok_or_else(|| format!("run {index} is not in the grid of {} runs", plan.len()))?;
        let p = &plan.scenarios[scenario];
        let values = p.values(seed);
        let bundle = p.bundle_with(&values)?;
        let metrics = run_seed(&bundle, &plan.data[scenario], seed, plan.duration)
            .map_err(|e| format!("{}: seed {seed}: {e}", p.path.display()))?;
        let (metrics, clock) = RunMetrics::split(metrics);
        Ok(GridRun {
            index,
            scenario,
            run: SweepRun {
                seed,
                values: p.vary.iter().map(|v| v.key.clone()).zip(values).collect(),
                metrics,
            },
            wall_clock: RunClock {
                scenario: p.base.scenario.name.clone(),
                seed,
                seconds: clock.seconds,
                realtime_factor: clock.realtime_factor,
            },
        })
    };
    let mut results: Vec<(usize, Result<GridRun, String>)> = std::thread::scope(|scope| {
        let workers: Vec<_> = (0..jobs)
            .map(|_| {
                scope.spawn(|| {
                    let mut mine = Vec::new();
                    loop {
                        let k = next.fetch_add(1, Ordering::Relaxed);
                        if k >= cells.len() {
                            break;
                        }
                        mine.push((k, one(cells[k])));
                        progress(done.fetch_add(1, Ordering::Relaxed) + 1, cells.len());
                    }
                    mine
                })
            })
            .collect();
        workers
            .into_iter()
            .flat_map(|w| w.join().expect("a sweep worker panicked"))
            .collect()
    });
    results.sort_by_key(|r| r.0);
    results.into_iter().map(|r| r.1).collect()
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
) -> Result<SweepResult, String> {
    let command = command_line(
        &[p.path.display().to_string()],
        seeds.len() as u64,
        None,
        &p.vary,
        duration,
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

/// The numeric leaves of a JSON value as dotted paths (`a.b`, `a[2]`); nulls are left out.
pub fn flatten(v: &serde_json::Value, prefix: &str, out: &mut BTreeMap<String, f64>) {
    match v {
        serde_json::Value::Number(n) => {
            if let Some(x) = n.as_f64() {
                out.insert(prefix.to_string(), x);
            }
        }
        serde_json::Value::Object(m) => {
            for (k, x) in m {
                let p = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                flatten(x, &p, out);
            }
        }
        serde_json::Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                flatten(x, &format!("{prefix}[{i}]"), out);
            }
        }
        _ => {}
    }
}

/// The numeric metrics of one run's evaluation.
pub fn metric_values(e: &Evaluation) -> BTreeMap<String, f64> {
    let mut out = BTreeMap::new();
    if let Ok(v) = serde_json::to_value(e) {
        flatten(&v, "", &mut out);
    }
    out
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

/// Writes a sweep's files into `dir`: `sweep.md`, `sweep.json`, `runs/seed_<S>/metrics.json`
/// and (with `plots`) `sweep.png`/`.svg`. All deterministic.
pub fn write_outputs(s: &SweepResult, dir: &Path, plots: bool) -> Result<Vec<PathBuf>, String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let mut written = Vec::new();
    for run in &s.runs {
        let d = dir.join("runs").join(format!("seed_{}", run.seed));
        std::fs::create_dir_all(&d).map_err(|e| format!("{}: {e}", d.display()))?;
        let text = serde_json::to_string_pretty(&run.metrics).map_err(|e| e.to_string())? + "\n";
        crate::run::write_atomic(&d.join("metrics.json"), &text)?;
        written.push(d.join("metrics.json"));
    }
    let plot = if plots {
        written.extend(write_spread_plot(
            &[s],
            &format!("{}: spread over {} seeds", s.scenario, s.seeds.len()),
            dir,
            "sweep",
        )?);
        Some("sweep.png")
    } else {
        None
    };
    crate::run::write_atomic(&dir.join("sweep.md"), &markdown(s, plot))?;
    let json = serde_json::to_string_pretty(s).map_err(|e| e.to_string())? + "\n";
    crate::run::write_atomic(&dir.join("sweep.json"), &json)?;
    written.extend([dir.join("sweep.md"), dir.join("sweep.json")]);
    Ok(written)
}

/// Writes a whole (or merged) sweep into `out`: with one scenario its files (above) in `out`;
/// with several, each scenario's in `out/<file stem>/` and `summary.{md,json,png,svg}` in
/// `out`; and `timing.json`, the only file that is not deterministic. Returns the files written.
pub fn write_sweep(m: &Merged, out: &Path, plots: bool) -> Result<Vec<PathBuf>, String> {
    std::fs::create_dir_all(out).map_err(|e| format!("{}: {e}", out.display()))?;
    let mut written = Vec::new();
    let several = m.results.len() > 1;
    for s in &m.results {
        let dir = if several {
            out.join(
                Path::new(&s.scenario_file)
                    .file_stem()
                    .map(|s| s.to_string_lossy().to_string())
                    .unwrap_or_default(),
            )
        } else {
            out.to_path_buf()
        };
        written.extend(write_outputs(s, &dir, plots)?);
    }
    if several {
        let mut sorted = m.results.clone();
        sort_paper_order(&mut sorted);
        let refs: Vec<&SweepResult> = sorted.iter().collect();
        let plot = if plots {
            written.extend(write_spread_plot(&refs, "Spread over the seeds", out, "summary")?);
            Some("summary.png")
        } else {
            None
        };
        let mut md = summary_markdown(&refs, plot);
        md.push_str(&format!("Command: `{}`\n", m.identity.command));
        crate::run::write_atomic(&out.join("summary.md"), &md)?;
        let json = serde_json::to_string_pretty(&sorted).map_err(|e| e.to_string())? + "\n";
        crate::run::write_atomic(&out.join("summary.json"), &json)?;
        written.extend([out.join("summary.md"), out.join("summary.json")]);
    }
    let json = serde_json::to_string_pretty(&m.timing).map_err(|e| e.to_string())? + "\n";
    crate::run::write_atomic(&out.join("timing.json"), &json)?;
    written.push(out.join("timing.json"));
    Ok(written)
}
