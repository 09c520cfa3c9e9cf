//! Logging, and the record of refused peers.
//!
//! Zenoh logs through `tracing`, and logs a refused connection (a failed user/password
//! challenge) only at `debug` level, a failed QUIC/TLS handshake (a missing or wrong client
//! certificate) as a warning of its QUIC acceptor. [`init`] installs a subscriber that writes warnings and errors to stderr (more with
//! `RUST_LOG`, e.g. `RUST_LOG=zenoh=debug`) and, whatever `RUST_LOG` says, turns each of those
//! refusals into a `dp-bridge: refused ...` line on stderr and an entry of [`refusals`]
//! (which `Bridge::health` reports).

use std::sync::{Mutex, OnceLock};
use tracing::field::{Field, Visit};
use tracing::{Event, Level, Subscriber};
use tracing_subscriber::layer::{Context, Layer, SubscriberExt};
use tracing_subscriber::{EnvFilter, Registry, filter::filter_fn};

static REFUSALS: Mutex<Vec<String>> = Mutex::new(Vec::new());
static INIT: OnceLock<bool> = OnceLock::new();

/// Installs the process's tracing subscriber (once; `false` when another subscriber was
/// installed first, in which case refusals are logged by that one only and not counted).
pub fn init() -> bool {
    *INIT.get_or_init(|| {
        let env = EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new("warn"));
        let fmt = tracing_subscriber::fmt::layer()
            .with_writer(std::io::stderr)
            .with_filter(env);
        let refusals = RefusalLayer.with_filter(filter_fn(|m| is_refusal_target(m.target())));
        let subscriber = Registry::default().with(fmt).with(refusals);
        tracing::subscriber::set_global_default(subscriber).is_ok()
    })
}

/// Every refusal logged in this process so far (oldest first).
pub fn refusals() -> Vec<String> {
    REFUSALS.lock().map(|v| v.clone()).unwrap_or_default()
}

fn is_refusal_target(target: &str) -> bool {
    target.starts_with("zenoh_transport::unicast::establishment::accept")
        || target.starts_with("zenoh_transport::unicast::manager")
        || target.starts_with("zenoh_link_commons::quic")
        || target.starts_with("zenoh_link_quic")
}

/// Whether a zenoh log line says that an incoming connection was refused.
fn is_refusal(target: &str, level: &Level, message: &str) -> bool {
    if target.starts_with("zenoh_link_commons::quic") || target.starts_with("zenoh_link_quic") {
        // A failed handshake of an incoming link, at warn: `QUIC acceptor failed:
        // TransportError(… reason: "peer sent no certificates")` or `… "invalid peer
        // certificate: BadSignature"`; a link that failed after the handshake: `Cannot accept
        // QUIC connection: …` (error). Not the connecting side's own lines.
        return message.starts_with("QUIC acceptor failed") || message.starts_with("Cannot accept QUIC connection");
    }
    if target.starts_with("zenoh_transport::unicast::manager") {
        return message.starts_with("Failed to accept link");
    }
    *level <= Level::DEBUG && !message.starts_with("New transport link accepted")
}

struct RefusalLayer;

#[derive(Default)]
struct Message(String);

impl Visit for Message {
    fn record_debug(&mut self, field: &Field, value: &dyn std::fmt::Debug) {
        if field.name() == "message" {
            self.0 = format!("{value:?}");
        }
    }
    fn record_str(&mut self, field: &Field, value: &str) {
        if field.name() == "message" {
            self.0 = value.to_string();
        }
    }
}

impl<S: Subscriber> Layer<S> for RefusalLayer {
    fn on_event(&self, event: &Event<'_>, _ctx: Context<'_, S>) {
        let meta = event.metadata();
        let mut m = Message::default();
        event.record(&mut m);
        if is_refusal(meta.target(), meta.level(), &m.0) {
            eprintln!("dp-bridge: refused an incoming Zenoh connection: {}", m.0);
            if let Ok(mut v) = REFUSALS.lock() {
                v.push(m.0);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn refusals_are_told_from_ordinary_debug_lines() {
        let acc = "zenoh_transport::unicast::establishment::accept";
        assert!(is_refusal(
            acc,
            &Level::DEBUG,
            "Received a close message (reason INVALID) ..."
        ));
        assert!(!is_refusal(
            acc,
            &Level::DEBUG,
            "New transport link accepted from a to b"
        ));
        let quic = "zenoh_link_commons::quic::unicast";
        assert!(is_refusal_target(quic));
        assert!(is_refusal(
            quic,
            &Level::WARN,
            "QUIC acceptor failed: TransportError(Error { code: Code::crypto(74), frame: None, reason: \"peer sent no certificates\" })"
        ));
        assert!(is_refusal(quic, &Level::ERROR, "Cannot accept QUIC connection: x"));
        // Accepting, or the connecting side loading its own certificates, is no refusal.
        assert!(!is_refusal(
            "zenoh_link_quic::unicast",
            &Level::DEBUG,
            "Accepted QUIC connection on 127.0.0.1:1: 127.0.0.1:2. Common Name: dp-bridge client."
        ));
        assert!(!is_refusal(
            quic,
            &Level::DEBUG,
            "Loading client authentication key and certificate..."
        ));
        assert!(!is_refusal_target("zenoh::net::routing"));
    }
}
