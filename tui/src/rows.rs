//! Tick rows from the recorder's taps of the tick channels: the measurement Meas_k, the command Ctl_{k−1}, the
//! estimate Est_k and the truth Truth_k, put together per tick in tick order — the inputs the
//! active observer used, for the shadow observer to use too.
//!
//! A tick is complete when its measurement, estimate and truth and the previous tick's command
//! (none for tick 0) are in. A tick that is still incomplete when a tick [`STALE_TICKS`] later
//! is complete is dropped: the rows then have a gap, which the shadow notices (it restarts from
//! the active state). That happens when the TUI attaches to a run under way (its first ticks
//! have only some of their messages) — the channels themselves lose nothing.

use crate::state::tuning::TickRow;
use dp_model::Vec3;
use dp_msgs::{Ctl, Est, EstStatus, Meas, Truth};
use std::collections::BTreeMap;

/// How far behind the newest complete tick an incomplete one may be before it is dropped.
pub const STALE_TICKS: u64 = 32;

#[derive(Debug, Default, Clone, Copy)]
struct Partial {
    meas: Option<Meas>,
    est: Option<Est>,
    truth: Option<Truth>,
}

/// Puts the messages of each tick together.
#[derive(Debug, Default)]
pub struct Assembler {
    pending: BTreeMap<u64, Partial>,
    commands: BTreeMap<u64, [f64; 3]>,
    /// Simulated time of tick 0 and the step, from the truth (t_k = t of Truth_k).
    dropped: u64,
}

impl Assembler {
    pub fn meas(&mut self, m: &Meas) {
        self.pending.entry(m.tick).or_default().meas = Some(*m);
    }

    pub fn est(&mut self, e: &Est) {
        self.pending.entry(e.tick).or_default().est = Some(*e);
    }

    pub fn truth(&mut self, t: &Truth) {
        self.pending.entry(t.tick).or_default().truth = Some(*t);
    }

    pub fn ctl(&mut self, c: &Ctl) {
        self.commands.insert(c.tick, c.body.command.tau.into());
    }

    /// Ticks dropped as incomplete so far.
    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    fn complete(&self, k: u64) -> bool {
        let p = &self.pending[&k];
        p.meas.is_some() && p.est.is_some() && p.truth.is_some() && (k == 0 || self.commands.contains_key(&(k - 1)))
    }

    /// The rows completed since the last call, in tick order.
    pub fn take(&mut self) -> Vec<TickRow> {
        let newest_complete = self.pending.keys().rev().copied().find(|&k| self.complete(k));
        let mut out = Vec::new();
        while let Some((&k, _)) = self.pending.first_key_value() {
            if self.complete(k) {
                let p = self.pending.remove(&k).expect("present");
                let (m, e, t) = (
                    p.meas.expect("complete"),
                    p.est.expect("complete"),
                    p.truth.expect("complete"),
                );
                let ctl = if k == 0 { [0.0; 3] } else { self.commands[&(k - 1)] };
                out.push(TickRow {
                    tick: k,
                    t: t.body.t,
                    meas: m.body,
                    ctl_prev: Vec3::from(ctl),
                    active: (e.body.status == EstStatus::Valid)
                        .then(|| e.estimate())
                        .flatten()
                        .map(|x| (x, e.body.gains_version)),
                    truth: Some([
                        t.body.eta[0],
                        t.body.eta[1],
                        t.body.eta[5],
                        t.body.loads.crane_horizontal[0],
                        t.body.loads.crane_horizontal[1],
                        t.body.loads.crane_horizontal[2],
                    ]),
                });
                // The command of tick k is the next tick's input; older ones are done.
                self.commands.retain(|&c, _| c + 1 > k);
            } else if newest_complete.is_some_and(|n| n >= k + STALE_TICKS) {
                self.pending.remove(&k);
                self.dropped += 1;
            } else {
                break;
            }
        }
        // Commands far behind every pending tick can never be used.
        if let Some((&first, _)) = self.pending.first_key_value() {
            self.commands.retain(|&c, _| c + 1 + STALE_TICKS >= first);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use dp_model::observer::Estimate;
    use dp_model::sensors::Measurement;

    fn meas(k: u64) -> Meas {
        Meas::new(
            k,
            Measurement {
                north: k as f64,
                tension: 1.0,
                ..Default::default()
            },
        )
    }

    fn est(k: u64) -> Est {
        Est::valid(k, Estimate::default(), 0)
    }

    fn truth(k: u64) -> Truth {
        use dp_msgs::probe::Probe;
        let mut t = Truth::probe(k);
        t.body.t = k as f64 * 0.1;
        t
    }

    fn ctl(k: u64) -> Ctl {
        use dp_msgs::probe::Probe;
        let mut c = Ctl::probe(k);
        c.body.command.tau = dp_model::Vec3::new(k as f64, 0.0, 0.0);
        c
    }

    #[test]
    fn rows_pair_the_measurement_with_the_previous_command_in_tick_order() {
        let mut a = Assembler::default();
        for k in 0..5 {
            a.truth(&truth(k));
            a.meas(&meas(k));
            a.est(&est(k));
            if k < 4 {
                a.ctl(&ctl(k));
            }
        }
        let rows = a.take();
        assert_eq!(rows.iter().map(|r| r.tick).collect::<Vec<_>>(), vec![0, 1, 2, 3, 4]);
        assert_eq!(rows[0].ctl_prev, Vec3::zeros());
        assert_eq!(rows[3].ctl_prev, Vec3::new(2.0, 0.0, 0.0));
        assert_eq!(rows[3].meas.north, 3.0);
        assert!((rows[3].t - 0.3).abs() < 1e-12);
        // Tick 5 waits for its estimate.
        a.truth(&truth(5));
        a.meas(&meas(5));
        assert!(a.take().is_empty());
        a.est(&est(5));
        // … and for the command of tick 4.
        assert!(a.take().is_empty());
        a.ctl(&ctl(4));
        let rows = a.take();
        assert_eq!((rows.len(), rows[0].ctl_prev), (1, Vec3::new(4.0, 0.0, 0.0)));
    }

    #[test]
    fn an_incomplete_tick_is_dropped_once_later_ones_are_complete() {
        let mut a = Assembler::default();
        // Attached mid-run: tick 100 has no command of tick 99.
        for k in 100..140 {
            a.truth(&truth(k));
            a.meas(&meas(k));
            a.est(&est(k));
            a.ctl(&ctl(k));
        }
        let rows = a.take();
        assert_eq!(rows.first().map(|r| r.tick), Some(101));
        assert_eq!(rows.len(), 39);
        assert_eq!(a.dropped(), 1);
    }
}
