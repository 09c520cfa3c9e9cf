//! The joint position / crane-force observer (`dp_model::observer`, the code `dp observe` runs)
//! as an FMI 2.0 co-simulation FMU.
//!
//! - [`vars`]: the variable table (value references, names, units), the start-value file and
//!   `modelDescription.xml`;
//! - [`instance`]: one instance's state machine in safe Rust;
//! - [`ffi`]: the exported `fmi2*` C functions.
//!
//! `dp fmu` packs the shared library built from this crate with the model description; see
//! docs/fmu.md.

pub mod ffi;
pub mod instance;
pub mod vars;

/// What setting the FMU up can fail on, as its log says it: the resource location, the
/// start-value file (with its line), the instantiation's arguments.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct FmuError(pub String);

pub use vars::{MODEL_IDENTIFIER, Setup};

use dp_config::data::DataDir;
use dp_config::gains::ObserverGains;
use dp_model::Vec3;
use dp_model::vessel::VesselModel;

impl Setup {
    /// The set-up `dp observe --gains … --vessel …` runs with (no scenario): the observer model
    /// and crane from the vessel file and the data directory, η_ref = 0, b̂(0) = 0, the crane
    /// term and the wind term (eq. 24, the vessel's wind coefficients) on, and the observer
    /// step `step` (s).
    pub fn from_files(
        gains: &ObserverGains,
        vessel: &dp_config::Vessel,
        dir: &DataDir,
        step: f64,
    ) -> Result<Setup, dp_model::ModelError> {
        let (m, d, crane) = VesselModel::observer_from_files(vessel, dir)?;
        let mut wind = dp_model::wind::WindLoadModel::of_vessel(vessel, dir)
            .map_err(|e| dp_model::ModelError::Data(e.to_string()))?;
        // The FMU carries the wind model's figures, not the ship type's name they came from.
        wind.areas.blendermann_type.clear();
        Ok(Setup {
            gains: *gains,
            m,
            d,
            crane,
            crane_enabled: true,
            eta_ref: Vec3::zeros(),
            bias0: Vec3::zeros(),
            step,
            wind: Some(wind),
        })
    }
}

/// The default set-up (config/vessels/s175.toml, config/gains/default.toml, 10 Hz) for tests.
#[doc(hidden)]
pub fn test_setup() -> Setup {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let gains: dp_config::Gains = dp_config::load::load_validated(&root.join("config/gains/default.toml")).unwrap();
    let vessel: dp_config::Vessel = dp_config::load::load_validated(&root.join("config/vessels/s175.toml")).unwrap();
    let dir = DataDir::resolve(None).unwrap();
    Setup::from_files(&gains.resolve(), &vessel, &dir, 1.0 / 10.0).unwrap()
}
