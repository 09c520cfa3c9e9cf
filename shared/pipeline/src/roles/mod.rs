//! The four roles, each one [`Stage`](dp_transport::Stage) on the one stage driver
//! ([`dp_transport::drive`]) around its step from [`dp_model::stages`] — the same steps
//! [`dp_sim::ClosedLoop::tick`] composes in one process.

pub mod controller;
pub mod observer;
pub mod plant;
pub mod sensors;

use dp_msgs::Role;
use std::process::ExitCode;

/// The `main` of the process of `role`.
pub fn main(role: Role) -> ExitCode {
    match role {
        Role::Plant => crate::child::main::<plant::PlantRole>(),
        Role::Sensors => crate::child::main::<sensors::SensorsRole>(),
        Role::Observer => crate::child::main::<observer::ObserverRole>(),
        Role::Controller => crate::child::main::<controller::ControllerRole>(),
        Role::Launcher | Role::Tui => {
            eprintln!("{} is not a pipeline process", role.name());
            ExitCode::FAILURE
        }
    }
}
