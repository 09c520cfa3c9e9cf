//! Payload types. Sizes are fixed; arrays are in the model's order (DOF order surge, sway,
//! heave, roll, pitch, yaw; 3-DOF order surge, sway, yaw; thrusters in the vessel file's order).

use crate::text::FixedText;
use dp_config::gains::ObserverGains;
pub use dp_model::control::Actuation;
pub use dp_model::observer::Estimate;
pub use dp_model::plant::PlantOutput;
pub use dp_model::sensors::Measurement;
use iceoryx2::prelude::ZeroCopySend;

/// A tick channel's payload: the model's value of tick k as it is, in an envelope.
///
/// The body is the model's own step output ([`PlantOutput`], [`Measurement`], [`Actuation`];
/// the observer's [`Estimate`] inside [`Estimated`]): one type per quantity from the model to
/// the wire, no copies into and out of arrays. Every body is `#[repr(C)]` of `f64`/`u64`
/// fields and arrays (nalgebra's fixed vectors are `#[repr(C)]` arrays), so the bytes are the
/// same in every process and language (`dp protocol`).
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(C)]
pub struct Tick<T> {
    pub tick: u64,
    /// Publish time (ns since the run's epoch), set by the port when it sends.
    pub stamp_ns: u64,
    /// Wall-clock time the sending stage's step took (ns), for the latency panes (0 where
    /// the stage does not measure it).
    pub step_ns: u64,
    pub body: T,
}

impl<T> Tick<T> {
    /// Tick `tick` carrying `body` (the port stamps it when it sends).
    pub fn new(tick: u64, body: T) -> Self {
        Self {
            tick,
            stamp_ns: 0,
            step_ns: 0,
            body,
        }
    }

    /// The same with the step's duration.
    pub fn timed(mut self, step_ns: u64) -> Self {
        self.step_ns = step_ns;
        self
    }
}

/// A body a [`Tick`] may carry, with the wire type name of its payload.
///
/// # Safety
/// The type must be `#[repr(C)]`, made only of `f64`, `u64`, `u32` fields, arrays of them,
/// `#[repr(C)]` enums and structs of the same (no pointers, references or heap data): its
/// bytes must mean the same in another process.
pub unsafe trait Body: Copy {
    /// The iceoryx2 type name of `Tick<Self>` (`dp.v2.Truth`).
    const TYPE_NAME: &'static str;
}

// SAFETY: `PlantOutput`, `Measurement`, `Actuation` and `Estimated` are `#[repr(C)]` structs
// of f64/u64 fields, f64 arrays and nalgebra fixed vectors (`#[repr(C)]` over a
// `#[repr(transparent)]` array), `#[repr(C)]` sub-structs of the same, a `#[repr(C)]` enum and
// a `FixedText` (a u32 and a byte array): no pointers. `layout::payloads` lists every byte.
unsafe impl Body for PlantOutput {
    const TYPE_NAME: &'static str = "dp.v2.Truth";
}
unsafe impl Body for Measurement {
    const TYPE_NAME: &'static str = "dp.v2.Measurement";
}
unsafe impl Body for Estimated {
    const TYPE_NAME: &'static str = "dp.v2.Estimate";
}
unsafe impl Body for Actuation {
    const TYPE_NAME: &'static str = "dp.v2.Command";
}

// SAFETY: `Tick<T>` is `#[repr(C)]` of three u64 and a `Body` (see [`Body`]).
unsafe impl<T: Body> ZeroCopySend for Tick<T> {
    unsafe fn type_name() -> &'static str {
        T::TYPE_NAME
    }
}

/// Plant → sensors, controller (truth feedback) and recorder: the truth at tick k; `step_ns`
/// is the plant's sub-steps of the tick.
pub type Truth = Tick<PlantOutput>;

/// Sensors → observer, controller and recorder: the measurement of tick k.
pub type Meas = Tick<Measurement>;

/// Observer → controller and recorder: the estimate after the observer step of tick k;
/// `step_ns` is the observer step in the observer process.
pub type Est = Tick<Estimated>;

/// Controller → plant, observer and recorder: the command of tick k.
pub type Ctl = Tick<Actuation>;

/// What an estimate message carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
pub enum EstStatus {
    /// A valid estimate.
    Valid = 0,
    /// The run has no observer (the controller uses the truth).
    Absent = 1,
    /// The observer diverged at this tick; `fault` says why. The run must stop.
    Diverged = 2,
}

/// The body of an estimate message: the observer's [`Estimate`] (η̂, ν̂, b̂, the crane load,
/// k0, the innovation, the crane load at the set-point, ξ̂ and the low-passed roll and pitch:
/// with η̂, ν̂, b̂ the observer's whole state, from which a shadow observer restarts) and
/// whether it is one.
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(C)]
pub struct Estimated {
    pub status: EstStatus,
    /// Version of the gain set this step used.
    pub gains_version: u64,
    /// Read only when `status` is valid.
    pub estimate: Estimate,
    /// Why the observer diverged (the full reference-runner message, so both runners log the
    /// same error).
    pub fault: FixedText<512>,
}

impl Est {
    fn with_status(tick: u64, status: EstStatus) -> Self {
        Tick::new(
            tick,
            Estimated {
                status,
                gains_version: 0,
                estimate: Estimate::default(),
                fault: FixedText::default(),
            },
        )
    }

    /// A valid estimate of tick `tick`, made with gain set `gains_version`.
    pub fn valid(tick: u64, estimate: Estimate, gains_version: u64) -> Self {
        let mut e = Self::with_status(tick, EstStatus::Valid);
        e.body.estimate = estimate;
        e.body.gains_version = gains_version;
        e
    }

    /// The run has no observer.
    pub fn absent(tick: u64) -> Self {
        Self::with_status(tick, EstStatus::Absent)
    }

    /// The observer diverged: `why` is shown to the user.
    pub fn diverged(tick: u64, why: &str) -> Self {
        let mut e = Self::with_status(tick, EstStatus::Diverged);
        e.body.fault = FixedText::new(why);
        e
    }

    /// The estimate, if the message carries a valid one.
    pub fn estimate(&self) -> Option<Estimate> {
        (self.body.status == EstStatus::Valid).then_some(self.body.estimate)
    }
}

/// TUI → observer: a new gain set, to be adopted at the next tick boundary. The set is the
/// one gains type as it is ([`ObserverGains`]); the observer checks it
/// ([`ObserverGains::check`]) before it adopts it.
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(C)]
pub struct GainUpdate {
    /// Increasing version chosen by the sender.
    pub version: u64,
    pub gains: ObserverGains,
}

// SAFETY: `#[repr(C)]` of a u64 and `ObserverGains`, a `#[repr(C)]` struct of f64 arrays and
// `Switch` codes (`#[repr(transparent)]` u32): no pointers.
unsafe impl ZeroCopySend for GainUpdate {
    unsafe fn type_name() -> &'static str {
        "dp.v2.GainUpdate"
    }
}

/// Observer → TUI and recorder: whether a gain update was adopted, and from which tick.
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[repr(C)]
#[type_name("dp.v2.GainAck")]
pub struct GainAck {
    pub version: u64,
    /// First tick whose observer step used the new gains.
    pub tick: u64,
    /// 1 adopted, 0 refused (the running gains are unchanged).
    pub accepted: u32,
    pub message: FixedText<256>,
    /// The adopted gain set (for the run's log).
    pub gains: GainUpdate,
}

/// Which latency a histogram message measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
pub enum LatencySource {
    /// Observer step inside the observer process.
    ObserverStep = 0,
    /// Plant sub-steps of one tick inside the plant process.
    PlantTick = 1,
    /// Delivery plant → sensors (publish stamp to receive).
    TruthChannel = 2,
    /// Delivery sensors → observer.
    MeasChannel = 3,
    /// Delivery observer → controller.
    EstChannel = 4,
    /// Delivery controller → plant.
    CtlChannel = 5,
    /// Plant publish of truth k → command k received by the plant.
    EndToEnd = 6,
}

/// Capacity of a serialised histogram (hdrhistogram V2, sparse).
pub const HISTOGRAM_BYTES: usize = 16 * 1024;

/// Any process → TUI, launcher: an interval histogram (ns) since the previous message.
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[repr(C)]
#[type_name("dp.v2.Latency")]
pub struct Latency {
    pub source: LatencySource,
    /// Last tick covered.
    pub tick: u64,
    pub len: u32,
    pub bytes: [u8; HISTOGRAM_BYTES],
}

/// Pipeline roles (also the index of each process's status).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
pub enum Role {
    Plant = 0,
    Sensors = 1,
    Observer = 2,
    Controller = 3,
    Launcher = 4,
    Tui = 5,
}

impl Role {
    pub const PIPELINE: [Role; 4] = [Role::Plant, Role::Sensors, Role::Observer, Role::Controller];

    pub fn name(self) -> &'static str {
        match self {
            Role::Plant => "dp-plant",
            Role::Sensors => "dp-sensors",
            Role::Observer => "dp-observer",
            Role::Controller => "dp-controller",
            Role::Launcher => "dp run",
            Role::Tui => "dp tui",
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
pub enum ProcessState {
    Starting = 0,
    /// Ports created, waiting at the start-up barrier.
    Ready = 1,
    Running = 2,
    Finished = 3,
    Failed = 4,
    /// Running on a safe fallback in place of a refused input (the controller's dead
    /// reckoning on its last valid estimate); the message says which input, since when.
    Degraded = 5,
}

/// Any process → launcher, TUI: state and progress, at start-up, every second and at the end.
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[repr(C)]
#[type_name("dp.v2.Status")]
pub struct Status {
    pub role: Role,
    pub pid: u32,
    pub state: ProcessState,
    pub tick: u64,
    /// Paced mode: releases that came later than one period (0 in lockstep).
    pub overruns: u64,
    pub message: FixedText<256>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
pub enum RunCommand {
    /// Release tick 0 (sent by the launcher once every process is at the barrier).
    Start = 0,
    /// Stop after the current tick.
    Stop = 1,
    /// Paced mode: change the speed factor to `value`.
    SetSpeed = 2,
    Pause = 3,
    Resume = 4,
}

/// Launcher or TUI → processes: run control.
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[repr(C)]
#[type_name("dp.v2.RunControl")]
pub struct RunControl {
    pub seq: u64,
    pub command: RunCommand,
    pub value: f64,
}

/// Launcher → TUI: one decimated row for the live charts.
#[derive(Debug, Clone, Copy, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("dp.v2.Telemetry")]
pub struct Telemetry {
    pub tick: u64,
    pub t: f64,
    /// True, measured and estimated north, east (m), heading (rad).
    pub truth: [f64; 3],
    pub meas: [f64; 3],
    pub est: [f64; 3],
    /// True and estimated horizontal crane load (N, N, N m).
    pub crane: [f64; 3],
    pub est_crane: [f64; 3],
    pub tension: f64,
    pub wire_length: f64,
    /// Speed factor in use (paced) and overruns so far.
    pub speed: f64,
    pub overruns: u64,
    pub gains_version: u64,
    /// 1 when the run has an estimate.
    pub has_estimate: u32,
}
