"""Attaching to a running pipeline: its iceoryx2 identity, services and ports.

A run named NAME lives under the iceoryx2 prefix ``dp_NAME.`` and the root directory
``/dev/shm/dp_NAME.root/`` (shared/transport/src/isolation.rs). The launcher (``dp run``) creates every
service; clients only open them, with the run's QoS (docs/protocol.md). A process started by
``dp run --exec`` finds the run's identity in its environment (``DP_RUN_NAME``,
``DP_IPC_PREFIX``, ``DP_IPC_ROOT``).
"""

import ctypes
import os

import iceoryx2 as iox2

from . import payloads as p

SHM_DIR = "/dev/shm"
#: Most publishers / subscribers per service (dp_msgs::services::MAX_PORTS).
MAX_PORTS = 8

#: Every channel: service name, payload mirror, lossless?, subscriber buffer, service buffer.
CHANNELS = {
    "truth": ("dp/truth", p.Truth, True),
    "measurement": ("dp/measurement", p.Meas, True),
    "estimate": ("dp/estimate", p.Est, True),
    "command": ("dp/command", p.Ctl, True),
    "gains": ("dp/gains", p.GainUpdate, True),
    "gain-ack": ("dp/gain-ack", p.GainAck, True),
    "latency": ("dp/latency", p.Latency, False),
    "status": ("dp/status", p.Status, False),
    "control": ("dp/control", p.RunControl, True),
    "telemetry": ("dp/telemetry", p.Telemetry, False),
    # The recorder's lossy copies of the tick channels, one sample each per recorded row: every
    # tick's inputs for a watcher that must never hold the pipeline (a lost one shows as a gap).
    "tap/truth": ("dp/tap/truth", p.Truth, False),
    "tap/measurement": ("dp/tap/measurement", p.Meas, False),
    "tap/estimate": ("dp/tap/estimate", p.Est, False),
    "tap/command": ("dp/tap/command", p.Ctl, False),
}


def is_tap(service):
    return service.startswith("dp/tap/")


def buffer(lossless, tap=False):
    """Receive buffer of a subscriber (samples): 16 lossless, 64 monitoring, 256 a tap."""
    return 16 if lossless else (256 if tap else 64)


def service_buffer(lossless, tap=False):
    """The buffer a service is created with (the recorder's): 256 lossless, 64 monitoring, 256 a tap."""
    return 256 if lossless else (256 if tap else 64)


class RunNotFound(RuntimeError):
    pass


class Run:
    """One run's iceoryx2 domain; `node` is this client's node in it."""

    def __init__(self, name=None, prefix=None, root=None, node_name="dp-python"):
        if name is None and prefix is None:
            name = os.environ.get("DP_RUN_NAME")
            prefix = os.environ.get("DP_IPC_PREFIX")
            root = os.environ.get("DP_IPC_ROOT")
            if name is None and prefix is None:
                raise RunNotFound("no run named: pass name=..., or start under `dp run --exec` (DP_RUN_NAME)")
        if prefix is None:
            prefix = f"dp_{name}."
        if root is None:
            root = os.path.join(SHM_DIR, f"{prefix}root")
        if not os.path.isdir(root):
            raise RunNotFound(f"no run {name or prefix!r}: {root} does not exist (is `dp run --name {name}` running?)")
        self.name = name
        self.prefix = prefix
        self.root = root if root.endswith("/") else root + "/"
        cfg = iox2.config.default()
        g = cfg.global_cfg
        g.prefix = iox2.FileName.new(prefix)
        g.root_path = iox2.Path.new(self.root)
        # As the Rust side (isolation.rs): the launcher owns clean-up.
        g.node.cleanup_dead_nodes_on_creation = False
        g.node.cleanup_dead_nodes_on_destruction = False
        g.service.cleanup_dead_nodes_on_open = False
        self.config = cfg
        self.node = (
            iox2.NodeBuilder.new()
            .config(cfg)
            .name(iox2.NodeName.new(node_name))
            .signal_handling_mode(iox2.SignalHandlingMode.Disabled)
            .create(iox2.ServiceType.Ipc)
        )
        self._services = {}

    def _pubsub(self, channel):
        if channel not in self._services:
            name, mirror, lossless = CHANNELS[channel]
            ps = (
                self.node.service_builder(iox2.ServiceName.new(name))
                .publish_subscribe(mirror)
                .enable_safe_overflow(not lossless)
                .subscriber_max_buffer_size(service_buffer(lossless, is_tap(name)))
                .history_size(0)
                .max_publishers(MAX_PORTS)
                .max_subscribers(MAX_PORTS)
                .max_nodes(2 * MAX_PORTS)
                .open()
            )
            ev = (
                self.node.service_builder(iox2.ServiceName.new(name))
                .event()
                .max_notifiers(MAX_PORTS)
                .max_listeners(MAX_PORTS)
                .max_nodes(2 * MAX_PORTS)
                .open()
            )
            self._services[channel] = (ps, ev)
        return self._services[channel]

    def subscriber(self, channel, wake=True):
        """A receiving port on `channel` (a key of CHANNELS); with `wake`, also its listener."""
        return In(self, channel, wake)

    def publisher(self, channel):
        """A sending port on `channel`: publisher and notifier."""
        return Out(self, channel)


class In:
    def __init__(self, run, channel, wake):
        ps, ev = run._pubsub(channel)
        name, self.mirror, lossless = CHANNELS[channel]
        self.channel = channel
        self.subscriber = ps.subscriber_builder().buffer_size(buffer(lossless, is_tap(name))).create()
        self.listener = ev.listener_builder().create() if wake else None

    def receive(self):
        """The next sample as a copy of its mirror, or None."""
        s = self.subscriber.receive()
        if s is None:
            return None
        v = self.mirror()
        ctypes.memmove(ctypes.byref(v), s.payload_ptr, ctypes.sizeof(v))
        s.delete()
        return v

    def drain(self):
        """Every sample queued now."""
        out = []
        while True:
            v = self.receive()
            if v is None:
                return out
            out.append(v)

    def wait(self, timeout_s):
        """Blocks until the channel's event arrives or `timeout_s` passes (drains the events)."""
        if self.listener is None:
            raise RuntimeError(f"{self.channel}: opened without a listener")
        return self.listener.timed_wait(iox2.Duration.from_secs_f64(timeout_s))


class Out:
    def __init__(self, run, channel):
        ps, ev = run._pubsub(channel)
        _, self.mirror, lossless = CHANNELS[channel]
        self.channel = channel
        strategy = iox2.BackpressureStrategy.RetryUntilDelivered if lossless else iox2.BackpressureStrategy.DiscardData
        self.publisher = ps.publisher_builder().backpressure_strategy(strategy).create()
        self.notifier = ev.notifier_builder().create()

    def send(self, value):
        """Sends a copy of `value` (a mirror) and wakes the receivers."""
        self.publisher.send_copy(value)
        self.notifier.notify()
