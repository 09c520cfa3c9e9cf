//! What building the model can fail on: the data it is given and the vessel file's choices the
//! model cannot take. Each message names the file or the part.

use crate::observer::Divergence;

/// A model that cannot be built (or a warm-up replay that diverged).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ModelError {
    /// A data or configuration file that could not be read (its own message names it).
    #[error("{0}")]
    Data(String),
    /// A gain set with a switch code that is none of the switch's values.
    #[error("gains: {0}")]
    Gains(#[from] dp_config::gains::UnknownCode),
    /// More thrusters than the fixed-size allocation holds.
    #[error("{units} thrusters; at most {max} are supported")]
    TooManyUnits { units: usize, max: usize },
    /// A fluid-memory state-space block of too high an order.
    #[error("{file}: fluid_memory_ss block {row}{col} has order {order}; at most 4 is supported")]
    FluidMemoryOrder {
        file: String,
        row: usize,
        col: usize,
        order: usize,
    },
    /// An RAO table whose headings are not the uniform grid.
    #[error("{file}: headings_rad must be the uniform grid 0, 2π/{n}, …; entry {index} is {value}")]
    HeadingGrid {
        file: String,
        n: usize,
        index: usize,
        value: f64,
    },
    /// Two RAO tables on different heading grids.
    #[error("{first} and {second} must share one heading grid")]
    HeadingGridsDiffer { first: String, second: String },
    /// A failure case that names a unit the vessel does not have.
    #[error("failure.unit: `{0}` is not a thruster of the vessel")]
    UnknownUnit(String),
    /// M_RB + M_A without a Cholesky factor.
    #[error("{file}: M_RB + M_A is not symmetric positive definite")]
    MassNotPositive { file: String },
    /// A force RAO table without its phase.
    #[error("{file}: the force RAO has no phase")]
    NoPhase { file: String },
    /// The linearised observer's matrix has no inverse at a frequency.
    #[error("the linearised observer is singular at ω = {omega} rad/s")]
    SingularResponse { omega: f64 },
    /// The observer diverged while the warm loop ran.
    #[error("the observer diverged at tick {tick}: {why}")]
    Diverged { tick: usize, why: String },
    /// A mass matrix without an inverse.
    #[error("the {of}'s mass matrix is singular")]
    SingularMass { of: &'static str },
    /// An EKF of a state count it does not have.
    #[error("an EKF has {base} or {} states, not {states}", base + 1)]
    EkfStates { base: usize, states: usize },
    /// The EKF's crane state without the crane's geometry.
    #[error("the EKF with a crane state needs the crane geometry")]
    EkfNeedsCrane,
    /// A scenario the warm-up loop (the step benchmarks) cannot run.
    #[error("scenario {scenario}: {message}")]
    Warm { scenario: String, message: &'static str },
    /// The observer diverged in a replay of recorded inputs.
    #[error("the observer diverged in the replay: {0}")]
    Replay(Divergence),
}
