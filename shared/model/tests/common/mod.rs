//! Shared set-up of the model's integration tests: the default scenario, vessel and data.
#![allow(dead_code)]

use dp_config::ScenarioBundle;
use dp_config::data::DataDir;
use dp_config::scenario::{Current, Environment, Waves, Wind};
use dp_model::plant::VesselData;
use std::path::Path;
use std::sync::OnceLock;

pub fn workspace() -> &'static Path {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."))
}

/// The default scenario (sea state 2) with its vessel and gains.
pub fn bundle() -> ScenarioBundle {
    ScenarioBundle::load(&workspace().join("config/scenarios/sea_state_2.toml")).expect("default scenario loads")
}

/// The vessel data, read once per test binary.
pub fn data() -> &'static VesselData {
    static DATA: OnceLock<VesselData> = OnceLock::new();
    DATA.get_or_init(|| {
        let b = bundle();
        VesselData::load(&DataDir::resolve(None).expect("data directory"), &b.vessel).expect("vessel data loads")
    })
}

/// A scenario bundle without crane load, controller, ballast levelling or environment: the bare
/// hull.
pub fn quiet_bundle() -> ScenarioBundle {
    let mut b = bundle();
    b.scenario.environment = Environment::default();
    b.scenario.crane.enabled = false;
    b.scenario.ballast.enabled = false;
    b.scenario.controller.enabled = false;
    b.scenario.observer.enabled = false;
    b
}

pub fn waves(hs: f64, wp: f64, from_deg: f64) -> Waves {
    Waves {
        spectrum: dp_config::scenario::Spectrum::Jonswap,
        hs_m: hs,
        omega_p_rad_s: wp,
        gamma: 3.3,
        from_deg,
        components: 120,
        omega_range_rad_s: [0.25, 3.0],
        first_order: true,
        drift: true,
    }
}

pub fn wind(speed: f64, from_deg: f64) -> Wind {
    let b = bundle();
    let mut w = b.scenario.environment.wind.expect("the default scenario has wind");
    w.mean_speed_m_s = speed;
    w.from_deg = from_deg;
    w
}

pub fn current(speed: f64, from_deg: f64) -> Current {
    Current {
        speed_m_s: speed,
        from_deg,
    }
}
