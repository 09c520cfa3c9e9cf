//! A warm closed loop for the step benchmarks (benches/steps.rs) and the allocation test
//! (tests/alloc_free.rs, which includes this file by path): the sea-state-2 scenario with its
//! vessel and the vessel data, run in the order of the reference runner (plant output, sensors,
//! observer with the previous command, PID + allocation, plant sub-steps) up to a warm time.
//! From there it keeps the parts' states and records the inputs each part sees over the next
//! ticks, so a benchmark replays exactly what the running loop would have fed it.
#![allow(dead_code)]

use dp_config::ScenarioBundle;
use dp_config::data::DataDir;
use dp_model::Vec3;
use dp_model::control::{Allocation, Pid};
use dp_model::observer::{Estimate, Observer};
use dp_model::observer_baseline::BaselineObserver;
use dp_model::plant::{MAX_UNITS, Plant, VesselData};
use dp_model::sensors::{Measurement, Sensors};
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
    let s = &bundle.scenario;
    let mut plant = Plant::new(s, &bundle.vessel, &data).expect("plant");
    let mut sensors = Sensors::new(&s.sensors, s.seed);
    let (m, d) = plant.observer_model(&s.observer);
    let crane = plant.crane_geometry();
    let gains = bundle.gains.resolve();
    let sp = s.controller.setpoint;
    let mut observer = Observer::new(&gains, m, d, Vec3::from(sp), crane).expect("observer");
    let mut baseline = BaselineObserver::new(&gains, &row_major(&m), &row_major(&d), sp, crane).expect("baseline");
    let tau_env = plant.mean_environment_load();
    let env = dp_model::math::dp3(&tau_env);
    let bias = dp_model::math::initial_bias(&tau_env, sp[2]);
    observer.set_bias(bias);
    baseline.set_bias([bias[0], bias[1], bias[2]]);
    let mut pid = Pid::new(&s.controller);
    pid.initialise_integral(&env, sp[2]);
    let allocation = Allocation::new(&bundle.vessel.propulsion.allocation);
    let n = allocation.len();
    let dt = s.rates.control_dt();
    let substeps = s.rates.substeps();
    let warm_ticks = (warm_s / dt).round() as usize;

    let mut tau_prev = Vec3::zeros();
    let mut snapshot = None;
    let (mut rec_meas, mut rec_tau, mut rec_est, mut rec_dem) = (vec![], vec![], vec![], vec![]);
    for k in 0..warm_ticks + ticks {
        if k == warm_ticks {
            snapshot = Some((plant.clone(), observer.clone(), baseline.clone(), pid.clone()));
        }
        let truth = plant.output();
        let e = &truth.eta;
        let meas = sensors.sample(e[0], e[1], e[5], e[3], e[4], truth.tension);
        let est = observer.step(&meas, &tau_prev, dt).expect("observer stays bounded");
        baseline.step(&meas, &tau_prev, dt).expect("baseline stays bounded");
        let cmd = pid.step(&est.eta, &est.nu, &est.crane, dt);
        let mut demands = [0.0; MAX_UNITS];
        allocation.allocate(&cmd.tau, &mut demands[..n]);
        if k >= warm_ticks {
            rec_meas.push(meas);
            rec_tau.push(tau_prev);
            rec_est.push(est);
            rec_dem.push(demands);
        }
        for _ in 0..substeps {
            plant.step(&demands);
        }
        tau_prev = cmd.tau;
    }
    let (plant, observer, baseline, pid) = snapshot.expect("at least one recorded tick");
    Warm {
        plant,
        observer,
        baseline,
        pid,
        allocation,
        control_dt: dt,
        substeps,
        meas: rec_meas,
        tau_prev: rec_tau,
        est: rec_est,
        demands: rec_dem,
    }
}
