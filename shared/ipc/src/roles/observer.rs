//! dp-observer: Meas_k and τ of Ctl_{k−1} (zeros at k = 0) → [`ClosedLoop::observe`] → Est_k.
//! Gain updates are adopted at the next tick boundary and acknowledged; a divergence is
//! published as an `Est` with status `Diverged`, and the process stops stepping.
//!
//! The observer wakes only on Meas (and gains, run control). Ctl_{k−1} and Truth_k are read
//! without a wake-up: both were sent before Meas_k causally (Ctl_{k−1} → plant → Truth_k →
//! sensors → Meas_k), so they are in this process's queues when Meas_k is — or, when their
//! publisher is still delivering them to its subscribers one by one, a few µs away
//! ([`await_queued`](crate::child::await_queued)).

use crate::child::{
    Attached, Between, Child, await_queued, barrier, between_ticks, expect_tick, fail_hook, finish, waitset,
};
use crate::gains::check_update;
use crate::ports::{In, Out};
use anyhow::{Result, bail};
use dp_model::Vec3;
use dp_model::observer::Observer;
use dp_msgs::{Channel, Ctl, Est, FixedText, GainAck, GainUpdate, LatencySource, Meas, ProcessState, Role, Truth};
use dp_sim::ClosedLoop;
use iceoryx2::prelude::SignalHandlingMode;
use std::collections::VecDeque;

pub const SOURCES: [LatencySource; 2] = [LatencySource::ObserverStep, LatencySource::MeasChannel];

/// Gains in force and their version (0: the scenario's gain file).
struct GainState {
    version: u64,
}

impl GainState {
    /// Adopts or refuses one update at the boundary before tick `k`; returns the ack.
    fn apply(&mut self, observer: Option<&mut Observer>, u: &GainUpdate, k: u64) -> GainAck {
        let (accepted, message, running) = match observer {
            None => (false, "this run has no observer; gains unchanged".to_string(), None),
            Some(o) => {
                let verdict = if u.version <= self.version {
                    Err(format!(
                        "version {} is not newer than the running version {}",
                        u.version, self.version
                    ))
                } else {
                    check_update(u)
                };
                match verdict {
                    Ok(g) => {
                        o.set_gains(&g);
                        self.version = u.version;
                        (true, format!("version {} adopted from tick {k}", u.version), Some(g))
                    }
                    Err(why) => (
                        false,
                        format!("version {} refused, gains unchanged: {why}", u.version),
                        Some(o.gains().clone()),
                    ),
                }
            }
        };
        GainAck {
            version: u.version,
            tick: k,
            accepted: accepted as u32,
            message: FixedText::new(&message),
            // The gains in force after this update (the refused set is not echoed).
            gains: running.map_or(*u, |g| GainUpdate::from_gains(self.version, &g)),
        }
    }
}

pub fn run(ch: &mut Child) -> Result<()> {
    let c = &ch.common;
    let mon = &mut ch.mon;
    let meas_in = In::<Meas>::open(&c.node, Channel::Meas, true)?;
    let ctl_in = In::<Ctl>::open(&c.node, Channel::Ctl, false)?;
    let truth_in = In::<Truth>::open(&c.node, Channel::Truth, false)?;
    let gains_in = In::<GainUpdate>::open(&c.node, Channel::Gains, true)?;
    let est_out = Out::<Est>::open(&c.node, Channel::Est)?;
    let ack_out = Out::<GainAck>::open(&c.node, Channel::GainAck)?;
    let ws = waitset(SignalHandlingMode::HandleTerminationRequests)?;
    let listeners = [
        meas_in.listener().expect("wakes"),
        gains_in.listener().expect("wakes"),
        c.control.listener().expect("wakes"),
    ];
    let att = Attached::new(&ws, &listeners)?;
    if !barrier(c, mon, &att)? {
        return finish(c, mon, &att, "stopped before the start", true);
    }
    let total = ch.args.ticks;
    let dt = ch.lp.control_dt();
    let spin = ch.args.spin();
    let mut observer = ch.lp.observer.as_mut();
    let mut gains = GainState { version: 0 };
    let mut pending: Vec<GainUpdate> = Vec::new();
    let mut taus: VecDeque<(u64, Vec3)> = VecDeque::new();
    let mut times: VecDeque<(u64, f64)> = VecDeque::new();
    let mut k = 0u64;
    // Every queue is drained even when its content is not needed, so no publisher ever waits.
    let read_ctl = |taus: &mut VecDeque<(u64, Vec3)>| ctl_in.drain(|m| taus.push_back((m.tick, Vec3::from(m.tau))));
    let read_truth = |times: &mut VecDeque<(u64, f64)>| truth_in.drain(|m| times.push_back((m.tick, m.t)));
    while k < total {
        // Meas first: its delivery is timed at this receive, the other queues after it.
        while let Some(meas) = meas_in.next()? {
            let now = dp_msgs::monotonic_ns();
            expect_tick("Meas", meas.tick, k)?;
            mon.lat
                .record(LatencySource::MeasChannel, now.saturating_sub(meas.stamp_ns));
            gains_in.drain(|u| pending.push(*u))?;
            for u in pending.drain(..) {
                ack_out.send(gains.apply(observer.as_deref_mut(), &u, k))?;
            }
            let tau = if k == 0 {
                Vec3::zeros()
            } else {
                // Sent before Meas_k, but perhaps still being delivered (see `await_queued`).
                await_queued(|| {
                    if taus.is_empty() {
                        read_ctl(&mut taus)?;
                    }
                    Ok(!taus.is_empty())
                })?;
                match taus.pop_front() {
                    Some((tick, tau)) => {
                        expect_tick("Ctl", tick, k - 1)?;
                        tau
                    }
                    None => bail!(
                        "lockstep violated: Meas of tick {k} arrived before Ctl of tick {}",
                        k - 1
                    ),
                }
            };
            await_queued(|| {
                if times.is_empty() {
                    read_truth(&mut times)?;
                }
                Ok(!times.is_empty())
            })?;
            let t = match times.pop_front() {
                Some((tick, t)) => {
                    expect_tick("Truth", tick, k)?;
                    t
                }
                None => bail!("lockstep violated: Meas of tick {k} arrived before Truth of tick {k}"),
            };
            fail_hook(&ch.args, Role::Observer, k);
            let est = match observer.as_deref_mut() {
                Some(o) => {
                    let t0 = dp_msgs::monotonic_ns();
                    let r = ClosedLoop::observe(o, &meas.to_measurement(), &tau, dt, k, t);
                    let step_ns = dp_msgs::monotonic_ns().saturating_sub(t0);
                    mon.lat.record(LatencySource::ObserverStep, step_ns);
                    match r {
                        Ok(e) => Est::from_estimate(k, &e, gains.version, step_ns),
                        Err(e) => {
                            let why = e.to_string();
                            mon.tick = k;
                            est_out.send_stamped(Est::diverged(k, &why))?;
                            mon.status(c, ProcessState::Failed, &why)?;
                            return finish(c, mon, &att, &format!("observer diverged at tick {k}"), false);
                        }
                    }
                }
                None => Est::absent(k),
            };
            est_out.send_stamped(est)?;
            mon.tick = k;
            k += 1;
            if k == total {
                break;
            }
        }
        gains_in.drain(|u| pending.push(*u))?;
        read_ctl(&mut taus)?;
        read_truth(&mut times)?;
        match between_ticks(c, mon, &att, k, total, spin, || meas_in.has_samples())? {
            Between::Next => {}
            Between::Done => break,
            Between::Stop => return finish(c, mon, &att, &format!("stopped at tick {k}"), true),
        }
    }
    finish(c, mon, &att, &format!("{total} ticks done"), false)
}
