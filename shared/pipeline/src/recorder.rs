//! The recorder of `dp run`: rows assembled in tick order from the four tick channels (which it
//! drains in batches, off the control chain's path), written with the reference runner's
//! [`Recorder`] (the same CSV bytes as `dp simulate`), and published as telemetry for a TUI, with
//! the row's four samples on the lossy taps (`dp/tap/*`) for a watcher that needs every input.

use anyhow::{Result, anyhow, bail};
use dp_msgs::{Channel, Ctl, Est, EstStatus, Limits, Meas, Refused, Telemetry, Truth};
use dp_sim::record::TickRecord;
use dp_sim::run::Recorder;
use dp_transport::ports::{In, Out, Stamped, Svc};
use iceoryx2::prelude::*;
use std::collections::VecDeque;

/// The four data queues; rows are assembled from them in tick order.
struct Rows {
    /// What every sample is checked against.
    limits: Limits,
    /// The earliest refused Truth, Meas or Ctl: its tick and why.
    refused: Option<(u64, Refused)>,
    /// Ticks of the refused estimates of the last drain.
    est_refused: Vec<u64>,
    truth: VecDeque<Truth>,
    meas: VecDeque<Meas>,
    est: VecDeque<Est>,
    ctl: VecDeque<Ctl>,
    /// Next expected tick per channel.
    next: [u64; 4],
    /// Rows written.
    done: u64,
}

enum Next {
    /// The row, its gains version and the four samples it was made of.
    Row(Box<TickRecord>, u64, Box<(Truth, Meas, Est, Ctl)>),
    Diverged(String),
    Refused(String),
}

/// Drains one tick channel into its queue: checks each sample's tick (a wrong one is an
/// error) and its values (a refused one goes to `reject` and not into the queue).
fn take<T: Stamped>(
    i: &In<T>,
    q: &mut VecDeque<T>,
    next: &mut u64,
    channel: Channel,
    lim: &Limits,
    reject: &mut dyn FnMut(u64, Refused),
) -> Result<()> {
    let mut bad = None;
    i.drain(|m| {
        if m.tick() != *next && bad.is_none() {
            bad = Some((m.tick(), *next));
        }
        *next = m.tick() + 1;
        match m.check(lim) {
            Ok(()) => q.push_back(*m),
            Err(issue) => {
                reject(m.tick(), Refused::new(T::WHAT, m.tick(), channel, issue));
                // A refused estimate still takes its place in the row (as no estimate).
                if channel == Channel::Est {
                    q.push_back(*m);
                }
            }
        }
    })?;
    if let Some((got, want)) = bad {
        bail!(
            "dp run: lockstep violated: expected {} of tick {want}, received tick {got}",
            T::WHAT
        );
    }
    Ok(())
}

impl Rows {
    /// Moves every queued sample into the queues, checking its tick and its values: a
    /// refused Truth, Meas or Ctl stops the rows at its tick (the rows before it are still
    /// written); a refused Est is recorded as no estimate (the controller rides through on
    /// its last valid one, or refuses it itself).
    fn pull(&mut self, truth: &In<Truth>, meas: &In<Meas>, est: &In<Est>, ctl: &In<Ctl>) -> Result<()> {
        let lim = self.limits;
        let refused = &mut self.refused;
        let mut reject = |tick: u64, r: Refused| {
            if refused.as_ref().is_none_or(|(t, _)| tick < *t) {
                *refused = Some((tick, r));
            }
        };
        take(
            truth,
            &mut self.truth,
            &mut self.next[0],
            Channel::Truth,
            &lim,
            &mut reject,
        )?;
        take(
            meas,
            &mut self.meas,
            &mut self.next[1],
            Channel::Meas,
            &lim,
            &mut reject,
        )?;
        take(ctl, &mut self.ctl, &mut self.next[3], Channel::Ctl, &lim, &mut reject)?;
        let mut none = |tick: u64, _: Refused| self.est_refused.push(tick);
        take(est, &mut self.est, &mut self.next[2], Channel::Est, &lim, &mut none)?;
        for e in self.est.iter_mut() {
            if self.est_refused.contains(&e.tick) {
                *e = Est::absent(e.tick);
            }
        }
        self.est_refused.clear();
        Ok(())
    }

    /// The next complete row, or the divergence or refusal that ends the run.
    fn pop(&mut self) -> Option<Next> {
        let k = self.done;
        if let Some((tick, r)) = &self.refused
            && *tick == k
        {
            return Some(Next::Refused(format!("dp run (the recorder): {r}")));
        }
        let (t, m, e) = (self.truth.front()?, self.meas.front()?, self.est.front()?);
        if t.tick != k || m.tick != k || e.tick != k {
            return None;
        }
        if e.body.status == EstStatus::Diverged {
            return Some(Next::Diverged(e.body.fault.as_str().to_string()));
        }
        let c = self.ctl.front()?;
        if c.tick != k {
            return None;
        }
        let r = TickRecord {
            tick: k,
            truth: t.body,
            meas: m.body,
            est: e.estimate(),
            act: c.body,
        };
        let gains_version = e.body.gains_version;
        let raw = (
            self.truth.pop_front()?,
            self.meas.pop_front()?,
            self.est.pop_front()?,
            self.ctl.pop_front()?,
        );
        self.done += 1;
        Some(Next::Row(Box::new(r), gains_version, Box::new(raw)))
    }
}

fn telemetry(r: &TickRecord, gains_version: u64, speed: f64, overruns: u64) -> Telemetry {
    let tr = &r.truth;
    let (est, est_crane) = r.est.map_or(([0.0; 3], [0.0; 3]), |e| {
        ([e.eta[0], e.eta[1], e.eta[2]], [e.crane[0], e.crane[1], e.crane[2]])
    });
    Telemetry {
        tick: r.tick,
        t: tr.t,
        truth: [tr.eta[0], tr.eta[1], tr.eta[5]],
        meas: [r.meas.north, r.meas.east, r.meas.heading],
        est,
        crane: [
            tr.loads.crane_horizontal[0],
            tr.loads.crane_horizontal[1],
            tr.loads.crane_horizontal[2],
        ],
        est_crane,
        tension: tr.tension,
        wire_length: tr.wire_length,
        speed,
        overruns,
        gains_version,
        has_estimate: r.est.is_some() as u32,
    }
}

/// The recorder's subscriptions, its queues, the CSV writer and the telemetry publisher.
pub struct LiveRecorder<'r> {
    truth: In<Truth>,
    meas: In<Meas>,
    est: In<Est>,
    ctl: In<Ctl>,
    telemetry: Out<Telemetry>,
    /// The lossy copies of the tick channels (`dp/tap/*`), per row.
    taps: (Out<Truth>, Out<Meas>, Out<Est>, Out<Ctl>),
    rows: Rows,
    rec: &'r mut Recorder,
}

/// What one batch of recording ended with.
pub enum Batch {
    /// Every complete row so far is written.
    Written,
    /// The observer reported a divergence at this row: the run stops.
    Diverged(String),
    /// A sample of this row failed its check: the run stops (the message names the sender,
    /// the channel, the field and the tick).
    Refused(String),
}

impl<'r> LiveRecorder<'r> {
    /// Subscribes to the tick channels (no listener: a notification would wake the recorder
    /// in the middle of a hand-over, and on a shared CPU it would run its row before the next
    /// process of the chain; a deep buffer, batches instead) and opens the telemetry.
    pub fn open(n: &Node<Svc>, rec: &'r mut Recorder, limits: Limits) -> Result<Self> {
        Ok(Self {
            truth: In::open_recorder(n, Channel::Truth, false)?,
            meas: In::open_recorder(n, Channel::Meas, false)?,
            est: In::open_recorder(n, Channel::Est, false)?,
            ctl: In::open_recorder(n, Channel::Ctl, false)?,
            telemetry: Out::open(n, Channel::Telemetry)?,
            taps: (
                Out::open(n, Channel::TapTruth)?,
                Out::open(n, Channel::TapMeas)?,
                Out::open(n, Channel::TapEst)?,
                Out::open(n, Channel::TapCtl)?,
            ),
            rows: Rows {
                limits,
                refused: None,
                est_refused: Vec::new(),
                truth: VecDeque::new(),
                meas: VecDeque::new(),
                est: VecDeque::new(),
                ctl: VecDeque::new(),
                next: [0; 4],
                done: 0,
            },
            rec,
        })
    }

    /// Rows written.
    pub fn rows(&self) -> u64 {
        self.rows.done
    }

    /// Drains the tick channels and writes every complete row; `each(tick)` after each row.
    pub fn batch(&mut self, speed: f64, overruns: u64, each: &mut dyn FnMut(u64)) -> Result<Batch> {
        self.rows.pull(&self.truth, &self.meas, &self.est, &self.ctl)?;
        while let Some(next) = self.rows.pop() {
            match next {
                Next::Row(r, gv, raw) => {
                    self.rec.push(&r, gv).map_err(|e| anyhow!(e))?;
                    self.telemetry.send(telemetry(&r, gv, speed, overruns))?;
                    let (t, m, e, c) = *raw;
                    self.taps.0.send(t)?;
                    self.taps.1.send(m)?;
                    self.taps.2.send(e)?;
                    self.taps.3.send(c)?;
                    each(r.tick);
                }
                Next::Diverged(why) => return Ok(Batch::Diverged(why)),
                Next::Refused(why) => return Ok(Batch::Refused(why)),
            }
        }
        Ok(Batch::Written)
    }

    /// The rows still queued at the end (a stop in the middle of a tick leaves at most that
    /// tick out); no telemetry.
    pub fn flush(&mut self) -> Result<()> {
        self.rows.pull(&self.truth, &self.meas, &self.est, &self.ctl)?;
        while let Some(Next::Row(r, gv, _)) = self.rows.pop() {
            self.rec.push(&r, gv).map_err(|e| anyhow!(e))?;
        }
        Ok(())
    }
}
