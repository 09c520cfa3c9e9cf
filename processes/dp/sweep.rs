//! `dp sweep`: Monte Carlo over seeds (and varied scenario keys) of one or more scenarios,
//! in process and in parallel; `--shard I/N` runs one part of it and `dp sweep merge` joins the
//! parts into the outputs of the whole (docs/sweep.md).

use anyhow::{Result, anyhow, bail};
use dp_config::data::DataDir;
use dp_model::plant::VesselData;
use dp_sim::sweep::{
    Plan, Prepared, Shard, Vary, command_line, merge, read_partials, run_shard, write_partial, write_sweep,
};
use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};

#[derive(clap::Args)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct Args {
    #[command(subcommand)]
    command: Option<Sub>,
    /// Scenario file(s) (TOML) or built-in names (`dp scenarios`). With several, each sweep goes to <out>/<file stem>/ and
    /// <out>/summary.md holds the combined tables.
    #[arg(required = true)]
    scenarios: Vec<PathBuf>,
    /// Number of seeded runs per scenario.
    #[arg(long, required = true)]
    seeds: Option<u64>,
    /// First seed (default: the scenario's own); the runs use first, first + 1, … (`--seed`
    /// says the same).
    #[arg(long, conflicts_with = "seed")]
    first_seed: Option<u64>,
    /// Vary a scenario key per run, uniformly in [lo, hi] from the run's seed: a dotted TOML
    /// path, e.g. crane.max_load_t=250..1000 or environment.waves.hs_m=0.2..0.5 (repeatable).
    #[arg(long = "vary", value_name = "KEY=LO..HI")]
    vary: Vec<String>,
    /// Run only part I of N of the (scenario × seed) grid (runs k with k mod N = I − 1) and
    /// write <out>/shard-I-of-N.json; join the parts with `dp sweep merge`.
    #[arg(long, value_name = "I/N")]
    shard: Option<String>,
    /// Observer gain file (or a built-in name: default, paper, …) to use instead of each
    /// scenario's own, in every run.
    #[arg(long)]
    gains: Option<PathBuf>,
    /// Radiation model of the plant in every run instead of the scenario's: paper_eq1 (the
    /// paper's eq. 1) or fluid_memory (beyond the paper).
    #[arg(long, value_parser = crate::common::parse_plant)]
    plant: Option<dp_config::vessel::Hydrodynamics>,
    /// Output directory (created if missing).
    #[arg(long, default_value = "out/sweep")]
    out: PathBuf,
    /// Parallel runs (default: the available cores).
    #[arg(long)]
    jobs: Option<usize>,
    #[command(flatten)]
    run: crate::common::RunArgs,
    /// Skip the PNG/SVG spread plots.
    #[arg(long)]
    no_plots: bool,
}

#[derive(clap::Subcommand)]
enum Sub {
    /// Join the partials of a sharded sweep (`--shard I/N`, shards 1..N each once) into the
    /// same tables, JSON and plots as the sweep run whole, byte for byte (but timing.json).
    Merge(MergeArgs),
}

#[derive(clap::Args)]
struct MergeArgs {
    /// Directories holding shard-I-of-N.json partials, or partial files.
    #[arg(required = true, value_name = "DIR")]
    partials: Vec<PathBuf>,
    /// Output directory (created if missing).
    #[arg(long, default_value = "out/sweep")]
    out: PathBuf,
    /// Skip the PNG/SVG spread plots.
    #[arg(long)]
    no_plots: bool,
}

/// A bar with ETA on stderr when it is a terminal (never in files or pipes).
fn progress_bar(total: usize, what: &str) -> ProgressBar {
    if !std::io::stderr().is_terminal() {
        return ProgressBar::hidden();
    }
    let pb = ProgressBar::new(total as u64);
    pb.set_style(
        ProgressStyle::with_template("{prefix} [{bar:40}] {pos}/{len} runs, {elapsed} elapsed, ETA {eta}")
            .expect("valid template")
            .progress_chars("=> "),
    );
    pb.set_prefix(what.to_string());
    pb
}

pub fn run(a: Args) -> Result<()> {
    if let Some(Sub::Merge(m)) = a.command {
        return run_merge(m);
    }
    let n_seeds = a.seeds.ok_or_else(|| anyhow!("--seeds is required"))?;
    if n_seeds == 0 {
        bail!("--seeds must be at least 1");
    }
    let shard = a
        .shard
        .as_deref()
        .map(Shard::parse)
        .transpose()
        .map_err(|e| anyhow!(e))?;
    dp_sim::run::check_duration("--duration", a.run.duration).map_err(|e| anyhow!(e))?;
    let jobs = match a.jobs {
        Some(0) => bail!("--jobs must be at least 1"),
        Some(j) => j,
        None => std::thread::available_parallelism().map_or(1, |n| n.get()),
    };
    let vary: Vec<Vary> = a
        .vary
        .iter()
        .map(|v| Vary::parse(v))
        .collect::<Result<_, _>>()
        .map_err(|e| anyhow!(e))?;
    let gains = a.gains.as_deref().map(dp_config::embedded::resolve_gains).transpose()?;
    // Check every scenario and every --vary before the first run.
    let scenarios: Vec<PathBuf> = a
        .scenarios
        .iter()
        .map(|p| dp_config::embedded::resolve_scenario(Some(p)))
        .collect::<Result<_, _>>()?;
    let prepared: Vec<Prepared> = scenarios
        .iter()
        .map(|p| {
            let prepared = Prepared::new(p, vary.clone()).map_err(|e| anyhow!(e))?;
            let prepared = match a.plant {
                Some(h) => prepared.with_plant(h),
                None => prepared,
            };
            match &gains {
                Some(g) => prepared.with_gains(g).map_err(|e| anyhow!(e)),
                None => Ok(prepared),
            }
        })
        .collect::<Result<_>>()?;
    let dir = DataDir::resolve(a.run.data_dir.as_deref()).map_err(|e| anyhow!("{e}"))?;
    let mut data = Vec::new();
    let mut seeds = Vec::new();
    for p in &prepared {
        for w in p.base.gains.passivity_warnings() {
            eprintln!("warning: {}: {w}", p.base.gains_path.display());
        }
        data.push(VesselData::load(&dir, &p.base.vessel).map_err(|e| anyhow!("{e}"))?);
        let first = a.first_seed.or(a.run.seed).unwrap_or(p.base.scenario.seed);
        let s: Vec<u64> = (0..n_seeds)
            .map(|i| {
                first
                    .checked_add(i)
                    .ok_or_else(|| anyhow!("--first-seed {first} + {i} overflows"))
            })
            .collect::<Result<_>>()?;
        seeds.push(s);
    }
    let files: Vec<String> = a.scenarios.iter().map(|p| p.display().to_string()).collect();
    let mut command = command_line(
        &files,
        n_seeds,
        a.first_seed.or(a.run.seed),
        &vary,
        a.run.duration,
        a.gains.as_deref(),
    );
    if let Some(h) = a.plant {
        command.push_str(&format!(" --plant {}", h.name()));
    }
    let plan = Plan::new(&prepared, &data, seeds, a.run.duration, command).map_err(|e| anyhow!(e))?;
    let part = shard.unwrap_or(Shard::WHOLE);
    let cells = part.cells(plan.len()).len();
    let what = match shard {
        Some(s) => format!("shard {s}"),
        None => "sweep".to_string(),
    };
    let pb = progress_bar(cells, &what);
    let progress = |_done: usize, _total: usize| pb.inc(1);
    let partial = run_shard(&plan, part, jobs, &progress).map_err(|e| anyhow!(e));
    pb.finish_and_clear();
    let partial = partial?;
    let incomplete = partial.runs.iter().filter(|r| !r.run.metrics.complete).count();
    let clock = partial.wall_clock.clone();
    let written = if shard.is_some() {
        write_partial(&partial, &a.out).map_err(|e| anyhow!(e))?
    } else {
        let merged = merge(vec![(PathBuf::new(), partial)]).map_err(|e| anyhow!(e))?;
        write_sweep(&merged, &a.out, !a.no_plots).map_err(|e| anyhow!(e))?;
        main_file(&a.out, prepared.len())
    };
    eprintln!(
        "{what}: {} of {} runs ({incomplete} incomplete) in {:.1} s on {} job(s) -> {}",
        clock.runs,
        plan.len(),
        clock.seconds,
        clock.jobs,
        written.display()
    );
    Ok(())
}

/// The file to name at the end: sweep.md, or summary.md with several scenarios.
fn main_file(out: &Path, scenarios: usize) -> PathBuf {
    out.join(if scenarios > 1 { "summary.md" } else { "sweep.md" })
}

fn run_merge(m: MergeArgs) -> Result<()> {
    let parts = read_partials(&m.partials).map_err(|e| anyhow!(e))?;
    let n = parts.len();
    let merged = merge(parts).map_err(|e| anyhow!(e))?;
    write_sweep(&merged, &m.out, !m.no_plots).map_err(|e| anyhow!(e))?;
    let shard_s: f64 = merged.timing.shards.iter().map(|s| s.seconds).sum();
    eprintln!(
        "merged {n} shard(s), {} runs ({} incomplete; {:.1} s of shard wall time) -> {}",
        merged.identity.len(),
        merged.results.iter().map(|r| r.incomplete.len()).sum::<usize>(),
        shard_s,
        main_file(&m.out, merged.results.len()).display()
    );
    Ok(())
}
