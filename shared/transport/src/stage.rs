//! What every stage of a run has, whoever wrote it: its command line from `dp run`, its node
//! with the monitoring ports (status, latency, run control), progress and ~1 Hz reports, the
//! start-up barrier, the inputs it reads without a wake-up, and the end of a run.
//! `docs/protocol.md` gives the same for an outside process.

use crate::isolation::RunIpc;
use crate::latency::LatencySet;
use crate::ports::{In, Out, Stamped, Svc, node};
pub use crate::wait::Waiting;
use crate::wait::{Attached, Poll, Wake};
use anyhow::{Result, bail};
use dp_msgs::{
    Channel, FixedText, Latency, LatencySource, Limits, ProcessState, Refused, Role, RunCommand, RunControl, Status,
};
use iceoryx2::prelude::*;
use std::collections::VecDeque;
use std::path::PathBuf;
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

/// The transport part of a stage's command line (given by `dp run`): the run's identity, the
/// tick count, the mode and the waiting strategy.
#[derive(clap::Args, Debug, Clone)]
pub struct StageArgs {
    /// The run's iceoryx2 file prefix.
    #[arg(long)]
    pub ipc_prefix: String,
    /// The run's iceoryx2 root directory.
    #[arg(long)]
    pub ipc_root: PathBuf,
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
    /// Real time: `SCHED_FIFO` at this priority (1–99) and all memory locked, before the
    /// barrier (docs/benchmarks.md, "Real-time latency"). 0: off.
    #[arg(long, default_value_t = 0)]
    pub rt_priority: i32,
    /// Paced mode: block until this many µs before the input is expected (the last interval
    /// after the last arrival; the leader: its release time, and the last round trip after it),
    /// then poll for at most twice that. 0: off.
    #[arg(long, default_value_t = 0)]
    pub anticipate_us: u64,
    /// Test hook: panic when tick N is handled.
    #[arg(long, hide = true)]
    pub fail_at_tick: Option<u64>,
}

impl StageArgs {
    /// The poll before blocking, if the process polls (spin-then-block, spin).
    pub fn spin(&self) -> Option<Poll> {
        Poll::of(self.waiting, self.spin_us)
    }

    /// Enters real time if asked (`--rt-priority`); what it did, for the status channel. A
    /// refusal by the system is a warning on stderr, not an error: the run goes on unprivileged.
    pub fn enter_realtime(&self, role: Role) -> Option<String> {
        if self.rt_priority <= 0 {
            return None;
        }
        let who = role.name();
        let mut done = Vec::new();
        match crate::sys::set_fifo(self.rt_priority) {
            Ok(()) => done.push(format!("SCHED_FIFO {}", self.rt_priority)),
            Err(e) => eprintln!(
                "{who}: warning: --rt: SCHED_FIFO {} refused ({e}); needs root, CAP_SYS_NICE or an rtprio limit (ulimit -r) — running without",
                self.rt_priority
            ),
        }
        match crate::sys::lock_memory(512 * 1024) {
            Ok(()) => done.push("memory locked".to_string()),
            Err(e) => eprintln!(
                "{who}: warning: --rt: mlockall refused ({e}); needs CAP_IPC_LOCK or a memlock limit (ulimit -l) — running without"
            ),
        }
        Some(if done.is_empty() {
            "real time refused by the system".into()
        } else {
            format!("real time: {}", done.join(", "))
        })
    }

    /// Panics at the test hook's tick.
    pub fn fail_hook(&self, role: Role, tick: u64) {
        if self.fail_at_tick == Some(tick) {
            panic!("{}: --fail-at-tick {tick} reached (test hook)", role.name());
        }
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
    /// Set while the stage runs on a fallback in place of a refused input: reported as
    /// `Degraded` with this message instead of `Running`.
    pub degraded: Option<String>,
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
            degraded: None,
            next_report_ns: dp_msgs::monotonic_ns() + REPORT_NS,
        }
    }

    /// Sends a status; `Running` is sent as `Degraded` (with its message) while
    /// [`Monitor::degraded`] is set.
    pub fn status(&self, c: &Common, state: ProcessState, message: &str) -> Result<()> {
        let (state, message) = match (&self.degraded, state) {
            (Some(why), ProcessState::Running) => (ProcessState::Degraded, why.as_str()),
            _ => (state, message),
        };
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

impl Common {
    /// Joins the run as `role`: its node (iceoryx2 handles SIGINT/SIGTERM: a WaitSet returns a
    /// termination request and the process leaves in order; the launcher owns the run's
    /// lifetime) and the monitoring ports.
    pub fn join(role: Role, ipc: &RunIpc) -> Result<Self> {
        let node = node(ipc, role.name(), SignalHandlingMode::HandleTerminationRequests)?;
        Ok(Self {
            role,
            status: Out::open(&node, Channel::Status)?,
            latency: Out::open(&node, Channel::Latency)?,
            control: In::open(&node, Channel::Control, true)?,
            node,
        })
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

/// An input a stage reads without a wake-up: causality says its sample is queued when the
/// waking input's is, or a few µs away ([`await_queued`]). The queue is drained between ticks
/// even when its content is not yet needed, so that no publisher ever waits.
pub struct Side<T: Stamped> {
    input: In<T>,
    channel: Channel,
    limits: Limits,
    queue: VecDeque<T>,
}

impl<T: Stamped> Side<T> {
    /// Subscribes to `channel` (no listener); its samples are checked against `limits`.
    pub fn open(node: &Node<Svc>, channel: Channel, limits: Limits) -> Result<Self> {
        Ok(Self {
            input: In::open(node, channel, false)?,
            channel,
            limits,
            queue: VecDeque::new(),
        })
    }

    /// Moves every queued sample into this side's queue.
    pub fn drain(&mut self) -> Result<()> {
        let q = &mut self.queue;
        self.input.drain(|m| q.push_back(*m))?;
        Ok(())
    }

    /// The sample of tick `want`, sent before the `cause` of tick `at` that woke the stage:
    /// of that tick, and passing its check ([`Stamped::check`]), else refused.
    pub fn take(&mut self, want: u64, cause: &str, at: u64) -> Result<T> {
        await_queued(|| {
            if self.queue.is_empty() {
                self.drain()?;
            }
            Ok(!self.queue.is_empty())
        })?;
        match self.queue.pop_front() {
            Some(m) => {
                expect_tick(T::WHAT, m.tick(), want)?;
                m.check(&self.limits)
                    .map_err(|issue| Refused::new(T::WHAT, want, self.channel, issue))?;
                Ok(m)
            }
            None => bail!(
                "lockstep violated: {cause} of tick {at} arrived before {} of tick {want}",
                T::WHAT
            ),
        }
    }
}
