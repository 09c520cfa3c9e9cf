//! Crane wires moored to the platform and the hydraulic winch (paper §II-C, eqs. 7–10).
//!
//! Geometry: the tip r_ct is fixed in body axes; the wire runs from the tip (earth position
//! p + R_nb(φ, θ, ψ) r_ct) to a fixed attachment point on the platform, directly below the tip
//! when the vessel is at its nominal position (the DP set-point with zero heave, roll, pitch).
//! Wire force (eq. 7): F = k_w (l − l_ini) + D d(l − l_ini)/dt, never negative, zero when slack.
//! Winch: motor torque T = η_hyd Q Δp / 2π (eq. 8), line force T / r (eq. 9), displacement Q from
//! a PI on the torque error δT = r F_demand − r F (eq. 10); the drum has inertia, so l_ini is a
//! state: J ω̇ = T − r F − b ω, l̇_ini = −r ω (ω > 0 hauls in). With no demand and a slack wire
//! the winch holds its brake: no motor torque, and the integral bleeds off.

use crate::math::{Attitude, Mat3, Vec3, Vec6, rot_nb, skew};
use dp_config::scenario::CraneLoad;
use dp_config::vessel::Crane;

/// Tension demand: 0 → max over `up`, hold, max → 0 over `down` (s), linear ramps.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoadProfile {
    /// Maximum hoist force (N).
    pub max_force: f64,
    pub up: [f64; 2],
    pub down: [f64; 2],
}

impl LoadProfile {
    pub fn new(cfg: &CraneLoad, g: f64) -> Self {
        Self {
            max_force: if cfg.enabled { cfg.max_load_t * 1000.0 * g } else { 0.0 },
            up: cfg.ramp_up_s,
            down: cfg.ramp_down_s,
        }
    }

    /// Demanded hoist force (N) at time t (s).
    pub fn demand(&self, t: f64) -> f64 {
        let [a, b] = self.up;
        let [c, d] = self.down;
        let frac = if t <= a {
            0.0
        } else if t < b {
            (t - a) / (b - a)
        } else if t <= c {
            1.0
        } else if t < d {
            1.0 - (t - c) / (d - c)
        } else {
            0.0
        };
        self.max_force * frac
    }
}

/// The wire's state at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WireState {
    /// Geometric length l, tip to attachment (m).
    pub length: f64,
    /// dl/dt (m/s).
    pub length_rate: f64,
    /// Tension F (N), ≥ 0.
    pub tension: f64,
    /// Crane load on the vessel in body axes about the body origin (N, N m): what enters the
    /// equations of motion.
    pub load: Vec6,
    /// Horizontal crane load in the level frame that DP works in (axes rotated by ψ only, so
    /// roll and pitch do not tilt it): surge force, sway force (N) and the moment about the
    /// vertical through the body origin (N m).
    pub horizontal: Vec3,
    /// Tip position in the earth frame (m).
    pub tip_ned: Vec3,
}

/// Crane, wire and winch parameters.
#[derive(Debug, Clone)]
pub struct CraneModel {
    /// Tip position in body axes r_ct (m).
    pub tip_body: Vec3,
    /// Attachment point on the platform in the earth frame (m).
    pub attach_ned: Vec3,
    pub wire_stiffness: f64,
    pub wire_damping: f64,
    /// Initial wire length l0 (m).
    pub initial_length: f64,
    pub drum_radius: f64,
    pub drum_inertia: f64,
    pub drum_friction: f64,
    /// Motor torque per unit of Q: η_hyd Δp q_unit / 2π (N m).
    pub motor_gain: f64,
    pub kp: f64,
    pub ki: f64,
    /// Drum speed of the slack take-up, v_take / r (rad/s, hauling in).
    pub take_up_omega: f64,
    /// The tip moves with the pitch (R_nb r_ct); `false`: not (R_nb(φ, 0, ψ) r_ct).
    pub tip_moves_with_pitch: bool,
    pub profile: LoadProfile,
}

/// Number of winch states: l_ini (m), drum speed ω (rad/s), ∫δT dt (N m s).
pub const WINCH_STATES: usize = 3;

/// Time constant with which the torque integral bleeds off while the winch is braked or takes
/// up slack (s).
const BRAKE_TIME_CONSTANT_S: f64 = 1.0;
/// Time constant of the drum's speed loop while it takes up slack (s): an assumption, short
/// against the take-up itself.
const TAKE_UP_TIME_CONSTANT_S: f64 = 0.5;

impl CraneModel {
    /// The crane of `vessel` with the wire attached below the tip at the nominal position
    /// `nominal` = (north, east, heading) (m, m, rad).
    pub fn new(vessel: &Crane, tip_body: [f64; 3], load: &CraneLoad, g: f64, nominal: [f64; 3]) -> Self {
        let tip = Vec3::from(tip_body);
        let tip0 = Vec3::new(nominal[0], nominal[1], 0.0) + rot_nb(0.0, 0.0, nominal[2]) * tip;
        let w = &vessel.winch;
        Self {
            tip_body: tip,
            attach_ned: tip0 + Vec3::new(0.0, 0.0, vessel.wire_length_m),
            wire_stiffness: vessel.wire_stiffness_n_per_m,
            wire_damping: vessel.wire_damping_n_s_per_m,
            initial_length: vessel.wire_length_m,
            drum_radius: w.drum_radius_m,
            drum_inertia: w.drum_inertia_kg_m2,
            drum_friction: w.drum_friction_n_m_s,
            motor_gain: w.efficiency * w.pressure_pa * w.displacement_unit_m3 / std::f64::consts::TAU,
            kp: w.kp,
            ki: w.ki,
            take_up_omega: w.take_up_speed_m_s / w.drum_radius_m,
            tip_moves_with_pitch: load.tip_moves_with_pitch,
            profile: LoadProfile::new(load, g),
        }
    }

    /// Initial winch state: l_ini = l0, drum at rest, integrator empty.
    pub fn initial_state(&self) -> [f64; WINCH_STATES] {
        [self.initial_length, 0.0, 0.0]
    }

    /// Wire geometry and force for vessel pose η, velocity ν and unstretched length l_ini with
    /// rate l̇_ini.
    pub fn wire(&self, eta: &Vec6, nu: &Vec6, l_ini: f64, l_ini_rate: f64) -> WireState {
        let att = Attitude::of(eta);
        self.wire_with(eta, nu, l_ini, l_ini_rate, &att, &att.rot_nb())
    }

    /// [`CraneModel::wire`] with the pose's attitude and R_nb at hand (the same bits).
    #[inline]
    pub fn wire_with(&self, eta: &Vec6, nu: &Vec6, l_ini: f64, l_ini_rate: f64, att: &Attitude, r: &Mat3) -> WireState {
        let r = *r;
        // The wire's upper end: the tip as the hull carries it, or (the experiment's reading)
        // as a hull without its pitch would.
        let r_tip = if self.tip_moves_with_pitch {
            r
        } else {
            crate::math::rot_nb(eta[3], 0.0, eta[5])
        };
        let tip_ned = Vec3::new(eta[0], eta[1], eta[2]) + r_tip * self.tip_body;
        let d = self.attach_ned - tip_ned;
        let length = d.norm();
        let e = d / length;
        let omega = Vec3::new(nu[3], nu[4], nu[5]);
        let v_tip = r * (Vec3::new(nu[0], nu[1], nu[2]) + omega.cross(&self.tip_body));
        let length_rate = -e.dot(&v_tip);
        let stretch = length - l_ini;
        let tension = if stretch <= 0.0 {
            0.0
        } else {
            (self.wire_stiffness * stretch + self.wire_damping * (length_rate - l_ini_rate)).max(0.0)
        };
        let f_ned = e * tension;
        let f_body = r.transpose() * f_ned;
        let m_body = skew(&self.tip_body) * f_body;
        let (s, c) = att.psi;
        let arm = tip_ned - Vec3::new(eta[0], eta[1], eta[2]);
        WireState {
            length,
            length_rate,
            tension,
            load: Vec6::new(f_body.x, f_body.y, f_body.z, m_body.x, m_body.y, m_body.z),
            horizontal: Vec3::new(
                c * f_ned.x + s * f_ned.y,
                -s * f_ned.x + c * f_ned.y,
                arm.x * f_ned.y - arm.y * f_ned.x,
            ),
            tip_ned,
        }
    }

    /// Winch derivative for state `x` = [l_ini, ω, ∫δT] at time t: returns the wire state and
    /// writes ẋ into `dx`.
    pub fn derivative(&self, t: f64, eta: &Vec6, nu: &Vec6, x: &[f64], dx: &mut [f64]) -> WireState {
        let att = Attitude::of(eta);
        self.derivative_with(t, eta, nu, x, dx, &att, &att.rot_nb())
    }

    /// [`CraneModel::derivative`] with the pose's attitude and R_nb at hand (the same bits).
    #[inline]
    pub fn derivative_with(
        &self,
        t: f64,
        eta: &Vec6,
        nu: &Vec6,
        x: &[f64],
        dx: &mut [f64],
        att: &Attitude,
        r: &Mat3,
    ) -> WireState {
        let (l_ini, omega, integ) = (x[0], x[1], x[2]);
        let l_ini_rate = -self.drum_radius * omega;
        let wire = self.wire_with(eta, nu, l_ini, l_ini_rate, att, r);
        let demand = self.profile.demand(t);
        dx[0] = l_ini_rate;
        if wire.tension <= 0.0 {
            // A slack wire. With nothing to hold the winch is braked (no motor torque); with a
            // demand it takes up the slack at the creep speed under speed control. Either way
            // the torque integral bleeds off: a slack wire gives the PI no tension to act on,
            // and an integral wound up while slack would snatch the wire taut.
            dx[1] = if demand <= 0.0 {
                -self.drum_friction * omega / self.drum_inertia
            } else {
                (self.take_up_omega - omega) / TAKE_UP_TIME_CONSTANT_S
            };
            dx[2] = -integ / BRAKE_TIME_CONSTANT_S;
            return wire;
        }
        let torque_error = self.drum_radius * (demand - wire.tension);
        let q = self.kp * torque_error + self.ki * integ;
        let motor = self.motor_gain * q;
        dx[1] = (motor - self.drum_radius * wire.tension - self.drum_friction * omega) / self.drum_inertia;
        dx[2] = torque_error;
        wire
    }

    /// Horizontal distance from the body origin to the tip, R_ct (m).
    pub fn tip_radius(&self) -> f64 {
        (self.tip_body.x.powi(2) + self.tip_body.y.powi(2)).sqrt()
    }
}

/// Rotation helper exposed for the observer's tip correction: R_nb(φ, θ, ψ) r − R_z(ψ) r.
pub fn tip_shift(r: &Vec3, phi: f64, theta: f64, psi: f64) -> Vec3 {
    let full: Mat3 = rot_nb(phi, theta, psi);
    let yaw: Mat3 = rot_nb(0.0, 0.0, psi);
    (full - yaw) * r
}

#[cfg(test)]
mod tests {
    use super::*;

    fn crane(load_t: f64) -> CraneModel {
        let vessel = Crane {
            base_m: [-75.0, 0.0, -10.0],
            slew_rad: 0.0,
            elevation_rad: std::f64::consts::FRAC_PI_3,
            boom_m: 80.0,
            wire_length_m: 70.0,
            wire_stiffness_n_per_m: 5e7,
            wire_damping_n_s_per_m: 0.0,
            rated_load_t: 1200.0,
            winch: dp_config::vessel::Winch {
                drum_radius_m: 0.75,
                drum_inertia_kg_m2: 5e4,
                drum_friction_n_m_s: 8e5,
                efficiency: 0.8,
                pressure_pa: 2e7,
                displacement_unit_m3: 1e-7,
                kp: 3.927,
                ki: 0.393,
                take_up_speed_m_s: 0.02,
            },
        };
        let load = CraneLoad {
            enabled: true,
            max_load_t: load_t,
            ramp_up_s: [50.0, 800.0],
            ramp_down_s: [1000.0, 1750.0],
            tip_moves_with_pitch: true,
        };
        CraneModel::new(&vessel, [-115.0, 0.0, -79.282032302755], &load, 9.81, [0.0; 3])
    }

    #[test]
    fn a_pitched_tip_tilts_the_wire_unless_the_reading_drops_the_pitch() {
        // Bow up 0.011 rad at the set-point: the rigid crane's tip moves h_tip sin θ ≈ 0.87 m
        // aft and the wire pulls the hull forward-and-down by F × 0.87 m / l; without the
        // pitch the tip stays above the attachment and the wire pulls straight down.
        let mut c = crane(500.0);
        let f = 500.0e3 * 9.81;
        let eta = Vec6::new(0.0, 0.0, 0.0, 0.0, 0.011, 0.0);
        // The winch has hauled in what the stern's sinking (115 m × θ) slackened.
        let l_ini = c.wire(&eta, &Vec6::zeros(), 70.0, 0.0).length - f / c.wire_stiffness;
        let w = c.wire(&eta, &Vec6::zeros(), l_ini, 0.0);
        assert!(w.tension > 0.9 * f, "{}", w.tension);
        let shift = 79.282032302755 * 0.011f64.sin() - 115.0 * (1.0 - 0.011f64.cos());
        assert!((w.tip_ned.x - (-115.0 - shift)).abs() < 1e-9, "{}", w.tip_ned.x);
        assert!(
            (w.horizontal[0] - w.tension * shift / w.length).abs() < 1e-6 * w.tension,
            "{:?} {} {}",
            w.horizontal,
            w.tension,
            w.length
        );
        c.tip_moves_with_pitch = false;
        let w = c.wire(&eta, &Vec6::zeros(), 70.0 - f / c.wire_stiffness, 0.0);
        assert!(w.tension > 0.9 * f, "{}", w.tension);
        assert_eq!(w.tip_ned.x, -115.0);
        assert!(w.horizontal[0].abs() < 1e-9 * w.tension, "{}", w.horizontal[0]);
    }

    #[test]
    fn paper_gains_give_unit_loop_gain() {
        // K_hp · η Δp q_unit / 2π = 1: the reading of eq. 10's units in docs/model.md.
        let c = crane(500.0);
        assert!((c.kp * c.motor_gain - 1.0).abs() < 1e-3, "{}", c.kp * c.motor_gain);
    }

    #[test]
    fn pendulum_stiffness_is_tension_over_length() {
        // Fixed tension F at l = 70 m: a small horizontal offset Δ gives F Δ / l (test 3).
        let c = crane(500.0);
        let f = 500.0e3 * 9.81;
        let l_ini = 70.0 - f / c.wire_stiffness;
        for (dx, dy) in [(0.05, 0.0), (0.0, -0.05), (0.03, 0.04)] {
            let eta = Vec6::new(dx, dy, 0.0, 0.0, 0.0, 0.0);
            let w = c.wire(&eta, &Vec6::zeros(), l_ini, 0.0);
            let horiz = (w.horizontal[0].powi(2) + w.horizontal[1].powi(2)).sqrt();
            let delta: f64 = (dx * dx + dy * dy).sqrt();
            let expect = w.tension * delta / w.length;
            assert!((horiz - expect).abs() < 0.02 * expect, "{horiz} vs {expect}");
            // Restoring: the force points back towards the nominal position.
            assert!(w.horizontal[0] * dx <= 0.0 && w.horizontal[1] * dy <= 0.0);
            let k0 = horiz / delta;
            assert!((k0 - 7.0e4).abs() < 0.02 * 7.0e4, "k0 {k0}");
        }
    }

    #[test]
    fn slack_wire_pulls_nothing() {
        let c = crane(500.0);
        let w = c.wire(&Vec6::zeros(), &Vec6::new(0.0, 0.0, -1.0, 0.0, 0.0, 0.0), 70.1, -5.0);
        assert_eq!(w.tension, 0.0);
        assert_eq!(w.load, Vec6::zeros());
    }

    #[test]
    fn vertical_load_pitches_the_bow_up() {
        // A taut wire below an aft tip pulls the stern down: positive pitch moment (bow up).
        let c = crane(500.0);
        let w = c.wire(&Vec6::zeros(), &Vec6::zeros(), 69.9, 0.0);
        assert!(w.load[2] > 0.0 && w.load[4] > 0.0, "{:?}", w.load);
        assert!((w.load[4] - 115.0 * w.load[2]).abs() < 1e-6 * w.load[4]);
    }

    #[test]
    fn profile_ramps_and_holds() {
        let p = crane(500.0).profile;
        assert_eq!(p.demand(0.0), 0.0);
        assert!((p.demand(425.0) - 0.5 * p.max_force).abs() < 1e-6);
        assert_eq!(p.demand(900.0), p.max_force);
        assert!((p.demand(1375.0) - 0.5 * p.max_force).abs() < 1e-6);
        assert_eq!(p.demand(1800.0), 0.0);
    }
}
