//! The forwarding threads: iceoryx2 → Zenoh ([`to_zenoh_thread`]) and Zenoh → iceoryx2
//! ([`from_zenoh_thread`], or [`Direct`] from Zenoh's callback).

use crate::config::BridgeConfig;
use crate::health::{FaultKind, Shared};
use crate::wire::{Payload, WireCheck, bytes_of, write_into};
use crate::{keys, with_payload};
use anyhow::{Result, anyhow};
use dp_msgs::Channel;
use dp_msgs::services::{self, ChannelKind};
use dp_transport::RunIpc;
use dp_transport::ports::{In, Svc, node};
use dp_transport::wait::{Attached, waitset};
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher as IoxPublisher;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::{event, publish_subscribe};
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::sync::mpsc::{Receiver, RecvTimeoutError, SyncSender, TrySendError};
use std::time::Duration;
use zenoh::Wait;
use zenoh::bytes::ZBytes;
use zenoh::pubsub::Publisher;
use zenoh::qos::{CongestionControl, Priority};

/// Samples between the Zenoh subscribers and the thread that writes them into iceoryx2: at
/// 10 000 ticks/s, 0.4 s of every tick channel. Full, a lossless channel's callback waits (Zenoh
/// stops reading the link and the sender's blocking put waits in turn); a monitoring sample is
/// dropped.
pub const QUEUE: usize = 4096;

/// How long the forwarding threads wait before they look at the stop flag again.
pub(crate) const POLL: Duration = Duration::from_millis(50);

type Sources = Vec<Box<dyn Source>>;
type Targets = Vec<Box<dyn Target>>;
/// Zenoh declarations held for the bridge's life (subscribers, queryable, token, watch).
pub(crate) type Kept = Vec<Box<dyn std::any::Any + Send>>;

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

/// Tells the bridge's start whether a forwarding thread opened its ports: the ports, or None
/// after the error went to `ready` (the node is gone; if it was the domain's only one, no run
/// is there, so nothing of the domain is left behind).
fn opened<T>(open: Result<T>, ipc: &RunIpc, ready: &SyncSender<Result<()>>) -> Option<T> {
    match open {
        Ok(x) => {
            let _ = ready.send(Ok(()));
            Some(x)
        }
        Err(e) => {
            let _ = ipc.remove_leftovers();
            let _ = ready.send(Err(
                e.context(format!("opening the run's services in {}", ipc.root().display()))
            ));
            None
        }
    }
}

pub(crate) fn to_zenoh_thread(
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
    let Some((_node, sources)) = opened(open(), &ipc, &ready) else {
        return;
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

pub(crate) trait Target {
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
        self.check
            .check(bytes)
            .map_err(|e| (FaultKind::BadSample, e.to_string()))?;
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

pub(crate) fn from_zenoh_thread(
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
    let Some((_node, sinks)) = opened(open(), &ipc, &ready) else {
        return;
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
pub(crate) struct Direct {
    pub(crate) sinks: Vec<Box<dyn Target + Send + Sync>>,
    pub(crate) _node: Node<TsSvc>,
}

impl Direct {
    pub(crate) fn open(ipc: &RunIpc, channels: &[Channel]) -> Result<Self> {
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

/// A Zenoh subscriber per channel into iceoryx2: each sample written into iceoryx2 from the
/// callback ([`Direct`]) or handed to the Zenoh → iceoryx2 thread through `queue` (a lossless
/// one waits while it is full, a monitoring one is dropped and counted).
pub(crate) fn declare_subscribers(
    config: &BridgeConfig,
    session: &zenoh::Session,
    shared: &Arc<Shared>,
    queue: SyncSender<(usize, ZBytes)>,
    direct: Option<Arc<Direct>>,
) -> Result<Kept> {
    let mut keep: Kept = Vec::new();
    for (i, &ch) in config.from_zenoh.iter().enumerate() {
        let key = keys::channel_key(&config.run, ch);
        let tx = queue.clone();
        let sh = shared.clone();
        let lossless = ch.kind() == ChannelKind::Lossless;
        let d = direct.clone();
        let sub = session
            .declare_subscriber(key.clone())
            .callback(move |sample| match &d {
                Some(d) => deliver(d, i, lossless, &sh, &sample.payload().to_bytes()),
                None => {
                    let item = (i, sample.payload().clone());
                    if lossless {
                        let _ = tx.send(item);
                    } else if let Err(TrySendError::Full(_)) = tx.try_send(item) {
                        sh.dropped.fetch_add(1, Ordering::Relaxed);
                    }
                }
            })
            .wait()
            .map_err(|e| anyhow!("declaring the Zenoh subscriber {key}: {e}"))?;
        keep.push(Box::new(sub));
    }
    if let Some(d) = direct {
        keep.push(Box::new(d));
    }
    Ok(keep)
}

/// One sample of channel `i` written into iceoryx2 from Zenoh's callback; a lossless one that
/// reached no local subscriber is counted undelivered.
fn deliver(d: &Direct, i: usize, lossless: bool, sh: &Shared, bytes: &[u8]) {
    if sh.stop.load(Ordering::SeqCst) {
        return;
    }
    match d.sinks[i].send_bytes(bytes) {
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
}

/// A Zenoh publisher per channel out of iceoryx2: lossless ones block at real-time priority,
/// monitoring ones drop at low priority.
pub(crate) fn declare_publishers(config: &BridgeConfig, session: &zenoh::Session) -> Result<Vec<Publisher<'static>>> {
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
        publishers.push(
            b.wait()
                .map_err(|e| anyhow!("declaring the Zenoh publisher {key}: {e}"))?,
        );
    }
    Ok(publishers)
}
