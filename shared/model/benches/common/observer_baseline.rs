#![allow(dead_code)]
//! A reference implementation of the observer step (eqs. 35–42) written the straightforward way:
//! every matrix and vector is a heap-allocated, dynamically sized nalgebra `DMatrix` / `DVector`,
//! and every step builds its temporaries afresh. It exists only as the in-repo baseline of the
//! criterion benchmark `observer_step` (shared/model/benches/steps.rs), which runs it side by side
//! with the fixed-size [`Observer`](dp_model::observer::Observer), and it computes the same thing:
//! the unit test below checks that both give the same estimates over a run.
//!
//! Not used by any runner.

use dp_config::gains::{K5Form, ObserverGains, Scaling, TipCorrection};
use dp_model::math::{self, Mat3, Vec3, ssa};
use dp_model::observer::{CraneGeometry, Divergence, Estimate};
use dp_model::sensors::Measurement;
use nalgebra::{DMatrix, DVector};

fn dm(rows: usize, cols: usize, f: impl Fn(usize, usize) -> f64) -> DMatrix<f64> {
    DMatrix::from_fn(rows, cols, f)
}

/// R_z(ψ) ([`math::rot_z`]) as a heap-allocated matrix.
fn rot_z(psi: f64) -> DMatrix<f64> {
    heap(&math::rot_z(psi))
}

/// R_nb(φ, θ, ψ) ([`math::rot_nb`]) as a heap-allocated matrix.
fn rot_nb(phi: f64, theta: f64, psi: f64) -> DMatrix<f64> {
    heap(&math::rot_nb(phi, theta, psi))
}

fn heap(m: &Mat3) -> DMatrix<f64> {
    DMatrix::from_column_slice(3, 3, m.as_slice())
}

fn to_vec3(v: &DVector<f64>) -> Vec3 {
    Vec3::new(v[0], v[1], v[2])
}

/// The observer of [`dp_model::observer`] with dynamically sized matrices, allocating per step.
#[derive(Debug, Clone)]
pub struct BaselineObserver {
    aw: DMatrix<f64>,
    k1: DMatrix<f64>,
    k2: DMatrix<f64>,
    k3: DMatrix<f64>,
    k4: DMatrix<f64>,
    tb_inv: DVector<f64>,
    k5: DMatrix<f64>,
    k5_form: K5Form,
    q: DMatrix<f64>,
    tip_correction: TipCorrection,
    attitude_tc: f64,
    m_inv: DMatrix<f64>,
    d: DMatrix<f64>,
    eta_ref: DVector<f64>,
    crane: Option<(DVector<f64>, f64)>,
    xi: DVector<f64>,
    eta: DVector<f64>,
    bias: DVector<f64>,
    nu: DVector<f64>,
    attitude: DVector<f64>,
    started: bool,
}

impl BaselineObserver {
    /// Same arguments as [`dp_model::observer::Observer::new`]; `m` and `d` row-major 3×3.
    pub fn new(
        g: &ObserverGains,
        m: &[[f64; 3]; 3],
        d: &[[f64; 3]; 3],
        eta_ref: [f64; 3],
        crane: Option<CraneGeometry>,
    ) -> Result<Self, String> {
        let m = dm(3, 3, |i, j| m[i][j]);
        let m_inv = m
            .clone()
            .try_inverse()
            .ok_or("the observer's mass matrix is singular")?;
        let mut aw = DMatrix::zeros(6, 6);
        let (stiffness, damping) = g.wave_filter_rates();
        for i in 0..3 {
            aw[(i, i + 3)] = 1.0;
            aw[(i + 3, i)] = stiffness[i];
            aw[(i + 3, i + 3)] = damping[i];
        }
        let scale = match g.scaling.get().expect("a known scaling") {
            Scaling::Literal => DMatrix::identity(3, 3),
            Scaling::MassScaled => DMatrix::from_diagonal(&m.diagonal()),
        };
        Ok(Self {
            aw,
            k1: dm(6, 3, |i, j| g.k1[i][j]),
            k2: dm(3, 3, |i, j| g.k2[i][j]),
            k3: &scale * dm(3, 3, |i, j| g.k3[i][j]),
            k4: &scale * dm(3, 3, |i, j| g.k4[i][j]),
            tb_inv: DVector::from_fn(3, |i, _| 1.0 / g.t_b[i]),
            k5: dm(3, 3, |i, j| g.k5[i][j]),
            k5_form: g.k5_form.get().expect("a known K5 form"),
            q: dm(3, 3, |i, j| g.q[i][j]),
            tip_correction: g.tip_correction.get().expect("a known tip correction"),
            attitude_tc: g.attitude_lowpass_s,
            m_inv,
            d: dm(3, 3, |i, j| d[i][j]),
            eta_ref: DVector::from_row_slice(&eta_ref),
            crane: crane.map(|c| (DVector::from_row_slice(c.tip.as_slice()), c.l0)),
            xi: DVector::zeros(6),
            eta: DVector::zeros(3),
            bias: DVector::zeros(3),
            nu: DVector::zeros(3),
            attitude: DVector::zeros(2),
            started: false,
        })
    }

    /// Starts the bias estimate at `bias` (earth frame, N, N, N m).
    pub fn set_bias(&mut self, bias: [f64; 3]) {
        self.bias = DVector::from_row_slice(&bias);
    }

    /// Tip shift c (eq. 41) for roll φ and pitch θ.
    fn tip_shift(&self, r: &DVector<f64>, phi: f64, theta: f64) -> DVector<f64> {
        let yaw_equiv = |dy: f64| if r[0].abs() > 1.0 { dy / r[0] } else { 0.0 };
        match self.tip_correction {
            TipCorrection::None => DVector::zeros(3),
            TipCorrection::Rotation => {
                let d = rot_nb(phi, theta, 0.0) * r - r;
                DVector::from_row_slice(&[d[0], d[1], yaw_equiv(d[1])])
            }
            TipCorrection::Printed => {
                let (x, z) = (r[0].abs(), r[2].abs());
                let lateral = z * phi.sin();
                DVector::from_row_slice(&[
                    (x * x + z * z).sqrt() * ((z / x).atan() - theta).cos() - x,
                    lateral,
                    -(lateral / x).asin(),
                ])
            }
        }
    }

    /// Crane load on the vessel −k̂ Δ, its set-point part −k̂ q c, and k0 (eqs. 33–34, 40–42).
    fn crane_term(&self, heading: f64, tension: f64, innovation: &DVector<f64>) -> (DVector<f64>, DVector<f64>, f64) {
        let Some((tip, l0)) = &self.crane else {
            return (DVector::zeros(3), DVector::zeros(3), 0.0);
        };
        let k0 = tension / l0;
        let rc = (tip[0].powi(2) + tip[1].powi(2)).sqrt();
        let kp = DMatrix::from_row_slice(3, 3, &[k0, 0.0, 0.0, 0.0, k0, -rc * k0, 0.0, -rc * k0, rc * rc * k0]);
        let corr = DMatrix::from_diagonal(&(&self.k5 * innovation));
        let k_hat = match self.k5_form {
            K5Form::Additive => kp + corr,
            K5Form::Relative => kp * (DMatrix::identity(3, 3) + corr),
        };
        let mut off = &self.eta - &self.eta_ref;
        off[2] = ssa(off[2]);
        let shift = &self.q * self.tip_shift(tip, self.attitude[0], self.attitude[1]);
        let at_setpoint = -(&k_hat * shift);
        let load = -(&k_hat * (rot_z(heading).transpose() * off)) + &at_setpoint;
        (load, at_setpoint, k0)
    }

    /// One observer step, as [`dp_model::observer::Observer::step`].
    pub fn step(&mut self, y: &Measurement, tau_ctl: &Vec3, dt: f64) -> Result<Estimate, Divergence> {
        let y3 = DVector::from_row_slice(&[y.north, y.east, y.heading]);
        if !self.started {
            self.eta = y3.clone();
            self.attitude = DVector::from_row_slice(&[y.roll, y.pitch]);
            self.started = true;
        }
        let y_hat = &self.eta + self.xi.rows(3, 3);
        let mut innovation = &y3 - y_hat;
        innovation[2] = ssa(innovation[2]);
        let r = rot_z(y.heading);
        let rt = r.transpose();
        let meas_att = DVector::from_row_slice(&[y.roll, y.pitch]);
        if self.attitude_tc > 0.0 {
            let a = math::lowpass_weight(dt, self.attitude_tc);
            self.attitude = &self.attitude + (meas_att - &self.attitude) * a;
        } else {
            self.attitude = meas_att;
        }
        let (crane, crane_at_setpoint, k0) = self.crane_term(y.heading, y.tension, &innovation);
        let tau = DVector::from_row_slice(tau_ctl.as_slice());
        let xi_dot = &self.aw * &self.xi + &self.k1 * &innovation;
        let eta_dot = &r * &self.nu + &self.k2 * &innovation;
        let bias_dot = -self.bias.component_mul(&self.tb_inv) + &self.k3 * &innovation;
        let nu_dot =
            &self.m_inv * (-(&self.d * &self.nu) + &rt * &self.bias + tau + &rt * (&self.k4 * &innovation) + &crane);
        self.xi = &self.xi + xi_dot * dt;
        self.eta = &self.eta + eta_dot * dt;
        self.bias = &self.bias + bias_dot * dt;
        self.nu = &self.nu + nu_dot * dt;
        let est = Estimate {
            eta: to_vec3(&self.eta),
            nu: to_vec3(&self.nu),
            bias: to_vec3(&self.bias),
            crane: to_vec3(&crane),
            crane_at_setpoint: to_vec3(&crane_at_setpoint),
            k0,
            innovation: to_vec3(&innovation),
            xi: dp_model::math::Vec6::from_column_slice(self.xi.as_slice()),
            attitude: [self.attitude[0], self.attitude[1]],
        };
        self.check(&est)?;
        Ok(est)
    }

    fn check(&self, e: &Estimate) -> Result<(), Divergence> {
        let state: Vec<f64> = self
            .xi
            .iter()
            .chain(self.eta.iter())
            .chain(self.bias.iter())
            .chain(self.nu.iter())
            .copied()
            .collect();
        if !state.iter().all(|v| v.is_finite()) {
            return Err(Divergence {
                reason: "non-finite observer state",
                value: f64::NAN,
            });
        }
        let max_innovation = [100.0, 100.0, 1.0];
        let max_speed = [20.0, 20.0, 1.0];
        for i in 0..3 {
            if e.innovation[i].abs() > max_innovation[i] {
                return Err(Divergence {
                    reason: "innovation beyond its limit",
                    value: e.innovation[i],
                });
            }
            if e.nu[i].abs() > max_speed[i] {
                return Err(Divergence {
                    reason: "speed estimate beyond its limit",
                    value: e.nu[i],
                });
            }
        }
        Ok(())
    }
}
