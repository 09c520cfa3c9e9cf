//! Diesel-driven propellers and tunnel thrusters (paper §II-D, eqs. 11–18), mean-value model.
//!
//! Per unit: a pure delay on the thrust demand; a speed governor that turns the (delayed) thrust
//! demand into a propeller-speed reference through the bollard curve and a PI on the speed error
//! into a fuel index u ∈ [−1, 1]; the engine torque M_b = i_cyl η_e m_f h_LHV / (2π k_e)
//! (eq. 11 with the four-stroke factor k_e = 2, m_f = |u| m_f,max per cylinder and cycle),
//! limited to the rated torque and the rated power; shaft dynamics
//! 2π I_tot ṅ = M_b η_trm i_gb − M_p (eqs. 16–17); thrust and torque
//! T = ρ n|n| D⁴ K_T(J), M_p = ρ n|n| D⁵ K_Q(J) / η_R (eqs. 13, 15 with D⁵) with linear K_T(J),
//! K_Q(J), J = V_A / (|n| D). Reversible units (n|n|): the gearbox reverses the shaft, the
//! engine torque characteristic is the same both ways.

use crate::math::{Vec3, Vec6};
use dp_config::vessel::{Propulsion as PropulsionCfg, ThrusterKind};
use std::f64::consts::TAU;

/// Most thrusters a vessel may have (fixed so outputs stay allocation-free and message-sized).
pub const MAX_UNITS: usize = 8;

/// States per unit: propeller speed n (rev/s), governor integral (per-unit s).
pub const UNIT_STATES: usize = 2;

/// Advance ratios above this are clamped (the linear K_T fit turns negative near 1.2).
const J_MAX: f64 = 1.0;

#[derive(Debug, Clone)]
pub struct Unit {
    pub name: String,
    pub kind: ThrusterKind,
    pub position: Vec3,
}

/// Fixed data of the propulsion system.
#[derive(Debug, Clone)]
pub struct Propulsion {
    pub units: Vec<Unit>,
    rho: f64,
    diameter: f64,
    k_ta: f64,
    k_tb: f64,
    k_qa: f64,
    k_qb: f64,
    /// Rated engine torque (N m) and power (W), rated engine speed (rev/s).
    torque_rated: f64,
    power_rated: f64,
    engine_speed_rated: f64,
    gear_ratio: f64,
    gov_kp: f64,
    gov_ki: f64,
    /// Fuel per cylinder and cycle at rated torque (kg).
    pub fuel_rated: f64,
    /// Propeller speed at rated engine speed (rev/s).
    pub prop_speed_rated: f64,
    /// Constants of the derivative, formed once: ρ D⁴ (thrust), ρ D⁵ / η_R (torque), (1 − w) / D
    /// (advance ratio per inflow speed and speed), η_trm r_gear (shaft torque per engine torque),
    /// 1 / (2π I) and 1 / n_rated.
    thrust_k: f64,
    torque_k: f64,
    advance_k: f64,
    shaft_k: f64,
    inv_inertia: f64,
    inv_speed_rated: f64,
    /// Delay in plant steps and the ring buffer of demands (one row per step).
    delay_steps: usize,
    ring: Vec<f64>,
    head: usize,
    /// Units that have tripped ([`Propulsion::trip`]): no thrust, no torque, shaft at rest.
    tripped: [bool; MAX_UNITS],
}

/// What one unit does at an instant (`#[repr(C)]`: part of the truth payload).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
#[repr(C)]
pub struct UnitOutput {
    /// Propeller speed n (rev/s).
    pub speed: f64,
    /// Delivered thrust (N).
    pub thrust: f64,
    /// Engine torque M_b (N m).
    pub engine_torque: f64,
    /// Fuel index u (-).
    pub fuel_index: f64,
}

impl Propulsion {
    /// The propulsion of a vessel file, stepped at `dt` (s) for the delay line.
    pub fn new(cfg: &PropulsionCfg, dt: f64) -> Self {
        let e = &cfg.engine;
        let p = &cfg.propeller;
        let power_rated = e.rated_power_kw * 1000.0;
        let engine_speed_rated = e.rated_speed_rpm / 60.0;
        let torque_rated = power_rated / (TAU * engine_speed_rated);
        let k_e = if e.strokes == 4 { 2.0 } else { 1.0 };
        let fuel_rated =
            torque_rated * TAU * k_e / (e.cylinders as f64 * e.efficiency * e.lower_heating_value_j_per_kg);
        let delay_steps = (cfg.delay_s / dt).round() as usize;
        let n = cfg.thrusters.len();
        Self {
            units: cfg
                .thrusters
                .iter()
                .map(|t| Unit {
                    name: t.name.clone(),
                    kind: t.kind,
                    position: Vec3::from(t.position_m),
                })
                .collect(),
            rho: cfg.water_density_kg_m3,
            diameter: p.diameter_m,
            k_ta: p.k_ta,
            k_tb: p.k_tb,
            k_qa: p.k_qa,
            k_qb: p.k_qb,
            torque_rated,
            power_rated,
            engine_speed_rated,
            gear_ratio: e.gear_ratio,
            gov_kp: e.governor_kp,
            gov_ki: e.governor_ki,
            fuel_rated,
            prop_speed_rated: engine_speed_rated / e.gear_ratio,
            thrust_k: cfg.water_density_kg_m3 * p.diameter_m.powi(4),
            torque_k: cfg.water_density_kg_m3 * p.diameter_m.powi(5) / p.relative_rotative_efficiency,
            advance_k: (1.0 - p.wake_fraction) / p.diameter_m,
            shaft_k: e.transmission_efficiency * e.gear_ratio,
            inv_inertia: 1.0 / (TAU * e.inertia_kg_m2),
            inv_speed_rated: e.gear_ratio / engine_speed_rated,
            delay_steps,
            ring: vec![0.0; n * (delay_steps + 1)],
            head: 0,
            tripped: [false; MAX_UNITS],
        }
    }

    /// Trips unit `i` (a drive or breaker trip): from now on it delivers no thrust and its
    /// propeller is held at rest, whatever it is asked for. The caller zeroes its states.
    pub fn trip(&mut self, i: usize) {
        self.tripped[i] = true;
    }

    /// Whether unit `i` has tripped.
    pub fn is_tripped(&self, i: usize) -> bool {
        self.tripped[i]
    }

    /// Steady bollard thrust (N) of one unit at full fuel (J = 0, u = 1): the shaft balance
    /// M_b η_trm i_gb = M_p (eqs. 15–17) with M_b the rated torque, or the rated power over the
    /// engine speed above rated speed (eq. 11's limits); T = ρ D⁴ K_T(0) n² (eq. 13). The
    /// capacity a unit's utilisation is measured against.
    pub fn bollard_thrust(&self) -> f64 {
        let q0 = self.torque_k * self.k_qb;
        // Torque-limited: n² = M_rated η i / (ρ D⁵ K_Q(0) / η_R).
        let mut n = (self.torque_rated * self.shaft_k / q0).sqrt();
        if n * self.gear_ratio > self.engine_speed_rated {
            // Power-limited: (P / (2π n i)) η i = q0 n² ⇒ n³ = P η / (2π q0).
            n = (self.power_rated * self.shaft_k / (TAU * self.gear_ratio * q0)).cbrt();
        }
        self.thrust_k * self.k_tb * n * n
    }

    pub fn len(&self) -> usize {
        self.units.len()
    }

    pub fn is_empty(&self) -> bool {
        self.units.is_empty()
    }

    /// Pushes this step's demands (N) into the delay line and writes the delayed demands that
    /// act during the step into `out`.
    pub fn delay(&mut self, demands: &[f64], out: &mut [f64]) {
        let n = self.len();
        let slots = self.delay_steps + 1;
        self.ring[self.head * n..(self.head + 1) * n].copy_from_slice(demands);
        let oldest = (self.head + 1) % slots;
        out.copy_from_slice(&self.ring[oldest * n..(oldest + 1) * n]);
        self.head = oldest;
    }

    /// Delayed demands that the next step will act on if the demand does not change (the oldest
    /// entry after this step's push): for logging without advancing the line.
    pub fn pending(&self, out: &mut [f64]) {
        let n = self.len();
        let slots = self.delay_steps + 1;
        let next = (self.head + 1) % slots;
        out.copy_from_slice(&self.ring[next * n..(next + 1) * n]);
    }

    /// Propeller speed (rev/s) that gives thrust `t` (N) at bollard (J = 0): the governor's
    /// reference.
    pub fn speed_for_thrust(&self, t: f64) -> f64 {
        t.signum() * (t.abs() / (self.rho * self.diameter.powi(4) * self.k_tb)).sqrt()
    }

    /// Thrust (N) and propeller torque (N m) at speed n (rev/s) with inflow speed `v_in` (m/s)
    /// along the thrust axis.
    #[inline]
    /// (Eqs. 7–8 with J = (1 − w) V_A / (|n| D) clamped to [0, J_max]: T = ρ D⁴ K_T n|n|,
    /// Q = ρ D⁵ K_Q n|n| / η_R, with the constants formed once.)
    pub fn thrust_torque(&self, n: f64, v_in: f64) -> (f64, f64) {
        let an = n.abs();
        let j = if an > 1e-6 {
            (n.signum() * self.advance_k * v_in / an).clamp(0.0, J_MAX)
        } else {
            0.0
        };
        let kt = self.k_ta * j + self.k_tb;
        let kq = self.k_qa * j + self.k_qb;
        let nn = n * an;
        (self.thrust_k * nn * kt, self.torque_k * nn * kq)
    }

    /// Engine torque (N m) for fuel index u at engine speed n_e (rev/s): eq. 11 with m_f = |u|
    /// m_f,rated, i.e. |u| times the rated torque, limited to the rated power.
    #[inline]
    fn engine_torque(&self, u: f64, n_e: f64) -> f64 {
        let m = u * self.torque_rated;
        let limit = if n_e.abs() > self.engine_speed_rated {
            self.power_rated / (TAU * n_e.abs())
        } else {
            self.torque_rated
        };
        m.clamp(-limit, limit)
    }

    /// Inflow speed (m/s) along unit `i`'s thrust axis for the body's velocity through the water
    /// ν_r = ν − ν_c (the advance speed V_A of J = V_A / (|n| D), wake fraction applied after).
    fn inflow(&self, i: usize, nu: &Vec6) -> f64 {
        let p = &self.units[i].position;
        match self.units[i].kind {
            ThrusterKind::Propeller => nu[0] - nu[5] * p.y,
            ThrusterKind::Tunnel => nu[1] + nu[5] * p.x,
        }
    }

    /// Derivative of every unit's states `x` (n, governor integral per unit) for delayed
    /// demands `demand` (N) at velocity through the water `nu` (ν_r, body axes); returns the total
    /// thrust load (body axes, N and N m) and writes each unit's output.
    pub fn derivative(&self, nu: &Vec6, demand: &[f64], x: &[f64], dx: &mut [f64], out: &mut [UnitOutput]) -> Vec6 {
        let mut refs = [0.0; MAX_UNITS];
        let n = self.len();
        self.speed_refs(demand, &mut refs[..n]);
        self.derivative_at(nu, &refs[..n], x, dx, out)
    }

    /// The governors' speed references (rev/s) for the delayed demands (N), one per unit:
    /// [`Propulsion::speed_for_thrust`], fixed while the demand is.
    pub fn speed_refs(&self, demand: &[f64], out: &mut [f64]) {
        for (r, &d) in out.iter_mut().zip(demand) {
            *r = self.speed_for_thrust(d);
        }
    }

    /// [`Propulsion::derivative`] with the speed references `n_ref` (rev/s) of
    /// [`Propulsion::speed_refs`] at hand (the same bits).
    #[inline(always)]
    pub fn derivative_at(&self, nu: &Vec6, n_ref: &[f64], x: &[f64], dx: &mut [f64], out: &mut [UnitOutput]) -> Vec6 {
        let mut tau = Vec6::zeros();
        for i in 0..self.len() {
            if self.tripped[i] {
                dx[2 * i] = 0.0;
                dx[2 * i + 1] = 0.0;
                out[i] = UnitOutput::default();
                continue;
            }
            let (n, integ) = (x[2 * i], x[2 * i + 1]);
            let n_ref = n_ref[i];
            let e = (n_ref - n) * self.inv_speed_rated;
            let raw = self.gov_kp * e + self.gov_ki * integ;
            let u = raw.clamp(-1.0, 1.0);
            // Anti-windup: stop integrating when saturated and the error pushes further out.
            let windup = (raw > 1.0 && e > 0.0) || (raw < -1.0 && e < 0.0);
            let n_e = n * self.gear_ratio;
            let m_b = self.engine_torque(u, n_e);
            let (thrust, m_p) = self.thrust_torque(n, self.inflow(i, nu));
            dx[2 * i] = (m_b * self.shaft_k - m_p) * self.inv_inertia;
            dx[2 * i + 1] = if windup { 0.0 } else { e };
            let p = &self.units[i].position;
            let f = match self.units[i].kind {
                ThrusterKind::Propeller => Vec3::new(thrust, 0.0, 0.0),
                ThrusterKind::Tunnel => Vec3::new(0.0, thrust, 0.0),
            };
            let m = p.cross(&f);
            tau += Vec6::new(f.x, f.y, f.z, m.x, m.y, m.z);
            out[i] = UnitOutput {
                speed: n,
                thrust,
                engine_torque: m_b,
                fuel_index: u,
            };
        }
        tau
    }

    /// The thruster configuration matrix T (3 × units): columns [1, 0, −y] for a propeller and
    /// [0, 1, x] for a tunnel thruster, so that [X, Y, N] = T f.
    pub fn configuration(&self) -> nalgebra::DMatrix<f64> {
        nalgebra::DMatrix::from_fn(3, self.len(), |r, c| {
            let p = &self.units[c].position;
            match (self.units[c].kind, r) {
                (ThrusterKind::Propeller, 0) => 1.0,
                (ThrusterKind::Propeller, 2) => -p.y,
                (ThrusterKind::Tunnel, 1) => 1.0,
                (ThrusterKind::Tunnel, 2) => p.x,
                _ => 0.0,
            }
        })
    }
}
