//! DP capability (`dp capability`, docs/capability.md): per environment direction, the largest
//! wind speed at which the vessel, holding the lift at full load, stays within its criteria —
//! the Level 1 static answer ([`statics`]) and the time-domain answer: bisection on the wind
//! speed of closed-loop runs ([`crate::ClosedLoop`], the DP acting on the observer's estimate)
//! over N seeds with the environment coupled to the wind ([`environment`]), intact and after
//! each single actuator failure.
//!
//! A study is a list of (case, direction) cells, case-major. Each cell's bisection is
//! sequential; cells run in parallel on a pool of threads and are put back in cell order, so the
//! result does not depend on the number of threads. Shard I of N runs the cells k with
//! k mod N = I − 1 ([`crate::sweep::shard::Shard`]) and writes a partial; [`merge`] checks and
//! joins the partials into the same result as the study run whole (byte for byte in the files).

pub mod criteria;
pub mod environment;
mod files;
mod plots;
pub mod progress;
pub mod statics;

pub use criteria::{Criteria, Judge, KEYS, Values};
pub use environment::{EnvRow, EnvTable};
pub use files::{read_partials, write_outputs, write_partial};
pub use progress::{CellState, ProgressLog, Watch, progress_file};
pub use statics::{StaticModel, StaticResult};

use crate::closed_loop::ClosedLoop;
use crate::sweep::shard::{Shard, content_hash};
use dp_config::ScenarioBundle;
use dp_config::scenario::{ActuatorFailure, Current, Waves, Wind};
use dp_model::plant::VesselData;
use serde::{Deserialize, Serialize};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

/// The partial file's format tag.
pub const FORMAT: &str = "dp-capability-partial/1";

/// What can go wrong in a study.
#[derive(Debug, thiserror::Error)]
pub enum CapabilityError {
    /// Bad input: the key (option, table row) and what is wrong.
    #[error("{key}: {message}")]
    Input { key: String, message: String },
    /// The model refused a run's set-up.
    #[error("model: {0}")]
    Model(dp_model::ModelError),
    /// A file could not be read or written, or is not what it should be.
    #[error("{path}: {message}")]
    File { path: String, message: String },
}

impl CapabilityError {
    /// The error of the file at `path`.
    pub(crate) fn file(path: &std::path::Path, e: impl std::fmt::Display) -> Self {
        CapabilityError::File {
            path: path.display().to_string(),
            message: e.to_string(),
        }
    }
}

fn input(key: &str, message: impl Into<String>) -> CapabilityError {
    CapabilityError::Input {
        key: key.into(),
        message: message.into(),
    }
}

/// Told of a study's progress as it runs (the progress bar, the progress file); every method
/// has a default that ignores it. Called from the study's worker threads.
pub trait Progress: Sync {
    /// The static answers, computed first.
    fn statics(&self, _statics: &[StaticResult]) {}
    /// One bisection step done (or skipped: a cell counts for [`StudySpec::max_steps`]).
    fn step(&self) {}
    /// A speed of cell `cell` tried over the seeds: held, or failed by `limited_by`.
    fn trial(&self, _cell: usize, _wind_m_s: f64, _held: bool, _limited_by: Option<&str>) {}
    /// Cell `cell` answered.
    fn cell(&self, _cell: usize, _result: &CellResult) {}
}

/// No one to tell.
pub struct Silent;
impl Progress for Silent {}

/// The run's timeline: the load is hoisted over [0, ramp_s] and held; the criteria apply from
/// `settle_s` to `duration_s`; a failure case loses its unit at `failure_at_s`, detected
/// `detection_delay_s` later.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Timeline {
    pub duration_s: f64,
    pub ramp_s: f64,
    pub settle_s: f64,
    pub failure_at_s: f64,
    pub detection_delay_s: f64,
}

impl Default for Timeline {
    fn default() -> Self {
        Self {
            duration_s: 600.0,
            ramp_s: 60.0,
            settle_s: 200.0,
            failure_at_s: 300.0,
            detection_delay_s: 2.0,
        }
    }
}

impl Timeline {
    fn validate(&self) -> Result<(), CapabilityError> {
        let t = self;
        if !(t.ramp_s > 0.0 && t.ramp_s < t.settle_s && t.settle_s <= t.failure_at_s && t.failure_at_s < t.duration_s) {
            return Err(input(
                "--duration",
                format!(
                    "the timeline ramp {} s < settle {} s <= failure {} s < duration {} s does not hold",
                    t.ramp_s, t.settle_s, t.failure_at_s, t.duration_s
                ),
            ));
        }
        if !(t.detection_delay_s >= 0.0 && t.detection_delay_s.is_finite()) {
            return Err(input(
                "--detection-delay",
                format!("{} s; valid: >= 0 s", t.detection_delay_s),
            ));
        }
        Ok(())
    }
}

/// A case of the study: intact, or one unit lost.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Case {
    /// "intact" or "lost <unit>".
    pub name: String,
    /// The lost unit's name.
    pub lost: Option<String>,
}

impl Case {
    pub fn intact() -> Self {
        Self {
            name: "intact".into(),
            lost: None,
        }
    }

    pub fn lost(unit: &str) -> Self {
        Self {
            name: format!("lost {unit}"),
            lost: Some(unit.into()),
        }
    }
}

/// Everything that defines a study besides the scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StudySpec {
    /// Environment directions relative to the heading (deg; 0: from ahead, 90: from starboard).
    pub directions_deg: Vec<f64>,
    pub seeds: Vec<u64>,
    /// Bisection tolerance on the wind speed (m/s).
    pub tolerance_m_s: f64,
    pub criteria: Criteria,
    pub env: EnvTable,
    pub cases: Vec<Case>,
    pub timeline: Timeline,
}

impl StudySpec {
    /// Checks the spec against the vessel's units; each error names its key.
    pub fn validate(&self, units: &[String]) -> Result<(), CapabilityError> {
        if self.directions_deg.is_empty() {
            return Err(input(
                "--directions",
                "the direction set is empty; give at least one direction",
            ));
        }
        if let Some(d) = self.directions_deg.iter().find(|d| !d.is_finite()) {
            return Err(input("--directions", format!("{d} is not a direction in degrees")));
        }
        if self.seeds.is_empty() {
            return Err(input("--seeds", "0 seeds; give at least 1"));
        }
        if !(self.tolerance_m_s.is_finite() && self.tolerance_m_s > 0.0) {
            return Err(input("--tolerance", format!("{} m/s; valid: > 0", self.tolerance_m_s)));
        }
        self.criteria.validate()?;
        self.timeline.validate()?;
        for c in &self.cases {
            if let Some(u) = &c.lost
                && !units.contains(u)
            {
                return Err(input(
                    "--failure",
                    format!(
                        "`{u}` is not a thruster of the vessel; valid: {}",
                        units.iter().map(|n| format!("`{n}`")).collect::<Vec<_>>().join(", ")
                    ),
                ));
            }
        }
        if self.cases.is_empty() {
            return Err(input("--cases", "no case to study"));
        }
        Ok(())
    }

    /// (case, direction) of cell k (case-major).
    pub fn cell(&self, k: usize) -> (usize, usize) {
        (k / self.directions_deg.len(), k % self.directions_deg.len())
    }

    pub fn cells(&self) -> usize {
        self.cases.len() * self.directions_deg.len()
    }

    /// Bisection steps of one cell at most: the table's top, then halvings to the tolerance.
    pub fn max_steps(&self) -> usize {
        1 + (self.env.max_wind() / self.tolerance_m_s).log2().ceil().max(0.0) as usize
    }
}

/// What makes two partials parts of one study.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Identity {
    pub dp_version: String,
    /// The unsharded command line.
    pub command: String,
    pub scenario: String,
    /// SHA-256 of the parsed scenario, vessel, gains and the vessel data ([`content_hash`]).
    pub sha256: String,
    pub units: Vec<String>,
    pub spec: StudySpec,
}

/// One time-domain run's outcome.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunOutcome {
    pub seed: u64,
    pub wind_m_s: f64,
    pub passed: bool,
    /// The criterion exceeded first ([`KEYS`]), "observer diverged" or "deck edge immersed".
    pub limited_by: Option<String>,
    /// When it was exceeded (s; none for the mean utilisation).
    pub exceeded_at_s: Option<f64>,
    pub values: Values,
    pub simulated_s: f64,
    /// The true position's offset from the set-point (N, E in m, rounded to 1 mm) every
    /// simulated second: kept for the cell's limiting run only (the footprint plot), empty
    /// for the others.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub track: Vec<[f64; 2]>,
}

/// The time-domain answer of one cell.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CellResult {
    pub case: String,
    pub direction_deg: f64,
    /// Largest wind speed held by every seed (m/s; 0 if none of the speeds tried was held).
    pub limit_m_s: f64,
    /// The criterion that failed at the lowest failing speed tried ("none": held at the top).
    pub limited_by: String,
    /// That speed (m/s) and when the criterion was first exceeded there (s).
    pub failed_at_m_s: Option<f64>,
    pub exceeded_at_s: Option<f64>,
    /// Margins at the limit, worst over the seeds: 1 − value / limit per criterion ([`KEYS`]).
    pub margins: Option<Values>,
    /// Every run of the bisection, in order.
    pub runs: Vec<RunOutcome>,
}

/// A study's result: what capability.json holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StudyResult {
    pub identity: Identity,
    pub statics: Vec<StaticResult>,
    pub cells: Vec<CellResult>,
}

/// A shard's result (`shard-I-of-N.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Partial {
    pub format: String,
    pub identity: Identity,
    pub shard: Shard,
    pub statics: Vec<StaticResult>,
    /// (cell index, result) of this shard's cells, in order.
    pub cells: Vec<(usize, CellResult)>,
    pub wall_clock_s: f64,
}

/// A study ready to run.
pub struct Study<'a> {
    pub bundle: &'a ScenarioBundle,
    pub data: &'a VesselData,
    pub identity: Identity,
}

/// The units of a vessel by name, in allocation order.
pub fn unit_names(bundle: &ScenarioBundle) -> Vec<String> {
    bundle
        .vessel
        .propulsion
        .thrusters
        .iter()
        .map(|t| t.name.clone())
        .collect()
}

/// Replaces the vessel file's allocation B_TA by the minimum-norm right inverse of the
/// configuration matrix, B = T⁺ = Tᵀ (T Tᵀ)⁻¹ (`dp capability --allocation min-norm`): the paper's
/// B_TA (eq. 53) is an exact right inverse but not the minimum-norm one, and it works the bow
/// tunnels against each other in sway (±2.67 Y), so a unit saturates at 60 kN of sway command
/// where T⁺ shares a sway command equally between the three tunnels.
pub fn use_minimum_norm_allocation(bundle: &mut ScenarioBundle) {
    let cfg = &mut bundle.vessel.propulsion;
    let t = dp_model::propulsion::Propulsion::new(cfg, bundle.scenario.rates.plant_dt()).configuration();
    let b = t
        .pseudo_inverse(1e-9)
        .expect("the SVD of a finite 3 × n matrix with a non-negative tolerance exists");
    cfg.allocation = (0..b.nrows()).map(|r| [b[(r, 0)], b[(r, 1)], b[(r, 2)]]).collect();
}

/// The cases of a study: intact and one per listed unit, or one per unit of the vessel.
pub fn cases(bundle: &ScenarioBundle, failures: Option<&[String]>) -> Vec<Case> {
    let mut v = vec![Case::intact()];
    match failures {
        Some(list) => v.extend(list.iter().map(|u| Case::lost(u))),
        None => v.extend(unit_names(bundle).iter().map(|u| Case::lost(u))),
    }
    v
}

impl<'a> Study<'a> {
    pub fn new(
        bundle: &'a ScenarioBundle,
        data: &'a VesselData,
        spec: StudySpec,
        command: String,
    ) -> Result<Self, CapabilityError> {
        let units = unit_names(bundle);
        spec.validate(&units)?;
        if !bundle.scenario.crane.enabled || bundle.scenario.crane.max_load_t <= 0.0 {
            return Err(input(
                "crane.max_load_t",
                "a capability study holds a lift: the scenario needs the crane on with a load > 0 t",
            ));
        }
        if !bundle.scenario.controller.enabled {
            return Err(input("controller.enabled", "a capability study needs the DP on"));
        }
        Ok(Self {
            bundle,
            data,
            identity: Identity {
                dp_version: env!("CARGO_PKG_VERSION").to_string(),
                command,
                scenario: bundle.scenario.name.clone(),
                sha256: content_hash(bundle, data),
                units,
                spec,
            },
        })
    }

    fn spec(&self) -> &StudySpec {
        &self.identity.spec
    }

    /// The static answer for every case and direction (case-major).
    pub fn statics(&self) -> Result<Vec<StaticResult>, CapabilityError> {
        let m = StaticModel::new(self.bundle, self.data)?;
        let spec = self.spec();
        let mut out = Vec::new();
        for c in &spec.cases {
            let lost = c
                .lost
                .as_ref()
                .and_then(|u| self.identity.units.iter().position(|n| n == u));
            for &d in &spec.directions_deg {
                out.push(m.limit(&c.name, lost, &self.identity.units, d, &spec.env)?);
            }
        }
        Ok(out)
    }

    /// The scenario of one run: the environment of `wind` from `direction_deg`, the load hoisted
    /// over the ramp and held, the run's length, and the case's failure.
    pub fn run_bundle(&self, case: &Case, direction_deg: f64, wind: f64) -> ScenarioBundle {
        let spec = self.spec();
        let t = &spec.timeline;
        let mut b = self.bundle.clone();
        let s = &mut b.scenario;
        let env = spec.env.at(wind);
        let from = s.controller.setpoint[2].to_degrees() + direction_deg;
        s.duration_s = t.duration_s;
        s.crane.ramp_up_s = [0.0, t.ramp_s];
        s.crane.ramp_down_s = [t.duration_s + 1.0, t.duration_s + 2.0];
        s.environment.wind = (wind > 0.0).then(|| {
            let mut w = s.environment.wind.clone().unwrap_or(Wind {
                mean_speed_m_s: 0.0,
                from_deg: 0.0,
                speed_sigma_m_s: 0.1,
                speed_time_constant_s: 300.0,
                direction_sigma_deg: 3.0,
                direction_time_constant_s: 300.0,
                gusts: dp_config::scenario::GustSpectrum::Harris,
                gust_components: 60,
            });
            w.mean_speed_m_s = wind;
            w.from_deg = from;
            w
        });
        s.environment.waves = (env.hs_m > 0.0).then(|| {
            let mut w = s.environment.waves.clone().unwrap_or(Waves {
                spectrum: dp_config::scenario::Spectrum::Jonswap,
                hs_m: 0.0,
                omega_p_rad_s: 0.0,
                gamma: environment::GAMMA,
                from_deg: 0.0,
                components: 120,
                omega_range_rad_s: [0.25, 3.0],
                first_order: true,
                drift: true,
            });
            w.hs_m = env.hs_m;
            w.omega_p_rad_s = std::f64::consts::TAU / env.tp_s;
            w.gamma = environment::GAMMA;
            w.from_deg = from;
            w
        });
        s.environment.current = (env.current_m_s > 0.0).then_some(Current {
            speed_m_s: env.current_m_s,
            from_deg: from,
        });
        s.failure = case.lost.as_ref().map(|u| ActuatorFailure {
            unit: u.clone(),
            at_s: t.failure_at_s,
            detection_delay_s: t.detection_delay_s,
        });
        b
    }

    /// One closed-loop run judged by the criteria; stops at the first running criterion
    /// exceeded.
    pub fn run(&self, case: &Case, direction_deg: f64, wind: f64, seed: u64) -> Result<RunOutcome, CapabilityError> {
        let spec = self.spec();
        let b = self.run_bundle(case, direction_deg, wind);
        let mut lp = ClosedLoop::new(&b, self.data, seed).map_err(CapabilityError::Model)?;
        let cap = lp.plant.plant.propulsion().bollard_thrust();
        let units = lp.plant.units();
        let lost = case
            .lost
            .as_ref()
            .and_then(|u| self.identity.units.iter().position(|n| n == u))
            .map(|i| (i, spec.timeline.failure_at_s));
        let mut judge = Judge::new(
            spec.criteria,
            spec.timeline.settle_s,
            b.scenario.controller.setpoint,
            vec![cap; units],
            lost,
        );
        let ticks = (spec.timeline.duration_s * b.scenario.rates.control_hz).round() as u64;
        let mut stopped = None;
        let mut done = 0;
        let every = (b.scenario.rates.control_hz.round() as u64).max(1);
        let sp = b.scenario.controller.setpoint;
        let mut track = Vec::new();
        for _ in 0..ticks {
            done += 1;
            match lp.tick() {
                Ok(r) => {
                    if r.tick.is_multiple_of(every) {
                        let mm = |v: f64| (v * 1e3).round() / 1e3;
                        track.push([mm(r.truth.eta[0] - sp[0]), mm(r.truth.eta[1] - sp[1])]);
                    }
                    if !judge.take(&r) {
                        break;
                    }
                }
                Err(e) => {
                    stopped = Some(match e {
                        dp_model::stages::LoopError::Diverged { t, .. } => ("observer diverged", t),
                        dp_model::stages::LoopError::DeckEdge { t, .. } => ("deck edge immersed", t),
                    });
                    break;
                }
            }
        }
        let (values, exceeded) = judge.finish();
        let simulated_s = done as f64 / b.scenario.rates.control_hz;
        let (limited_by, exceeded_at_s) = match (stopped, exceeded) {
            (Some((why, t)), _) => (Some(why.to_string()), Some(t)),
            (None, Some((k, t))) => (Some(KEYS[k].to_string()), t),
            (None, None) => (None, None),
        };
        Ok(RunOutcome {
            seed,
            wind_m_s: wind,
            passed: limited_by.is_none(),
            limited_by,
            exceeded_at_s,
            values,
            simulated_s,
            track,
        })
    }

    /// Every seed at one speed of cell `k`, stopping at the first that fails; `progress` is
    /// told of the outcome.
    fn trial(
        &self,
        k: usize,
        wind: f64,
        runs: &mut Vec<RunOutcome>,
        progress: &dyn Progress,
    ) -> Result<bool, CapabilityError> {
        let spec = self.spec();
        let (ci, di) = spec.cell(k);
        for &seed in &spec.seeds {
            let r = self.run(&spec.cases[ci], spec.directions_deg[di], wind, seed)?;
            let passed = r.passed;
            let limited_by = r.limited_by.clone();
            runs.push(r);
            if !passed {
                progress.trial(k, wind, false, limited_by.as_deref());
                progress.step();
                return Ok(false);
            }
        }
        progress.trial(k, wind, true, None);
        progress.step();
        Ok(true)
    }

    /// The bisection of one cell: the table's top first, then halvings of [held, failed] on
    /// the tolerance grid until the bracket is one tolerance wide. `progress` is told of each
    /// step and of the answer.
    pub fn cell(&self, k: usize, progress: &dyn Progress) -> Result<CellResult, CapabilityError> {
        let spec = self.spec();
        let (ci, di) = spec.cell(k);
        let case = &spec.cases[ci];
        let d = spec.directions_deg[di];
        let tol = spec.tolerance_m_s;
        let mut runs = Vec::new();
        let top = spec.env.max_wind();
        let (mut lo, mut hi) = (0.0, top);
        let mut held_top = self.trial(k, top, &mut runs, progress)?;
        let mut steps = 1;
        if held_top {
            lo = top;
        }
        while !held_top && hi - lo > tol * (1.0 + 1e-9) {
            let mid = ((0.5 * (lo + hi) / tol).round() * tol).clamp(lo + tol, hi - tol);
            if mid <= lo || mid >= hi {
                break;
            }
            if self.trial(k, mid, &mut runs, progress)? {
                lo = mid;
            } else {
                hi = mid;
            }
            steps += 1;
        }
        for _ in steps..spec.max_steps() {
            progress.step();
        }
        held_top = held_top || lo >= top;
        let failing = runs
            .iter()
            .rev()
            .find(|r| !r.passed && r.wind_m_s == hi)
            .filter(|_| !held_top);
        // The limiting run keeps its track: the failing one, else the last held at the limit.
        let limiting = match failing {
            Some(f) => runs.iter().rposition(|r| std::ptr::eq(r, f)),
            None => runs.iter().rposition(|r| r.passed && r.wind_m_s == lo),
        };
        for (i, r) in runs.iter_mut().enumerate() {
            if Some(i) != limiting {
                r.track.clear();
            }
        }
        let failing = limiting.map(|i| &runs[i]).filter(|r| !r.passed);
        let at_limit: Vec<&RunOutcome> = runs.iter().filter(|r| r.passed && r.wind_m_s == lo).collect();
        let margins = (!at_limit.is_empty()).then(|| {
            let limits = spec.criteria.limits();
            let mut m = [f64::INFINITY; 5];
            for r in &at_limit {
                for i in 0..5 {
                    m[i] = m[i].min(1.0 - r.values[i] / limits[i]);
                }
            }
            m
        });
        let result = CellResult {
            case: case.name.clone(),
            direction_deg: d,
            limit_m_s: if at_limit.is_empty() { 0.0 } else { lo },
            limited_by: failing
                .and_then(|r| r.limited_by.clone())
                .unwrap_or_else(|| "none".into()),
            failed_at_m_s: failing.map(|r| r.wind_m_s),
            exceeded_at_s: failing.and_then(|r| r.exceeded_at_s),
            margins,
            runs,
        };
        progress.cell(k, &result);
        Ok(result)
    }

    /// Runs shard `shard` (`Shard::WHOLE`: the whole study) on `jobs` threads; `progress` is
    /// told of the statics, each bisection step (cells × [`StudySpec::max_steps`] in all) and
    /// each cell's answer.
    pub fn run_shard(&self, shard: Shard, jobs: usize, progress: &dyn Progress) -> Result<Partial, CapabilityError> {
        let total = self.spec().cells();
        if shard.count > total {
            return Err(input(
                "--shard",
                format!("{shard}: the study has {total} cell(s), so at most {total} shards"),
            ));
        }
        let start = std::time::Instant::now();
        let statics = self.statics()?;
        progress.statics(&statics);
        let mine = shard.cells(total);
        let next = AtomicUsize::new(0);
        let results: Mutex<Vec<Option<Result<CellResult, CapabilityError>>>> =
            Mutex::new((0..mine.len()).map(|_| None).collect());
        std::thread::scope(|s| {
            for _ in 0..jobs.clamp(1, mine.len().max(1)) {
                s.spawn(|| {
                    loop {
                        let i = next.fetch_add(1, Ordering::Relaxed);
                        if i >= mine.len() {
                            break;
                        }
                        let r = self.cell(mine[i], progress);
                        results.lock().unwrap_or_else(|e| e.into_inner())[i] = Some(r);
                    }
                });
            }
        });
        let mut cells = Vec::with_capacity(mine.len());
        for (k, r) in mine.iter().zip(results.into_inner().unwrap_or_else(|e| e.into_inner())) {
            cells.push((*k, r.expect("every cell was run")?));
        }
        Ok(Partial {
            format: FORMAT.into(),
            identity: self.identity.clone(),
            shard,
            statics,
            cells,
            wall_clock_s: start.elapsed().as_secs_f64(),
        })
    }
}

/// Joins partials (shards 1..N of one study, each once, each with exactly its cells) into the
/// study's result; errors name the files.
pub fn merge(parts: Vec<(String, Partial)>) -> Result<StudyResult, CapabilityError> {
    let file_err = |path: &str, m: String| CapabilityError::File {
        path: path.into(),
        message: m,
    };
    let (first_path, first) = parts.first().ok_or_else(|| input("merge", "no partial files given"))?;
    let n = first.shard.count;
    let total = first.identity.spec.cells();
    let mut by_shard: Vec<Option<&(String, Partial)>> = vec![None; n];
    for p in &parts {
        let (path, part) = p;
        if part.format != FORMAT {
            return Err(file_err(
                path,
                format!("not a capability partial (format `{}`)", part.format),
            ));
        }
        if part.identity != first.identity {
            return Err(file_err(path, format!("not the same study as {first_path}")));
        }
        if part.statics != first.statics {
            return Err(file_err(path, format!("its static results differ from {first_path}'s")));
        }
        if part.shard.count != n {
            return Err(file_err(
                path,
                format!(
                    "shard {}, but {first_path} is shard {}: all shards have the same N",
                    part.shard, first.shard
                ),
            ));
        }
        let slot = &mut by_shard[part.shard.index - 1];
        if let Some((other, _)) = slot {
            return Err(file_err(
                path,
                format!("shard {} given twice (also {other})", part.shard),
            ));
        }
        let want = part.shard.cells(total);
        let have: Vec<usize> = part.cells.iter().map(|(k, _)| *k).collect();
        if want != have {
            return Err(file_err(
                path,
                format!("shard {} must hold cells {want:?}, has {have:?}", part.shard),
            ));
        }
        *slot = Some(p);
    }
    let missing: Vec<String> = (1..=n)
        .filter(|i| by_shard[i - 1].is_none())
        .map(|i| format!("{i}/{n}"))
        .collect();
    if !missing.is_empty() {
        return Err(input("merge", format!("shard(s) {} missing", missing.join(", "))));
    }
    let mut cells: Vec<(usize, CellResult)> = parts.iter().flat_map(|(_, p)| p.cells.iter().cloned()).collect();
    cells.sort_by_key(|(k, _)| *k);
    Ok(StudyResult {
        identity: first.identity.clone(),
        statics: first.statics.clone(),
        cells: cells.into_iter().map(|(_, c)| c).collect(),
    })
}
