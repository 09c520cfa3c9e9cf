//! Service names and the one QoS helper. The launcher creates every service of a run from
//! [`pubsub`] and [`event`]; the processes open them with the same helper (an existing
//! service treats the QoS as minimum requirements, so one source keeps them consistent).
//!
//! Lockstep channels never drop a sample: safe overflow off, so a full subscriber buffer makes
//! the publisher wait (its `BackpressureStrategy::RetryUntilDelivered`), and each receiver checks
//! the tick of every sample. Monitoring channels (status, latency, telemetry) overwrite the
//! oldest sample instead, so a slow TUI can never stall the pipeline; a TUI that needs every
//! tick's inputs (its shadow observer) reads the recorder's lossy copies of the tick channels
//! (`dp/tap/*`) and notices a lost sample by its tick.

use iceoryx2::prelude::*;
use iceoryx2::service::builder::event::Builder as EventBuilder;
use iceoryx2::service::builder::publish_subscribe::Builder as PubSubBuilder;
use std::fmt::Debug;

/// The run's channels. Each is a publish-subscribe service and an event service of the same
/// name (the event wakes the receivers; pub-sub itself has no wake-up).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Channel {
    Truth,
    Meas,
    Est,
    Ctl,
    Gains,
    GainAck,
    Latency,
    Status,
    Control,
    Telemetry,
    /// The recorder's lossy copies of the four tick channels, per recorded row: what a watcher
    /// (the TUI's shadow observer) reads without ever holding the pipeline.
    TapTruth,
    TapMeas,
    TapEst,
    TapCtl,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ChannelKind {
    /// No sample is ever lost; publishers wait for slow receivers.
    Lossless,
    /// The oldest sample is overwritten when a receiver falls behind.
    Monitoring,
}

impl Channel {
    pub const ALL: [Channel; 14] = [
        Channel::Truth,
        Channel::Meas,
        Channel::Est,
        Channel::Ctl,
        Channel::Gains,
        Channel::GainAck,
        Channel::Latency,
        Channel::Status,
        Channel::Control,
        Channel::Telemetry,
        Channel::TapTruth,
        Channel::TapMeas,
        Channel::TapEst,
        Channel::TapCtl,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Channel::Truth => "dp/truth",
            Channel::Meas => "dp/measurement",
            Channel::Est => "dp/estimate",
            Channel::Ctl => "dp/command",
            Channel::Gains => "dp/gains",
            Channel::GainAck => "dp/gain-ack",
            Channel::Latency => "dp/latency",
            Channel::Status => "dp/status",
            Channel::Control => "dp/control",
            Channel::Telemetry => "dp/telemetry",
            Channel::TapTruth => "dp/tap/truth",
            Channel::TapMeas => "dp/tap/measurement",
            Channel::TapEst => "dp/tap/estimate",
            Channel::TapCtl => "dp/tap/command",
        }
    }

    pub fn kind(self) -> ChannelKind {
        match self {
            Channel::Latency
            | Channel::Status
            | Channel::Telemetry
            | Channel::TapTruth
            | Channel::TapMeas
            | Channel::TapEst
            | Channel::TapCtl => ChannelKind::Monitoring,
            _ => ChannelKind::Lossless,
        }
    }

    /// Receive buffer of the run's recorder (the launcher), which drains the lossless channels
    /// in batches on a timer instead of waking per tick: 256 ticks = 25 ms of lockstep at
    /// 10 000 ticks/s before the pipeline has to wait for it (samples).
    pub fn recorder_buffer(self) -> usize {
        match self.kind() {
            ChannelKind::Lossless => 256,
            ChannelKind::Monitoring => self.buffer(),
        }
    }

    /// Receive buffer per subscriber (samples). The taps hold as many rows as the recorder
    /// writes in one batch of a lockstep run and more, so a watcher that drains them every
    /// frame loses none at the speeds it follows.
    pub fn buffer(self) -> usize {
        match (self.kind(), self.is_tap()) {
            (ChannelKind::Lossless, _) => 16,
            (ChannelKind::Monitoring, true) => 256,
            (ChannelKind::Monitoring, false) => 64,
        }
    }

    /// One of the recorder's lossy copies of a tick channel.
    pub fn is_tap(self) -> bool {
        matches!(
            self,
            Channel::TapTruth | Channel::TapMeas | Channel::TapEst | Channel::TapCtl
        )
    }

    pub fn service_name(self) -> ServiceName {
        ServiceName::new(self.name()).expect("service names are valid")
    }
}

/// Most publishers and subscribers per channel (processes, recorder, TUI, benchmark taps).
pub const MAX_PORTS: usize = 8;

/// The publish-subscribe builder of `channel` with the run's QoS.
pub fn pubsub<T: Debug + ZeroCopySend>(
    node: &Node<ipc::Service>,
    channel: Channel,
) -> PubSubBuilder<T, (), ipc::Service> {
    pubsub_on(node, channel)
}

/// [`pubsub`] on a node of any port flavour (e.g. `ipc_threadsafe`, on the same shared memory).
pub fn pubsub_on<T: Debug + ZeroCopySend, S: iceoryx2::service::Service>(
    node: &Node<S>,
    channel: Channel,
) -> PubSubBuilder<T, (), S> {
    node.service_builder(&channel.service_name())
        .publish_subscribe::<T>()
        .enable_safe_overflow(channel.kind() == ChannelKind::Monitoring)
        .subscriber_max_buffer_size(channel.recorder_buffer())
        .history_size(0)
        .max_publishers(MAX_PORTS)
        .max_subscribers(MAX_PORTS)
        .max_nodes(2 * MAX_PORTS)
}

/// The event builder paired with `channel`.
pub fn event<S: iceoryx2::service::Service>(node: &Node<S>, channel: Channel) -> EventBuilder<S> {
    node.service_builder(&channel.service_name())
        .event()
        .max_notifiers(MAX_PORTS)
        .max_listeners(MAX_PORTS)
        .max_nodes(2 * MAX_PORTS)
}

/// The publisher's backpressure strategy for `channel`.
pub fn backpressure(channel: Channel) -> iceoryx2::port::backpressure_strategy::BackpressureStrategy {
    use iceoryx2::port::backpressure_strategy::BackpressureStrategy;
    match channel.kind() {
        ChannelKind::Lossless => BackpressureStrategy::RetryUntilDelivered,
        ChannelKind::Monitoring => BackpressureStrategy::DiscardData,
    }
}
