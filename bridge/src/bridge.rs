//! The bridge: one run's iceoryx2 domain on this host joined to Zenoh.
//!
//! [`Bridge::start`] opens an authenticated Zenoh session, advertises this build's wire layout
//! (`dp/<run>/@layout/<zid>`) and a liveliness token (`dp/<run>/@bridge/<zid>`), waits for the
//! configured number of peer bridges and checks each one's layout (a mismatch is refused), waits
//! until every lossless channel it publishes has a subscriber on the other side, and only then
//! forwards:
//!
//! - **iceoryx2 → Zenoh** (`to_zenoh`): a thread wakes on the channels' events, drains each
//!   subscriber and puts each sample's bytes on `dp/<run>/<service>`;
//! - **Zenoh → iceoryx2** (`from_zenoh`): each Zenoh subscriber's callback checks the bytes
//!   ([`crate::wire::WireCheck`]), writes them into a loaned iceoryx2 sample byte for byte,
//!   sends it and notifies the channel's event (as `dp_transport::ports::Out` does), through
//!   iceoryx2's thread-safe ports ([`BridgeConfig::direct`]); or, with `direct` off, hands them
//!   to a thread of the bridge that does the same (one thread wake-up more per sample).
//!
//! Lossless channels are put with blocking congestion control at real-time priority on Zenoh's
//! reliable (default) transport, and written with a publisher that waits for a full receiver
//! (or handed on through a bounded queue that blocks when full): a slow receiver slows the
//! sender down, nothing is dropped. Monitoring channels use
//! `CongestionControl::Drop` at low priority and are dropped (and counted) when the queue is full.
//!
//! A peer bridge's token disappearing (its process ended or was killed: the TCP connection
//! closes; or the link was cut: Zenoh's lease expires, [`BridgeConfig::lease`]) is a
//! [`Fault`], as is a local error. [`Bridge::health`] and [`Bridge::wait_fault`] report it.

use crate::advert::Advert;
use crate::wire::{Payload, WireCheck, bytes_of, write_into};
use crate::{auth, keys, log, with_payload};
use anyhow::{Context, Result, anyhow, bail};
use dp_msgs::Channel;
use dp_msgs::services::{self, ChannelKind};
use dp_transport::RunIpc;
use dp_transport::ports::{In, Svc, node};
use dp_transport::wait::{Attached, waitset};
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher as IoxPublisher;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::{event, publish_subscribe};
use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError, SyncSender, TrySendError, sync_channel};
use std::sync::{Arc, Condvar, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};
use zenoh::Wait;
use zenoh::bytes::ZBytes;
use zenoh::pubsub::Publisher;
use zenoh::qos::{CongestionControl, Priority};
use zenoh::sample::SampleKind;

/// Samples between the Zenoh subscribers and the thread that writes them into iceoryx2: at
/// 10 000 ticks/s, 0.4 s of every tick channel. Full, a lossless channel's callback waits (Zenoh
/// stops reading the link and the sender's blocking put waits in turn); a monitoring sample is
/// dropped.
pub const QUEUE: usize = 4096;

/// How long the forwarding threads wait before they look at the stop flag again.
const POLL: Duration = Duration::from_millis(50);

/// What one bridge does.
#[derive(Debug, Clone)]
pub struct BridgeConfig {
    /// The run's name in the key expressions (`dp/<run>/…`); the same on every host.
    pub run: String,
    /// This host's iceoryx2 domain of the run (`RunIpc::for_run(run)` or `from_parts`).
    pub ipc: RunIpc,
    /// The Zenoh configuration (Zenoh's JSON5 file format), with the authentication.
    pub zenoh: zenoh::Config,
    /// Where [`BridgeConfig::zenoh`] came from, for messages.
    pub zenoh_source: String,
    /// Endpoints to listen on (`quic/0.0.0.0:7447`), added to the file's.
    pub listen: Vec<String>,
    /// Endpoints to connect to (`quic/vessel-a:7447`), added to the file's.
    pub connect: Vec<String>,
    pub to_zenoh: Vec<Channel>,
    pub from_zenoh: Vec<Channel>,
    /// Peer bridges to wait for (and check) before forwarding. `0` **serves**: forward at once,
    /// check every peer that comes, and let peers leave without a fault (a run's side of its
    /// remote TUIs, which come and go; [`Health::peers`] are the ones connected now).
    pub peers: usize,
    /// Longest wait for the connection, the peers and their subscribers.
    pub connect_timeout: Duration,
    /// Zenoh's link lease: a link silent for this long is closed, and its peer's token with it
    /// (keep-alives every quarter of it). 800 ms notices a cut link within 1 s (plus the keep-alive wake-up and the supervisor's poll).
    pub lease: Duration,
    /// This host's name in the peers' messages (default: the host name).
    pub label: String,
    /// Zenoh → iceoryx2: write each sample into iceoryx2 from Zenoh's subscriber callback
    /// (iceoryx2's thread-safe `ipc_threadsafe` ports, the same shared memory as the run's
    /// `ipc` ones) instead of handing it to a thread of the bridge through a queue: one thread
    /// wake-up less per sample (docs/benchmarks.md). A lossless sample then blocks Zenoh's
    /// receive task while the local receiver is full, as the full queue did.
    pub direct: bool,
}

impl BridgeConfig {
    /// A bridge of `run` on `ipc`, with the Zenoh configuration file `zenoh_file` and defaults
    /// for the rest (one peer, 10 s to connect, 800 ms lease, no channel yet).
    pub fn new(run: &str, ipc: RunIpc, zenoh_file: &Path) -> Result<Self> {
        let zenoh = zenoh::Config::from_file(zenoh_file)
            .map_err(|e| anyhow!("reading the Zenoh config {}: {e}", zenoh_file.display()))?;
        Ok(Self::with_zenoh(run, ipc, zenoh, &zenoh_file.display().to_string()))
    }

    /// Like [`BridgeConfig::new`] with a Zenoh configuration already read (`source` names it).
    pub fn with_zenoh(run: &str, ipc: RunIpc, zenoh: zenoh::Config, source: &str) -> Self {
        Self {
            run: run.to_string(),
            ipc,
            zenoh,
            zenoh_source: source.to_string(),
            listen: Vec::new(),
            connect: Vec::new(),
            to_zenoh: Vec::new(),
            from_zenoh: Vec::new(),
            peers: 1,
            connect_timeout: Duration::from_secs(10),
            lease: Duration::from_millis(800),
            label: host_name(),
            direct: true,
        }
    }
}

/// The host name (for messages).
pub fn host_name() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .map(|s| s.trim().to_string())
        .ok()
        .filter(|s| !s.is_empty())
        .unwrap_or_else(|| "localhost".into())
}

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

struct State {
    peers: Vec<Peer>,
    fault: Option<Fault>,
}

struct Shared {
    started: Instant,
    stop: AtomicBool,
    state: Mutex<State>,
    changed: Condvar,
    sent: Vec<AtomicU64>,
    received: Vec<AtomicU64>,
    dropped: AtomicU64,
    undelivered: AtomicU64,
}

impl Shared {
    fn fault(&self, kind: FaultKind, message: String) {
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

/// A running bridge. Dropping it stops the threads and closes the Zenoh session (its peers then
/// see its token go).
pub struct Bridge {
    config: BridgeConfig,
    endpoints: Endpoints,
    zid: String,
    shared: Arc<Shared>,
    session: zenoh::Session,
    threads: Vec<JoinHandle<()>>,
    _keep: Kept,
}

/// The endpoints the session opens, and how each is authenticated.
#[derive(Debug, Clone, Default)]
pub struct Endpoints {
    pub listen: Vec<String>,
    pub connect: Vec<String>,
    /// e.g. `quic/0.0.0.0:7447: mutual TLS`.
    pub auth: String,
}

/// Why an event of the liveliness subscriber came.
enum PeerEvent {
    Up(String),
    Down(String),
}

/// The Zenoh configuration the bridge opens with: the file's, plus the extra endpoints,
/// multicast scouting off (peers are named by their endpoints; nothing is sent to a multicast
/// group), the lease, and a failed connect being an error.
/// Also returns the endpoints (listen, connect) and how each is authenticated.
fn session_config(c: &BridgeConfig) -> Result<(zenoh::Config, Endpoints)> {
    let mut z = c.zenoh.clone();
    let src = &c.zenoh_source;
    let insert = |z: &mut zenoh::Config, key: &str, value: String| {
        z.insert_json5(key, &value)
            .map_err(|e| anyhow!("Zenoh config {src}: setting {key} = {value}: {e}"))
    };
    let endpoints = |z: &zenoh::Config, key: &str| -> Result<Vec<String>> {
        let j = z.get_json(key).map_err(|e| anyhow!("Zenoh config {src}: {key}: {e}"))?;
        let v: serde_json::Value = serde_json::from_str(&j)?;
        Ok(auth::endpoint_list(&v))
    };
    let mut listen = endpoints(&z, "listen/endpoints")?;
    let mut connect = endpoints(&z, "connect/endpoints")?;
    for e in &c.listen {
        if !listen.contains(e) {
            listen.push(e.clone());
        }
    }
    for e in &c.connect {
        if !connect.contains(e) {
            connect.push(e.clone());
        }
    }
    insert(&mut z, "listen/endpoints", serde_json::to_string(&listen)?)?;
    insert(&mut z, "connect/endpoints", serde_json::to_string(&connect)?)?;
    insert(&mut z, "scouting/multicast/enabled", "false".into())?;
    insert(&mut z, "transport/link/tx/lease", c.lease.as_millis().to_string())?;
    insert(&mut z, "transport/link/tx/keep_alive", "4".into())?;
    insert(&mut z, "connect/exit_on_failure", "true".into())?;
    insert(&mut z, "connect/timeout_ms", c.connect_timeout.as_millis().to_string())?;
    let auth = auth::require(&z, src, &listen, &connect)?;
    Ok((z, Endpoints { listen, connect, auth }))
}

impl Bridge {
    /// Starts the bridge; returns once every peer is checked and every lossless channel it
    /// publishes has a subscriber on Zenoh (or fails with the reason).
    pub fn start(config: BridgeConfig) -> Result<Bridge> {
        log::init();
        keys::check_run_name(&config.run)?;
        if config.to_zenoh.is_empty() && config.from_zenoh.is_empty() {
            bail!(
                "the bridge of run {} carries no channel (give to_zenoh and/or from_zenoh)",
                config.run
            );
        }
        if let Some(c) = config.to_zenoh.iter().find(|c| config.from_zenoh.contains(c)) {
            bail!(
                "{} is carried both to and from Zenoh: the bridge would send its own samples back",
                c.name()
            );
        }
        let (zconf, endpoints) = session_config(&config)?;
        let shared = Arc::new(Shared {
            started: Instant::now(),
            stop: AtomicBool::new(false),
            state: Mutex::new(State {
                peers: Vec::new(),
                fault: None,
            }),
            changed: Condvar::new(),
            sent: config.to_zenoh.iter().map(|_| AtomicU64::new(0)).collect(),
            received: config.from_zenoh.iter().map(|_| AtomicU64::new(0)).collect(),
            dropped: AtomicU64::new(0),
            undelivered: AtomicU64::new(0),
        });
        let mut threads = Vec::new();

        // The iceoryx2 side first: its subscribers then hold every sample sent from now on.
        let (out_ready_tx, out_ready_rx) = sync_channel::<Result<()>>(1);
        let (go_tx, go_rx) = sync_channel::<Vec<Publisher<'static>>>(1);
        if !config.to_zenoh.is_empty() {
            let (ipc, chans, sh) = (config.ipc.clone(), config.to_zenoh.clone(), shared.clone());
            threads.push(
                std::thread::Builder::new()
                    .name("dp-bridge-out".into())
                    .spawn(move || to_zenoh_thread(ipc, chans, sh, out_ready_tx, go_rx))?,
            );
            out_ready_rx
                .recv()
                .map_err(|_| anyhow!("the iceoryx2 → Zenoh thread ended at start"))??;
        }
        let (in_tx, in_rx) = sync_channel::<(usize, ZBytes)>(QUEUE);
        let mut direct = None;
        if !config.from_zenoh.is_empty() && config.direct {
            match Direct::open(&config.ipc, &config.from_zenoh) {
                Ok(d) => direct = Some(Arc::new(d)),
                Err(e) => {
                    shared.stop.store(true, Ordering::SeqCst);
                    for t in threads {
                        let _ = t.join();
                    }
                    let _ = config.ipc.remove_leftovers();
                    return Err(e.context(format!("opening the run's services in {}", config.ipc.root().display())));
                }
            }
        } else if !config.from_zenoh.is_empty() {
            let (ready_tx, ready_rx) = sync_channel::<Result<()>>(1);
            let (ipc, chans, sh) = (config.ipc.clone(), config.from_zenoh.clone(), shared.clone());
            threads.push(
                std::thread::Builder::new()
                    .name("dp-bridge-in".into())
                    .spawn(move || from_zenoh_thread(ipc, chans, sh, ready_tx, in_rx))?,
            );
            ready_rx
                .recv()
                .map_err(|_| anyhow!("the Zenoh → iceoryx2 thread ended at start"))??;
        }

        let ipc = config.ipc.clone();
        let fail = |threads: Vec<JoinHandle<()>>, shared: &Shared, e: anyhow::Error| {
            shared.stop.store(true, Ordering::SeqCst);
            for t in threads {
                let _ = t.join();
            }
            // As at a stop: the domain's last node leaves nothing behind.
            let _ = ipc.remove_leftovers();
            Err(e)
        };

        let session = match log::open_session(zconf) {
            Ok(s) => s,
            Err(e) => {
                let e = anyhow!(
                    "opening the Zenoh session of run {} ({}; listen {:?}, connect {:?}): {e}. A connection \
                     the other side refused means it did not accept this host's credentials \
                     (certificate or user/password); its log says why",
                    config.run,
                    config.zenoh_source,
                    endpoints.listen,
                    endpoints.connect
                );
                drop(go_tx);
                return fail(threads, &shared, e);
            }
        };
        let zid = session.zid().to_string();
        match Self::declare(&config, &session, &zid, &shared, in_tx, direct) {
            Ok((keep, publishers, monitor)) => {
                threads.push(monitor);
                let mut b = Bridge {
                    config,
                    endpoints,
                    zid,
                    shared,
                    session,
                    threads,
                    _keep: keep,
                };
                if let Err(e) = b.connect(publishers, go_tx) {
                    b.shutdown();
                    return Err(e);
                }
                Ok(b)
            }
            Err(e) => {
                drop(go_tx);
                let _ = session.close().wait();
                fail(threads, &shared, e)
            }
        }
    }

    /// Declares the Zenoh side: subscribers, publishers, layout queryable, token, peer watch.
    fn declare(
        config: &BridgeConfig,
        session: &zenoh::Session,
        zid: &str,
        shared: &Arc<Shared>,
        in_tx: SyncSender<(usize, ZBytes)>,
        direct: Option<Arc<Direct>>,
    ) -> Result<(Kept, Vec<Publisher<'static>>, JoinHandle<()>)> {
        let zerr = |what: String| move |e: zenoh::Error| anyhow!("{what}: {e}");
        let mut keep: Kept = Vec::new();
        // Subscribers before the token: a peer that sees the token finds them declared.
        for (i, &ch) in config.from_zenoh.iter().enumerate() {
            let key = keys::channel_key(&config.run, ch);
            let tx = in_tx.clone();
            let sh = shared.clone();
            let lossless = ch.kind() == ChannelKind::Lossless;
            let d = direct.clone();
            let sub = session
                .declare_subscriber(key.clone())
                .callback(move |sample| {
                    if let Some(d) = &d {
                        if sh.stop.load(Ordering::SeqCst) {
                            return;
                        }
                        let b = sample.payload().to_bytes();
                        match d.sinks[i].send_bytes(&b) {
                            Ok(0) if lossless => {
                                sh.undelivered.fetch_add(1, Ordering::Relaxed);
                            }
                            Ok(_) => {}
                            Err((kind, msg)) => {
                                sh.fault(kind, format!("Zenoh → iceoryx2: {msg}"));
                                return;
                            }
                        }
                        sh.received[i].fetch_add(1, Ordering::Relaxed);
                        return;
                    }
                    let item = (i, sample.payload().clone());
                    if lossless {
                        let _ = tx.send(item);
                    } else if let Err(TrySendError::Full(_)) = tx.try_send(item) {
                        sh.dropped.fetch_add(1, Ordering::Relaxed);
                    }
                })
                .wait()
                .map_err(zerr(format!("declaring the Zenoh subscriber {key}")))?;
            keep.push(Box::new(sub));
        }
        drop(in_tx);
        if let Some(d) = direct {
            keep.push(Box::new(d));
        }
        let mut publishers = Vec::new();
        for &ch in &config.to_zenoh {
            let key = keys::channel_key(&config.run, ch);
            let b = session.declare_publisher(key.clone());
            let b = match ch.kind() {
                ChannelKind::Lossless => b
                    .congestion_control(CongestionControl::Block)
                    .priority(Priority::RealTime)
                    .express(true),
                ChannelKind::Monitoring => b
                    .congestion_control(CongestionControl::Drop)
                    .priority(Priority::DataLow),
            };
            publishers.push(b.wait().map_err(zerr(format!("declaring the Zenoh publisher {key}")))?);
        }
        let advert = Advert::local(zid, &config.label, &config.to_zenoh, &config.from_zenoh).to_json();
        let lkey = keys::layout_key(&config.run, zid);
        let q = session
            .declare_queryable(lkey.clone())
            .callback(move |query| {
                let _ = query.reply(query.key_expr().clone(), advert.clone()).wait();
            })
            .wait()
            .map_err(zerr(format!("declaring the layout queryable {lkey}")))?;
        keep.push(Box::new(q));
        let tkey = keys::token_key(&config.run, zid);
        let token = session
            .liveliness()
            .declare_token(tkey.clone())
            .wait()
            .map_err(zerr(format!("declaring the liveliness token {tkey}")))?;
        keep.push(Box::new(token));

        let (ev_tx, ev_rx) = sync_channel::<PeerEvent>(256);
        let own = zid.to_string();
        let watch = session
            .liveliness()
            .declare_subscriber(keys::all_tokens(&config.run))
            .history(true)
            .callback(move |sample| {
                let Some(z) = keys::zid_of_token(sample.key_expr().as_str()) else {
                    return;
                };
                if z == own {
                    return;
                }
                let ev = match sample.kind() {
                    SampleKind::Put => PeerEvent::Up(z.to_string()),
                    SampleKind::Delete => PeerEvent::Down(z.to_string()),
                };
                let _ = ev_tx.send(ev);
            })
            .wait()
            .map_err(zerr("declaring the liveliness subscriber".into()))?;
        keep.push(Box::new(watch));

        let (sess, run, sh, me) = (session.clone(), config.run.clone(), shared.clone(), zid.to_string());
        let label = config.label.clone();
        let lease = config.lease;
        let serve = config.peers == 0;
        let (to, from) = (config.to_zenoh.clone(), config.from_zenoh.clone());
        let monitor = std::thread::Builder::new()
            .name("dp-bridge-peers".into())
            .spawn(move || {
                let mine = Advert::local(&me, &label, &to, &from);
                peer_thread(sess, run, mine, lease, serve, sh, ev_rx)
            })?;
        Ok((keep, publishers, monitor))
    }

    /// Waits for the peers and for a subscriber of every lossless channel this bridge publishes,
    /// then lets the iceoryx2 → Zenoh thread go.
    fn connect(&mut self, publishers: Vec<Publisher<'static>>, go: SyncSender<Vec<Publisher<'static>>>) -> Result<()> {
        let deadline = Instant::now() + self.config.connect_timeout;
        if self.config.peers == 0 {
            // Serving: nobody to wait for; a lossless put without a subscriber goes nowhere.
            if !self.config.to_zenoh.is_empty() {
                go.send(publishers)
                    .map_err(|_| anyhow!("the iceoryx2 → Zenoh thread ended before it could start"))?;
            }
            return Ok(());
        }
        {
            let mut s = self.shared.state.lock().expect("bridge state");
            loop {
                if let Some(f) = &s.fault {
                    bail!("{}", f.message);
                }
                if s.peers.len() >= self.config.peers {
                    break;
                }
                let now = Instant::now();
                if now >= deadline {
                    bail!(
                        "no peer bridge of run {} within {:.1} s ({} of {} checked; endpoints listen {:?}, \
                         connect {:?}): is the other host's dp-bridge running with the same run name?",
                        self.config.run,
                        self.config.connect_timeout.as_secs_f64(),
                        s.peers.len(),
                        self.config.peers,
                        self.endpoints.listen,
                        self.endpoints.connect
                    );
                }
                s = self
                    .shared
                    .changed
                    .wait_timeout(s, deadline - now)
                    .expect("bridge state")
                    .0;
            }
        }
        for (p, ch) in publishers.iter().zip(&self.config.to_zenoh) {
            if ch.kind() != ChannelKind::Lossless {
                continue;
            }
            loop {
                let matched = p
                    .matching_status()
                    .wait()
                    .map_err(|e| anyhow!("matching status of {}: {e}", p.key_expr()))?
                    .matching();
                if matched {
                    break;
                }
                if Instant::now() >= deadline {
                    bail!(
                        "nobody subscribes to {} on Zenoh within {:.1} s: no peer bridge carries {} into its \
                         iceoryx2 domain",
                        p.key_expr(),
                        self.config.connect_timeout.as_secs_f64(),
                        ch.name()
                    );
                }
                std::thread::sleep(Duration::from_millis(5));
            }
        }
        if !self.config.to_zenoh.is_empty() {
            go.send(publishers)
                .map_err(|_| anyhow!("the iceoryx2 → Zenoh thread ended before it could start"))?;
        }
        Ok(())
    }

    pub fn zid(&self) -> &str {
        &self.zid
    }

    pub fn config(&self) -> &BridgeConfig {
        &self.config
    }

    /// The endpoints opened and how each is authenticated.
    pub fn endpoints(&self) -> &Endpoints {
        &self.endpoints
    }

    pub fn health(&self) -> Health {
        let s = self.shared.state.lock().expect("bridge state");
        let count =
            |v: &[AtomicU64], c: &[Channel]| c.iter().zip(v).map(|(c, n)| (*c, n.load(Ordering::Relaxed))).collect();
        Health {
            zid: self.zid.clone(),
            peers: s.peers.clone(),
            to_zenoh: count(&self.shared.sent, &self.config.to_zenoh),
            from_zenoh: count(&self.shared.received, &self.config.from_zenoh),
            dropped: self.shared.dropped.load(Ordering::Relaxed),
            undelivered: self.shared.undelivered.load(Ordering::Relaxed),
            refusals: log::refusals(),
            fault: s.fault.clone(),
        }
    }

    /// Blocks until a fault or `timeout`; the fault, if any.
    pub fn wait_fault(&self, timeout: Duration) -> Option<Fault> {
        let s = self.shared.state.lock().expect("bridge state");
        let (s, _) = self
            .shared
            .changed
            .wait_timeout_while(s, timeout, |s| s.fault.is_none())
            .expect("bridge state");
        s.fault.clone()
    }

    fn shutdown(&mut self) {
        self.shared.stop.store(true, Ordering::SeqCst);
        self.shared.changed.notify_all();
        self._keep.clear();
        // Zenoh's close flushes and says goodbye to the peers (over quic/ the peer learns of it
        // only so: no FIN). Over quic/, with the peer closing at the same moment, it was seen to
        // wait out its own timeout (10 s, settable only with Zenoh's unstable API): a run that
        // ended on the other side's fault took 10 s to exit. The goodbye gets the lease — a peer
        // that hears nothing for that long drops the link anyway — in a thread of its own.
        let session = self.session.clone();
        let (done_tx, done_rx) = std::sync::mpsc::channel();
        let closing = std::thread::Builder::new()
            .name("dp-bridge-close".into())
            .spawn(move || {
                let _ = session.close().wait();
                let _ = done_tx.send(());
            });
        // With the peer lost there is no one left to tell: a short wait only.
        let peer_lost = matches!(
            self.shared.state.lock().map(|s| s.fault.as_ref().map(|f| f.kind)),
            Ok(Some(FaultKind::PeerLost))
        );
        let wait = if peer_lost {
            Duration::from_millis(50)
        } else {
            self.config.lease
        };
        if closing.is_ok() && done_rx.recv_timeout(wait).is_err() && !peer_lost {
            eprintln!(
                "dp-bridge: run {}: leaving Zenoh without waiting further for the goodbye to the peers \
                 (not done within the {} ms lease)",
                self.config.run,
                self.config.lease.as_millis()
            );
        }
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
        // The last node of the domain to leave removes its files (as a TUI does); with another
        // node still alive this does nothing.
        let _ = self.config.ipc.remove_leftovers();
    }

    /// Stops forwarding and leaves Zenoh (the peers see this bridge's token go).
    pub fn stop(mut self) {
        self.shutdown();
    }
}

impl Drop for Bridge {
    fn drop(&mut self) {
        self.shutdown();
    }
}

/// Checks each peer that appears and reports each checked peer that disappears.
fn peer_thread(
    session: zenoh::Session,
    run: String,
    mine: Advert,
    lease: Duration,
    serve: bool,
    shared: Arc<Shared>,
    events: Receiver<PeerEvent>,
) {
    while !shared.stop.load(Ordering::SeqCst) {
        let ev = match events.recv_timeout(POLL) {
            Ok(ev) => ev,
            Err(RecvTimeoutError::Timeout) => continue,
            Err(RecvTimeoutError::Disconnected) => return,
        };
        match ev {
            PeerEvent::Up(zid) => match fetch_advert(&session, &run, &zid) {
                Ok(peer) => match mine.check_peer(&peer) {
                    Ok(()) => {
                        eprintln!(
                            "dp-bridge: run {run}: peer bridge {} ({zid}) checked: dp protocol v{}, same \
                             layouts; it carries {:?} to Zenoh and {:?} from it",
                            peer.label, peer.protocol_version, peer.to_zenoh, peer.from_zenoh
                        );
                        let mut s = shared.state.lock().expect("bridge state");
                        s.peers.retain(|p| p.zid != zid);
                        s.peers.push(Peer {
                            zid,
                            label: peer.label,
                            to_zenoh: peer.to_zenoh,
                            from_zenoh: peer.from_zenoh,
                        });
                        drop(s);
                        shared.changed.notify_all();
                    }
                    Err(e) => {
                        eprintln!("dp-bridge: {e}");
                        shared.fault(FaultKind::LayoutMismatch, e.to_string());
                    }
                },
                Err(e) => {
                    let msg = format!("refusing the peer bridge {zid} of run {run}: {e}");
                    eprintln!("dp-bridge: {msg}");
                    shared.fault(FaultKind::LayoutMismatch, msg);
                }
            },
            PeerEvent::Down(zid) => {
                let mut s = shared.state.lock().expect("bridge state");
                let Some(p) = s.peers.iter().find(|p| p.zid == zid).cloned() else {
                    continue;
                };
                if serve {
                    // Serving: peers come and go.
                    s.peers.retain(|q| q.zid != zid);
                    drop(s);
                    shared.changed.notify_all();
                    eprintln!("dp-bridge: run {run}: peer bridge {} ({zid}) left", p.label);
                    continue;
                }
                drop(s);
                shared.fault(
                    FaultKind::PeerLost,
                    format!(
                        "the peer bridge {} ({}) of run {run} is gone: its liveliness token disappeared \
                         (its process ended or was killed, or the link was cut: nothing heard for the {} ms \
                         lease)",
                        p.label,
                        p.zid,
                        lease.as_millis()
                    ),
                );
            }
        }
    }
}

/// The advert of the bridge `zid` (a few tries: its queryable is declared before its token,
/// but the declaration may still be on its way through a router).
fn fetch_advert(session: &zenoh::Session, run: &str, zid: &str) -> Result<Advert> {
    let key = keys::layout_key(run, zid);
    let mut last = String::from("no reply");
    for _ in 0..5 {
        let replies = session
            .get(key.clone())
            .timeout(Duration::from_secs(1))
            .wait()
            .map_err(|e| anyhow!("querying {key}: {e}"))?;
        while let Ok(reply) = replies.recv() {
            match reply.result() {
                Ok(sample) => {
                    let text = sample
                        .payload()
                        .try_to_string()
                        .map_err(|e| anyhow!("the reply on {key} is no text: {e}"))?;
                    return Advert::from_json(&text).with_context(|| format!("the reply on {key}"));
                }
                Err(e) => last = format!("error reply: {:?}", e.payload().try_to_string()),
            }
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    bail!("it did not answer its layout query {key} ({last}): is it a dp-bridge of the same protocol?")
}

type Sources = Vec<Box<dyn Source>>;
type Targets = Vec<Box<dyn Target>>;
/// Zenoh declarations held for the bridge's life (subscribers, queryable, token, watch).
type Kept = Vec<Box<dyn std::any::Any + Send>>;

/// A subscribed channel, whatever its payload type.
trait Source {
    fn listener(&self) -> &iceoryx2::port::listener::Listener<Svc>;
    /// Calls `f` on the bytes of every waiting sample, in order.
    fn drain_bytes(&self, f: &mut dyn FnMut(&[u8]) -> Result<()>) -> Result<usize>;
    /// Connects to publishers that appeared since the last pass.
    fn update_connections(&self) -> Result<()>;
}

impl<T: Payload> Source for In<T> {
    fn listener(&self) -> &iceoryx2::port::listener::Listener<Svc> {
        In::listener(self).expect("opened with a listener")
    }
    fn drain_bytes(&self, f: &mut dyn FnMut(&[u8]) -> Result<()>) -> Result<usize> {
        let mut err = None;
        let n = self.drain(|v| {
            if err.is_none()
                && let Err(e) = f(bytes_of(v))
            {
                err = Some(e);
            }
        })?;
        match err {
            Some(e) => Err(e),
            None => Ok(n),
        }
    }
    fn update_connections(&self) -> Result<()> {
        In::update_connections(self)
    }
}

fn to_zenoh_thread(
    ipc: RunIpc,
    channels: Vec<Channel>,
    shared: Arc<Shared>,
    ready: SyncSender<Result<()>>,
    go: Receiver<Vec<Publisher<'static>>>,
) {
    let open = || -> Result<(Node<Svc>, Sources)> {
        let n = node(&ipc, "dp-bridge-out", SignalHandlingMode::Disabled)?;
        let mut v: Vec<Box<dyn Source>> = Vec::new();
        for &ch in &channels {
            v.push(with_payload!(ch, T => Box::new(In::<T>::open_recorder(&n, ch, true)?) as Box<dyn Source>));
        }
        Ok((n, v))
    };
    let (_node, sources) = match open() {
        Ok(x) => {
            let _ = ready.send(Ok(()));
            x
        }
        Err(e) => {
            // The node is gone; if it was the domain's only one (no run there), leave nothing.
            let _ = ipc.remove_leftovers();
            let _ = ready.send(Err(
                e.context(format!("opening the run's services in {}", ipc.root().display()))
            ));
            return;
        }
    };
    let Ok(publishers) = go.recv() else { return };
    let run = || -> Result<()> {
        let ws = waitset(SignalHandlingMode::Disabled)?;
        let listeners: Vec<_> = sources.iter().map(|s| s.listener()).collect();
        let attached = Attached::new(&ws, &listeners)?;
        while !shared.stop.load(Ordering::SeqCst) {
            attached.wait(Some(POLL))?;
            for (i, src) in sources.iter().enumerate() {
                // A publisher that appeared while this thread slept delivers to it only until
                // its buffer is full: connect at least once per POLL.
                src.update_connections()?;
                let p = &publishers[i];
                let n = src.drain_bytes(&mut |b| {
                    p.put(b.to_vec())
                        .wait()
                        .map_err(|e| anyhow!("putting on {}: {e}", p.key_expr()))
                })?;
                shared.sent[i].fetch_add(n as u64, Ordering::Relaxed);
            }
        }
        Ok(())
    };
    if let Err(e) = run() {
        shared.fault(FaultKind::Local, format!("iceoryx2 → Zenoh: {e:#}"));
    }
}

/// The sending side of a channel for bytes: the project's `Out` (publisher + notifier of the
/// run's QoS), writing each checked sample into a loan byte for byte. `S` is the port flavour:
/// [`Svc`] for the bridge's own thread, [`TsSvc`] for Zenoh's callback threads (the same
/// shared memory).
struct Sink<T: Payload, S: iceoryx2::service::Service = Svc> {
    check: WireCheck,
    publisher: IoxPublisher<S, T, ()>,
    notifier: Notifier<S>,
    _services: (publish_subscribe::PortFactory<S, T, ()>, event::PortFactory<S>),
}

trait Target {
    /// Sends checked bytes; the number of local subscribers that got them.
    fn send_bytes(&self, bytes: &[u8]) -> Result<usize, (FaultKind, String)>;
}

impl<T: Payload, S: iceoryx2::service::Service> Sink<T, S> {
    fn open(node: &Node<S>, ch: Channel) -> Result<Self> {
        let ps = services::pubsub_on::<T, S>(node, ch)
            .open()
            .map_err(|e| anyhow!("opening the service {}: {e:?}", ch.name()))?;
        let ev = services::event(node, ch)
            .open()
            .map_err(|e| anyhow!("opening the event service {}: {e:?}", ch.name()))?;
        let publisher = ps
            .publisher_builder()
            .backpressure_strategy(services::backpressure(ch))
            .create()
            .map_err(|e| anyhow!("creating a publisher on {}: {e:?}", ch.name()))?;
        let notifier = ev
            .notifier_builder()
            .create()
            .map_err(|e| anyhow!("creating a notifier on {}: {e:?}", ch.name()))?;
        Ok(Self {
            check: WireCheck::of(ch),
            publisher,
            notifier,
            _services: (ps, ev),
        })
    }
}

impl<T: Payload, S: iceoryx2::service::Service> Target for Sink<T, S> {
    fn send_bytes(&self, bytes: &[u8]) -> Result<usize, (FaultKind, String)> {
        self.check.check(bytes).map_err(|e| (FaultKind::BadSample, e))?;
        let name = self.check.channel.name();
        let local = |what: &str, e: &dyn std::fmt::Debug| (FaultKind::Local, format!("{what} on {name}: {e:?}"));
        let mut sample = self
            .publisher
            .loan_uninit()
            .map_err(|e| local("loaning a sample", &e))?;
        write_into(sample.payload_mut(), bytes);
        // SAFETY: `write_into` wrote all size_of::<T>() bytes, and `check` verified every enum
        // field; every other field is u8/u32/u64/f64 data, valid for any bit pattern.
        let sample = unsafe { sample.assume_init() };
        let n = sample.send().map_err(|e| local("sending", &e))?;
        self.notifier.notify().map_err(|e| local("notifying", &e))?;
        Ok(n)
    }
}

fn from_zenoh_thread(
    ipc: RunIpc,
    channels: Vec<Channel>,
    shared: Arc<Shared>,
    ready: SyncSender<Result<()>>,
    rx: Receiver<(usize, ZBytes)>,
) {
    let open = || -> Result<(Node<Svc>, Targets)> {
        let n = node(&ipc, "dp-bridge-in", SignalHandlingMode::Disabled)?;
        let mut v: Vec<Box<dyn Target>> = Vec::new();
        for &ch in &channels {
            v.push(with_payload!(ch, T => Box::new(Sink::<T>::open(&n, ch)?) as Box<dyn Target>));
        }
        Ok((n, v))
    };
    let (_node, sinks) = match open() {
        Ok(x) => {
            let _ = ready.send(Ok(()));
            x
        }
        Err(e) => {
            // The node is gone; if it was the domain's only one (no run there), leave nothing.
            let _ = ipc.remove_leftovers();
            let _ = ready.send(Err(
                e.context(format!("opening the run's services in {}", ipc.root().display()))
            ));
            return;
        }
    };
    while !shared.stop.load(Ordering::SeqCst) {
        let (i, bytes) = match rx.recv_timeout(POLL) {
            Ok(x) => x,
            Err(RecvTimeoutError::Timeout) => continue,
            Err(RecvTimeoutError::Disconnected) => return,
        };
        let b = bytes.to_bytes();
        match sinks[i].send_bytes(&b) {
            Ok(0) if channels[i].kind() == ChannelKind::Lossless => {
                shared.undelivered.fetch_add(1, Ordering::Relaxed);
            }
            Ok(_) => {}
            Err((kind, msg)) => {
                shared.fault(kind, format!("Zenoh → iceoryx2: {msg}"));
                return;
            }
        }
        shared.received[i].fetch_add(1, Ordering::Relaxed);
    }
}

/// iceoryx2's thread-safe IPC service: the same shared-memory resources as `ipc::Service`
/// (only the ports' internal locking differs), so its publishers reach the run's `ipc`
/// subscribers, and its ports may be used from Zenoh's callback threads.
type TsSvc = iceoryx2::service::ipc_threadsafe::Service;

/// The Zenoh → iceoryx2 side written from Zenoh's callbacks ([`BridgeConfig::direct`]).
struct Direct {
    sinks: Vec<Box<dyn Target + Send + Sync>>,
    _node: Node<TsSvc>,
}

impl Direct {
    fn open(ipc: &RunIpc, channels: &[Channel]) -> Result<Self> {
        let name = NodeName::new("dp-bridge-in").map_err(|e| anyhow!("node name: {e:?}"))?;
        let node = NodeBuilder::new()
            .config(&ipc.config()?)
            .name(&name)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<TsSvc>()
            .map_err(|e| {
                anyhow!(
                    "creating the iceoryx2 node dp-bridge-in (prefix {}): {e:?}",
                    ipc.prefix()
                )
            })?;
        let mut sinks: Vec<Box<dyn Target + Send + Sync>> = Vec::new();
        for &ch in channels {
            sinks.push(
                with_payload!(ch, T => Box::new(Sink::<T, TsSvc>::open(&node, ch)?) as Box<dyn Target + Send + Sync>),
            );
        }
        Ok(Self { sinks, _node: node })
    }
}
