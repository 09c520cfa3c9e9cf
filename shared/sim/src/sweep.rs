//! Monte Carlo sweeps (`dp sweep`, docs/sweep.md): N seeded runs of a scenario, in parallel
//! across cores, each evaluated exactly as `dp simulate` evaluates its run (the same
//! `metrics.json` numbers, without the CSV), summarised per metric by mean, standard deviation
//! and worst case (largest |value|).
//!
//! `--vary key=lo..hi` sets a scenario key (dotted TOML path, `[i]` for an array element) to a
//! value drawn uniformly from [lo, hi] for each run, from the run's seed and the key's position
//! in the list (SplitMix64; deterministic and independent of the number of jobs). The value is
//! written into the scenario's own text (toml_edit keeps every other line as it was) and the
//! text is parsed and validated again with `dp_config`, so a bad key or value is the same
//! located error as in a scenario file, prefixed with the `--vary` it came from. Both ends of
//! every range are checked before any run starts.

use crate::closed_loop::ClosedLoop;
use crate::metrics::evaluate;
use crate::report::{MISSING, PAPER_TABLE_I, PAPER_TABLE_II, PaperRow, sci, times_ten};
use crate::run::{Metrics, RunInfo, WallClock};
use crate::series::Series;
use dp_config::ScenarioBundle;
use dp_model::plant::VesselData;
use plotters::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;
use toml_edit::{DocumentMut, Item, Table, Value};

/// One `--vary key=lo..hi`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Vary {
    pub key: String,
    pub lo: f64,
    pub hi: f64,
}

impl Vary {
    /// Parses `key=lo..hi` (lo ≤ hi, both finite).
    pub fn parse(spec: &str) -> Result<Self, String> {
        let (key, range) = spec
            .split_once('=')
            .ok_or_else(|| format!("--vary `{spec}`: expected key=lo..hi, e.g. crane.max_load_t=250..1000"))?;
        let key = key.trim();
        if key.is_empty() {
            return Err(format!("--vary `{spec}`: the key is empty; expected key=lo..hi"));
        }
        let bad = || {
            format!(
                "--vary `{spec}`: key `{key}`: the range `{range}` is not lo..hi with two finite numbers, e.g. 0.2..0.5"
            )
        };
        let (lo, hi) = range.split_once("..").ok_or_else(bad)?;
        let (lo, hi): (f64, f64) = (
            lo.trim().parse().map_err(|_| bad())?,
            hi.trim().parse().map_err(|_| bad())?,
        );
        if !(lo.is_finite() && hi.is_finite()) {
            return Err(bad());
        }
        if lo > hi {
            return Err(format!(
                "--vary `{spec}`: key `{key}`: the range {lo}..{hi} is empty (lo > hi)"
            ));
        }
        if key == "seed" {
            return Err(format!(
                "--vary `{spec}`: key `seed`: the sweep sets the seed itself (--seeds, --first-seed)"
            ));
        }
        Ok(Self {
            key: key.to_string(),
            lo,
            hi,
        })
    }

    fn spec(&self) -> String {
        format!("{}={}..{}", self.key, self.lo, self.hi)
    }
}

/// SplitMix64 (Steele, Lea, Flood 2014): a well-mixed 64-bit hash of a 64-bit input.
fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// The uniform draw in [0, 1) of `--vary` number `index` for the run with `seed`.
pub fn draw(seed: u64, index: usize) -> f64 {
    let h = splitmix64(splitmix64(seed) ^ splitmix64(0x5eed_0000 + index as u64));
    (h >> 11) as f64 / (1u64 << 53) as f64
}

/// One path segment: a key and an optional array index.
fn segments(key: &str) -> Result<Vec<(&str, Option<usize>)>, String> {
    key.split('.')
        .map(|s| {
            let s = s.trim();
            match s.split_once('[') {
                None if !s.is_empty() => Ok((s, None)),
                Some((name, rest)) if !name.is_empty() && rest.ends_with(']') => rest[..rest.len() - 1]
                    .parse()
                    .map(|i| (name, Some(i)))
                    .map_err(|_| format!("`{s}` has a bad array index")),
                _ => Err(format!("`{s}` is not a key")),
            }
        })
        .collect()
}

/// Writes `value` at the dotted `key` of the TOML document (creating missing tables), as an
/// integer if `integer`.
fn set_value(doc: &mut DocumentMut, key: &str, value: f64, integer: bool) -> Result<(), String> {
    let segs = segments(key)?;
    let (last, parents) = segs.split_last().ok_or("empty key")?;
    let mut table: &mut dyn toml_edit::TableLike = doc.as_table_mut();
    let mut path = String::new();
    for (name, index) in parents {
        if !path.is_empty() {
            path.push('.');
        }
        path.push_str(name);
        if index.is_some() {
            return Err(format!("`{path}`: array elements can only be the last part of the key"));
        }
        if table.get(name).is_none() {
            let mut t = Table::new();
            t.set_implicit(true);
            table.insert(name, Item::Table(t));
        }
        table = table
            .get_mut(name)
            .and_then(Item::as_table_like_mut)
            .ok_or_else(|| format!("`{path}` is a value, not a table"))?;
    }
    let (name, index) = last;
    let new = || {
        if integer {
            Value::from(value.round() as i64)
        } else {
            Value::from(value)
        }
    };
    let replace = |v: &mut Value| {
        let decor = v.decor().clone();
        *v = new();
        *v.decor_mut() = decor;
    };
    match (table.get_mut(name), index) {
        (Some(item), None) => match item.as_value_mut() {
            Some(v) if !v.is_array() && !v.is_inline_table() => replace(v),
            _ => return Err(format!("`{key}` is not a number (it is a table or an array)")),
        },
        (Some(item), Some(i)) => {
            let a = item
                .as_value_mut()
                .and_then(Value::as_array_mut)
                .ok_or_else(|| format!("`{name}` is not an array"))?;
            let n = a.len();
            let v = a
                .get_mut(*i)
                .ok_or_else(|| format!("`{name}` has {n} elements; index {i} is out of range"))?;
            replace(v);
        }
        (None, None) => {
            table.insert(name, Item::Value(new()));
        }
        (None, Some(_)) => {
            return Err(format!(
                "`{name}` is not in the scenario: give the whole array in the file"
            ));
        }
    }
    Ok(())
}

/// A scenario ready to sweep: its text, the parsed base bundle and the checked `--vary` list.
#[derive(Debug, Clone)]
pub struct Prepared {
    pub path: PathBuf,
    pub src: String,
    pub base: ScenarioBundle,
    pub vary: Vec<Vary>,
    /// Which varied keys are integers in the scenario's types (drawn as whole numbers).
    pub integer: Vec<bool>,
    /// A gain file that replaces the scenario's own in every run (`dp sweep --gains`).
    pub gains: Option<(PathBuf, dp_config::gains::Gains)>,
}

/// Is `key` an integer in the scenario's types (defaults included)?
fn is_integer(scenario: &dp_config::Scenario, key: &str) -> bool {
    let Ok(mut v) = serde_json::to_value(scenario) else {
        return false;
    };
    let Ok(segs) = segments(key) else {
        return false;
    };
    for (name, index) in segs {
        let Some(next) = v.get(name) else {
            return false;
        };
        v = match index {
            Some(i) => match next.get(i) {
                Some(x) => x.clone(),
                None => return false,
            },
            None => next.clone(),
        };
    }
    v.is_u64() || v.is_i64()
}

impl Prepared {
    /// Reads the scenario and checks every `--vary` at both ends of its range.
    pub fn new(path: &Path, vary: Vec<Vary>) -> Result<Self, String> {
        let src =
            std::fs::read_to_string(path).map_err(|e| format!("{}: cannot read the file: {e}", path.display()))?;
        let base = ScenarioBundle::from_source(path, &src).map_err(|e| e.to_string())?;
        let mut seen = std::collections::BTreeSet::new();
        for v in &vary {
            if !seen.insert(v.key.clone()) {
                return Err(format!("--vary `{}`: key `{}` is varied twice", v.spec(), v.key));
            }
        }
        let integer = vary.iter().map(|v| is_integer(&base.scenario, &v.key)).collect();
        let p = Self {
            path: path.to_path_buf(),
            src,
            base,
            vary,
            integer,
            gains: None,
        };
        let ends: Vec<[f64; 2]> = p
            .vary
            .iter()
            .zip(&p.integer)
            .map(|(v, int)| {
                if *int {
                    [v.lo.ceil(), v.hi.floor().max(v.lo.ceil())]
                } else {
                    [v.lo, v.hi]
                }
            })
            .collect();
        for i in 0..ends.len() {
            for end in ends[i] {
                let mut values: Vec<f64> = ends.iter().map(|e| e[0]).collect();
                values[i] = end;
                p.bundle_with(&values)?;
            }
        }
        Ok(p)
    }

    /// Every run uses the gain file at `path` instead of the scenario's own.
    pub fn with_gains(mut self, path: &Path) -> Result<Self, String> {
        let g = ScenarioBundle::load_gains(path).map_err(|e| e.to_string())?;
        self.base.gains = g.clone();
        self.base.gains_path = path.to_path_buf();
        self.gains = Some((path.to_path_buf(), g));
        Ok(self)
    }

    /// The bundle with the varied keys set to `values` (in `--vary` order).
    pub fn bundle_with(&self, values: &[f64]) -> Result<ScenarioBundle, String> {
        let mut b = self.bundle_varied(values)?;
        if let Some((path, g)) = &self.gains {
            b.gains = g.clone();
            b.gains_path = path.clone();
        }
        Ok(b)
    }

    fn bundle_varied(&self, values: &[f64]) -> Result<ScenarioBundle, String> {
        if self.vary.is_empty() {
            return Ok(self.base.clone());
        }
        let mut doc: DocumentMut = self.src.parse().map_err(|e| format!("{}: {e}", self.path.display()))?;
        for ((v, x), int) in self.vary.iter().zip(values).zip(&self.integer) {
            set_value(&mut doc, &v.key, *x, *int)
                .map_err(|e| format!("--vary `{}`: key `{}`: {e}", v.spec(), v.key))?;
        }
        let text = doc.to_string();
        ScenarioBundle::from_source(&self.path, &text).map_err(|e| {
            let keys: Vec<String> = self
                .vary
                .iter()
                .zip(values)
                .map(|(v, x)| format!("key `{}` = {x}", v.key))
                .collect();
            format!("--vary with {}: {e}", keys.join(", "))
        })
    }

    /// The varied values of the run with `seed`: uniform in [lo, hi], or uniform over the whole
    /// numbers in it for an integer key.
    pub fn values(&self, seed: u64) -> Vec<f64> {
        self.vary
            .iter()
            .zip(&self.integer)
            .enumerate()
            .map(|(i, (v, int))| {
                let u = draw(seed, i);
                if *int {
                    let (lo, hi) = (v.lo.ceil(), v.hi.floor().max(v.lo.ceil()));
                    (lo + (u * (hi - lo + 1.0)).floor()).min(hi)
                } else {
                    v.lo + u * (v.hi - v.lo)
                }
            })
            .collect()
    }
}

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

/// One run of a sweep.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepRun {
    pub seed: u64,
    /// The varied keys' values of this run.
    pub values: BTreeMap<String, f64>,
    pub metrics: Metrics,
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

/// The wall clock of a sweep: not deterministic.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepClock {
    pub seconds: f64,
    pub jobs: usize,
    pub cpus: usize,
    pub machine: String,
}

/// A whole sweep of one scenario.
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
    pub wall_clock: SweepClock,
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
pub fn metric_values(m: &Metrics) -> BTreeMap<String, f64> {
    let mut out = BTreeMap::new();
    if let Ok(v) = serde_json::to_value(m.evaluation) {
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

/// Runs `seeds` of the prepared scenario on `jobs` threads (each thread takes the next seed).
pub fn sweep(
    p: &Prepared,
    data: &VesselData,
    seeds: &[u64],
    duration: Option<f64>,
    jobs: usize,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<SweepResult, String> {
    if seeds.is_empty() {
        return Err("a sweep needs at least one seed".into());
    }
    let start = Instant::now();
    let jobs = jobs.clamp(1, seeds.len());
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let one = |k: usize| -> Result<SweepRun, String> {
        let seed = seeds[k];
        let values = p.values(seed);
        let bundle = p.bundle_with(&values)?;
        let metrics = run_seed(&bundle, data, seed, duration).map_err(|e| format!("seed {seed}: {e}"))?;
        Ok(SweepRun {
            seed,
            values: p.vary.iter().map(|v| v.key.clone()).zip(values).collect(),
            metrics,
        })
    };
    let mut results: Vec<(usize, Result<SweepRun, String>)> = std::thread::scope(|scope| {
        let workers: Vec<_> = (0..jobs)
            .map(|_| {
                scope.spawn(|| {
                    let mut mine = Vec::new();
                    loop {
                        let k = next.fetch_add(1, Ordering::Relaxed);
                        if k >= seeds.len() {
                            break;
                        }
                        mine.push((k, one(k)));
                        progress(done.fetch_add(1, Ordering::Relaxed) + 1, seeds.len());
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
    let runs: Vec<SweepRun> = results.into_iter().map(|r| r.1).collect::<Result<_, _>>()?;
    let complete: Vec<&SweepRun> = runs.iter().filter(|r| r.metrics.complete).collect();
    let mut columns: BTreeMap<String, Vec<(u64, f64)>> = BTreeMap::new();
    for r in &complete {
        for (k, v) in metric_values(&r.metrics) {
            columns.entry(k).or_default().push((r.seed, v));
        }
    }
    let stats = columns
        .into_iter()
        .filter_map(|(k, v)| aggregate(&v).map(|a| (k, a)))
        .collect();
    let (machine, cpus) = machine();
    Ok(SweepResult {
        scenario: p.base.scenario.name.clone(),
        scenario_file: p.path.display().to_string(),
        duration_s: duration.unwrap_or(p.base.scenario.duration_s),
        seeds: seeds.to_vec(),
        vary: p.vary.clone(),
        incomplete: runs.iter().filter(|r| !r.metrics.complete).map(|r| r.seed).collect(),
        stats,
        runs,
        wall_clock: SweepClock {
            seconds: start.elapsed().as_secs_f64(),
            jobs,
            cpus,
            machine,
        },
    })
}

/// "mean ± std" and the worst value in units of 10^exponent, four decimals.
fn in_row(a: &Aggregate, exponent: i32) -> (String, String) {
    let f = |v: f64| {
        let s = format!("{:.4}", v / 10f64.powi(exponent));
        if s.trim_start_matches('-').chars().all(|c| c == '0' || c == '.') {
            "0.0000".to_string()
        } else {
            s
        }
    };
    (format!("{} ± {}", f(a.mean), f(a.std)), f(a.worst))
}

fn paper_row(rows: &[PaperRow], scenario: &str) -> Option<PaperRow> {
    rows.iter().find(|p| p.scenario == scenario).copied()
}

/// The exponent of the paper's row for the scenario, or a fitting one for other scenarios.
fn exponent_for(rows: &[PaperRow], scenario: &str, default: i32) -> i32 {
    paper_row(rows, scenario).map_or(default, |p| p.exponent)
}

const POSITION_KEYS: [&str; 3] = ["position.x", "position.y", "position.psi"];
const CRANE_KEYS: [&str; 3] = ["crane.fx", "crane.fy", "crane.mz"];

/// Table I or II of a set of sweeps: per scenario, mean ± std, worst and the paper's value of
/// each signed mean, in the paper's row multiplier.
fn paper_table(r: &mut String, title: &str, cols: [&str; 3], keys: [&str; 3], rows: &[PaperRow], all: &[&SweepResult]) {
    let default = if keys[0].starts_with("crane") { 4 } else { -3 };
    let _ = writeln!(r, "### {title}\n");
    let _ = write!(r, "| Case | n |");
    for c in cols {
        let _ = write!(r, " {c} mean ± std | worst | paper |");
    }
    let _ = writeln!(r, "\n|---|---:|{}", "---:|---:|---:|".repeat(3));
    for s in all {
        let paper = paper_row(rows, &s.scenario);
        let e = exponent_for(rows, &s.scenario, default);
        let case = paper.map_or(format!("`{}`", s.scenario), |p| p.case.to_string());
        let n = s.stats.get(&format!("{}.signed_mean", keys[0])).map_or(0, |a| a.n);
        let _ = write!(r, "| {case} ({}) | {n} |", times_ten(e));
        for (k, key) in keys.iter().enumerate() {
            match s.stats.get(&format!("{key}.signed_mean")) {
                Some(a) => {
                    let (ms, w) = in_row(a, e);
                    let _ = write!(r, " {ms} | {w} |");
                }
                None => {
                    let _ = write!(r, " {MISSING} | {MISSING} |");
                }
            }
            let _ = write!(
                r,
                " {} |",
                paper.map_or(MISSING.to_string(), |p| format!("{:.4}", p.values[k]))
            );
        }
        r.push('\n');
    }
    r.push('\n');
}

/// Issue 13's agreement of one cell with the paper: the first seed's value has the paper's sign
/// and lies within 3× of it, or the paper's value lies within the seeds' mean ± 2 standard
/// deviations.
pub fn agrees_with_paper(first: f64, a: &Aggregate, paper: f64) -> bool {
    let close = first * paper > 0.0 && first.abs() <= 3.0 * paper.abs() && first.abs() >= paper.abs() / 3.0;
    close || (paper - a.mean).abs() <= 2.0 * a.std
}

/// Tables I and II as ratio (first seed / paper) and agreement per cell, with the count.
fn agreement_table(r: &mut String, all: &[&SweepResult]) {
    let _ = writeln!(
        r,
        "### Agreement with the paper

         Each cell: the first seed's ē divided by the paper's, ✓ if it agrees (the first seed's value has the          paper's sign and lies within 3× of it, or the paper's value lies within the seeds' mean ± 2 std).
"
    );
    let _ = writeln!(r, "| Case | ē_x | ē_y | ē_ψ | ē_fx | ē_fy | ē_fψ |");
    let _ = writeln!(r, "|---|---:|---:|---:|---:|---:|---:|");
    let (mut agree, mut cells) = (0, 0);
    for s in all {
        let (Some(p1), Some(p2)) = (
            paper_row(&PAPER_TABLE_I, &s.scenario),
            paper_row(&PAPER_TABLE_II, &s.scenario),
        ) else {
            continue;
        };
        let Some(run) = s.runs.iter().find(|r| r.metrics.complete) else {
            continue;
        };
        let mut first = BTreeMap::new();
        if let Ok(v) = serde_json::to_value(&run.metrics) {
            flatten(&v, "", &mut first);
        }
        let _ = write!(r, "| {} (seed {}) |", p1.case, run.seed);
        for (keys, paper) in [(POSITION_KEYS, p1.si()), (CRANE_KEYS, p2.si())] {
            for (k, key) in keys.iter().enumerate() {
                let name = format!("{key}.signed_mean");
                match (first.get(&name), s.stats.get(&name)) {
                    (Some(&v), Some(a)) => {
                        let ok = agrees_with_paper(v, a, paper[k]);
                        cells += 1;
                        agree += usize::from(ok);
                        let _ = write!(r, " {:.3}× {} |", v / paper[k], if ok { "✓" } else { "✗" });
                    }
                    _ => {
                        let _ = write!(r, " {MISSING} |");
                    }
                }
            }
        }
        r.push('\n');
    }
    let _ = writeln!(r, "\n**{agree} of {cells} cells agree.**\n");
}

fn mean_std(a: Option<&Aggregate>) -> String {
    a.map_or(MISSING.to_string(), |a| format!("{} ± {}", sci(a.mean), sci(a.std)))
}

/// RMSE (mean ± std over the seeds) of position and crane load per scenario.
fn rmse_table(r: &mut String, all: &[&SweepResult]) {
    let _ = writeln!(r, "### RMSE (mean ± std over the seeds)\n");
    let _ = writeln!(
        r,
        "| Case | N [m] | E [m] | ψ [rad] | surge [N] | sway [N] | yaw [N m] | worst N [m] | worst surge [N] |"
    );
    let _ = writeln!(r, "|---|---:|---:|---:|---:|---:|---:|---:|---:|");
    for s in all {
        let _ = write!(r, "| `{}` |", s.scenario);
        for key in POSITION_KEYS.iter().chain(&CRANE_KEYS) {
            let _ = write!(r, " {} |", mean_std(s.stats.get(&format!("{key}.rmse"))));
        }
        for key in ["position.x.rmse", "crane.fx.rmse"] {
            let _ = write!(
                r,
                " {} |",
                s.stats.get(key).map_or(MISSING.to_string(), |a| format!(
                    "{} (seed {})",
                    sci(a.worst),
                    a.worst_seed
                ))
            );
        }
        r.push('\n');
    }
    r.push('\n');
}

fn header(r: &mut String, s: &SweepResult) {
    let first = s.seeds.first().copied().unwrap_or(0);
    let last = s.seeds.last().copied().unwrap_or(0);
    let _ = writeln!(r, "| | |\n|---|---|");
    let _ = writeln!(r, "| Scenario file | `{}` |", s.scenario_file);
    let _ = writeln!(r, "| Seeds | {} ({first}–{last}) |", s.seeds.len());
    let _ = writeln!(r, "| Simulated time per run | {:.1} s |", s.duration_s);
    if s.vary.is_empty() {
        let _ = writeln!(r, "| Varied | nothing (seeds only) |");
    } else {
        let v: Vec<String> = s
            .vary
            .iter()
            .map(|v| format!("`{}` ∈ [{}, {}]", v.key, v.lo, v.hi))
            .collect();
        let _ = writeln!(r, "| Varied (uniform per run) | {} |", v.join(", "));
    }
    let inc = if s.incomplete.is_empty() {
        "none".to_string()
    } else {
        s.incomplete.iter().map(u64::to_string).collect::<Vec<_>>().join(", ")
    };
    let _ = writeln!(r, "| Incomplete runs (left out) | {inc} |");
    let w = &s.wall_clock;
    let _ = writeln!(
        r,
        "| Wall time | {:.1} s on {} job(s); {} |\n",
        w.seconds, w.jobs, w.machine
    );
}

/// The Markdown report of one scenario's sweep: Tables I/II quantities, RMSEs, every metric,
/// and the runs.
pub fn markdown(s: &SweepResult, plot: Option<&str>) -> String {
    let mut r = String::new();
    let _ = writeln!(r, "# Sweep `{}`: {} seeds\n", s.scenario, s.seeds.len());
    header(&mut r, s);
    let _ = writeln!(
        r,
        "ē is eq. 67, the signed mean (1/t_end)∫(estimate − truth) dt. Mean ± sample standard deviation over \
         the seeds; worst = the value of largest magnitude. Tables I and II in the paper's row multiplier.\n"
    );
    paper_table(
        &mut r,
        "Table I quantities: ē of the position",
        ["ē_x [m]", "ē_y [m]", "ē_ψ [rad]"],
        POSITION_KEYS,
        &PAPER_TABLE_I,
        &[s],
    );
    paper_table(
        &mut r,
        "Table II quantities: ē of the crane load",
        ["ē_fx [N]", "ē_fy [N]", "ē_fψ [N m]"],
        CRANE_KEYS,
        &PAPER_TABLE_II,
        &[s],
    );
    rmse_table(&mut r, &[s]);
    if let Some(p) = plot {
        let _ = writeln!(r, "![spread over the seeds]({p})\n");
    }
    let _ = writeln!(r, "### Every metric of metrics.json\n");
    let _ = writeln!(r, "| metric | n | mean | std | worst | worst seed | min | max |");
    let _ = writeln!(r, "|---|---:|---:|---:|---:|---:|---:|---:|");
    for (k, a) in &s.stats {
        let _ = writeln!(
            r,
            "| `{k}` | {} | {} | {} | {} | {} | {} | {} |",
            a.n,
            sci(a.mean),
            sci(a.std),
            sci(a.worst),
            a.worst_seed,
            sci(a.min),
            sci(a.max)
        );
    }
    let _ = writeln!(r, "\n### Runs\n");
    let _ = write!(r, "| seed |");
    for v in &s.vary {
        let _ = write!(r, " `{}` |", v.key);
    }
    let _ = writeln!(
        r,
        " ē_x [m] | ē_y [m] | ē_ψ [rad] | ē_fx [N] | ē_fy [N] | ē_mz [N m] | RMSE N [m] | RMSE surge [N] | status |"
    );
    let _ = writeln!(r, "|---:|{}{}---|", "---:|".repeat(s.vary.len()), "---:|".repeat(8));
    for run in &s.runs {
        let m = metric_values(&run.metrics);
        let _ = write!(r, "| {} |", run.seed);
        for v in &s.vary {
            let _ = write!(
                r,
                " {} |",
                run.values.get(&v.key).map_or(MISSING.to_string(), |x| sci(*x))
            );
        }
        for key in POSITION_KEYS.iter().chain(&CRANE_KEYS) {
            let _ = write!(
                r,
                " {} |",
                m.get(&format!("{key}.signed_mean"))
                    .map_or(MISSING.to_string(), |x| sci(*x))
            );
        }
        for key in ["position.x.rmse", "crane.fx.rmse"] {
            let _ = write!(r, " {} |", m.get(key).map_or(MISSING.to_string(), |x| sci(*x)));
        }
        let status = match (&run.metrics.error, run.metrics.complete) {
            (None, true) => "complete".to_string(),
            (None, false) => "incomplete".to_string(),
            (Some(e), _) => format!("error: {}", e.replace('|', "\\|")),
        };
        let _ = writeln!(r, " {status} |");
    }
    r
}

/// The combined tables of several sweeps (docs/sweep.md).
pub fn summary_markdown(all: &[&SweepResult], plot: Option<&str>) -> String {
    let mut r = String::new();
    let _ = writeln!(r, "# Monte Carlo over {} scenario(s)\n", all.len());
    let _ = writeln!(
        r,
        "| Scenario | seeds | s per run | varied | incomplete | wall time [s] |"
    );
    let _ = writeln!(r, "|---|---:|---:|---|---|---:|");
    for s in all {
        let varied = if s.vary.is_empty() {
            "—".to_string()
        } else {
            s.vary
                .iter()
                .map(|v| format!("`{}`", v.spec()))
                .collect::<Vec<_>>()
                .join(", ")
        };
        let _ = writeln!(
            r,
            "| `{}` | {} ({}–{}) | {:.0} | {varied} | {} | {:.1} |",
            s.scenario,
            s.seeds.len(),
            s.seeds.first().unwrap_or(&0),
            s.seeds.last().unwrap_or(&0),
            s.duration_s,
            s.incomplete.len(),
            s.wall_clock.seconds
        );
    }
    if let Some(s) = all.first() {
        let _ = writeln!(
            r,
            "\nMachine: {}; {} job(s).\n",
            s.wall_clock.machine, s.wall_clock.jobs
        );
    }
    let _ = writeln!(
        r,
        "ē is eq. 67, the signed mean (1/t_end)∫(estimate − truth) dt. Each cell: mean ± sample standard \
         deviation over the seeds, then the worst (largest magnitude) value, then the paper's value, all in the \
         row's multiplier (units m, m, rad and N, N, N m).\n"
    );
    paper_table(
        &mut r,
        "Table I quantities: ē of the position",
        ["ē_x", "ē_y", "ē_ψ"],
        POSITION_KEYS,
        &PAPER_TABLE_I,
        all,
    );
    paper_table(
        &mut r,
        "Table II quantities: ē of the crane load",
        ["ē_fx", "ē_fy", "ē_fψ"],
        CRANE_KEYS,
        &PAPER_TABLE_II,
        all,
    );
    agreement_table(&mut r, all);
    rmse_table(&mut r, all);
    if let Some(p) = plot {
        let _ = writeln!(r, "![spread over the seeds]({p})\n");
    }
    r
}

/// Paper scenarios first (in the paper's order), then the others by name.
pub fn sort_paper_order(all: &mut [SweepResult]) {
    all.sort_by_key(|s| {
        (
            PAPER_TABLE_I
                .iter()
                .position(|p| p.scenario == s.scenario)
                .unwrap_or(usize::MAX),
            s.scenario.clone(),
        )
    });
}

const FONT: &str = "sans-serif";
const POINT_C: RGBColor = RGBColor(31, 119, 180);
const BAND_C: RGBColor = RGBColor(160, 200, 235);
const MEAN_C: RGBColor = RGBColor(20, 20, 20);
const PAPER_C: RGBColor = RGBColor(214, 39, 40);

/// One panel of the spread figure: a metric of every sweep.
struct SpreadPanel {
    title: String,
    /// Per sweep: the values (in the panel's unit) and the paper's value, if any.
    cats: Vec<(String, Vec<f64>, Option<f64>)>,
}

fn spread_panels(all: &[&SweepResult]) -> Vec<SpreadPanel> {
    let dofs = [
        ("position.x", "N", "m", 1.0, 0usize, true),
        ("position.y", "E", "m", 1.0, 1, true),
        ("position.psi", "ψ", "rad", 1.0, 2, true),
        ("crane.fx", "surge", "kN", 1e-3, 0, false),
        ("crane.fy", "sway", "kN", 1e-3, 1, false),
        ("crane.mz", "yaw", "kN m", 1e-3, 2, false),
    ];
    let mut panels = Vec::new();
    for measure in ["signed_mean", "rmse"] {
        for (key, name, unit, scale, k, pos) in dofs {
            let cats = all
                .iter()
                .map(|s| {
                    let vals: Vec<f64> = s
                        .runs
                        .iter()
                        .filter(|r| r.metrics.complete)
                        .filter_map(|r| {
                            metric_values(&r.metrics)
                                .get(&format!("{key}.{measure}"))
                                .map(|v| v * scale)
                        })
                        .collect();
                    let rows: &[PaperRow] = if pos { &PAPER_TABLE_I } else { &PAPER_TABLE_II };
                    let paper = (measure == "signed_mean")
                        .then(|| paper_row(rows, &s.scenario).map(|p| p.si()[k] * scale))
                        .flatten();
                    (s.scenario.clone(), vals, paper)
                })
                .collect();
            let what = if measure == "rmse" { "RMSE" } else { "ē (eq. 67)" };
            panels.push(SpreadPanel {
                title: format!("{what} {name} [{unit}]"),
                cats,
            });
        }
    }
    panels
}

fn draw_spread<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    title: &str,
    panels: &[SpreadPanel],
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    root.fill(&WHITE)?;
    let (head, body) = root.split_vertically(62);
    head.draw(&Text::new(title.to_string(), (16, 6), (FONT, 24)))?;
    head.draw(&Text::new(
        "dots: runs (one per seed) · black bar: mean · blue band: mean ± 1 std · grey line: range · red: the paper's value",
        (16, 36),
        (FONT, 16),
    ))?;
    let areas = body.split_evenly((4, 3));
    for (area, p) in areas.iter().zip(panels) {
        let n = p.cats.len().max(1);
        let all: Vec<f64> = p
            .cats
            .iter()
            .flat_map(|c| c.1.iter().copied().chain(c.2))
            .filter(|v| v.is_finite())
            .collect();
        let (mut lo, mut hi) = all
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(*v), b.max(*v)));
        if !lo.is_finite() {
            (lo, hi) = (-1.0, 1.0);
        }
        if p.title.starts_with("ē") {
            lo = lo.min(0.0);
            hi = hi.max(0.0);
        }
        let span = (hi - lo).max(1e-12 * lo.abs().max(hi.abs())).max(1e-300);
        let y = (lo - 0.08 * span)..(hi + 0.08 * span);
        let names: Vec<String> = p.cats.iter().map(|c| c.0.clone()).collect();
        let xfmt = move |v: &f64| {
            let i = v.round();
            if (v - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < names.len() {
                names[i as usize].replace('_', " ")
            } else {
                String::new()
            }
        };
        let yspan = y.end - y.start;
        let ymag = y.start.abs().max(y.end.abs());
        let yfmt = move |v: &f64| {
            let step = yspan / 6.0;
            if v.abs() < 1e-9 * ymag {
                "0".to_string()
            } else if !(1e-2..1e5).contains(&ymag) {
                // Scientific with the mantissa's decimals fitted to the tick step.
                let e = ymag.log10().floor() as i32;
                let d = (e - step.log10().floor() as i32).clamp(0, 4) as usize;
                format!("{:.d$}e{e}", v / 10f64.powi(e))
            } else {
                let d = (-step.log10().floor()).clamp(0.0, 6.0) as usize;
                format!("{v:.d$}")
            }
        };
        let mut chart = ChartBuilder::on(area)
            .caption(&p.title, (FONT, 17))
            .margin(8)
            .x_label_area_size(if n > 1 { 40 } else { 24 })
            .y_label_area_size(78)
            .build_cartesian_2d(-0.5..(n as f64 - 0.5), y)?;
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(2 * n + 1)
            .y_labels(6)
            .x_label_formatter(&xfmt)
            .y_label_formatter(&yfmt)
            .label_style((FONT, if n > 4 { 11 } else { 13 }))
            .light_line_style(WHITE)
            .bold_line_style(RGBColor(220, 220, 220))
            .draw()?;
        for (c, (_, vals, paper)) in p.cats.iter().enumerate() {
            let x = c as f64;
            if let Some(a) = aggregate(&vals.iter().map(|v| (0, *v)).collect::<Vec<_>>()) {
                chart.draw_series(std::iter::once(Rectangle::new(
                    [(x - 0.32, a.mean - a.std), (x + 0.32, a.mean + a.std)],
                    BAND_C.mix(0.55).filled(),
                )))?;
                chart.draw_series(std::iter::once(PathElement::new(
                    vec![(x - 0.36, a.mean), (x + 0.36, a.mean)],
                    MEAN_C.stroke_width(2),
                )))?;
                chart.draw_series(std::iter::once(PathElement::new(
                    vec![(x, a.min), (x, a.max)],
                    MEAN_C.mix(0.5).stroke_width(1),
                )))?;
            }
            let m = vals.len();
            chart.draw_series(vals.iter().enumerate().map(|(i, v)| {
                let dx = if m > 1 {
                    -0.28 + 0.56 * i as f64 / (m - 1) as f64
                } else {
                    0.0
                };
                Circle::new((x + dx, *v), 3, POINT_C.mix(0.8).filled())
            }))?;
            if let Some(pv) = paper {
                chart.draw_series(std::iter::once(PathElement::new(
                    vec![(x - 0.42, *pv), (x + 0.42, *pv)],
                    PAPER_C.stroke_width(2),
                )))?;
                chart.draw_series(std::iter::once(Cross::new((x + 0.42, *pv), 5, PAPER_C.stroke_width(2))))?;
            }
        }
    }
    root.present()
}

/// Writes `<dir>/<stem>.png` and `.svg`: per-seed points, mean ± std band and range of the
/// signed means and RMSEs of position and crane load, one column per sweep, the paper's value
/// in red on the signed means.
pub fn write_spread_plot(all: &[&SweepResult], title: &str, dir: &Path, stem: &str) -> Result<Vec<PathBuf>, String> {
    crate::plots::ensure_font()?;
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let panels = spread_panels(all);
    let width = (1500 + 120 * all.len().saturating_sub(3)) as u32;
    let size = (width.min(2400), 1500);
    let png = dir.join(format!("{stem}.png"));
    draw_spread(&BitMapBackend::new(&png, size).into_drawing_area(), title, &panels)
        .map_err(|e| format!("{}: {e}", png.display()))?;
    let svg = dir.join(format!("{stem}.svg"));
    draw_spread(&SVGBackend::new(&svg, size).into_drawing_area(), title, &panels)
        .map_err(|e| format!("{}: {e}", svg.display()))?;
    Ok(vec![png, svg])
}

/// Writes a sweep's files into `dir`: `sweep.md`, `sweep.json`, `runs/seed_<S>/metrics.json`
/// and (with `plots`) `sweep.png`/`.svg`.
pub fn write_outputs(s: &SweepResult, dir: &Path, plots: bool) -> Result<(), String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    for run in &s.runs {
        let d = dir.join("runs").join(format!("seed_{}", run.seed));
        std::fs::create_dir_all(&d).map_err(|e| format!("{}: {e}", d.display()))?;
        let text = serde_json::to_string_pretty(&run.metrics).map_err(|e| e.to_string())? + "\n";
        crate::run::write_atomic(&d.join("metrics.json"), &text)?;
    }
    let plot = if plots {
        write_spread_plot(
            &[s],
            &format!("{}: spread over {} seeds", s.scenario, s.seeds.len()),
            dir,
            "sweep",
        )?;
        Some("sweep.png")
    } else {
        None
    };
    crate::run::write_atomic(&dir.join("sweep.md"), &markdown(s, plot))?;
    let json = serde_json::to_string_pretty(s).map_err(|e| e.to_string())? + "\n";
    crate::run::write_atomic(&dir.join("sweep.json"), &json)
}
