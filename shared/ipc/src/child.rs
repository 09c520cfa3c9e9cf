//! What the four pipeline processes share: their command line (given by `dp run`), set-up
//! (scenario, vessel data, the same [`ClosedLoop`] as `dp simulate`, the node and the
//! monitoring ports), the WaitSet helper, the start-up barrier, status and latency reports, and
//! the end of a run.

use crate::isolation::RunIpc;
use crate::latency::LatencySet;
use crate::ports::{In, Out, Svc, node};
use anyhow::{Context, Result, anyhow, bail};
use dp_config::ScenarioBundle;
use dp_config::data::DataDir;
use dp_model::plant::VesselData;
use dp_msgs::{Channel, FixedText, Latency, LatencySource, ProcessState, Role, RunCommand, RunControl, Status};
use dp_sim::ClosedLoop;
use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::*;
use iceoryx2::waitset::WaitSetRunResult;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

/// How the plant releases ticks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Mode {
    /// As fast as the pipeline goes: each tick starts when the previous one is complete.
    Lockstep,
    /// On a wall-clock grid at `--speed` times real time.
    Paced,
}

impl Mode {
    pub fn name(self) -> &'static str {
        match self {
            Mode::Lockstep => "lockstep",
            Mode::Paced => "paced",
        }
    }
}

/// How a process waits for its next input.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Waiting {
    /// Block in the WaitSet until the input's event arrives.
    Block,
    /// Poll the input for a bounded time first, then block.
    SpinThenBlock,
    /// Busy-poll the input (giving the CPU away with `sched_yield` between polls) and block
    /// only when a status report is due or the run ends.
    Spin,
}

impl Waiting {
    pub fn name(self) -> &'static str {
        match self {
            Waiting::Block => "block",
            Waiting::SpinThenBlock => "spin-then-block",
            Waiting::Spin => "spin",
        }
    }
}

/// How a process polls its input before it blocks ([`Attached::wait_for`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Poll {
    /// Longest poll; then the process blocks (the wait's timeout also ends the poll).
    pub budget: Duration,
    /// Give the CPU away between polls (`sched_yield`) instead of a spin-loop hint: with more
    /// pollers than CPUs, the process that has work then gets a CPU within microseconds
    /// instead of at the next scheduler tick.
    pub yield_cpu: bool,
}

impl Poll {
    /// The poll of a waiting mode: spin-then-block polls `spin_us` with a spin-loop hint, spin
    /// polls until the wait's timeout with `sched_yield`; block does not poll.
    pub fn of(waiting: Waiting, spin_us: u64) -> Option<Poll> {
        match waiting {
            Waiting::Block => None,
            Waiting::SpinThenBlock => (spin_us > 0).then(|| Poll {
                budget: Duration::from_micros(spin_us),
                yield_cpu: false,
            }),
            Waiting::Spin => Some(Poll {
                budget: Duration::MAX,
                yield_cpu: true,
            }),
        }
    }
}

/// The command line of a pipeline process (set by `dp run`; not meant for people).
#[derive(clap::Parser, Debug, Clone)]
#[command(about = "A process of the dp pipeline; started by `dp run`, which passes these options")]
pub struct ChildArgs {
    /// Scenario file.
    #[arg(long)]
    pub scenario: PathBuf,
    /// The run's iceoryx2 file prefix.
    #[arg(long)]
    pub ipc_prefix: String,
    /// The run's iceoryx2 root directory.
    #[arg(long)]
    pub ipc_root: PathBuf,
    /// Seed of the random streams.
    #[arg(long)]
    pub seed: u64,
    /// Control ticks of the run.
    #[arg(long)]
    pub ticks: u64,
    #[arg(long, value_enum, default_value = "lockstep")]
    pub mode: Mode,
    /// Paced mode: simulated seconds per wall-clock second.
    #[arg(long, default_value_t = 1.0)]
    pub speed: f64,
    #[arg(long, value_enum, default_value = "block")]
    pub waiting: Waiting,
    /// Spin-then-block: how long to poll before blocking (µs).
    #[arg(long, default_value_t = 50)]
    pub spin_us: u64,
    /// S-175 data directory.
    #[arg(long)]
    pub data_dir: Option<PathBuf>,
    /// Observer gain file instead of the scenario's.
    #[arg(long)]
    pub gains: Option<PathBuf>,
    /// Test hook: panic when tick N is handled.
    #[arg(long, hide = true)]
    pub fail_at_tick: Option<u64>,
}

impl ChildArgs {
    /// The poll before blocking, if the process polls (spin-then-block, spin).
    pub fn spin(&self) -> Option<Poll> {
        Poll::of(self.waiting, self.spin_us)
    }
}

/// Ports every process has: its node, status and latency out, run control in.
pub struct Common {
    pub role: Role,
    pub node: Node<Svc>,
    pub status: Out<Status>,
    pub latency: Out<Latency>,
    pub control: In<RunControl>,
}

/// Progress and monitoring state of a process.
pub struct Monitor {
    pub role: Role,
    pub pid: u32,
    pub lat: LatencySet,
    /// Last tick handled.
    pub tick: u64,
    pub overruns: u64,
    next_report_ns: u64,
}

/// Wall-clock interval of status and latency reports.
pub const REPORT_NS: u64 = 1_000_000_000;
/// How long a process waits for `Start` after reporting ready.
pub const START_TIMEOUT: Duration = Duration::from_secs(120);
/// How long a finished process waits for the launcher's `Stop` before leaving on its own.
pub const EXIT_TIMEOUT: Duration = Duration::from_secs(30);

impl Monitor {
    pub fn new(role: Role, sources: &[LatencySource]) -> Self {
        Self {
            role,
            pid: std::process::id(),
            lat: LatencySet::new(sources),
            tick: 0,
            overruns: 0,
            next_report_ns: dp_msgs::monotonic_ns() + REPORT_NS,
        }
    }

    pub fn status(&self, c: &Common, state: ProcessState, message: &str) -> Result<()> {
        c.status.send(Status {
            role: self.role,
            pid: self.pid,
            state,
            tick: self.tick,
            overruns: self.overruns,
            message: FixedText::new(message),
        })
    }

    /// Time until the next report is due.
    pub fn due_in(&self) -> Duration {
        Duration::from_nanos(self.next_report_ns.saturating_sub(dp_msgs::monotonic_ns()))
    }

    /// Sends the interval histograms and a `Running` status when a second has passed.
    pub fn maybe_report(&mut self, c: &Common) -> Result<()> {
        let now = dp_msgs::monotonic_ns();
        if now < self.next_report_ns {
            return Ok(());
        }
        self.next_report_ns = now + REPORT_NS;
        self.report(c, ProcessState::Running, "")
    }

    /// Sends the histograms now and a status.
    pub fn report(&mut self, c: &Common, state: ProcessState, message: &str) -> Result<()> {
        self.lat.flush(&c.latency, self.tick)?;
        self.status(c, state, message)
    }
}

/// Everything a process builds before the barrier.
pub struct Child {
    pub args: ChildArgs,
    pub bundle: ScenarioBundle,
    pub lp: ClosedLoop,
    pub common: Common,
    pub mon: Monitor,
}

impl Child {
    /// Loads the scenario, builds the closed loop exactly as `dp simulate` does (so initial
    /// bias and integrator match), creates the node and the common ports.
    pub fn start(role: Role, args: ChildArgs, sources: &[LatencySource]) -> Result<Self> {
        crate::sys::trace(role.name(), "start");
        let bundle =
            ScenarioBundle::load_with_gains(&args.scenario, args.gains.as_deref()).map_err(|e| anyhow!("{e}"))?;
        let dir = DataDir::resolve(args.data_dir.as_deref()).map_err(|e| anyhow!("{e}"))?;
        let data = VesselData::load(&dir, &bundle.vessel).map_err(|e| anyhow!("{e}"))?;
        let lp = ClosedLoop::new(&bundle, &data, args.seed).map_err(|e| anyhow!("{e}"))?;
        crate::sys::trace(role.name(), "closed loop built");
        let ipc = RunIpc::from_parts(&args.ipc_prefix, &args.ipc_root)?;
        // iceoryx2 handles SIGINT/SIGTERM here: a WaitSet returns a termination request and the
        // process leaves in order. The launcher owns the run's lifetime.
        let node = node(&ipc, role.name(), SignalHandlingMode::HandleTerminationRequests)?;
        let common = Common {
            role,
            status: Out::open(&node, Channel::Status)?,
            latency: Out::open(&node, Channel::Latency)?,
            control: In::open(&node, Channel::Control, true)?,
            node,
        };
        let mon = Monitor::new(role, sources);
        mon.status(&common, ProcessState::Starting, "ports created")?;
        crate::sys::trace(role.name(), "common ports created");
        Ok(Self {
            args,
            bundle,
            lp,
            common,
            mon,
        })
    }
}

/// Panics at the test hook's tick.
pub fn fail_hook(args: &ChildArgs, role: Role, tick: u64) {
    if args.fail_at_tick == Some(tick) {
        panic!("{}: --fail-at-tick {tick} reached (test hook)", role.name());
    }
}

/// Why a wait returned.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wake {
    /// One or more listeners fired (their notifications are consumed).
    Events,
    /// The timeout passed.
    Timeout,
    /// SIGINT or SIGTERM (processes that let iceoryx2 handle them).
    Terminate,
}

/// A WaitSet of a process with its listeners attached.
pub struct Attached<'ws, 'l> {
    pairs: Vec<(iceoryx2::waitset::WaitSetGuard<'ws, 'l, Svc>, &'l Listener<Svc>)>,
    ws: &'ws WaitSet<Svc>,
}

pub fn waitset(signals: SignalHandlingMode) -> Result<WaitSet<Svc>> {
    WaitSetBuilder::new()
        .signal_handling_mode(signals)
        .create::<Svc>()
        .map_err(|e| anyhow!("creating a WaitSet: {e:?}"))
}

impl<'ws, 'l> Attached<'ws, 'l> {
    pub fn new(ws: &'ws WaitSet<Svc>, listeners: &[&'l Listener<Svc>]) -> Result<Self> {
        let mut pairs = Vec::new();
        for l in listeners {
            let g = ws
                .attach_notification(*l)
                .map_err(|e| anyhow!("attaching a listener to the WaitSet: {e:?}"))?;
            pairs.push((g, *l));
        }
        Ok(Self { pairs, ws })
    }

    /// Blocks until a listener fires or `timeout` passes; consumes the notifications of the
    /// listeners that fired (the caller then drains all samples: one notification may stand
    /// for several samples, and several for one).
    pub fn wait(&self, timeout: Option<Duration>) -> Result<Wake> {
        let mut fired = false;
        let r = self
            .ws
            .wait_and_process_once_with_timeout(
                |id| {
                    for (g, l) in &self.pairs {
                        if id.has_event_from(g) {
                            fired = true;
                            let _ = l.try_wait(|_| {});
                        }
                    }
                    CallbackProgression::Continue
                },
                timeout.unwrap_or(Duration::MAX),
            )
            .map_err(|e| anyhow!("waiting in the WaitSet: {e:?}"))?;
        Ok(match r {
            WaitSetRunResult::Interrupt | WaitSetRunResult::TerminationRequest => Wake::Terminate,
            _ if fired => Wake::Events,
            _ => Wake::Timeout,
        })
    }
}

impl Attached<'_, '_> {
    /// Like [`Attached::wait`], but with `spin` first polls `ready` (e.g. "the input has a
    /// sample") for its budget and returns at once when it turns true, before blocking for
    /// what is left of `timeout`. The notification that goes with such a sample is consumed by
    /// a later wait (until then the sender's `notify` is a no-op: no system call).
    pub fn wait_for(&self, timeout: Option<Duration>, spin: Option<Poll>, ready: impl Fn() -> bool) -> Result<Wake> {
        let mut timeout = timeout;
        if let Some(spin) = spin {
            let start = std::time::Instant::now();
            let limit = timeout.map_or(spin.budget, |t| t.min(spin.budget));
            loop {
                if ready() {
                    return Ok(Wake::Events);
                }
                let spent = start.elapsed();
                if spent >= limit {
                    timeout = timeout.map(|t| t.saturating_sub(spent));
                    break;
                }
                if spin.yield_cpu {
                    std::thread::yield_now();
                } else {
                    std::hint::spin_loop();
                }
            }
        }
        self.wait(timeout)
    }
}

/// Reports ready and waits for the launcher's `Start` (true) or a `Stop` (false).
pub fn barrier(c: &Common, mon: &mut Monitor, att: &Attached) -> Result<bool> {
    mon.status(c, ProcessState::Ready, "waiting for start")?;
    crate::sys::trace(c.role.name(), "ready");
    let deadline = dp_msgs::monotonic_ns() + START_TIMEOUT.as_nanos() as u64;
    loop {
        let mut verdict = None;
        c.control.drain(|m| match m.command {
            RunCommand::Start => verdict = verdict.or(Some(true)),
            RunCommand::Stop => verdict = Some(false),
            _ => {}
        })?;
        if let Some(v) = verdict {
            if v {
                mon.status(c, ProcessState::Running, "started")?;
            }
            return Ok(v);
        }
        let now = dp_msgs::monotonic_ns();
        if now >= deadline {
            bail!("no Start from dp run within {} s", START_TIMEOUT.as_secs());
        }
        if att.wait(Some(Duration::from_nanos(deadline - now)))? == Wake::Terminate {
            bail!("terminated by a signal before the start");
        }
    }
}

/// Run-control commands seen in one drain.
#[derive(Debug, Default, Clone)]
pub struct Commands {
    pub stop: bool,
    pub other: Vec<RunControl>,
}

pub fn commands(c: &Common) -> Result<Commands> {
    let mut out = Commands::default();
    c.control.drain(|m| match m.command {
        RunCommand::Stop => out.stop = true,
        RunCommand::Start => {}
        _ => out.other.push(*m),
    })?;
    Ok(out)
}

/// After the last tick: reports `Finished` and waits for the launcher's `Stop` (so every
/// sample is read before this process's ports go), at most [`EXIT_TIMEOUT`].
pub fn finish(c: &Common, mon: &mut Monitor, att: &Attached, message: &str, stop_seen: bool) -> Result<()> {
    mon.report(c, ProcessState::Finished, message)?;
    crate::sys::trace(c.role.name(), "finished");
    if stop_seen {
        return Ok(());
    }
    let deadline = dp_msgs::monotonic_ns() + EXIT_TIMEOUT.as_nanos() as u64;
    loop {
        if commands(c)?.stop {
            return Ok(());
        }
        let now = dp_msgs::monotonic_ns();
        if now >= deadline {
            return Ok(());
        }
        if att.wait(Some(Duration::from_nanos(deadline - now)))? == Wake::Terminate {
            return Ok(());
        }
    }
}

/// What a downstream role (sensors, observer, controller) does after a batch of ticks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Between {
    /// An input arrived (or a report is due): handle the next batch.
    Next,
    /// All `total` ticks are done: leave the loop and [`finish`].
    Done,
    /// The launcher sent Stop: [`finish`] with `stop_seen`.
    Stop,
}

/// The part of a downstream role's loop between batches of ticks: the run-control commands
/// (Stop ends the loop), the ~1 Hz status and latency report, and the wait for the next input
/// (`ready` says whether the waking input has a sample; `spin` as in [`Attached::wait_for`]).
/// A terminating signal is an error.
pub fn between_ticks(
    c: &Common,
    mon: &mut Monitor,
    att: &Attached,
    k: u64,
    total: u64,
    spin: Option<Poll>,
    ready: impl Fn() -> bool,
) -> Result<Between> {
    if commands(c)?.stop {
        return Ok(Between::Stop);
    }
    mon.maybe_report(c)?;
    if k == total {
        return Ok(Between::Done);
    }
    if att.wait_for(Some(mon.due_in()), spin, ready)? == Wake::Terminate {
        bail!("terminated by a signal");
    }
    Ok(Between::Next)
}

/// Longest wait for an input that causality says is already on its way ([`await_queued`]).
pub const QUEUED_WAIT: Duration = Duration::from_secs(1);

/// Calls `fill` (which drains a queue and says whether the wanted sample is there now) until it
/// returns true, at most [`QUEUED_WAIT`]; false if it never did. Between tries it yields the
/// CPU for the first 200 µs (the sample is normally a few µs away), then sleeps 100 µs per try,
/// so a sample that never comes costs no busy CPU while the run notices why.
///
/// For the inputs a process reads without a wake-up (the observer's Ctl_{k−1} and Truth_k, the
/// controller's Truth_k): they were *sent* before the sample that woke the process, but a
/// publisher delivers a sample to its subscribers one after the other. Truth_k reaches
/// dp-sensors first; on two CPUs (spin mode), or when the plant is preempted in the middle of its
/// send, dp-sensors can publish Meas_k and dp-observer receive it before the plant has put
/// Truth_k into the observer's queue. The sample is then a few µs away, not missing.
pub fn await_queued(mut fill: impl FnMut() -> Result<bool>) -> Result<bool> {
    if fill()? {
        return Ok(true);
    }
    let start = std::time::Instant::now();
    while start.elapsed() < QUEUED_WAIT {
        if start.elapsed() < Duration::from_micros(200) {
            std::thread::yield_now();
        } else {
            std::thread::sleep(Duration::from_micros(100));
        }
        if fill()? {
            return Ok(true);
        }
    }
    Ok(false)
}

/// Checks that a lockstep input carries exactly the expected tick.
pub fn expect_tick(what: &str, got: u64, want: u64) -> Result<()> {
    if got != want {
        bail!("lockstep violated: expected {what} of tick {want}, received tick {got}");
    }
    Ok(())
}

/// The `main` of a pipeline process: parse the options, run the role, report a failure on the
/// status channel and stderr (naming the process), and exit non-zero on error.
pub fn main(role: Role, run: fn(&mut Child) -> Result<()>, sources: &[LatencySource]) -> ExitCode {
    use clap::Parser;
    let args = ChildArgs::parse();
    let mut child = match Child::start(role, args, sources).with_context(|| format!("{} start-up", role.name())) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("{}: error: {e:#}", role.name());
            return ExitCode::FAILURE;
        }
    };
    match run(&mut child) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            let msg = format!("{e:#}");
            let _ = child.mon.report(&child.common, ProcessState::Failed, &msg);
            eprintln!("{}: error at tick {}: {msg}", role.name(), child.mon.tick);
            ExitCode::FAILURE
        }
    }
}
