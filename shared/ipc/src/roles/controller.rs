//! dp-controller: Est_k (and Truth_k) → [`Controller::step`](dp_sim::closed_loop::Controller)
//! (PID and allocation) → Ctl_k.
//!
//! It always uses both inputs, as the reference runner does: the estimate (feedback
//! "estimate") or the truth (feedback "truth", or no observer), and the estimated crane load
//! for the feed-forward in either case. It wakes on Est only: Truth_k was sent before Est_k
//! causally, so it is queued here or (the plant still delivering it) a few µs away.

use crate::child::{
    Attached, Between, Child, await_queued, barrier, between_ticks, expect_tick, fail_hook, finish, waitset,
};
use crate::ports::{In, Out};
use anyhow::{Result, bail};
use dp_msgs::{Channel, Ctl, Est, EstStatus, LatencySource, Role, Truth};
use dp_sim::closed_loop::Actuation;
use iceoryx2::prelude::SignalHandlingMode;
use std::collections::VecDeque;

pub const SOURCES: [LatencySource; 1] = [LatencySource::EstChannel];

pub fn run(ch: &mut Child) -> Result<()> {
    let c = &ch.common;
    let mon = &mut ch.mon;
    let est_in = In::<Est>::open(&c.node, Channel::Est, true)?;
    let truth_in = In::<Truth>::open(&c.node, Channel::Truth, false)?;
    let ctl_out = Out::<Ctl>::open(&c.node, Channel::Ctl)?;
    let ws = waitset(SignalHandlingMode::HandleTerminationRequests)?;
    let listeners = [est_in.listener().expect("wakes"), c.control.listener().expect("wakes")];
    let att = Attached::new(&ws, &listeners)?;
    if !barrier(c, mon, &att)? {
        return finish(c, mon, &att, "stopped before the start", true);
    }
    let total = ch.args.ticks;
    let dt = ch.lp.control_dt();
    let spin = ch.args.spin();
    let mut controller = ch.lp.controller.as_mut();
    let mut truths: VecDeque<Truth> = VecDeque::new();
    let mut k = 0u64;
    while k < total {
        // Est first: its delivery is timed at this receive; Truth after it.
        while let Some(est) = est_in.next()? {
            let now = dp_msgs::monotonic_ns();
            expect_tick("Est", est.tick, k)?;
            mon.lat
                .record(LatencySource::EstChannel, now.saturating_sub(est.stamp_ns));
            if est.status == EstStatus::Diverged {
                mon.tick = k;
                return finish(
                    c,
                    mon,
                    &att,
                    &format!("no command for tick {k}: the observer diverged"),
                    false,
                );
            }
            // Sent before Est_k, but perhaps still being delivered (see `await_queued`).
            await_queued(|| {
                if truths.is_empty() {
                    truth_in.drain(|t| truths.push_back(*t))?;
                }
                Ok(!truths.is_empty())
            })?;
            let Some(truth) = truths.pop_front() else {
                bail!("lockstep violated: Est of tick {k} arrived before Truth of tick {k}");
            };
            expect_tick("Truth", truth.tick, k)?;
            fail_hook(&ch.args, Role::Controller, k);
            let estimate = est.to_estimate();
            let act = match controller.as_deref_mut() {
                Some(ctl) => ctl.step(&truth.to_output(), estimate.as_ref(), dt),
                None => Actuation::default(),
            };
            ctl_out.send_stamped(Ctl::from_actuation(k, &act))?;
            mon.tick = k;
            k += 1;
            if k == total {
                break;
            }
        }
        truth_in.drain(|t| truths.push_back(*t))?;
        match between_ticks(c, mon, &att, k, total, spin, || est_in.has_samples())? {
            Between::Next => {}
            Between::Done => break,
            Between::Stop => return finish(c, mon, &att, &format!("stopped at tick {k}"), true),
        }
    }
    finish(c, mon, &att, &format!("{total} ticks done"), false)
}
