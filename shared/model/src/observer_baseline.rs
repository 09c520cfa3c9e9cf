//! A reference implementation of the observer step (eqs. 35–42) written the straightforward way:
//! every matrix and vector is a heap-allocated, dynamically sized nalgebra `DMatrix` / `DVector`,
//! and every step builds its temporaries afresh. It exists only as the in-repo baseline of the
//! criterion benchmark `observer_step` (shared/model/benches/steps.rs), which runs it side by side
//! with the fixed-size [`Observer`](crate::observer::Observer), and it computes the same thing:
//! the unit test below checks that both give the same estimates over a run.
//!
//! Not used by any runner.

use crate::math::{self, Mat3, Vec3, ssa};
use crate::observer::{CraneGeometry, Divergence, Estimate};
use crate::sensors::Measurement;
use dp_config::gains::{K5Form, ResolvedGains, Scaling, TipCorrection};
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

/// The observer of [`crate::observer`] with dynamically sized matrices, allocating per step.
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
    /// Same arguments as [`crate::observer::Observer::new`]; `m` and `d` row-major 3×3.
    pub fn new(
        g: &ResolvedGains,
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
        let scale = match g.scaling {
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
            k5_form: g.k5_form,
            q: dm(3, 3, |i, j| g.q[i][j]),
            tip_correction: g.tip_correction,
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

    /// One observer step, as [`crate::observer::Observer::step`].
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
            xi: crate::math::Vec6::from_column_slice(self.xi.as_slice()),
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::Mat3;
    use crate::observer::Observer;
    use crate::test_support::{paper_crane, paper_gains};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, StandardNormal};

    fn gains(k5_form: K5Form, tip_correction: TipCorrection) -> ResolvedGains {
        paper_gains(Scaling::MassScaled, k5_form, tip_correction)
    }

    const M: [[f64; 3]; 3] = [
        [2.6415e7, 0.0, 0.0],
        [0.0, 3.9720e7, 1.2129e7],
        [0.0, 1.2129e7, 7.6400e10],
    ];
    const D: [[f64; 3]; 3] = [[4.759e5, 0.0, 0.0], [0.0, 3.588e5, 0.0], [0.0, 0.0, 3.442e9]];

    fn m3(a: &[[f64; 3]; 3]) -> Mat3 {
        Mat3::from_fn(|i, j| a[i][j])
    }

    fn close(a: &Vec3, b: &Vec3, what: &str, k: usize) {
        for i in 0..3 {
            let tol = 1e-9 * a[i].abs().max(b[i].abs()) + 1e-300;
            assert!((a[i] - b[i]).abs() <= tol, "step {k}: {what}[{i}] {} vs {}", a[i], b[i]);
        }
    }

    /// Both implementations over 600 steps of a noisy, loaded, slightly offset vessel.
    fn compare(k5_form: K5Form, tip: TipCorrection) {
        let g = gains(k5_form, tip);
        let crane = paper_crane();
        let eta_ref = [0.0, 0.0, 0.0];
        let mut fixed = Observer::new(&g, m3(&M), m3(&D), Vec3::from(eta_ref), Some(crane)).unwrap();
        let mut dynamic = BaselineObserver::new(&g, &M, &D, eta_ref, Some(crane)).unwrap();
        let bias = [1.0e5, -4.0e4, 2.0e6];
        fixed.set_bias(Vec3::from(bias));
        dynamic.set_bias(bias);
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut n = move || -> f64 { StandardNormal.sample(&mut rng) };
        let dt = 0.1;
        for k in 0..600 {
            let t = k as f64 * dt;
            let y = Measurement {
                north: 0.3 + 0.05 * (0.8 * t).sin() + 0.02 * n(),
                east: -0.1 + 0.03 * (0.8 * t + 1.0).sin() + 0.02 * n(),
                heading: 0.002 * (0.05 * t).sin() + 0.001 * n(),
                roll: 0.002 * (0.7 * t).sin(),
                pitch: 0.011 + 0.001 * (0.9 * t).sin(),
                tension: 4.905e6 * (1.0 + 4e-4 * n()),
            };
            let tau = Vec3::new(-2.0e5 + 1e4 * n(), 5.0e4, -1.0e6);
            let a = fixed.step(&y, &tau, dt).unwrap();
            let b = dynamic.step(&y, &tau, dt).unwrap();
            close(&a.eta, &b.eta, "eta", k);
            close(&a.nu, &b.nu, "nu", k);
            close(&a.bias, &b.bias, "bias", k);
            close(&a.crane, &b.crane, "crane", k);
            close(&a.crane_at_setpoint, &b.crane_at_setpoint, "crane_at_setpoint", k);
            close(&a.innovation, &b.innovation, "innovation", k);
            assert_eq!(a.k0, b.k0);
        }
    }

    #[test]
    fn baseline_matches_the_fixed_size_observer() {
        compare(K5Form::Additive, TipCorrection::Rotation);
    }

    #[test]
    fn baseline_matches_with_the_other_crane_readings() {
        compare(K5Form::Relative, TipCorrection::Printed);
        compare(K5Form::Additive, TipCorrection::None);
    }

    #[test]
    fn baseline_without_crane_matches() {
        let g = gains(K5Form::Additive, TipCorrection::Rotation);
        let mut fixed = Observer::new(&g, m3(&M), m3(&D), Vec3::zeros(), None).unwrap();
        let mut dynamic = BaselineObserver::new(&g, &M, &D, [0.0; 3], None).unwrap();
        for k in 0..300 {
            let t = k as f64 * 0.1;
            let y = Measurement {
                north: (0.3 * t).sin(),
                east: 0.5,
                heading: 0.01,
                ..Measurement::default()
            };
            let a = fixed.step(&y, &Vec3::new(1e5, 0.0, 0.0), 0.1).unwrap();
            let b = dynamic.step(&y, &Vec3::new(1e5, 0.0, 0.0), 0.1).unwrap();
            close(&a.eta, &b.eta, "eta", k);
            close(&a.nu, &b.nu, "nu", k);
        }
    }
}
