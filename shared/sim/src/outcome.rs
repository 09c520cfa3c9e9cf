//! What a run is and what it gave, as its outputs store them: [`RunInfo`] (report.md,
//! metrics.json), [`Metrics`] with its [`GainChange`]s and [`WallClock`]. Used by the runner
//! (`run`) and the reports (`report`), which depend on it and not on each other.

use crate::metrics::Evaluation;
use dp_config::ScenarioBundle;
use serde::{Deserialize, Serialize};

/// What identifies a run in its outputs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunInfo {
    pub scenario: String,
    pub description: String,
    pub seed: u64,
    /// Requested run length (s).
    pub duration_s: f64,
    pub vessel_file: String,
    /// The plant's radiation model (`paper_eq1` or `fluid_memory`, with what it means).
    #[serde(default)]
    pub plant: String,
    /// Whether the ballast levelling (beyond the paper) ran.
    #[serde(default)]
    pub ballast: bool,
    pub gains_file: String,
    pub control_hz: f64,
    pub plant_hz: f64,
    /// DP set-point (m, m, rad) and the load profile [up start, up end, down start, down end] (s).
    pub setpoint: [f64; 3],
    pub profile: [f64; 4],
}

impl RunInfo {
    pub fn new(bundle: &ScenarioBundle, seed: u64, duration_s: f64) -> Self {
        let s = &bundle.scenario;
        Self {
            scenario: s.name.clone(),
            description: s.description.clone(),
            seed,
            duration_s,
            vessel_file: bundle.vessel_path.display().to_string(),
            plant: bundle.vessel.hydrodynamics.describe().to_string(),
            ballast: bundle.scenario.ballast.enabled && bundle.vessel.ballast.is_some(),
            gains_file: bundle.gains_path.display().to_string(),
            control_hz: s.rates.control_hz,
            plant_hz: s.rates.plant_hz,
            setpoint: s.controller.setpoint,
            profile: [
                s.crane.ramp_up_s[0],
                s.crane.ramp_up_s[1],
                s.crane.ramp_down_s[0],
                s.crane.ramp_down_s[1],
            ],
        }
    }

    /// Control ticks of the run.
    pub fn ticks(&self) -> u64 {
        (self.duration_s * self.control_hz).round() as u64
    }
}

/// A gain set adopted by the observer during a run (from the tuning TUI).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GainChange {
    /// First tick the new gains acted on.
    pub tick: u64,
    pub version: u64,
    /// The gain set as TOML.
    pub gains_toml: String,
}

/// The deterministic part of a run's result: everything of `metrics.json` but the wall clock.
/// A sweep stores it alone (the wall clock goes to `timing.json`), so its files have the same
/// bytes however the sweep was split; two runners' results are compared on it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunMetrics {
    pub scenario: String,
    pub seed: u64,
    /// Simulated time of the last row (s).
    pub t_end: f64,
    /// Control ticks (rows) written.
    pub steps: u64,
    /// Did the run reach its requested length?
    pub complete: bool,
    /// Last tick written, if any.
    pub last_tick: Option<u64>,
    /// Why the run stopped early.
    pub error: Option<String>,
    #[serde(flatten)]
    pub evaluation: Evaluation,
    pub gain_changes: Vec<GainChange>,
    /// With live gain changes: each gain version (0: the gain file's) and the estimate's figures
    /// while it was in force (absent from runs without a change).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub gain_versions: Vec<GainVersion>,
    /// What a process of the pipeline did in place of refusing an input (the controller's
    /// dead reckoning on its last valid estimate), one line each naming the process; absent
    /// when nothing was held.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub fallbacks: Vec<String>,
}

/// One gain version and how the estimate fared while it was in force: ticks
/// [`from_tick`, `to_tick`), estimate minus truth of the body origin's pose per DOF (N, E in m;
/// ψ in rad, wrapped).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GainVersion {
    pub version: u64,
    pub from_tick: u64,
    pub to_tick: u64,
    pub mean_error: [f64; 3],
    pub rmse: [f64; 3],
}

/// The figures of [`GainVersion`], kept as the rows are written: one open segment per run of
/// ticks with the same gains version (the version the estimate carries), constant memory per
/// version.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct GainVersions {
    done: Vec<GainVersion>,
    open: Option<VersionSums>,
    /// A row without an estimate: no per-version figures for this run.
    incomplete: bool,
}

/// The open segment of [`GainVersions`]: its version, first tick, ticks, and the sums and sums
/// of squares of the errors.
#[derive(Debug, Clone, Copy, PartialEq)]
struct VersionSums {
    version: u64,
    from: u64,
    n: u64,
    sum: [f64; 3],
    sq: [f64; 3],
}

impl GainVersions {
    /// Row `tick` with the estimate's pose error (N, E in m; ψ in rad, wrapped) under gains
    /// `version`, or no estimate.
    pub fn push(&mut self, tick: u64, version: u64, error: Option<[f64; 3]>) {
        let Some(e) = error else {
            self.incomplete = true;
            return;
        };
        if self.open.is_some_and(|o| o.version != version) {
            self.close();
        }
        let o = self.open.get_or_insert(VersionSums {
            version,
            from: tick,
            n: 0,
            sum: [0.0; 3],
            sq: [0.0; 3],
        });
        o.n += 1;
        for d in 0..3 {
            o.sum[d] += e[d];
            o.sq[d] += e[d] * e[d];
        }
    }

    fn close(&mut self) {
        if let Some(VersionSums {
            version,
            from,
            n,
            sum,
            sq,
        }) = self.open.take()
        {
            let m = n as f64;
            self.done.push(GainVersion {
                version,
                from_tick: from,
                to_tick: from + n,
                mean_error: sum.map(|v| v / m),
                rmse: sq.map(|v| (v / m).sqrt()),
            });
        }
    }

    /// Every version's figures; empty when the run had no gain change (`changes`) or a row
    /// without an estimate.
    pub fn finish(mut self, changes: &[GainChange]) -> Vec<GainVersion> {
        self.close();
        if changes.is_empty() || self.incomplete {
            return Vec::new();
        }
        self.done
    }
}

/// The result of a run as `metrics.json` stores it: the run's figures and its wall clock. Reads
/// and writes of the figures go through to [`RunMetrics`] (`m.evaluation`, `m.error`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Metrics {
    #[serde(flatten)]
    pub run: RunMetrics,
    /// Runner-specific and wall-clock fields: excluded when two runs are compared.
    pub wall_clock: WallClock,
}

impl std::ops::Deref for Metrics {
    type Target = RunMetrics;
    fn deref(&self) -> &RunMetrics {
        &self.run
    }
}

impl std::ops::DerefMut for Metrics {
    fn deref_mut(&mut self) -> &mut RunMetrics {
        &mut self.run
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WallClock {
    pub runner: String,
    pub seconds: f64,
    /// Simulated seconds per wall-clock second.
    pub realtime_factor: f64,
    /// Paced mode: tick releases that came late (0 in lockstep).
    pub overruns: u64,
    /// Resident memory of each process of the run ([`crate::memory`]).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub memory: Vec<crate::memory::ProcessMemory>,
}
