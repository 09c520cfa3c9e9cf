//! Payload types. Sizes are fixed; arrays are in the model's order (DOF order surge, sway,
//! heave, roll, pitch, yaw; 3-DOF order surge, sway, yaw; thrusters in the vessel file's order).

use crate::text::FixedText;
use dp_model::plant::MAX_UNITS;
use iceoryx2::prelude::ZeroCopySend;

/// Plant → sensors, controller (truth feedback) and recorder: the truth at tick k.
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[repr(C)]
#[type_name("dp.v1.Truth")]
pub struct Truth {
    pub tick: u64,
    pub stamp_ns: u64,
    pub t: f64,
    pub eta: [f64; 6],
    pub nu: [f64; 6],
    /// Loads in body axes: wind, wave1, wave2, current, crane, thrust, external, ballast.
    pub loads: [[f64; 6]; 8],
    /// Horizontal crane load in the level frame (N, N, N m).
    pub crane_horizontal: [f64; 3],
    pub tension: f64,
    pub wire_length: f64,
    pub wire_unstretched: f64,
    pub tension_demand: f64,
    pub unit_demand: [f64; MAX_UNITS],
    /// Per unit: speed (rev/s), thrust (N), engine torque (N m), fuel index (-).
    pub units: [[f64; 4]; MAX_UNITS],
    pub n_units: u64,
    /// Ballast levelling: trim and heel transfer (t), pump flows (t/h), targets (t).
    pub ballast: [f64; 6],
    /// The true wind at the ship: speed (m/s) and the direction it comes from (rad).
    pub wind: [f64; 2],
    /// Wall-clock time the plant needed for this tick's sub-steps (ns), for the latency panes.
    pub step_ns: u64,
}

/// Sensors → observer, controller and recorder: the measurement of tick k.
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[repr(C)]
#[type_name("dp.v1.Measurement")]
pub struct Meas {
    pub tick: u64,
    pub stamp_ns: u64,
    /// North, east (m), heading, roll, pitch (rad), tension (N), wind speed (m/s), the
    /// direction the wind comes from (rad).
    pub values: [f64; 8],
}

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

/// Observer → controller and recorder: the estimate after the observer step of tick k.
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[repr(C)]
#[type_name("dp.v1.Estimate")]
pub struct Est {
    pub tick: u64,
    pub stamp_ns: u64,
    pub status: EstStatus,
    /// η̂ (3), ν̂ (3), b̂ (3), crane load (3), k0, innovation (3), crane load at the set-point (3),
    /// the wave-filter state ξ̂ (6) and the low-passed roll and pitch (2): with η̂, ν̂, b̂ the
    /// observer's whole state, from which a shadow observer restarts.
    pub values: [f64; EST_VALUES],
    /// Version of the gain set this step used.
    pub gains_version: u64,
    /// Duration of the observer step in the observer process (ns).
    pub step_ns: u64,
    /// Why the observer diverged (the full reference-runner message, so both runners log the
    /// same error).
    pub fault: FixedText<512>,
}

/// Number of f64 values in an estimate message.
pub const EST_VALUES: usize = 27;

/// Controller → plant, observer and recorder: the command of tick k.
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[repr(C)]
#[type_name("dp.v1.Command")]
pub struct Ctl {
    pub tick: u64,
    pub stamp_ns: u64,
    pub tau: [f64; 3],
    pub feedforward: [f64; 3],
    pub integral: [f64; 3],
    pub demands: [f64; MAX_UNITS],
}

/// Number of f64 values in a gain set: ω_o 3, λ 3, K1 18, K2 9, T_b 3, K3 9, K4 9, K5 9, q 9,
/// attitude low-pass 1.
pub const GAIN_VALUES: usize = 73;

/// TUI → observer: a new gain set, to be adopted at the next tick boundary.
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[repr(C)]
#[type_name("dp.v1.GainUpdate")]
pub struct GainUpdate {
    /// Increasing version chosen by the sender.
    pub version: u64,
    pub values: [f64; GAIN_VALUES],
    /// 0 literal, 1 mass-scaled.
    pub scaling: u32,
    /// 0 additive, 1 relative.
    pub k5_form: u32,
    /// 0 rotation, 1 printed, 2 none.
    pub tip_correction: u32,
}

/// Observer → TUI and recorder: whether a gain update was adopted, and from which tick.
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[repr(C)]
#[type_name("dp.v1.GainAck")]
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
#[type_name("dp.v1.Latency")]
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
#[type_name("dp.v1.Status")]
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
#[type_name("dp.v1.RunControl")]
pub struct RunControl {
    pub seq: u64,
    pub command: RunCommand,
    pub value: f64,
}

/// Launcher → TUI: one decimated row for the live charts.
#[derive(Debug, Clone, Copy, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("dp.v1.Telemetry")]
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
