//! Extended Kalman filters for DP (Fossen 2021, ch. 13): the estimator baselines beside the
//! paper's passive observer, fed with the same position fix, tension and command.
//!
//! State x = [ξ (6), η (3), b (3), ν (3)] (`Ekf<15>`, no crane state) or the same plus a
//! mooring-stiffness scale s (`Ekf<16>`). Continuous model, per DOF of surge, sway and yaw:
//!
//! - wave-frequency motion ξ̇ = A_w ξ + E_w w_ξ with A_w = [[0, I], [−Ω², −2ΛΩ]] and C_w = [0, I]
//!   (the passive observer's A_w, C_w: the gain file's ω_o and λ);
//! - η̇ = R(ψ) ν; ḃ = −T_b⁻¹ b + w_b (earth frame; T_b = 10⁴ s by default, [`EkfTuning`]);
//! - M ν̇ = −D ν + Rᵀ(ψ) b + τ_ctl + τ_crane + w_τ;
//! - with the crane state: τ_crane = (1 + s) · (−k′(F_meas) Δ), the paper's crane term
//!   (eqs. 33–34, 40–41: k′ from the measured tension, Δ = Rᵀ(ψ)(η − η_ref) + q c with the tip
//!   shift c from the low-passed roll and pitch), and ṡ = −s/T_s + w_s a first-order
//!   Gauss–Markov scale of the stiffness; without it τ_crane = 0 and the bias carries the load;
//! - measurement y = η + C_w ξ + v, v ~ N(0, diag(σ²)) (the position fix).
//!
//! Discretised at the control step h by forward Euler, as Fossen's discrete EKF:
//! x⁻ = x + h f(x, u), Φ = I + h ∂f/∂x (with the heading derivatives of R(ψ) ν and Rᵀ(ψ) b and,
//! with the crane, of Rᵀ(ψ)(η − η_ref)), P⁻ = Φ P Φᵀ + Q_d with Q_d = h E Q_c Eᵀ. The update is
//! linear (H = [0 I I 0 0]) with the heading innovation wrapped, and the covariance is updated in
//! Joseph form and symmetrised. The bias is kept in scaled units (b / [`BIAS_UNIT`]) so that the
//! covariance's entries stay within a few decades of each other.
//!
//! Timing per tick k: predict from t_{k−1} to t_k with the command τ_{k−1} that acted over that
//! interval (and the tension and attitude of t_{k−1}), then correct with the measurement of t_k:
//! the estimate is x̂_{k|k}. Fixed-size nalgebra matrices only: the step does not allocate.

use crate::math::{Mat3, Vec3, rot_z, ssa};
use crate::observer::{CraneGeometry, Divergence, Estimate, Observer};
use crate::sensors::Measurement;
use dp_config::gains::ObserverGains;
use nalgebra::{SMatrix, SVector};

/// States without the crane state: ξ (6), η (3), b (3), ν (3).
pub const BASE_STATES: usize = 15;
/// The EKF without a crane state (its bias carries the crane load).
pub type PlainEkf = Ekf<15>;
/// The EKF with the paper's crane term and a stiffness-scale state.
pub type CraneEkf = Ekf<16>;

/// Scale of the bias states: the filter keeps b / BIAS_UNIT (N, N, N m per unit).
pub const BIAS_UNIT: [f64; 3] = [1.0e4, 1.0e4, 1.0e6];

const XI2: usize = 3;
const ETA: usize = 6;
const BIAS: usize = 9;
const NU: usize = 12;
const SCALE: usize = 15;

/// Noise and initial-uncertainty figures of the filter (SI units; see docs/estimators.md).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EkfTuning {
    /// Standard deviation of the position fix noise (m, m, rad): R = diag(σ²).
    pub position_sigma: [f64; 3],
    /// Expected standard deviation of the wave-frequency motion (m, m, rad). The output
    /// ξ₂ = s/(s² + 2λω_o s + ω_o²) w has the variance q/(4λω_o): q_ξ = 4λω_o σ².
    pub wave_sigma: [f64; 3],
    /// Unmodelled low-frequency force on ν̇ (gusts, wave-frequency crane pull, model error) as a
    /// process of standard deviation σ (N, N, N m) and correlation time T_c, taken as white
    /// noise of spectral density 2σ²T_c.
    pub force_sigma: [f64; 3],
    pub force_correlation_s: f64,
    /// How far the bias may wander in 100 s (standard deviation, N, N, N m): the spectral
    /// density of w_b is q_b = σ²/100 s (for T_b ≫ 100 s the increment over 100 s has this σ).
    pub bias_drift_100s: [f64; 3],
    /// Bias time constant T_b (s); None: the gain file's (the observer's) T_b.
    pub bias_time_constant_s: Option<[f64; 3]>,
    /// Initial standard deviations of the bias (N, N, N m) and of the velocity (m/s, m/s, rad/s).
    pub initial_bias_sigma: [f64; 3],
    pub initial_speed_sigma: [f64; 3],
    /// Stiffness scale s (crane state): stationary standard deviation and time constant (s).
    pub scale_sigma: f64,
    pub scale_time_constant_s: f64,
}

impl EkfTuning {
    /// The project's tuning for a position fix of noise `position_sigma` (the scenario's), with
    /// the bias sized for what the bias must carry: `with_crane` = false, the whole crane load
    /// (tens of kN, changing with the vessel's offset); true, the environment only.
    pub fn new(position_sigma: [f64; 3], with_crane: bool) -> Self {
        Self {
            position_sigma,
            wave_sigma: [0.01, 0.01, 2.0e-4],
            force_sigma: [2.0e3, 2.0e3, 2.0e5],
            force_correlation_s: 10.0,
            bias_drift_100s: if with_crane {
                [4.5e3, 4.5e3, 4.5e5]
            } else {
                [1.3e4, 1.3e4, 1.3e6]
            },
            // 10 × the observer's 1000 s: the Gauss–Markov decay −b/T_b must be held up by a steady
            // innovation b/(T_b K_b), and the Kalman bias gain is far smaller than the
            // observer's mass-scaled K3 (1.8 mm of mean north error in the current case at 1000 s).
            bias_time_constant_s: Some([1.0e4; 3]),
            initial_bias_sigma: [5.0e4, 5.0e4, 5.0e6],
            initial_speed_sigma: [0.05, 0.05, 1.0e-3],
            // k0 = F/l0 is off by the wire's change of length under pitch and heave (≈ 2 %) and
            // its stretch F/k_w (0.14 %): a few per cent.
            scale_sigma: 0.05,
            scale_time_constant_s: 600.0,
        }
    }
}

type Vn<const N: usize> = SVector<f64, N>;
type Mn<const N: usize> = SMatrix<f64, N, N>;

/// The crane term as the filter models it, and its derivatives.
struct CraneModelTerm {
    /// −k′Δ (N, N, N m), its part at the set-point −k′ q c, and k0 (N/m).
    load: Vec3,
    at_setpoint: Vec3,
    k0: f64,
    /// ∂(−k′Δ)/∂η.
    d_eta: Mat3,
}

/// dR(ψ)/dψ of the 3-DOF rotation.
fn rot_z_dot(psi: f64) -> Mat3 {
    let (s, c) = psi.sin_cos();
    Mat3::new(-s, -c, 0.0, c, -s, 0.0, 0.0, 0.0, 0.0)
}

/// ∂f/∂x by its non-zero blocks (rows ξ, η, b, ν, s).
#[derive(Debug, Clone, Copy)]
struct Jacobian {
    /// ξ̇₂ = −Ω² ξ₁ − 2ΛΩ ξ₂ (ξ̇₁ = ξ₂).
    aw_stiffness: Vec3,
    aw_damping: Vec3,
    /// η̇ = R(ψ) ν: R(ψ) on ν and dR/dψ ν on ψ.
    eta_nu: Mat3,
    eta_psi: Vec3,
    /// ḃ = −T_b⁻¹ b.
    bias: Vec3,
    /// ν̇ on ν, b (scaled), η and s.
    nu_nu: Mat3,
    nu_bias: Mat3,
    nu_eta: Mat3,
    nu_scale: Vec3,
    /// ṡ = −s/T_s.
    scale: f64,
}

impl Jacobian {
    /// F m, column by column over the non-zero blocks only.
    fn mul<const N: usize>(&self, m: &Mn<N>) -> Mn<N> {
        let mut out = Mn::<N>::zeros();
        for c in 0..N {
            let col = m.column(c);
            let nu = [col[NU], col[NU + 1], col[NU + 2]];
            let b = [col[BIAS], col[BIAS + 1], col[BIAS + 2]];
            let eta = [col[ETA], col[ETA + 1], col[ETA + 2]];
            let s = if N > BASE_STATES { col[SCALE] } else { 0.0 };
            for i in 0..3 {
                out[(i, c)] = col[XI2 + i];
                out[(XI2 + i, c)] = self.aw_stiffness[i] * col[i] + self.aw_damping[i] * col[XI2 + i];
                out[(BIAS + i, c)] = self.bias[i] * b[i];
                let mut e = self.eta_psi[i] * eta[2];
                let mut v = self.nu_scale[i] * s;
                for j in 0..3 {
                    e += self.eta_nu[(i, j)] * nu[j];
                    v += self.nu_nu[(i, j)] * nu[j] + self.nu_bias[(i, j)] * b[j] + self.nu_eta[(i, j)] * eta[j];
                }
                out[(ETA + i, c)] = e;
                out[(NU + i, c)] = v;
            }
            if N > BASE_STATES {
                out[(SCALE, c)] = self.scale * s;
            }
        }
        out
    }

    /// The dense F (for tests).
    #[cfg(test)]
    fn dense<const N: usize>(&self) -> Mn<N> {
        self.mul(&Mn::<N>::identity())
    }
}

/// An extended Kalman filter with `N` = 15 (no crane state) or 16 (crane term with a
/// stiffness-scale state) states.
#[derive(Debug, Clone)]
pub struct Ekf<const N: usize> {
    x: Vn<N>,
    p: Mn<N>,
    /// Continuous process noise spectral densities on the diagonal (in state units).
    qc: Mn<N>,
    r: Mat3,
    p0: Mn<N>,
    aw_stiffness: Vec3,
    aw_damping: Vec3,
    tb_inv: Vec3,
    scale_inv_tc: f64,
    m_inv: Mat3,
    d: Mat3,
    eta_ref: Vec3,
    /// The paper's crane term (the joint observer's own code evaluates −k′Δ) and the geometry.
    crane: Option<(Observer, CraneGeometry)>,
    attitude_tc: f64,
    attitude: [f64; 2],
    tension: f64,
    started: bool,
}

impl<const N: usize> Ekf<N> {
    /// A filter with model inertia `m` and damping `d`, the wave model, T_b, q, the tip
    /// correction and the attitude low-pass of `gains`, the set-point η_ref and the crane
    /// (used only with the crane state, N = 16).
    pub fn new(
        gains: &ObserverGains,
        m: Mat3,
        d: Mat3,
        eta_ref: Vec3,
        crane: Option<CraneGeometry>,
        tuning: &EkfTuning,
    ) -> Result<Self, crate::ModelError> {
        if N != BASE_STATES && N != BASE_STATES + 1 {
            return Err(crate::ModelError::EkfStates {
                base: BASE_STATES,
                states: N,
            });
        }
        let m_inv = m.try_inverse().ok_or(crate::ModelError::SingularMass { of: "EKF" })?;
        let crane = if N > BASE_STATES {
            let c = crane.ok_or(crate::ModelError::EkfNeedsCrane)?;
            Some((Observer::new(gains, m, d, eta_ref, Some(c))?, c))
        } else {
            None
        };
        let t = tuning;
        let t_b = t.bias_time_constant_s.unwrap_or(gains.t_b);
        let mut qc = Mn::<N>::zeros();
        let mut p0 = Mn::<N>::zeros();
        for i in 0..3 {
            let (w, l) = (gains.omega_o[i], gains.lambda[i]);
            qc[(XI2 + i, XI2 + i)] = 4.0 * l * w * t.wave_sigma[i].powi(2);
            qc[(BIAS + i, BIAS + i)] = (t.bias_drift_100s[i] / BIAS_UNIT[i]).powi(2) / 100.0;
            // ξ₁ has the variance σ²/ω_o² when ξ₂ has σ².
            p0[(i, i)] = (t.wave_sigma[i] / w).powi(2);
            p0[(XI2 + i, XI2 + i)] = t.wave_sigma[i].powi(2);
            p0[(ETA + i, ETA + i)] = t.position_sigma[i].powi(2).max(1e-12);
            p0[(BIAS + i, BIAS + i)] = (t.initial_bias_sigma[i] / BIAS_UNIT[i]).powi(2);
            p0[(NU + i, NU + i)] = t.initial_speed_sigma[i].powi(2);
        }
        // Force noise on ν̇ = M⁻¹(… + w_τ): M⁻¹ Q_τ M⁻ᵀ.
        let q_tau = Mat3::from_diagonal(&Vec3::from_fn(|i, _| {
            2.0 * t.force_sigma[i].powi(2) * t.force_correlation_s
        }));
        qc.fixed_view_mut::<3, 3>(NU, NU)
            .copy_from(&(m_inv * q_tau * m_inv.transpose()));
        if N > BASE_STATES {
            qc[(SCALE, SCALE)] = 2.0 * t.scale_sigma.powi(2) / t.scale_time_constant_s;
            p0[(SCALE, SCALE)] = t.scale_sigma.powi(2);
        }
        // A noiseless sensor would make S singular: floor R at 1 µm / 1 µrad.
        let r = Mat3::from_diagonal(&Vec3::from_fn(|i, _| t.position_sigma[i].powi(2).max(1e-12)));
        Ok(Self {
            x: Vn::<N>::zeros(),
            p: p0,
            qc,
            r,
            p0,
            aw_stiffness: Vec3::from(gains.wave_filter_rates().0),
            aw_damping: Vec3::from(gains.wave_filter_rates().1),
            tb_inv: Vec3::from_fn(|i, _| 1.0 / t_b[i]),
            scale_inv_tc: 1.0 / t.scale_time_constant_s,
            m_inv,
            d,
            eta_ref,
            crane,
            attitude_tc: gains.attitude_lowpass_s,
            attitude: [0.0; 2],
            tension: 0.0,
            started: false,
        })
    }

    /// Starts the bias estimate at `bias` (earth frame, N, N, N m).
    pub fn set_bias(&mut self, bias: Vec3) {
        for i in 0..3 {
            self.x[BIAS + i] = bias[i] / BIAS_UNIT[i];
        }
    }

    /// The stiffness scale s (0 without the crane state): the filter's stiffness is (1 + s) k′.
    pub fn stiffness_scale(&self) -> f64 {
        if N > BASE_STATES { self.x[SCALE] } else { 0.0 }
    }

    /// The state covariance's diagonal, in state units (bias in [`BIAS_UNIT`]s).
    pub fn covariance_diagonal(&self) -> Vn<N> {
        self.p.diagonal()
    }

    /// The crane term −k′Δ at pose η with the stored tension and attitude.
    fn crane_term(&self, eta: &Vec3) -> Option<CraneModelTerm> {
        let (obs, geom) = self.crane.as_ref()?;
        let ct = obs.crane_term(eta, eta[2], self.tension, self.attitude, &Vec3::zeros());
        let (k0, rc) = (ct.k0, geom.radius());
        let kp = Mat3::new(k0, 0.0, 0.0, 0.0, k0, -rc * k0, 0.0, -rc * k0, rc * rc * k0);
        let mut off = eta - self.eta_ref;
        off[2] = ssa(off[2]);
        let rt = rot_z(eta[2]).transpose();
        let mut jd = rt;
        let dpsi = rot_z_dot(eta[2]).transpose() * off;
        for i in 0..3 {
            jd[(i, 2)] += dpsi[i];
        }
        Some(CraneModelTerm {
            load: ct.load,
            at_setpoint: ct.at_setpoint,
            k0,
            d_eta: -(kp * jd),
        })
    }

    fn eta(&self) -> Vec3 {
        Vec3::new(self.x[ETA], self.x[ETA + 1], self.x[ETA + 2])
    }

    fn bias(&self) -> Vec3 {
        Vec3::from_fn(|i, _| self.x[BIAS + i] * BIAS_UNIT[i])
    }

    /// f(x, τ) and ∂f/∂x (by its non-zero blocks).
    fn model(&self, tau: &Vec3) -> (Vn<N>, Jacobian) {
        let x = &self.x;
        let eta = self.eta();
        let nu = Vec3::new(x[NU], x[NU + 1], x[NU + 2]);
        let b = self.bias();
        let psi = eta[2];
        let r = rot_z(psi);
        let rt = r.transpose();
        let dr = rot_z_dot(psi);
        let scale = self.stiffness_scale();
        let crane = self.crane_term(&eta);
        let crane_load = crane.as_ref().map_or(Vec3::zeros(), |c| c.load * (1.0 + scale));
        let mut f = Vn::<N>::zeros();
        let eta_dot = r * nu;
        let nu_dot = self.m_inv * (-self.d * nu + rt * b + tau + crane_load);
        for i in 0..3 {
            f[i] = x[XI2 + i];
            f[XI2 + i] = self.aw_stiffness[i] * x[i] + self.aw_damping[i] * x[XI2 + i];
            f[ETA + i] = eta_dot[i];
            f[BIAS + i] = -self.tb_inv[i] * x[BIAS + i];
            f[NU + i] = nu_dot[i];
        }
        // ν̇ = M⁻¹(−D ν + Rᵀ(ψ) b + τ + τ_crane): the heading enters through Rᵀ(ψ) b and the
        // crane term.
        let mut d_eta = Mat3::zeros();
        let db = dr.transpose() * b;
        for i in 0..3 {
            d_eta[(i, 2)] = db[i];
        }
        let mut nu_s = Vec3::zeros();
        if let Some(c) = &crane {
            d_eta += c.d_eta * (1.0 + scale);
            nu_s = self.m_inv * c.load;
        }
        let bu = Mat3::from_diagonal(&Vec3::from(BIAS_UNIT));
        let jac = Jacobian {
            aw_stiffness: self.aw_stiffness,
            aw_damping: self.aw_damping,
            eta_nu: r,
            eta_psi: dr * nu,
            bias: -self.tb_inv,
            nu_nu: -self.m_inv * self.d,
            nu_bias: self.m_inv * rt * bu,
            nu_eta: self.m_inv * d_eta,
            nu_scale: nu_s,
            scale: -self.scale_inv_tc,
        };
        if N > BASE_STATES {
            f[SCALE] = -self.scale_inv_tc * x[SCALE];
        }
        (f, jac)
    }

    /// x⁻ = x + h f, P⁻ = Φ P Φᵀ + h Q_c with Φ = I + h F, i.e.
    /// P + h (F P + (F P)ᵀ) + h² F (F P)ᵀ + h Q_c, with F applied by its blocks.
    fn predict(&mut self, tau: &Vec3, dt: f64) {
        let (f, jac) = self.model(tau);
        self.x += f * dt;
        let fp = jac.mul(&self.p);
        let fpt = fp.transpose();
        let fpf = jac.mul(&fpt);
        self.p += (fp + fpt) * dt + fpf * (dt * dt) + self.qc * dt;
    }

    fn update(&mut self, y: &Vec3) -> Vec3 {
        let x = &self.x;
        let y_hat = Vec3::new(x[XI2] + x[ETA], x[XI2 + 1] + x[ETA + 1], x[XI2 + 2] + x[ETA + 2]);
        let mut innovation = y - y_hat;
        innovation[2] = ssa(innovation[2]);
        // P Hᵀ = P[:, ξ₂] + P[:, η]; S = H P Hᵀ + R.
        let pht: SMatrix<f64, N, 3> = self.p.fixed_columns::<3>(XI2) + self.p.fixed_columns::<3>(ETA);
        let s = pht.fixed_rows::<3>(XI2) + pht.fixed_rows::<3>(ETA) + self.r;
        let Some(s_inv) = s.try_inverse() else {
            return innovation;
        };
        let k = pht * s_inv;
        self.x += k * innovation;
        // Joseph form (I − K H) P (I − K H)ᵀ + K R Kᵀ, expanded with H P = (P Hᵀ)ᵀ:
        // P − K (P Hᵀ)ᵀ − (P Hᵀ) Kᵀ + K S Kᵀ (3N² products instead of N³).
        let kph = k * pht.transpose();
        let ksk = k * (s * k.transpose());
        let p = self.p - kph - kph.transpose() + ksk;
        self.p = (p + p.transpose()) * 0.5;
        innovation
    }

    /// One filter step of `dt` (s) with measurement `y` and the command `tau_ctl` (body axes)
    /// that acted over the step. The first call starts the state at the measured pose.
    pub fn step(&mut self, y: &Measurement, tau_ctl: &Vec3, dt: f64) -> Result<Estimate, Divergence> {
        let y3 = Vec3::new(y.north, y.east, y.heading);
        if !self.started {
            for i in 0..3 {
                self.x[ETA + i] = y3[i];
            }
            self.p = self.p0;
            self.attitude = [y.roll, y.pitch];
            self.tension = y.tension;
            self.started = true;
        } else {
            self.predict(tau_ctl, dt);
        }
        if self.attitude_tc > 0.0 {
            let a = crate::math::lowpass_weight(dt, self.attitude_tc);
            self.attitude[0] += a * (y.roll - self.attitude[0]);
            self.attitude[1] += a * (y.pitch - self.attitude[1]);
        } else {
            self.attitude = [y.roll, y.pitch];
        }
        self.tension = y.tension;
        let innovation = self.update(&y3);
        let eta = self.eta();
        let scale = self.stiffness_scale();
        let ct = self.crane_term(&eta);
        let est = Estimate {
            eta,
            nu: Vec3::new(self.x[NU], self.x[NU + 1], self.x[NU + 2]),
            bias: self.bias(),
            crane: ct.as_ref().map_or(Vec3::zeros(), |c| c.load * (1.0 + scale)),
            crane_at_setpoint: ct.as_ref().map_or(Vec3::zeros(), |c| c.at_setpoint * (1.0 + scale)),
            k0: ct.as_ref().map_or(0.0, |c| c.k0),
            innovation,
            // The EKF's wave states are of another form: no ξ̂ of eq. 38 to hand over.
            xi: crate::math::Vec6::zeros(),
            attitude: [0.0; 2],
        };
        self.check(&est)?;
        Ok(est)
    }

    fn check(&self, e: &Estimate) -> Result<(), Divergence> {
        let finite = self.x.iter().all(|v| v.is_finite()) && self.p.iter().all(|v| v.is_finite());
        if !finite {
            return Err(Divergence {
                reason: "non-finite EKF state or covariance",
                value: f64::NAN,
            });
        }
        if let Some(v) = self.p.diagonal().iter().copied().find(|v| *v < 0.0) {
            return Err(Divergence {
                reason: "negative EKF covariance diagonal",
                value: v,
            });
        }
        crate::observer::check_bounds(e)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_support::{meas, paper_crane as crane, paper_gains, s175_model as model};
    use dp_config::gains::{K5Form, Scaling, TipCorrection};

    fn gains() -> ObserverGains {
        paper_gains(Scaling::MassScaled, K5Form::Additive, TipCorrection::Rotation)
    }

    #[test]
    fn the_jacobian_is_the_derivative_of_the_model() {
        // Central differences of f at a state with every term active: heading 0.7 rad (the
        // rotation's derivatives), bias, speed, offset, 500 t on the wire, pitch and a scale.
        let (m, d) = model();
        let mut e = CraneEkf::new(
            &gains(),
            m,
            d,
            Vec3::new(0.1, -0.2, 0.65),
            Some(crane()),
            &EkfTuning::new([0.02, 0.02, 1e-3], true),
        )
        .unwrap();
        e.step(&meas(0.3, -0.1, 0.7, 0.002, 0.011, 4.9e6), &Vec3::zeros(), 0.1)
            .unwrap();
        let x0 = Vn::<16>::from_fn(|i, _| {
            [
                0.01, -0.02, 1e-4, 0.02, 0.01, -2e-4, 0.4, -0.3, 0.7, 0.8, -1.3, 0.6, 0.05, -0.03, 2e-4, 0.15,
            ][i]
        });
        e.x = x0;
        let tau = Vec3::new(1e4, -2e4, 3e6);
        let (_, blocks) = e.model(&tau);
        let jac: Mn<16> = blocks.dense();
        // The block product is the dense product.
        let p = e.p + Mn::<16>::from_fn(|i, j| ((i * 7 + j * 3) % 11) as f64 * 0.01);
        assert!((blocks.mul(&p) - jac * p).norm() <= 1e-12 * (jac * p).norm());
        for j in 0..16 {
            let h = 1e-6 * x0[j].abs().max(1e-3);
            let mut plus = e.clone();
            plus.x[j] += h;
            let mut minus = e.clone();
            minus.x[j] -= h;
            let num = (plus.model(&tau).0 - minus.model(&tau).0) / (2.0 * h);
            for i in 0..16 {
                let (a, b) = (jac[(i, j)], num[i]);
                assert!(
                    (a - b).abs() <= 1e-6 * a.abs().max(b.abs()) + 1e-12,
                    "∂f{i}/∂x{j}: analytic {a:e}, numeric {b:e}"
                );
            }
        }
    }

    #[test]
    fn a_constant_force_is_found_in_the_bias_and_the_position_is_held() {
        // The plant: the filter's own model (no waves) under a constant earth-frame force, with
        // a DP-like spring holding it; the filter sees the position only.
        let (m, d) = model();
        let force = Vec3::new(3.0e4, -2.0e4, 1.0e6);
        let mut e = PlainEkf::new(
            &gains(),
            m,
            d,
            Vec3::zeros(),
            None,
            &EkfTuning::new([0.02, 0.02, 1e-3], false),
        )
        .unwrap();
        let m_inv = m.try_inverse().unwrap();
        let (mut eta, mut nu) = (Vec3::zeros(), Vec3::zeros());
        let dt = 0.1;
        let mut est = None;
        for _ in 0..30_000 {
            let tau = -Vec3::new(2e5, 2e5, 2.5e8).component_mul(&eta) - Vec3::new(3e6, 4e6, 8e9).component_mul(&nu);
            est = Some(e.step(&meas(eta[0], eta[1], eta[2], 0.0, 0.0, 0.0), &tau, dt).unwrap());
            let r = rot_z(eta[2]);
            eta += r * nu * dt;
            nu += m_inv * (-d * nu + r.transpose() * force + tau) * dt;
        }
        let est = est.unwrap();
        assert!(
            (est.bias - force).abs() < Vec3::new(500.0, 500.0, 2e4),
            "bias {:?}",
            est.bias
        );
        // The Gauss–Markov bias decays unless a steady innovation holds it up: a small offset
        // (b/T_b against the bias gain), as in the passive observer.
        assert!((est.eta - eta).norm() < 1e-3, "{:?} vs {eta:?}", est.eta);
    }

    #[test]
    fn a_non_finite_measurement_is_a_divergence() {
        let (m, d) = model();
        let mut e = PlainEkf::new(
            &gains(),
            m,
            d,
            Vec3::zeros(),
            None,
            &EkfTuning::new([0.02, 0.02, 1e-3], false),
        )
        .unwrap();
        e.step(&meas(0.0, 0.0, 0.0, 0.0, 0.0, 0.0), &Vec3::zeros(), 0.1)
            .unwrap();
        let err = e
            .step(&meas(f64::NAN, 0.0, 0.0, 0.0, 0.0, 0.0), &Vec3::zeros(), 0.1)
            .unwrap_err();
        assert!(err.reason.contains("non-finite"), "{err}");
        assert!(Ekf::<14>::new(&gains(), m, d, Vec3::zeros(), None, &EkfTuning::new([0.02; 3], false)).is_err());
        assert!(CraneEkf::new(&gains(), m, d, Vec3::zeros(), None, &EkfTuning::new([0.02; 3], true)).is_err());
    }
}
