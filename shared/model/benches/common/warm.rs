//! The warm closed loop of the step benchmarks (benches/steps.rs), `examples/step_counts.rs` and
//! the allocation test (tests/alloc_free.rs, which include this file by path): the sea-state-2
//! scenario run to a warm time by `dp_model::warm` (the roles' own steps, in the order of the
//! reference runner), with the dynamically sized baseline observer stepped beside the loop on
//! the same inputs.
#![allow(dead_code)]

use dp_config::ScenarioBundle;
use dp_config::data::DataDir;
#[path = "observer_baseline.rs"]
mod observer_baseline;
use dp_model::plant::VesselData;
use observer_baseline::BaselineObserver;
use std::path::Path;

/// The default scenario.
pub const SCENARIO: &str = "config/scenarios/sea_state_2.toml";

/// The library's warm loop and the baseline observer's state at the warm time.
pub struct Warm {
    pub inner: dp_model::warm::Warm,
    pub baseline: BaselineObserver,
}

impl std::ops::Deref for Warm {
    type Target = dp_model::warm::Warm;
    fn deref(&self) -> &Self::Target {
        &self.inner
    }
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
    // The baseline needs the design, which the library's loop builds first: a throw-away plant
    // gives the same design (it depends only on the scenario and the seed).
    let mut plant = dp_model::stages::PlantStage::build(&bundle, &data, bundle.scenario.seed).expect("plant");
    let design = dp_model::stages::Design::of(&bundle, &mut plant.plant);
    let mut baseline = BaselineObserver::new(
        &bundle.gains.resolve(),
        &row_major(&design.m),
        &row_major(&design.d),
        design.setpoint.into(),
        design.crane,
    )
    .expect("baseline");
    let bias = design.initial_bias();
    baseline.set_bias([bias[0], bias[1], bias[2]]);
    let warm_ticks = (warm_s / design.control_dt).round() as usize;
    let mut snapshot = None;
    let inner = dp_model::warm::warm_with(&bundle, &data, warm_s, ticks, |k, meas, tau_prev| {
        if k == warm_ticks {
            snapshot = Some(baseline.clone());
        }
        baseline
            .step(meas, tau_prev, design.control_dt)
            .expect("baseline stays bounded");
    })
    .expect("warm loop");
    Warm {
        inner,
        baseline: snapshot.expect("at least one recorded tick"),
    }
}
