//! Ballast levelling during a lift: water pumped between a fore and an aft tank (trim) and
//! between a port and a starboard tank (heel), as heavy-lift crane vessels do to keep trim and
//! heel near zero while the hook load changes.
//!
//! **Moment.** Moving m_x (kg) from the aft to the fore tank (centres l_x apart) and m_y from
//! the port to the starboard tank (l_y apart) adds a weight couple with no net force (the water
//! stays on board): a bow-down pitch moment −l_x m_x g and a starboard-down roll moment
//! l_y m_y g (body axes, N m). The couple is linearised like the hydrostatic restoring C it
//! works against (Fossen 2021, §4.1): fixed in body axes, without the yaw projection
//! l_x m_x g sin φ that the exact rotation R_nbᵀ (0, 0, g) would give when heeled. The linear
//! C leaves out the same projection for the trimmed buoyancy that the ballast replaces; with it
//! in the ballast alone, the levelled vessel (GM_T = 1.0 m) ran into a roll–yaw oscillation of
//! 0.25 rad at 500 t in calm water (docs/model.md, "ballast levelling").
//!
//! **Command.** Feed-forward cancels the moment of the measured hook load F at the tip r_ct,
//! (y_ct F, −x_ct F): m_ff = (−y_ct F / (g l_y), −x_ct F / (g l_x)). Feedback integrates the
//! inclinometer's low-passed trim θ_f and heel φ_f into a correction that removes them with the
//! time constant τ_fb through the hydrostatic stiffness: ṁ_fb,x = C55 θ_f / (g l_x τ_fb),
//! ṁ_fb,y = −C44 φ_f / (g l_y τ_fb) (kg/s), frozen while the pump is at its capacity
//! (anti-windup). The target m_ff + m_fb is held inside the tank limits; the pump follows it
//! with a first-order response ṁ = (m_target − m) / τ_p, limited to the pump capacity.
//!
//! States (SI, kg and rad): m_x, m_y, θ_f, φ_f, m_fb,x, m_fb,y.

use crate::math::{Vec3, Vec6};
use dp_config::vessel::Ballast;

/// Number of ballast states.
pub const BALLAST_STATES: usize = 6;

/// What the levelling system does at one instant (`#[repr(C)]`: part of the truth payload).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
#[repr(C)]
pub struct BallastOutput {
    /// Water moved forward (trim pair) and to starboard (heel pair) from the start (t).
    pub trim_t: f64,
    pub heel_t: f64,
    /// Pump flow, forward and to starboard positive (t/h).
    pub trim_rate_t_per_h: f64,
    pub heel_rate_t_per_h: f64,
    /// The levelling system's target transfer (t), before the pump's lag and limit.
    pub trim_target_t: f64,
    pub heel_target_t: f64,
}

#[derive(Debug, Clone)]
pub struct BallastModel {
    /// Lever arms l_x, l_y (m).
    lever: [f64; 2],
    /// Tank limits (kg).
    limit: [f64; 2],
    /// Pump capacity (kg/s).
    capacity: [f64; 2],
    pump_tc: f64,
    inclinometer_tc: f64,
    /// Feedback integration rates (kg/s per rad): C55 / (g l_x τ_fb), −C44 / (g l_y τ_fb).
    feedback: [f64; 2],
    /// Crane tip in body axes (m), for the feed-forward.
    tip: Vec3,
    g: f64,
}

impl BallastModel {
    /// The levelling system of `cfg` for a crane tip `tip` (body axes, m), gravity `g` (m/s²)
    /// and hydrostatic roll and pitch stiffness `c44`, `c55` (N m/rad).
    pub fn new(cfg: &Ballast, tip: Vec3, g: f64, c44: f64, c55: f64) -> Self {
        let (lx, ly) = (cfg.trim_lever_m, cfg.heel_lever_m);
        let tfb = cfg.feedback_time_constant_s;
        Self {
            lever: [lx, ly],
            limit: [cfg.trim_limit_t * 1000.0, cfg.heel_limit_t * 1000.0],
            capacity: [cfg.trim_pump_t_per_h / 3.6, cfg.heel_pump_t_per_h / 3.6],
            pump_tc: cfg.pump_time_constant_s,
            inclinometer_tc: cfg.inclinometer_time_constant_s,
            feedback: [c55 / (g * lx * tfb), -c44 / (g * ly * tfb)],
            tip,
            g,
        }
    }

    /// Writes ẋ for ballast states `x` at pose η and measured hook load `tension` (N); returns
    /// the ballast moment (body axes, N m in roll and pitch) and the system's output.
    #[inline]
    pub fn derivative(&self, eta: &Vec6, tension: f64, x: &[f64], dx: &mut [f64]) -> (Vec6, BallastOutput) {
        let (m, filt, fb) = ([x[0], x[1]], [x[2], x[3]], [x[4], x[5]]);
        // Inclinometer: first-order low-pass of pitch θ (trim) and roll φ (heel).
        dx[2] = (eta[4] - filt[0]) / self.inclinometer_tc;
        dx[3] = (eta[3] - filt[1]) / self.inclinometer_tc;
        // Feed-forward: the transfer whose moment cancels the hook load's (y F, −x F).
        let ff = [
            -self.tip.x * tension / (self.g * self.lever[0]),
            -self.tip.y * tension / (self.g * self.lever[1]),
        ];
        let mut rate = [0.0; 2];
        let mut target = [0.0; 2];
        for i in 0..2 {
            target[i] = (ff[i] + fb[i]).clamp(-self.limit[i], self.limit[i]);
            let wanted = (target[i] - m[i]) / self.pump_tc;
            rate[i] = wanted.clamp(-self.capacity[i], self.capacity[i]);
            // Tanks full or empty: nothing more moves that way.
            if (m[i] >= self.limit[i] && rate[i] > 0.0) || (m[i] <= -self.limit[i] && rate[i] < 0.0) {
                rate[i] = 0.0;
            }
            dx[i] = rate[i];
            // Anti-windup: the feedback integrates only while the pump can still follow.
            let saturated = wanted.abs() > self.capacity[i];
            dx[4 + i] = if saturated { 0.0 } else { self.feedback[i] * filt[i] };
        }
        let moment = Vec3::new(self.lever[1] * m[1] * self.g, -self.lever[0] * m[0] * self.g, 0.0);
        let out = BallastOutput {
            trim_t: m[0] / 1000.0,
            heel_t: m[1] / 1000.0,
            trim_rate_t_per_h: rate[0] * 3.6,
            heel_rate_t_per_h: rate[1] * 3.6,
            trim_target_t: target[0] / 1000.0,
            heel_target_t: target[1] / 1000.0,
        };
        (Vec6::new(0.0, 0.0, 0.0, moment.x, moment.y, moment.z), out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg() -> Ballast {
        Ballast {
            trim_lever_m: 120.0,
            heel_lever_m: 20.0,
            trim_limit_t: 1200.0,
            heel_limit_t: 300.0,
            trim_pump_t_per_h: 3000.0,
            heel_pump_t_per_h: 1500.0,
            pump_time_constant_s: 10.0,
            inclinometer_time_constant_s: 20.0,
            feedback_time_constant_s: 100.0,
        }
    }

    #[test]
    fn feed_forward_cancels_the_hook_moment_and_the_pump_limits_the_flow() {
        let b = BallastModel::new(&cfg(), Vec3::new(-115.0, 0.0, -79.28), 9.81, 2.4e8, 5.0e10);
        let f = 500e3 * 9.81;
        // Settled at the feed-forward target: 500 t · 115 m / 120 m = 479.2 t forward.
        let x = [479.1667e3, 0.0, 0.0, 0.0, 0.0, 0.0];
        let mut dx = [0.0; 6];
        let (m, out) = b.derivative(&Vec6::zeros(), f, &x, &mut dx);
        assert!((out.trim_target_t - 479.1667).abs() < 1e-3, "{out:?}");
        // Its moment is the hook load's −x_ct F = +5.64e8 N m with the opposite sign.
        assert!((m[4] + 115.0 * f).abs() < 1e-4 * 115.0 * f, "pitch moment {}", m[4]);
        assert!(m[3].abs() < 1e-6 && dx[0].abs() < 1.0);
        // From empty tanks, the wanted flow (479 t in 10 s) is cut to the 3000 t/h pump.
        let (_, out) = b.derivative(&Vec6::zeros(), f, &[0.0; 6], &mut dx);
        assert!((out.trim_rate_t_per_h - 3000.0).abs() < 1e-9, "{out:?}");
        // A full tank stops the flow that way (1500 t on the hook asks 1438 t > 1200 t).
        let x = [1200e3, 0.0, 0.0, 0.0, 0.0, 0.0];
        let (_, out) = b.derivative(&Vec6::zeros(), 3.0 * f, &x, &mut dx);
        assert_eq!(out.trim_rate_t_per_h, 0.0);
        assert_eq!(out.trim_target_t, 1200.0);
    }

    #[test]
    fn feedback_moves_water_against_the_measured_trim_and_heel() {
        let b = BallastModel::new(&cfg(), Vec3::new(-115.0, 0.0, -79.28), 9.81, 2.4e8, 5.0e10);
        let mut dx = [0.0; 6];
        // Bow up (θ_f > 0) and starboard down (φ_f > 0): water goes forward and to port.
        let x = [0.0, 0.0, 1e-3, 1e-3, 0.0, 0.0];
        b.derivative(&Vec6::zeros(), 0.0, &x, &mut dx);
        assert!(dx[4] > 0.0 && dx[5] < 0.0, "{dx:?}");
        // The rate removes the trim in τ_fb: C55 θ / (g l_x τ_fb) = 5e10 · 1e-3 / (9.81 · 120 · 100).
        assert!((dx[4] - 5.0e7 / (9.81 * 120.0 * 100.0)).abs() < 1e-9);
    }
}
