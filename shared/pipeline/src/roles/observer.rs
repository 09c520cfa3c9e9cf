//! dp-observer: Meas_k and τ of Ctl_{k−1} (zeros at k = 0) → [`ObserverStage::step`] → Est_k.
//! Gain updates are adopted at the next tick boundary and acknowledged; a divergence is
//! published as an `Est` with status `Diverged`, and the process stops stepping.
//!
//! The observer wakes only on Meas (and gains, run control). Ctl_{k−1} and Truth_k are read
//! without a wake-up ([`Side`]): both were sent before Meas_k causally (Ctl_{k−1} → plant →
//! Truth_k → sensors → Meas_k), so they are in this process's queues when Meas_k is — or, when
//! their publisher is still delivering them to its subscribers one by one, a few µs away.

use crate::child::{ChildArgs, Process};
use anyhow::Result;
use dp_model::Vec3;
use dp_model::observer::Observer;
use dp_model::sensors::Measurement;
use dp_model::stages::ObserverStage;
use dp_msgs::{Channel, Ctl, Est, FixedText, GainAck, GainUpdate, LatencySource, Limits, Meas, Role, Truth};
use dp_transport::ports::{In, Out};
use dp_transport::stage::{Common, Monitor, Side, StageArgs};
use dp_transport::{Flow, Stage, StepCx, drive};

pub struct ObserverRole {
    stage: Option<ObserverStage>,
    limits: Limits,
}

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
                    // The one gain check (what the TUI refuses before it sends), then the
                    // switch codes as the observer reads them.
                    u.gains
                        .check()
                        .into_result()
                        .map_err(|e| e.to_string())
                        .and_then(|_| o.set_gains(&u.gains).map_err(|e| e.to_string()))
                };
                match verdict {
                    Ok(()) => {
                        self.version = u.version;
                        (
                            true,
                            format!("version {} adopted from tick {k}", u.version),
                            Some(*o.gains()),
                        )
                    }
                    Err(why) => (
                        false,
                        format!("version {} refused, gains unchanged: {why}", u.version),
                        Some(*o.gains()),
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
            gains: running.map_or(*u, |gains| GainUpdate {
                version: self.version,
                gains,
            }),
        }
    }
}

struct Running<'g> {
    stage: Option<ObserverStage>,
    ctl: Side<Ctl>,
    truth: Side<Truth>,
    gains_in: &'g In<GainUpdate>,
    ack_out: Out<GainAck>,
    gains: GainState,
    pending: Vec<GainUpdate>,
    limits: Limits,
    /// Paced anticipation: a scratch observer and the last tick's inputs ([`Stage::warm`]).
    scratch: Option<(Observer, Measurement, Vec3)>,
}

impl Process for ObserverRole {
    const ROLE: Role = Role::Observer;
    const SOURCES: &'static [LatencySource] = &[LatencySource::ObserverStep, LatencySource::MeasChannel];

    fn build(args: &ChildArgs) -> Result<Self> {
        let bundle = args.bundle()?;
        let design = args.design(&bundle)?;
        Ok(Self {
            stage: ObserverStage::build(&bundle, &design).map_err(anyhow::Error::msg)?,
            limits: Limits::of(&bundle),
        })
    }

    fn run(self, c: &Common, mon: &mut Monitor, args: &StageArgs) -> Result<()> {
        let gains_in = In::<GainUpdate>::open(&c.node, Channel::Gains, true)?;
        let mut r = Running {
            stage: self.stage,
            ctl: Side::open(&c.node, Channel::Ctl, self.limits)?,
            truth: Side::open(&c.node, Channel::Truth, self.limits)?,
            limits: self.limits,
            gains_in: &gains_in,
            ack_out: Out::open(&c.node, Channel::GainAck)?,
            gains: GainState { version: 0 },
            pending: Vec::new(),
            scratch: None,
        };
        drive(&mut r, c, mon, args, &[gains_in.listener().expect("wakes")])
    }
}

impl Stage for Running<'_> {
    type In = Meas;
    type Out = Est;
    const INPUT: Channel = Channel::Meas;
    const OUTPUT: Channel = Channel::Est;
    const HOP: LatencySource = LatencySource::MeasChannel;

    fn limits(&self) -> &Limits {
        &self.limits
    }

    fn step(&mut self, k: u64, meas: &Meas, cx: &mut StepCx) -> Result<Flow<Est>> {
        // Gain updates take effect at the boundary before this tick.
        let pending = &mut self.pending;
        self.gains_in.drain(|u| pending.push(*u))?;
        for u in self.pending.drain(..) {
            let observer = self.stage.as_mut().map(|s| &mut s.observer);
            self.ack_out.send(self.gains.apply(observer, &u, k))?;
        }
        let tau = if k == 0 {
            Vec3::zeros()
        } else {
            Vec3::from(self.ctl.take(k - 1, "Meas", k)?.body.command.tau)
        };
        let t = self.truth.take(k, "Meas", k)?.body.t;
        let Some(stage) = self.stage.as_mut() else {
            return Ok(Flow::Publish(Est::absent(k)));
        };
        let m = meas.body;
        let t0 = dp_msgs::monotonic_ns();
        let r = stage.step(&m, &tau, k, t);
        let step_ns = dp_msgs::monotonic_ns().saturating_sub(t0);
        match &mut self.scratch {
            Some((_, last_m, last_tau)) => (*last_m, *last_tau) = (m, tau),
            None => self.scratch = Some((stage.observer.clone(), m, tau)),
        }
        cx.lat.record(LatencySource::ObserverStep, step_ns);
        Ok(match r {
            Ok(e) => Flow::Publish(Est::valid(k, e, self.gains.version).timed(step_ns)),
            Err(e) => {
                let why = e.to_string();
                Flow::End {
                    output: Some(Est::diverged(k, &why)),
                    failed: Some(why),
                    message: format!("observer diverged at tick {k}"),
                }
            }
        })
    }

    fn warm(&mut self, _k: u64) {
        if let (Some(stage), Some((scratch, m, tau))) = (self.stage.as_ref(), self.scratch.as_mut()) {
            stage.warm(scratch, m, tau);
        }
    }

    fn between(&mut self) -> Result<()> {
        let pending = &mut self.pending;
        self.gains_in.drain(|u| pending.push(*u))?;
        self.ctl.drain()?;
        self.truth.drain()
    }
}
