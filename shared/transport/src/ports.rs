//! Nodes, services and ports of a run. Every channel is a publish-subscribe service paired
//! with an event service of the same name ([`dp_msgs::services`]): [`Out`] sends a sample and
//! then notifies, [`In`] receives and may own a listener to wake a WaitSet.

use crate::isolation::RunIpc;
use anyhow::{Result, anyhow};
use dp_msgs::services::{self, Channel};
use dp_msgs::{
    Ctl, Est, GainAck, GainUpdate, Latency, Limits, Meas, PayloadIssue, RunControl, Status, Telemetry, Truth,
};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::{event, publish_subscribe};
use std::fmt::Debug;

pub type Svc = ipc::Service;

/// A node of the run `ipc` named `name` (e.g. "dp-plant").
pub fn node(ipc: &RunIpc, name: &str, signals: SignalHandlingMode) -> Result<Node<Svc>> {
    let cfg = ipc.config()?;
    let node_name = NodeName::new(name).map_err(|e| anyhow!("node name {name:?}: {e:?}"))?;
    NodeBuilder::new()
        .config(&cfg)
        .name(&node_name)
        .signal_handling_mode(signals)
        .create::<Svc>()
        .map_err(|e| anyhow!("creating the iceoryx2 node {name} (prefix {}): {e:?}", ipc.prefix()))
}

/// Payloads with the tick they belong to and a send stamp.
pub trait Stamped: Copy + Debug + ZeroCopySend + 'static {
    /// The payload's short name in messages ("Truth", "Meas", "Est", "Ctl").
    const WHAT: &'static str;
    fn tick(&self) -> u64;
    fn stamp_ns(&self) -> u64;
    fn set_stamp(&mut self, ns: u64);
    /// The payload's validation ([`dp_msgs::check`]): what a reader calls before using it.
    fn check(&self, limits: &Limits) -> Result<(), PayloadIssue>;
}

macro_rules! stamped {
    ($($t:ty),*) => {$(
        impl Stamped for $t {
            const WHAT: &'static str = stringify!($t);
            fn tick(&self) -> u64 {
                self.tick
            }
            fn stamp_ns(&self) -> u64 {
                self.stamp_ns
            }
            fn set_stamp(&mut self, ns: u64) {
                self.stamp_ns = ns;
            }
            fn check(&self, limits: &Limits) -> Result<(), PayloadIssue> {
                <$t>::check(self, limits)
            }
        }
    )*};
}
stamped!(Truth, Meas, Est, Ctl);

/// The sending side of a channel: publisher + notifier.
pub struct Out<T: Debug + ZeroCopySend + 'static> {
    channel: Channel,
    publisher: Publisher<Svc, T, ()>,
    notifier: Notifier<Svc>,
    _services: (publish_subscribe::PortFactory<Svc, T, ()>, event::PortFactory<Svc>),
}

impl<T: Copy + Debug + ZeroCopySend + 'static> Out<T> {
    /// Opens the channel's services (created by the launcher) and the ports.
    pub fn open(node: &Node<Svc>, channel: Channel) -> Result<Self> {
        let ps = services::pubsub::<T>(node, channel)
            .open()
            .map_err(|e| anyhow!("opening the service {}: {e:?}", channel.name()))?;
        Self::with(ps, node, channel)
    }

    fn with(ps: publish_subscribe::PortFactory<Svc, T, ()>, node: &Node<Svc>, channel: Channel) -> Result<Self> {
        let ev = services::event(node, channel)
            .open()
            .map_err(|e| anyhow!("opening the event service {}: {e:?}", channel.name()))?;
        let publisher = ps
            .publisher_builder()
            .backpressure_strategy(services::backpressure(channel))
            .create()
            .map_err(|e| anyhow!("creating a publisher on {}: {e:?}", channel.name()))?;
        let notifier = ev
            .notifier_builder()
            .create()
            .map_err(|e| anyhow!("creating a notifier on {}: {e:?}", channel.name()))?;
        Ok(Self {
            channel,
            publisher,
            notifier,
            _services: (ps, ev),
        })
    }

    /// Sends a copy of `value` and wakes the channel's listeners.
    pub fn send(&self, value: T) -> Result<()> {
        self.send_handing_over(value, false)
    }

    /// [`Out::send`]; with `hand_over` it gives the CPU away (`sched_yield`) between the sample
    /// and the notification: a receiver that polls on this CPU takes the sample at once, instead
    /// of after the notification's system call and whatever this process does next.
    pub fn send_handing_over(&self, value: T, hand_over: bool) -> Result<()> {
        self.publisher
            .send_copy(value)
            .map_err(|e| anyhow!("sending on {}: {e:?}", self.channel.name()))?;
        if hand_over {
            std::thread::yield_now();
        }
        self.notifier
            .notify()
            .map_err(|e| anyhow!("notifying {}: {e:?}", self.channel.name()))?;
        Ok(())
    }

    /// Connects to subscribers that appeared since the last send.
    pub fn update_connections(&self) -> Result<()> {
        self.publisher
            .update_connections()
            .map_err(|e| anyhow!("updating the connections of {}: {e:?}", self.channel.name()))
    }

    /// Subscribers of the channel right now.
    pub fn subscribers(&self) -> usize {
        self._services.0.dynamic_config().number_of_subscribers()
    }
}

impl<T: Stamped> Out<T> {
    /// Stamps `value` with `CLOCK_MONOTONIC` right before sending it. Returns the stamp.
    pub fn send_stamped(&self, value: T) -> Result<u64> {
        self.send_stamped_handing_over(value, false)
    }

    /// [`Out::send_stamped`] with [`Out::send_handing_over`]'s hand-over.
    pub fn send_stamped_handing_over(&self, mut value: T, hand_over: bool) -> Result<u64> {
        let now = dp_msgs::monotonic_ns();
        value.set_stamp(now);
        self.send_handing_over(value, hand_over)?;
        Ok(now)
    }
}

/// The receiving side of a channel: subscriber, and a listener when this process wakes on it.
pub struct In<T: Debug + ZeroCopySend + 'static> {
    channel: Channel,
    subscriber: Subscriber<Svc, T, ()>,
    listener: Option<Listener<Svc>>,
    _services: (
        publish_subscribe::PortFactory<Svc, T, ()>,
        Option<event::PortFactory<Svc>>,
    ),
}

impl<T: Copy + Debug + ZeroCopySend + 'static> In<T> {
    /// Opens the channel; `wake` adds a listener to attach to a WaitSet.
    pub fn open(node: &Node<Svc>, channel: Channel, wake: bool) -> Result<Self> {
        let ps = services::pubsub::<T>(node, channel)
            .open()
            .map_err(|e| anyhow!("opening the service {}: {e:?}", channel.name()))?;
        Self::with(ps, node, channel, wake, channel.buffer())
    }

    /// Like [`In::open`] with the recorder's receive buffer ([`Channel::recorder_buffer`]).
    pub fn open_recorder(node: &Node<Svc>, channel: Channel, wake: bool) -> Result<Self> {
        let ps = services::pubsub::<T>(node, channel)
            .open()
            .map_err(|e| anyhow!("opening the service {}: {e:?}", channel.name()))?;
        Self::with(ps, node, channel, wake, channel.recorder_buffer())
    }

    fn with(
        ps: publish_subscribe::PortFactory<Svc, T, ()>,
        node: &Node<Svc>,
        channel: Channel,
        wake: bool,
        buffer: usize,
    ) -> Result<Self> {
        let subscriber = ps
            .subscriber_builder()
            .buffer_size(buffer)
            .create()
            .map_err(|e| anyhow!("creating a subscriber on {}: {e:?}", channel.name()))?;
        let (listener, ev) = if wake {
            let ev = services::event(node, channel)
                .open()
                .map_err(|e| anyhow!("opening the event service {}: {e:?}", channel.name()))?;
            let l = ev
                .listener_builder()
                .create()
                .map_err(|e| anyhow!("creating a listener on {}: {e:?}", channel.name()))?;
            (Some(l), Some(ev))
        } else {
            (None, None)
        };
        Ok(Self {
            channel,
            subscriber,
            listener,
            _services: (ps, ev),
        })
    }

    /// The next sample, copied out of shared memory.
    pub fn next(&self) -> Result<Option<T>> {
        match self.subscriber.receive() {
            Ok(Some(s)) => Ok(Some(*s.payload())),
            Ok(None) => Ok(None),
            Err(e) => Err(anyhow!("receiving on {}: {e:?}", self.channel.name())),
        }
    }

    /// Calls `f` on every waiting sample (in shared memory, without a copy).
    pub fn drain(&self, mut f: impl FnMut(&T)) -> Result<usize> {
        let mut n = 0;
        loop {
            match self.subscriber.receive() {
                Ok(Some(s)) => {
                    f(s.payload());
                    n += 1;
                }
                Ok(None) => return Ok(n),
                Err(e) => return Err(anyhow!("receiving on {}: {e:?}", self.channel.name())),
            }
        }
    }

    /// Connects to publishers that appeared since the last receive. A publisher delivers to a
    /// subscriber that has not connected yet only until its buffer is full, then drops (even on
    /// a lossless channel), so a subscriber that may sit idle while publishers come calls this
    /// on every wake-up.
    pub fn update_connections(&self) -> Result<()> {
        self.subscriber
            .update_connections()
            .map_err(|e| anyhow!("updating the connections of {}: {e:?}", self.channel.name()))
    }

    /// Whether a sample is waiting (for a bounded poll before blocking).
    pub fn has_samples(&self) -> bool {
        self.subscriber.has_samples().unwrap_or(false)
    }

    pub fn listener(&self) -> Option<&Listener<Svc>> {
        self.listener.as_ref()
    }

    pub fn channel(&self) -> Channel {
        self.channel
    }
}

/// Every service of a run, created by the launcher from the one QoS helper and held open for
/// the run's length (the processes only open them).
pub struct Services {
    _truth: publish_subscribe::PortFactory<Svc, Truth, ()>,
    _meas: publish_subscribe::PortFactory<Svc, Meas, ()>,
    _est: publish_subscribe::PortFactory<Svc, Est, ()>,
    _ctl: publish_subscribe::PortFactory<Svc, Ctl, ()>,
    _gains: publish_subscribe::PortFactory<Svc, GainUpdate, ()>,
    _ack: publish_subscribe::PortFactory<Svc, GainAck, ()>,
    _latency: publish_subscribe::PortFactory<Svc, Latency, ()>,
    _status: publish_subscribe::PortFactory<Svc, Status, ()>,
    _control: publish_subscribe::PortFactory<Svc, RunControl, ()>,
    _telemetry: publish_subscribe::PortFactory<Svc, Telemetry, ()>,
    _taps: Taps,
    _events: Vec<event::PortFactory<Svc>>,
}

/// The recorder's lossy copies of the four tick channels (`dp/tap/*`).
type Taps = (
    publish_subscribe::PortFactory<Svc, Truth, ()>,
    publish_subscribe::PortFactory<Svc, Meas, ()>,
    publish_subscribe::PortFactory<Svc, Est, ()>,
    publish_subscribe::PortFactory<Svc, Ctl, ()>,
);

fn create<T: Debug + ZeroCopySend>(
    node: &Node<Svc>,
    ch: Channel,
) -> Result<publish_subscribe::PortFactory<Svc, T, ()>> {
    services::pubsub::<T>(node, ch)
        .create()
        .map_err(|e| anyhow!("creating the service {}: {e:?}", ch.name()))
}

impl Services {
    /// Creates every channel of [`Channel::ALL`] (an existing one is an error: another run with
    /// the same name, or stale resources).
    pub fn create(node: &Node<Svc>) -> Result<Self> {
        let mut events = Vec::new();
        for ch in Channel::ALL {
            events.push(
                services::event(node, ch)
                    .create()
                    .map_err(|e| anyhow!("creating the event service {}: {e:?}", ch.name()))?,
            );
        }
        Ok(Self {
            _truth: create(node, Channel::Truth)?,
            _meas: create(node, Channel::Meas)?,
            _est: create(node, Channel::Est)?,
            _ctl: create(node, Channel::Ctl)?,
            _gains: create(node, Channel::Gains)?,
            _ack: create(node, Channel::GainAck)?,
            _latency: create(node, Channel::Latency)?,
            _status: create(node, Channel::Status)?,
            _control: create(node, Channel::Control)?,
            _telemetry: create(node, Channel::Telemetry)?,
            _taps: (
                create(node, Channel::TapTruth)?,
                create(node, Channel::TapMeas)?,
                create(node, Channel::TapEst)?,
                create(node, Channel::TapCtl)?,
            ),
            _events: events,
        })
    }

    /// (publishers, subscribers) of a channel right now.
    pub fn ports(&self, ch: Channel) -> (usize, usize) {
        macro_rules! counts {
            ($f:expr) => {{
                let d = $f.dynamic_config();
                (d.number_of_publishers(), d.number_of_subscribers())
            }};
        }
        match ch {
            Channel::Truth => counts!(self._truth),
            Channel::Meas => counts!(self._meas),
            Channel::Est => counts!(self._est),
            Channel::Ctl => counts!(self._ctl),
            Channel::Gains => counts!(self._gains),
            Channel::GainAck => counts!(self._ack),
            Channel::Latency => counts!(self._latency),
            Channel::Status => counts!(self._status),
            Channel::Control => counts!(self._control),
            Channel::Telemetry => counts!(self._telemetry),
            Channel::TapTruth => counts!(self._taps.0),
            Channel::TapMeas => counts!(self._taps.1),
            Channel::TapEst => counts!(self._taps.2),
            Channel::TapCtl => counts!(self._taps.3),
        }
    }
}
