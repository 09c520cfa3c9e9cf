//! The validation of every tick payload, written once and called by every reader (the four
//! roles, the recorder): each value finite and within physical bounds derived from the
//! scenario and the vessel ([`Limits`]), each enum code valid. A payload from another process,
//! possibly an outside one (`dp run --exec`), is checked before any of its values reaches a
//! model's state.
//!
//! The bounds are deliberately wide (a factor of ten or more beyond what the vessel, its
//! thrusters and its crane can physically do): they refuse what cannot be a state of this
//! vessel — NaN, ±inf, −1e300 N — never an unusual but physical one.

use crate::payload::{Ctl, Est, EstStatus, Meas, ProcessState, Role, Status, Truth};
use crate::services::Channel;
use dp_config::{ScenarioBundle, Vessel};
use dp_model::plant::MAX_UNITS;
use dp_model::propulsion::UnitOutput;
use thiserror::Error;

/// Standard gravity (m/s²), for the crane rating in tonnes.
const G: f64 = 9.80665;

/// Farthest a position (truth, measurement, estimate) may be from the set-point, per axis (m).
/// A DP vessel holds station within metres; 10 km is beyond any drift a run can show before the
/// observer's own bounds stop it, and far below the 1e300 of a corrupt value.
pub const POSITION_RANGE_M: f64 = 10_000.0;
/// Largest heading offset from the set-point heading (rad): one hundred turns. The plant
/// integrates ψ without wrapping it, so a vessel that loses heading control may turn, but not
/// a hundred times in a run.
pub const HEADING_RANGE_RAD: f64 = 200.0 * std::f64::consts::PI;
/// Largest heave offset (m): ten times the highest sea state's significant wave height (Hs of
/// the paper's seas is at most a few metres; the most extreme seas recorded are ~20 m).
pub const HEAVE_RANGE_M: f64 = 200.0;
/// Largest roll or pitch (rad): a vessel at 90° has capsized.
pub const ATTITUDE_RANGE_RAD: f64 = std::f64::consts::FRAC_PI_2;
/// Largest linear speed (m/s): 100 kn, three times the fastest ship; a DP vessel moves at
/// centimetres per second.
pub const SPEED_RANGE_M_S: f64 = 50.0;
/// Largest angular rate (rad/s): one turn in 0.6 s; wave-frequency roll is ~0.1 rad/s.
pub const RATE_RANGE_RAD_S: f64 = 10.0;
/// Margin on the physical capacities below (thrust, crane rating): a value this far beyond
/// what the vessel can produce is no reading of it.
pub const MARGIN: f64 = 10.0;
/// How far a command may ask beyond the thrusters' capacity, against [`MARGIN`] for what acts:
/// the PID's demand is not bounded by what the units deliver (they saturate), and while an
/// estimate runs away it asks far more — up to the observer's own 100 m innovation bound,
/// K_p = 2e5 N/m × 100 m through B_TA is ≈ 30 times a unit's pull. A hundred times [`MARGIN`]
/// (a thousand times the pull) still refuses garbage such as 1e300 N.
pub const COMMAND_FACTOR: f64 = 100.0;
/// Largest wire length (m): ten kilometres of wire is more than any crane's drum holds.
pub const WIRE_RANGE_M: f64 = 10_000.0;
/// Largest magnitude of an environmental load, per component (N or N m), and of the observer's
/// wave-filter state ξ̂ (m s, m): finite-and-not-absurd only. Wave, wind and current loads on a
/// 175 m ship reach ~1e7 N and ~1e9 N m; 1e13 leaves four orders of margin and still refuses
/// 1e300.
pub const LOAD_RANGE: f64 = 1.0e13;

/// The bounds every payload is checked against, derived from the run's scenario and vessel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// Set-point: north, east (m), heading (rad).
    pub setpoint: [f64; 3],
    /// Largest thrust of one unit (N): [`MARGIN`] × its thrust at rated propeller speed and
    /// zero advance (bollard pull, K_T(0) ρ n² D⁴, the most a propeller gives).
    pub unit_thrust_n: f64,
    /// Largest force on the hull in the horizontal plane (N): every unit at
    /// [`Limits::unit_thrust_n`] together, or [`MARGIN`] × the crane's rated load weight,
    /// whichever is larger (the controller counters the crane load with the thrusters).
    pub force_n: f64,
    /// Largest yaw moment (N m): [`Limits::force_n`] at the vessel's length over all.
    pub moment_n_m: f64,
    /// Largest wire tension (N): [`MARGIN`] × the crane's rated load weight (the rating is
    /// the largest static hoist load; dynamic peaks stay within a few times it).
    pub tension_n: f64,
}

impl Limits {
    /// The bounds of a run of `bundle`.
    pub fn of(bundle: &ScenarioBundle) -> Self {
        Self::of_vessel(&bundle.vessel, bundle.scenario.controller.setpoint)
    }

    /// The bounds for `vessel` holding `setpoint` (north, east in m, heading in rad).
    pub fn of_vessel(v: &Vessel, setpoint: [f64; 3]) -> Self {
        let p = &v.propulsion;
        let prop_speed = p.engine.rated_speed_rpm / 60.0 / p.engine.gear_ratio;
        let d = p.propeller.diameter_m;
        let bollard = p.propeller.k_tb.abs() * p.water_density_kg_m3 * prop_speed * prop_speed * d.powi(4);
        let unit_thrust_n = MARGIN * bollard;
        let tension_n = MARGIN * v.crane.rated_load_t * 1000.0 * G;
        let force_n = (unit_thrust_n * p.thrusters.len().max(1) as f64).max(tension_n);
        Self {
            setpoint,
            unit_thrust_n,
            force_n,
            moment_n_m: force_n * v.wind.length_overall_m,
            tension_n,
        }
    }
}

/// What is wrong with one value of a payload.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum PayloadIssue {
    #[error("{field} is {value}, not a finite number")]
    NotFinite { field: String, value: f64 },
    #[error("{field} = {value:.6e} {unit} is outside [{lo:.6e}, {hi:.6e}] {unit} ({why})")]
    OutOfBounds {
        field: String,
        value: f64,
        lo: f64,
        hi: f64,
        unit: &'static str,
        why: &'static str,
    },
    #[error("{field} = {code} is not a valid code ({valid})")]
    BadCode {
        field: String,
        code: u64,
        valid: &'static str,
    },
}

impl PayloadIssue {
    /// What is wrong, without the field's name: `-1.000000e300 N is outside …`.
    pub fn problem(&self) -> String {
        let full = self.to_string();
        let rest = &full[self.field().len()..];
        rest.strip_prefix(" = ")
            .or_else(|| rest.strip_prefix(" is "))
            .unwrap_or(rest)
            .to_string()
    }

    /// The field the issue is about, e.g. `estimate.eta[0] (η̂ north)`.
    pub fn field(&self) -> &str {
        match self {
            Self::NotFinite { field, .. } | Self::OutOfBounds { field, .. } | Self::BadCode { field, .. } => field,
        }
    }
}

/// A tick payload refused by the process that read it: what, of which tick, on which channel,
/// sent by which role, and why.
#[derive(Debug, Clone, PartialEq, Error)]
#[error("refused {what} of tick {tick} on {channel} from the {sender} role: {issue}")]
pub struct Refused {
    pub what: &'static str,
    pub tick: u64,
    pub channel: &'static str,
    /// The role that publishes on the channel (`plant`, `sensors`, `observer`, `controller`).
    pub sender: &'static str,
    pub issue: PayloadIssue,
}

impl Refused {
    pub fn new(what: &'static str, tick: u64, channel: Channel, issue: PayloadIssue) -> Self {
        Self {
            what,
            tick,
            channel: channel.name(),
            sender: sender(channel),
            issue,
        }
    }
}

/// The role that publishes on a tick channel (or its tap).
pub fn sender(channel: Channel) -> &'static str {
    match channel {
        Channel::Truth | Channel::TapTruth => "plant",
        Channel::Meas | Channel::TapMeas => "sensors",
        Channel::Est | Channel::TapEst | Channel::GainAck => "observer",
        Channel::Ctl | Channel::TapCtl => "controller",
        Channel::Gains => "tui",
        Channel::Latency | Channel::Status | Channel::Control | Channel::Telemetry => "any",
    }
}

/// One value's check: finite, then within `[lo, hi]`. The field's name is only formatted when
/// the value is refused (the check runs for every value of every tick).
fn within(
    field: impl FnOnce() -> String,
    value: f64,
    lo: f64,
    hi: f64,
    unit: &'static str,
    why: &'static str,
) -> Result<(), PayloadIssue> {
    if !value.is_finite() {
        return Err(PayloadIssue::NotFinite { field: field(), value });
    }
    if !(lo..=hi).contains(&value) {
        return Err(PayloadIssue::OutOfBounds {
            field: field(),
            value,
            lo,
            hi,
            unit,
            why,
        });
    }
    Ok(())
}

/// `within` for a value that may be of either sign: `|value| ≤ range`.
fn symmetric(
    field: impl FnOnce() -> String,
    value: f64,
    range: f64,
    unit: &'static str,
    why: &'static str,
) -> Result<(), PayloadIssue> {
    within(field, value, -range, range, unit, why)
}

/// Every element of `values`, named `name[i]`, within `±range`.
fn all(
    name: &'static str,
    values: &[f64],
    range: f64,
    unit: &'static str,
    why: &'static str,
) -> Result<(), PayloadIssue> {
    for (i, &v) in values.iter().enumerate() {
        symmetric(|| format!("{name}[{i}]"), v, range, unit, why)?;
    }
    Ok(())
}

/// A force-and-moment triple (N, N, N m) within the hull's limits.
fn force3(name: &'static str, v: &[f64], lim: &Limits) -> Result<(), PayloadIssue> {
    symmetric(|| format!("{name}[0]"), v[0], lim.force_n, "N", FORCE_WHY)?;
    symmetric(|| format!("{name}[1]"), v[1], lim.force_n, "N", FORCE_WHY)?;
    symmetric(|| format!("{name}[2]"), v[2], lim.moment_n_m, "N m", MOMENT_WHY)
}

const FORCE_WHY: &str = "ten times the thrusters' or the crane's capacity";
const MOMENT_WHY: &str = "that force at the vessel's length";
const POS_WHY: &str = "10 km of the set-point";
const HEADING_WHY: &str = "a hundred turns from the set-point heading";
const ATT_WHY: &str = "a vessel at 90 degrees has capsized";
const TENSION_WHY: &str = "ten times the crane's rated load";

/// A north or east position (m) within [`POSITION_RANGE_M`] of the set-point's.
fn position(field: impl FnOnce() -> String, v: f64, setpoint: f64) -> Result<(), PayloadIssue> {
    within(
        field,
        v,
        setpoint - POSITION_RANGE_M,
        setpoint + POSITION_RANGE_M,
        "m",
        POS_WHY,
    )
}

fn heading(field: impl FnOnce() -> String, v: f64, setpoint: f64) -> Result<(), PayloadIssue> {
    within(
        field,
        v,
        setpoint - HEADING_RANGE_RAD,
        setpoint + HEADING_RANGE_RAD,
        "rad",
        HEADING_WHY,
    )
}

fn attitude(field: impl FnOnce() -> String, v: f64) -> Result<(), PayloadIssue> {
    symmetric(field, v, ATTITUDE_RANGE_RAD, "rad", ATT_WHY)
}

fn tension(field: impl FnOnce() -> String, v: f64, lim: &Limits) -> Result<(), PayloadIssue> {
    within(field, v, 0.0, lim.tension_n, "N", TENSION_WHY)
}

/// Wind speed (m/s) between calm and above the strongest gust ever measured (113 m/s).
fn wind_speed(field: impl FnOnce() -> String, v: f64) -> Result<(), PayloadIssue> {
    within(
        field,
        v,
        0.0,
        120.0,
        "m/s",
        "above the strongest gust ever measured (113 m/s)",
    )
}

/// The compass direction a wind comes from (rad), one turn either way.
fn wind_from(field: impl FnOnce() -> String, v: f64) -> Result<(), PayloadIssue> {
    symmetric(field, v, std::f64::consts::TAU, "rad", "a compass direction")
}

impl Meas {
    /// Every measured value finite and physical: position near the set-point, roll and pitch
    /// short of capsizing, tension between zero and ten times the crane's rating. One line per
    /// field, in the payload's order.
    pub fn check(&self, lim: &Limits) -> Result<(), PayloadIssue> {
        let m = &self.body;
        let sp = &lim.setpoint;
        position(|| "north".into(), m.north, sp[0])?;
        position(|| "east".into(), m.east, sp[1])?;
        heading(|| "heading".into(), m.heading, sp[2])?;
        attitude(|| "roll".into(), m.roll)?;
        attitude(|| "pitch".into(), m.pitch)?;
        tension(|| "tension".into(), m.tension, lim)?;
        wind_speed(|| "wind_speed".into(), m.wind_speed)?;
        wind_from(|| "wind_from".into(), m.wind_from)?;
        Ok(())
    }
}

/// `estimate.name[i] (what)`: one component of a vector field of the estimate.
fn est_field(name: &'static str, i: usize, what: [&'static str; 3]) -> impl FnOnce() -> String {
    move || format!("estimate.{name}[{i}] ({})", what[i])
}

impl Est {
    /// The status code as sent: read as the u32 the C enum is, so that a code no variant has
    /// (possible from an outside process) is seen before it is matched on.
    pub fn status_code(&self) -> u32 {
        // SAFETY: EstStatus is a #[repr(C)] field-less enum, stored as a 4-byte integer.
        unsafe { std::ptr::addr_of!(self.body.status).cast::<u32>().read() }
    }

    /// A valid status code and, for a valid estimate, every value finite and physical (the
    /// bounds of the truth's quantities it estimates). An absent or diverged estimate's values
    /// are not read by anyone and not checked.
    pub fn check(&self, lim: &Limits) -> Result<(), PayloadIssue> {
        let code = self.status_code();
        if code > EstStatus::Diverged as u32 {
            return Err(PayloadIssue::BadCode {
                field: "status".into(),
                code: code.into(),
                valid: "0 valid, 1 absent, 2 diverged",
            });
        }
        if self.body.status != EstStatus::Valid {
            return Ok(());
        }
        let e = &self.body.estimate;
        let sp = &lim.setpoint;
        const POSE: [&str; 3] = ["η̂ north", "η̂ east", "η̂ heading"];
        position(est_field("eta", 0, POSE), e.eta[0], sp[0])?;
        position(est_field("eta", 1, POSE), e.eta[1], sp[1])?;
        heading(est_field("eta", 2, POSE), e.eta[2], sp[2])?;
        const VEL: [&str; 3] = ["ν̂ surge", "ν̂ sway", "ν̂ yaw rate"];
        symmetric(est_field("nu", 0, VEL), e.nu[0], SPEED_RANGE_M_S, "m/s", "100 kn")?;
        symmetric(est_field("nu", 1, VEL), e.nu[1], SPEED_RANGE_M_S, "m/s", "100 kn")?;
        symmetric(
            est_field("nu", 2, VEL),
            e.nu[2],
            RATE_RANGE_RAD_S,
            "rad/s",
            "a turn in 0.6 s",
        )?;
        const XYN: [&str; 3] = ["X", "Y", "N"];
        for (name, v) in [
            ("bias", &e.bias),
            ("crane", &e.crane),
            ("crane_at_setpoint", &e.crane_at_setpoint),
        ] {
            symmetric(est_field(name, 0, XYN), v[0], lim.force_n, "N", FORCE_WHY)?;
            symmetric(est_field(name, 1, XYN), v[1], lim.force_n, "N", FORCE_WHY)?;
            symmetric(est_field(name, 2, XYN), v[2], lim.moment_n_m, "N m", MOMENT_WHY)?;
        }
        // k0 = tension / wire length: at most the tension limit over one metre of wire.
        symmetric(
            || "estimate.k0".into(),
            e.k0,
            lim.tension_n,
            "N/m",
            "the tension limit over 1 m of wire",
        )?;
        const INNOV: [&str; 3] = ["innovation north", "innovation east", "innovation heading"];
        let innov = |i: usize, range: f64, unit: &'static str, why: &'static str| {
            symmetric(est_field("innovation", i, INNOV), e.innovation[i], range, unit, why)
        };
        innov(0, POSITION_RANGE_M, "m", POS_WHY)?;
        innov(1, POSITION_RANGE_M, "m", POS_WHY)?;
        innov(2, HEADING_RANGE_RAD, "rad", HEADING_WHY)?;
        all(
            "estimate.xi",
            e.xi.as_slice(),
            LOAD_RANGE,
            "m s or m",
            "finite and not absurd",
        )?;
        attitude(|| "estimate.attitude[0] (low-passed roll)".into(), e.attitude[0])?;
        attitude(|| "estimate.attitude[1] (low-passed pitch)".into(), e.attitude[1])
    }
}

impl Ctl {
    /// The command and each unit's thrust demand finite and within [`COMMAND_FACTOR`] times
    /// the bounds of what acts (the PID may ask for more than the thrusters give while an
    /// estimate runs away, not for 1e300 N).
    pub fn check(&self, lim: &Limits) -> Result<(), PayloadIssue> {
        let wide = Limits {
            unit_thrust_n: COMMAND_FACTOR * lim.unit_thrust_n,
            force_n: COMMAND_FACTOR * lim.force_n,
            moment_n_m: COMMAND_FACTOR * lim.moment_n_m,
            ..*lim
        };
        let c = &self.body.command;
        force3("command.tau", c.tau.as_slice(), &wide)?;
        force3("command.feedforward", c.feedforward.as_slice(), &wide)?;
        force3("command.integral", c.integral.as_slice(), &wide)?;
        all(
            "demands",
            &self.body.demands,
            wide.unit_thrust_n,
            "N",
            "a thousand times a unit's bollard thrust",
        )
    }
}

impl Truth {
    /// The plant's output finite and physical. The truth is read by the sensors, the
    /// controller, the observer (its time) and the recorder.
    pub fn check(&self, lim: &Limits) -> Result<(), PayloadIssue> {
        let o = &self.body;
        within(|| "t".into(), o.t, 0.0, f64::MAX, "s", "time runs forward from 0")?;
        let (e, sp) = (&o.eta, &lim.setpoint);
        position(|| "eta[0] (north)".into(), e[0], sp[0])?;
        position(|| "eta[1] (east)".into(), e[1], sp[1])?;
        symmetric(
            || "eta[2] (heave)".into(),
            e[2],
            HEAVE_RANGE_M,
            "m",
            "ten times any sea",
        )?;
        attitude(|| "eta[3] (roll)".into(), e[3])?;
        attitude(|| "eta[4] (pitch)".into(), e[4])?;
        heading(|| "eta[5] (yaw)".into(), e[5], sp[2])?;
        all(
            "nu[0..3] (m/s)",
            &o.nu.as_slice()[0..3],
            SPEED_RANGE_M_S,
            "m/s",
            "100 kn",
        )?;
        all(
            "nu[3..6] (rad/s)",
            &o.nu.as_slice()[3..6],
            RATE_RANGE_RAD_S,
            "rad/s",
            "a turn in 0.6 s",
        )?;
        let l = &o.loads;
        for (name, load) in [
            ("loads.wind", &l.wind),
            ("loads.wave1", &l.wave1),
            ("loads.wave2", &l.wave2),
            ("loads.current", &l.current),
            ("loads.crane", &l.crane),
            ("loads.thrust", &l.thrust),
            ("loads.external", &l.external),
            ("loads.ballast", &l.ballast),
        ] {
            all(name, load.as_slice(), LOAD_RANGE, "N or N m", "finite and not absurd")?;
        }
        force3("loads.crane_horizontal", l.crane_horizontal.as_slice(), lim)?;
        tension(|| "tension".into(), o.tension, lim)?;
        tension(|| "tension_demand".into(), o.tension_demand, lim)?;
        wind_speed(|| "wind[0] (speed)".into(), o.wind[0])?;
        wind_from(|| "wind[1] (from)".into(), o.wind[1])?;
        let wire = |f: &'static str, v| within(|| f.into(), v, 0.0, WIRE_RANGE_M, "m", "10 km of wire");
        wire("wire_length", o.wire_length)?;
        wire("wire_unstretched", o.wire_unstretched)?;
        // The demands the units act on are the controller's, bounded as commands are.
        all(
            "unit_demand",
            &o.unit_demand,
            COMMAND_FACTOR * lim.unit_thrust_n,
            "N",
            "a thousand times a unit's bollard thrust",
        )?;
        if o.n_units > MAX_UNITS as u64 {
            return Err(PayloadIssue::BadCode {
                field: "n_units".into(),
                code: o.n_units,
                valid: "at most MAX_UNITS (8)",
            });
        }
        for (i, u) in o.units.iter().enumerate() {
            unit(i, u)?;
        }
        let b = &o.ballast;
        let ballast = [
            b.trim_t,
            b.heel_t,
            b.trim_rate_t_per_h,
            b.heel_rate_t_per_h,
            b.trim_target_t,
            b.heel_target_t,
        ];
        all("ballast", &ballast, LOAD_RANGE, "t or t/h", "finite and not absurd")
    }
}

/// One unit's state (speed rev/s, thrust N, torque N m, fuel index): finite and not absurd.
fn unit(i: usize, u: &UnitOutput) -> Result<(), PayloadIssue> {
    for (name, x) in [
        ("speed", u.speed),
        ("thrust", u.thrust),
        ("engine_torque", u.engine_torque),
        ("fuel_index", u.fuel_index),
    ] {
        symmetric(
            || format!("units[{i}].{name}"),
            x,
            LOAD_RANGE,
            "",
            "finite and not absurd",
        )?;
    }
    Ok(())
}

impl Status {
    /// Its role and state codes valid (read as the u32s the C enums are, before they are
    /// matched on: a status may come from an outside process).
    pub fn check(&self) -> Result<(), PayloadIssue> {
        // SAFETY: Role and ProcessState are #[repr(C)] field-less enums, stored as 4-byte integers.
        let (role, state) = unsafe {
            (
                std::ptr::addr_of!(self.role).cast::<u32>().read(),
                std::ptr::addr_of!(self.state).cast::<u32>().read(),
            )
        };
        if role > Role::Tui as u32 {
            return Err(PayloadIssue::BadCode {
                field: "role".into(),
                code: role.into(),
                valid: "0 plant to 5 tui",
            });
        }
        if state > ProcessState::Degraded as u32 {
            return Err(PayloadIssue::BadCode {
                field: "state".into(),
                code: state.into(),
                valid: "0 starting to 5 degraded",
            });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Tick;
    use dp_model::sensors::Measurement;

    fn limits() -> Limits {
        Limits {
            setpoint: [0.0, 0.0, 0.0],
            unit_thrust_n: 1.6e6,
            force_n: 1.2e8,
            moment_n_m: 2.1e10,
            tension_n: 1.2e8,
        }
    }

    fn meas() -> Meas {
        Tick::new(
            3,
            Measurement {
                north: 1.0,
                east: -2.0,
                heading: 0.1,
                roll: 0.01,
                pitch: -0.02,
                tension: 4.0e6,
                wind_speed: 2.5,
                wind_from: 3.66,
            },
        )
    }

    #[test]
    fn a_physical_measurement_passes_and_each_bad_value_is_named() {
        let lim = limits();
        assert_eq!(meas().check(&lim), Ok(()));
        type Set = fn(&mut Measurement, f64);
        let cases: [(&str, Set, f64); 7] = [
            ("north", |m, v| m.north = v, f64::NAN),
            ("heading", |m, v| m.heading = v, f64::INFINITY),
            ("tension", |m, v| m.tension = v, -1e300),
            ("tension", |m, v| m.tension = v, -1.0),
            ("roll", |m, v| m.roll = v, 2.0),
            ("wind_speed", |m, v| m.wind_speed = v, -0.1),
            ("wind_from", |m, v| m.wind_from = v, f64::NAN),
        ];
        for (field, set, bad) in cases {
            let mut m = meas();
            set(&mut m.body, bad);
            let e = m.check(&lim).expect_err("refused");
            assert_eq!(e.field(), field, "{e}");
        }
        let mut m = meas();
        m.body.tension = -1e300;
        let text = m.check(&lim).unwrap_err().to_string();
        assert!(text.contains("-1.000000e300 N"), "{text}");
        assert!(
            text.len() < 200,
            "a huge number is printed in scientific format: {text}"
        );
    }

    #[test]
    fn an_estimate_is_checked_only_when_valid_and_its_status_code_always() {
        let lim = limits();
        let mut e = Est::valid(0, Default::default(), 0);
        assert_eq!(e.check(&lim), Ok(()));
        e.body.estimate.eta[0] = f64::NAN;
        assert_eq!(e.check(&lim).unwrap_err().field(), "estimate.eta[0] (η̂ north)");
        e.body.estimate.eta[0] = 0.0;
        e.body.estimate.xi[4] = 1e300;
        assert_eq!(e.check(&lim).unwrap_err().field(), "estimate.xi[4]");
        e.body.status = EstStatus::Diverged;
        assert_eq!(e.check(&lim), Ok(()));
        // SAFETY (test): writes the code 7 the way an outside process's bytes would carry it.
        unsafe { std::ptr::addr_of_mut!(e.body.status).cast::<u32>().write(7) };
        assert!(matches!(e.check(&lim), Err(PayloadIssue::BadCode { code: 7, .. })));
    }

    #[test]
    fn a_command_beyond_the_thrusters_is_refused() {
        let lim = limits();
        let mut c = Ctl::new(0, Default::default());
        c.body.command.tau = dp_model::Vec3::new(1e5, -1e5, 1e7);
        c.body.demands = [2e5; MAX_UNITS];
        assert_eq!(c.check(&lim), Ok(()));
        c.body.demands[2] = 1e300;
        assert_eq!(c.check(&lim).unwrap_err().field(), "demands[2]");
        c.body.demands[2] = 0.0;
        c.body.command.tau[0] = f64::NEG_INFINITY;
        assert!(matches!(c.check(&lim), Err(PayloadIssue::NotFinite { .. })));
    }

    #[test]
    fn a_refusal_names_the_sender_the_channel_the_field_and_the_tick() {
        let mut m = meas();
        m.body.tension = f64::NAN;
        let r = Refused::new("Meas", 42, Channel::Meas, m.check(&limits()).unwrap_err());
        assert_eq!(
            r.to_string(),
            "refused Meas of tick 42 on dp/measurement from the sensors role: tension is NaN, not a finite number"
        );
    }
}
