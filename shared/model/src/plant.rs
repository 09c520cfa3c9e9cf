//! The plant: vessel, environment, crane and propulsion integrated together with a fixed-step
//! RK4 (default 0.01 s). One state vector holds η, ν, the fluid-memory states, the winch and the
//! propulsion; exogenous inputs (wave phasors, wind speed and direction, the delayed thrust
//! demand, the wave heading) are fixed at the start of each step. Deterministic for a seed.

use crate::ballast::{BALLAST_STATES, BallastModel, BallastOutput};
use crate::crane::{CraneModel, WINCH_STATES, WireState};
use crate::env::{flow_velocity_body, flow_velocity_ned, relative_wave_heading, wave_travel_direction};
use crate::math::{Attitude, Mat3, Vec3, Vec6, eta_dot_with};
use crate::observer::CraneGeometry;
use crate::propulsion::{Propulsion, UNIT_STATES, UnitOutput};
use crate::rng::{Stream, stream};
use crate::vessel::VesselModel;
use crate::waves::{Jonswap, WaveComponents, WaveLoads};
use crate::wind::{WindField, WindLoadModel, relative_wind, relative_wind_velocity};
use dp_config::data::{DataDir, HydroData, RaoTable, WindCoefficients};
use dp_config::scenario::ObserverSetup;
use dp_config::{ConfigError, Scenario, Vessel};
use rand_chacha::ChaCha8Rng;

pub use crate::propulsion::MAX_UNITS;

/// The vessel's data files, read and checked.
#[derive(Debug, Clone)]
pub struct VesselData {
    pub hydro: HydroData,
    pub force_rao: RaoTable,
    pub drift: RaoTable,
    pub wind: WindCoefficients,
}

impl VesselData {
    pub fn load(dir: &DataDir, vessel: &Vessel) -> Result<Self, ConfigError> {
        let d = &vessel.data;
        let hydro = HydroData::load(&dir.file(&d.hydro))?;
        let force_rao = RaoTable::load(&dir.file(&d.force_rao), 6, true)?;
        let drift = RaoTable::load(&dir.file(&d.wave_drift), 3, false)?;
        let wind = WindCoefficients::load(&dir.file(&d.wind_coefficients), &vessel.wind.blendermann_type)?;
        Ok(Self {
            hydro,
            force_rao,
            drift,
            wind,
        })
    }
}

/// Every load on the vessel at one instant, body axes about the body origin (N, N m).
/// `#[repr(C)]`: part of the truth payload (`dp.v2.Truth`) as it is.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
#[repr(C)]
pub struct Loads {
    pub wind: Vec6,
    pub wave1: Vec6,
    pub wave2: Vec6,
    pub current: Vec6,
    pub crane: Vec6,
    pub thrust: Vec6,
    pub external: Vec6,
    /// Weight couple of the ballast water moved by the levelling system (roll, pitch, N m).
    pub ballast: Vec6,
    /// Horizontal crane load in the level (yaw-only) frame: X, Y (N), N about the vertical (N m).
    pub crane_horizontal: Vec3,
}

/// A constant extra load for analyses and tests: a body-axes load plus a force of fixed
/// earth-frame direction acting at a body point.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ExternalLoad {
    pub body: Vec6,
    pub ned_force: Vec3,
    pub ned_point: Vec3,
}

/// What the plant shows at one instant: the truth every other part is compared with.
/// `#[repr(C)]`: the body of the truth payload (`dp.v2.Truth`), sent as it is.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
#[repr(C)]
pub struct PlantOutput {
    /// Time (s).
    pub t: f64,
    /// Pose η = [x, y, z, φ, θ, ψ] (m, rad), earth frame.
    pub eta: Vec6,
    /// Velocity ν = [u, v, w, p, q, r] (m/s, rad/s), body frame.
    pub nu: Vec6,
    pub loads: Loads,
    /// Wire tension F (N), geometric length l and unstretched length l_ini (m).
    pub tension: f64,
    pub wire_length: f64,
    pub wire_unstretched: f64,
    /// Hoist force demanded by the load profile (N).
    pub tension_demand: f64,
    /// Per unit: the delayed demand it acts on (N) and what it does.
    pub unit_demand: [f64; MAX_UNITS],
    pub units: [UnitOutput; MAX_UNITS],
    /// Units in use (the first `n_units` of `units`).
    pub n_units: u64,
    /// The ballast levelling system (zeros without one).
    pub ballast: BallastOutput,
    /// The true wind at the ship: speed (m/s) and the compass direction it comes from (rad);
    /// zeros without wind.
    pub wind: [f64; 2],
}

/// Offsets of the parts of the state vector.
#[derive(Debug, Clone, Copy)]
struct Layout {
    memory: usize,
    winch: usize,
    prop: usize,
    ballast: usize,
    len: usize,
}

#[derive(Debug, Clone)]
pub struct Plant {
    dt: f64,
    step: u64,
    vessel: VesselModel,
    waves: Option<WaveLoads>,
    wave_travel: f64,
    /// First-order wave loads at the stage times of the current step.
    stage_wave: [Vec6; 3],
    wind_model: WindLoadModel,
    wind: Option<WindField>,
    wind_rng: ChaCha8Rng,
    step_wind: [f64; 2],
    /// The wind's NED velocity (m/s) of `step_wind`, fixed for the step.
    step_wind_ned: Vec3,
    current: Option<(f64, f64)>,
    /// The current's NED velocity (m/s), constant.
    current_ned: Vec3,
    crane: Option<CraneModel>,
    ballast: Option<BallastModel>,
    propulsion: Propulsion,
    demand: [f64; MAX_UNITS],
    /// The governors' speed references for `demand` (rev/s), fixed for the step.
    speed_ref: [f64; MAX_UNITS],
    external: ExternalLoad,
    layout: Layout,
    x: Vec<f64>,
    k: [Vec<f64>; 4],
    tmp: Vec<f64>,
    scratch_units: [UnitOutput; MAX_UNITS],
    /// The scenario's actuator failure: the unit's index and the step at which it trips.
    failure: Option<(usize, u64)>,
}

impl Plant {
    /// Builds the plant of a scenario with its vessel and data, at rest at the set-point.
    pub fn new(scenario: &Scenario, vessel: &Vessel, data: &VesselData) -> Result<Self, crate::ModelError> {
        let dt = scenario.rates.plant_dt();
        let mut model =
            VesselModel::new(&data.hydro, vessel.hydrodynamics)?.with_observer_model(vessel.observer_model.as_ref());
        if scenario.plant.drop_heave_pitch_coupling {
            model.g_restoring[(2, 4)] = 0.0;
            model.g_restoring[(4, 2)] = 0.0;
        }
        let env = &scenario.environment;
        let mut wave_travel = 0.0;
        let waves = match &env.waves {
            Some(w) if w.hs_m > 0.0 => {
                let spec = Jonswap {
                    hs: w.hs_m,
                    omega_p: w.omega_p_rad_s,
                    gamma: w.gamma,
                };
                let mut rng = stream(scenario.seed, Stream::Waves);
                let comps = WaveComponents::realise(
                    &spec,
                    w.components,
                    w.omega_range_rad_s[0],
                    w.omega_range_rad_s[1],
                    &mut rng,
                );
                let loads = WaveLoads::new(&comps, dt, &data.force_rao, &data.drift, w.first_order, w.drift)?;
                wave_travel = wave_travel_direction(w.from_deg.to_radians());
                Some(loads)
            }
            _ => None,
        };
        let wind = env.wind.as_ref().map(|w| {
            let mut rng = stream(scenario.seed, Stream::Gusts);
            WindField::new(w, dt, &mut rng)
        });
        let current = env
            .current
            .as_ref()
            .filter(|c| c.speed_m_s > 0.0)
            .map(|c| (c.speed_m_s, c.from_deg.to_radians()));
        let sp = scenario.controller.setpoint;
        let crane = scenario
            .crane
            .enabled
            .then(|| CraneModel::new(&vessel.crane, vessel.crane_tip_m(), &scenario.crane, model.g, sp));
        let propulsion = Propulsion::new(&vessel.propulsion, dt);
        if propulsion.len() > MAX_UNITS {
            return Err(crate::ModelError::TooManyUnits {
                units: propulsion.len(),
                max: MAX_UNITS,
            });
        }
        let ballast = match (&vessel.ballast, scenario.ballast.enabled) {
            (Some(b), true) => Some(BallastModel::new(
                b,
                Vec3::from(vessel.crane_tip_m()),
                model.g,
                model.g_restoring[(3, 3)],
                model.g_restoring[(4, 4)],
            )),
            _ => None,
        };
        let failure = match &scenario.failure {
            Some(f) => {
                let i = propulsion
                    .units
                    .iter()
                    .position(|u| u.name == f.unit)
                    .ok_or_else(|| crate::ModelError::UnknownUnit(f.unit.clone()))?;
                Some((i, (f.at_s / dt).round() as u64))
            }
            None => None,
        };
        let n_mem = model.memory_states();
        let prop = 12 + n_mem + WINCH_STATES;
        let layout = Layout {
            memory: 12,
            winch: 12 + n_mem,
            prop,
            ballast: prop + UNIT_STATES * propulsion.len(),
            len: prop + UNIT_STATES * propulsion.len() + BALLAST_STATES,
        };
        let mut x = vec![0.0; layout.len];
        x[0] = sp[0];
        x[1] = sp[1];
        x[5] = sp[2];
        if let Some(c) = &crane {
            x[layout.winch..layout.winch + WINCH_STATES].copy_from_slice(&c.initial_state());
        }
        Ok(Self {
            dt,
            step: 0,
            vessel: model,
            waves,
            wave_travel,
            stage_wave: [Vec6::zeros(); 3],
            wind_model: WindLoadModel {
                coeff: data.wind,
                areas: vessel.wind.clone(),
            },
            wind,
            wind_rng: stream(scenario.seed, Stream::WindVariation),
            step_wind: [0.0; 2],
            step_wind_ned: Vec3::zeros(),
            current_ned: current.map_or(Vec3::zeros(), |(speed, from)| flow_velocity_ned(speed, from)),
            current,
            crane,
            ballast,
            propulsion,
            demand: [0.0; MAX_UNITS],
            speed_ref: [0.0; MAX_UNITS],
            external: ExternalLoad::default(),
            layout,
            k: [
                vec![0.0; layout.len],
                vec![0.0; layout.len],
                vec![0.0; layout.len],
                vec![0.0; layout.len],
            ],
            tmp: vec![0.0; layout.len],
            x,
            scratch_units: [UnitOutput::default(); MAX_UNITS],
            failure,
        })
    }

    /// Trips the failing unit when its step has come: no thrust from then on, its propeller
    /// stopped and its governor emptied (docs/capability.md, "Actuator failure").
    fn apply_failure(&mut self) {
        if let Some((i, at)) = self.failure
            && self.step >= at
            && !self.propulsion.is_tripped(i)
        {
            self.propulsion.trip(i);
            let k = self.layout.prop + UNIT_STATES * i;
            self.x[k] = 0.0;
            self.x[k + 1] = 0.0;
        }
    }

    pub fn vessel(&self) -> &VesselModel {
        &self.vessel
    }

    pub fn crane(&self) -> Option<&CraneModel> {
        self.crane.as_ref()
    }

    /// The crane as the observer knows it: tip r_ct in body axes and the initial wire length
    /// l0 (eq. 33), if the scenario has a crane.
    pub fn crane_geometry(&self) -> Option<CraneGeometry> {
        self.crane.as_ref().map(|c| CraneGeometry {
            tip: c.tip_body,
            l0: c.initial_length,
        })
    }

    /// The low-frequency 3-DOF model (M, D) an estimator of this vessel uses: the vessel's
    /// surge–sway–yaw mass (kg, kg m²) and damping (N s/m, N m s) scaled by the scenario's
    /// observer set-up (the uncertainty case uses 0.5).
    pub fn observer_model(&self, setup: &ObserverSetup) -> (Mat3, Mat3) {
        (
            self.vessel.dp_mass * setup.mass_scale,
            self.vessel.dp_damping * setup.damping_scale,
        )
    }

    /// The design (nominal, unscaled) 3-DOF inertia of the vessel (kg, kg m²): what
    /// mass-scaled observer gains are scaled with, whatever the observer's model error.
    pub fn nominal_observer_mass(&self) -> Mat3 {
        self.vessel.dp_mass
    }

    pub fn propulsion(&self) -> &Propulsion {
        &self.propulsion
    }

    pub fn waves(&self) -> Option<&WaveLoads> {
        self.waves.as_ref()
    }

    /// Simulated time (s).
    pub fn time(&self) -> f64 {
        self.step as f64 * self.dt
    }

    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// Sets pose and velocity (free-decay tests, warm starts).
    pub fn set_motion(&mut self, eta: &Vec6, nu: &Vec6) {
        self.x[0..6].copy_from_slice(eta.as_slice());
        self.x[6..12].copy_from_slice(nu.as_slice());
    }

    /// A constant extra load, e.g. a vertical point load for a static check.
    pub fn set_external_load(&mut self, load: ExternalLoad) {
        self.external = load;
    }

    /// Sets the propeller speeds (rev/s) directly, e.g. to start in a steady state.
    pub fn set_unit_speeds(&mut self, speeds: &[f64]) {
        for (i, n) in speeds.iter().enumerate() {
            self.x[self.layout.prop + UNIT_STATES * i] = *n;
        }
    }

    pub fn eta(&self) -> Vec6 {
        Vec6::from_column_slice(&self.x[0..6])
    }

    pub fn nu(&self) -> Vec6 {
        Vec6::from_column_slice(&self.x[6..12])
    }

    /// Fixes the exogenous inputs for the step that starts now: the wave heading, the
    /// first-order wave loads at the stage times, and the wind speed and direction.
    fn prepare(&mut self) {
        if let Some(w) = &mut self.waves {
            w.set_heading(relative_wave_heading(self.wave_travel, self.x[5]));
            self.stage_wave = w.stage_loads();
        }
        if let Some(f) = &self.wind {
            let (speed, from) = f.now();
            self.step_wind = [speed, from];
            self.step_wind_ned = flow_velocity_ned(speed, from);
        }
    }

    /// Advances the exogenous inputs to the end of the step.
    fn advance_inputs(&mut self) {
        if let Some(w) = &mut self.waves {
            w.advance();
        }
        if let Some(f) = &mut self.wind {
            f.step(&mut self.wind_rng);
        }
    }

    /// ẋ at time t for state x with the wave loads of RK4 stage time `stage` (0: t, 1: t + h/2,
    /// 2: t + h). Returns the loads and the wire state.
    fn derivative(
        &self,
        stage: usize,
        t: f64,
        x: &[f64],
        dx: &mut [f64],
        units: &mut [UnitOutput],
    ) -> (Loads, Option<WireState>, BallastOutput) {
        let eta = Vec6::from_column_slice(&x[0..6]);
        let nu = Vec6::from_column_slice(&x[6..12]);
        // One sin_cos per Euler angle for every rotation below (kinematics, current, external
        // load, wind, crane, buoyancy): the same expressions as before, so the same bits.
        let att = Attitude::of(&eta);
        let r_nb = att.rot_nb();
        dx[0..6].copy_from_slice(eta_dot_with(&nu, &att, &r_nb).as_slice());
        let nu_c = match self.current {
            Some(_) => {
                // flow_velocity_body: R_nbᵀ v_c,NED.
                let v = r_nb.transpose() * self.current_ned;
                Vec6::new(v.x, v.y, v.z, 0.0, 0.0, 0.0)
            }
            None => Vec6::zeros(),
        };
        let nu_r = nu - nu_c;
        let ly = self.layout;
        let mu = match &self.vessel.memory {
            Some(m) => m.derivative(&x[ly.memory..ly.winch], &nu, &mut dx[ly.memory..ly.winch]),
            None => Vec6::zeros(),
        };
        let mut loads = Loads::default();
        let ext = &self.external;
        loads.external = ext.body;
        if ext.ned_force != Vec3::zeros() {
            let f = r_nb.transpose() * ext.ned_force;
            let m = ext.ned_point.cross(&f);
            loads.external += Vec6::new(f.x, f.y, f.z, m.x, m.y, m.z);
        }
        if self.current.is_some() {
            loads.current = self.vessel.current_force(&nu, &nu_r);
        }
        if self.wind.is_some() {
            let rw = relative_wind_velocity(&self.step_wind_ned, nu[0], nu[1], &att.rot_z());
            loads.wind = self.wind_model.load_relative(rw);
        }
        if let Some(w) = &self.waves {
            loads.wave1 = self.stage_wave[stage];
            loads.wave2 = w.drift();
        }
        let wire = match &self.crane {
            Some(c) => {
                let s = c.derivative_with(
                    t,
                    &eta,
                    &nu,
                    &x[ly.winch..ly.prop],
                    &mut dx[ly.winch..ly.prop],
                    &att,
                    &r_nb,
                );
                loads.crane = s.load;
                loads.crane_horizontal = s.horizontal;
                Some(s)
            }
            None => {
                dx[ly.winch..ly.prop].fill(0.0);
                None
            }
        };
        let n = self.propulsion.len();
        // Propeller and tunnel inflow from the velocity through the water (ν_r).
        loads.thrust = self.propulsion.derivative_at(
            &nu_r,
            &self.speed_ref[..n],
            &x[ly.prop..ly.ballast],
            &mut dx[ly.prop..ly.ballast],
            units,
        );
        // Ballast levelling on the winch's measured tension (its load cell) and the trim.
        let ballast = match &self.ballast {
            Some(b) => {
                let tension = wire.map_or(0.0, |w| w.tension);
                let (m, out) = b.derivative(&eta, tension, &x[ly.ballast..ly.len], &mut dx[ly.ballast..ly.len]);
                loads.ballast = m;
                out
            }
            None => {
                dx[ly.ballast..ly.len].fill(0.0);
                BallastOutput::default()
            }
        };
        // Eq. 1: M ν̇ = τ_hydro + τ_wind + τ_wave + τ_crane + τ_thr; the current acts through
        // ν_r inside τ_hydro, by the quadratic hull drag and the Munk term (its share is
        // reported as `loads.current`).
        let tau = self.vessel.hydro_force_with(&eta, &nu, &nu_r, &mu, &att)
            + loads.wind
            + loads.wave1
            + loads.wave2
            + loads.crane
            + loads.thrust
            + loads.external
            + loads.ballast;
        dx[6..12].copy_from_slice((self.vessel.m_inv * tau).as_slice());
        (loads, wire, ballast)
    }

    /// One RK4 step of `dt` with the thrust demands (N) issued for this step (before the delay).
    pub fn step(&mut self, demands: &[f64]) {
        let n = self.propulsion.len();
        let t = self.time();
        self.apply_failure();
        self.prepare();
        let mut delayed = [0.0; MAX_UNITS];
        self.propulsion.delay(&demands[..n], &mut delayed[..n]);
        self.demand = delayed;
        self.propulsion.speed_refs(&delayed[..n], &mut self.speed_ref[..n]);
        let h = self.dt;
        let len = self.layout.len;
        let mut units = self.scratch_units;
        let mut k = std::mem::take(&mut self.k);
        let mut tmp = std::mem::take(&mut self.tmp);
        // The stage sums as zipped slices of one length: no bounds checks, so they vectorise.
        let stage = |tmp: &mut [f64], x: &[f64], k: &[f64], a: f64| {
            for ((t, x), k) in tmp[..len].iter_mut().zip(&x[..len]).zip(&k[..len]) {
                *t = x + a * k;
            }
        };
        self.derivative(0, t, &self.x, &mut k[0], &mut units);
        stage(&mut tmp, &self.x, &k[0], 0.5 * h);
        self.derivative(1, t + 0.5 * h, &tmp, &mut k[1], &mut units);
        stage(&mut tmp, &self.x, &k[1], 0.5 * h);
        self.derivative(1, t + 0.5 * h, &tmp, &mut k[2], &mut units);
        stage(&mut tmp, &self.x, &k[2], h);
        self.derivative(2, t + h, &tmp, &mut k[3], &mut units);
        let w = h / 6.0;
        let [k0, k1, k2, k3] = &k;
        for ((((x, a), b), c), d) in self.x[..len]
            .iter_mut()
            .zip(&k0[..len])
            .zip(&k1[..len])
            .zip(&k2[..len])
            .zip(&k3[..len])
        {
            *x += w * (a + 2.0 * b + 2.0 * c + d);
        }
        self.k = k;
        self.tmp = tmp;
        self.advance_inputs();
        self.step += 1;
    }

    /// The truth at the current time: state, every load, wire and thrusters. Advances nothing.
    pub fn output(&mut self) -> PlantOutput {
        let t = self.time();
        self.apply_failure();
        self.prepare();
        let n = self.propulsion.len();
        let mut pending = [0.0; MAX_UNITS];
        self.propulsion.pending(&mut pending[..n]);
        let saved = (self.demand, self.speed_ref);
        self.demand = pending;
        self.propulsion.speed_refs(&pending[..n], &mut self.speed_ref[..n]);
        let mut units = [UnitOutput::default(); MAX_UNITS];
        let mut dx = std::mem::take(&mut self.tmp);
        let (loads, wire, ballast) = self.derivative(0, t, &self.x, &mut dx, &mut units);
        self.tmp = dx;
        (self.demand, self.speed_ref) = saved;
        let ly = self.layout;
        PlantOutput {
            t,
            eta: self.eta(),
            nu: self.nu(),
            loads,
            tension: wire.map_or(0.0, |w| w.tension),
            wire_length: wire.map_or(0.0, |w| w.length),
            wire_unstretched: if self.crane.is_some() { self.x[ly.winch] } else { 0.0 },
            tension_demand: self.crane.as_ref().map_or(0.0, |c| c.profile.demand(t)),
            unit_demand: pending,
            units,
            n_units: n as u64,
            ballast,
            wind: self.step_wind,
        }
    }

    /// The vessel's wind load model: the coefficients and areas its designer knows.
    pub fn wind_model(&self) -> &WindLoadModel {
        &self.wind_model
    }

    /// The mean wind load at the current pose with the vessel at rest (body axes; zero without
    /// wind).
    pub fn mean_wind_load(&self) -> Vec6 {
        match &self.wind {
            Some(f) => {
                let (speed, from) = f.mean();
                let (v_rw, gamma) = relative_wind(speed, from, 0.0, 0.0, self.x[5]);
                self.wind_model.load(v_rw, gamma)
            }
            None => Vec6::zeros(),
        }
    }

    /// The mean environmental load at the current pose with the vessel at rest (body axes):
    /// mean wind, mean drift and current. Used to start the observer's bias and the DP
    /// integrator in a steady state.
    pub fn mean_environment_load(&mut self) -> Vec6 {
        self.prepare();
        let eta = self.eta();
        let mut tau = self.mean_wind_load();
        if let Some(w) = &self.waves {
            tau += w.drift();
        }
        if let Some((speed, from)) = self.current {
            let v = flow_velocity_body(speed, from, eta[3], eta[4], eta[5]);
            let nu_r = -Vec6::new(v.x, v.y, v.z, 0.0, 0.0, 0.0);
            tau += self.vessel.current_force(&Vec6::zeros(), &nu_r);
        }
        tau
    }
}
