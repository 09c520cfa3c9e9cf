//! Running a scenario to an output directory and writing its results: `timeseries.csv` (rows
//! flushed per tick), `metrics.json`, `report.md` and `plots/`. The same `finish` is used by the
//! in-process runner (`dp simulate`) and the pipeline launcher (`dp run`), so both write the
//! same files from the same rows.

use crate::closed_loop::ClosedLoop;
use crate::columnar::{Identity, Output, ParquetLog};
use crate::metrics::{Evaluator, Sample};
pub use crate::outcome::{GainChange, GainVersions, Metrics, RunInfo, RunMetrics, WallClock};
use crate::plots::PlotError;
use crate::record::{RowWriter, TickRecord, WriteError};
use crate::series::Series;
use dp_config::ScenarioBundle;
use dp_model::math::ssa;
use dp_model::plant::VesselData;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicI32, Ordering};
use std::time::Instant;

/// Signal number that asked the running simulation to stop (0: none). Set from a signal
/// handler; the loop stops at the next tick boundary and writes complete files.
static STOP_SIGNAL: AtomicI32 = AtomicI32::new(0);

/// Asks a running [`simulate`] to stop at the next tick (async-signal-safe).
pub fn request_stop(signal: i32) {
    STOP_SIGNAL.store(signal, Ordering::SeqCst);
}

/// The signal that asked the run to stop, if any.
pub fn stop_requested() -> Option<i32> {
    match STOP_SIGNAL.load(Ordering::SeqCst) {
        0 => None,
        s => Some(s),
    }
}

/// Options of one run.
#[derive(Debug, Clone, PartialEq)]
pub struct RunOptions {
    pub out: PathBuf,
    /// Overrides the scenario's seed.
    pub seed: Option<u64>,
    /// Overrides the scenario's run length (s).
    pub duration: Option<f64>,
    /// Write PNG/SVG plots.
    pub plots: bool,
    /// The time-series files (CSV, Parquet, both; the Parquet roll).
    pub output: Output,
}

/// Entries per column of the recorder's plot series (≈ 55 min at 10 Hz: a 30-minute scenario's
/// plots show every tick; a longer run's show min/max buckets).
pub const PLOT_CAPACITY: usize = 1 << 15;

/// Collects rows: writes each at once (CSV, Parquet or both: [`Output`]), evaluates it
/// ([`Evaluator`]) and keeps the bounded series of the plots, so its memory does not grow with
/// the run.
pub struct Recorder {
    csv: Option<RowWriter>,
    parquet: Option<ParquetLog>,
    evaluator: Evaluator,
    versions: GainVersions,
    series: Series,
    last_tick: Option<u64>,
}

impl Recorder {
    pub fn create(out: &Path, n_units: usize, info: &RunInfo, output: Output) -> Result<Self, WriteError> {
        std::fs::create_dir_all(out).map_err(WriteError::directory(out))?;
        let mut series = Series::bounded(PLOT_CAPACITY);
        series.setpoint = info.setpoint;
        series.profile = info.profile;
        let identity = Identity {
            scenario: info.scenario.clone(),
            seed: info.seed,
            gains_file: info.gains_file.clone(),
            plant: info.plant.clone(),
            control_hz: info.control_hz,
            dp_version: env!("CARGO_PKG_VERSION").into(),
        };
        Ok(Self {
            csv: match output.format.csv() {
                true => Some(RowWriter::create(&out.join("timeseries.csv"), n_units)?),
                false => None,
            },
            parquet: match output.format.parquet() {
                true => Some(ParquetLog::create(out, n_units, output.roll, &identity)?),
                false => None,
            },
            evaluator: Evaluator::new(info.setpoint, info.profile),
            versions: GainVersions::default(),
            series,
            last_tick: None,
        })
    }

    /// Writes row `r`, computed with the observer's gains `gains_version` (0: the gain file's).
    pub fn push(&mut self, r: &TickRecord, gains_version: u64) -> Result<(), WriteError> {
        if let Some(w) = &mut self.csv {
            w.push(r)?;
        }
        if let Some(w) = &mut self.parquet {
            w.push(r, gains_version)?;
        }
        let sample = Sample::of(r);
        self.evaluator.push(&sample);
        let error = sample
            .est
            .map(|(e, _)| [e[0] - sample.pose[0], e[1] - sample.pose[1], ssa(e[2] - sample.pose[2])]);
        self.versions.push(r.tick, gains_version, error);
        self.series.push(r);
        self.last_tick = Some(r.tick);
        Ok(())
    }

    pub fn rows(&self) -> u64 {
        self.evaluator.ticks()
    }

    /// Closes the time series (the CSV, the last Parquet segment) and writes metrics, report
    /// and plots.
    pub fn finish(self, out: &Path, info: &RunInfo, end: RunEnd, plots: bool) -> Result<Metrics, RunError> {
        let rows = self.evaluator.ticks();
        if let Some(w) = self.csv {
            w.finish()?;
        }
        if let Some(w) = self.parquet {
            w.finish()?;
        }
        let t_end = self.evaluator.t_end();
        let method = crate::report::Method {
            lag_ticks_per_sample: self.evaluator.lag_ticks_per_sample(),
            plot_ticks_per_bucket: self.series.ticks_per_bucket,
        };
        let evaluation = self.evaluator.finish();
        let complete = end.error.is_none() && rows >= info.ticks();
        let metrics = Metrics {
            run: RunMetrics {
                scenario: info.scenario.clone(),
                seed: info.seed,
                t_end,
                steps: rows,
                complete,
                last_tick: self.last_tick,
                error: end.error,
                evaluation,
                gain_versions: self.versions.finish(&end.gain_changes),
                gain_changes: end.gain_changes,
                fallbacks: end.fallbacks,
            },
            wall_clock: end.wall_clock,
        };
        write_atomic(
            &out.join("metrics.json"),
            &(serde_json::to_string_pretty(&metrics).map_err(|e| RunError::Json(e.to_string()))? + "\n"),
        )?;
        let plot_files = if plots && !self.series.is_empty() {
            crate::plots::write_run_plots(&self.series, &info.scenario, &out.join("plots"))?
        } else {
            Vec::new()
        };
        let report = crate::report::run_report(info, &metrics, &plot_files, out, &method);
        write_atomic(&out.join("report.md"), &report)?;
        Ok(metrics)
    }
}

/// How a run ended, for [`Recorder::finish`].
#[derive(Debug, Clone, PartialEq)]
pub struct RunEnd {
    pub error: Option<String>,
    pub gain_changes: Vec<GainChange>,
    /// What a pipeline process did in place of refusing an input ([`RunMetrics::fallbacks`]).
    pub fallbacks: Vec<String>,
    pub wall_clock: WallClock,
}

/// What a run (in one process or the pipeline's recorder) can fail on.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The scenario's model could not be built.
    #[error(transparent)]
    Model(#[from] dp_model::ModelError),
    /// An output file or folder could not be written.
    #[error(transparent)]
    Write(#[from] WriteError),
    /// A plot could not be written.
    #[error(transparent)]
    Plot(#[from] PlotError),
    /// metrics.json could not be formed.
    #[error("metrics.json: {0}")]
    Json(String),
    /// A run length that is not a positive number of seconds.
    #[error("{flag} must be a positive number of seconds (got {value})")]
    Duration { flag: String, value: f64 },
    /// The run ended early (a signal, a divergence, a full disk) and, if `then` is set, writing
    /// its end failed too.
    #[error("{error}{}", then.as_ref().map_or(String::new(), |t| format!("; then {t}")))]
    Ended { error: String, then: Option<String> },
}

/// Checks a run length given on the command line (`flag`, e.g. `--duration`): a positive,
/// finite number of seconds, or none.
pub fn check_duration(flag: &str, seconds: Option<f64>) -> Result<(), RunError> {
    match seconds {
        Some(d) if !(d.is_finite() && d > 0.0) => Err(RunError::Duration {
            flag: flag.to_string(),
            value: d,
        }),
        _ => Ok(()),
    }
}

/// Writes a file through a temporary name and a rename, so readers never see half a file.
pub fn write_atomic(path: &Path, text: &str) -> Result<(), WriteError> {
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, text).map_err(WriteError::at(&tmp))?;
    std::fs::rename(&tmp, path).map_err(WriteError::at(path))
}

/// Runs a scenario in one process (the reference runner) and writes its outputs.
/// `progress(done, total)` is called every simulated second.
pub fn simulate(
    bundle: &ScenarioBundle,
    data: &VesselData,
    opts: &RunOptions,
    progress: &mut dyn FnMut(u64, u64),
) -> Result<Metrics, RunError> {
    let seed = opts.seed.unwrap_or(bundle.scenario.seed);
    let duration = opts.duration.unwrap_or(bundle.scenario.duration_s);
    let info = RunInfo::new(bundle, seed, duration);
    let mut lp = ClosedLoop::new(bundle, data, seed)?;
    let n_units = lp.plant.units();
    let mut rec = Recorder::create(&opts.out, n_units, &info, opts.output)?;
    let total = info.ticks();
    let every = (bundle.scenario.rates.control_hz.round() as u64).max(1);
    let mut memory = crate::memory::MemoryWatch::new(info.control_hz);
    let me = [("dp simulate", std::process::id())];
    let start = Instant::now();
    let mut error = None;
    for k in 0..total {
        if let Some(sig) = stop_requested() {
            error = Some(format!(
                "interrupted by signal {sig} at tick {k} (t = {:.1} s)",
                k as f64 / info.control_hz
            ));
            break;
        }
        match lp.tick() {
            Ok(r) => {
                // A file that cannot be written (a full disk) ends the run in order: the rows
                // before it stay, and metrics.json says why it stopped.
                if let Err(e) = rec.push(&r, 0) {
                    error = Some(format!("cannot write the time series: {e}"));
                    break;
                }
            }
            Err(e) => {
                error = Some(e.to_string());
                break;
            }
        }
        if k % every == 0 {
            progress(k, total);
            memory.sample(k, &me);
        }
    }
    progress(total, total);
    let seconds = start.elapsed().as_secs_f64();
    let simulated = rec.rows() as f64 / info.control_hz;
    let end = RunEnd {
        error: error.clone(),
        gain_changes: Vec::new(),
        fallbacks: Vec::new(),
        wall_clock: WallClock {
            runner: "simulate".into(),
            seconds,
            realtime_factor: if seconds > 0.0 { simulated / seconds } else { 0.0 },
            overruns: 0,
            memory: memory.finish(),
        },
    };
    // The run's own error first: a full disk that stopped the rows also stops metrics.json.
    match (error, rec.finish(&opts.out, &info, end, opts.plots)) {
        (Some(error), Err(f)) => Err(RunError::Ended {
            error,
            then: Some(f.to_string()),
        }),
        (Some(error), Ok(_)) => Err(RunError::Ended { error, then: None }),
        (None, m) => m,
    }
}
