//! The bridge's faults, peers and counters, shared by its threads.

use dp_msgs::Channel;
use std::sync::atomic::{AtomicBool, AtomicU64};
use std::sync::{Condvar, Mutex};
use std::time::{Duration, Instant};

/// What went wrong.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FaultKind {
    /// A checked peer bridge's liveliness token disappeared: killed, stopped, or link cut.
    PeerLost,
    /// A peer bridge with another wire layout or protocol version (refused).
    LayoutMismatch,
    /// Bytes from Zenoh that are no valid payload of their channel.
    BadSample,
    /// An iceoryx2 or Zenoh error on this host.
    Local,
}

#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Fault {
    pub kind: FaultKind,
    pub message: String,
    /// Time from the bridge's start to the fault.
    pub after: Duration,
}

impl std::fmt::Display for Fault {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.message)
    }
}

/// A peer bridge whose layout was checked.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Peer {
    pub zid: String,
    pub label: String,
    pub to_zenoh: Vec<String>,
    pub from_zenoh: Vec<String>,
}

/// The bridge's state now.
#[derive(Debug, Clone)]
pub struct Health {
    pub zid: String,
    pub peers: Vec<Peer>,
    /// Samples forwarded per channel, iceoryx2 → Zenoh.
    pub to_zenoh: Vec<(Channel, u64)>,
    /// Samples forwarded per channel, Zenoh → iceoryx2.
    pub from_zenoh: Vec<(Channel, u64)>,
    /// Monitoring samples dropped because the queue into iceoryx2 was full.
    pub dropped: u64,
    /// Lossless samples written into iceoryx2 that reached no local subscriber: none was
    /// there, or one that has not received since this bridge's publisher appeared and whose
    /// buffer was full (iceoryx2 then drops rather than wait for a receiver that may never
    /// come). Zero in a healthy run.
    pub undelivered: u64,
    /// Incoming connections refused in this process so far (failed authentication).
    pub refusals: Vec<String>,
    pub fault: Option<Fault>,
}

pub(crate) struct State {
    pub(crate) peers: Vec<Peer>,
    pub(crate) fault: Option<Fault>,
}

pub(crate) struct Shared {
    pub(crate) started: Instant,
    pub(crate) stop: AtomicBool,
    pub(crate) state: Mutex<State>,
    pub(crate) changed: Condvar,
    pub(crate) sent: Vec<AtomicU64>,
    pub(crate) received: Vec<AtomicU64>,
    pub(crate) dropped: AtomicU64,
    pub(crate) undelivered: AtomicU64,
}

impl Shared {
    /// Counters for `to_zenoh` and `from_zenoh` channels, no peer, no fault.
    pub(crate) fn new(to_zenoh: usize, from_zenoh: usize) -> Self {
        Shared {
            started: Instant::now(),
            stop: AtomicBool::new(false),
            state: Mutex::new(State {
                peers: Vec::new(),
                fault: None,
            }),
            changed: Condvar::new(),
            sent: (0..to_zenoh).map(|_| AtomicU64::new(0)).collect(),
            received: (0..from_zenoh).map(|_| AtomicU64::new(0)).collect(),
            dropped: AtomicU64::new(0),
            undelivered: AtomicU64::new(0),
        }
    }

    pub(crate) fn fault(&self, kind: FaultKind, message: String) {
        let mut s = self.state.lock().expect("bridge state");
        if s.fault.is_none() {
            s.fault = Some(Fault {
                kind,
                message,
                after: self.started.elapsed(),
            });
        }
        drop(s);
        self.changed.notify_all();
    }
}
