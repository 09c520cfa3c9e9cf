//! dp-controller: Est_k (and Truth_k) → [`ControllerStage::step`] (PID and allocation) → Ctl_k.
//!
//! It always uses both inputs, as the reference runner does: the estimate (feedback
//! "estimate") or the truth (feedback "truth", or no observer), and the estimated crane load
//! for the feed-forward in either case. It wakes on Est only: Truth_k was sent before Est_k
//! causally, so it is queued here or (the plant still delivering it) a few µs away ([`Side`]).
//!
//! An estimate that fails its check (non-finite, beyond physical bounds, a bad status code) is
//! not used: the controller rides through on its last valid estimate ("dead reckoning", as a DP
//! system rides through a short loss of its position reference) for at most
//! [`DEAD_RECKONING_S`], says so on stderr and in its status (`Degraded`, which the launcher
//! records in the run's outcome and a TUI shows), and refuses the estimate after that.

use crate::child::{ChildArgs, Process};
use anyhow::{Result, bail};
use dp_model::control::Actuation;
use dp_model::observer::Estimate;
use dp_model::stages::ControllerStage;
use dp_msgs::{Channel, Ctl, Est, EstStatus, LatencySource, Limits, Refused, Role, Truth};
use dp_transport::stage::{Common, Monitor, Side, StageArgs};
use dp_transport::{Flow, Stage, StepCx, drive};

/// Longest the controller holds its last valid estimate in place of refused ones (simulated
/// s). Holding a stale position is safe only briefly: at the drift speeds of a DP vessel
/// (cm/s) a few seconds move it centimetres, while the thrusters' time constants are seconds,
/// so a glitch of a few ticks passes unnoticed by the vessel; a longer loss stops the run.
pub const DEAD_RECKONING_S: f64 = 3.0;

pub struct ControllerRole {
    stage: Option<ControllerStage>,
    limits: Limits,
    dt: f64,
}

/// The dead reckoning: the last valid estimate and the hold in progress.
struct Hold {
    /// The last estimate that passed its check, and its tick.
    last: Option<(u64, Estimate)>,
    /// First tick of the hold in progress.
    since: Option<u64>,
    /// Control period (s).
    dt: f64,
}

impl Hold {
    /// A valid estimate at tick `k`: remembered, and a hold in progress ends.
    fn valid(&mut self, k: u64, e: Option<Estimate>, cx: &mut StepCx) {
        if let Some(e) = e {
            self.last = Some((k, e));
        }
        if let Some(since) = self.since.take() {
            *cx.degraded = None;
            cx.note = Some(format!(
                "estimate valid again at tick {k}: dead reckoning ended after {} ticks ({:.1} s)",
                k - since,
                (k - since) as f64 * self.dt
            ));
        }
    }

    /// A refused estimate at tick `k`: the last valid one while the hold is within
    /// [`DEAD_RECKONING_S`], else the refusal.
    fn refused(&mut self, k: u64, r: &Refused, cx: &mut StepCx) -> Result<Estimate> {
        let Some((at, e)) = self.last else {
            bail!("{r}; no earlier valid estimate to hold (dead reckoning needs one)");
        };
        let since = *self.since.get_or_insert(k);
        let held_s = (k - since + 1) as f64 * self.dt;
        if held_s > DEAD_RECKONING_S + 1e-9 {
            bail!(
                "{r}; dead reckoning on the estimate of tick {at} since tick {since} reached its limit of {DEAD_RECKONING_S} s"
            );
        }
        if since == k {
            let msg = format!(
                "dead reckoning from tick {k}: holding the estimate of tick {at} for at most {DEAD_RECKONING_S} s: {r}"
            );
            *cx.degraded = Some(msg.clone());
            cx.note = Some(msg);
        }
        Ok(e)
    }
}

struct Running {
    stage: Option<ControllerStage>,
    truth: Side<Truth>,
    limits: Limits,
    hold: Hold,
}

impl Process for ControllerRole {
    const ROLE: Role = Role::Controller;
    const SOURCES: &'static [LatencySource] = &[LatencySource::EstChannel];

    fn build(args: &ChildArgs) -> Result<Self> {
        let bundle = args.bundle()?;
        let design = args.design(&bundle)?;
        Ok(Self {
            stage: ControllerStage::build(&bundle, &design),
            limits: Limits::of(&bundle),
            dt: bundle.scenario.rates.control_dt(),
        })
    }

    fn run(self, c: &Common, mon: &mut Monitor, args: &StageArgs) -> Result<()> {
        let mut r = Running {
            stage: self.stage,
            truth: Side::open(&c.node, Channel::Truth, self.limits)?,
            limits: self.limits,
            hold: Hold {
                last: None,
                since: None,
                dt: self.dt,
            },
        };
        drive(&mut r, c, mon, args, &[])
    }
}

impl Stage for Running {
    type In = Est;
    type Out = Ctl;
    const INPUT: Channel = Channel::Est;
    const OUTPUT: Channel = Channel::Ctl;
    const HOP: LatencySource = LatencySource::EstChannel;
    const HOLDS_BAD_INPUT: bool = true;

    fn limits(&self) -> &Limits {
        &self.limits
    }

    fn step(&mut self, k: u64, est: &Est, cx: &mut StepCx) -> Result<Flow<Ctl>> {
        // A refused estimate may carry a status code no variant has: its status is not read.
        let estimate = match cx.refused {
            Some(r) => Some(self.hold.refused(k, r, cx)?),
            None if est.body.status == EstStatus::Diverged => {
                return Ok(Flow::End {
                    output: None,
                    failed: None,
                    message: format!("no command for tick {k}: the observer diverged"),
                });
            }
            None => {
                let e = est.estimate();
                self.hold.valid(k, e, cx);
                e
            }
        };
        let truth = self.truth.take(k, "Est", k)?;
        let act = match self.stage.as_mut() {
            Some(s) => s.step(&truth.body, estimate.as_ref()),
            None => Actuation::default(),
        };
        Ok(Flow::Publish(Ctl::new(k, act)))
    }

    fn between(&mut self) -> Result<()> {
        self.truth.drain()
    }
}
