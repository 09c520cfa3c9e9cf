//! Level 1 static capability (DNV-ST-0111 Level 1 style): in each direction, the mean wind,
//! mean wave drift and current loads at the set-point, plus the crane's mean horizontal load at
//! full load, against the thrust the DP's own allocation gives each unit; the limiting wind speed
//! is where the most loaded unit reaches its bollard thrust.

use super::CapabilityError;
use super::environment::{EnvRow, EnvTable, GAMMA};
use dp_config::ScenarioBundle;
use dp_model::Vec3;
use dp_model::control::Allocation;
use dp_model::crane::CraneModel;
use dp_model::env::{flow_velocity_body, relative_wave_heading, wave_travel_direction};
use dp_model::plant::{Plant, VesselData};
use dp_model::vessel::VesselModel;
use dp_model::waves::{Jonswap, WaveComponents, WaveLoads};
use dp_model::wind::{WindLoadModel, relative_wind};
use dp_model::{Vec6, math::Mat3};
use serde::{Deserialize, Serialize};

/// Frequency intervals of the spectral mean drift (midpoint rule over the waves' range).
const DRIFT_INTERVALS: usize = 600;

/// Static bisection tolerance on the wind speed (m/s).
pub const STATIC_TOLERANCE_M_S: f64 = 1e-3;

/// What the static balance needs of a vessel and scenario.
pub struct StaticModel {
    wind: WindLoadModel,
    vessel: VesselModel,
    data: VesselData,
    omega_range: [f64; 2],
    /// The crane's mean horizontal load at full load at the set-point (level frame: N, N, N m).
    pub crane: Vec3,
    /// Set-point heading (rad).
    psi: f64,
    /// Each unit's bollard thrust (N).
    pub capacity: Vec<f64>,
    /// Configuration matrix T (3 × units).
    config: nalgebra::DMatrix<f64>,
    /// The vessel file's allocation B_TA.
    intact: Allocation,
}

/// The static answer in one direction.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StaticResult {
    pub case: String,
    pub direction_deg: f64,
    /// Limiting wind speed (m/s); the table's top if held there.
    pub limit_m_s: f64,
    /// The unit that reaches its capacity first ("none" if held at the table's top).
    pub limiting_unit: String,
    /// Required thrust per unit at the limit, as a fraction of its capacity.
    pub utilisation: Vec<f64>,
}

impl StaticModel {
    pub fn new(bundle: &ScenarioBundle, data: &VesselData) -> Result<Self, CapabilityError> {
        let plant = Plant::new(&bundle.scenario, &bundle.vessel, data).map_err(CapabilityError::Model)?;
        let s = &bundle.scenario;
        let crane = match plant.crane() {
            Some(c) if s.crane.max_load_t > 0.0 => {
                let levelled = s.ballast.enabled && bundle.vessel.ballast.is_some();
                static_crane_load(
                    plant.vessel(),
                    c,
                    s.crane.max_load_t * 1000.0 * plant.vessel().g,
                    s,
                    levelled,
                )
            }
            _ => Vec3::zeros(),
        };
        let p = plant.propulsion();
        Ok(Self {
            wind: plant.wind_model().clone(),
            vessel: plant.vessel().clone(),
            data: data.clone(),
            omega_range: s
                .environment
                .waves
                .as_ref()
                .map_or([0.25, 3.0], |w| w.omega_range_rad_s),
            crane,
            psi: s.controller.setpoint[2],
            capacity: vec![p.bollard_thrust(); p.len()],
            config: p.configuration(),
            intact: Allocation::new(&bundle.vessel.propulsion.allocation),
        })
    }

    /// The allocation of a case: the vessel's, or without the lost unit.
    pub fn allocation(&self, lost: Option<usize>) -> Allocation {
        match lost {
            Some(i) => self.intact.without(&self.config, i),
            None => self.intact.clone(),
        }
    }

    /// Mean environmental load (body axes, surge N, sway N, yaw N m) at the set-point for
    /// wind, waves and current all from `direction_deg` relative to the heading, with `env`.
    pub fn environment(&self, direction_deg: f64, env: &EnvRow) -> Result<Vec3, CapabilityError> {
        let from = self.psi + direction_deg.to_radians();
        let mut tau = Vec6::zeros();
        if env.wind_m_s > 0.0 {
            let (v, gamma) = relative_wind(env.wind_m_s, from, 0.0, 0.0, self.psi);
            tau += self.wind.load(v, gamma);
        }
        if env.hs_m > 0.0 {
            tau += self.drift(from, env)?;
        }
        if env.current_m_s > 0.0 {
            let v = flow_velocity_body(env.current_m_s, from, 0.0, 0.0, self.psi);
            let nu_r = -Vec6::new(v.x, v.y, v.z, 0.0, 0.0, 0.0);
            tau += self.vessel.current_force(&Vec6::zeros(), &nu_r);
        }
        Ok(Vec3::new(tau[0], tau[1], tau[5]))
    }

    /// Spectral mean drift E[Σ D A²] = Σ D(ω_j, β) 2 S(ω_j) Δω over the waves' frequency range
    /// (midpoint rule, [`DRIFT_INTERVALS`]): the mean of the time domain's seeded realisations,
    /// evaluated with the same drift table and interpolation ([`WaveLoads`]).
    fn drift(&self, from: f64, env: &EnvRow) -> Result<Vec6, CapabilityError> {
        let spec = Jonswap {
            hs: env.hs_m,
            omega_p: std::f64::consts::TAU / env.tp_s,
            gamma: GAMMA,
        };
        let [lo, hi] = self.omega_range;
        let dw = (hi - lo) / DRIFT_INTERVALS as f64;
        let omega: Vec<f64> = (0..DRIFT_INTERVALS).map(|j| lo + (j as f64 + 0.5) * dw).collect();
        let comps = WaveComponents {
            amplitude: omega.iter().map(|&w| (2.0 * spec.density(w) * dw).sqrt()).collect(),
            phase: vec![0.0; omega.len()],
            omega,
            d_omega: dw,
        };
        let mut w = WaveLoads::new(&comps, 0.01, &self.data.force_rao, &self.data.drift, false, true)
            .map_err(CapabilityError::Model)?;
        w.set_heading(relative_wave_heading(wave_travel_direction(from), self.psi));
        Ok(w.drift())
    }

    /// Thrust demand of each unit as a fraction of its capacity for the allocation `a` holding
    /// `tau_env` and the crane's load: f = B (−τ_env − τ_crane).
    pub fn utilisation(&self, a: &Allocation, tau_env: &Vec3) -> Vec<f64> {
        let need = -(tau_env + self.crane_body());
        let mut f = vec![0.0; a.len()];
        a.allocate(&need, &mut f);
        f.iter().zip(&self.capacity).map(|(f, c)| f.abs() / c).collect()
    }

    /// The crane's level-frame load in body axes at the set-point (level heading: the same).
    fn crane_body(&self) -> Vec3 {
        self.crane
    }

    /// The limiting wind speed in one direction by bisection to [`STATIC_TOLERANCE_M_S`].
    pub fn limit(
        &self,
        case: &str,
        lost: Option<usize>,
        names: &[String],
        direction_deg: f64,
        table: &EnvTable,
    ) -> Result<StaticResult, CapabilityError> {
        let a = self.allocation(lost);
        let util = |v: f64| -> Result<Vec<f64>, CapabilityError> {
            Ok(self.utilisation(&a, &self.environment(direction_deg, &table.at(v))?))
        };
        let worst = |u: &[f64]| u.iter().copied().fold(0.0, f64::max);
        let top = table.max_wind();
        let (mut lo, mut hi) = (0.0, top);
        let at_top = util(top)?;
        let limit = if worst(&at_top) <= 1.0 {
            top
        } else if worst(&util(0.0)?) > 1.0 {
            0.0
        } else {
            while hi - lo > STATIC_TOLERANCE_M_S {
                let mid = 0.5 * (lo + hi);
                if worst(&util(mid)?) <= 1.0 {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            lo
        };
        let u = util(limit)?;
        let limiting_unit = if limit >= top {
            "none".to_string()
        } else {
            let u_hi = util(hi.max(limit + STATIC_TOLERANCE_M_S))?;
            let k = (0..u_hi.len())
                .max_by(|&i, &j| u_hi[i].total_cmp(&u_hi[j]))
                .unwrap_or(0);
            names.get(k).cloned().unwrap_or_default()
        };
        Ok(StaticResult {
            case: case.to_string(),
            direction_deg,
            limit_m_s: limit,
            limiting_unit,
            utilisation: u,
        })
    }
}

/// The crane's mean horizontal load (level frame: N, N, N m) with the wire at tension `force`
/// (N) and the vessel at the set-point in its static attitude: heave, roll and pitch from
/// G η = τ_crane (the hydrostatic restoring matrix, iterated with the wire's direction), or only
/// heave when the ballast system levels the vessel (its steady state: no heel, no trim).
pub fn static_crane_load(
    vessel: &VesselModel,
    crane: &CraneModel,
    force: f64,
    s: &dp_config::Scenario,
    levelled: bool,
) -> Vec3 {
    let sp = s.controller.setpoint;
    let mut eta = Vec6::new(sp[0], sp[1], 0.0, 0.0, 0.0, sp[2]);
    let g = &vessel.g_restoring;
    let k = Mat3::new(
        g[(2, 2)],
        g[(2, 3)],
        g[(2, 4)],
        g[(3, 2)],
        g[(3, 3)],
        g[(3, 4)],
        g[(4, 2)],
        g[(4, 3)],
        g[(4, 4)],
    );
    let inv = k.try_inverse().unwrap_or_else(Mat3::zeros);
    // The wire at a pose with the unstretched length that gives the tension `force` (at rest).
    let held = |eta: &Vec6| {
        let length = crane.wire(eta, &Vec6::zeros(), f64::INFINITY, 0.0).length;
        crane.wire(eta, &Vec6::zeros(), length - force / crane.wire_stiffness, 0.0)
    };
    for _ in 0..20 {
        let wire = held(&eta);
        let x = inv * Vec3::new(wire.load[2], wire.load[3], wire.load[4]);
        eta[2] = x[0];
        if !levelled {
            eta[3] = x[1];
            eta[4] = x[2];
        }
    }
    held(&eta).horizontal
}
