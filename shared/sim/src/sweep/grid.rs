//! The grid of a sweep: its identity (what makes two partials parts of one sweep), the plan
//! that runs it, and the runs of its cells on a pool of threads.

use super::{Prepared, RunClock, RunMetrics, SweepError, SweepRun, Vary, shard};
use crate::closed_loop::ClosedLoop;
use crate::metrics::{Evaluator, Sample};
use crate::run::{Metrics, RunInfo, WallClock};
use dp_config::ScenarioBundle;
use dp_model::plant::VesselData;
use serde::{Deserialize, Serialize};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

/// Runs one seed in process (no files) and evaluates it as `dp simulate` does.
pub fn run_seed(
    bundle: &ScenarioBundle,
    data: &VesselData,
    seed: u64,
    duration: Option<f64>,
) -> Result<Metrics, SweepError> {
    let duration = duration.unwrap_or(bundle.scenario.duration_s);
    let info = RunInfo::new(bundle, seed, duration);
    let start = Instant::now();
    let mut lp = ClosedLoop::new(bundle, data, seed)?;
    let mut evaluator = Evaluator::new(info.setpoint, info.profile);
    let mut error = None;
    let mut last_tick = None;
    for _ in 0..info.ticks() {
        match lp.tick() {
            Ok(r) => {
                last_tick = Some(r.tick);
                evaluator.push(&Sample::of(&r));
            }
            Err(e) => {
                error = Some(e.to_string());
                break;
            }
        }
    }
    let rows = evaluator.ticks();
    let seconds = start.elapsed().as_secs_f64();
    let simulated = rows as f64 / info.control_hz;
    Ok(Metrics {
        run: RunMetrics {
            scenario: info.scenario.clone(),
            seed,
            t_end: evaluator.t_end(),
            steps: rows,
            complete: error.is_none() && rows >= info.ticks(),
            last_tick,
            error,
            evaluation: evaluator.finish(),
            gain_changes: Vec::new(),
            gain_versions: Vec::new(),
            fallbacks: Vec::new(),
        },
        wall_clock: WallClock {
            runner: "sweep".into(),
            seconds,
            realtime_factor: if seconds > 0.0 { simulated / seconds } else { 0.0 },
            overruns: 0,
            memory: Vec::new(),
        },
    })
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
    gains: Option<&std::path::Path>,
) -> String {
    format!(
        "dp sweep {} --seeds {seeds}{}{}{}{}",
        files.join(" "),
        first_seed.map_or(String::new(), |s| format!(" --first-seed {s}")),
        vary.iter().map(|v| format!(" --vary {}", v.spec())).collect::<String>(),
        duration.map_or(String::new(), |d| format!(" --duration {d}")),
        gains.map_or(String::new(), |g| format!(" --gains {}", g.display())),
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
    ) -> Result<Self, SweepError> {
        if scenarios.len() != data.len() || scenarios.len() != seeds.len() {
            return Err(SweepError::Input(
                "a sweep needs one data set and one seed list per scenario".into(),
            ));
        }
        if scenarios.is_empty() || seeds.iter().any(Vec::is_empty) {
            return Err(SweepError::Input(
                "a sweep needs at least one scenario and one seed".into(),
            ));
        }
        let vary = scenarios[0].vary.clone();
        if scenarios.iter().any(|p| p.vary != vary) {
            return Err(SweepError::Input(
                "every scenario of a sweep has the same --vary list".into(),
            ));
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
) -> Result<Vec<GridRun>, SweepError> {
    let jobs = jobs.clamp(1, cells.len().max(1));
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let one = |index: usize| -> Result<GridRun, SweepError> {
        let (scenario, seed) = plan
            .identity
            .cell(index)
            .ok_or_else(|| SweepError::Input(format!("run {index} is not in the grid of {} runs", plan.len())))?;
        let p = &plan.scenarios[scenario];
        let values = p.values(seed);
        let bundle = p.bundle_with(&values)?;
        let metrics = run_seed(&bundle, &plan.data[scenario], seed, plan.duration)
            .map_err(|e| SweepError::Input(format!("{}: seed {seed}: {e}", p.path.display())))?;
        let (metrics, clock) = super::split(metrics);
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
    let mut results: Vec<(usize, Result<GridRun, SweepError>)> = std::thread::scope(|scope| {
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
