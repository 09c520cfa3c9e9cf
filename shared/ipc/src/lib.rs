//! The iceoryx2 pipeline: the same pure step functions as `dp simulate`, in four processes
//! (dp-plant, dp-sensors, dp-observer, dp-controller) that talk only through zero-copy
//! iceoryx2 channels, and the `dp run` launcher that starts, records and supervises them.
//!
//! - [`isolation`]: one iceoryx2 config (prefix and root) per run, and its clean-up.
//! - [`ports`]: nodes, the run's services, publisher+notifier and subscriber+listener pairs.
//! - [`child`]: what the processes share (options, set-up, WaitSet, barrier, reports).
//! - [`roles`]: the four per-process loops.
//! - [`launcher`]: `dp run`.
//! - [`latency`], [`gains`], [`sys`]: histograms, live gains, signals and child processes.
//!
//! `docs/architecture.md` describes the processes, channels and the tick protocol.

pub mod bench;
pub mod child;
pub mod gains;
pub mod isolation;
pub mod latency;
pub mod launcher;
pub mod ports;
pub mod roles;
pub mod sys;

pub use child::{Mode, Poll, Waiting};
pub use isolation::RunIpc;
pub use launcher::{LaunchOptions, Outcome, launch};
