//! The per-process loops. Each handles tick k only when all its inputs for k are there, checks
//! it got exactly k, and calls the same step as [`dp_sim::ClosedLoop::tick`].

pub mod controller;
pub mod observer;
pub mod plant;
pub mod sensors;

use dp_msgs::Role;
use std::process::ExitCode;

/// The `main` of the process of `role`.
pub fn main(role: Role) -> ExitCode {
    match role {
        Role::Plant => crate::child::main(role, plant::run, &plant::SOURCES),
        Role::Sensors => crate::child::main(role, sensors::run, &sensors::SOURCES),
        Role::Observer => crate::child::main(role, observer::run, &observer::SOURCES),
        Role::Controller => crate::child::main(role, controller::run, &controller::SOURCES),
        Role::Launcher | Role::Tui => {
            eprintln!("{} is not a pipeline process", role.name());
            ExitCode::FAILURE
        }
    }
}
