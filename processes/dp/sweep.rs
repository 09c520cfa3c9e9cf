//! `dp sweep`: Monte Carlo over seeds (and varied scenario keys) of one or more scenarios,
//! in process and in parallel (docs/sweep.md).

use anyhow::{Context, Result, anyhow, bail};
use dp_config::data::DataDir;
use dp_model::plant::VesselData;
use dp_sim::sweep::{Prepared, SweepResult, Vary, sort_paper_order, summary_markdown, sweep, write_outputs};
use std::io::IsTerminal;
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct Args {
    /// Scenario file(s) (TOML). With several, each sweep goes to <out>/<file stem>/ and
    /// <out>/summary.md holds the combined tables.
    #[arg(required = true)]
    scenarios: Vec<PathBuf>,
    /// Number of seeded runs per scenario.
    #[arg(long)]
    seeds: u64,
    /// First seed (default: the scenario's own); the runs use first, first + 1, …
    #[arg(long)]
    first_seed: Option<u64>,
    /// Vary a scenario key per run, uniformly in [lo, hi] from the run's seed: a dotted TOML
    /// path, e.g. crane.max_load_t=250..1000 or environment.waves.hs_m=0.2..0.5 (repeatable).
    #[arg(long = "vary", value_name = "KEY=LO..HI")]
    vary: Vec<String>,
    /// Observer gain file to use instead of each scenario's own (e.g. config/gains/paper.toml).
    #[arg(long)]
    gains: Option<PathBuf>,
    /// Output directory (created if missing).
    #[arg(long, default_value = "out/sweep")]
    out: PathBuf,
    /// Parallel runs (default: the available cores).
    #[arg(long)]
    jobs: Option<usize>,
    /// Simulated run length in seconds (default: the scenario's).
    #[arg(long)]
    duration: Option<f64>,
    /// S-175 data directory (default: $DP_DATA_DIR, else ../shared/reference/data from the workspace root).
    #[arg(long)]
    data_dir: Option<PathBuf>,
    /// Skip the PNG/SVG spread plots.
    #[arg(long)]
    no_plots: bool,
}

pub fn run(a: Args) -> Result<()> {
    if a.seeds == 0 {
        bail!("--seeds must be at least 1");
    }
    dp_sim::run::check_duration("--duration", a.duration).map_err(|e| anyhow!(e))?;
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
    // Check every scenario and every --vary before the first run.
    let prepared: Vec<Prepared> = a
        .scenarios
        .iter()
        .map(|p| {
            let prepared = Prepared::new(p, vary.clone()).map_err(|e| anyhow!(e))?;
            match &a.gains {
                Some(g) => prepared.with_gains(g).map_err(|e| anyhow!(e)),
                None => Ok(prepared),
            }
        })
        .collect::<Result<_>>()?;
    let dir = DataDir::resolve(a.data_dir.as_deref()).map_err(|e| anyhow!("{e}"))?;
    let several = prepared.len() > 1;
    let mut results: Vec<SweepResult> = Vec::new();
    let tty = std::io::stderr().is_terminal();
    for (p, file) in prepared.iter().zip(&a.scenarios) {
        for w in p.base.gains.passivity_warnings() {
            eprintln!("warning: {}: {w}", p.base.gains_path.display());
        }
        let data = VesselData::load(&dir, &p.base.vessel).map_err(|e| anyhow!("{e}"))?;
        let first = a.first_seed.unwrap_or(p.base.scenario.seed);
        let seeds: Vec<u64> = (0..a.seeds)
            .map(|i| {
                first
                    .checked_add(i)
                    .ok_or_else(|| anyhow!("--first-seed {first} + {i} overflows"))
            })
            .collect::<Result<_>>()?;
        let name = p.base.scenario.name.clone();
        let progress = |done: usize, total: usize| {
            if tty {
                eprint!("\r{name}: {done}/{total} runs");
            }
        };
        let s = sweep(p, &data, &seeds, a.duration, jobs, &progress).map_err(|e| anyhow!("{}: {e}", file.display()))?;
        if tty {
            eprintln!();
        }
        let out = if several {
            a.out.join(
                file.file_stem()
                    .map(|s| s.to_string_lossy().to_string())
                    .unwrap_or_default(),
            )
        } else {
            a.out.clone()
        };
        write_outputs(&s, &out, !a.no_plots).map_err(|e| anyhow!(e))?;
        eprintln!(
            "{}: {} runs ({} incomplete) in {:.1} s on {} job(s) -> {}",
            s.scenario,
            s.runs.len(),
            s.incomplete.len(),
            s.wall_clock.seconds,
            s.wall_clock.jobs,
            out.join("sweep.md").display()
        );
        results.push(s);
    }
    if several {
        sort_paper_order(&mut results);
        let refs: Vec<&SweepResult> = results.iter().collect();
        let plot = if a.no_plots {
            None
        } else {
            dp_sim::sweep::write_spread_plot(&refs, "Spread over the seeds", &a.out, "summary")
                .map_err(|e| anyhow!(e))?;
            Some("summary.png")
        };
        let mut md = summary_markdown(&refs, plot);
        md.push_str(&format!(
            "Command: `dp sweep {} --seeds {}{}{}{}{}`\n",
            a.scenarios
                .iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(" "),
            a.seeds,
            a.first_seed.map_or(String::new(), |s| format!(" --first-seed {s}")),
            a.vary.iter().map(|v| format!(" --vary {v}")).collect::<String>(),
            a.duration.map_or(String::new(), |d| format!(" --duration {d}")),
            a.gains
                .as_ref()
                .map_or(String::new(), |g| format!(" --gains {}", g.display())),
        ));
        std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
        dp_sim::run::write_atomic(&a.out.join("summary.md"), &md).map_err(|e| anyhow!(e))?;
        let json = serde_json::to_string_pretty(&results)? + "\n";
        dp_sim::run::write_atomic(&a.out.join("summary.json"), &json).map_err(|e| anyhow!(e))?;
        eprintln!("summary: {}", a.out.join("summary.md").display());
    }
    Ok(())
}
