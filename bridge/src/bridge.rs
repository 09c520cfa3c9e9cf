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

use crate::config::{BridgeConfig, Endpoints, session_config};
use crate::discovery;
use crate::forward::{
    Direct, Kept, QUEUE, declare_publishers, declare_subscribers, from_zenoh_thread, to_zenoh_thread,
};
use crate::health::{Fault, FaultKind, Health, Shared};
use crate::{keys, log};
use anyhow::{Result, anyhow, bail};
use dp_msgs::Channel;
use dp_msgs::services::ChannelKind;
use dp_transport::RunIpc;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{SyncSender, sync_channel};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};
use zenoh::Wait;
use zenoh::bytes::ZBytes;
use zenoh::pubsub::Publisher;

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

/// Refuses a bridge that carries nothing, or a channel both ways.
fn check(config: &BridgeConfig) -> Result<()> {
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
    Ok(())
}

/// The iceoryx2 side, opened before Zenoh: its subscribers then hold every sample sent from
/// now on.
struct Local {
    threads: Vec<JoinHandle<()>>,
    /// Lets the iceoryx2 → Zenoh thread go, with its publishers (dropped: it ends).
    go: SyncSender<Vec<Publisher<'static>>>,
    /// Into the Zenoh → iceoryx2 thread (unused with `direct`).
    queue: SyncSender<(usize, ZBytes)>,
    direct: Option<Arc<Direct>>,
}

impl Local {
    fn open(config: &BridgeConfig, shared: &Arc<Shared>) -> Result<Local> {
        let mut threads = Vec::new();
        let (out_ready_tx, out_ready_rx) = sync_channel::<Result<()>>(1);
        let (go, go_rx) = sync_channel::<Vec<Publisher<'static>>>(1);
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
        let (queue, in_rx) = sync_channel::<(usize, ZBytes)>(QUEUE);
        let mut direct = None;
        if !config.from_zenoh.is_empty() && config.direct {
            match Direct::open(&config.ipc, &config.from_zenoh) {
                Ok(d) => direct = Some(Arc::new(d)),
                Err(e) => {
                    let e = e.context(format!("opening the run's services in {}", config.ipc.root().display()));
                    return abandon(threads, shared, &config.ipc, e);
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
        Ok(Local {
            threads,
            go,
            queue,
            direct,
        })
    }
}

/// A start that failed: the threads stopped, the domain's files removed (as at a stop: the
/// domain's last node leaves nothing behind), and the error.
fn abandon<T>(threads: Vec<JoinHandle<()>>, shared: &Shared, ipc: &RunIpc, e: anyhow::Error) -> Result<T> {
    shared.stop.store(true, Ordering::SeqCst);
    for t in threads {
        let _ = t.join();
    }
    let _ = ipc.remove_leftovers();
    Err(e)
}

impl Bridge {
    /// Starts the bridge; returns once every peer is checked and every lossless channel it
    /// publishes has a subscriber on Zenoh (or fails with the reason).
    pub fn start(config: BridgeConfig) -> Result<Bridge> {
        log::init();
        check(&config)?;
        let (zconf, endpoints) = session_config(&config)?;
        let shared = Arc::new(Shared::new(config.to_zenoh.len(), config.from_zenoh.len()));
        let Local {
            mut threads,
            go,
            queue,
            direct,
        } = Local::open(&config, &shared)?;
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
                drop(go);
                return abandon(threads, &shared, &config.ipc, e);
            }
        };
        let zid = session.zid().to_string();
        match Self::declare(&config, &session, &zid, &shared, queue, direct) {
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
                if let Err(e) = b.connect(publishers, go) {
                    b.shutdown();
                    return Err(e);
                }
                Ok(b)
            }
            Err(e) => {
                drop(go);
                let _ = session.close().wait();
                abandon(threads, &shared, &config.ipc, e)
            }
        }
    }

    /// Declares the Zenoh side: subscribers (before the token: a peer that sees the token finds
    /// them declared), publishers, layout queryable, token, peer watch.
    fn declare(
        config: &BridgeConfig,
        session: &zenoh::Session,
        zid: &str,
        shared: &Arc<Shared>,
        queue: SyncSender<(usize, ZBytes)>,
        direct: Option<Arc<Direct>>,
    ) -> Result<(Kept, Vec<Publisher<'static>>, JoinHandle<()>)> {
        let mut keep = declare_subscribers(config, session, shared, queue, direct)?;
        let publishers = declare_publishers(config, session)?;
        keep.extend(discovery::declare_presence(config, session, zid)?);
        let (watch, events) = discovery::watch_tokens(&config.run, session, zid)?;
        keep.push(watch);
        let monitor = discovery::spawn_peer_monitor(config, session, zid, shared, events)?;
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
                // A panic inside Zenoh's close (seen once, in CI) ends only this thread.
                let closed = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                    let _ = session.close().wait();
                }));
                let _ = done_tx.send(closed.is_ok());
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
        if closing.is_ok() {
            match done_rx.recv_timeout(wait) {
                Ok(true) => {}
                Ok(false) => eprintln!(
                    "dp-bridge: run {}: Zenoh's close of the session panicked (reported above); leaving anyway",
                    self.config.run
                ),
                Err(_) if peer_lost => {}
                Err(_) => eprintln!(
                    "dp-bridge: run {}: leaving Zenoh without waiting further for the goodbye to the peers \
                     (not done within the {} ms lease)",
                    self.config.run,
                    self.config.lease.as_millis()
                ),
            }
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
