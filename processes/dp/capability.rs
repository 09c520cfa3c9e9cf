//! `dp capability`: DP capability of a scenario's lift — the Level 1 static answer and the
//! time-domain bisection on wind speed per direction, intact and after each single failure;
//! `--shard I/N` runs one part and `dp capability merge` joins the parts (docs/capability.md).

use anyhow::{Result, anyhow, bail};
use dp_config::ScenarioBundle;
use dp_config::data::DataDir;
use dp_model::plant::VesselData;
use dp_sim::capability::{
    CellResult, Criteria, EnvTable, Progress, ProgressLog, StaticResult, Study, StudySpec, Timeline, Watch, cases,
    merge, read_partials, write_outputs, write_partial,
};
use dp_sim::sweep::Shard;
use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::path::PathBuf;

#[derive(clap::Args)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct Args {
    #[command(subcommand)]
    command: Option<Sub>,
    /// Scenario file (TOML) or built-in name: the vessel, the lift (crane.max_load_t, held at
    /// full load), the DP and the observer. Its environment is replaced by the study's.
    #[arg(required = true)]
    scenario: Option<PathBuf>,
    /// Directions relative to the heading (deg, comma-separated; 0 = from ahead, 90 = from
    /// starboard). Default: every --step degrees from 0.
    #[arg(long, value_delimiter = ',', num_args = 0..)]
    directions: Option<Vec<f64>>,
    /// Spacing of the default directions (deg).
    #[arg(long, default_value_t = 15.0)]
    step: f64,
    /// Seeds per wind speed (all must hold).
    #[arg(long, default_value_t = 3)]
    seeds: u64,
    /// First seed (default: the scenario's).
    #[arg(long)]
    first_seed: Option<u64>,
    /// Bisection tolerance on the wind speed (m/s).
    #[arg(long, default_value_t = 0.25)]
    tolerance: f64,
    /// A site table (CSV: wind_m_s,hs_m,tp_s,current_m_s per line, increasing wind) instead of
    /// DNV-ST-0111 Level 1.
    #[arg(long, value_name = "FILE")]
    site_table: Option<PathBuf>,
    /// Failure cases: unit names (repeatable). Default: one per unit of the vessel.
    #[arg(long = "failure", value_name = "UNIT")]
    failures: Vec<String>,
    /// Thrust allocation: `vessel` (the vessel file's B_TA, the paper's eq. 53) or `min-norm`
    /// (the minimum-norm right inverse of the configuration matrix).
    #[arg(long, default_value = "vessel", value_parser = ["vessel", "min-norm"])]
    allocation: String,
    /// Only the intact case (no failures).
    #[arg(long, conflicts_with = "failures")]
    intact_only: bool,
    /// Footprint radius (m).
    #[arg(long, default_value_t = Criteria::default().footprint_m)]
    footprint_m: f64,
    /// Heading deviation (deg).
    #[arg(long, default_value_t = Criteria::default().heading_deg)]
    heading_deg: f64,
    /// Mean thrust utilisation of any unit (fraction of its bollard thrust).
    #[arg(long, default_value_t = Criteria::default().utilisation_mean)]
    utilisation_mean: f64,
    /// Peak thrust demand of any working unit (fraction of its bollard thrust).
    #[arg(long, default_value_t = Criteria::default().utilisation_peak)]
    utilisation_peak: f64,
    /// Crane force estimate error bound (kN).
    #[arg(long, default_value_t = Criteria::default().crane_error_kn)]
    crane_error_kn: f64,
    /// Run length (s).
    #[arg(long, default_value_t = Timeline::default().duration_s)]
    duration: f64,
    /// Criteria apply from this time (s).
    #[arg(long, default_value_t = Timeline::default().settle_s)]
    settle: f64,
    /// Load hoisted over 0..RAMP s.
    #[arg(long, default_value_t = Timeline::default().ramp_s)]
    ramp: f64,
    /// Failure time (s).
    #[arg(long, default_value_t = Timeline::default().failure_at_s)]
    failure_at: f64,
    /// Time from the failure to the re-allocation (s).
    #[arg(long, default_value_t = Timeline::default().detection_delay_s)]
    detection_delay: f64,
    /// Run only part I of N of the (case × direction) cells; join with `dp capability merge`.
    #[arg(long, value_name = "I/N")]
    shard: Option<String>,
    /// Parallel cells (default: the available cores).
    #[arg(long)]
    jobs: Option<usize>,
    /// S-175 data directory instead of the built-in data.
    #[arg(long)]
    data_dir: Option<PathBuf>,
    /// Output directory.
    #[arg(long, default_value = "out/capability")]
    out: PathBuf,
    /// Skip the PNG/SVG polar.
    #[arg(long)]
    no_plots: bool,
    /// Show the polar filling in on the terminal while the study runs (instead of the
    /// progress bar); `q` closes the view, the study goes on.
    #[arg(long)]
    watch: bool,
}

#[derive(clap::Subcommand)]
enum Sub {
    /// Join the partials of a sharded study into the files of the study run whole.
    Merge(MergeArgs),
    /// Show a running study's polar filling in: the progress files of its --out directory
    /// (every shard's, when a job array writes into one directory).
    Watch(WatchArgs),
}

#[derive(clap::Args)]
struct WatchArgs {
    /// The study's output directory.
    #[arg(default_value = "out/capability")]
    dir: PathBuf,
    /// Print the table once as text and exit (no terminal UI).
    #[arg(long)]
    print: bool,
}

#[derive(clap::Args)]
struct MergeArgs {
    /// Directories holding shard-I-of-N.json partials, or partial files.
    #[arg(required = true, value_name = "DIR")]
    partials: Vec<PathBuf>,
    #[arg(long, default_value = "out/capability")]
    out: PathBuf,
    #[arg(long)]
    no_plots: bool,
}

fn progress_bar(total: usize, what: &str) -> ProgressBar {
    if !std::io::stderr().is_terminal() {
        return ProgressBar::hidden();
    }
    let pb = ProgressBar::new(total as u64);
    pb.set_style(
        ProgressStyle::with_template("{prefix} [{bar:40}] {pos}/{len} bisection steps, {elapsed} elapsed, ETA {eta}")
            .expect("valid template")
            .progress_chars("=> "),
    );
    pb.set_prefix(what.to_string());
    pb
}

/// The unsharded command line (capability.md quotes it; part of the study's identity).
fn command_line(a: &Args, spec: &StudySpec) -> String {
    let mut c = format!(
        "dp capability {} --directions {} --seeds {} --tolerance {}",
        a.scenario.as_ref().map_or(String::new(), |p| p.display().to_string()),
        spec.directions_deg
            .iter()
            .map(|d| d.to_string())
            .collect::<Vec<_>>()
            .join(","),
        a.seeds,
        a.tolerance
    );
    if let Some(s) = a.first_seed {
        c.push_str(&format!(" --first-seed {s}"));
    }
    if let Some(t) = &a.site_table {
        c.push_str(&format!(" --site-table {}", t.display()));
    }
    if a.allocation != "vessel" {
        c.push_str(&format!(" --allocation {}", a.allocation));
    }
    if a.intact_only {
        c.push_str(" --intact-only");
    }
    for f in &a.failures {
        c.push_str(&format!(" --failure '{f}'"));
    }
    c
}

/// The progress bar (unless the view is on) and the progress file, told of the same steps.
struct Reporter {
    bar: ProgressBar,
    log: ProgressLog,
}

impl Progress for Reporter {
    fn statics(&self, s: &[StaticResult]) {
        self.log.statics(s);
    }
    fn step(&self) {
        self.bar.inc(1);
    }
    fn trial(&self, cell: usize, wind: f64, held: bool, limited_by: Option<&str>) {
        self.log.trial(cell, wind, held, limited_by);
    }
    fn cell(&self, cell: usize, r: &CellResult) {
        self.log.cell(cell, r);
    }
}

pub fn run(a: Args) -> Result<()> {
    match a.command {
        Some(Sub::Merge(m)) => return run_merge(m),
        Some(Sub::Watch(w)) => return run_watch(w),
        None => {}
    }
    if a.watch && !(std::io::stdout().is_terminal() && std::io::stdin().is_terminal()) {
        bail!("--watch needs a terminal; `dp capability watch DIR --print` prints the table instead");
    }
    let path = dp_config::embedded::resolve_scenario(a.scenario.as_deref())?;
    let mut bundle = ScenarioBundle::load(&path).map_err(|e| anyhow!("{e}"))?;
    if a.allocation == "min-norm" {
        dp_sim::capability::use_minimum_norm_allocation(&mut bundle);
    }
    let dir = DataDir::resolve(a.data_dir.as_deref()).map_err(|e| anyhow!("{e}"))?;
    let data = VesselData::load(&dir, &bundle.vessel).map_err(|e| anyhow!("{e}"))?;
    let directions = match &a.directions {
        Some(d) => d.clone(),
        None => {
            if !(a.step > 0.0 && a.step <= 360.0) {
                bail!("--step: {} deg; valid: > 0 and <= 360", a.step);
            }
            (0..)
                .map(|i| i as f64 * a.step)
                .take_while(|d| *d < 360.0 - 1e-9)
                .collect()
        }
    };
    let first = a.first_seed.unwrap_or(bundle.scenario.seed);
    let env = match &a.site_table {
        Some(p) => EnvTable::read_site(p)?,
        None => EnvTable::dnv_level1(),
    };
    let failures = (!a.failures.is_empty()).then_some(a.failures.as_slice());
    let mut case_list = cases(&bundle, failures);
    if a.intact_only {
        case_list.truncate(1);
    }
    let spec = StudySpec {
        directions_deg: directions,
        seeds: (0..a.seeds).map(|i| first + i).collect(),
        tolerance_m_s: a.tolerance,
        criteria: Criteria {
            footprint_m: a.footprint_m,
            heading_deg: a.heading_deg,
            utilisation_mean: a.utilisation_mean,
            utilisation_peak: a.utilisation_peak,
            crane_error_kn: a.crane_error_kn,
        },
        env,
        cases: case_list,
        timeline: Timeline {
            duration_s: a.duration,
            ramp_s: a.ramp,
            settle_s: a.settle,
            failure_at_s: a.failure_at,
            detection_delay_s: a.detection_delay,
        },
    };
    let command = command_line(&a, &spec);
    let study = Study::new(&bundle, &data, spec, command)?;
    let shard = a
        .shard
        .as_deref()
        .map(Shard::parse)
        .transpose()
        .map_err(|e| anyhow!(e))?;
    let jobs = match a.jobs {
        Some(0) => bail!("--jobs must be at least 1"),
        Some(j) => j,
        None => std::thread::available_parallelism().map_or(1, |n| n.get()),
    };
    let part = shard.unwrap_or(Shard::WHOLE);
    let spec = &study.identity.spec;
    let cells = part.cells(spec.cells()).len();
    let what = shard.map_or("capability".to_string(), |s| format!("shard {s}"));
    let bar = if a.watch {
        ProgressBar::hidden()
    } else {
        progress_bar(cells * spec.max_steps(), &what)
    };
    let reporter = Reporter {
        bar,
        log: ProgressLog::create(&a.out, part, spec)?,
    };
    // The study and its files, on a thread of its own under --watch: the view names the file
    // written once it is there.
    let work = || -> Result<String> {
        let partial = study.run_shard(part, jobs, &reporter);
        reporter.bar.finish_and_clear();
        let logged = reporter.log.finish(partial.as_ref().map_or(0.0, |p| p.wall_clock_s));
        let partial = partial?;
        logged?;
        let written = if shard.is_some() {
            write_partial(&partial, &a.out)?
        } else {
            let result = merge(vec![(String::new(), partial.clone())])?;
            write_outputs(&result, &a.out, a.no_plots)?;
            a.out.join("capability.md")
        };
        let summary = write_timing(&a.out, shard, jobs, cells, &partial)?;
        Ok(format!("{what}: {summary} -> {}", written.display()))
    };
    let line = if a.watch { watch_beside(&a.out, work)? } else { work() };
    eprintln!("{}", line?);
    Ok(())
}

/// timing.json (timing-shard-I-of-N.json): cells, runs, simulated hours, wall clock and the
/// real-time factor; returns them as a sentence.
fn write_timing(
    out: &std::path::Path,
    shard: Option<Shard>,
    jobs: usize,
    cells: usize,
    partial: &dp_sim::capability::Partial,
) -> Result<String> {
    let runs: usize = partial.cells.iter().map(|(_, c)| c.runs.len()).sum();
    let simulated: f64 = partial
        .cells
        .iter()
        .flat_map(|(_, c)| c.runs.iter().map(|r| r.simulated_s))
        .sum();
    let seconds = partial.wall_clock_s;
    let factor = if seconds > 0.0 { simulated / seconds } else { 0.0 };
    let part = shard.unwrap_or(Shard::WHOLE);
    let timing = serde_json::json!({
        "shard": part.to_string(),
        "cells": cells,
        "runs": runs,
        "simulated_h": simulated / 3600.0,
        "wall_clock_s": seconds,
        "realtime_factor": factor,
        "jobs": jobs,
    });
    let timing_file = out.join(match shard {
        Some(s) => format!("timing-{}", s.file_name()),
        None => "timing.json".into(),
    });
    std::fs::write(&timing_file, serde_json::to_string_pretty(&timing)? + "\n")?;
    Ok(format!(
        "{cells} cell(s), {runs} runs, {:.2} simulated h in {seconds:.1} s ({factor:.0}x real time, {jobs} job(s))",
        simulated / 3600.0
    ))
}

/// Runs `study` on a thread of its own and the view on this one; closing the view leaves the
/// study running to its end, Ctrl-C in the view stops the command.
fn watch_beside(dir: &std::path::Path, study: impl FnOnce() -> Result<String> + Send) -> Result<Result<String>> {
    let done = std::sync::Mutex::new(None::<String>);
    std::thread::scope(|s| {
        let h = s.spawn(|| {
            let r = study();
            let said = match &r {
                Ok(line) => format!("study finished: {line}"),
                Err(e) => format!("study failed: {e:#}"),
            };
            *done.lock().unwrap_or_else(|e| e.into_inner()) = Some(said);
            r
        });
        let outcome = || done.lock().unwrap_or_else(|e| e.into_inner()).clone();
        match crate::capability_watch::run(dir, &outcome)? {
            crate::capability_watch::Closed::Interrupt => {
                eprintln!("dp capability: stopped from the view (Ctrl-C); the progress file is kept");
                std::process::exit(130);
            }
            crate::capability_watch::Closed::Quit => {
                if outcome().is_none() {
                    eprintln!("dp capability: view closed; the study goes on ({})", dir.display());
                }
            }
        }
        Ok(h.join().expect("the study thread does not panic"))
    })
}

fn run_watch(w: WatchArgs) -> Result<()> {
    if w.print {
        let view = Watch::read(&w.dir)?;
        print!(
            "{}",
            crate::capability_watch::text(&view, crate::capability_watch::now_unix_s())
        );
        return Ok(());
    }
    if !(std::io::stdout().is_terminal() && std::io::stdin().is_terminal()) {
        bail!("dp capability watch needs a terminal; --print prints the table instead");
    }
    crate::capability_watch::run(&w.dir, &|| None)?;
    Ok(())
}

fn run_merge(m: MergeArgs) -> Result<()> {
    let parts = read_partials(&m.partials)?;
    let n = parts.len();
    let result = merge(parts)?;
    write_outputs(&result, &m.out, m.no_plots)?;
    eprintln!(
        "merged {n} shard(s), {} cells -> {}",
        result.cells.len(),
        m.out.join("capability.md").display()
    );
    Ok(())
}
