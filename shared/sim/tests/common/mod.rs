//! Scenario and data loading shared by the integration tests of dp-sim.
#![allow(dead_code)] // each test binary uses a part

use dp_config::ScenarioBundle;
use dp_config::data::DataDir;
use dp_model::plant::VesselData;
use std::path::PathBuf;

/// `config/scenarios/<name>.toml` (name may hold a folder, e.g. `feedforward/c_feedforward`).
pub fn scenario_path(name: &str) -> PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(format!("config/scenarios/{name}.toml"))
}

pub fn scenario(name: &str) -> ScenarioBundle {
    ScenarioBundle::load(&scenario_path(name)).unwrap_or_else(|e| panic!("{e}"))
}

/// The vessel data of a scenario from the default data directory.
pub fn data(b: &ScenarioBundle) -> VesselData {
    VesselData::load(&DataDir::resolve(None).unwrap(), &b.vessel).unwrap()
}

/// The metrics of a whole `dp simulate` run of `b` (seed: the scenario's, or `seed`), its files
/// written into a temporary folder without plots.
pub fn run_metrics(b: &ScenarioBundle, seed: Option<u64>) -> dp_sim::Metrics {
    let dir = tempfile::tempdir().unwrap();
    let opts = dp_sim::run::RunOptions {
        out: dir.path().to_path_buf(),
        seed,
        duration: None,
        plots: false,
        output: Default::default(),
    };
    dp_sim::run::simulate(b, &data(b), &opts, &mut |_, _| {}).unwrap_or_else(|e| panic!("{}: {e}", b.scenario.name))
}
