//! The closed loop in one process — the reference runner. Per control tick k:
//!
//! 1. plant output at t_k (truth_k); 2. sensors sample it (meas_k);
//! 3. the observer steps with meas_k and the command of tick k−1 (τ_ctl,k−1);
//! 4. the controller computes τ_ctl,k from est_k (or from the truth) and allocates it;
//! 5. the plant advances from t_k to t_{k+1} with the demands of tick k.
//!
//! The thrust demands of tick k act from t_k (one tick of computation delay is not modelled
//! in the plant: the propulsion's own pure delay comes after it). `dp run` executes the same
//! steps in four processes in the same order; both write rows with [`crate::record`].
//! Each role's step and its set-up are in [`dp_model::stages`]; this runner only composes them.

use crate::record::TickRecord;
use dp_config::ScenarioBundle;
use dp_model::Vec3;
pub use dp_model::control::Actuation;
use dp_model::plant::VesselData;
pub use dp_model::stages::LoopError;
use dp_model::stages::{ControllerStage, Design, ObserverStage, PlantStage, SensorStage};

/// Everything one run needs, built from a scenario bundle and the vessel data.
pub struct ClosedLoop {
    pub plant: PlantStage,
    pub sensors: SensorStage,
    pub observer: Option<ObserverStage>,
    pub controller: Option<ControllerStage>,
    /// The figures the observer and the controller were set up with.
    pub design: Design,
    tick: u64,
    last_tau: Vec3,
}

impl ClosedLoop {
    pub fn new(bundle: &ScenarioBundle, data: &VesselData, seed: u64) -> Result<Self, dp_model::ModelError> {
        let mut plant = PlantStage::build(bundle, data, seed)?;
        let design = Design::of(bundle, &mut plant.plant);
        Ok(Self {
            sensors: SensorStage::build(bundle, seed),
            observer: ObserverStage::build(bundle, &design)?,
            controller: ControllerStage::build(bundle, &design),
            plant,
            design,
            tick: 0,
            last_tau: Vec3::zeros(),
        })
    }

    pub fn tick_index(&self) -> u64 {
        self.tick
    }

    /// Control step (s): sensors, observer and controller.
    pub fn control_dt(&self) -> f64 {
        self.design.control_dt
    }

    /// One control tick: returns the row of tick k and advances the plant to tick k + 1.
    pub fn tick(&mut self) -> Result<TickRecord, LoopError> {
        let truth = self.plant.output();
        self.plant.check(self.tick, &truth)?;
        let meas = self.sensors.step(&truth);
        let est = match self.observer.as_mut() {
            Some(o) => Some(o.step(&meas, &self.last_tau, self.tick, truth.t)?),
            None => None,
        };
        let act = match self.controller.as_mut() {
            Some(c) => c.step(&truth, est.as_ref()),
            None => Actuation::default(),
        };
        let record = TickRecord {
            tick: self.tick,
            truth,
            meas,
            est,
            act,
        };
        self.plant.advance(&act.demands);
        self.last_tau = act.command.tau;
        self.tick += 1;
        Ok(record)
    }
}
