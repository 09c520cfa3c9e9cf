//! dp-sensors: Truth_k → [`ClosedLoop::sense`] → Meas_k.

use crate::child::{Attached, Between, Child, barrier, between_ticks, expect_tick, fail_hook, finish, waitset};
use crate::ports::{In, Out};
use anyhow::Result;
use dp_msgs::{Channel, LatencySource, Meas, Role, Truth};
use dp_sim::ClosedLoop;
use iceoryx2::prelude::SignalHandlingMode;

pub const SOURCES: [LatencySource; 1] = [LatencySource::TruthChannel];

pub fn run(ch: &mut Child) -> Result<()> {
    let c = &ch.common;
    let mon = &mut ch.mon;
    let truth_in = In::<Truth>::open(&c.node, Channel::Truth, true)?;
    let meas_out = Out::<Meas>::open(&c.node, Channel::Meas)?;
    let ws = waitset(SignalHandlingMode::HandleTerminationRequests)?;
    let listeners = [
        truth_in.listener().expect("wakes"),
        c.control.listener().expect("wakes"),
    ];
    let att = Attached::new(&ws, &listeners)?;
    if !barrier(c, mon, &att)? {
        return finish(c, mon, &att, "stopped before the start", true);
    }
    let total = ch.args.ticks;
    let mut k = 0u64;
    let sensors = &mut ch.lp.sensors;
    let spin = ch.args.spin();
    while k < total {
        while let Some(truth) = truth_in.next()? {
            let now = dp_msgs::monotonic_ns();
            expect_tick("Truth", truth.tick, k)?;
            mon.lat
                .record(LatencySource::TruthChannel, now.saturating_sub(truth.stamp_ns));
            fail_hook(&ch.args, Role::Sensors, k);
            let m = ClosedLoop::sense(sensors, &truth.to_output());
            meas_out.send_stamped(Meas::from_measurement(k, &m))?;
            mon.tick = k;
            k += 1;
            if k == total {
                break;
            }
        }
        match between_ticks(c, mon, &att, k, total, spin, || truth_in.has_samples())? {
            Between::Next => {}
            Between::Done => break,
            Between::Stop => return finish(c, mon, &att, &format!("stopped at tick {k}"), true),
        }
    }
    finish(c, mon, &att, &format!("{total} ticks done"), false)
}
