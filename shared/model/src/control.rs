//! DP controller and thrust allocation (paper §II-E, eqs. 19–20, 53–56).
//!
//! PID (eq. 19 with the sign and rotation reading of docs/model.md, "Readings of the paper"):
//! τ_ctl = −Rᵀ(ψ) (K_p e + K_i ∫e dt + K_d ė), e = η − η_ref (heading error wrapped to
//! [−π, π)), ė = R(ψ) ν, all in the earth frame; τ_ctl in body axes (N, N, N m). The integral is
//! advanced by backward Euler at the control step, and each DOF's integral term is clamped to
//! the configured limit (anti-windup). Allocation (eq. 20): f = B_TA τ_ctl.
//! Optional crane-force feedforward: τ_ctl −= g · LP(τ̂_crane) with a first-order low-pass.

use crate::math::{Mat3, Vec3, rot_z, ssa};
use dp_config::scenario::{Controller as ControllerCfg, FeedforwardMode};

/// The command of one control tick. `#[repr(C)]`: part of the command payload.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
#[repr(C)]
pub struct Command {
    /// Generalised force τ_ctl = [X, Y, N] in body axes (N, N, N m), feedforward included.
    pub tau: Vec3,
    /// The feedforward part of `tau` (N, N, N m).
    pub feedforward: Vec3,
    /// The integral term K_i ∫e (earth frame, N, N, N m), after clamping.
    pub integral: Vec3,
}

/// What the controller issues at one tick: the command and its allocation. `#[repr(C)]`: the
/// body of the command payload (`dp.v2.Command`), sent as it is.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
#[repr(C)]
pub struct Actuation {
    pub command: Command,
    /// Thrust demand per unit (N), B_TA τ_ctl.
    pub demands: [f64; crate::plant::MAX_UNITS],
}

#[derive(Debug, Clone)]
pub struct Pid {
    kp: Mat3,
    ki: Mat3,
    kd: Mat3,
    limit: Vec3,
    setpoint: Vec3,
    integ: Vec3,
    ff_enabled: bool,
    ff_mode: FeedforwardMode,
    ff_gain: Vec3,
    ff_tc: f64,
    ff_state: Vec3,
}

impl Pid {
    pub fn new(cfg: &ControllerCfg) -> Self {
        Self {
            kp: Mat3::from_diagonal(&Vec3::from(cfg.kp)),
            ki: Mat3::from_diagonal(&Vec3::from(cfg.ki)),
            kd: Mat3::from_diagonal(&Vec3::from(cfg.kd)),
            limit: Vec3::from(cfg.integral_limit),
            setpoint: Vec3::from(cfg.setpoint),
            integ: Vec3::zeros(),
            ff_enabled: cfg.feedforward.enabled,
            ff_mode: cfg.feedforward.mode,
            ff_gain: Vec3::from(cfg.feedforward.gain),
            ff_tc: cfg.feedforward.lowpass_time_constant_s,
            ff_state: Vec3::zeros(),
        }
    }

    pub fn setpoint(&self) -> Vec3 {
        self.setpoint
    }

    /// Starts the integral so that the first command holds `tau_env` (body axes) at heading ψ:
    /// −Rᵀ(ψ) K_i z = −τ_env.
    pub fn initialise_integral(&mut self, tau_env: &Vec3, psi: f64) {
        let target = rot_z(psi) * tau_env;
        for i in 0..3 {
            if self.ki[(i, i)] > 0.0 {
                let v = target[i].clamp(-self.limit[i], self.limit[i]);
                self.integ[i] = v / self.ki[(i, i)];
            }
        }
    }

    /// Which crane-load estimate the feedforward uses.
    pub fn feedforward_mode(&self) -> FeedforwardMode {
        self.ff_mode
    }

    /// One control tick of `dt` (s) on pose η = [N, E, ψ] and body velocity ν = [u, v, r];
    /// `crane_estimate` is the crane load estimate the feedforward acts on (body axes).
    pub fn step(&mut self, eta: &Vec3, nu: &Vec3, crane_estimate: &Vec3, dt: f64) -> Command {
        let mut e = eta - self.setpoint;
        e[2] = ssa(e[2]);
        let r = rot_z(eta[2]);
        self.integ += e * dt;
        let mut integral = self.ki * self.integ;
        for i in 0..3 {
            if integral[i].abs() > self.limit[i] && self.ki[(i, i)] > 0.0 {
                integral[i] = integral[i].clamp(-self.limit[i], self.limit[i]);
                self.integ[i] = integral[i] / self.ki[(i, i)];
            }
        }
        let e_dot = r * nu;
        let pid = -(r.transpose() * (self.kp * e + integral + self.kd * e_dot));
        let feedforward = if self.ff_enabled {
            if self.ff_tc > 0.0 {
                let a = crate::math::lowpass_weight(dt, self.ff_tc);
                self.ff_state += (crane_estimate - self.ff_state) * a;
            } else {
                self.ff_state = *crane_estimate;
            }
            -self.ff_state.component_mul(&self.ff_gain)
        } else {
            Vec3::zeros()
        };
        Command {
            tau: pid + feedforward,
            feedforward,
            integral,
        }
    }
}

/// Thrust allocation with a fixed matrix B_TA (eq. 20): one demand per unit (N).
#[derive(Debug, Clone)]
pub struct Allocation {
    rows: Vec<[f64; 3]>,
}

impl Allocation {
    pub fn new(b_ta: &[[f64; 3]]) -> Self {
        Self { rows: b_ta.to_vec() }
    }

    pub fn len(&self) -> usize {
        self.rows.len()
    }

    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }

    /// f = B_TA τ, written into `out` (N).
    pub fn allocate(&self, tau: &Vec3, out: &mut [f64]) {
        for (o, r) in out.iter_mut().zip(&self.rows) {
            *o = r[0] * tau[0] + r[1] * tau[1] + r[2] * tau[2];
        }
    }

    /// This allocation after unit `lost` is gone: the lost unit's share of every command is
    /// handed to the remaining units by the minimum-norm least-squares inverse T_r⁺ (Moore–Penrose,
    /// by SVD) of the configuration matrix `t` (3 × units, [X, Y, N] = T f) with the lost unit's
    /// column zeroed, and everything else is kept: B' = B_r + T_r⁺ t_l b_lᵀ, where B_r is B with
    /// the lost row zeroed, t_l the lost unit's column of T and b_l its row of B. Where the
    /// remaining units span surge, sway and yaw, T B' = I (the command is still delivered) and a
    /// command the lost unit had no share of is allocated as before.
    pub fn without(&self, t: &nalgebra::DMatrix<f64>, lost: usize) -> Self {
        let mut tr = t.clone();
        tr.column_mut(lost).fill(0.0);
        let pinv = tr
            .pseudo_inverse(1e-9)
            .expect("the SVD of a finite 3 × n matrix with a non-negative tolerance exists");
        let share = &pinv * t.column(lost);
        let b_l = self.rows[lost];
        let rows = (0..self.rows.len())
            .map(|r| {
                if r == lost {
                    // The SVD leaves rounding (~1e-16 relative) here: the lost unit gets nothing.
                    [0.0; 3]
                } else {
                    let b = self.rows[r];
                    [
                        b[0] + share[r] * b_l[0],
                        b[1] + share[r] * b_l[1],
                        b[2] + share[r] * b_l[2],
                    ]
                }
            })
            .collect();
        Self { rows }
    }

    pub fn matrix(&self) -> nalgebra::DMatrix<f64> {
        nalgebra::DMatrix::from_fn(self.rows.len(), 3, |r, c| self.rows[r][c])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg() -> ControllerCfg {
        ControllerCfg::default()
    }

    #[test]
    fn pid_pushes_back_towards_the_setpoint() {
        let mut pid = Pid::new(&cfg());
        // North of the set-point at heading 0: push south (negative surge).
        let c = pid.step(&Vec3::new(1.0, 0.0, 0.0), &Vec3::zeros(), &Vec3::zeros(), 0.1);
        assert!(c.tau[0] < 0.0 && c.tau[1].abs() < 1e-9);
        // Heading east, offset to the east: that is ahead of the bow, push aft.
        let mut pid = Pid::new(&cfg());
        let c = pid.step(
            &Vec3::new(0.0, 1.0, std::f64::consts::FRAC_PI_2),
            &Vec3::zeros(),
            &Vec3::zeros(),
            0.1,
        );
        assert!(c.tau[0] < 0.0, "{:?}", c.tau);
        // Heading error of +0.1 rad: negative yaw moment, on the short way round.
        let mut pid = Pid::new(&cfg());
        let c = pid.step(&Vec3::new(0.0, 0.0, 0.1), &Vec3::zeros(), &Vec3::zeros(), 0.1);
        assert!(c.tau[2] < 0.0);
    }

    #[test]
    fn allocation_without_a_unit_gives_it_nothing_and_still_inverts() {
        // Two propellers at (−80, ∓11) and three tunnels at x = 70, 55, 40 m (the S-175).
        let t = nalgebra::DMatrix::from_row_slice(
            3,
            5,
            &[
                1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 1.0, 1.0, 11.0, -11.0, 70.0, 55.0, 40.0,
            ],
        );
        let b_ta = Allocation::new(&[
            [0.5, 0.0, 0.0],
            [0.5, 0.0, 0.0],
            [0.0, -8.0 / 3.0, 1.0 / 30.0],
            [0.0, 8.0 / 3.0, 0.0],
            [0.0, 1.0, -1.0 / 30.0],
        ]);
        for lost in 0..5 {
            let a = b_ta.without(&t, lost);
            let tau = Vec3::new(1.0e5, -5.0e4, 2.0e6);
            let mut f = [0.0; 5];
            a.allocate(&tau, &mut f);
            assert_eq!(f[lost], 0.0, "unit {lost}: {f:?}");
            let back = &t * nalgebra::DVector::from_row_slice(&f);
            for i in 0..3 {
                assert!(
                    (back[i] - tau[i]).abs() < 1e-6 * tau.norm(),
                    "unit {lost}: {back} vs {tau}"
                );
            }
            // A command the lost unit had no share of is allocated as before.
            let mut before = [0.0; 5];
            let mut after = [0.0; 5];
            let own = if lost < 2 {
                Vec3::new(0.0, 1.0e5, 2.0e6)
            } else {
                Vec3::new(1.0e5, 0.0, 0.0)
            };
            b_ta.allocate(&own, &mut before);
            a.allocate(&own, &mut after);
            assert_eq!(before, after, "unit {lost}");
        }
    }

    #[test]
    fn integral_is_clamped() {
        let mut pid = Pid::new(&cfg());
        for _ in 0..100_000 {
            pid.step(&Vec3::new(100.0, 0.0, 0.0), &Vec3::zeros(), &Vec3::zeros(), 0.1);
        }
        let c = pid.step(&Vec3::new(100.0, 0.0, 0.0), &Vec3::zeros(), &Vec3::zeros(), 0.1);
        assert!((c.integral[0] - cfg().integral_limit[0]).abs() < 1e-6);
    }

    #[test]
    fn initialised_integral_holds_the_environment() {
        let mut c = cfg();
        c.setpoint = [0.0, 0.0, 0.3];
        let mut pid = Pid::new(&c);
        let env = Vec3::new(2.0e5, -5.0e4, 1.0e6);
        pid.initialise_integral(&env, 0.3);
        let c = pid.step(&Vec3::new(0.0, 0.0, 0.3), &Vec3::zeros(), &Vec3::zeros(), 0.0);
        assert!((c.tau + env).norm() < 1e-6 * env.norm(), "{:?}", c.tau);
    }
}
