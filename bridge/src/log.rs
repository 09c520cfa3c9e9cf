//! Logging, and the record of refused peers.
//!
//! Zenoh logs through `tracing`, and logs a refused connection (a failed user/password
//! challenge) only at `debug` level, a failed QUIC/TLS handshake (a missing or wrong client
//! certificate) as a warning of its QUIC acceptor. [`init`] installs a subscriber that writes warnings and errors to stderr (more with
//! `RUST_LOG`, e.g. `RUST_LOG=zenoh=debug`) and, whatever `RUST_LOG` says, turns each of those
//! refusals into a `dp-bridge: refused ...` line on stderr and an entry of [`refusals`]
//! (which `Bridge::health` reports).
//!
//! The connecting side's own failures are logged by Zenoh's orchestrator at `debug`, one line
//! per attempt ("Unable to connect to configured peer quic/…! … invalid peer certificate: …"),
//! while the session's open waits for its whole connect timeout and then reports only
//! "Timeout!". A failed TLS name check (the listener's certificate does not name the host
//! connected to) can never succeed on a retry: [`open_session`] watches those lines and
//! returns the name check's failure as soon as Zenoh logs it.

use std::sync::{Mutex, OnceLock};
use tracing::field::{Field, Visit};
use tracing::{Event, Level, Subscriber};
use tracing_subscriber::layer::{Context, Layer, SubscriberExt};
use tracing_subscriber::{EnvFilter, Registry, filter::filter_fn};

static REFUSALS: Mutex<Vec<String>> = Mutex::new(Vec::new());
/// The connecting side's failed TLS name checks, as Zenoh logged them.
static NAME_FAULTS: Mutex<Vec<String>> = Mutex::new(Vec::new());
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
        let names = NameFaultLayer.with_filter(filter_fn(|m| m.target().starts_with(ORCHESTRATOR)));
        let subscriber = Registry::default().with(fmt).with(refusals).with(names);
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

/// The target of Zenoh's connect attempts.
const ORCHESTRATOR: &str = "zenoh::net::runtime::orchestrator";

/// Whether a line of Zenoh's orchestrator says a connection failed on the TLS name check
/// (rustls: `invalid peer certificate: certificate not valid for name …`, or
/// `NotValidForName` in its debug form).
fn is_name_fault(message: &str) -> bool {
    message.contains("not valid for name") || message.contains("NotValidForName")
}

struct NameFaultLayer;

impl<S: Subscriber> Layer<S> for NameFaultLayer {
    fn on_event(&self, event: &Event<'_>, _ctx: Context<'_, S>) {
        let mut m = Message::default();
        event.record(&mut m);
        if is_name_fault(&m.0)
            && let Ok(mut v) = NAME_FAULTS.lock()
        {
            v.push(m.0);
        }
    }
}

fn name_faults_len() -> usize {
    NAME_FAULTS.lock().map(|v| v.len()).unwrap_or(0)
}

fn name_fault_since(n: usize) -> Option<String> {
    NAME_FAULTS.lock().ok().and_then(|v| v.get(n).cloned())
}

/// Why a Zenoh session did not open.
#[derive(Debug, thiserror::Error)]
pub enum OpenError {
    #[error(
        "the TLS name check failed: the listener's certificate does not name the host connected to \
         (Zenoh, {ms} ms after the open: {line}). Connect to a name the certificate has, or write the \
         certificates for this host (`dp-bridge certs DIR --address HOST:PORT` puts HOST into them)"
    )]
    NameCheck { line: String, ms: u128 },
    #[error("{0}")]
    Zenoh(zenoh::Error),
}

/// How often [`open_session`] looks for a failed name check while the open waits.
const NAME_POLL: std::time::Duration = std::time::Duration::from_millis(20);

/// Opens a Zenoh session (`zenoh::open`), and returns at once with [`OpenError::NameCheck`]
/// when Zenoh logs that a connect attempt failed the TLS name check, instead of after the
/// whole connect timeout. The open goes on in its thread until its own timeout; a session it
/// still opened then is closed.
pub fn open_session(z: zenoh::Config) -> Result<zenoh::Session, OpenError> {
    use zenoh::Wait;
    init();
    let before = name_faults_len();
    let start = std::time::Instant::now();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::Builder::new()
        .name("dp-bridge-open".into())
        .spawn(move || {
            let r = zenoh::open(z).wait();
            if let Err(std::sync::mpsc::SendError(Ok(s))) = tx.send(r) {
                let _ = s.close().wait();
            }
        })
        .map_err(|e| OpenError::Zenoh(e.into()))?;
    loop {
        match rx.recv_timeout(NAME_POLL) {
            Ok(r) => return r.map_err(OpenError::Zenoh),
            Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => {
                return Err(OpenError::Zenoh("the Zenoh open thread ended without a result".into()));
            }
            Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {
                if let Some(line) = name_fault_since(before) {
                    return Err(OpenError::NameCheck {
                        line,
                        ms: start.elapsed().as_millis(),
                    });
                }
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

    #[test]
    fn a_failed_name_check_is_told_from_other_connect_failures() {
        assert!(is_name_fault(
            "Unable to connect to configured peer quic/127.0.0.1:7547! Can not create a new QUIC link bound to 127.0.0.1:7547: the cryptographic handshake failed: error 42: invalid peer certificate: certificate not valid for name \"127.0.0.1\"; certificate is only valid for DnsName(\"localhost\")"
        ));
        assert!(!is_name_fault(
            "Unable to connect to configured peer quic/127.0.0.1:7547! Can not create a new QUIC link bound to 127.0.0.1:7547: timed out"
        ));
    }
}
