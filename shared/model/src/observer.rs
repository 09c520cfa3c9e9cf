//! The joint position / crane-force observer (paper §III, eqs. 35–42, gains eqs. 57–64): the
//! nonlinear passive observer of Fossen & Strand (1999) with the mooring-stiffness crane term.
//! Readings of the printed equations (docs/model.md, "Readings of the paper"):
//!
//! - ỹ = y − ŷ, ŷ = η̂ + C_w ξ̂ (eq. 36), heading component wrapped to [−π, π).
//! - ξ̂' = A_w ξ̂ + K1 ỹ (eq. 38); η̂' = R(y_ψ) ν̂ + K2 ỹ (eq. 37, measured heading);
//!   b̂' = −T_b⁻¹ b̂ + K3 ỹ (eq. 39 with the stable sign);
//!   M ν̂' = −D ν̂ + Rᵀ(y_ψ) b̂ + τ_ctl + Rᵀ(y_ψ) K4 ỹ − τ̂_crane (eq. 35).
//! - τ̂_crane = k̂ Δ, the spring reaction of the wires, with Δ = Rᵀ(y_ψ)(η̂ − η_ref) + q c the
//!   body-axis offset of the crane tip (eqs. 40–41) and c the tip shift due to roll and pitch;
//!   the crane load on the vessel is −τ̂_crane (reported in the same frame and about the same
//!   point as the plant's crane load: body axes, body origin).
//! - k′ = k0 [[1, 0, 0], [0, 1, −R_ct], [0, −R_ct, R_ct²]] (eq. 34), k0 = F_meas / l0 (eq. 33),
//!   R_ct the horizontal distance from the body origin to the tip; k̂ = k′ + diag(K5 ỹ) or
//!   k′(I + diag(K5 ỹ)) (eq. 42).
//! - K3, K4 literal or mass-scaled (K' = diag(M) K). Forward-Euler at the control step.

use crate::env::flow_velocity_ned;
use crate::math::{Mat3, Vec3, rot_yx_small, small_sin_cos, ssa};
use crate::sensors::Measurement;
use crate::wind::WindLoadModel;
use dp_config::gains::{K5Form, ObserverGains, Scaling, TipCorrection, UnknownCode};
use nalgebra::{SMatrix, SVector};

type Mat63 = SMatrix<f64, 6, 3>;
/// K1 (6 rows), K2, K3, K4, K5 (3 rows each) stacked: every gain's product with ỹ in one.
type Mat183 = SMatrix<f64, 18, 3>;
type Vec6 = SVector<f64, 6>;

/// The crane as the observer knows it.
/// R(ψ) (eq. 22) by (sin ψ, cos ψ), applied with the products written out.
#[derive(Debug, Clone, Copy)]
struct Yaw((f64, f64));

impl Yaw {
    /// R(ψ) v = [c v₀ − s v₁, s v₀ + c v₁, v₂].
    #[inline(always)]
    fn apply(&self, v: &Vec3) -> Vec3 {
        let (s, c) = self.0;
        Vec3::new(c * v[0] - s * v[1], s * v[0] + c * v[1], v[2])
    }

    /// Rᵀ(ψ) v = [c v₀ + s v₁, −s v₀ + c v₁, v₂].
    #[inline(always)]
    fn apply_t(&self, v: &Vec3) -> Vec3 {
        let (s, c) = self.0;
        Vec3::new(c * v[0] + s * v[1], -s * v[0] + c * v[1], v[2])
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CraneGeometry {
    /// Tip position in body axes r_ct (m).
    pub tip: Vec3,
    /// Wire length l0 at the start of the work (m), eq. 33.
    pub l0: f64,
}

impl CraneGeometry {
    /// Horizontal distance body origin → tip R_ct (m).
    pub fn radius(&self) -> f64 {
        (self.tip.x.powi(2) + self.tip.y.powi(2)).sqrt()
    }
}

/// What the observer estimates at one tick. `#[repr(C)]`: part of the estimate payload
/// (`dp.v2.Estimate`), sent as it is.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
#[repr(C)]
pub struct Estimate {
    /// Low-frequency pose η̂ = [N, E, ψ] (m, m, rad).
    pub eta: Vec3,
    /// Low-frequency body velocity ν̂ = [u, v, r] (m/s, m/s, rad/s).
    pub nu: Vec3,
    /// Bias b̂ (earth frame, N, N, N m).
    pub bias: Vec3,
    /// Crane load on the vessel −τ̂_crane (level frame about the body origin: N, N, N m).
    pub crane: Vec3,
    /// The part of that load the crane applies with the vessel at the set-point: −k̂ q c, the
    /// pull of the tip shifted by roll and pitch. It does not depend on the vessel's position.
    pub crane_at_setpoint: Vec3,
    /// Mooring stiffness k0 = F_meas / l0 (N/m).
    pub k0: f64,
    /// Innovation ỹ = y − ŷ (m, m, rad).
    pub innovation: Vec3,
    /// Wave-filter state ξ̂ after the step (eq. 38; ξ̂[3..6] the wave-frequency position, m,
    /// m, rad); zero for estimators without a wave filter of this form.
    pub xi: Vec6,
    /// The observer's low-passed roll and pitch [φ, θ] after the step (rad), the tip
    /// correction's input.
    pub attitude: [f64; 2],
}

/// The crane term of one step.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct CraneTerm {
    /// Crane load on the vessel −k̂ Δ (N, N, N m).
    pub load: Vec3,
    /// Its part at the set-point, −k̂ q c.
    pub at_setpoint: Vec3,
    /// k0 = F_meas / l0 (N/m).
    pub k0: f64,
}

/// Why an estimate was refused.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Divergence {
    /// Which check failed.
    pub reason: &'static str,
    /// Offending quantity.
    pub value: f64,
}

/// The bounds of a sane low-frequency estimate: an innovation beyond 100 m (1 rad) or a speed
/// beyond 20 m/s (1 rad/s) is a divergence. Shared by every estimator of the project.
pub fn check_bounds(e: &Estimate) -> Result<(), Divergence> {
    for i in 0..3 {
        if e.innovation[i].abs() > MAX_INNOVATION[i] {
            return Err(Divergence {
                reason: [
                    "north innovation beyond 100 m",
                    "east innovation beyond 100 m",
                    "heading innovation beyond 1 rad",
                ][i],
                value: e.innovation[i],
            });
        }
        if e.nu[i].abs() > MAX_SPEED[i] {
            return Err(Divergence {
                reason: [
                    "surge speed estimate beyond 20 m/s",
                    "sway speed estimate beyond 20 m/s",
                    "yaw rate estimate beyond 1 rad/s",
                ][i],
                value: e.nu[i],
            });
        }
    }
    Ok(())
}

impl std::fmt::Display for Divergence {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        // Scientific notation when huge or tiny: a diverged f64 printed in full can have 300 digits.
        let v = self.value;
        if v == 0.0 || !v.is_finite() || (1e-4..1e9).contains(&v.abs()) {
            write!(f, "{} ({v})", self.reason)
        } else {
            write!(f, "{} ({v:e})", self.reason)
        }
    }
}

/// Innovation beyond which an estimate is declared diverged (m or rad).
pub const MAX_INNOVATION: [f64; 3] = [100.0, 100.0, 1.0];
/// Low-frequency speed beyond which the estimate is declared diverged (m/s, m/s, rad/s).
pub const MAX_SPEED: [f64; 3] = [20.0, 20.0, 1.0];

/// The resolved set-up of an [`Observer`] ([`Observer::spec`]): SI units, 3-DOF order surge,
/// sway, yaw; matrices row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct ObserverSpec {
    /// Model inertia M (kg, kg m, kg m²) and damping D (N s/m, …), eq. 35.
    pub m: [[f64; 3]; 3],
    pub d: [[f64; 3]; 3],
    /// Wave-filter ω_o (rad/s) and damping λ (-) per DOF, eq. 58.
    pub omega_o: [f64; 3],
    pub lambda: [f64; 3],
    /// K1 (6×3), K2, K3, K4 as applied (K3, K4 after mass scaling), eqs. 37–39, 59–62.
    pub k1: [[f64; 3]; 6],
    pub k2: [[f64; 3]; 3],
    pub k3: [[f64; 3]; 3],
    pub k4: [[f64; 3]; 3],
    /// Bias time constants T_b (s), eq. 39.
    pub t_b: [f64; 3],
    /// K5 and its form (`additive`, `relative`), eq. 42.
    pub k5: [[f64; 3]; 3],
    pub k5_form: &'static str,
    /// q of eq. 40 and the reading of eq. 41 (`rotation`, `printed`, `none`).
    pub q: [[f64; 3]; 3],
    pub tip_correction: &'static str,
    /// First-order low-pass of the measured roll and pitch (s; 0: none).
    pub attitude_lowpass_s: f64,
    /// Set-point η_ref (m, m, rad).
    pub eta_ref: [f64; 3],
    /// Crane tip r_ct in body axes (m) and l0 (m), eqs. 33–34; `None` without the crane term.
    pub crane: Option<([f64; 3], f64)>,
    /// Bias state b̂ now (earth frame, N, N, N m): the initial bias before the first step.
    pub bias: [f64; 3],
}

/// The observer's matrices after resolving the gain file against its model.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Matrices {
    /// A_w = [[0, I], [−Ω², −2ΛΩ]] (eq. 58) by its non-zero blocks: −ω_o² and −2λω_o per DOF.
    aw_stiffness: Vec3,
    aw_damping: Vec3,
    k1: Mat63,
    k2: Mat3,
    k3: Mat3,
    k4: Mat3,
    tb_inv: Vec3,
    k5: Mat3,
    switches: Switches,
    q: Mat3,
    /// q's diagonal when its other entries are zero (every gain file's q): q c by the three
    /// multiplies, the same values up to the sign of an exact zero.
    q_diagonal: Option<Vec3>,
    attitude_tc: f64,
    /// [K1; K2; K3; K4; K5] (K3, K4 as applied): each row's product with ỹ is summed in the
    /// same order as the separate products', so one 18 × 3 product gives the same bits.
    stacked: Mat183,
    /// The stacked gains' entries (i, i mod 3) when every other entry is zero (the gain sets
    /// are diagonal blocks: eqs. 57–64 and every gain file): then row i of the product is the
    /// one multiply, the same value up to the sign of an exact zero.
    diagonal: Option<SVector<f64, 18>>,
}

#[derive(Debug, Clone)]
pub struct Observer {
    mat: Matrices,
    gains: ObserverGains,
    /// The design (nominal) inertia that `mass_scaled` K3, K4 are scaled with (kg, kg m²).
    gain_mass: Mat3,
    /// The model inertia M of eq. 35 (kg, kg m²) and its inverse.
    m: Mat3,
    m_inv: Mat3,
    d: Mat3,
    /// −D, negated once.
    neg_d: Mat3,
    eta_ref: Vec3,
    crane: Option<CraneGeometry>,
    /// R_ct of the crane (`CraneGeometry::radius`), taken once.
    crane_radius: f64,
    /// 1 / x of the crane's tip (1/m) for the rotation's yaw equivalent, taken once (0 for a
    /// tip within 1 m of the origin along x).
    tip_inv_x: f64,
    xi: Vec6,
    eta: Vec3,
    bias: Vec3,
    nu: Vec3,
    attitude: [f64; 2],
    /// The attitude filter's weight for ((dt, time constant) as bits): `lowpass_weight`, kept.
    lowpass: Option<((u64, u64), f64)>,
    /// The wind load model the designer knows (the vessel's coefficients and areas): τ_wind of
    /// eq. 24 from the wind sensor; `None` leaves the wind to the bias.
    wind: Option<WindLoadModel>,
    started: bool,
}

/// 1 / x of a crane tip r (1/m), the yaw equivalent's factor of a lateral tip shift; 0 when the
/// tip is within 1 m of the body origin along x (no yaw lever).
fn tip_inv_x(r: &Vec3) -> f64 {
    if r.x.abs() > 1.0 { 1.0 / r.x } else { 0.0 }
}

fn m3(a: &[[f64; 3]; 3]) -> Mat3 {
    Mat3::from_fn(|i, j| a[i][j])
}

/// The gain set's switches, read: an unknown code (bytes from another process) refuses the set.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Switches {
    scaling: Scaling,
    k5_form: K5Form,
    tip: TipCorrection,
}

impl Switches {
    fn of(g: &ObserverGains) -> Result<Self, UnknownCode> {
        Ok(Self {
            scaling: g.scaling.get()?,
            k5_form: g.k5_form.get()?,
            tip: g.tip_correction.get()?,
        })
    }
}

impl Matrices {
    fn new(g: &ObserverGains, switches: Switches, m: &Mat3) -> Self {
        let scale = match switches.scaling {
            Scaling::Literal => Mat3::identity(),
            Scaling::MassScaled => Mat3::from_diagonal(&m.diagonal()),
        };
        let (stiffness, damping) = g.wave_filter_rates();
        let k1 = Mat63::from_fn(|i, j| g.k1[i][j]);
        let (k2, k3, k4, k5) = (m3(&g.k2), scale * m3(&g.k3), scale * m3(&g.k4), m3(&g.k5));
        let stacked = Mat183::from_fn(|i, j| match i {
            0..6 => k1[(i, j)],
            6..9 => k2[(i - 6, j)],
            9..12 => k3[(i - 9, j)],
            12..15 => k4[(i - 12, j)],
            _ => k5[(i - 15, j)],
        });
        let diagonal = (0..18)
            .all(|i| (0..3).all(|j| j == i % 3 || stacked[(i, j)] == 0.0))
            .then(|| SVector::<f64, 18>::from_fn(|i, _| stacked[(i, i % 3)]));
        Self {
            aw_stiffness: Vec3::from(stiffness),
            aw_damping: Vec3::from(damping),
            k1,
            k2,
            k3,
            k4,
            tb_inv: Vec3::from_fn(|i, _| 1.0 / g.t_b[i]),
            k5,
            switches,
            q: m3(&g.q),
            q_diagonal: (0..3)
                .all(|i| (0..3).all(|j| i == j || g.q[i][j] == 0.0))
                .then(|| Vec3::new(g.q[0][0], g.q[1][1], g.q[2][2])),
            attitude_tc: g.attitude_lowpass_s,
            stacked,
            diagonal,
        }
    }
}

impl Observer {
    /// An observer with model inertia `m` and damping `d` (3-DOF, surge-sway-yaw), the gains,
    /// the set-point η_ref (the nominal position where the wires hang vertically) and the crane
    /// (`None`: the plain passive observer without the crane term). Mass-scaled K3, K4 are
    /// scaled with `m` unless [`Observer::with_gain_mass`] names the design inertia.
    pub fn new(
        gains: &ObserverGains,
        m: Mat3,
        d: Mat3,
        eta_ref: Vec3,
        crane: Option<CraneGeometry>,
    ) -> Result<Self, crate::ModelError> {
        let m_inv = m
            .try_inverse()
            .ok_or(crate::ModelError::SingularMass { of: "observer" })?;
        Ok(Self {
            mat: Matrices::new(gains, Switches::of(gains)?, &m),
            gains: *gains,
            gain_mass: m,
            m,
            m_inv,
            d,
            neg_d: -d,
            eta_ref,
            crane,
            crane_radius: crane.map_or(0.0, |c| c.radius()),
            tip_inv_x: crane.map_or(0.0, |c| tip_inv_x(&c.tip)),
            xi: Vec6::zeros(),
            eta: Vec3::zeros(),
            bias: Vec3::zeros(),
            nu: Vec3::zeros(),
            attitude: [0.0; 2],
            lowpass: None,
            wind: None,
            started: false,
        })
    }

    /// Adds the known wind load τ_wind of eq. 24, computed each step from the measured wind and
    /// the estimated velocity with the vessel's wind coefficients (`None`: no wind term).
    pub fn with_wind_model(mut self, wind: Option<WindLoadModel>) -> Self {
        self.wind = wind;
        self
    }

    /// The wind load the observer's model takes as known (surge, sway (N), yaw (N m); body
    /// axes), eq. 24: τ_wind(V_rw, γ_rw) of eq. 5 for the measured wind (speed, from) relative
    /// to the estimated velocity ν̂ at the measured heading. Zero without a wind model.
    /// `r`: R(ψ) of the measured heading (the step's own); (u_rw, v_rw) = (u, v) − Rᵀ(ψ) v_w,NED
    /// (Fossen 2021, eq. 10.7), the same sums as [`crate::wind::relative_wind_velocity`] with
    /// `rot_z` (v_w,NED has no down component).
    fn wind_load(&self, y: &Measurement, r: &Yaw) -> Vec3 {
        match &self.wind {
            Some(w) => {
                let wind = r.apply_t(&flow_velocity_ned(y.wind_speed, y.wind_from));
                let t = w.load_relative((self.nu[0] - wind.x, self.nu[1] - wind.y));
                Vec3::new(t[0], t[1], t[5])
            }
            None => Vec3::zeros(),
        }
    }

    pub fn gains(&self) -> &ObserverGains {
        &self.gains
    }

    /// Scales mass-scaled K3, K4 (K' = diag(M) K, eqs. 61–62) with the design inertia
    /// `nominal` (kg, kg m²) instead of the observer's own model M. The gains are a design
    /// choice made on the nominal vessel; when the model M is perturbed (the uncertainty case,
    /// M at 50 %), scaling with the perturbed M would halve K3/K4 along with it and cancel the
    /// model error in K⁻¹-weighted terms.
    pub fn with_gain_mass(mut self, nominal: Mat3) -> Self {
        self.gain_mass = nominal;
        self.mat = Matrices::new(&self.gains, self.mat.switches, &nominal);
        self
    }

    /// The wind load model of the wind term (eq. 24), if the observer has it.
    pub fn wind_model(&self) -> Option<&WindLoadModel> {
        self.wind.as_ref()
    }

    /// The gains' matrices as the observer applies them (K3, K4 after scaling).
    pub fn applied_k3_k4(&self) -> (Mat3, Mat3) {
        (self.mat.k3, self.mat.k4)
    }

    /// Adopts a new gain set from the next step on; the state is kept. A set with an unknown
    /// switch code is refused and the running gains stay.
    pub fn set_gains(&mut self, gains: &ObserverGains) -> Result<(), UnknownCode> {
        self.mat = Matrices::new(gains, Switches::of(gains)?, &self.gain_mass);
        self.gains = *gains;
        Ok(())
    }

    /// Takes the state of another observer of the same set-up after its step (`e`: ξ̂, η̂, b̂,
    /// ν̂ and the filtered attitude), so that the next step continues from it — a shadow
    /// observer restarted from the active one. The gains are kept.
    pub fn restore(&mut self, e: &Estimate) {
        self.xi = e.xi;
        self.eta = e.eta;
        self.bias = e.bias;
        self.nu = e.nu;
        self.attitude = e.attitude;
        self.started = true;
    }

    /// Starts the bias estimate at `bias` (earth frame, N, N, N m).
    pub fn set_bias(&mut self, bias: Vec3) {
        self.bias = bias;
    }

    /// Tip shift c = [Δx, Δy, Δψ] (m, m, rad, body axes) of the crane tip due to roll φ and pitch
    /// θ, by the configured reading of eq. 41.
    #[inline]
    pub fn tip_shift(&self, crane: &CraneGeometry, phi: f64, theta: f64) -> Vec3 {
        let r = crane.tip;
        let inv_x = tip_inv_x(&r);
        let yaw_equiv = |dy: f64| dy * inv_x;
        match self.mat.switches.tip {
            TipCorrection::None => Vec3::zeros(),
            TipCorrection::Rotation => {
                let d = rot_yx_small(phi, theta) * r - r;
                Vec3::new(d.x, d.y, yaw_equiv(d.y))
            }
            TipCorrection::Printed => {
                let (x, z) = (r.x.abs(), r.z.abs());
                let lateral = z * phi.sin();
                Vec3::new(
                    (x * x + z * z).sqrt() * ((z / x).atan() - theta).cos() - x,
                    lateral,
                    -(lateral / x).asin(),
                )
            }
        }
    }

    /// q c (eq. 41) for the observer's own crane `c`: [`Self::tip_shift`] with 1/x of the tip
    /// taken once, the rotation R_y(θ)R_x(φ) r − r written out without its zero entry, and a
    /// diagonal q applied by its diagonal (the same sums in the same order as the matrix
    /// products', up to the sign of an exact zero).
    #[inline(always)]
    fn setpoint_shift(&self, c: &CraneGeometry, phi: f64, theta: f64) -> Vec3 {
        let shift = match self.mat.switches.tip {
            TipCorrection::Rotation => {
                let r = c.tip;
                let (sf, cf) = small_sin_cos(phi);
                let (st, ct) = small_sin_cos(theta);
                // rot_yx_small(φ, θ)'s rows [ct, st sf, cf st] and [0, cf, −sf] applied to r.
                let dx = ct * r.x + (st * sf) * r.y + (cf * st) * r.z - r.x;
                let dy = cf * r.y + (-sf) * r.z - r.y;
                Vec3::new(dx, dy, dy * self.tip_inv_x)
            }
            _ => self.tip_shift(c, phi, theta),
        };
        match &self.mat.q_diagonal {
            Some(q) => q.component_mul(&shift),
            None => self.mat.q * shift,
        }
    }

    /// The crane term (eqs. 33–34, 40–42) for pose estimate η̂, heading ψ (rad), tension (N),
    /// filtered attitude [φ, θ] (rad) and innovation ỹ: k̂ from the tension, Δ = Rᵀ(ψ)(η̂ − η_ref)
    /// + q c, and the crane load on the vessel −k̂ Δ.
    pub fn crane_term(
        &self,
        eta: &Vec3,
        heading: f64,
        tension: f64,
        attitude: [f64; 2],
        innovation: &Vec3,
    ) -> CraneTerm {
        let k5_innovation = self.mat.k5 * innovation;
        self.crane_term_rotated(eta, &Yaw(heading.sin_cos()), tension, attitude, &k5_innovation)
    }

    /// [`Self::crane_term`] with R(ψ) and K5 ỹ given (the step has them already).
    #[inline(always)]
    fn crane_term_rotated(
        &self,
        eta: &Vec3,
        r: &Yaw,
        tension: f64,
        attitude: [f64; 2],
        k5_innovation: &Vec3,
    ) -> CraneTerm {
        let Some(c) = &self.crane else {
            return CraneTerm::default();
        };
        let k0 = tension / c.l0;
        let rc = self.crane_radius;
        let kp = Mat3::new(k0, 0.0, 0.0, 0.0, k0, -rc * k0, 0.0, -rc * k0, rc * rc * k0);
        let corr = Mat3::from_diagonal(k5_innovation);
        let k_hat = match self.mat.switches.k5_form {
            K5Form::Additive => kp + corr,
            K5Form::Relative => kp * (Mat3::identity() + corr),
        };
        let mut off = eta - self.eta_ref;
        off[2] = ssa(off[2]);
        let shift = self.setpoint_shift(c, attitude[0], attitude[1]);
        // The additive k̂ has the zeros of k′ off the diagonal: its products without them.
        let apply = |v: &Vec3| match self.mat.switches.k5_form {
            K5Form::Additive => Vec3::new(
                k_hat[(0, 0)] * v[0],
                k_hat[(1, 1)] * v[1] + k_hat[(1, 2)] * v[2],
                k_hat[(2, 1)] * v[1] + k_hat[(2, 2)] * v[2],
            ),
            K5Form::Relative => k_hat * v,
        };
        let at_setpoint = -apply(&shift);
        CraneTerm {
            load: -apply(&r.apply_t(&off)) + at_setpoint,
            at_setpoint,
            k0,
        }
    }

    /// One observer step of `dt` (s) with measurement `y` and the control command `tau_ctl`
    /// (body axes) that acted over the step. The first call starts the state at the measured
    /// pose and attitude.
    pub fn step(&mut self, y: &Measurement, tau_ctl: &Vec3, dt: f64) -> Result<Estimate, Divergence> {
        let y3 = Vec3::new(y.north, y.east, y.heading);
        if !self.started {
            self.eta = y3;
            self.attitude = [y.roll, y.pitch];
            self.started = true;
        }
        let y_hat = self.eta + Vec3::new(self.xi[3], self.xi[4], self.xi[5]);
        let mut innovation = y3 - y_hat;
        innovation[2] = ssa(innovation[2]);
        // R(ψ) by its sine and cosine: the products with it written out without the entries
        // that are 0 and 1 (the same sums, up to the sign of an exact zero).
        let r = Yaw(y.heading.sin_cos());
        if self.mat.attitude_tc > 0.0 {
            // The filter weight for this (dt, time constant), kept from the last step that had
            // them (the same division, done once).
            let key = (dt.to_bits(), self.mat.attitude_tc.to_bits());
            let a = match self.lowpass {
                Some((k, a)) if k == key => a,
                _ => {
                    let a = crate::math::lowpass_weight(dt, self.mat.attitude_tc);
                    self.lowpass = Some((key, a));
                    a
                }
            };
            self.attitude[0] += a * (y.roll - self.attitude[0]);
            self.attitude[1] += a * (y.pitch - self.attitude[1]);
        } else {
            self.attitude = [y.roll, y.pitch];
        }
        // Every gain's product with ỹ at once: K1 ỹ, K2 ỹ, K3 ỹ, K4 ỹ, K5 ỹ.
        let g = match &self.mat.diagonal {
            Some(d) => SVector::<f64, 18>::from_fn(|i, _| d[i] * innovation[i % 3]),
            None => self.mat.stacked * innovation,
        };
        let k1_y = g.fixed_rows::<6>(0).into_owned();
        let (k2_y, k3_y) = (g.fixed_rows::<3>(6).into_owned(), g.fixed_rows::<3>(9).into_owned());
        let (k4_y, k5_y) = (g.fixed_rows::<3>(12).into_owned(), g.fixed_rows::<3>(15).into_owned());
        let ct = self.crane_term_rotated(&self.eta, &r, y.tension, self.attitude, &k5_y);
        let crane = ct.load;
        let mat = &self.mat;
        // A_w ξ̂ = [ξ̂₂; −Ω² ξ̂₁ − 2ΛΩ ξ̂₂] with ξ̂ = [ξ̂₁; ξ̂₂] (the zero entries of A_w skipped).
        let (xi1, xi2) = (self.xi.fixed_rows::<3>(0), self.xi.fixed_rows::<3>(3));
        let aw_xi2 = mat.aw_stiffness.component_mul(&xi1) + mat.aw_damping.component_mul(&xi2);
        let aw_xi = Vec6::new(xi2[0], xi2[1], xi2[2], aw_xi2[0], aw_xi2[1], aw_xi2[2]);
        let xi_dot = aw_xi + k1_y;
        let eta_dot = r.apply(&self.nu) + k2_y;
        let bias_dot = -self.bias.component_mul(&mat.tb_inv) + k3_y;
        let tau_wind = self.wind_load(y, &r);
        let nu_dot =
            self.m_inv * (self.neg_d * self.nu + r.apply_t(&self.bias) + tau_ctl + tau_wind + r.apply_t(&k4_y) + crane);
        self.xi += xi_dot * dt;
        self.eta += eta_dot * dt;
        self.bias += bias_dot * dt;
        self.nu += nu_dot * dt;
        let est = Estimate {
            eta: self.eta,
            nu: self.nu,
            bias: self.bias,
            crane,
            crane_at_setpoint: ct.at_setpoint,
            k0: ct.k0,
            innovation,
            xi: self.xi,
            attitude: self.attitude,
        };
        self.check(&est)?;
        Ok(est)
    }

    fn check(&self, e: &Estimate) -> Result<(), Divergence> {
        // Branch-free over the 15 states: any ±∞ or NaN sets the flag.
        let bad = |v: &[f64]| v.iter().fold(false, |acc, x| acc | !x.is_finite());
        let finite =
            !(bad(self.xi.as_slice()) | bad(self.eta.as_slice()) | bad(self.bias.as_slice()) | bad(self.nu.as_slice()));
        if !finite {
            return Err(Divergence {
                reason: "non-finite observer state",
                value: f64::NAN,
            });
        }
        check_bounds(e)
    }

    /// Everything that defines the next steps, resolved: model, applied gains (K3, K4 after
    /// scaling), set-point, crane and the state's bias (e.g. its initial value). For outside
    /// implementations of the observer (`dp run --exec observer=...`, docs/protocol.md).
    pub fn spec(&self) -> ObserverSpec {
        let a3 = |m: &Mat3| -> [[f64; 3]; 3] { std::array::from_fn(|i| std::array::from_fn(|j| m[(i, j)])) };
        let v3 = |v: &Vec3| -> [f64; 3] { [v[0], v[1], v[2]] };
        ObserverSpec {
            m: a3(&self.m),
            d: a3(&self.d),
            omega_o: self.gains.omega_o,
            lambda: self.gains.lambda,
            k1: std::array::from_fn(|i| std::array::from_fn(|j| self.mat.k1[(i, j)])),
            k2: a3(&self.mat.k2),
            k3: a3(&self.mat.k3),
            k4: a3(&self.mat.k4),
            t_b: self.gains.t_b,
            k5: a3(&self.mat.k5),
            k5_form: self.mat.switches.k5_form.as_str(),
            q: a3(&self.mat.q),
            tip_correction: self.mat.switches.tip.as_str(),
            attitude_lowpass_s: self.mat.attitude_tc,
            eta_ref: v3(&self.eta_ref),
            crane: self.crane.map(|c| (v3(&c.tip), c.l0)),
            bias: v3(&self.bias),
        }
    }

    /// The linear part's state (ξ̂, η̂) for tests of its transfer function.
    pub fn wave_state(&self) -> (Vec6, Vec3) {
        (self.xi, self.eta)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_support::{paper_crane, paper_gains, s175_model as model};
    use dp_config::gains::{K5Form, Scaling, TipCorrection};

    /// The paper's gains (eqs. 57–64) with the given K3/K4 scaling.
    fn paper(scaling: Scaling) -> ObserverGains {
        paper_gains(scaling, K5Form::Additive, TipCorrection::Rotation)
    }

    fn meas(n: f64, e: f64, psi: f64, tension: f64) -> Measurement {
        crate::test_support::meas(n, e, psi, 0.0, 0.0, tension)
    }

    /// Amplitude of the north estimate's response to a unit sine of the north measurement.
    fn gain_at(w: f64) -> f64 {
        let (m, d) = model();
        let mut o = Observer::new(&paper(Scaling::Literal), m, d, Vec3::zeros(), None).unwrap();
        let dt = 0.005;
        let settle = 200.0 + 40.0 * std::f64::consts::TAU / w;
        let span = 10.0 * std::f64::consts::TAU / w;
        let (mut t, mut peak) = (0.0, 0.0f64);
        while t < settle + span {
            let e = o.step(&meas((w * t).sin(), 0.0, 0.0, 0.0), &Vec3::zeros(), dt).unwrap();
            if t > settle {
                peak = peak.max(e.eta[0].abs());
            }
            t += dt;
        }
        peak
    }

    #[test]
    fn wave_filter_notch_sits_at_omega_o() {
        // y → η̂ is ω_c h0(s) with h0 = (s² + 2λω_o s + ω_o²)/((s² + 2ζ_n ω_o s + ω_o²)(s + ω_c)):
        // |h0(jω_o)| = (λ/ζ_n)/|jω_o + ω_c| = 0.5/1.28 = 0.39 (Fossen & Strand 1999's loop transfer h0). With the
        // literal K4 the velocity loop does not disturb it.
        let at = gain_at(0.8);
        assert!((at - 0.3904).abs() < 0.01, "|H(jω_o)| = {at}");
        assert!(gain_at(0.55) > at && gain_at(1.1) > at, "not a notch");
        assert!((gain_at(0.02) - 1.0).abs() < 0.02, "low frequencies pass");
    }

    #[test]
    fn with_zero_input_the_state_decays() {
        let (m, d) = model();
        let mut o = Observer::new(&paper(Scaling::MassScaled), m, d, Vec3::zeros(), None).unwrap();
        o.step(&meas(1.0, -2.0, 0.05, 0.0), &Vec3::zeros(), 0.1).unwrap();
        o.set_bias(Vec3::new(1.0e5, -5.0e4, 2.0e6));
        let norm = |o: &Observer| o.xi.norm() + o.eta.norm() + o.nu.norm() + o.bias.norm() / 1.0e5;
        let start = norm(&o);
        for _ in 0..60_000 {
            o.step(&meas(0.0, 0.0, 0.0, 0.0), &Vec3::zeros(), 0.1).unwrap();
        }
        assert!(
            norm(&o) < 1e-3 * start,
            "state after 6000 s: {} (from {start})",
            norm(&o)
        );
    }

    #[test]
    fn crane_term_is_the_mooring_stiffness_times_the_offset() {
        let (m, d) = model();
        let mut g = paper(Scaling::MassScaled);
        g.tip_correction = TipCorrection::None.into();
        let crane = paper_crane();
        let o = Observer::new(&g, m, d, Vec3::zeros(), Some(crane)).unwrap();
        let f = 4.905e6;
        let k0 = f / 70.0;
        let rc = 115.0;
        for (dx, dy, dpsi) in [
            (0.3, 0.0, 0.0),
            (0.0, -0.2, 0.0),
            (0.0, 0.0, 0.004),
            (0.1, 0.05, -0.002),
        ] {
            let ct = o.crane_term(&Vec3::new(dx, dy, dpsi), 0.0, f, [0.0; 2], &Vec3::zeros());
            let expect = -Vec3::new(dx, dy - rc * dpsi, -rc * dy + rc * rc * dpsi) * k0;
            assert!(
                (ct.load - expect).norm() <= 1e-9 * expect.norm(),
                "{:?} vs {expect:?}",
                ct.load
            );
            assert_eq!(ct.k0, k0);
            assert_eq!(ct.at_setpoint, Vec3::zeros());
        }
    }

    #[test]
    fn the_written_out_tip_shift_is_the_matrix_products() {
        let (m, d) = model();
        let crane = paper_crane();
        // Every reading of eq. 41, the paper's q (diagonal) and a q with off-diagonal entries.
        for tip in [TipCorrection::Rotation, TipCorrection::Printed, TipCorrection::None] {
            for q in [
                [[0.1, 0.0, 0.0], [0.0, 0.01, 0.0], [0.0, 0.0, 0.01]],
                [[1.0, 0.2, 0.0], [-0.1, 1.0, 0.0], [0.0, 0.3, 0.5]],
            ] {
                let mut g = paper(Scaling::MassScaled);
                g.tip_correction = tip.into();
                g.q = q;
                let o = Observer::new(&g, m, d, Vec3::zeros(), Some(crane)).unwrap();
                assert_eq!(o.mat.q_diagonal.is_some(), q[0][1] == 0.0, "{q:?}");
                for k in 0..2000 {
                    let t = k as f64 * 0.37;
                    // Roll and pitch over ±0.15 rad: the series and libm's sin/cos both.
                    let (phi, theta) = (0.15 * (0.9 * t).sin(), 0.15 * (0.31 * t).cos());
                    let fast = o.setpoint_shift(&crane, phi, theta);
                    let dense = o.mat.q * o.tip_shift(&crane, phi, theta);
                    // `==` on the values: equal numbers, an exact zero of either sign.
                    assert_eq!(fast, dense, "{tip:?}, q {q:?}, φ {phi}, θ {theta}");
                }
            }
        }
    }

    #[test]
    fn tip_correction_by_rotation_gives_the_pitch_shift() {
        let (m, d) = model();
        let crane = paper_crane();
        let o = Observer::new(&paper(Scaling::MassScaled), m, d, Vec3::zeros(), Some(crane)).unwrap();
        // 0.011 rad bow-up moves the aft, raised tip 0.87 m aft (the data set's C55; docs/model.md).
        let c = o.tip_shift(&crane, 0.0, 0.011);
        assert!((c.x + 0.865).abs() < 0.005 && c.y.abs() < 1e-12, "{c:?}");
        // Roll to starboard moves the raised tip to starboard; the yaw row is the same shift
        // seen as a rotation about the origin.
        let c = o.tip_shift(&crane, 0.002, 0.0);
        assert!(
            (c.y - 79.282 * 0.002).abs() < 1e-3 && (c.z - c.y / -115.0).abs() < 1e-12,
            "{c:?}"
        );
    }

    #[test]
    fn diagonal_gains_take_the_short_product_and_give_the_dense_products_values() {
        let (m, d) = model();
        let crane = paper_crane();
        let mut fast = Observer::new(&paper(Scaling::MassScaled), m, d, Vec3::zeros(), Some(crane)).unwrap();
        assert!(fast.mat.diagonal.is_some(), "the paper's gains are diagonal blocks");
        let mut dense = fast.clone();
        dense.mat.diagonal = None;
        for k in 0..3000 {
            let t = k as f64 * 0.1;
            let y = crate::test_support::meas(
                0.3 * (0.05 * t).sin(),
                -0.2 * (0.031 * t).cos(),
                0.01 * (0.02 * t).sin(),
                0.002 * (0.9 * t).sin(),
                0.011 + 0.001 * (0.7 * t).cos(),
                4.9e6 * (1.0 + 0.01 * (0.1 * t).sin()),
            );
            let tau = Vec3::new(1e5, -2e4, 3e6);
            let (a, b) = (fast.step(&y, &tau, 0.1).unwrap(), dense.step(&y, &tau, 0.1).unwrap());
            // `==` on the values: equal numbers, an exact zero of either sign.
            assert_eq!(a, b, "step {k}");
        }
        // A gain with an off-diagonal entry takes the full product.
        let mut g = paper(Scaling::MassScaled);
        g.k2[0][1] = 1e-3;
        assert!(
            Observer::new(&g, m, d, Vec3::zeros(), Some(crane))
                .unwrap()
                .mat
                .diagonal
                .is_none()
        );
    }

    #[test]
    fn divergence_is_reported_not_written() {
        let (m, d) = model();
        let mut o = Observer::new(&paper(Scaling::MassScaled), m, d, Vec3::zeros(), None).unwrap();
        o.step(&meas(0.0, 0.0, 0.0, 0.0), &Vec3::zeros(), 0.1).unwrap();
        let e = o.step(&meas(f64::NAN, 0.0, 0.0, 0.0), &Vec3::zeros(), 0.1).unwrap_err();
        assert!(e.reason.contains("non-finite"), "{e}");
    }
}
