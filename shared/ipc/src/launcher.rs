//! `dp run`: creates the run's services, starts the four processes, holds them at a start-up
//! barrier, releases tick 0, records every tick from the four data channels into the same
//! [`Recorder`] `dp simulate` uses, publishes telemetry, collects latency and status, watches
//! the children (a `signalfd` for SIGCHLD/SIGINT/SIGTERM in the WaitSet: no polling), stops the
//! run in order, and leaves no shared memory behind.

use crate::child::{Mode, Waiting};
use crate::gains::to_toml;
use crate::isolation::RunIpc;
use crate::latency::LatencyTotals;
use crate::ports::{In, Out, Services, Svc, node};
use crate::sys::{SignalFd, describe_exit, send_signal, signal_name, spawn_bound_to_parent, trace};
use anyhow::{Context, Result, anyhow, bail};
use dp_config::ScenarioBundle;
use dp_config::data::DataDir;
use dp_model::plant::VesselData;
use dp_msgs::{
    Channel, Ctl, Est, EstStatus, FixedText, GainAck, Latency, Meas, ProcessState, Role, RunCommand, RunControl,
    Status, Telemetry, Truth,
};
use dp_sim::ClosedLoop;
use dp_sim::record::TickRecord;
use dp_sim::run::{GainChange, Metrics, Recorder, RunEnd, RunInfo, WallClock, write_atomic};
use iceoryx2::prelude::*;
use iceoryx2::waitset::WaitSetRunResult;
use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// Environment variable naming the folder of the pipeline binaries (default: next to `dp`).
pub const BIN_DIR_ENV: &str = "DP_BIN_DIR";
/// How long the processes may take from spawn to the barrier.
pub const READY_TIMEOUT: Duration = Duration::from_secs(60);
/// How long the processes may take to leave after `Stop` before they are killed.
pub const STOP_GRACE: Duration = Duration::from_millis(1500);
/// Runs left behind by a killed launcher are swept when older than this.
pub const ABANDONED_AGE: Duration = Duration::from_secs(60);
/// How often the recorder drains the tick channels in a lockstep run: every 2 ms, about 20
/// ticks at the pipeline's lockstep rate, well inside the recorder's buffer of
/// [`Channel::recorder_buffer`] samples.
pub const RECORD_PERIOD: Duration = Duration::from_millis(2);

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
    /// Added to the launcher's nice value while it supervises (0: unchanged; the processes are
    /// spawned before and keep theirs). A benchmark knob: with the launcher below the
    /// processes, the scheduler runs the process a hand-over woke before the launcher's
    /// recording turn (docs/benchmarks.md, "Pipeline latency (dp bench)").
    pub recorder_nice: i32,
    /// Roles taken by outside programs (`dp run --exec ROLE=COMMAND`): the command runs under
    /// `sh -c` instead of the role's own process, with the run's identity in its environment
    /// (docs/protocol.md), and is supervised like the others.
    pub exec: Vec<(Role, String)>,
}

/// Parses `ROLE=COMMAND` (`observer=python3 my_observer.py`) for `--exec`.
pub fn parse_exec(s: &str) -> Result<(Role, String)> {
    let (who, cmd) = s
        .split_once('=')
        .ok_or_else(|| anyhow!("--exec wants ROLE=COMMAND, e.g. observer='python3 my_observer.py' (got {s:?})"))?;
    let role = match who.trim() {
        "plant" => Role::Plant,
        "sensors" => Role::Sensors,
        "observer" => Role::Observer,
        "controller" => Role::Controller,
        other => bail!("--exec: unknown role {other:?} (plant, sensors, observer, controller)"),
    };
    if cmd.trim().is_empty() {
        bail!("--exec {who}=: the command is empty");
    }
    Ok((role, cmd.to_string()))
}

/// What an outside stage learns of its run (`$DP_STAGE_SETUP`, a JSON file): the run's
/// identity, the tick grid and, for the observer role, the observer's resolved set-up.
fn stage_setup(
    role: Role,
    run_name: &str,
    ipc: &RunIpc,
    opts: &LaunchOptions,
    scenario: &Path,
    seed: u64,
    total: u64,
    lp: &ClosedLoop,
) -> serde_json::Value {
    let mut v = serde_json::json!({
        "protocol_version": dp_msgs::layout::PROTOCOL_VERSION,
        "role": role_key(role),
        "run_name": run_name,
        "ipc_prefix": ipc.prefix(),
        "ipc_root": ipc.root().display().to_string(),
        "scenario": scenario.display().to_string(),
        "seed": seed,
        "ticks": total,
        "control_dt_s": lp.control_dt(),
        "mode": opts.mode.name(),
        "speed": opts.speed,
    });
    if role == Role::Observer {
        v["observer"] = lp.observer.as_ref().map_or(serde_json::Value::Null, |o| {
            let s = o.spec();
            serde_json::json!({
                "m": s.m, "d": s.d, "omega_o": s.omega_o, "lambda": s.lambda,
                "k1": s.k1, "k2": s.k2, "k3": s.k3, "k4": s.k4, "t_b": s.t_b,
                "k5": s.k5, "k5_form": s.k5_form, "q": s.q, "tip_correction": s.tip_correction,
                "attitude_lowpass_s": s.attitude_lowpass_s, "eta_ref": s.eta_ref,
                "crane": s.crane.map(|(tip, l0)| serde_json::json!({"tip": tip, "l0": l0})),
                "bias": s.bias,
                "max_innovation": dp_model::observer::MAX_INNOVATION,
                "max_speed": dp_model::observer::MAX_SPEED,
            })
        });
    }
    v
}

/// The `--exec` key of a role.
pub fn role_key(role: Role) -> &'static str {
    match role {
        Role::Plant => "plant",
        Role::Sensors => "sensors",
        Role::Observer => "observer",
        Role::Controller => "controller",
        Role::Launcher => "launcher",
        Role::Tui => "tui",
    }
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

/// One pipeline process as the launcher sees it.
struct Proc {
    role: Role,
    /// The outside command that took the role (`--exec`), if any.
    exec: Option<String>,
    child: Child,
    pid: u32,
    exit: Option<ExitStatus>,
    ready: bool,
    /// Message of a `Failed` status.
    failed: Option<String>,
}

/// Kills (SIGKILL) and reaps every process of the run that has not been reaped yet.
fn reap_all(procs: &mut [Proc]) {
    for p in procs.iter_mut().filter(|p| p.exit.is_none()) {
        if let Ok(None) = p.child.try_wait() {
            send_signal(p.pid, libc::SIGKILL);
        }
        p.exit = p.child.wait().ok();
    }
}

pub(crate) fn bin_dir(opt: Option<&Path>) -> Result<PathBuf> {
    if let Some(d) = opt {
        return Ok(d.to_path_buf());
    }
    if let Some(d) = std::env::var_os(BIN_DIR_ENV).filter(|v| !v.is_empty()) {
        return Ok(PathBuf::from(d));
    }
    let exe = std::env::current_exe().context("locating the dp executable")?;
    Ok(exe
        .parent()
        .ok_or_else(|| anyhow!("{} has no parent folder", exe.display()))?
        .to_path_buf())
}

/// The four data queues; rows are assembled from them in tick order.
#[derive(Default)]
struct Rows {
    truth: VecDeque<Truth>,
    meas: VecDeque<Meas>,
    est: VecDeque<Est>,
    ctl: VecDeque<Ctl>,
    /// Next expected tick per channel.
    next: [u64; 4],
    /// Rows written.
    done: u64,
}

enum Next {
    Row(Box<TickRecord>, u64),
    Diverged(String),
}

impl Rows {
    fn pull(&mut self, truth: &In<Truth>, meas: &In<Meas>, est: &In<Est>, ctl: &In<Ctl>) -> Result<()> {
        fn take<T: crate::ports::Stamped>(i: &In<T>, q: &mut VecDeque<T>, next: &mut u64, what: &str) -> Result<()> {
            let mut bad = None;
            i.drain(|m| {
                if m.tick() != *next && bad.is_none() {
                    bad = Some((m.tick(), *next));
                }
                *next = m.tick() + 1;
                q.push_back(*m);
            })?;
            if let Some((got, want)) = bad {
                bail!("dp run: lockstep violated: expected {what} of tick {want}, received tick {got}");
            }
            Ok(())
        }
        take(truth, &mut self.truth, &mut self.next[0], "Truth")?;
        take(meas, &mut self.meas, &mut self.next[1], "Meas")?;
        take(est, &mut self.est, &mut self.next[2], "Est")?;
        take(ctl, &mut self.ctl, &mut self.next[3], "Ctl")?;
        Ok(())
    }

    /// The next complete row, or the divergence that ends the run.
    fn pop(&mut self) -> Option<Next> {
        let k = self.done;
        let (t, m, e) = (self.truth.front()?, self.meas.front()?, self.est.front()?);
        if t.tick != k || m.tick != k || e.tick != k {
            return None;
        }
        if e.status == EstStatus::Diverged {
            return Some(Next::Diverged(e.fault.as_str().to_string()));
        }
        let c = self.ctl.front()?;
        if c.tick != k {
            return None;
        }
        let r = TickRecord {
            tick: k,
            truth: t.to_output(),
            meas: m.to_measurement(),
            est: e.to_estimate(),
            act: c.to_actuation(),
        };
        let gains_version = e.gains_version;
        self.truth.pop_front();
        self.meas.pop_front();
        self.est.pop_front();
        self.ctl.pop_front();
        self.done += 1;
        Some(Next::Row(Box::new(r), gains_version))
    }
}

fn telemetry(r: &TickRecord, gains_version: u64, speed: f64, overruns: u64) -> Telemetry {
    let tr = &r.truth;
    let (est, est_crane) = r.est.map_or(([0.0; 3], [0.0; 3]), |e| {
        ([e.eta[0], e.eta[1], e.eta[2]], [e.crane[0], e.crane[1], e.crane[2]])
    });
    Telemetry {
        tick: r.tick,
        t: tr.t,
        truth: [tr.eta[0], tr.eta[1], tr.eta[5]],
        meas: [r.meas.north, r.meas.east, r.meas.heading],
        est,
        crane: [
            tr.loads.crane_horizontal[0],
            tr.loads.crane_horizontal[1],
            tr.loads.crane_horizontal[2],
        ],
        est_crane,
        tension: tr.tension,
        wire_length: tr.wire_length,
        speed,
        overruns,
        gains_version,
        has_estimate: r.est.is_some() as u32,
    }
}

/// The launcher's ports.
struct LauncherPorts {
    truth: In<Truth>,
    meas: In<Meas>,
    est: In<Est>,
    ctl: In<Ctl>,
    status: In<Status>,
    latency: In<Latency>,
    ack: In<GainAck>,
    control_in: In<RunControl>,
    control: Out<RunControl>,
    telemetry: Out<Telemetry>,
    status_out: Out<Status>,
}

impl LauncherPorts {
    fn open(n: &Node<Svc>) -> Result<Self> {
        Ok(Self {
            // The recorder is off the control chain's path: no listener on the tick channels
            // (a notification would wake it in the middle of a hand-over, and on a shared CPU
            // it would run its row before the next process of the chain), a deep buffer, and
            // batches drained every RECORD_PERIOD.
            truth: In::open_recorder(n, Channel::Truth, false)?,
            meas: In::open_recorder(n, Channel::Meas, false)?,
            est: In::open_recorder(n, Channel::Est, false)?,
            ctl: In::open_recorder(n, Channel::Ctl, false)?,
            // A divergence or failure arrives with a status.
            status: In::open(n, Channel::Status, true)?,
            latency: In::open(n, Channel::Latency, true)?,
            ack: In::open(n, Channel::GainAck, true)?,
            control_in: In::open(n, Channel::Control, true)?,
            control: Out::open(n, Channel::Control)?,
            telemetry: Out::open(n, Channel::Telemetry)?,
            status_out: Out::open(n, Channel::Status)?,
        })
    }

    /// The launcher's own status (for a TUI): tick = rows recorded.
    fn status(&self, state: ProcessState, tick: u64, overruns: u64, message: &str) -> Result<()> {
        self.status_out.send(Status {
            role: Role::Launcher,
            pid: std::process::id(),
            state,
            tick,
            overruns,
            message: FixedText::new(message),
        })
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    /// Waiting for every process to report ready.
    Starting,
    Running,
    /// `Stop` sent; waiting for the processes to leave.
    Stopping,
}

/// Runs a scenario in the four-process pipeline and writes its outputs into `opts.out`.
/// `progress(rows, total)` is called about once per simulated second.
pub fn launch(opts: &LaunchOptions, progress: &mut dyn FnMut(u64, u64)) -> Result<Outcome> {
    // Before anything else (and before any thread exists): these signals now arrive only
    // through the descriptor the WaitSet watches.
    let sigfd = SignalFd::new(&[libc::SIGCHLD, libc::SIGINT, libc::SIGTERM]).context("creating a signalfd")?;

    trace("dp run", "start");
    let bundle = ScenarioBundle::load_with_gains(&opts.scenario, opts.gains.as_deref()).map_err(|e| anyhow!("{e}"))?;
    for w in bundle.gains.passivity_warnings() {
        eprintln!("warning: {}: {w}", bundle.gains_path.display());
    }
    let data_dir = DataDir::resolve(opts.data_dir.as_deref()).map_err(|e| anyhow!("{e}"))?;
    let data = VesselData::load(&data_dir, &bundle.vessel).map_err(|e| anyhow!("{e}"))?;
    dp_sim::run::check_duration("--duration", opts.duration).map_err(|e| anyhow!(e))?;
    if opts.mode == Mode::Paced
        && !(opts.speed.is_finite() && opts.speed > 0.0 && opts.speed <= crate::roles::plant::MAX_SPEED)
    {
        bail!(
            "--speed must be a number in (0, {}] (got {})",
            crate::roles::plant::MAX_SPEED,
            opts.speed
        );
    }
    let seed = opts.seed.unwrap_or(bundle.scenario.seed);
    let duration = opts.duration.unwrap_or(bundle.scenario.duration_s);
    let info = RunInfo::new(&bundle, seed, duration);
    let total = info.ticks();
    // Checks the scenario before any process starts, and gives the thruster count.
    let reference = ClosedLoop::new(&bundle, &data, seed).map_err(|e| anyhow!("{}: {e}", opts.scenario.display()))?;
    let n_units = reference.plant.propulsion().len();
    let bins = bin_dir(opts.bin_dir.as_deref())?;
    for r in Role::PIPELINE {
        let p = bins.join(r.name());
        if !p.is_file() && !opts.exec.iter().any(|(e, _)| *e == r) {
            bail!(
                "cannot find the pipeline program {} (looked in {}; build it with `cargo build --bins`, or set ${BIN_DIR_ENV})",
                r.name(),
                bins.display()
            );
        }
    }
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
    let mut rec = Recorder::create(&opts.out, n_units).map_err(|e| anyhow!("{}: {e}", opts.out.display()))?;
    let mut state = RunState::default();
    // The processes inherit the launcher's affinity. Polling processes on one CPU would take it
    // from the one that has work: spin-then-block runs unpinned.
    let pin = opts.pin && opts.waiting == Waiting::Block;
    if opts.pin && !pin {
        eprintln!("note: --waiting spin-then-block runs without --pin (pollers on one CPU starve each other)");
    }
    let allowed = crate::sys::allowed_cpus();
    if pin && let Some(&cpu) = allowed.last() {
        match crate::sys::pin_self(&[cpu]) {
            Ok(()) => trace("dp run", &format!("the run is on CPU {cpu}")),
            Err(e) => eprintln!("warning: cannot pin the run to CPU {cpu}: {e}"),
        }
    }
    let mut procs: Vec<Proc> = Vec::new();
    let result = (|| -> Result<()> {
        let node = node(&ipc, Role::Launcher.name(), SignalHandlingMode::Disabled)?;
        let services = Services::create(&node)?;
        let ports = LauncherPorts::open(&node)?;
        trace("dp run", "services created");
        let spawned = (|| -> Result<()> {
            for role in Role::PIPELINE {
                let exec = opts.exec.iter().rev().find(|(r, _)| *r == role).map(|(_, c)| c.clone());
                if let Some(command) = &exec {
                    let setup = stage_setup(role, &run_name, &ipc, opts, &scenario_abs, seed, total, &reference);
                    let dir = opts.out.join("exec");
                    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
                    let file = dir.join(format!("{}.json", role_key(role)));
                    std::fs::write(&file, serde_json::to_string_pretty(&setup)? + "\n")
                        .with_context(|| format!("writing {}", file.display()))?;
                    let file = std::fs::canonicalize(&file).unwrap_or(file);
                    let mut cmd = Command::new("sh");
                    cmd.arg("-c")
                        .arg(format!("exec {command}"))
                        .env("DP_RUN_NAME", &run_name)
                        .env("DP_IPC_PREFIX", ipc.prefix())
                        .env("DP_IPC_ROOT", ipc.root())
                        .env("DP_ROLE", role_key(role))
                        .env("DP_STAGE_SETUP", &file)
                        .stdin(Stdio::null());
                    let child = spawn_bound_to_parent(&mut cmd)
                        .with_context(|| format!("starting `{command}` for the {} role", role_key(role)))?;
                    procs.push(Proc {
                        role,
                        exec,
                        pid: child.id(),
                        child,
                        exit: None,
                        ready: false,
                        failed: None,
                    });
                    continue;
                }
                let mut cmd = Command::new(bins.join(role.name()));
                cmd.arg("--scenario")
                    .arg(&scenario_abs)
                    .arg("--ipc-prefix")
                    .arg(ipc.prefix())
                    .arg("--ipc-root")
                    .arg(ipc.root())
                    .arg("--seed")
                    .arg(seed.to_string())
                    .arg("--ticks")
                    .arg(total.to_string())
                    .arg("--mode")
                    .arg(opts.mode.name())
                    .arg("--speed")
                    .arg(opts.speed.to_string())
                    .arg("--waiting")
                    .arg(opts.waiting.name())
                    .arg("--spin-us")
                    .arg(opts.spin_us.to_string())
                    .stdin(Stdio::null());
                if let Some(d) = &data_abs {
                    cmd.arg("--data-dir").arg(d);
                }
                if let Some(g) = &gains_abs {
                    cmd.arg("--gains").arg(g);
                }
                if let Some((r, t)) = opts.fail
                    && r == role
                {
                    cmd.arg("--fail-at-tick").arg(t.to_string());
                }
                let child = spawn_bound_to_parent(&mut cmd).with_context(|| format!("starting {}", role.name()))?;
                procs.push(Proc {
                    role,
                    exec: None,
                    pid: child.id(),
                    child,
                    exit: None,
                    ready: false,
                    failed: None,
                });
            }
            Ok(())
        })();
        let nice = raise_nice(opts.recorder_nice);
        // The processes stay on the run's CPU; the recorder moves to the others (if any), so
        // that its batches never hold the control chain off its CPU.
        if pin && spawned.is_ok() {
            let others: Vec<usize> = allowed
                .iter()
                .copied()
                .filter(|&c| Some(&c) != allowed.last())
                .collect();
            if !others.is_empty()
                && let Err(e) = crate::sys::pin_self(&others)
            {
                eprintln!("warning: cannot move the recorder to CPUs {others:?}: {e}");
            }
        }
        let r = match spawned {
            Ok(()) => supervise(
                opts,
                &sigfd,
                &services,
                &ports,
                &mut procs,
                &mut rec,
                &mut state,
                total,
                info.control_hz,
                progress,
            ),
            Err(e) => Err(e),
        };
        if let Some(old) = nice
            && let Err(e) = crate::sys::set_nice(old)
        {
            eprintln!("note: the launcher's nice value stays raised ({e})");
        }
        reap_all(&mut procs);
        trace("dp run", "children reaped");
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
        wall_clock: WallClock {
            runner: format!("run {}", opts.mode.name()),
            seconds,
            realtime_factor: if seconds > 0.0 { simulated / seconds } else { 0.0 },
            overruns: state.overruns,
        },
    };
    let metrics = rec.finish(&opts.out, &info, end, opts.plots).map_err(|e| anyhow!(e))?;
    write_atomic(
        &opts.out.join("latency.json"),
        &state.latency.to_json(opts.mode.name(), opts.waiting.name()),
    )
    .map_err(|e| anyhow!(e))?;
    Ok(Outcome {
        metrics,
        error,
        latency: std::mem::take(&mut state.latency),
        run_name,
        leftovers,
        attached,
    })
}

/// Raises the launcher's nice value by `by` (if not 0); returns the old value to restore.
fn raise_nice(by: i32) -> Option<i32> {
    if by == 0 {
        return None;
    }
    let old = crate::sys::nice();
    match crate::sys::set_nice(old + by) {
        Ok(()) => Some(old),
        Err(e) => {
            eprintln!("warning: cannot change the launcher's nice value by {by}: {e}");
            None
        }
    }
}

/// What the supervision loop learns.
#[derive(Default)]
struct RunState {
    error: Option<String>,
    gain_changes: Vec<GainChange>,
    overruns: u64,
    latency: LatencyTotals,
    started: Option<Instant>,
    ended: Option<Instant>,
}

impl RunState {
    fn seconds(&self) -> f64 {
        match (self.started, self.ended) {
            (Some(a), Some(b)) => (b - a).as_secs_f64(),
            (Some(a), None) => a.elapsed().as_secs_f64(),
            _ => 0.0,
        }
    }

    fn fail(&mut self, msg: String) {
        if self.error.is_none() {
            self.error = Some(msg);
        }
        if self.ended.is_none() {
            self.ended = Some(Instant::now());
        }
    }
}

fn proc_name(p: &Proc) -> String {
    match &p.exec {
        None => format!("{} (pid {})", p.role.name(), p.pid),
        Some(cmd) => format!("the {} role's `{cmd}` (pid {})", role_key(p.role), p.pid),
    }
}

/// The supervision loop: barrier, recording, monitoring, stop. Returns Err only for launcher
/// failures; a failed process is reported in `state.error`.
fn supervise(
    opts: &LaunchOptions,
    sigfd: &SignalFd,
    services: &Services,
    ports: &LauncherPorts,
    procs: &mut [Proc],
    rec: &mut Recorder,
    state: &mut RunState,
    total: u64,
    control_hz: f64,
    progress: &mut dyn FnMut(u64, u64),
) -> Result<()> {
    let ws = WaitSetBuilder::new()
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<Svc>()
        .map_err(|e| anyhow!("creating the launcher's WaitSet: {e:?}"))?;
    let sig_guard = ws
        .attach_notification(sigfd)
        .map_err(|e| anyhow!("attaching the signalfd: {e:?}"))?;
    let listeners = [
        ports.status.listener().expect("wakes"),
        ports.latency.listener().expect("wakes"),
        ports.ack.listener().expect("wakes"),
        ports.control_in.listener().expect("wakes"),
    ];
    let mut guards = Vec::new();
    for l in listeners {
        guards.push((
            ws.attach_notification(l)
                .map_err(|e| anyhow!("attaching a listener: {e:?}"))?,
            l,
        ));
    }
    let spawn_time = Instant::now();
    ports.status(ProcessState::Starting, 0, 0, "starting the pipeline processes")?;
    let mut next_status = Instant::now() + Duration::from_secs(1);
    let mut phase = Phase::Starting;
    let mut stop_deadline: Option<Instant> = None;
    let mut seq = 0u64;
    let mut rows = Rows::default();
    let mut speed = if opts.mode == Mode::Paced { opts.speed } else { 0.0 };
    let every = (control_hz.round() as u64).max(1);
    // Lockstep: RECORD_PERIOD. Paced: one tick's wall-clock period (as often as rows come),
    // at least RECORD_PERIOD and at most 100 ms (the TUI's telemetry stays fresh).
    let record_period = match opts.mode {
        Mode::Lockstep => RECORD_PERIOD,
        Mode::Paced => {
            Duration::from_secs_f64((1.0 / (control_hz * opts.speed)).clamp(RECORD_PERIOD.as_secs_f64(), 0.1))
        }
    };
    let mut plant_done = false;
    let send_control = |seq: &mut u64, command: RunCommand, value: f64| -> Result<()> {
        *seq += 1;
        ports.control.update_connections()?;
        ports.control.send(RunControl {
            seq: *seq,
            command,
            value,
        })
    };
    let stop = |phase: &mut Phase, deadline: &mut Option<Instant>, seq: &mut u64| -> Result<()> {
        if *phase != Phase::Stopping {
            *phase = Phase::Stopping;
            *deadline = Some(Instant::now() + STOP_GRACE);
            send_control(seq, RunCommand::Stop, 0.0)?;
        }
        Ok(())
    };
    loop {
        // One wait: a signal, a status, a latency report, an ack, run control, or the
        // recording period (rows are drained in batches).
        let timeout = match phase {
            Phase::Starting => Duration::from_millis(200),
            Phase::Running => record_period,
            Phase::Stopping => Duration::from_millis(50),
        };
        let mut signals = Vec::new();
        let r = ws
            .wait_and_process_once_with_timeout(
                |id| {
                    if id.has_event_from(&sig_guard) {
                        signals.extend(sigfd.drain());
                    }
                    for (g, l) in &guards {
                        if id.has_event_from(g) {
                            let _ = l.try_wait(|_| {});
                        }
                    }
                    CallbackProgression::Continue
                },
                timeout,
            )
            .map_err(|e| anyhow!("waiting in the launcher's WaitSet: {e:?}"))?;
        if matches!(r, WaitSetRunResult::Interrupt) {
            // EINTR on a blocked-signal process: nothing to do.
        }
        for s in &signals {
            if *s == libc::SIGINT || *s == libc::SIGTERM {
                if phase != Phase::Stopping {
                    eprintln!("dp run: {} received: stopping the run in order", signal_name(*s));
                    state.fail(format!(
                        "interrupted by {} after {} of {total} ticks",
                        signal_name(*s),
                        rows.done
                    ));
                }
                stop(&mut phase, &mut stop_deadline, &mut seq)?;
            }
        }
        // Children that ended (SIGCHLD coalesces: look at all; while stopping also on timeouts).
        let reap = signals.contains(&libc::SIGCHLD) || phase == Phase::Stopping;
        for p in procs.iter_mut().filter(|p| reap && p.exit.is_none()) {
            if let Some(st) = p
                .child
                .try_wait()
                .with_context(|| format!("waiting for {}", proc_name(p)))?
            {
                p.exit = Some(st);
            }
        }
        // Status.
        ports.status.drain(|s| {
            if let Some(p) = procs.iter_mut().find(|p| p.role == s.role) {
                match s.state {
                    ProcessState::Ready => p.ready = true,
                    ProcessState::Failed => p.failed = Some(s.message.as_str().to_string()),
                    _ => {}
                }
                if s.role == Role::Plant {
                    state.overruns = state.overruns.max(s.overruns);
                    if s.state == ProcessState::Finished {
                        plant_done = true;
                    }
                }
            }
        })?;
        ports.latency.drain(|m| state.latency.add(m))?;
        ports.ack.drain(|a| {
            if a.accepted == 1 {
                let g = a.gains.to_gains();
                state.gain_changes.push(GainChange {
                    tick: a.tick,
                    version: a.version,
                    gains_toml: match g {
                        Ok(g) => to_toml(
                            &g,
                            &format!("gain set version {} adopted from tick {}", a.version, a.tick),
                        ),
                        Err(e) => format!("# {e}\n"),
                    },
                });
            }
        })?;
        let mut stop_cmd = false;
        ports.control_in.drain(|c| match c.command {
            RunCommand::Stop => stop_cmd = true,
            RunCommand::SetSpeed if c.value.is_finite() && c.value > 0.0 && opts.mode == Mode::Paced => speed = c.value,
            _ => {}
        })?;
        if stop_cmd && phase == Phase::Running {
            eprintln!("dp run: Stop received on {}: stopping the run", Channel::Control.name());
            state.fail(format!(
                "stopped by a Stop command after {} of {total} ticks",
                rows.done
            ));
            stop(&mut phase, &mut stop_deadline, &mut seq)?;
        }
        // Rows.
        rows.pull(&ports.truth, &ports.meas, &ports.est, &ports.ctl)?;
        while let Some(next) = rows.pop() {
            match next {
                Next::Row(r, gv) => {
                    rec.push(&r)
                        .map_err(|e| anyhow!("{}: {e}", opts.out.join("timeseries.csv").display()))?;
                    ports.telemetry.send(telemetry(&r, gv, speed, state.overruns))?;
                    if r.tick % every == 0 {
                        progress(rows.done, total);
                    }
                }
                Next::Diverged(why) => {
                    if state.error.is_none() {
                        eprintln!("dp run: dp-observer reports a divergence at tick {}: {why}", rows.done);
                    }
                    state.fail(why);
                    stop(&mut phase, &mut stop_deadline, &mut seq)?;
                    break;
                }
            }
        }
        if phase == Phase::Running && Instant::now() >= next_status {
            next_status = Instant::now() + Duration::from_secs(1);
            ports.status(ProcessState::Running, rows.done, state.overruns, "")?;
        }
        match phase {
            Phase::Starting => {
                if let Some(p) = procs.iter().find(|p| p.exit.is_some()) {
                    let why = p.failed.clone().map(|m| format!(": {m}")).unwrap_or_default();
                    state.fail(format!(
                        "{} {} during start-up{why}",
                        proc_name(p),
                        describe_exit(p.exit.as_ref().expect("exited"))
                    ));
                    stop(&mut phase, &mut stop_deadline, &mut seq)?;
                } else if procs.iter().all(|p| p.ready) {
                    check_barrier(services)?;
                    // Every subscriber exists now: connect and release tick 0.
                    send_control(&mut seq, RunCommand::Start, 0.0)?;
                    trace("dp run", "start sent");
                    ports.status(ProcessState::Running, 0, 0, "started")?;
                    state.started = Some(Instant::now());
                    phase = Phase::Running;
                } else if spawn_time.elapsed() > READY_TIMEOUT {
                    let waiting: Vec<String> = procs.iter().filter(|p| !p.ready).map(proc_name).collect();
                    state.fail(format!(
                        "start-up barrier: no ready report within {} s from {}",
                        READY_TIMEOUT.as_secs(),
                        waiting.join(", ")
                    ));
                    stop(&mut phase, &mut stop_deadline, &mut seq)?;
                }
            }
            Phase::Running => {
                if rows.done >= total && plant_done {
                    state.ended = Some(Instant::now());
                    trace("dp run", "all rows recorded");
                    progress(total, total);
                    stop(&mut phase, &mut stop_deadline, &mut seq)?;
                } else if let Some(p) = procs.iter().find(|p| p.exit.is_some()) {
                    let st = p.exit.as_ref().expect("exited");
                    let why = p
                        .failed
                        .clone()
                        .map(|m| format!(" after reporting: {m}"))
                        .unwrap_or_default();
                    let msg = format!(
                        "{} {} during tick {}{why}; the run stopped: rows of ticks 0 to {} are kept",
                        proc_name(p),
                        describe_exit(st),
                        rows.done,
                        rows.done as i64 - 1
                    );
                    eprintln!("dp run: {msg}");
                    state.fail(msg);
                    stop(&mut phase, &mut stop_deadline, &mut seq)?;
                } else if let Some(p) = procs.iter().find(|p| p.failed.is_some() && p.role != Role::Observer) {
                    // A process reported a failure and is about to exit: name it now.
                    let msg = format!("{} failed: {}", proc_name(p), p.failed.clone().unwrap_or_default());
                    eprintln!("dp run: {msg}");
                    state.fail(msg);
                    stop(&mut phase, &mut stop_deadline, &mut seq)?;
                }
            }
            Phase::Stopping => {
                if procs.iter().all(|p| p.exit.is_some()) {
                    break;
                }
                if stop_deadline.is_some_and(|d| Instant::now() > d) {
                    for p in procs.iter().filter(|p| p.exit.is_none()) {
                        eprintln!(
                            "dp run: {} did not leave within {} ms of Stop: killing it",
                            proc_name(p),
                            STOP_GRACE.as_millis()
                        );
                        send_signal(p.pid, libc::SIGKILL);
                    }
                    stop_deadline = Some(Instant::now() + STOP_GRACE);
                }
            }
        }
    }
    if state.ended.is_none() {
        state.ended = Some(Instant::now());
    }
    // Rows still queued (a stop in the middle of a tick leaves at most that tick out).
    rows.pull(&ports.truth, &ports.meas, &ports.est, &ports.ctl)?;
    while let Some(Next::Row(r, _)) = rows.pop() {
        rec.push(&r)
            .map_err(|e| anyhow!("{}: {e}", opts.out.join("timeseries.csv").display()))?;
    }
    ports.status.drain(|s| {
        if s.role == Role::Plant {
            state.overruns = state.overruns.max(s.overruns);
        }
    })?;
    ports.latency.drain(|m| state.latency.add(m))?;
    for p in procs.iter() {
        let st = p.exit.as_ref().expect("all exited");
        if !st.success() && state.error.is_none() {
            state.fail(format!("{} {} at the end of the run", proc_name(p), describe_exit(st)));
        }
    }
    match &state.error {
        None => ports.status(ProcessState::Finished, rows.done, state.overruns, "run complete")?,
        Some(e) => ports.status(ProcessState::Failed, rows.done, state.overruns, e)?,
    }
    Ok(())
}

/// After every process reported ready: each lossless channel has all its ports.
fn check_barrier(s: &Services) -> Result<()> {
    // (channel, publishers, subscribers) with the launcher's own subscribers counted.
    let want = [
        (Channel::Truth, 1, 4),
        (Channel::Meas, 1, 2),
        (Channel::Est, 1, 2),
        (Channel::Ctl, 1, 3),
        (Channel::Control, 1, 5),
    ];
    for (ch, p, sub) in want {
        let (hp, hs) = s.ports(ch);
        if hp < p || hs < sub {
            bail!(
                "start-up barrier: {} has {hp} publishers and {hs} subscribers, expected at least {p} and {sub}",
                ch.name()
            );
        }
    }
    Ok(())
}
