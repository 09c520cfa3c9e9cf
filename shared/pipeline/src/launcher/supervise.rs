//! The launcher's supervision of a run: the start-up barrier, the recording turns, the monitoring
//! of every process (a death is noticed by SIGCHLD through a signalfd in the same WaitSet, within
//! one wait, and named), run control from outside (Stop, SetSpeed), and the stop.

use super::LaunchOptions;
use super::spawn::{Proc, reap_exited, stopping};
use super::split::{Link, Plan, check_ports};
use crate::recorder::{Batch, LiveRecorder};
use anyhow::{Result, anyhow, bail};
use dp_msgs::{Channel, FixedText, GainAck, Latency, ProcessState, Role, RunCommand, RunControl, Status};
use dp_sim::run::GainChange;
use dp_transport::latency::LatencyTotals;
use dp_transport::ports::{In, Out, Services, Svc};
use dp_transport::stage::Mode;
use dp_transport::sys::{SignalFd, describe_exit, signal_name, trace};
use iceoryx2::prelude::*;
use std::time::{Duration, Instant};

/// How the error of a run stopped by SIGINT or SIGTERM begins.
pub const INTERRUPTED: &str = "interrupted by ";

/// How long the processes may take from spawn to the barrier.
pub const READY_TIMEOUT: Duration = Duration::from_secs(60);
/// How long the processes may take to leave after `Stop` before they are killed.
pub const STOP_GRACE: Duration = Duration::from_millis(1500);
/// How often the recorder drains the tick channels in a lockstep run: every 2 ms, about 20
/// ticks at the pipeline's lockstep rate, well inside the recorder's buffer of
/// [`Channel::recorder_buffer`] samples.
pub const RECORD_PERIOD: Duration = Duration::from_millis(2);

/// What the supervision learns.
#[derive(Default)]
pub struct RunState {
    pub error: Option<String>,
    /// What a process did in place of refusing an input (a `Degraded` status: the
    /// controller's dead reckoning), one line each, naming the process.
    pub fallbacks: Vec<String>,
    pub gain_changes: Vec<GainChange>,
    pub overruns: u64,
    pub latency: LatencyTotals,
    pub started: Option<Instant>,
    pub ended: Option<Instant>,
    /// Resident memory of the launcher and its processes, sampled while recording.
    pub memory: Option<dp_sim::memory::MemoryWatch>,
}

impl RunState {
    pub fn seconds(&self) -> f64 {
        match (self.started, self.ended) {
            (Some(a), Some(b)) => (b - a).as_secs_f64(),
            (Some(a), None) => a.elapsed().as_secs_f64(),
            _ => 0.0,
        }
    }

    /// Records the first failure (later ones are consequences) and the end time.
    pub fn fail(&mut self, msg: String) {
        if self.error.is_none() {
            self.error = Some(msg);
        }
        if self.ended.is_none() {
            self.ended = Some(Instant::now());
        }
    }
}

/// The launcher's monitoring and control ports.
pub struct LauncherPorts {
    status: In<Status>,
    latency: In<Latency>,
    ack: In<GainAck>,
    control_in: In<RunControl>,
    control: Out<RunControl>,
    status_out: Out<Status>,
}

impl LauncherPorts {
    pub fn open(n: &Node<Svc>) -> Result<Self> {
        Ok(Self {
            // A divergence or failure arrives with a status.
            status: In::open(n, Channel::Status, true)?,
            latency: In::open(n, Channel::Latency, true)?,
            ack: In::open(n, Channel::GainAck, true)?,
            control_in: In::open(n, Channel::Control, true)?,
            control: Out::open(n, Channel::Control)?,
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

/// One run's supervision.
pub struct Supervisor<'a, 'r> {
    pub opts: &'a LaunchOptions,
    pub services: &'a Services,
    pub ports: &'a LauncherPorts,
    pub procs: &'a mut [Proc],
    pub rec: LiveRecorder<'r>,
    pub state: &'a mut RunState,
    pub total: u64,
    pub control_hz: f64,
    phase: Phase,
    stop_deadline: Option<Instant>,
    seq: u64,
    speed: f64,
    plant_done: bool,
    next_status: Instant,
    spawned_at: Instant,
    /// A split run: this side's plan and the link to the other side.
    split: Option<(&'a Plan, &'a dyn Link)>,
    /// The other side reported its roles ready (and its ports checked).
    remote_ready: bool,
    /// The other side reported a failure (a role of its own died or failed, or it lost the link).
    remote_failed: Option<String>,
}

impl<'a, 'r> Supervisor<'a, 'r> {
    pub fn new(
        opts: &'a LaunchOptions,
        services: &'a Services,
        ports: &'a LauncherPorts,
        procs: &'a mut [Proc],
        rec: LiveRecorder<'r>,
        state: &'a mut RunState,
        total: u64,
        control_hz: f64,
    ) -> Self {
        Self {
            opts,
            services,
            ports,
            procs,
            rec,
            state,
            total,
            control_hz,
            phase: Phase::Starting,
            stop_deadline: None,
            seq: 0,
            speed: if opts.mode == Mode::Paced { opts.speed } else { 0.0 },
            plant_done: false,
            next_status: Instant::now() + Duration::from_secs(1),
            spawned_at: Instant::now(),
            split: None,
            remote_ready: false,
            remote_failed: None,
        }
    }

    /// The leading side of a split run: the barrier also waits for the other side's `Ready`
    /// (a `Launcher` status from the other host), and its failure or the link's stops the run.
    pub fn with_link(mut self, plan: &'a Plan, link: &'a dyn Link) -> Self {
        self.split = Some((plan, link));
        self
    }

    /// Why the other side of a split run or the link failed, if it did.
    fn remote_fault(&self) -> Option<String> {
        let (plan, link) = self.split?;
        let remote: Vec<&str> = plan.remote().into_iter().map(super::role_key).collect();
        if let Some(m) = &self.remote_failed {
            return Some(format!(
                "the other side of the split run ({}) failed: {m}",
                remote.join(", ")
            ));
        }
        link.fault()
            .map(|f| format!("lost the other side of the split run ({}): {f}", remote.join(", ")))
    }

    /// The supervision loop: barrier, recording, monitoring, stop. Returns Err only for
    /// launcher failures; a failed process is reported in `state.error`.
    pub fn run(mut self, sigfd: &SignalFd, progress: &mut dyn FnMut(u64, u64)) -> Result<()> {
        let ws = WaitSetBuilder::new()
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<Svc>()
            .map_err(|e| anyhow!("creating the launcher's WaitSet: {e:?}"))?;
        let sig_guard = ws
            .attach_notification(sigfd)
            .map_err(|e| anyhow!("attaching the signalfd: {e:?}"))?;
        let p = self.ports;
        let listeners = [
            p.status.listener().expect("wakes"),
            p.latency.listener().expect("wakes"),
            p.ack.listener().expect("wakes"),
            p.control_in.listener().expect("wakes"),
        ];
        let mut guards = Vec::new();
        for l in listeners {
            guards.push((
                ws.attach_notification(l)
                    .map_err(|e| anyhow!("attaching a listener: {e:?}"))?,
                l,
            ));
        }
        self.ports
            .status(ProcessState::Starting, 0, 0, "starting the pipeline processes")?;
        let record_period = self.record_period();
        loop {
            // One wait: a signal, a status, a latency report, an ack, run control, or the
            // recording period (rows are drained in batches).
            let timeout = match self.phase {
                Phase::Starting => Duration::from_millis(200),
                Phase::Running => record_period,
                Phase::Stopping => Duration::from_millis(50),
            };
            let mut signals = Vec::new();
            ws.wait_and_process_once_with_timeout(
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
            self.on_signals(&signals)?;
            self.reap(signals.contains(&libc::SIGCHLD))?;
            self.read_monitoring()?;
            self.read_control()?;
            self.record(progress)?;
            if self.phase == Phase::Running && Instant::now() >= self.next_status {
                self.next_status = Instant::now() + Duration::from_secs(1);
                self.ports
                    .status(ProcessState::Running, self.rec.rows(), self.state.overruns, "")?;
            }
            if self.advance(progress)? {
                break;
            }
        }
        self.wind_up()
    }

    /// Lockstep: [`RECORD_PERIOD`]. Paced: one tick's wall-clock period (as often as rows
    /// come), at least RECORD_PERIOD and at most 100 ms (the TUI's telemetry stays fresh).
    fn record_period(&self) -> Duration {
        match self.opts.mode {
            Mode::Lockstep => RECORD_PERIOD,
            Mode::Paced => Duration::from_secs_f64(
                (1.0 / (self.control_hz * self.opts.speed)).clamp(RECORD_PERIOD.as_secs_f64(), 0.1),
            ),
        }
    }

    fn send_control(&mut self, command: RunCommand, value: f64) -> Result<()> {
        self.seq += 1;
        self.ports.control.update_connections()?;
        self.ports.control.send(RunControl {
            seq: self.seq,
            command,
            value,
        })
    }

    /// Sends Stop once and gives the processes [`STOP_GRACE`] to leave.
    fn stop(&mut self) -> Result<()> {
        if self.phase != Phase::Stopping {
            self.phase = Phase::Stopping;
            self.stop_deadline = Some(Instant::now() + STOP_GRACE);
            self.send_control(RunCommand::Stop, 0.0)?;
        }
        Ok(())
    }

    /// SIGINT / SIGTERM stop the run in order (the run's error starts with [`INTERRUPTED`]).
    fn on_signals(&mut self, signals: &[i32]) -> Result<()> {
        for &s in signals {
            if s == libc::SIGINT || s == libc::SIGTERM {
                if self.phase != Phase::Stopping {
                    eprintln!("dp run: {} received: stopping the run in order", signal_name(s));
                    self.state.fail(format!(
                        "{INTERRUPTED}{} after {} of {} ticks",
                        signal_name(s),
                        self.rec.rows(),
                        self.total
                    ));
                }
                self.stop()?;
            }
        }
        Ok(())
    }

    /// Children that ended (SIGCHLD coalesces: look at all; while stopping also on timeouts).
    fn reap(&mut self, sigchld: bool) -> Result<()> {
        if !sigchld && self.phase != Phase::Stopping {
            return Ok(());
        }
        reap_exited(self.procs)
    }

    /// Status reports (ready, failed, the plant's overruns and end), latency histograms and
    /// gain acknowledgements.
    fn read_monitoring(&mut self) -> Result<()> {
        let (procs, state, plant_done) = (&mut *self.procs, &mut *self.state, &mut self.plant_done);
        let split = self.split.is_some();
        let (remote_ready, remote_failed) = (&mut self.remote_ready, &mut self.remote_failed);
        let me = std::process::id();
        let mut bad = None;
        self.ports.status.drain(|s| {
            if let Err(issue) = s.check() {
                bad.get_or_insert(format!(
                    "dp run: refused a status from pid {} on {}: {issue}",
                    s.pid,
                    Channel::Status.name()
                ));
                return;
            }
            // The other side's launcher (this one never reports Ready, nor Failed before the end).
            if split && s.role == Role::Launcher && s.pid != me {
                match s.state {
                    ProcessState::Ready => *remote_ready = true,
                    ProcessState::Failed if remote_failed.is_none() => {
                        *remote_failed = Some(s.message.as_str().to_string())
                    }
                    _ => {}
                }
            }
            if let Some(p) = procs.iter_mut().find(|p| p.role == s.role) {
                match s.state {
                    ProcessState::Ready => p.ready = true,
                    ProcessState::Failed => p.failed = Some(s.message.as_str().to_string()),
                    ProcessState::Degraded => {
                        let note = format!("{}: {}", p.role.name(), s.message.as_str());
                        if !state.fallbacks.contains(&note) {
                            state.fallbacks.push(note);
                        }
                    }
                    _ => {}
                }
                if s.role == Role::Plant {
                    state.overruns = state.overruns.max(s.overruns);
                    if s.state == ProcessState::Finished {
                        *plant_done = true;
                    }
                }
            }
        })?;
        if let Some(msg) = bad {
            eprintln!("{msg}");
            state.fail(msg);
            self.stop()?;
        }
        let state = &mut *self.state;
        self.ports.latency.drain(|m| state.latency.add(m))?;
        self.ports.ack.drain(|a| {
            if a.accepted == 1 {
                let about = format!("gain set version {} adopted from tick {}", a.version, a.tick);
                state.gain_changes.push(GainChange {
                    tick: a.tick,
                    version: a.version,
                    gains_toml: a.gains.gains.to_toml(&about),
                });
            }
        })?;
        Ok(())
    }

    /// Run control from outside (a TUI): Stop ends the run, SetSpeed is shown in telemetry.
    fn read_control(&mut self) -> Result<()> {
        let mut stop_cmd = false;
        let paced = self.opts.mode == Mode::Paced;
        let speed = &mut self.speed;
        self.ports.control_in.drain(|c| match c.command {
            RunCommand::Stop => stop_cmd = true,
            RunCommand::SetSpeed if c.value.is_finite() && c.value > 0.0 && paced => *speed = c.value,
            _ => {}
        })?;
        if stop_cmd && self.phase == Phase::Running {
            eprintln!("dp run: Stop received on {}: stopping the run", Channel::Control.name());
            self.state.fail(format!(
                "stopped by a Stop command after {} of {} ticks",
                self.rec.rows(),
                self.total
            ));
            self.stop()?;
        }
        Ok(())
    }

    /// One recording turn; a divergence stops the run.
    fn record(&mut self, progress: &mut dyn FnMut(u64, u64)) -> Result<()> {
        let every = (self.control_hz.round() as u64).max(1);
        let total = self.total;
        let mut each = |tick: u64| {
            if tick.is_multiple_of(every) {
                progress(tick + 1, total);
            }
        };
        let batch = self.rec.batch(self.speed, self.state.overruns, &mut each)?;
        if let Some(w) = self.state.memory.as_mut().filter(|w| w.due()) {
            let mut procs = vec![("dp run", std::process::id())];
            procs.extend(self.procs.iter().map(|p| (p.role.name(), p.pid)));
            w.sample(self.rec.rows(), &procs);
        }
        match batch {
            Batch::Written => {}
            Batch::Diverged(why) => {
                if self.state.error.is_none() {
                    eprintln!(
                        "dp run: dp-observer reports a divergence at tick {}: {why}",
                        self.rec.rows()
                    );
                }
                self.state.fail(why);
                self.stop()?;
            }
            Batch::Refused(why) => {
                let msg = format!(
                    "{why}; the run stopped: rows of ticks 0 to {} are kept",
                    self.rec.rows() as i64 - 1
                );
                if self.state.error.is_none() {
                    eprintln!("{msg}");
                }
                self.state.fail(msg);
                self.stop()?;
            }
        }
        Ok(())
    }

    /// The phase's checks; true when the run is over (every process has left).
    fn advance(&mut self, progress: &mut dyn FnMut(u64, u64)) -> Result<bool> {
        match self.phase {
            Phase::Starting => self.check_start()?,
            Phase::Running => self.check_running(progress)?,
            Phase::Stopping => {
                if stopping(self.procs, &mut self.stop_deadline) {
                    return Ok(true);
                }
            }
        }
        Ok(false)
    }

    /// The barrier: every process ready (then Start), one dead, or the timeout.
    fn check_start(&mut self) -> Result<()> {
        if let Some(msg) = self.remote_fault() {
            eprintln!("dp run: {msg}");
            self.state.fail(format!("{msg} during start-up"));
            self.stop()?;
        } else if let Some(p) = self.procs.iter().find(|p| p.exit.is_some()) {
            let why = p.failed.clone().map(|m| format!(": {m}")).unwrap_or_default();
            let msg = format!(
                "{} {} during start-up{why}",
                p.name(),
                describe_exit(p.exit.as_ref().expect("exited"))
            );
            self.state.fail(msg);
            self.stop()?;
        } else if self.procs.iter().all(|p| p.ready) && (self.split.is_none() || self.remote_ready) {
            match self.split {
                Some((plan, _)) => check_ports(self.services, &plan.ports)?,
                None => check_barrier(self.services)?,
            }
            // Every subscriber exists now: connect and release tick 0.
            self.send_control(RunCommand::Start, 0.0)?;
            trace("dp run", "start sent");
            self.ports.status(ProcessState::Running, 0, 0, "started")?;
            self.state.started = Some(Instant::now());
            self.phase = Phase::Running;
        } else if self.spawned_at.elapsed() > READY_TIMEOUT {
            let mut waiting: Vec<String> = self.procs.iter().filter(|p| !p.ready).map(Proc::name).collect();
            if let Some((plan, _)) = self.split
                && !self.remote_ready
            {
                let remote: Vec<&str> = plan.remote().into_iter().map(super::role_key).collect();
                waiting.push(format!("the other side of the split run ({})", remote.join(", ")));
            }
            self.state.fail(format!(
                "start-up barrier: no ready report within {} s from {}",
                READY_TIMEOUT.as_secs(),
                waiting.join(", ")
            ));
            self.stop()?;
        }
        Ok(())
    }

    /// The run: complete, a process dead (named, with the rows kept), or one reporting failure.
    fn check_running(&mut self, progress: &mut dyn FnMut(u64, u64)) -> Result<()> {
        let rows = self.rec.rows();
        if rows >= self.total && self.plant_done {
            self.state.ended = Some(Instant::now());
            trace("dp run", "all rows recorded");
            progress(self.total, self.total);
            return self.stop();
        }
        let msg = if let Some(m) = self.remote_fault() {
            format!(
                "{m}; the run stopped during tick {rows}: rows of ticks 0 to {} are kept",
                rows as i64 - 1
            )
        } else if let Some(p) = self.procs.iter().find(|p| p.exit.is_some()) {
            let why = p
                .failed
                .clone()
                .map(|m| format!(" after reporting: {m}"))
                .unwrap_or_default();
            format!(
                "{} {} during tick {rows}{why}; the run stopped: rows of ticks 0 to {} are kept",
                p.name(),
                describe_exit(p.exit.as_ref().expect("exited")),
                rows as i64 - 1
            )
        } else if let Some(p) = self
            .procs
            .iter()
            .find(|p| p.failed.is_some() && p.role != Role::Observer)
        {
            // A process reported a failure and is about to exit: name it now.
            format!("{} failed: {}", p.name(), p.failed.clone().unwrap_or_default())
        } else {
            return Ok(());
        };
        eprintln!("dp run: {msg}");
        self.state.fail(msg);
        self.stop()
    }

    /// After every process left: the rows and reports still queued, exit codes, the final status.
    fn wind_up(self) -> Result<()> {
        let state = self.state;
        if state.ended.is_none() {
            state.ended = Some(Instant::now());
        }
        let mut rec = self.rec;
        rec.flush()?;
        self.ports.status.drain(|s| {
            if s.check().is_ok() && s.role == Role::Plant {
                state.overruns = state.overruns.max(s.overruns);
            }
        })?;
        self.ports.latency.drain(|m| state.latency.add(m))?;
        for p in self.procs.iter() {
            let st = p.exit.as_ref().expect("all exited");
            if !st.success() && state.error.is_none() {
                state.fail(format!("{} {} at the end of the run", p.name(), describe_exit(st)));
            }
        }
        let rows = rec.rows();
        match &state.error {
            None => self
                .ports
                .status(ProcessState::Finished, rows, state.overruns, "run complete"),
            Some(e) => self.ports.status(ProcessState::Failed, rows, state.overruns, e),
        }
    }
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
