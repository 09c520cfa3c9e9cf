//! `dp run`: the scenario in the four-process iceoryx2 pipeline (dp-plant, dp-sensors,
//! dp-observer, dp-controller), writing the same files as `dp simulate` plus `latency.json`.

use anyhow::{Result, anyhow, bail};
use dp_msgs::Role;
use dp_pipeline::launcher::{LaunchOptions, launch, launch_split};
use dp_pipeline::{Mode, Waiting};
use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct Args {
    /// Scenario: a file (TOML) or a built-in name (`dp scenarios` lists them), e.g. high_load.
    scenario: PathBuf,
    /// Output directory (created if missing).
    #[arg(long)]
    out: PathBuf,
    /// lockstep: as fast as the pipeline goes, bit-identical to `dp simulate`; paced: on a
    /// wall-clock grid at --speed times real time (same values, later).
    #[arg(long, value_enum, default_value = "lockstep")]
    mode: Mode,
    /// Paced mode: simulated seconds per wall-clock second (1 = real time).
    #[arg(long, default_value_t = 1.0)]
    speed: f64,
    #[command(flatten)]
    run: crate::common::RunArgs,
    /// Observer gain file (or a built-in name: default, paper, …) instead of the scenario's own.
    #[arg(long)]
    gains: Option<PathBuf>,
    /// Run name: selects the run's iceoryx2 prefix dp_<NAME>_ (default: unique from pid and time).
    /// A TUI attaches to a running pipeline by this name.
    #[arg(long)]
    name: Option<String>,
    /// Skip the PNG/SVG plots.
    #[arg(long)]
    no_plots: bool,
    #[command(flatten)]
    output: crate::common::OutputArgs,
    /// Paced mode: run until stopped (SIGINT, SIGTERM, or a TUI's stop) instead of for the
    /// scenario's duration, at most 365 days; the time series then defaults to Parquet rolled
    /// every hour (docs/logs.md).
    #[arg(long, conflicts_with = "duration")]
    until_stopped: bool,
    /// How the processes wait for their inputs: block in a WaitSet, or poll briefly first.
    #[arg(long, value_enum, default_value = "block")]
    waiting: Waiting,
    /// With --waiting spin-then-block: how long to poll before blocking (µs).
    #[arg(long, default_value_t = 50)]
    spin_us: u64,
    /// on: run dp run and the four processes on one CPU (the last allowed); off: let the
    /// scheduler place them. The tick chain is sequential: on one CPU its hand-overs need no
    /// wake-up of another (idle) CPU, which makes lockstep runs faster and steadier. Only where
    /// the processes block: polling (--waiting spin…, --anticipate-us) runs unpinned.
    #[arg(long, value_enum, default_value = "on")]
    pin: Pin,
    /// Real time: run every process under SCHED_FIFO (priority --rt-priority) with its memory
    /// locked; where the system refuses, a warning says why and the run goes on without.
    #[arg(long)]
    rt: bool,
    /// SCHED_FIFO priority with --rt (1–99).
    #[arg(long, default_value_t = 50)]
    rt_priority: i32,
    /// Paced mode: block until this many µs before each input is expected, then poll for it
    /// (at most twice as long): the input finds its process awake (docs/benchmarks.md).
    #[arg(long, default_value_t = 0)]
    anticipate_us: u64,
    /// Let an outside program take a role, e.g. --exec observer='python3 my_observer.py'
    /// (plant, sensors, observer, controller; repeatable). It gets the run's identity in its
    /// environment (DP_RUN_NAME, DP_IPC_PREFIX, DP_IPC_ROOT, DP_ROLE, DP_STAGE_SETUP) and is
    /// supervised like the run's own processes (docs/protocol.md).
    #[arg(long = "exec", value_name = "ROLE=COMMAND")]
    exec: Vec<String>,
    #[command(flatten)]
    tui_remote: crate::remote::ServeArgs,
    #[command(flatten)]
    split: crate::split::SplitArgs,
    /// Test hook: make one process panic at a tick, e.g. observer:100.
    #[arg(long, hide = true)]
    fail_at_tick: Option<String>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum Pin {
    On,
    Off,
}

fn parse_fail(s: &str) -> Result<(Role, u64)> {
    let (who, tick) = s
        .split_once(':')
        .ok_or_else(|| anyhow!("--fail-at-tick wants ROLE:TICK (got {s:?})"))?;
    let role = match who {
        "plant" => Role::Plant,
        "sensors" => Role::Sensors,
        "observer" => Role::Observer,
        "controller" => Role::Controller,
        _ => bail!("--fail-at-tick: unknown process {who:?} (plant, sensors, observer, controller)"),
    };
    Ok((role, tick.parse().map_err(|e| anyhow!("--fail-at-tick {s:?}: {e}"))?))
}

/// The longest `--until-stopped` run (s): a year.
const UNTIL_STOPPED_S: f64 = 365.0 * 86400.0;

pub fn run(a: Args) -> Result<()> {
    if a.until_stopped && a.mode != Mode::Paced {
        bail!("--until-stopped needs --mode paced (a lockstep run has a length: --duration)");
    }
    let default_output = match a.until_stopped {
        true => dp_sim::columnar::Output {
            format: dp_sim::columnar::Format::Parquet,
            roll: Some(dp_sim::columnar::Roll::Seconds(3600.0)),
        },
        false => Default::default(),
    };
    let output = a.output.output(default_output)?;
    crate::common::note_unrolled(&output, a.run.duration);
    let opts = LaunchOptions {
        scenario: dp_config::embedded::resolve_scenario(Some(&a.scenario))?,
        gains: a.gains.as_deref().map(dp_config::embedded::resolve_gains).transpose()?,
        out: a.out.clone(),
        mode: a.mode,
        speed: a.speed,
        seed: a.run.seed,
        duration: if a.until_stopped {
            Some(UNTIL_STOPPED_S)
        } else {
            a.run.duration
        },
        data_dir: a.run.data_dir.clone(),
        name: a.name.clone(),
        plots: !a.no_plots,
        output,
        waiting: a.waiting,
        spin_us: a.spin_us,
        fail: a.fail_at_tick.as_deref().map(parse_fail).transpose()?,
        bin_dir: None,
        pin: a.pin == Pin::On,
        rt_priority: if a.rt { a.rt_priority } else { 0 },
        anticipate_us: a.anticipate_us,
        exec: a
            .exec
            .iter()
            .map(|e| dp_pipeline::launcher::parse_exec(e))
            .collect::<Result<_>>()?,
    };
    let pb = std::io::stderr().is_terminal().then(|| {
        let pb = ProgressBar::new(0);
        pb.set_style(
            ProgressStyle::with_template("{prefix:>14} [{bar:40}] {pos}/{len} s simulated ({eta} left)")
                .expect("valid template")
                .progress_chars("=> "),
        );
        pb.set_prefix(format!("run {}", a.mode.name()));
        pb
    });
    let mut hz = 10.0;
    if let Ok(b) = dp_config::ScenarioBundle::load(&a.scenario) {
        hz = b.scenario.rates.control_hz;
    }
    let mut progress = |done: u64, total: u64| {
        if let Some(pb) = &pb {
            pb.set_length((total as f64 / hz) as u64);
            pb.set_position((done as f64 / hz) as u64);
        }
    };
    let side = a.split.side(a.name.as_deref())?;
    if let Some(side) = &side
        && !side.plan.leader
    {
        if a.tui_remote.tui_zenoh_config.is_some() {
            bail!(
                "--tui-zenoh-config on the host without the plant: remote TUIs attach to the split \
                 run's leader (--roles with plant), where the recorder and the telemetry are"
            );
        }
        if let Some(pb) = &pb {
            pb.finish_and_clear();
        }
        return crate::split::follow(&opts, side);
    }
    let served = crate::remote::serve(&a.tui_remote, a.name.as_deref())?;
    let outcome = match &side {
        Some(side) => launch_split(
            &opts,
            &side.plan,
            &mut |ipc, plan| side.start_link(ipc, plan),
            &mut progress,
        ),
        None => launch(&opts, &mut progress),
    };
    // After the launcher's clean-up: the bridge, the run's last node, removes what is left.
    if let Some(s) = served {
        s.stop();
    }
    if let Some(pb) = pb {
        pb.finish_and_clear();
    }
    let o = outcome?;
    let m = &o.metrics;
    eprint!("{}", o.latency.summary());
    let paced = if a.mode == Mode::Paced {
        format!(
            ", {} overrun{} at {}x",
            m.wall_clock.overruns,
            if m.wall_clock.overruns == 1 { "" } else { "s" },
            a.speed
        )
    } else {
        String::new()
    };
    eprintln!(
        "{}: {} ticks in {:.2} s ({:.0}x real time{paced}), run {:?} -> {}",
        m.scenario,
        m.steps,
        m.wall_clock.seconds,
        m.wall_clock.realtime_factor,
        o.run_name,
        a.out.display()
    );
    if !o.leftovers.is_empty() && o.attached.is_empty() {
        crate::common::warn_leftovers(&o.leftovers);
    }
    for f in &m.fallbacks {
        eprintln!("fallback (also in metrics.json): {f}");
    }
    match o.error {
        // The end of a run until stopped: its files are complete.
        Some(e) if a.until_stopped && e.starts_with(dp_pipeline::launcher::INTERRUPTED) => {
            eprintln!("{e}: the run's files are closed");
            Ok(())
        }
        Some(e) => bail!(
            "{e} (metrics.json says incomplete, last tick {}; the {} rows written are kept in {})",
            m.last_tick.map_or("none".to_string(), |t| t.to_string()),
            m.steps,
            a.out.join("timeseries.csv").display()
        ),
        None => Ok(()),
    }
}
