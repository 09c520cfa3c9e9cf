//! A warm closed loop for step benchmarks: a scenario's roles built and stepped as
//! the reference runner does (`crate::stages`), run to a warm time, then kept: the parts'
//! states at that time and the inputs each part sees over the following ticks, so that a
//! benchmark replays exactly what the running loop would have fed it. Used by the criterion
//! benchmarks (`benches/steps.rs`), `examples/step_counts.rs`, the allocation test and
//! `dp-lab steps` (lab/).

use crate::Vec3;
use crate::control::{Allocation, Pid};
use crate::observer::{Estimate, Observer};
use crate::plant::{MAX_UNITS, Plant, VesselData};
use crate::sensors::Measurement;
use crate::stages::{ControllerStage, Design, ObserverStage, PlantStage, SensorStage};
use dp_config::ScenarioBundle;

/// The parts' states at the warm time and what they see over the following ticks.
#[derive(Debug, Clone)]
pub struct Warm {
    pub plant: Plant,
    pub observer: Observer,
    pub pid: Pid,
    pub allocation: Allocation,
    pub control_dt: f64,
    pub substeps: usize,
    /// Per tick after the warm time: the measurement and the previous command (the observer's
    /// inputs), the estimate (the controller's input) and the thrust demands (the plant's input).
    pub meas: Vec<Measurement>,
    pub tau_prev: Vec<Vec3>,
    pub est: Vec<Estimate>,
    pub demands: Vec<[f64; MAX_UNITS]>,
}

/// Runs `bundle` (which must have an observer and a controller) for `warm_s` seconds, then
/// records `ticks` control ticks. `each(k, meas, tau_prev)` sees every tick's observer inputs
/// (k = the tick; the warm time is tick `(warm_s / dt).round()`), for a second estimator run
/// beside the loop.
pub fn warm_with(
    bundle: &ScenarioBundle,
    data: &VesselData,
    warm_s: f64,
    ticks: usize,
    mut each: impl FnMut(usize, &Measurement, &Vec3),
) -> Result<Warm, crate::ModelError> {
    let seed = bundle.scenario.seed;
    let mut plant = PlantStage::build(bundle, data, seed)?;
    let design = Design::of(bundle, &mut plant.plant);
    let mut sensors = SensorStage::build(bundle, seed);
    let mut observer = ObserverStage::build(bundle, &design)?.ok_or_else(|| crate::ModelError::Warm {
        scenario: bundle.scenario.name.clone(),
        message: "the warm loop needs an observer",
    })?;
    let mut controller = ControllerStage::build(bundle, &design).ok_or_else(|| crate::ModelError::Warm {
        scenario: bundle.scenario.name.clone(),
        message: "the warm loop needs a controller",
    })?;
    let dt = design.control_dt;
    let warm_ticks = (warm_s / dt).round() as usize;
    let mut tau_prev = Vec3::zeros();
    let mut snapshot = None;
    let (mut rec_meas, mut rec_tau, mut rec_est, mut rec_dem) = (vec![], vec![], vec![], vec![]);
    for k in 0..warm_ticks + ticks {
        if k == warm_ticks {
            snapshot = Some((plant.plant.clone(), observer.observer.clone(), controller.pid.clone()));
        }
        let truth = plant.output();
        let meas = sensors.step(&truth);
        each(k, &meas, &tau_prev);
        let est = observer
            .step(&meas, &tau_prev, k as u64, truth.t)
            .map_err(|e| crate::ModelError::Diverged {
                tick: k,
                why: e.to_string(),
            })?;
        let act = controller.step(&truth, Some(&est));
        if k >= warm_ticks {
            rec_meas.push(meas);
            rec_tau.push(tau_prev);
            rec_est.push(est);
            rec_dem.push(act.demands);
        }
        plant.advance(&act.demands);
        tau_prev = act.command.tau;
    }
    let (plant_state, observer, pid) = snapshot.ok_or_else(|| crate::ModelError::Warm {
        scenario: bundle.scenario.name.clone(),
        message: "the warm loop records at least one tick",
    })?;
    Ok(Warm {
        plant: plant_state,
        observer,
        pid,
        allocation: controller.allocation,
        control_dt: dt,
        substeps: plant.substeps(),
        meas: rec_meas,
        tau_prev: rec_tau,
        est: rec_est,
        demands: rec_dem,
    })
}

impl Warm {
    /// Replays `steps` plant steps from the warm state on `plant` (a copy of [`Warm::plant`]),
    /// each control tick's demands held for its sub-steps, cycling over the recorded ticks.
    #[inline(never)]
    pub fn replay_plant(&self, plant: &mut Plant, steps: usize) {
        let n = self.demands.len() * self.substeps;
        for i in 0..steps {
            plant.step(std::hint::black_box(&self.demands[(i % n) / self.substeps]));
        }
    }

    /// Replays `steps` observer steps on `obs` (a copy of [`Warm::observer`]) with the recorded
    /// inputs, cycling over them; returns the sum of the north estimates (so nothing is dropped).
    #[inline(never)]
    pub fn replay_observer(&self, obs: &mut Observer, steps: usize) -> Result<f64, crate::ModelError> {
        let mut acc = 0.0;
        for i in 0..steps {
            let k = i % self.meas.len();
            let e = obs
                .step(
                    std::hint::black_box(&self.meas[k]),
                    std::hint::black_box(&self.tau_prev[k]),
                    self.control_dt,
                )
                .map_err(crate::ModelError::Replay)?;
            acc += e.eta[0];
        }
        Ok(acc)
    }
}
