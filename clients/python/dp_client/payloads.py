"""ctypes mirrors of the dp.v2 payloads (docs/protocol.md).

Each mirror has the byte layout of its Rust `#[repr(C)]` type in `shared/msgs/src/payload.rs`
and a `type_name()` returning the iceoryx2 type name, which a service checks when it is
opened. The layouts are not trusted to stay in sync by hand: `tests/test_layout.py` compares
every mirror with `dp protocol --json`, which reads them off the Rust types.
"""

import ctypes

#: Most thrusters a vessel file may have (dp_model::plant::MAX_UNITS).
MAX_UNITS = 8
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


class Loads(ctypes.Structure):
    """Every load on the vessel, body axes about the body origin (N, N m)."""

    _fields_ = [
        ("wind", f64 * 6),
        ("wave1", f64 * 6),
        ("wave2", f64 * 6),
        ("current", f64 * 6),
        ("crane", f64 * 6),
        ("thrust", f64 * 6),
        ("external", f64 * 6),
        ("ballast", f64 * 6),
        # The horizontal crane load in the level frame (N, N, N m).
        ("crane_horizontal", f64 * 3),
    ]


class BallastOutput(ctypes.Structure):
    _fields_ = [
        ("trim_t", f64),
        ("heel_t", f64),
        ("trim_rate_t_per_h", f64),
        ("heel_rate_t_per_h", f64),
        ("trim_target_t", f64),
        ("heel_target_t", f64),
    ]


class PlantOutput(ctypes.Structure):
    """dp_model::plant::PlantOutput: the truth at one instant (SI units)."""

    _fields_ = [
        ("t", f64),
        ("eta", f64 * 6),
        ("nu", f64 * 6),
        ("loads", Loads),
        ("tension", f64),
        ("wire_length", f64),
        ("wire_unstretched", f64),
        ("tension_demand", f64),
        ("unit_demand", f64 * MAX_UNITS),
        # Per unit: speed (rev/s), thrust (N), engine torque (N m), fuel index.
        ("units", _arr(f64, MAX_UNITS, 4)),
        ("n_units", u64),
        ("ballast", BallastOutput),
        # The true wind: speed (m/s) and the direction it comes from (rad).
        ("wind", f64 * 2),
    ]


class Measurement(ctypes.Structure):
    """dp_model::sensors::Measurement."""

    _fields_ = [
        ("north", f64),
        ("east", f64),
        ("heading", f64),
        ("roll", f64),
        ("pitch", f64),
        ("tension", f64),
        ("wind_speed", f64),
        ("wind_from", f64),
    ]


class Estimate(ctypes.Structure):
    """dp_model::observer::Estimate: η̂, ν̂, b̂, the crane load, its part at the set-point, k0,
    the innovation, the wave-filter state ξ̂ and the low-passed roll and pitch."""

    _fields_ = [
        ("eta", f64 * 3),
        ("nu", f64 * 3),
        ("bias", f64 * 3),
        ("crane", f64 * 3),
        ("crane_at_setpoint", f64 * 3),
        ("k0", f64),
        ("innovation", f64 * 3),
        ("xi", f64 * 6),
        ("attitude", f64 * 2),
    ]


class Estimated(ctypes.Structure):
    """dp_msgs::Estimated: the estimate and whether it is one."""

    _fields_ = [("status", u32), ("gains_version", u64), ("estimate", Estimate), ("fault", Text512)]


class Command(ctypes.Structure):
    """dp_model::control::Command: τ (N, N, N m), its feed-forward and integral parts."""

    _fields_ = [("tau", f64 * 3), ("feedforward", f64 * 3), ("integral", f64 * 3)]


class Actuation(ctypes.Structure):
    """dp_model::control::Actuation: the command and each unit's thrust demand (N)."""

    _fields_ = [("command", Command), ("demands", f64 * MAX_UNITS)]


def _tick(body):
    """The `Tick<T>` envelope of a tick channel's payload."""
    return [("tick", u64), ("stamp_ns", u64), ("step_ns", u64), ("body", body)]


class Truth(_Payload):
    """dp/truth: Tick<PlantOutput>."""

    TYPE_NAME = "dp.v2.Truth"
    _fields_ = _tick(PlantOutput)


class Meas(_Payload):
    """dp/measurement: Tick<Measurement>."""

    TYPE_NAME = "dp.v2.Measurement"
    _fields_ = _tick(Measurement)


class Est(_Payload):
    """dp/estimate: Tick<Estimated>."""

    TYPE_NAME = "dp.v2.Estimate"
    _fields_ = _tick(Estimated)


class Ctl(_Payload):
    """dp/command: Tick<Actuation>."""

    TYPE_NAME = "dp.v2.Command"
    _fields_ = _tick(Actuation)


class ObserverGains(ctypes.Structure):
    """dp_config::gains::ObserverGains: the one gains type (switch codes as u32)."""

    _fields_ = [
        ("omega_o", f64 * 3),
        ("lambda", f64 * 3),  # a keyword: getattr(g, "lambda")
        ("k1", _arr(f64, 6, 3)),
        ("k2", _arr(f64, 3, 3)),
        ("t_b", f64 * 3),
        ("k3", _arr(f64, 3, 3)),
        ("k4", _arr(f64, 3, 3)),
        ("scaling", u32),
        ("k5", _arr(f64, 3, 3)),
        ("k5_form", u32),
        ("q", _arr(f64, 3, 3)),
        ("tip_correction", u32),
        ("attitude_lowpass_s", f64),
    ]


class GainUpdate(_Payload):
    TYPE_NAME = "dp.v2.GainUpdate"
    _fields_ = [("version", u64), ("gains", ObserverGains)]


class GainAck(_Payload):
    TYPE_NAME = "dp.v2.GainAck"
    _fields_ = [
        ("version", u64),
        ("tick", u64),
        ("accepted", u32),
        ("message", Text256),
        ("gains", GainUpdate),
    ]


class Latency(_Payload):
    TYPE_NAME = "dp.v2.Latency"
    _fields_ = [("source", u32), ("tick", u64), ("len", u32), ("bytes", u8 * HISTOGRAM_BYTES)]


class Status(_Payload):
    TYPE_NAME = "dp.v2.Status"
    _fields_ = [
        ("role", u32),
        ("pid", u32),
        ("state", u32),
        ("tick", u64),
        ("overruns", u64),
        ("message", Text256),
    ]


class RunControl(_Payload):
    TYPE_NAME = "dp.v2.RunControl"
    _fields_ = [("seq", u64), ("command", u32), ("value", f64)]


class Telemetry(_Payload):
    """dp/telemetry: one row per tick for live views."""

    TYPE_NAME = "dp.v2.Telemetry"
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
