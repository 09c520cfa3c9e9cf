//! `dp run`: creates the run's services, starts the four processes, holds them at a start-up
//! barrier, releases tick 0, records every tick from the four data channels into the same
//! [`Recorder`] `dp simulate` uses, publishes telemetry, collects latency and status, watches
//! the children (a `signalfd` for SIGCHLD/SIGINT/SIGTERM in the WaitSet: no polling), stops the
//! run in order, and leaves no shared memory behind.

mod spawn;
pub mod split;
mod supervise;

pub use spawn::{BIN_DIR_ENV, bin_dir, parse_exec, role_key};
pub use supervise::{INTERRUPTED, READY_TIMEOUT, RECORD_PERIOD, STOP_GRACE};

use crate::recorder::LiveRecorder;
use anyhow::{Context, Result, anyhow, bail};
use dp_config::ScenarioBundle;
use dp_config::data::DataDir;
use dp_model::plant::VesselData;
use dp_model::stages::Design;
use dp_msgs::Role;
use dp_sim::run::{Metrics, Recorder, RunEnd, RunInfo, WallClock, write_atomic};
use dp_transport::RunIpc;
use dp_transport::latency::LatencyTotals;
use dp_transport::ports::{Services, node};
use dp_transport::stage::{Mode, Waiting};
use dp_transport::sys::{SignalFd, trace};
use iceoryx2::prelude::*;
use spawn::{Proc, check_programs, reap_all, spawn};
use std::path::PathBuf;
use std::time::Duration;
use supervise::{LauncherPorts, RunState, Supervisor};

/// Runs left behind by a killed launcher are swept when older than this.
pub const ABANDONED_AGE: Duration = Duration::from_secs(60);

/// What `dp run` was asked to do.
#[derive(Debug, Clone)]
pub struct LaunchOptions {
    pub scenario: PathBuf,
    /// Observer gain file instead of the scenario's own (resolved path or built-in path).
    pub gains: Option<PathBuf>,
    pub out: PathBuf,
    pub mode: Mode,
    /// Paced mode: simulated seconds per wall-clock second.
    pub speed: f64,
    pub seed: Option<u64>,
    pub duration: Option<f64>,
    pub data_dir: Option<PathBuf>,
    /// Run name (selects the iceoryx2 prefix); default: unique from pid and time.
    pub name: Option<String>,
    pub plots: bool,
    /// The time-series files (CSV, Parquet, both; the Parquet roll).
    pub output: dp_sim::columnar::Output,
    pub waiting: Waiting,
    pub spin_us: u64,
    /// Test hook: this process panics at this tick.
    pub fail: Option<(Role, u64)>,
    /// Where the process binaries are (default: `$DP_BIN_DIR`, else next to this executable).
    pub bin_dir: Option<PathBuf>,
    /// Run the four processes on one CPU (the last one allowed) and the launcher, once it has
    /// spawned them, on the others: the tick chain is sequential, and a hand-over on the same
    /// CPU needs no inter-processor interrupt and no wake-up of an idle CPU, which in a VM
    /// costs tens of µs; the recorder's batches run beside the chain instead of in its way
    /// (see docs/benchmarks.md, "Pipeline latency").
    pub pin: bool,
    /// Real time (`--rt`): every process under SCHED_FIFO at this priority with its memory
    /// locked (0: off).
    pub rt_priority: i32,
    /// Paced mode: the processes block until this many µs before their input is expected, then
    /// poll (0: off).
    pub anticipate_us: u64,
    /// Roles taken by outside programs (`dp run --exec ROLE=COMMAND`): the command runs under
    /// `sh -c` instead of the role's own process, with the run's identity in its environment
    /// (docs/protocol.md), and is supervised like the others.
    pub exec: Vec<(Role, String)>,
}

/// How a run ended.
pub struct Outcome {
    pub metrics: Metrics,
    /// Why the run stopped early (also in `metrics.error`), naming the process.
    pub error: Option<String>,
    pub latency: LatencyTotals,
    pub run_name: String,
    /// iceoryx2 files of the run still present after clean-up (empty unless another node,
    /// e.g. a TUI, is still attached: see `attached`).
    pub leftovers: Vec<PathBuf>,
    /// Nodes of other programs still attached to the run when it ended.
    pub attached: Vec<String>,
}

/// Runs a scenario in the four-process pipeline and writes its outputs into `opts.out`.
/// `progress(rows, total)` is called about once per simulated second.
pub fn launch(opts: &LaunchOptions, progress: &mut dyn FnMut(u64, u64)) -> Result<Outcome> {
    launch_inner(opts, None, progress)
}

/// The leading side of a split run (the side with the plant, [`split`]): like [`launch`] for
/// `plan.local` only, with the link `start_link` makes once the services exist; the start-up
/// barrier waits for the other side's `Ready`, and a failure there or of the link stops the run.
pub fn launch_split(
    opts: &LaunchOptions,
    plan: &split::Plan,
    start_link: &mut split::StartLink,
    progress: &mut dyn FnMut(u64, u64),
) -> Result<Outcome> {
    if !plan.leader {
        bail!("launch_split leads the side with the plant; the other side follows (split::follow)");
    }
    launch_inner(opts, Some((plan, start_link)), progress)
}

/// What both sides of a run set up before any service exists.
pub(crate) struct Prepared {
    pub bundle: ScenarioBundle,
    pub design: Design,
    pub info: RunInfo,
    pub seed: u64,
    pub ticks: u64,
    pub n_units: usize,
    pub bins: PathBuf,
    pub scenario: PathBuf,
    pub gains: Option<PathBuf>,
    pub data_dir: Option<PathBuf>,
    pub run_name: String,
    pub ipc: RunIpc,
}

/// Loads and checks the scenario and the options, and claims the run's iceoryx2 domain
/// (refused while a run of that name is active; an earlier run's leftovers removed).
pub(crate) fn prepare(opts: &LaunchOptions) -> Result<Prepared> {
    trace("dp run", "start");
    let bundle = ScenarioBundle::load_with_gains(&opts.scenario, opts.gains.as_deref()).map_err(|e| anyhow!("{e}"))?;
    for w in bundle.gains.passivity_warnings() {
        eprintln!("warning: {}: {w}", bundle.gains_path.display());
    }
    let data_dir = DataDir::resolve(opts.data_dir.as_deref()).map_err(|e| anyhow!("{e}"))?;
    let data = VesselData::load(&data_dir, &bundle.vessel).map_err(|e| anyhow!("{e}"))?;
    dp_sim::run::check_duration("--duration", opts.duration).map_err(|e| anyhow!(e))?;
    if opts.mode == Mode::Paced {
        dp_transport::pacer::check_speed("--speed", opts.speed).map_err(|e| anyhow!(e))?;
    }
    if opts.rt_priority != 0 {
        if !(1..=99).contains(&opts.rt_priority) {
            bail!("--rt-priority must be in 1..=99 (got {})", opts.rt_priority);
        }
        if opts.waiting == Waiting::Spin {
            bail!(
                "--rt with --waiting spin: a SCHED_FIFO process that polls without a budget starves every other process of its CPU; use --waiting block or spin-then-block"
            );
        }
    }
    let seed = opts.seed.unwrap_or(bundle.scenario.seed);
    let duration = opts.duration.unwrap_or(bundle.scenario.duration_s);
    let info = RunInfo::new(&bundle, seed, duration);
    let total = info.ticks();
    // Checks the scenario's plant before any process starts (the design builds it).
    let design = Design::new(&bundle, &data, seed).map_err(|e| anyhow!("{}: {e}", opts.scenario.display()))?;
    let n_units = bundle.vessel.propulsion.thrusters.len();
    let bins = bin_dir(opts.bin_dir.as_deref())?;
    check_programs(&bins, &opts.exec)?;
    // The children get absolute paths (their working folder does not matter); a built-in
    // scenario keeps its virtual path, and built-in data is passed as no --data-dir at all.
    let scenario_abs = if dp_config::embedded::is_builtin_config(&opts.scenario) {
        opts.scenario.clone()
    } else {
        std::fs::canonicalize(&opts.scenario).with_context(|| format!("resolving {}", opts.scenario.display()))?
    };
    let gains_abs = match &opts.gains {
        Some(g) if !dp_config::embedded::is_builtin_config(g) => {
            Some(std::fs::canonicalize(g).with_context(|| format!("resolving {}", g.display()))?)
        }
        g => g.clone(),
    };
    let data_abs = data_dir
        .dir()
        .map(|d| std::fs::canonicalize(d).unwrap_or_else(|_| d.to_path_buf()));

    let run_name = opts.name.clone().unwrap_or_else(RunIpc::unique_name);
    let ipc = RunIpc::for_run(&run_name)?;
    for old in RunIpc::abandoned(ABANDONED_AGE) {
        if old != ipc && old.remove_leftovers().is_ok() {
            eprintln!(
                "note: removed the shared memory of an abandoned run (prefix {})",
                old.prefix()
            );
        }
    }
    let alive = ipc.alive_nodes()?;
    if !alive.is_empty() {
        bail!(
            "a run named {run_name:?} is already active ({}); choose another --name",
            alive
                .iter()
                .map(|(pid, n)| format!("{n} pid {pid}"))
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    let stale = ipc.leftovers();
    if !stale.is_empty() {
        eprintln!(
            "note: an earlier run named {run_name:?} ended without cleaning up (killed?): removing its {} stale file(s) in /dev/shm",
            stale.len()
        );
    }
    ipc.remove_leftovers()
        .with_context(|| format!("removing what an earlier run named {run_name:?} left"))?;
    trace("dp run", "ipc checked");
    Ok(Prepared {
        bundle,
        design,
        info,
        seed,
        ticks: total,
        n_units,
        bins,
        scenario: scenario_abs,
        gains: gains_abs,
        data_dir: data_abs,
        run_name,
        ipc,
    })
}

fn launch_inner(
    opts: &LaunchOptions,
    mut split: Option<(&split::Plan, &mut split::StartLink)>,
    progress: &mut dyn FnMut(u64, u64),
) -> Result<Outcome> {
    // Before anything else (and before any thread exists): these signals now arrive only
    // through the descriptor the WaitSet watches.
    let sigfd = SignalFd::new(&[libc::SIGCHLD, libc::SIGINT, libc::SIGTERM]).context("creating a signalfd")?;
    let prep = prepare(opts)?;
    let Prepared {
        info,
        ticks: total,
        n_units,
        run_name,
        ipc,
        ..
    } = &prep;
    let (total, n_units) = (*total, *n_units);
    let mut rec = Recorder::create(&opts.out, n_units, info, opts.output).map_err(|e| anyhow!(e))?;
    let mut state = RunState {
        memory: Some(dp_sim::memory::MemoryWatch::new(info.control_hz)),
        ..RunState::default()
    };
    // The processes inherit the launcher's affinity. Polling processes on one CPU would take it
    // from the one that has work: spin-then-block, spin and a paced run's anticipation (every
    // stage of a tick polls in the same few ms) run unpinned (docs/benchmarks.md: on one CPU
    // the plant takes its answer only after its own notification and bookkeeping).
    let anticipating = opts.mode == Mode::Paced && opts.anticipate_us > 0;
    let pin = opts.pin && opts.waiting == Waiting::Block && !anticipating;
    if opts.pin && !pin {
        let what = match anticipating && opts.waiting == Waiting::Block {
            true => "--anticipate-us".to_string(),
            false => format!("--waiting {}", opts.waiting.name()),
        };
        eprintln!("note: {what} runs without --pin (pollers on one CPU take it from the one with work)");
    }
    let allowed = dp_transport::sys::allowed_cpus();
    if pin && let Some(&cpu) = allowed.last() {
        match dp_transport::sys::pin_self(&[cpu]) {
            Ok(()) => trace("dp run", &format!("the run is on CPU {cpu}")),
            Err(e) => eprintln!("warning: cannot pin the run to CPU {cpu}: {e}"),
        }
    }
    let mut procs: Vec<Proc> = Vec::new();
    let result = (|| -> Result<()> {
        let node = node(ipc, Role::Launcher.name(), SignalHandlingMode::Disabled)?;
        let services = Services::create(&node)?;
        let ports = LauncherPorts::open(&node)?;
        let limits = dp_msgs::Limits::of(&prep.bundle);
        let recorder = LiveRecorder::open(&node, &mut rec, limits)?;
        trace("dp run", "services created");
        // A split run: the link opens this domain's services and stands in for the other
        // side's ports before any local role starts.
        let link = match &mut split {
            Some((plan, start)) => Some((*plan, start(ipc, plan)?)),
            None => None,
        };
        let spec = split::spec(opts, &prep);
        let local: Vec<Role> = match &link {
            Some((plan, _)) => plan.local.clone(),
            None => Role::PIPELINE.to_vec(),
        };
        let spawned = local
            .into_iter()
            .try_for_each(|role| spawn(role, &spec).map(|p| procs.push(p)));
        // The processes stay on the run's CPU; the recorder moves to the others (if any), so
        // that its batches never hold the control chain off its CPU.
        if pin && spawned.is_ok() {
            let others: Vec<usize> = allowed
                .iter()
                .copied()
                .filter(|&c| Some(&c) != allowed.last())
                .collect();
            if !others.is_empty()
                && let Err(e) = dp_transport::sys::pin_self(&others)
            {
                eprintln!("warning: cannot move the recorder to CPUs {others:?}: {e}");
            }
        }
        let r = match spawned {
            Ok(()) => {
                let sup = Supervisor::new(
                    opts,
                    &services,
                    &ports,
                    &mut procs,
                    recorder,
                    &mut state,
                    total,
                    info.control_hz,
                );
                match &link {
                    Some((plan, l)) => sup.with_link(plan, l.as_ref()),
                    None => sup,
                }
                .run(&sigfd, progress)
            }
            Err(e) => Err(e),
        };
        reap_all(&mut procs);
        trace("dp run", "children reaped");
        if let Some((plan, l)) = link {
            // The other side leaves once its roles got Stop: wait for it (its last reports
            // cross meanwhile), then close the link. After a failure the other side waits for
            // this one to leave instead.
            if l.fault().is_none() && state.error.is_none() && !l.wait_gone(STOP_GRACE * 2) {
                eprintln!(
                    "note: the other side of the split run did not leave within {} ms of Stop",
                    (STOP_GRACE * 2).as_millis()
                );
            }
            let summary = serde_json::json!({
                "side": "leader",
                "run": run_name,
                "roles": plan.local.iter().map(|r| role_key(*r)).collect::<Vec<_>>(),
                "to_link": plan.to_link.iter().map(|c| c.name()).collect::<Vec<_>>(),
                "from_link": plan.from_link.iter().map(|c| c.name()).collect::<Vec<_>>(),
                "link": l.summary(),
            });
            drop(l);
            write_atomic(
                &opts.out.join("split.json"),
                &(serde_json::to_string_pretty(&summary)? + "\n"),
            )
            .map_err(|e| anyhow!(e))?;
        }
        drop(ports);
        drop(services);
        drop(node);
        r
    })();
    // Whatever happened (also a failure before the supervision): no process outlives the run.
    reap_all(&mut procs);
    // Dead nodes (killed processes) first, then the global_mgmt segment and the root.
    let cleanup = ipc.remove_leftovers();
    trace("dp run", "cleaned up");
    let leftovers = ipc.leftovers();
    let attached: Vec<String> = ipc
        .alive_nodes()
        .unwrap_or_default()
        .into_iter()
        .map(|(pid, n)| format!("{n} (pid {pid})"))
        .collect();
    if !attached.is_empty() {
        eprintln!(
            "note: the iceoryx2 files of run {run_name:?} stay while {} is attached; the last node to leave removes them",
            attached.join(", ")
        );
    } else if let Err(e) = &cleanup {
        eprintln!("warning: clean-up of run {run_name:?}: {e:#}");
    }
    let error = match result {
        Ok(()) => state.error.clone(),
        Err(e) => Some(format!("{e:#}")),
    };
    let seconds = state.seconds();
    let simulated = rec.rows() as f64 / info.control_hz;
    let end = RunEnd {
        error: error.clone(),
        gain_changes: state.gain_changes.clone(),
        fallbacks: state.fallbacks.clone(),
        wall_clock: WallClock {
            runner: format!("run {}", opts.mode.name()),
            seconds,
            realtime_factor: if seconds > 0.0 { simulated / seconds } else { 0.0 },
            overruns: state.overruns,
            memory: state.memory.take().map(|w| w.finish()).unwrap_or_default(),
        },
    };
    // The run's own error first: a full disk that stopped the rows also stops metrics.json.
    let metrics = rec.finish(&opts.out, info, end, opts.plots).map_err(|f| match &error {
        Some(e) => anyhow!("{e}; then {f}"),
        None => anyhow!(f),
    })?;
    write_atomic(
        &opts.out.join("latency.json"),
        &state.latency.to_json(opts.mode.name(), opts.waiting.name()),
    )
    .map_err(|e| anyhow!(e))?;
    Ok(Outcome {
        metrics,
        error,
        latency: std::mem::take(&mut state.latency),
        run_name: run_name.clone(),
        leftovers,
        attached,
    })
}
