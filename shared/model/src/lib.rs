//! Pure physics of a heavy-lift crane vessel on dynamic positioning (Ye, Godjevac, Baldi,
//! Hopman): the 6-DOF S-175 vessel with wind, waves and current, the hydraulic crane moored to a
//! platform, diesel-driven propulsion, the DP PID with thrust allocation, sensors, and the joint
//! position / crane-force observer. No IPC: every part is a struct with an allocation-free step.

pub mod analysis;
pub mod ballast;
pub mod control;
pub mod crane;
pub mod ekf;
pub mod env;
pub mod error;
pub mod hull_drag;
pub mod math;
pub mod observer;
pub mod oscillators;
pub mod plant;
pub mod propulsion;
pub mod rng;
pub mod sensors;
pub mod stages;
/// Paper gains and crane geometry for the tests of this crate and its test targets.
#[doc(hidden)]
pub mod test_support;
pub mod tuning;
pub mod vessel;
pub mod warm;
pub mod waves;
pub mod wind;

pub use error::ModelError;
pub use math::{Mat3, Mat6, Vec3, Vec6};
pub use plant::{ExternalLoad, Loads, Plant, PlantOutput, VesselData};
