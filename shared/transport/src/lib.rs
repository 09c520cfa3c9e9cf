//! The transport of the dp pipeline: what any process of a run — ours, the TUI's, a tool's —
//! needs to take part, and nothing of the model.
//!
//! - [`isolation`]: one iceoryx2 config (prefix and root) per run, and its clean-up.
//! - [`ports`]: nodes, the run's services, publisher+notifier and subscriber+listener pairs.
//! - [`wait`]: a WaitSet with its listeners, the poll before blocking.
//! - [`stage`]: a stage's command line, its monitoring ports, the start-up barrier, the end.
//! - [`pacer`]: the paced release grid.
//! - [`driver`]: the one tick loop (wait for input k, step, publish, record latency, between
//!   ticks) that every role plugs its step into.
//! - [`latency`], [`sys`]: histograms, signals and child processes.
//!
//! `docs/architecture.md` describes the processes and the tick protocol; `docs/protocol.md` what
//! an outside process needs to take a role.

pub mod driver;
pub mod isolation;
pub mod latency;
pub mod pacer;
pub mod ports;
pub mod stage;
pub mod sys;
pub mod wait;

pub use driver::{Flow, Lead, Stage, StepCx, drive};
pub use isolation::RunIpc;
pub use stage::{Mode, StageArgs, Waiting};
pub use wait::Poll;
