//! A warm closed loop for the step benchmarks (benches/steps.rs) and the allocation test
//! (tests/alloc_free.rs, which includes this file by path): the sea-state-2 scenario with its
//! vessel and the vessel data, run with the roles' own steps (`dp_model::stages`, in the order of the
//! reference runner) up to a warm time.
//! From there it keeps the parts' states and records the inputs each part sees over the next
//! ticks, so a benchmark replays exactly what the running loop would have fed it.
#![allow(dead_code)]

use dp_config::ScenarioBundle;
use dp_config::data::DataDir;
use dp_model::Vec3;
use dp_model::control::{Allocation, Pid};
use dp_model::observer::{Estimate, Observer};
use dp_model::stages::{ControllerStage, Design, ObserverStage, PlantStage, SensorStage};
#[path = "observer_baseline.rs"]
mod observer_baseline;
use dp_model::plant::{MAX_UNITS, Plant, VesselData};
use dp_model::sensors::Measurement;
use observer_baseline::BaselineObserver;
use std::path::Path;

/// The default scenario.
pub const SCENARIO: &str = "config/scenarios/sea_state_2.toml";

/// The parts' states at the warm time and what they see over the following ticks.
pub struct Warm {
    pub plant: Plant,
    pub observer: Observer,
    pub baseline: BaselineObserver,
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

fn row_major(m: &dp_model::Mat3) -> [[f64; 3]; 3] {
    std::array::from_fn(|i| std::array::from_fn(|j| m[(i, j)]))
}

/// Runs the default scenario for `warm_s` seconds, then records `ticks` control ticks.
pub fn warm(warm_s: f64, ticks: usize) -> Warm {
    let root = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."));
    let bundle = ScenarioBundle::load(&root.join(SCENARIO)).expect("default scenario loads");
    let data =
        VesselData::load(&DataDir::resolve(None).expect("data directory"), &bundle.vessel).expect("vessel data loads");
    let seed = bundle.scenario.seed;
    // The roles exactly as the runners build and step them (dp_model::stages).
    let mut plant = PlantStage::build(&bundle, &data, seed).expect("plant");
    let design = Design::of(&bundle, &mut plant.plant);
    let mut sensors = SensorStage::build(&bundle, seed);
    let mut observer = ObserverStage::build(&bundle, &design)
        .expect("observer")
        .expect("the scenario has an observer");
    let mut controller = ControllerStage::build(&bundle, &design).expect("the scenario has a controller");
    let gains = bundle.gains.resolve();
    let mut baseline = BaselineObserver::new(
        &gains,
        &row_major(&design.m),
        &row_major(&design.d),
        design.setpoint.into(),
        design.crane,
    )
    .expect("baseline");
    let bias = design.initial_bias();
    baseline.set_bias([bias[0], bias[1], bias[2]]);
    let dt = design.control_dt;
    let warm_ticks = (warm_s / dt).round() as usize;

    let mut tau_prev = Vec3::zeros();
    let mut snapshot = None;
    let (mut rec_meas, mut rec_tau, mut rec_est, mut rec_dem) = (vec![], vec![], vec![], vec![]);
    for k in 0..warm_ticks + ticks {
        if k == warm_ticks {
            snapshot = Some((
                plant.plant.clone(),
                observer.observer.clone(),
                baseline.clone(),
                controller.pid.clone(),
            ));
        }
        let truth = plant.output();
        let meas = sensors.step(&truth);
        let est = observer
            .step(&meas, &tau_prev, k as u64, truth.t)
            .expect("observer stays bounded");
        baseline.step(&meas, &tau_prev, dt).expect("baseline stays bounded");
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
    let (plant_state, observer, baseline, pid) = snapshot.expect("at least one recorded tick");
    Warm {
        plant: plant_state,
        observer,
        baseline,
        pid,
        allocation: controller.allocation,
        control_dt: dt,
        substeps: plant.substeps(),
        meas: rec_meas,
        tau_prev: rec_tau,
        est: rec_est,
        demands: rec_dem,
    }
}
