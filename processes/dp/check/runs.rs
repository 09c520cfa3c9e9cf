//! The runs of a suite: every (case, seed) in its own folder `<out>/<case>/seed-<N>/`, on a pool
//! of `--jobs` threads. A lockstep case with the project's own roles runs in process (the
//! reference runner, whose bytes lockstep `dp run` gives); a case with `exec` roles or paced
//! goes through the pipeline launcher as `dp run` (this executable), and paced cases run one
//! at a time after the others, so the suite's own load does not make their overruns.

use anyhow::{Result, anyhow};
use dp_config::data::DataDir;
use dp_model::plant::VesselData;
use dp_sim::check::{Case, Mode, RunReport, Suite};
use dp_sim::run::{RunOptions, simulate};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

/// One run: a case's seed and its folder.
struct Unit<'a> {
    case: &'a Case,
    /// The case's vessel data (in-process cases only).
    data: Option<&'a VesselData>,
    seed: u64,
    dir: PathBuf,
}

/// Runs every case of the suite; per case, its runs in seed order.
pub fn run_all(suite: &Suite, out: &Path, jobs: usize, data_dir: Option<&Path>) -> Result<Vec<Vec<RunReport>>> {
    let dir = DataDir::resolve(data_dir).map_err(|e| anyhow!("{e}"))?;
    let data: Vec<Option<VesselData>> = suite
        .cases
        .iter()
        .map(|c| {
            c.in_process()
                .then(|| VesselData::load(&dir, &c.bundle.vessel).map_err(|e| anyhow!("{e}")))
                .transpose()
        })
        .collect::<Result<_>>()?;
    let suite_dir = suite_dir(&suite.path);
    let mut units = Vec::new();
    for (c, d) in suite.cases.iter().zip(&data) {
        for &seed in &c.seeds {
            units.push(Unit {
                case: c,
                data: d.as_ref(),
                seed,
                dir: out.join(&c.name).join(format!("seed-{seed}")),
            });
        }
    }
    let (paced, free): (Vec<&Unit>, Vec<&Unit>) = units.iter().partition(|u| u.case.mode == Mode::Paced);
    let one = |u: &Unit| run_unit(u, data_dir, suite_dir.as_deref());
    let mut done = pool(&free, jobs, &one);
    done.extend(pool(&paced, 1, &one));
    let mut per_case: Vec<Vec<RunReport>> = suite.cases.iter().map(|_| Vec::new()).collect();
    for (unit, report) in done {
        let i = suite
            .cases
            .iter()
            .position(|c| std::ptr::eq(c, unit.case))
            .expect("a unit of the suite");
        per_case[i].push(report);
    }
    for (c, runs) in suite.cases.iter().zip(&mut per_case) {
        runs.sort_by_key(|r| c.seeds.iter().position(|s| *s == r.seed));
    }
    Ok(per_case)
}

/// The suite's folder (absolute) for `{suite_dir}` in exec commands; none for a built-in suite.
fn suite_dir(path: &Path) -> Option<String> {
    if dp_config::embedded::is_builtin_config(path) {
        return None;
    }
    let dir = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::canonicalize(dir).ok().map(|d| d.display().to_string())
}

/// Runs `units` on `jobs` threads (each takes the next unit).
fn pool<'u, 'a>(
    units: &[&'u Unit<'a>],
    jobs: usize,
    one: &(dyn Fn(&Unit) -> RunReport + Sync),
) -> Vec<(&'u Unit<'a>, RunReport)> {
    let next = AtomicUsize::new(0);
    let results = Mutex::new(Vec::new());
    std::thread::scope(|s| {
        for _ in 0..jobs.clamp(1, units.len().max(1)) {
            s.spawn(|| {
                loop {
                    let k = next.fetch_add(1, Ordering::Relaxed);
                    let Some(u) = units.get(k) else { break };
                    let r = one(u);
                    eprintln!(
                        "ran {} seed {} ({}, {:.1} s){}",
                        u.case.name,
                        u.seed,
                        r.runner,
                        r.seconds,
                        r.error.as_ref().map_or(String::new(), |e| format!(": {e}"))
                    );
                    results.lock().expect("results lock").push((*u, r));
                }
            });
        }
    });
    results.into_inner().expect("results lock")
}

fn run_unit(u: &Unit, data_dir: Option<&Path>, suite_dir: Option<&str>) -> RunReport {
    let start = Instant::now();
    // A fresh folder, so a run that fails early leaves no metrics.json of an earlier check.
    let _ = std::fs::remove_dir_all(&u.dir);
    let (runner, error) = match u.data {
        Some(data) => ("in-process", in_process(u, data)),
        None => ("dp run", pipeline(u, data_dir, suite_dir)),
    };
    let metrics = read_metrics(&u.dir.join("metrics.json"));
    let error = match (error, &metrics) {
        (Some(e), _) => Some(e),
        (None, Err(e)) => Some(e.clone()),
        (None, Ok(_)) => None,
    };
    RunReport {
        seed: u.seed,
        dir: u.dir.clone(),
        runner: runner.to_string(),
        seconds: start.elapsed().as_secs_f64(),
        error,
        metrics: metrics.ok(),
    }
}

/// The reference runner into the unit's folder (no plots); the error of a run that stopped.
fn in_process(u: &Unit, data: &VesselData) -> Option<String> {
    let opts = RunOptions {
        out: u.dir.clone(),
        seed: Some(u.seed),
        duration: Some(u.case.duration_s),
        plots: false,
        output: Default::default(),
    };
    simulate(&u.case.bundle, data, &opts, &mut |_, _| {})
        .err()
        .map(|e| e.to_string())
}

/// `dp run` (this executable) with the case's options; the error of a run that failed.
fn pipeline(u: &Unit, data_dir: Option<&Path>, suite_dir: Option<&str>) -> Option<String> {
    let exe = match std::env::current_exe() {
        Ok(e) => e,
        Err(e) => return Some(format!("cannot find the dp executable: {e}")),
    };
    let c = u.case;
    let mut cmd = Command::new(exe);
    cmd.arg("run")
        .arg(&c.scenario)
        .arg("--out")
        .arg(&u.dir)
        .args(["--seed", &u.seed.to_string()])
        .args(["--duration", &c.duration_s.to_string()])
        .args(["--mode", if c.mode == Mode::Paced { "paced" } else { "lockstep" }])
        .args(["--speed", &c.speed.to_string()])
        .arg("--no-plots");
    if let Some(g) = &c.gains {
        cmd.arg("--gains").arg(g);
    }
    if let Some(d) = data_dir {
        cmd.arg("--data-dir").arg(d);
    }
    for (role, command) in &c.exec {
        let command = match suite_dir {
            Some(d) => command.replace("{suite_dir}", d),
            None => command.clone(),
        };
        cmd.arg("--exec").arg(format!("{role}={command}"));
    }
    match cmd.output() {
        Err(e) => Some(format!("cannot start dp run: {e}")),
        Ok(o) if o.status.success() => None,
        Ok(o) => {
            let err = String::from_utf8_lossy(&o.stderr);
            let last = err.lines().rev().find(|l| !l.trim().is_empty()).unwrap_or("").trim();
            Some(format!("dp run failed ({}): {last}", o.status))
        }
    }
}

/// A run's metrics.json, numbers to the bit.
fn read_metrics(path: &Path) -> Result<serde_json::Value, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    dp_sim::sweep::exact_json::parse(&text).map_err(|e| format!("{}: {e}", path.display()))
}
