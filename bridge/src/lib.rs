//! `dp-bridge`: one run's iceoryx2 domain on this host joined to Zenoh, so the pipeline's
//! processes can sit on several machines. The same repr(C) bytes that travel in
//! shared memory travel on the Zenoh key expressions `dp/<run>/<service>` ([`keys`]); each
//! bridge checks its peers' wire layout at connect ([`advert`]), refuses to run
//! unauthenticated ([`auth`]), logs the peers Zenoh refused ([`log`]), and reports a peer that
//! disappears within the link lease ([`Bridge::health`], [`Bridge::wait_fault`]).
//!
//! - [`bridge`]: [`Bridge::start`], the session's life; [`config`] what a bridge does and the
//!   Zenoh session it opens with; [`health`] its faults and counters; `discovery` the peer
//!   bridges; `forward` both forwarding directions.
//! - [`wire`]: payloads as bytes, and the checks bytes from the network pass.
//! - [`certs`]: the test certificate set and ready Zenoh config files (`dp-bridge certs`).
//! - [`bench`]: bridged hops against a raw Zenoh ping-pong (`dp-bridge bench`).
//!
//! docs/bridge.md describes the split deployment and the security
//! set-up.

pub mod advert;
pub mod auth;
pub mod bench;
pub mod bridge;
pub mod certs;
pub mod config;
mod discovery;
mod forward;
pub mod health;
pub mod keys;
pub mod log;
pub mod wire;

pub use bridge::Bridge;
pub use config::{BridgeConfig, Endpoints, host_name};
pub use forward::QUEUE;
pub use health::{Fault, FaultKind, Health, Peer};
