//! `dp tui`: the tuning terminal UI of the crane-vessel DP pipeline.
//!
//! Layout after tokio-console: [`state`] holds the data and draws nothing, [`view`] draws and
//! changes nothing, [`input`] is the key table that drives dispatch and the help, and
//! [`update::update`] is the one pure function that changes the state, returning the effects
//! (publish gains, save a gain file, run control, quit) that [`app`] executes.

pub mod app;
pub mod format;
pub mod gainfile;
pub mod input;
pub mod ipc;
pub mod pipeline;
pub mod rows;
pub mod state;
pub mod terminal;
pub mod update;
pub mod view;

#[cfg(test)]
mod tests_support;
