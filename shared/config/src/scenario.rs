//! The scenario file (`config/scenarios/*.toml`): environment, crane load profile, sensors,
//! controller and observer set-up, run length, rates and seed.
//!
//! Direction convention for every environment input: `from_deg` is the compass direction
//! (NED, clockwise from north) the wind, the waves or the current come **from**. The model turns
//! it into the MSS wave heading (direction of travel) in one place (`dp_model::env`).

use crate::load::{Issues, Validate};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Short name used in reports and run names.
    pub name: String,
    #[serde(default)]
    pub description: String,
    /// Seed of every random stream of the run (one stream per process role).
    pub seed: u64,
    /// Simulated run length (s).
    pub duration_s: f64,
    /// Vessel file, relative to this scenario file.
    #[serde(default = "default_vessel")]
    pub vessel: PathBuf,
    /// Observer gain file, relative to this scenario file.
    #[serde(default = "default_gains")]
    pub gains: PathBuf,
    #[serde(default)]
    pub rates: Rates,
    #[serde(default)]
    pub environment: Environment,
    pub crane: CraneLoad,
    #[serde(default)]
    pub sensors: Sensors,
    #[serde(default)]
    pub controller: Controller,
    #[serde(default)]
    pub observer: ObserverSetup,
    #[serde(default)]
    pub ballast: BallastSwitch,
    #[serde(default)]
    pub plant: PlantSetup,
    /// An actuator lost during the run (`[failure]`); none by default.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub failure: Option<ActuatorFailure>,
}

/// A thruster or propeller that trips at a chosen time (`[failure]`, docs/capability.md): from
/// `at_s` on it delivers no thrust (a drive trip: the unit's thrust is lost at once, the
/// propeller stops). The DP's allocation learns of it `detection_delay_s` later and from then
/// on shares the command among the remaining units; until then the lost unit's share is simply
/// missing.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ActuatorFailure {
    /// The unit's `name` in the vessel file's `[[propulsion.thrusters]]`.
    pub unit: String,
    /// Simulated time of the trip (s).
    pub at_s: f64,
    /// Time from the trip to the re-allocation without the unit (s); 0: immediate.
    #[serde(default)]
    pub detection_delay_s: f64,
}

/// Whether the vessel's ballast levelling system runs in this scenario (it needs a `[ballast]`
/// section in the vessel file). Off unless the scenario asks: the paper models no ballast
/// ("The ballasting system on board is not modeled, thus the vessel would have a pitch angle
/// when there's vertical crane load in the crane wires", §II); levelling is beyond the paper.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct BallastSwitch {
    #[serde(default)]
    pub enabled: bool,
}

/// The plant's model choices a scenario may override (`[plant]`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PlantSetup {
    /// Radiation model instead of the vessel file's `hydrodynamics` (`paper_eq1` or
    /// `fluid_memory`).
    #[serde(default)]
    pub hydrodynamics: Option<crate::vessel::Hydrodynamics>,
    /// Drop the data's heave–pitch restoring coupling (C35 = C53 = 0): an experiment of
    /// docs/reproduction.md "Calm water", not a reading of the paper (its eq. 1 takes G from
    /// the data).
    #[serde(default)]
    pub drop_heave_pitch_coupling: bool,
}

fn default_vessel() -> PathBuf {
    PathBuf::from("../vessels/s175.toml")
}
fn default_gains() -> PathBuf {
    PathBuf::from("../gains/default.toml")
}

/// Step rates. Sensors, observer and controller all run at `control_hz`; the plant sub-steps at
/// `plant_hz`, which must be an integer multiple of `control_hz`.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Rates {
    #[serde(default = "default_plant_hz")]
    pub plant_hz: f64,
    #[serde(default = "default_control_hz")]
    pub control_hz: f64,
}

fn default_plant_hz() -> f64 {
    100.0
}
fn default_control_hz() -> f64 {
    10.0
}

impl Default for Rates {
    fn default() -> Self {
        Self {
            plant_hz: default_plant_hz(),
            control_hz: default_control_hz(),
        }
    }
}

impl Rates {
    /// Plant sub-steps per control tick.
    pub fn substeps(&self) -> usize {
        (self.plant_hz / self.control_hz).round() as usize
    }
    pub fn plant_dt(&self) -> f64 {
        1.0 / self.plant_hz
    }
    pub fn control_dt(&self) -> f64 {
        1.0 / self.control_hz
    }
}

#[derive(Debug, Clone, Default, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Environment {
    pub waves: Option<Waves>,
    pub wind: Option<Wind>,
    pub current: Option<Current>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Spectrum {
    Jonswap,
}

/// Long-crested irregular waves.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Waves {
    #[serde(default = "default_spectrum")]
    pub spectrum: Spectrum,
    /// Significant wave height Hs (m).
    pub hs_m: f64,
    /// Peak frequency ω_p (rad/s).
    pub omega_p_rad_s: f64,
    /// JONSWAP peak enhancement γ (-).
    #[serde(default = "default_gamma")]
    pub gamma: f64,
    /// Direction the waves come from (deg, compass).
    pub from_deg: f64,
    /// Number of harmonic components (one random frequency in each of as many equal intervals).
    #[serde(default = "default_components")]
    pub components: usize,
    /// Lower and upper frequency of the realisation (rad/s).
    #[serde(default = "default_omega_range")]
    pub omega_range_rad_s: [f64; 2],
    /// Apply the first-order (wave-frequency) force RAOs.
    #[serde(default = "yes")]
    pub first_order: bool,
    /// Apply the second-order mean drift.
    #[serde(default = "yes")]
    pub drift: bool,
}

fn default_spectrum() -> Spectrum {
    Spectrum::Jonswap
}
fn default_gamma() -> f64 {
    3.3
}
fn default_components() -> usize {
    120
}
fn default_omega_range() -> [f64; 2] {
    [0.25, 3.0]
}
fn yes() -> bool {
    true
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum GustSpectrum {
    None,
    Harris,
    Norsok,
}

/// Mean wind with slowly varying (first-order Gauss–Markov) speed and direction, plus gusts.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Wind {
    /// Mean speed at 10 m (m/s).
    pub mean_speed_m_s: f64,
    /// Mean direction the wind comes from (deg, compass).
    pub from_deg: f64,
    /// Stationary standard deviation of the slowly varying speed (m/s).
    #[serde(default = "default_speed_sigma")]
    pub speed_sigma_m_s: f64,
    /// Time constant of the slowly varying speed (s).
    #[serde(default = "default_gm_tc")]
    pub speed_time_constant_s: f64,
    /// Stationary standard deviation of the slowly varying direction (deg).
    #[serde(default = "default_dir_sigma")]
    pub direction_sigma_deg: f64,
    /// Time constant of the slowly varying direction (s).
    #[serde(default = "default_gm_tc")]
    pub direction_time_constant_s: f64,
    /// Gust spectrum (0.0001–0.1 Hz).
    #[serde(default = "default_gusts")]
    pub gusts: GustSpectrum,
    /// Harmonic components of the gust realisation.
    #[serde(default = "default_gust_components")]
    pub gust_components: usize,
}

fn default_speed_sigma() -> f64 {
    0.1
}
fn default_gm_tc() -> f64 {
    300.0
}
fn default_dir_sigma() -> f64 {
    3.0
}
fn default_gusts() -> GustSpectrum {
    GustSpectrum::Harris
}
fn default_gust_components() -> usize {
    60
}

/// Uniform current, constant in the earth frame.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Current {
    /// Speed (m/s).
    pub speed_m_s: f64,
    /// Direction the current comes from (deg, compass); it flows towards `from_deg + 180`.
    pub from_deg: f64,
}

/// Crane hoist tension demand: 0 → max over `ramp_up_s`, hold, max → 0 over `ramp_down_s`.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct CraneLoad {
    /// Wires attached to the platform (false: no crane load at all).
    pub enabled: bool,
    /// Maximum hoist load (tonnes; force = t · 1000 · g).
    pub max_load_t: f64,
    #[serde(default = "default_ramp_up")]
    pub ramp_up_s: [f64; 2],
    #[serde(default = "default_ramp_down")]
    pub ramp_down_s: [f64; 2],
    /// Whether the wire's upper end, the crane tip, moves with the vessel's pitch
    /// (R_nb(φ, θ, ψ) r_ct, the default: a rigid crane on a pitching hull) or not
    /// (R_nb(φ, 0, ψ) r_ct: a wire that does not see the pitch, the reading of the paper's
    /// "the pitch angle … can be neglected"; an experiment of docs/reproduction.md "Calm
    /// water", not a physical option).
    #[serde(default = "yes")]
    pub tip_moves_with_pitch: bool,
}

fn default_ramp_up() -> [f64; 2] {
    [50.0, 800.0]
}
fn default_ramp_down() -> [f64; 2] {
    [1000.0, 1750.0]
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum NoiseShape {
    /// Uniform in ±fraction·value (the paper's "maximum noise" of a fraction of the value).
    Uniform,
    /// Gaussian with σ = fraction·value.
    Gaussian,
}

/// Measurement noise (eqs. 25–26).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Sensors {
    /// Standard deviation of the position fix noise: north (m), east (m), heading (rad).
    #[serde(default = "default_pos_sigma")]
    pub position_sigma: [f64; 3],
    /// Standard deviation of the roll and pitch measurement of the motion reference unit (rad).
    #[serde(default = "default_att_sigma")]
    pub attitude_sigma_rad: [f64; 2],
    /// Tension noise as a fraction of the true tension (0.0004 = 0.04 %).
    #[serde(default = "default_tension_fraction")]
    pub tension_noise_fraction: f64,
    #[serde(default = "default_noise_shape")]
    pub tension_noise: NoiseShape,
    /// Standard deviation of the wind sensor's speed (m/s) and direction (rad) noise
    /// (assumptions: an ultrasonic anemometer's ±0.1 m/s and ±2°; the paper gives none).
    #[serde(default = "default_wind_sigma")]
    pub wind_sigma: [f64; 2],
    /// Where the position reference (the GNSS antenna) sits on the vessel: body axes from the
    /// body origin (m; x forward, y starboard, z down). The default, the origin itself, is the
    /// paper's reading (its position is the origin's); a raised antenna (z < 0) moves with roll
    /// and pitch, `(R_nb(φ, θ, ψ) r_a)` north and east, as a real one does (docs/model.md).
    #[serde(default)]
    pub antenna_body_m: [f64; 3],
}

fn default_pos_sigma() -> [f64; 3] {
    [0.02, 0.02, 0.001]
}
fn default_att_sigma() -> [f64; 2] {
    [2.0e-4, 2.0e-4]
}
fn default_tension_fraction() -> f64 {
    0.0004
}
fn default_noise_shape() -> NoiseShape {
    NoiseShape::Uniform
}
fn default_wind_sigma() -> [f64; 2] {
    [0.1, 2.0 * std::f64::consts::PI / 180.0]
}

impl Default for Sensors {
    fn default() -> Self {
        Self {
            position_sigma: default_pos_sigma(),
            attitude_sigma_rad: default_att_sigma(),
            tension_noise_fraction: default_tension_fraction(),
            tension_noise: default_noise_shape(),
            wind_sigma: default_wind_sigma(),
            antenna_body_m: [0.0; 3],
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Feedback {
    /// PID on the observer's low-frequency estimate (the paper's set-up).
    Estimate,
    /// PID on the true position and velocity (for testing the plant without the observer).
    Truth,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum FeedforwardMode {
    /// The whole crane-load estimate −τ̂_crane = −k̂ Δ, wire stiffness included (the form fed forward):
    /// it cancels the restoring stiffness of the wires, so its lag acts as positive feedback.
    Full,
    /// Only the load at the set-point, −k̂ q c (the tip shifted by roll and pitch): a pure
    /// disturbance estimate that does not depend on the vessel's position.
    Setpoint,
}

/// Crane-force feedforward: τ_ctl −= gain · lowpass(crane load estimate).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Feedforward {
    pub enabled: bool,
    #[serde(default = "default_ff_mode")]
    pub mode: FeedforwardMode,
    /// Gain per DOF (surge, sway, yaw), 0–2. The default forwards surge only: in sway and yaw
    /// the crane load is mostly the wires' stiffness (docs/feedforward.md).
    #[serde(default = "default_ff_gain")]
    pub gain: [f64; 3],
    /// First-order low-pass time constant on the estimate (s); 0 disables the filter.
    #[serde(default = "default_ff_tc")]
    pub lowpass_time_constant_s: f64,
}

fn one() -> f64 {
    1.0
}
fn default_ff_gain() -> [f64; 3] {
    [1.0, 0.0, 0.0]
}
fn default_ff_mode() -> FeedforwardMode {
    FeedforwardMode::Setpoint
}
fn default_ff_tc() -> f64 {
    5.0
}

impl Default for Feedforward {
    fn default() -> Self {
        Self {
            enabled: false,
            mode: default_ff_mode(),
            gain: default_ff_gain(),
            lowpass_time_constant_s: default_ff_tc(),
        }
    }
}

/// DP PID (eqs. 19, 54–56) and its set-point.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Controller {
    pub enabled: bool,
    #[serde(default = "default_feedback")]
    pub feedback: Feedback,
    /// Set-point η_ref: north (m), east (m), heading (rad).
    #[serde(default)]
    pub setpoint: [f64; 3],
    /// Proportional gains (N/m, N/m, N m/rad), eq. 54.
    #[serde(default = "default_kp")]
    pub kp: [f64; 3],
    /// Integral gains (N/(m s), N/(m s), N m/(rad s)), eq. 55.
    #[serde(default = "default_ki")]
    pub ki: [f64; 3],
    /// Derivative gains (N s/m, N s/m, N m s/rad), eq. 56.
    #[serde(default = "default_kd")]
    pub kd: [f64; 3],
    /// Anti-windup: the integral term's magnitude is limited to this (N, N, N m).
    #[serde(default = "default_int_limit")]
    pub integral_limit: [f64; 3],
    /// Start the integrator at the force that holds the vessel against the initial mean
    /// environment (a DP system already in steady state when the lift starts).
    #[serde(default)]
    pub initialise_integrator: bool,
    #[serde(default)]
    pub feedforward: Feedforward,
}

fn default_feedback() -> Feedback {
    Feedback::Estimate
}
fn default_kp() -> [f64; 3] {
    [7.0e3, 2.0e5, 2.5e7]
}
fn default_ki() -> [f64; 3] {
    [20.0, 200.0, 2.0e4]
}
fn default_kd() -> [f64; 3] {
    [500.0, 500.0, 0.0]
}
fn default_int_limit() -> [f64; 3] {
    [3.0e5, 4.5e5, 2.0e7]
}

impl Default for Controller {
    fn default() -> Self {
        Self {
            enabled: true,
            feedback: default_feedback(),
            setpoint: [0.0; 3],
            kp: default_kp(),
            ki: default_ki(),
            kd: default_kd(),
            integral_limit: default_int_limit(),
            initialise_integrator: false,
            feedforward: Feedforward::default(),
        }
    }
}

/// Observer set-up beyond its gains: model uncertainty and initialisation.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ObserverSetup {
    pub enabled: bool,
    /// The observer's M is this fraction of the plant's (uncertainty scenario: 0.5).
    #[serde(default = "one")]
    pub mass_scale: f64,
    /// The observer's D is this fraction of the plant's (uncertainty scenario: 0.5).
    #[serde(default = "one")]
    pub damping_scale: f64,
    /// Start the bias estimate at the initial mean environmental force (current scenario).
    #[serde(default)]
    pub initialise_bias: bool,
    /// The wind load as a known input of the observer's model (eq. 24), from the wind sensor
    /// and the vessel's wind coefficients; `false` leaves it to the bias, to compare.
    #[serde(default = "yes")]
    pub wind_load: bool,
}

impl Default for ObserverSetup {
    fn default() -> Self {
        Self {
            enabled: true,
            mass_scale: 1.0,
            damping_scale: 1.0,
            initialise_bias: false,
            wind_load: true,
        }
    }
}

impl Validate for Scenario {
    fn validate(&self, is: &mut Issues) {
        if self.name.trim().is_empty() {
            is.push("name", "must not be empty");
        }
        is.range("duration_s", self.duration_s, 0.1, 1.0e6, "0.1 to 1e6 s");
        let r = &self.rates;
        is.range("rates.plant_hz", r.plant_hz, 1.0, 10_000.0, "1 to 10000 Hz");
        is.range("rates.control_hz", r.control_hz, 0.1, 1000.0, "0.1 to 1000 Hz");
        if r.plant_hz.is_finite() && r.control_hz.is_finite() && r.control_hz > 0.0 {
            let ratio = r.plant_hz / r.control_hz;
            if ratio < 1.0 || (ratio - ratio.round()).abs() > 1e-9 {
                is.push(
                    "rates.control_hz",
                    format!(
                        "{} Hz does not divide the plant rate {} Hz; valid: plant_hz / control_hz a whole number >= 1",
                        r.control_hz, r.plant_hz
                    ),
                );
            }
        }
        if let Some(w) = &self.environment.waves {
            let k = "environment.waves";
            is.range(&format!("{k}.hs_m"), w.hs_m, 0.0, 20.0, "0 to 20 m");
            is.range(
                &format!("{k}.omega_p_rad_s"),
                w.omega_p_rad_s,
                0.2,
                3.0,
                "0.2 to 3.0 rad/s (inside the data set's frequency grid)",
            );
            is.range(&format!("{k}.gamma"), w.gamma, 1.0, 10.0, "1 to 10");
            is.finite(&format!("{k}.from_deg"), w.from_deg);
            if !(4..=2000).contains(&w.components) {
                is.push(
                    format!("{k}.components"),
                    format!("{} is out of range; valid: 4 to 2000", w.components),
                );
            }
            let [lo, hi] = w.omega_range_rad_s;
            is.all_finite(&format!("{k}.omega_range_rad_s"), &[lo, hi]);
            if !(lo > 0.0 && hi > lo) {
                is.push(
                    format!("{k}.omega_range_rad_s"),
                    format!("[{lo}, {hi}] must satisfy 0 < low < high (rad/s)"),
                );
            }
        }
        if let Some(w) = &self.environment.wind {
            let k = "environment.wind";
            is.range(
                &format!("{k}.mean_speed_m_s"),
                w.mean_speed_m_s,
                0.0,
                60.0,
                "0 to 60 m/s",
            );
            is.finite(&format!("{k}.from_deg"), w.from_deg);
            is.non_negative(&format!("{k}.speed_sigma_m_s"), w.speed_sigma_m_s, ">= 0 m/s");
            is.positive(&format!("{k}.speed_time_constant_s"), w.speed_time_constant_s, "> 0 s");
            is.range(
                &format!("{k}.direction_sigma_deg"),
                w.direction_sigma_deg,
                0.0,
                90.0,
                "0 to 90 deg",
            );
            is.positive(
                &format!("{k}.direction_time_constant_s"),
                w.direction_time_constant_s,
                "> 0 s",
            );
            if w.gusts != GustSpectrum::None && !(1..=1000).contains(&w.gust_components) {
                is.push(
                    format!("{k}.gust_components"),
                    format!("{} is out of range; valid: 1 to 1000", w.gust_components),
                );
            }
        }
        if let Some(c) = &self.environment.current {
            is.range("environment.current.speed_m_s", c.speed_m_s, 0.0, 5.0, "0 to 5 m/s");
            is.finite("environment.current.from_deg", c.from_deg);
        }
        let c = &self.crane;
        is.non_negative(
            "crane.max_load_t",
            c.max_load_t,
            ">= 0 t (and within the crane's rating)",
        );
        is.all_finite("crane.ramp_up_s", &c.ramp_up_s);
        is.all_finite("crane.ramp_down_s", &c.ramp_down_s);
        let [a, b] = c.ramp_up_s;
        let [d, e] = c.ramp_down_s;
        if !(0.0 <= a && a < b && b <= d && d < e) {
            is.push(
                "crane.ramp_up_s",
                format!("the profile [{a}, {b}] then [{d}, {e}] is not in order; valid: 0 <= up start < up end <= down start < down end (s)"),
            );
        }
        let s = &self.sensors;
        for (i, v) in s.position_sigma.iter().enumerate() {
            is.non_negative(&format!("sensors.position_sigma[{i}]"), *v, ">= 0 (m, m, rad)");
        }
        for (i, v) in s.attitude_sigma_rad.iter().enumerate() {
            is.non_negative(&format!("sensors.attitude_sigma_rad[{i}]"), *v, ">= 0 rad");
        }
        is.non_negative("sensors.wind_sigma[0]", s.wind_sigma[0], ">= 0 m/s");
        is.range("sensors.wind_sigma[1]", s.wind_sigma[1], 0.0, 0.5, "0 to 0.5 rad");
        for (i, v) in s.antenna_body_m.iter().enumerate() {
            is.range(
                &format!("sensors.antenna_body_m[{i}]"),
                *v,
                -200.0,
                200.0,
                "-200 to 200 m (on the vessel)",
            );
        }
        is.range(
            "sensors.tension_noise_fraction",
            s.tension_noise_fraction,
            0.0,
            0.5,
            "0 to 0.5 (fraction of the tension)",
        );
        let k = &self.controller;
        for (name, v) in [
            ("kp", k.kp),
            ("ki", k.ki),
            ("kd", k.kd),
            ("integral_limit", k.integral_limit),
        ] {
            for (i, x) in v.iter().enumerate() {
                is.non_negative(&format!("controller.{name}[{i}]"), *x, ">= 0");
            }
        }
        is.all_finite("controller.setpoint", &k.setpoint);
        let f = &k.feedforward;
        for (i, g) in f.gain.iter().enumerate() {
            is.range(&format!("controller.feedforward.gain[{i}]"), *g, 0.0, 2.0, "0 to 2");
        }
        is.non_negative(
            "controller.feedforward.lowpass_time_constant_s",
            f.lowpass_time_constant_s,
            ">= 0 s",
        );
        if let Some(f) = &self.failure {
            is.non_negative("failure.at_s", f.at_s, ">= 0 s");
            is.non_negative("failure.detection_delay_s", f.detection_delay_s, ">= 0 s");
        }
        let o = &self.observer;
        is.range("observer.mass_scale", o.mass_scale, 0.05, 20.0, "0.05 to 20");
        is.range("observer.damping_scale", o.damping_scale, 0.05, 20.0, "0.05 to 20");
        if k.enabled && k.feedback == Feedback::Estimate && !o.enabled {
            is.push(
                "controller.feedback",
                "\"estimate\" needs the observer: set observer.enabled = true or feedback = \"truth\"",
            );
        }
        if f.enabled && !o.enabled {
            is.push(
                "controller.feedforward.enabled",
                "feedforward needs the observer's crane-force estimate: enable the observer",
            );
        }
    }
}
