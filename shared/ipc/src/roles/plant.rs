//! dp-plant: publishes Truth_k (the plant output at t_k), waits for Ctl_k, applies its thrust
//! demands for the scenario's sub-steps (t_k → t_{k+1}) and publishes Truth_{k+1}.
//!
//! Lockstep releases the next tick as soon as Ctl_k is applied. Paced mode releases tick k at
//! `anchor + (k − anchor_tick) · control_dt / speed` on CLOCK_MONOTONIC (an absolute grid: no
//! drift; a late tick does not shift the later ones), and counts an overrun whenever a release
//! comes more than one (wall-clock) period after its due time. A paced run also ends on the
//! grid: at the due time of tick N, when the last tick's simulated interval has elapsed.

use crate::child::{
    Attached, Child, Common, Mode, Monitor, Wake, barrier, commands, expect_tick, fail_hook, finish, waitset,
};
use crate::ports::{In, Out};
use anyhow::{Result, bail};
use dp_model::plant::Plant;
use dp_msgs::{Channel, Ctl, LatencySource, ProcessState, Role, RunCommand, RunControl, Truth};
use iceoryx2::prelude::SignalHandlingMode;
use std::time::Duration;

pub const SOURCES: [LatencySource; 3] = [
    LatencySource::PlantTick,
    LatencySource::CtlChannel,
    LatencySource::EndToEnd,
];

/// Highest speed factor accepted.
pub const MAX_SPEED: f64 = 10_000.0;
/// Overruns reported one by one on stderr before only the count goes on.
const OVERRUN_LINES: u64 = 10;

/// The paced release grid.
#[derive(Debug, Clone, Copy)]
struct Pacer {
    speed: f64,
    /// Simulated ns per tick.
    tick_ns: f64,
    anchor_tick: u64,
    anchor_ns: u64,
    paused: bool,
}

impl Pacer {
    fn wall_period_ns(&self) -> f64 {
        self.tick_ns / self.speed
    }

    /// Due time of tick `k` (k ≥ anchor_tick).
    fn due(&self, k: u64) -> u64 {
        self.anchor_ns + ((k.saturating_sub(self.anchor_tick)) as f64 * self.wall_period_ns()).round() as u64
    }

    /// New speed from the next release on: the next tick is due one new period after the last
    /// release's due time, or now if that has passed (no false overrun after a speed-up).
    fn set_speed(&mut self, speed: f64, next: u64, now: u64) {
        let last_due = if next > 0 { self.due(next - 1) } else { self.anchor_ns };
        self.speed = speed;
        self.anchor_tick = next;
        self.anchor_ns = (last_due + self.wall_period_ns().round() as u64).max(now);
    }

    fn resume(&mut self, next: u64, now: u64) {
        self.paused = false;
        self.anchor_tick = next;
        self.anchor_ns = now;
    }
}

pub fn run(ch: &mut Child) -> Result<()> {
    let c = &ch.common;
    let mon = &mut ch.mon;
    let ctl_in = In::<Ctl>::open(&c.node, Channel::Ctl, true)?;
    let truth_out = Out::<Truth>::open(&c.node, Channel::Truth)?;
    let ws = waitset(SignalHandlingMode::HandleTerminationRequests)?;
    let listeners = [ctl_in.listener().expect("wakes"), c.control.listener().expect("wakes")];
    let att = Attached::new(&ws, &listeners)?;
    let paced = ch.args.mode == Mode::Paced;
    if paced && !(ch.args.speed.is_finite() && ch.args.speed > 0.0 && ch.args.speed <= MAX_SPEED) {
        bail!("--speed must be a number in (0, {MAX_SPEED}] (got {})", ch.args.speed);
    }
    if !barrier(c, mon, &att)? {
        return finish(c, mon, &att, "stopped before the start", true);
    }
    let total = ch.args.ticks;
    let substeps = ch.lp.substeps();
    let spin = ch.args.spin();
    let tick_ns = ch.lp.control_dt() * 1e9;
    let plant = &mut ch.lp.plant;
    let mut pacer = Pacer {
        speed: ch.args.speed,
        tick_ns,
        anchor_tick: 0,
        anchor_ns: dp_msgs::monotonic_ns(),
        paused: false,
    };
    let mut k = 0u64;
    // Publish stamp of Truth_k while Ctl_k is awaited.
    let mut awaiting: Option<u64> = None;
    let mut step_ns = 0u64;
    let args = &ch.args;
    let release = |plant: &mut Plant, k: u64, step_ns: u64, mon: &mut Monitor| -> Result<u64> {
        fail_hook(args, Role::Plant, k);
        let out = plant.output();
        mon.tick = k;
        truth_out.send_stamped(Truth::from_output(k, &out, step_ns))
    };
    loop {
        if let Some(published) = awaiting {
            while let Some(ctl) = ctl_in.next()? {
                let now = dp_msgs::monotonic_ns();
                if awaiting.is_none() {
                    bail!(
                        "lockstep violated: Ctl of tick {} arrived while no tick was open",
                        ctl.tick
                    );
                }
                expect_tick("Ctl", ctl.tick, k)?;
                mon.lat
                    .record(LatencySource::CtlChannel, now.saturating_sub(ctl.stamp_ns));
                let e2e = now.saturating_sub(published);
                if paced {
                    mon.lat
                        .record_correct(LatencySource::EndToEnd, e2e, pacer.wall_period_ns() as u64);
                } else {
                    mon.lat.record(LatencySource::EndToEnd, e2e);
                }
                let t0 = dp_msgs::monotonic_ns();
                for _ in 0..substeps {
                    plant.step(&ctl.demands);
                }
                step_ns = dp_msgs::monotonic_ns().saturating_sub(t0);
                mon.lat.record(LatencySource::PlantTick, step_ns);
                awaiting = None;
                k += 1;
            }
        }
        let cmds = commands(c)?;
        if cmds.stop {
            return finish(
                c,
                mon,
                &att,
                &format!("stopped after tick {}", k.saturating_sub(1)),
                true,
            );
        }
        for cmd in &cmds.other {
            control(
                c,
                mon,
                cmd,
                paced,
                &mut pacer,
                if awaiting.is_some() { k + 1 } else { k },
            )?;
        }
        let now = dp_msgs::monotonic_ns();
        let mut timeout = Some(mon.due_in());
        if awaiting.is_none() {
            if k == total {
                let end = pacer.due(total);
                if !paced || now >= end {
                    break;
                }
                timeout = timeout.map(|t| t.min(Duration::from_nanos(end - now)));
            } else if !paced {
                awaiting = Some(release(plant, k, step_ns, mon)?);
            } else if !pacer.paused {
                let due = pacer.due(k);
                if now >= due {
                    let late = now - due;
                    if late as f64 > pacer.wall_period_ns() {
                        mon.overruns += 1;
                        if mon.overruns <= OVERRUN_LINES {
                            eprintln!(
                                "dp-plant: overrun {}: tick {k} released {:.1} ms late (period {:.1} ms)",
                                mon.overruns,
                                late as f64 / 1e6,
                                pacer.wall_period_ns() / 1e6
                            );
                        }
                    }
                    awaiting = Some(release(plant, k, step_ns, mon)?);
                } else {
                    timeout = timeout.map(|t| t.min(Duration::from_nanos(due - now)));
                }
            }
        }
        mon.maybe_report(c)?;
        if awaiting.is_some() {
            if att.wait_for(timeout, spin, || ctl_in.has_samples())? == Wake::Terminate {
                bail!("terminated by a signal");
            }
        } else if att.wait(timeout)? == Wake::Terminate {
            bail!("terminated by a signal");
        }
    }
    let msg = if paced {
        format!("{total} ticks done, {} overruns", mon.overruns)
    } else {
        format!("{total} ticks done")
    };
    finish(c, mon, &att, &msg, false)
}

/// SetSpeed / Pause / Resume (paced mode only).
fn control(c: &Common, mon: &mut Monitor, cmd: &RunControl, paced: bool, pacer: &mut Pacer, next: u64) -> Result<()> {
    let now = dp_msgs::monotonic_ns();
    if !paced {
        return mon.status(
            c,
            ProcessState::Running,
            &format!("{:?} ignored: the run is lockstep", cmd.command),
        );
    }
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_is_absolute_and_speed_changes_reanchor() {
        let mut p = Pacer {
            speed: 10.0,
            tick_ns: 100e6,
            anchor_tick: 0,
            anchor_ns: 1_000,
            paused: false,
        };
        assert_eq!(p.due(0), 1_000);
        assert_eq!(p.due(600), 1_000 + 6_000_000_000);
        // Speed 1 from tick 10, asked 5 ms after tick 9 was due: one new period after tick 9.
        let d9 = p.due(9);
        p.set_speed(1.0, 10, d9 + 5_000_000);
        assert_eq!(p.due(10), d9 + 100_000_000);
        assert_eq!(p.due(12) - p.due(10), 200_000_000);
        // Speed-up asked late in a long period: the next release is now, not in the past.
        let d11 = p.due(11);
        p.set_speed(100.0, 12, d11 + 50_000_000);
        assert_eq!(p.due(12), d11 + 50_000_000);
        p.paused = true;
        p.resume(20, 7_000_000_000);
        assert!(!p.paused);
        assert_eq!(p.due(20), 7_000_000_000);
    }
}
