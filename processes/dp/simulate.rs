//! `dp simulate`: the in-process reference runner.

use anyhow::{Result, anyhow};
use dp_config::ScenarioBundle;
use dp_config::data::DataDir;
use dp_model::plant::VesselData;
use dp_sim::run::{RunOptions, simulate};
use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};

#[derive(clap::Args)]
pub struct Args {
    /// Scenario: a file (TOML) or a built-in name (`dp scenarios` lists them), e.g. high_load
    /// (default: the built-in sea_state_2). A file on disk wins over a built-in name.
    #[arg(conflicts_with = "all")]
    scenario: Option<PathBuf>,
    /// Run every scenario in --scenarios-dir and write one combined report with Tables I and II.
    #[arg(long)]
    all: bool,
    /// Folder of the scenarios for --all: a folder on disk, else a built-in folder (scenarios,
    /// the paper's seven; feedforward, the five of docs/feedforward.md).
    #[arg(long, default_value = "scenarios")]
    scenarios_dir: PathBuf,
    /// Output directory (created if missing).
    #[arg(long)]
    out: PathBuf,
    /// Observer gain file (or a built-in name: default, paper, …) instead of each scenario's own.
    #[arg(long)]
    gains: Option<PathBuf>,
    /// Radiation model of the plant instead of the scenario's: paper_eq1 (the paper's eq. 1) or
    /// fluid_memory (beyond the paper).
    #[arg(long, value_parser = crate::common::parse_plant)]
    plant: Option<dp_config::vessel::Hydrodynamics>,
    #[command(flatten)]
    run: crate::common::RunArgs,
    /// Skip the PNG/SVG plots.
    #[arg(long)]
    no_plots: bool,
    #[command(flatten)]
    output: crate::common::OutputArgs,
}

/// Loads a scenario bundle (optionally with another gain file) and its vessel data.
/// `scenario` and `gains` are paths or built-in names.
pub fn load(scenario: &Path, gains: Option<&Path>, data_dir: Option<&Path>) -> Result<(ScenarioBundle, VesselData)> {
    let scenario = dp_config::embedded::resolve_scenario(Some(scenario))?;
    let gains = gains.map(dp_config::embedded::resolve_gains).transpose()?;
    let bundle = ScenarioBundle::load_with_gains(&scenario, gains.as_deref()).map_err(|e| anyhow!("{e}"))?;
    for w in bundle.gains.passivity_warnings() {
        eprintln!("warning: {}: {w}", bundle.gains_path.display());
    }
    let dir = DataDir::resolve(data_dir).map_err(|e| anyhow!("{e}"))?;
    let data = VesselData::load(&dir, &bundle.vessel).map_err(|e| anyhow!("{e}"))?;
    Ok((bundle, data))
}

fn progress_bar(name: &str) -> Option<ProgressBar> {
    if !std::io::stderr().is_terminal() {
        return None;
    }
    let pb = ProgressBar::new(0);
    pb.set_style(
        ProgressStyle::with_template("{prefix:>14} [{bar:40}] {pos}/{len} s simulated ({eta} left)")
            .expect("valid template")
            .progress_chars("=> "),
    );
    pb.set_prefix(name.to_string());
    Some(pb)
}

fn run_one(scenario: &Path, out: &Path, args: &Args) -> Result<(dp_sim::RunInfo, dp_sim::Metrics)> {
    let (mut bundle, data) = load(scenario, args.gains.as_deref(), args.run.data_dir.as_deref())?;
    if let Some(h) = args.plant {
        bundle.vessel.hydrodynamics = h;
    }
    dp_sim::run::check_duration("--duration", args.run.duration).map_err(|e| anyhow!(e))?;
    let opts = RunOptions {
        out: out.to_path_buf(),
        seed: args.run.seed,
        duration: args.run.duration,
        plots: !args.no_plots,
        output: args.output.output(Default::default())?,
    };
    crate::common::note_unrolled(&opts.output, args.run.duration);
    let pb = progress_bar(&bundle.scenario.name);
    let hz = bundle.scenario.rates.control_hz;
    let mut progress = |done: u64, total: u64| {
        if let Some(pb) = &pb {
            pb.set_length((total as f64 / hz) as u64);
            pb.set_position((done as f64 / hz) as u64);
        }
    };
    let result = simulate(&bundle, &data, &opts, &mut progress);
    if let Some(pb) = pb {
        pb.finish_and_clear();
    }
    let metrics = result.map_err(|e| {
        if out.join("timeseries.csv").exists() || out.join(dp_sim::columnar::INDEX).exists() {
            anyhow!(
                "{}: {e} (the rows written so far are kept in {})",
                scenario.display(),
                out.display()
            )
        } else {
            anyhow!("{}: {e}", scenario.display())
        }
    })?;
    let info = dp_sim::RunInfo::new(
        &bundle,
        opts.seed.unwrap_or(bundle.scenario.seed),
        opts.duration.unwrap_or(bundle.scenario.duration_s),
    );
    eprintln!(
        "{}: {} ticks, {:.0}x real time -> {}",
        bundle.scenario.name,
        metrics.steps,
        metrics.wall_clock.realtime_factor,
        out.display()
    );
    Ok((info, metrics))
}

extern "C" fn on_signal(sig: libc::c_int) {
    dp_sim::run::request_stop(sig);
}

/// SIGINT and SIGTERM stop the run at the next tick; the files are then written completely.
fn install_stop_handlers() {
    // SAFETY: the handler only stores into an atomic, which is async-signal-safe.
    unsafe {
        libc::signal(libc::SIGINT, on_signal as *const () as libc::sighandler_t);
        libc::signal(libc::SIGTERM, on_signal as *const () as libc::sighandler_t);
    }
}

pub fn run(args: Args) -> Result<()> {
    install_stop_handlers();
    if !args.all {
        let scenario = dp_config::embedded::resolve_scenario(args.scenario.as_deref())?;
        run_one(&scenario, &args.out, &args)?;
        return Ok(());
    }
    let files = dp_config::embedded::resolve_scenarios_dir(&args.scenarios_dir)?;
    let mut runs = Vec::new();
    for f in &files {
        let name = f
            .file_stem()
            .map(|s| s.to_string_lossy().to_string())
            .unwrap_or_default();
        runs.push(run_one(f, &args.out.join(&name), &args)?);
    }
    let mut report = dp_sim::report::combined_report(&runs);
    if !args.no_plots {
        let series = files
            .iter()
            .map(|f| {
                let name = f
                    .file_stem()
                    .map(|s| s.to_string_lossy().to_string())
                    .unwrap_or_default();
                dp_sim::Series::read(&args.out.join(&name)).map(|s| (name, s))
            })
            .collect::<Result<Vec<_>, _>>()?;
        let refs: Vec<(&str, &dp_sim::Series)> = series.iter().map(|(n, s)| (n.as_str(), s)).collect();
        let title = args
            .scenarios_dir
            .file_name()
            .map(|s| s.to_string_lossy().to_string())
            .unwrap_or_default();
        dp_sim::plots::write_comparison(&refs, &title, &args.out, "comparison").map_err(|e| anyhow!(e))?;
        report.push_str("## Comparison\n\n![comparison](comparison.png)\n");
    }
    dp_sim::run::write_atomic(&args.out.join("report.md"), &report).map_err(|e| anyhow!(e))?;
    eprintln!("combined report: {}", args.out.join("report.md").display());
    Ok(())
}
