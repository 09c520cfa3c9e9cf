//! The one tick loop of every stage: wait for input k, check it is k, record its hop latency,
//! step, publish output k, and between ticks the run-control commands, the ~1 Hz reports and the
//! wait. A role plugs one [`Stage`] into [`drive`]; the loop is written once.
//!
//! Two kinds of stage:
//! - a **follower** (sensors, observer, controller) answers input k with output k and ends when
//!   it has handled `ticks` inputs;
//! - the **leader** (the plant) publishes output 0 before any input ([`Stage::lead`]) and answers
//!   input k with output k + 1. Its releases are gated: in lockstep as soon as input k is
//!   handled, in paced mode on the [`Pacer`]'s grid (SetSpeed, Pause and Resume act on it). It
//!   records the round trip from its release of tick k to input k ([`Stage::ROUND_TRIP`]).

use crate::latency::LatencySet;
use crate::pacer::{MAX_SPEED, Pacer, Release};
use crate::ports::{In, Out, Stamped, Svc};
use crate::stage::{Common, Mode, Monitor, StageArgs, barrier, commands, expect_tick, finish};
use crate::wait::{Attached, Wake, waitset};
use anyhow::{Result, bail};
use dp_msgs::{Channel, LatencySource, Limits, ProcessState, Refused, RunCommand, RunControl};
use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::SignalHandlingMode;

/// One role's step.
pub trait Stage {
    /// The input that wakes the stage, one sample per tick.
    type In: Stamped;
    /// What it publishes, one sample per tick.
    type Out: Stamped;
    const INPUT: Channel;
    const OUTPUT: Channel;
    /// The latency source of the input's hop (receive time minus the send stamp).
    const HOP: LatencySource;
    /// The leader's round trip (release of tick k to the receipt of input k).
    const ROUND_TRIP: Option<LatencySource> = None;
    /// Whether the stage has a safe answer to a waking input that fails its check (the
    /// controller's dead reckoning on its last valid estimate): its step then gets the input
    /// with [`StepCx::refused`] set. Otherwise the refusal ends the stage with an error that
    /// names the sender, the channel, the field and the tick, as a wrong tick does.
    const HOLDS_BAD_INPUT: bool = false;

    /// The bounds the stage's inputs are checked against ([`Stamped::check`]).
    fn limits(&self) -> &Limits;

    /// The leader's output of tick 0, published before any input, and the tick period; None
    /// for a follower.
    fn lead(&mut self) -> Option<Lead<Self::Out>> {
        None
    }

    /// Handles input `k`: the follower's output k, the leader's output k + 1.
    fn step(&mut self, k: u64, input: &Self::In, cx: &mut StepCx) -> Result<Flow<Self::Out>>;

    /// Between batches of inputs: drain the queues read without a wake-up (no publisher ever
    /// waits) and take what arrived on the stage's own wake-up channels.
    fn between(&mut self) -> Result<()> {
        Ok(())
    }

    /// Paced anticipation: called once per tick when the wait for input `k` turns from blocking
    /// into polling, shortly before the input is due. A stage whose step is cold after the
    /// tick's sleep (caches and TLB refilled by other work) runs its step here on a scratch copy
    /// of its state and discards the result, so the real step finds code and data warm. It must
    /// change nothing the real step reads and publish nothing: the run's values stay those of
    /// the lockstep run, bit for bit.
    fn warm(&mut self, _k: u64) {}
}

/// The leader's first output and the run's tick period.
pub struct Lead<O> {
    pub first: O,
    /// Simulated seconds per tick (the paced grid's period at speed 1).
    pub period_s: f64,
}

/// What a step has to hand while it runs.
pub struct StepCx<'a> {
    /// The process's histograms (a step records its own timings, e.g. the observer step).
    pub lat: &'a mut LatencySet,
    /// Why the waking input was refused, for a stage with [`Stage::HOLDS_BAD_INPUT`].
    pub refused: Option<&'a Refused>,
    /// The fallback the stage runs on, if any ([`Monitor::degraded`]): reported as a
    /// `Degraded` status while set.
    pub degraded: &'a mut Option<String>,
    /// A message the step wants said now: the driver prints it on stderr (naming the process)
    /// and sends it as a status.
    pub note: Option<String>,
}

/// What a step decided.
pub enum Flow<O> {
    /// Publish this output (the leader: release it when the grid says).
    Publish(O),
    /// End the stage at this tick: publish `output` if any, report `failed` as a Failed status
    /// if any, and finish with `message`.
    End {
        output: Option<O>,
        failed: Option<String>,
        message: String,
    },
}

/// How the stage's outputs are released.
enum Gate {
    /// A follower publishes output k as soon as it has it.
    Follow,
    /// The leader in lockstep: tick k + 1 as soon as input k is handled.
    Lockstep,
    Paced(Pacer),
}

impl Gate {
    /// SetSpeed / Pause / Resume before the release of tick `next`.
    fn control(&mut self, c: &Common, mon: &mut Monitor, cmd: &RunControl, next: u64) -> Result<()> {
        let now = dp_msgs::monotonic_ns();
        let pacer = match self {
            Gate::Follow => return Ok(()),
            Gate::Lockstep => {
                return mon.status(
                    c,
                    ProcessState::Running,
                    &format!("{:?} ignored: the run is lockstep", cmd.command),
                );
            }
            Gate::Paced(p) => p,
        };
        match cmd.command {
            RunCommand::SetSpeed => {
                let s = cmd.value;
                if s.is_finite() && s > 0.0 && s <= MAX_SPEED {
                    pacer.set_speed(s, next, now);
                    mon.status(c, ProcessState::Running, &format!("speed {s}x from tick {next}"))
                } else {
                    mon.status(
                        c,
                        ProcessState::Running,
                        &format!("SetSpeed {s} refused: the speed must be in (0, {MAX_SPEED}]"),
                    )
                }
            }
            RunCommand::Pause => {
                pacer.paused = true;
                mon.status(c, ProcessState::Running, &format!("paused before tick {next}"))
            }
            RunCommand::Resume => {
                if pacer.paused {
                    pacer.resume(next, now);
                }
                mon.status(c, ProcessState::Running, &format!("resumed at tick {next}"))
            }
            RunCommand::Start | RunCommand::Stop => Ok(()),
        }
    }
}

/// Runs `stage` for the run's ticks: opens its input and output, attaches the input, run control
/// and `wakers` (the stage's own wake-up channels, e.g. the observer's gain updates) to one
/// WaitSet, passes the start-up barrier, then loops until the last tick, a Stop, or the stage
/// ends. Returns after [`finish`]; an error names what went wrong (the caller reports it).
pub fn drive<S: Stage>(
    stage: &mut S,
    c: &Common,
    mon: &mut Monitor,
    args: &StageArgs,
    wakers: &[&Listener<Svc>],
) -> Result<()> {
    let input = In::<S::In>::open(&c.node, S::INPUT, true)?;
    let output = Out::<S::Out>::open(&c.node, S::OUTPUT)?;
    let ws = waitset(SignalHandlingMode::HandleTerminationRequests)?;
    let mut listeners = vec![input.listener().expect("wakes"), c.control.listener().expect("wakes")];
    listeners.extend_from_slice(wakers);
    let att = Attached::new(&ws, &listeners)?;
    let lead = stage.lead();
    let paced = args.mode == Mode::Paced;
    if lead.is_some() && paced {
        crate::pacer::check_speed("--speed", args.speed).map_err(anyhow::Error::msg)?;
    }
    if let Some(msg) = args.enter_realtime(c.role) {
        mon.status(c, ProcessState::Starting, &msg)?;
    }
    if !barrier(c, mon, &att)? {
        return finish(c, mon, &att, "stopped before the start", true);
    }
    let mut l = Loop::new(stage, c, mon, args, &input, &output, &att, lead);
    let end = loop {
        if let Some(end) = l.turn()? {
            break end;
        }
    };
    finish(c, l.mon, &att, &end.message, end.stop_seen)
}

/// How the loop ended: [`finish`]'s message, and whether a Stop was seen.
struct End {
    message: String,
    stop_seen: bool,
}

impl End {
    fn done(message: String) -> Option<End> {
        Some(End {
            message,
            stop_seen: false,
        })
    }
}

/// The tick loop's state between turns.
struct Loop<'a, 'w, S: Stage> {
    stage: &'a mut S,
    c: &'a Common,
    mon: &'a mut Monitor,
    args: &'a StageArgs,
    input: &'a In<S::In>,
    output: &'a Out<S::Out>,
    att: &'a Attached<'w, 'w>,
    leads: bool,
    total: u64,
    gate: Gate,
    /// Next input expected; the leader's send stamp of the output it awaits the answer to.
    k: u64,
    released: Option<u64>,
    /// The leader's next output, waiting for its release.
    pending: Option<S::Out>,
    /// Paced anticipation (ns before an input is due to start polling; 0: off).
    anticipate: u64,
    /// When the next input is expected: a follower's last arrival and the interval before it;
    /// the leader's last round trip.
    last_arrival: Option<u64>,
    interval: Option<u64>,
    round_trip: Option<u64>,
    /// The tick whose input the stage last warmed up for.
    warmed: Option<u64>,
}

impl<'a, 'w, S: Stage> Loop<'a, 'w, S> {
    fn new(
        stage: &'a mut S,
        c: &'a Common,
        mon: &'a mut Monitor,
        args: &'a StageArgs,
        input: &'a In<S::In>,
        output: &'a Out<S::Out>,
        att: &'a Attached<'w, 'w>,
        lead: Option<Lead<S::Out>>,
    ) -> Self {
        let leads = lead.is_some();
        let paced = args.mode == Mode::Paced;
        let tick_ns = lead.as_ref().map_or(0.0, |l| l.period_s * 1e9);
        let gate = match (leads, paced) {
            (false, _) => Gate::Follow,
            (true, false) => Gate::Lockstep,
            (true, true) => Gate::Paced(Pacer::new(args.speed, tick_ns, dp_msgs::monotonic_ns())),
        };
        let anticipate = if paced { args.anticipate_us * 1000 } else { 0 };
        Loop {
            stage,
            c,
            mon,
            args,
            input,
            output,
            att,
            leads,
            total: args.ticks,
            gate,
            k: 0,
            released: None,
            pending: lead.map(|l| l.first),
            anticipate,
            last_arrival: None,
            interval: None,
            round_trip: None,
            warmed: None,
        }
    }

    /// One turn: the queued inputs, the commands, the leader's release, the report and the
    /// wait. Some(end) when the stage is done.
    fn turn(&mut self) -> Result<Option<End>> {
        if let Some(end) = self.take_inputs()? {
            return Ok(Some(end));
        }
        self.stage.between()?;
        let cmds = commands(self.c)?;
        if cmds.stop {
            let message = if self.leads {
                format!("stopped after tick {}", self.k.saturating_sub(1))
            } else {
                format!("stopped at tick {}", self.k)
            };
            return Ok(Some(End {
                message,
                stop_seen: true,
            }));
        }
        let next = if self.released.is_some() { self.k + 1 } else { self.k };
        for cmd in &cmds.other {
            self.gate.control(self.c, self.mon, cmd, next)?;
        }
        let mut timeout = self.mon.due_in();
        if self.released.is_none() {
            match self.release(&mut timeout)? {
                Released::Done => return Ok(End::done(self.done_message())),
                Released::Again => return Ok(None),
                Released::Wait => {}
            }
        }
        self.mon.maybe_report(self.c)?;
        self.wait(timeout)?;
        Ok(None)
    }

    /// Inputs: a follower takes every queued one, the leader the answer to its release.
    fn take_inputs(&mut self) -> Result<Option<End>> {
        while (!self.leads || self.released.is_some()) && self.k < self.total {
            let Some(x) = self.input.next()? else { break };
            if let Some(end) = self.handle(&x)? {
                return Ok(Some(end));
            }
            self.k += 1;
        }
        Ok(None)
    }

    /// Input k: its tick and bounds checked, its hop (and the leader's round trip) recorded,
    /// the step, and its output published or held for release.
    fn handle(&mut self, x: &S::In) -> Result<Option<End>> {
        let k = self.k;
        let now = dp_msgs::monotonic_ns();
        if let Some(prev) = self.last_arrival {
            self.interval = Some(now.saturating_sub(prev));
        }
        self.last_arrival = Some(now);
        expect_tick(S::In::WHAT, x.tick(), k)?;
        let refused = x
            .check(self.stage.limits())
            .err()
            .map(|issue| Refused::new(S::In::WHAT, k, S::INPUT, issue));
        if let Some(r) = &refused
            && !S::HOLDS_BAD_INPUT
        {
            return Err(r.clone().into());
        }
        self.mon.lat.record(S::HOP, now.saturating_sub(x.stamp_ns()));
        self.record_round_trip(now);
        if !self.leads {
            self.args.fail_hook(self.c.role, k);
        }
        let mut cx = StepCx {
            lat: &mut self.mon.lat,
            refused: refused.as_ref(),
            degraded: &mut self.mon.degraded,
            note: None,
        };
        let flow = self.stage.step(k, x, &mut cx)?;
        if let Some(note) = cx.note.take() {
            eprintln!("{}: {note}", self.c.role.name());
            self.mon.status(self.c, ProcessState::Running, &note)?;
        }
        match flow {
            Flow::Publish(o) if self.leads => self.pending = (k + 1 < self.total).then_some(o),
            Flow::Publish(o) => {
                self.output.send_stamped_handing_over(o, self.hand_over())?;
                self.mon.tick = k;
            }
            Flow::End {
                output: o,
                failed,
                message,
            } => {
                self.mon.tick = k;
                if let Some(o) = o {
                    self.output.send_stamped(o)?;
                }
                if let Some(why) = failed {
                    self.mon.status(self.c, ProcessState::Failed, &why)?;
                }
                return Ok(End::done(message));
            }
        }
        Ok(None)
    }

    /// The leader's round trip from its release to the input that answers it.
    fn record_round_trip(&mut self, now: u64) {
        let sent = if self.leads { self.released.take() } else { None };
        let Some(sent) = sent else { return };
        self.round_trip = Some(now.saturating_sub(sent));
        if let Some(src) = S::ROUND_TRIP {
            match &self.gate {
                Gate::Paced(p) => self
                    .mon
                    .lat
                    .record_correct(src, now - sent.min(now), p.wall_period_ns() as u64),
                _ => self.mon.lat.record(src, now.saturating_sub(sent)),
            }
        }
    }

    /// With nothing released: the end of the run (a paced leader ends on the grid, when tick N
    /// would be due), or the leader's pending output released when the gate says; `timeout`
    /// shortened to the release.
    fn release(&mut self, timeout: &mut std::time::Duration) -> Result<Released> {
        let now = dp_msgs::monotonic_ns();
        if self.k == self.total {
            return Ok(match &self.gate {
                Gate::Paced(p) if now < p.due(self.total) => {
                    *timeout = (*timeout).min(std::time::Duration::from_nanos(p.due(self.total) - now));
                    Released::Wait
                }
                _ => Released::Done,
            });
        }
        let Some(o) = self.pending else {
            return Ok(Released::Wait);
        };
        let k = self.k;
        let go = match &mut self.gate {
            Gate::Paced(p) => {
                let r = p.release(k, now, self.c.role.name());
                self.mon.overruns = p.overruns;
                r
            }
            _ => Release::Now,
        };
        match go {
            Release::Now => {
                self.args.fail_hook(self.c.role, k);
                self.mon.tick = k;
                self.released = Some(self.output.send_stamped_handing_over(o, self.hand_over())?);
                self.pending = None;
            }
            // Anticipation: sleep until shortly before the due time, then spin to it (a timer
            // wake-up is tens of µs late, an idle CPU's more), giving the CPU away between
            // looks: the stages that wake for this tick meanwhile may share it (SCHED_FIFO peers
            // run only when the running one yields).
            Release::In(d) if self.anticipate > 0 && d.as_nanos() as u64 <= self.anticipate => {
                let due = now + d.as_nanos() as u64;
                while dp_msgs::monotonic_ns() < due {
                    std::thread::yield_now();
                }
                return Ok(Released::Again);
            }
            Release::In(d) => {
                let early = std::time::Duration::from_nanos(self.anticipate);
                *timeout = (*timeout).min(d.saturating_sub(early));
            }
            Release::Held => {}
        }
        Ok(Released::Wait)
    }

    /// Waits for the next input, a command or the timeout; with paced anticipation blocks
    /// until shortly before the input is expected, then polls for it.
    fn wait(&mut self, timeout: std::time::Duration) -> Result<()> {
        let expecting = (!self.leads || self.released.is_some()) && self.k < self.total;
        let wake = if expecting && self.anticipate > 0 {
            let expected = match self.released {
                Some(sent) => self.round_trip.map(|r| sent + r),
                None => self.last_arrival.zip(self.interval).map(|(a, i)| a + i),
            };
            let now = dp_msgs::monotonic_ns();
            let spin_from = expected.map_or(now, |e| e.saturating_sub(self.anticipate));
            if spin_from > now {
                let until = timeout.min(std::time::Duration::from_nanos(spin_from - now));
                match self.att.wait(Some(until))? {
                    Wake::Terminate => bail!("terminated by a signal"),
                    _ => return Ok(()),
                }
            }
            if self.warmed != Some(self.k) {
                self.warmed = Some(self.k);
                self.stage.warm(self.k);
            }
            // Yield between polls: the stages of a tick all expect their inputs within
            // microseconds of each other, and on two CPUs a poller that kept its CPU (a
            // SCHED_FIFO one is never preempted by its peers) would hold off the stage that is
            // to send the input.
            let poll = crate::wait::Poll {
                budget: std::time::Duration::from_nanos(2 * self.anticipate),
                yield_cpu: true,
            };
            let input = self.input;
            self.att.wait_for(Some(timeout), Some(poll), || input.has_samples())?
        } else if expecting {
            let input = self.input;
            self.att
                .wait_for(Some(timeout), self.args.spin(), || input.has_samples())?
        } else {
            self.att.wait(Some(timeout))?
        };
        if wake == Wake::Terminate {
            bail!("terminated by a signal");
        }
        Ok(())
    }

    /// With anticipation the next stage polls when this one sends: give it the CPU between the
    /// sample and its notification (on the run's one CPU it would otherwise wait for the
    /// notification's system call and this process's bookkeeping; docs/benchmarks.md).
    fn hand_over(&self) -> bool {
        self.anticipate > 0
    }

    fn done_message(&self) -> String {
        match &self.gate {
            Gate::Paced(p) => format!("{} ticks done, {} overruns", self.total, p.overruns),
            _ => format!("{} ticks done", self.total),
        }
    }
}

/// What the leader's release step decided.
enum Released {
    /// The run's ticks are done.
    Done,
    /// Spun to the due time: start the turn again (no report, no wait).
    Again,
    /// Go on to the report and the wait.
    Wait,
}
