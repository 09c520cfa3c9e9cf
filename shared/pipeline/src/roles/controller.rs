//! dp-controller: Est_k (and Truth_k) → [`ControllerStage::step`] (PID and allocation) → Ctl_k.
//!
//! It always uses both inputs, as the reference runner does: the estimate (feedback
//! "estimate") or the truth (feedback "truth", or no observer), and the estimated crane load
//! for the feed-forward in either case. It wakes on Est only: Truth_k was sent before Est_k
//! causally, so it is queued here or (the plant still delivering it) a few µs away ([`Side`]).

use crate::child::{ChildArgs, Process};
use anyhow::Result;
use dp_model::control::Actuation;
use dp_model::stages::ControllerStage;
use dp_msgs::{Channel, Ctl, Est, EstStatus, LatencySource, Role, Truth};
use dp_transport::stage::{Common, Monitor, Side, StageArgs};
use dp_transport::{Flow, Stage, StepCx, drive};

pub struct ControllerRole {
    stage: Option<ControllerStage>,
}

struct Running {
    stage: Option<ControllerStage>,
    truth: Side<Truth>,
}

impl Process for ControllerRole {
    const ROLE: Role = Role::Controller;
    const SOURCES: &'static [LatencySource] = &[LatencySource::EstChannel];

    fn build(args: &ChildArgs) -> Result<Self> {
        let bundle = args.bundle()?;
        let design = args.design(&bundle)?;
        Ok(Self {
            stage: ControllerStage::build(&bundle, &design),
        })
    }

    fn run(self, c: &Common, mon: &mut Monitor, args: &StageArgs) -> Result<()> {
        let mut r = Running {
            stage: self.stage,
            truth: Side::open(&c.node, Channel::Truth)?,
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

    fn step(&mut self, k: u64, est: &Est, _: &mut StepCx) -> Result<Flow<Ctl>> {
        if est.status == EstStatus::Diverged {
            return Ok(Flow::End {
                output: None,
                failed: None,
                message: format!("no command for tick {k}: the observer diverged"),
            });
        }
        let truth = self.truth.take(k, "Est", k)?;
        let estimate = est.to_estimate();
        let act = match self.stage.as_mut() {
            Some(s) => s.step(&truth.to_output(), estimate.as_ref()),
            None => Actuation::default(),
        };
        Ok(Flow::Publish(Ctl::from_actuation(k, &act)))
    }

    fn between(&mut self) -> Result<()> {
        self.truth.drain()
    }
}
