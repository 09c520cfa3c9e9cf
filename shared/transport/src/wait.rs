//! Waiting for inputs: a WaitSet with the listeners of a process attached, and the poll a
//! process may do before it blocks.

use crate::ports::Svc;
use anyhow::{Result, anyhow};
use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::*;
use iceoryx2::waitset::WaitSetRunResult;
use std::time::Duration;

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
