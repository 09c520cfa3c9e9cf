"""ctypes mirrors of the dp.v1 payloads (docs/protocol.md).

Each mirror has the byte layout of its Rust `#[repr(C)]` type in `shared/msgs/src/payload.rs`
and a `type_name()` returning the iceoryx2 type name, which a service checks when it is
opened. The layouts are not trusted to stay in sync by hand: `tests/test_layout.py` compares
every mirror with `dp protocol --json`, which reads them off the Rust types.
"""

import ctypes

#: Most thrusters a vessel file may have (dp_model::plant::MAX_UNITS).
MAX_UNITS = 8
#: Values in a gain set (dp_msgs::GAIN_VALUES).
GAIN_VALUES = 73
#: Capacity of a serialised latency histogram (dp_msgs::HISTOGRAM_BYTES).
HISTOGRAM_BYTES = 16 * 1024

f64 = ctypes.c_double
u64 = ctypes.c_uint64
u32 = ctypes.c_uint32
u8 = ctypes.c_uint8


def _arr(t, *shape):
    for n in reversed(shape):
        t = t * n
    return t


class _Payload(ctypes.Structure):
    TYPE_NAME = ""

    @classmethod
    def type_name(cls):
        return cls.TYPE_NAME


class Text256(ctypes.Structure):
    """FixedText<256>: `len` bytes of UTF-8."""

    _fields_ = [("len", u32), ("bytes", u8 * 256)]

    def text(self):
        return bytes(self.bytes[: min(self.len, 256)]).decode("utf-8", "replace")

    def set(self, s):
        b = s.encode("utf-8")[:256]
        self.len = len(b)
        ctypes.memmove(self.bytes, b, len(b))


class Text512(ctypes.Structure):
    """FixedText<512>."""

    _fields_ = [("len", u32), ("bytes", u8 * 512)]

    def text(self):
        return bytes(self.bytes[: min(self.len, 512)]).decode("utf-8", "replace")

    def set(self, s):
        b = s.encode("utf-8")[:512]
        self.len = len(b)
        ctypes.memmove(self.bytes, b, len(b))


# C enums (4 bytes).
class EstStatus:
    VALID, ABSENT, DIVERGED = 0, 1, 2


class LatencySource:
    OBSERVER_STEP, PLANT_TICK, TRUTH_CHANNEL, MEAS_CHANNEL, EST_CHANNEL, CTL_CHANNEL, END_TO_END = range(7)


class Role:
    PLANT, SENSORS, OBSERVER, CONTROLLER, LAUNCHER, TUI = range(6)
    NAMES = ["dp-plant", "dp-sensors", "dp-observer", "dp-controller", "dp run", "dp tui"]


class ProcessState:
    STARTING, READY, RUNNING, FINISHED, FAILED, DEGRADED = range(6)


class RunCommand:
    START, STOP, SET_SPEED, PAUSE, RESUME = range(5)


class Truth(_Payload):
    """dp/truth: the plant's truth at tick k (SI units, body-axis loads)."""

    TYPE_NAME = "dp.v1.Truth"
    _fields_ = [
        ("tick", u64),
        ("stamp_ns", u64),
        ("t", f64),
        ("eta", f64 * 6),
        ("nu", f64 * 6),
        ("loads", _arr(f64, 8, 6)),
        ("crane_horizontal", f64 * 3),
        ("tension", f64),
        ("wire_length", f64),
        ("wire_unstretched", f64),
        ("tension_demand", f64),
        ("unit_demand", f64 * MAX_UNITS),
        ("units", _arr(f64, MAX_UNITS, 4)),
        ("n_units", u64),
        ("ballast", f64 * 6),
        ("wind", f64 * 2),
        ("step_ns", u64),
    ]


class Meas(_Payload):
    """dp/measurement: north, east (m), heading, roll, pitch (rad), tension (N), wind speed (m/s),
    the direction the wind comes from (rad)."""

    TYPE_NAME = "dp.v1.Measurement"
    _fields_ = [("tick", u64), ("stamp_ns", u64), ("values", f64 * 8)]


class Est(_Payload):
    """dp/estimate: η̂ (3), ν̂ (3), b̂ (3), crane load (3), k0, innovation (3), crane load at
    the set-point (3), wave-filter state ξ̂ (6), low-passed roll and pitch (2)."""

    TYPE_NAME = "dp.v1.Estimate"
    _fields_ = [
        ("tick", u64),
        ("stamp_ns", u64),
        ("status", u32),
        ("values", f64 * 27),
        ("gains_version", u64),
        ("step_ns", u64),
        ("fault", Text512),
    ]


class Ctl(_Payload):
    """dp/command: τ (N, N, N m), feed-forward, integral, thruster demands."""

    TYPE_NAME = "dp.v1.Command"
    _fields_ = [
        ("tick", u64),
        ("stamp_ns", u64),
        ("tau", f64 * 3),
        ("feedforward", f64 * 3),
        ("integral", f64 * 3),
        ("demands", f64 * MAX_UNITS),
    ]


class GainUpdate(_Payload):
    TYPE_NAME = "dp.v1.GainUpdate"
    _fields_ = [
        ("version", u64),
        ("values", f64 * GAIN_VALUES),
        ("scaling", u32),
        ("k5_form", u32),
        ("tip_correction", u32),
    ]


class GainAck(_Payload):
    TYPE_NAME = "dp.v1.GainAck"
    _fields_ = [
        ("version", u64),
        ("tick", u64),
        ("accepted", u32),
        ("message", Text256),
        ("gains", GainUpdate),
    ]


class Latency(_Payload):
    TYPE_NAME = "dp.v1.Latency"
    _fields_ = [("source", u32), ("tick", u64), ("len", u32), ("bytes", u8 * HISTOGRAM_BYTES)]


class Status(_Payload):
    TYPE_NAME = "dp.v1.Status"
    _fields_ = [
        ("role", u32),
        ("pid", u32),
        ("state", u32),
        ("tick", u64),
        ("overruns", u64),
        ("message", Text256),
    ]


class RunControl(_Payload):
    TYPE_NAME = "dp.v1.RunControl"
    _fields_ = [("seq", u64), ("command", u32), ("value", f64)]


class Telemetry(_Payload):
    """dp/telemetry: one row per tick for live views."""

    TYPE_NAME = "dp.v1.Telemetry"
    _fields_ = [
        ("tick", u64),
        ("t", f64),
        ("truth", f64 * 3),
        ("meas", f64 * 3),
        ("est", f64 * 3),
        ("crane", f64 * 3),
        ("est_crane", f64 * 3),
        ("tension", f64),
        ("wire_length", f64),
        ("speed", f64),
        ("overruns", u64),
        ("gains_version", u64),
        ("has_estimate", u32),
    ]


#: Every payload mirror by its type name.
PAYLOADS = {c.TYPE_NAME: c for c in [Truth, Meas, Est, Ctl, GainUpdate, GainAck, Latency, Status, RunControl, Telemetry]}
#: The text mirrors by the names `dp protocol --json` gives them.
TEXTS = {"text256": Text256, "text512": Text512}
