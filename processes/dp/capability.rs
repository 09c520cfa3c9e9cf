//! `dp capability`: DP capability of a scenario's lift — the Level 1 static answer and the
//! time-domain bisection on wind speed per direction, intact and after each single failure;
//! `--shard I/N` runs one part and `dp capability merge` joins the parts (docs/capability.md).

use anyhow::{Result, anyhow, bail};
use dp_config::ScenarioBundle;
use dp_config::data::DataDir;
use dp_model::plant::VesselData;
use dp_sim::capability::{
    Criteria, EnvTable, Study, StudySpec, Timeline, cases, merge, read_partials, write_outputs, write_partial,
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
}

#[derive(clap::Subcommand)]
enum Sub {
    /// Join the partials of a sharded study into the files of the study run whole.
    Merge(MergeArgs),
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

pub fn run(a: Args) -> Result<()> {
    if let Some(Sub::Merge(m)) = a.command {
        return run_merge(m);
    }
    let path = dp_config::embedded::resolve_scenario(a.scenario.as_deref()).map_err(|e| anyhow!(e))?;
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
    let pb = progress_bar(cells * spec.max_steps(), &what);
    let step = || pb.inc(1);
    let partial = study.run_shard(part, jobs, &step);
    pb.finish_and_clear();
    let partial = partial?;
    let runs: usize = partial.cells.iter().map(|(_, c)| c.runs.len()).sum();
    let simulated: f64 = partial
        .cells
        .iter()
        .flat_map(|(_, c)| c.runs.iter().map(|r| r.simulated_s))
        .sum();
    let seconds = partial.wall_clock_s;
    let written = if shard.is_some() {
        write_partial(&partial, &a.out)?
    } else {
        let result = merge(vec![(String::new(), partial)])?;
        write_outputs(&result, &a.out, a.no_plots)?;
        a.out.join("capability.md")
    };
    let timing = serde_json::json!({
        "shard": part.to_string(),
        "cells": cells,
        "runs": runs,
        "simulated_h": simulated / 3600.0,
        "wall_clock_s": seconds,
        "realtime_factor": if seconds > 0.0 { simulated / seconds } else { 0.0 },
        "jobs": jobs,
    });
    let timing_file = a.out.join(match shard {
        Some(s) => format!("timing-{}", s.file_name()),
        None => "timing.json".into(),
    });
    std::fs::write(&timing_file, serde_json::to_string_pretty(&timing)? + "\n")?;
    eprintln!(
        "{what}: {cells} cell(s), {runs} runs, {:.2} simulated h in {seconds:.1} s ({:.0}x real time, {jobs} job(s)) -> {}",
        simulated / 3600.0,
        if seconds > 0.0 { simulated / seconds } else { 0.0 },
        written.display()
    );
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
