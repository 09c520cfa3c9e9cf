//! The dp pipeline: the same pure steps as `dp simulate` ([`dp_model::stages`]) in four
//! processes (dp-plant, dp-sensors, dp-observer, dp-controller) on the one stage driver of
//! [`dp_transport`], and the `dp run` launcher that starts, records and supervises them — its
//! own processes or outside ones (`--exec`).
//!
//! - [`child`]: a pipeline process's command line, the loading of its part, its `main`.
//! - [`roles`]: the four stages.
//! - [`launcher`]: `dp run` (spawning, supervision); [`recorder`]: its rows and telemetry.
//! - [`gains`]: live observer gains; [`bench`]: the raw ping-pong of `dp bench`.
//!
//! `docs/architecture.md` describes the processes, channels and the tick protocol.

pub mod bench;
pub mod child;
pub mod launcher;
pub mod recorder;
pub mod roles;

pub use dp_transport::{Mode, Poll, RunIpc, Waiting};
pub use launcher::{LaunchOptions, Outcome, launch};
