//! Configuration of the crane-vessel DP simulator: scenario, vessel and observer-gain files in
//! TOML, their validation with located errors, and the loader of the S-175 data directory.

pub mod data;
pub mod embedded;
pub mod error;
pub mod gains;
pub mod load;
pub mod locate;
pub mod scenario;
pub mod vessel;

pub use error::{ConfigError, ConfigErrors, Position};
pub use gains::Gains;
pub use load::{Issues, Validate};
pub use scenario::Scenario;
pub use vessel::Vessel;

use std::path::{Path, PathBuf};

/// A scenario with its vessel and gain files, all parsed and validated, plus their paths.
#[derive(Debug, Clone, PartialEq)]
pub struct ScenarioBundle {
    pub scenario_path: PathBuf,
    pub scenario: Scenario,
    pub vessel_path: PathBuf,
    pub vessel: Vessel,
    pub gains_path: PathBuf,
    pub gains: Gains,
}

fn relative_to(base: &Path, p: &Path) -> PathBuf {
    if p.is_absolute() {
        p.to_path_buf()
    } else {
        let joined = base.parent().unwrap_or(Path::new(".")).join(p);
        // Inside the embedded tree `..` is resolved here, so messages name the real file.
        if embedded::is_builtin_config(&joined) {
            embedded::normalise(&joined)
        } else {
            joined
        }
    }
}

impl ScenarioBundle {
    /// Loads the scenario and the vessel and gain files it names (relative to the scenario
    /// file), and checks what spans files (the load against the crane's rating).
    pub fn load(scenario_path: &Path) -> Result<Self, ConfigErrors> {
        let src = load::read_text(scenario_path)?;
        Self::from_source(scenario_path, &src)
    }

    /// [`Self::load`] with the scenario's text given (e.g. edited by `dp sweep --vary`); errors
    /// are located in `src` and name `scenario_path`, against which the other files resolve.
    pub fn from_source(scenario_path: &Path, src: &str) -> Result<Self, ConfigErrors> {
        let scenario: Scenario = load::parse_validated(scenario_path, src)?;
        let vessel_path = relative_to(scenario_path, &scenario.vessel);
        let mut vessel: Vessel = load::load_validated(&vessel_path)?;
        if let Some(h) = scenario.plant.hydrodynamics {
            vessel.hydrodynamics = h;
        }
        let gains_path = relative_to(scenario_path, &scenario.gains);
        let gains = Self::load_gains(&gains_path)?;
        let mut issues = Issues::default();
        if scenario.crane.max_load_t > vessel.crane.rated_load_t {
            issues.push(
                "crane.max_load_t",
                format!(
                    "{} t exceeds the crane's rating of {} t in {}; valid: 0 to {} t",
                    scenario.crane.max_load_t,
                    vessel.crane.rated_load_t,
                    vessel_path.display(),
                    vessel.crane.rated_load_t
                ),
            );
        }
        if let Some(f) = &scenario.failure {
            let names: Vec<&str> = vessel.propulsion.thrusters.iter().map(|t| t.name.as_str()).collect();
            if !names.contains(&f.unit.as_str()) {
                issues.push(
                    "failure.unit",
                    format!(
                        "`{}` is not a thruster of {}; valid: {}",
                        f.unit,
                        vessel_path.display(),
                        names.iter().map(|n| format!("`{n}`")).collect::<Vec<_>>().join(", ")
                    ),
                );
            }
        }
        if !issues.is_empty() {
            return Err(issues.into_errors(scenario_path, src));
        }
        Ok(Self {
            scenario_path: scenario_path.to_path_buf(),
            scenario,
            vessel_path,
            vessel,
            gains_path,
            gains,
        })
    }

    /// [`Self::load`] with the scenario's gain file replaced by `gains` when given (`--gains`
    /// of `dp simulate`, `dp run` and the pipeline processes).
    pub fn load_with_gains(scenario_path: &Path, gains: Option<&Path>) -> Result<Self, ConfigErrors> {
        let mut b = Self::load(scenario_path)?;
        if let Some(g) = gains {
            b.gains = Self::load_gains(g)?;
            b.gains_path = g.to_path_buf();
        }
        Ok(b)
    }

    /// Loads and validates a gain file on its own (e.g. `dp observe --gains`).
    pub fn load_gains(path: &Path) -> Result<Gains, ConfigErrors> {
        load::load_validated(path)
    }
}
