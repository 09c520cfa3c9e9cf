//! dp-sensors: Truth_k → [`SensorStage::step`] → Meas_k.

use crate::child::{ChildArgs, Process};
use anyhow::Result;
use dp_model::stages::SensorStage;
use dp_msgs::{Channel, LatencySource, Limits, Meas, Role, Truth};
use dp_transport::stage::{Common, Monitor, StageArgs};
use dp_transport::{Flow, Stage, StepCx, drive};

pub struct SensorsRole {
    stage: SensorStage,
    limits: Limits,
}

impl Process for SensorsRole {
    const ROLE: Role = Role::Sensors;
    const SOURCES: &'static [LatencySource] = &[LatencySource::TruthChannel];

    fn build(args: &ChildArgs) -> Result<Self> {
        let bundle = args.bundle()?;
        Ok(Self {
            stage: SensorStage::build(&bundle, args.seed),
            limits: Limits::of(&bundle),
        })
    }

    fn run(mut self, c: &Common, mon: &mut Monitor, args: &StageArgs) -> Result<()> {
        drive(&mut self, c, mon, args, &[])
    }
}

impl Stage for SensorsRole {
    type In = Truth;
    type Out = Meas;
    const INPUT: Channel = Channel::Truth;
    const OUTPUT: Channel = Channel::Meas;
    const HOP: LatencySource = LatencySource::TruthChannel;

    fn limits(&self) -> &Limits {
        &self.limits
    }

    fn step(&mut self, k: u64, truth: &Truth, _: &mut StepCx) -> Result<Flow<Meas>> {
        let m = self.stage.step(&truth.body);
        Ok(Flow::Publish(Meas::new(k, m)))
    }
}
