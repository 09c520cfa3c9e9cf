//! dp-plant, the stage that leads the tick chain: publishes Truth_0, then for each Ctl_k applies
//! its thrust demands for the scenario's sub-steps ([`PlantStage::advance`], t_k → t_{k+1}) and
//! publishes Truth_{k+1}. Lockstep releases the next tick as soon as Ctl_k is applied; paced mode
//! releases it on the wall-clock grid ([`dp_transport::pacer`]).

use crate::child::{ChildArgs, Process};
use anyhow::Result;
use dp_model::stages::PlantStage;
use dp_msgs::{Channel, Ctl, LatencySource, Limits, Role, Truth};
use dp_transport::stage::{Common, Monitor, StageArgs};
use dp_transport::{Flow, Lead, Stage, StepCx, drive};

pub struct PlantRole {
    stage: PlantStage,
    period_s: f64,
    limits: Limits,
}

impl Process for PlantRole {
    const ROLE: Role = Role::Plant;
    const SOURCES: &'static [LatencySource] = &[
        LatencySource::PlantTick,
        LatencySource::CtlChannel,
        LatencySource::EndToEnd,
    ];

    fn build(args: &ChildArgs) -> Result<Self> {
        let bundle = args.bundle()?;
        let data = args.data(&bundle)?;
        Ok(Self {
            stage: PlantStage::build(&bundle, &data, args.seed).map_err(anyhow::Error::msg)?,
            period_s: bundle.scenario.rates.control_dt(),
            limits: Limits::of(&bundle),
        })
    }

    fn run(mut self, c: &Common, mon: &mut Monitor, args: &StageArgs) -> Result<()> {
        drive(&mut self, c, mon, args, &[])
    }
}

impl Stage for PlantRole {
    type In = Ctl;
    type Out = Truth;
    const INPUT: Channel = Channel::Ctl;
    const OUTPUT: Channel = Channel::Truth;
    const HOP: LatencySource = LatencySource::CtlChannel;
    const ROUND_TRIP: Option<LatencySource> = Some(LatencySource::EndToEnd);

    fn limits(&self) -> &Limits {
        &self.limits
    }

    fn lead(&mut self) -> Option<Lead<Truth>> {
        Some(Lead {
            first: Truth::new(0, self.stage.output()).timed(0),
            period_s: self.period_s,
        })
    }

    fn step(&mut self, k: u64, ctl: &Ctl, cx: &mut StepCx) -> Result<Flow<Truth>> {
        let t0 = dp_msgs::monotonic_ns();
        self.stage.advance(&ctl.body.demands);
        let step_ns = dp_msgs::monotonic_ns().saturating_sub(t0);
        cx.lat.record(LatencySource::PlantTick, step_ns);
        let truth = self.stage.output();
        // Past the deck edge the model no longer holds: tick k + 1 is not published, so the
        // rows end at tick k, as `dp simulate`'s do.
        if let Err(stop) = self.stage.check(k + 1, &truth) {
            let message = stop.to_string();
            return Ok(Flow::End {
                output: None,
                failed: Some(message.clone()),
                message,
            });
        }
        Ok(Flow::Publish(Truth::new(k + 1, truth).timed(step_ns)))
    }
}
