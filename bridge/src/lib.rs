//! `dp-bridge`: one run's iceoryx2 domain on this host joined to Zenoh, so the pipeline's
//! processes can sit on several machines. The same repr(C) bytes that travel in
//! shared memory travel on the Zenoh key expressions `dp/<run>/<service>` ([`keys`]); each
//! bridge checks its peers' wire layout at connect ([`advert`]), refuses to run
//! unauthenticated ([`auth`]), logs the peers Zenoh refused ([`log`]), and reports a peer that
//! disappears within the link lease ([`Bridge::health`], [`Bridge::wait_fault`]).
//!
//! - [`bridge`]: [`Bridge::start`] and the forwarding threads.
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
pub mod keys;
pub mod log;
pub mod wire;

pub use bridge::{Bridge, BridgeConfig, Endpoints, Fault, FaultKind, Health, Peer};
