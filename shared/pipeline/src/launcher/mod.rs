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
    check_options(opts)?;
    let seed = opts.seed.unwrap_or(bundle.scenario.seed);
    let duration = opts.duration.unwrap_or(bundle.scenario.duration_s);
    let info = RunInfo::new(&bundle, seed, duration);
    let total = info.ticks();
    // Checks the scenario's plant before any process starts (the design builds it).
    let design = Design::new(&bundle, &data, seed).map_err(|e| anyhow!("{}: {e}", opts.scenario.display()))?;
    let n_units = bundle.vessel.propulsion.thrusters.len();
    let bins = bin_dir(opts.bin_dir.as_deref())?;
    check_programs(&bins, &opts.exec)?;
    let (scenario, gains, data_dir) = absolute_paths(opts, &data_dir)?;
    let run_name = opts.name.clone().unwrap_or_else(RunIpc::unique_name);
    let ipc = claim(&run_name)?;
    Ok(Prepared {
        bundle,
        design,
        info,
        seed,
        ticks: total,
        n_units,
        bins,
        scenario,
        gains,
        data_dir,
        run_name,
        ipc,
    })
}

/// The run's options that the scenario does not check: duration, speed, real-time priority.
fn check_options(opts: &LaunchOptions) -> Result<()> {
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
    Ok(())
}

/// The scenario, gains and data paths the children get: absolute (their working folder does
/// not matter); a built-in scenario or gain file keeps its virtual path, and built-in data is
/// passed as no --data-dir at all.
fn absolute_paths(opts: &LaunchOptions, data_dir: &DataDir) -> Result<(PathBuf, Option<PathBuf>, Option<PathBuf>)> {
    let scenario = if dp_config::embedded::is_builtin_config(&opts.scenario) {
        opts.scenario.clone()
    } else {
        std::fs::canonicalize(&opts.scenario).with_context(|| format!("resolving {}", opts.scenario.display()))?
    };
    let gains = match &opts.gains {
        Some(g) if !dp_config::embedded::is_builtin_config(g) => {
            Some(std::fs::canonicalize(g).with_context(|| format!("resolving {}", g.display()))?)
        }
        g => g.clone(),
    };
    let data = data_dir
        .dir()
        .map(|d| std::fs::canonicalize(d).unwrap_or_else(|_| d.to_path_buf()));
    Ok((scenario, gains, data))
}

/// Claims the run's iceoryx2 domain: refused while a run of that name is active; abandoned
/// runs' and an earlier run's leftovers removed.
fn claim(run_name: &str) -> Result<RunIpc> {
    let ipc = RunIpc::for_run(run_name)?;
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
    Ok(ipc)
}

fn launch_inner(
    opts: &LaunchOptions,
    split: Option<(&split::Plan, &mut split::StartLink)>,
    progress: &mut dyn FnMut(u64, u64),
) -> Result<Outcome> {
    // Before anything else (and before any thread exists): these signals now arrive only
    // through the descriptor the WaitSet watches.
    let sigfd = SignalFd::new(&[libc::SIGCHLD, libc::SIGINT, libc::SIGTERM]).context("creating a signalfd")?;
    let prep = prepare(opts)?;
    let mut rec = Recorder::create(&opts.out, prep.n_units, &prep.info, opts.output).map_err(|e| anyhow!(e))?;
    let mut state = RunState {
        memory: Some(dp_sim::memory::MemoryWatch::new(prep.info.control_hz)),
        ..RunState::default()
    };
    let cpus = pin_run(opts);
    let mut procs: Vec<Proc> = Vec::new();
    let mut run = Run {
        opts,
        prep: &prep,
        rec: &mut rec,
        state: &mut state,
        procs: &mut procs,
        cpus: &cpus,
    };
    let result = run.supervise(split, &sigfd, progress);
    // Whatever happened (also a failure before the supervision): no process outlives the run.
    reap_all(&mut procs);
    let (leftovers, attached) = clean_up(&prep.ipc, &prep.run_name);
    let error = match result {
        Ok(()) => state.error.clone(),
        Err(e) => Some(format!("{e:#}")),
    };
    let metrics = write_end(opts, &prep.info, rec, &mut state, error.clone())?;
    Ok(Outcome {
        metrics,
        error,
        latency: std::mem::take(&mut state.latency),
        run_name: prep.run_name.clone(),
        leftovers,
        attached,
    })
}

/// The CPUs of the run: pinned to the last allowed CPU (the processes inherit it) unless
/// polling makes that unwise — spin-then-block, spin and a paced run's anticipation (every
/// stage of a tick polls in the same few ms) run unpinned (docs/benchmarks.md: on one CPU the
/// plant takes its answer only after its own notification and bookkeeping).
struct Cpus {
    pinned: bool,
    allowed: Vec<usize>,
}

fn pin_run(opts: &LaunchOptions) -> Cpus {
    let anticipating = opts.mode == Mode::Paced && opts.anticipate_us > 0;
    let pinned = opts.pin && opts.waiting == Waiting::Block && !anticipating;
    if opts.pin && !pinned {
        let what = match anticipating && opts.waiting == Waiting::Block {
            true => "--anticipate-us".to_string(),
            false => format!("--waiting {}", opts.waiting.name()),
        };
        eprintln!("note: {what} runs without --pin (pollers on one CPU take it from the one with work)");
    }
    let allowed = dp_transport::sys::allowed_cpus();
    if pinned && let Some(&cpu) = allowed.last() {
        match dp_transport::sys::pin_self(&[cpu]) {
            Ok(()) => trace("dp run", &format!("the run is on CPU {cpu}")),
            Err(e) => eprintln!("warning: cannot pin the run to CPU {cpu}: {e}"),
        }
    }
    Cpus { pinned, allowed }
}

impl Cpus {
    /// The processes stay on the run's CPU; the recorder moves to the others (if any), so that
    /// its batches never hold the control chain off its CPU.
    fn move_recorder(&self) {
        if !self.pinned {
            return;
        }
        let others: Vec<usize> = self
            .allowed
            .iter()
            .copied()
            .filter(|&c| Some(&c) != self.allowed.last())
            .collect();
        if !others.is_empty()
            && let Err(e) = dp_transport::sys::pin_self(&others)
        {
            eprintln!("warning: cannot move the recorder to CPUs {others:?}: {e}");
        }
    }
}

/// What one run's supervision works on.
struct Run<'a> {
    opts: &'a LaunchOptions,
    prep: &'a Prepared,
    rec: &'a mut Recorder,
    state: &'a mut RunState,
    procs: &'a mut Vec<Proc>,
    cpus: &'a Cpus,
}

impl Run<'_> {
    /// Creates the run's services, starts the link of a split run and the local roles, and
    /// supervises them to the end; the children are reaped before it returns.
    fn supervise(
        &mut self,
        mut split: Option<(&split::Plan, &mut split::StartLink)>,
        sigfd: &SignalFd,
        progress: &mut dyn FnMut(u64, u64),
    ) -> Result<()> {
        let (opts, prep) = (self.opts, self.prep);
        let node = node(&prep.ipc, Role::Launcher.name(), SignalHandlingMode::Disabled)?;
        let services = Services::create(&node)?;
        let ports = LauncherPorts::open(&node)?;
        let limits = dp_msgs::Limits::of(&prep.bundle);
        let recorder = LiveRecorder::open(&node, self.rec, limits)?;
        trace("dp run", "services created");
        // A split run: the link opens this domain's services and stands in for the other
        // side's ports before any local role starts.
        let link = match &mut split {
            Some((plan, start)) => Some((*plan, start(&prep.ipc, plan)?)),
            None => None,
        };
        let spec = split::spec(opts, prep);
        let local: Vec<Role> = match &link {
            Some((plan, _)) => plan.local.clone(),
            None => Role::PIPELINE.to_vec(),
        };
        let spawned = local
            .into_iter()
            .try_for_each(|role| spawn(role, &spec).map(|p| self.procs.push(p)));
        if spawned.is_ok() {
            self.cpus.move_recorder();
        }
        let r = spawned.and_then(|()| {
            let sup = Supervisor::new(
                opts,
                &services,
                &ports,
                self.procs,
                recorder,
                self.state,
                prep.ticks,
                prep.info.control_hz,
            );
            match &link {
                Some((plan, l)) => sup.with_link(plan, l.as_ref()),
                None => sup,
            }
            .run(sigfd, progress)
        });
        reap_all(self.procs);
        trace("dp run", "children reaped");
        if let Some((plan, l)) = link {
            self.close_link(plan, l)?;
        }
        drop(ports);
        drop(services);
        drop(node);
        r
    }

    /// The other side leaves once its roles got Stop: wait for it (its last reports cross
    /// meanwhile), then close the link and write `split.json`. After a failure the other side
    /// waits for this one to leave instead.
    fn close_link(&self, plan: &split::Plan, l: Box<dyn split::Link>) -> Result<()> {
        if l.fault().is_none() && self.state.error.is_none() && !l.wait_gone(STOP_GRACE * 2) {
            eprintln!(
                "note: the other side of the split run did not leave within {} ms of Stop",
                (STOP_GRACE * 2).as_millis()
            );
        }
        let summary = serde_json::json!({
            "side": "leader",
            "run": self.prep.run_name,
            "roles": plan.local.iter().map(|r| role_key(*r)).collect::<Vec<_>>(),
            "to_link": plan.to_link.iter().map(|c| c.name()).collect::<Vec<_>>(),
            "from_link": plan.from_link.iter().map(|c| c.name()).collect::<Vec<_>>(),
            "link": l.summary(),
        });
        drop(l);
        write_atomic(
            &self.opts.out.join("split.json"),
            &(serde_json::to_string_pretty(&summary)? + "\n"),
        )
        .map_err(|e| anyhow!(e))
    }
}

/// Removes the run's iceoryx2 files — dead nodes (killed processes) first, then the
/// global_mgmt segment and the root — and returns what is left and who is still attached.
fn clean_up(ipc: &RunIpc, run_name: &str) -> (Vec<PathBuf>, Vec<String>) {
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
    (leftovers, attached)
}

/// metrics.json (through the recorder) and latency.json. The run's own error first: a full
/// disk that stopped the rows also stops metrics.json.
fn write_end(
    opts: &LaunchOptions,
    info: &RunInfo,
    rec: Recorder,
    state: &mut RunState,
    error: Option<String>,
) -> Result<Metrics> {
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
    let metrics = rec.finish(&opts.out, info, end, opts.plots).map_err(|f| match &error {
        Some(e) => anyhow!("{e}; then {f}"),
        None => anyhow!(f),
    })?;
    write_atomic(
        &opts.out.join("latency.json"),
        &state.latency.to_json(opts.mode.name(), opts.waiting.name()),
    )
    .map_err(|e| anyhow!(e))?;
    Ok(metrics)
}
