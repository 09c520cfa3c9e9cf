//! The closed loop in one process — the reference runner. Per control tick k:
//!
//! 1. plant output at t_k (truth_k); 2. sensors sample it (meas_k);
//! 3. the observer steps with meas_k and the command of tick k−1 (τ_ctl,k−1);
//! 4. the controller computes τ_ctl,k from est_k (or from the truth) and allocates it;
//! 5. the plant advances from t_k to t_{k+1} with the demands of tick k.
//!
//! The thrust demands of tick k act from t_k (one tick of computation delay is not modelled
//! in the plant: the propulsion's own pure delay comes after it). `dp run` executes the same
//! steps in four processes in the same order; both write rows with [`crate::record`].

use crate::record::TickRecord;
use dp_config::ScenarioBundle;
use dp_config::scenario::{Feedback, FeedforwardMode};
use dp_model::Vec3;
pub use dp_model::control::Actuation;
use dp_model::control::{Allocation, Pid};
use dp_model::observer::{Divergence, Estimate, Observer};
use dp_model::plant::{MAX_UNITS, Plant, PlantOutput, VesselData};
use dp_model::sensors::{Measurement, Sensors};

/// Everything one run needs, built from a scenario bundle and the vessel data.
pub struct ClosedLoop {
    pub plant: Plant,
    pub sensors: Sensors,
    pub observer: Option<Observer>,
    pub controller: Option<Controller>,
    tick: u64,
    substeps: usize,
    control_dt: f64,
    last_tau: Vec3,
}

/// The controller process's part: PID, allocation and which feedback it uses.
pub struct Controller {
    pub pid: Pid,
    pub allocation: Allocation,
    pub feedback: Feedback,
}

impl Controller {
    /// One controller tick on the estimate (or the truth, by configuration).
    pub fn step(&mut self, truth: &PlantOutput, est: Option<&Estimate>, dt: f64) -> Actuation {
        let crane = est.map_or(Vec3::zeros(), |e| match self.pid.feedforward_mode() {
            FeedforwardMode::Full => e.crane,
            FeedforwardMode::Setpoint => e.crane_at_setpoint,
        });
        let (eta, nu) = match (self.feedback, est) {
            (Feedback::Estimate, Some(e)) => (e.eta, e.nu),
            _ => (
                Vec3::new(truth.eta[0], truth.eta[1], truth.eta[5]),
                Vec3::new(truth.nu[0], truth.nu[1], truth.nu[5]),
            ),
        };
        let command = self.pid.step(&eta, &nu, &crane, dt);
        let mut demands = [0.0; MAX_UNITS];
        self.allocation
            .allocate(&command.tau, &mut demands[..self.allocation.len()]);
        Actuation { command, demands }
    }
}

/// A run that cannot continue.
#[derive(Debug, Clone, PartialEq)]
pub enum LoopError {
    Diverged {
        tick: u64,
        t: f64,
        why: Divergence,
        estimate: Box<[f64; 12]>,
    },
}

impl std::fmt::Display for LoopError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            LoopError::Diverged { tick, t, why, estimate } => write!(
                f,
                "the observer diverged at tick {tick} (t = {t:.1} s): {why}; last state η̂ = [{:.3}, {:.3}, {:.4}], ν̂ = [{:.3}, {:.3}, {:.4}], b̂ = [{:.3e}, {:.3e}, {:.3e}]",
                estimate[0],
                estimate[1],
                estimate[2],
                estimate[3],
                estimate[4],
                estimate[5],
                estimate[6],
                estimate[7],
                estimate[8]
            ),
        }
    }
}

impl std::error::Error for LoopError {}

/// Builds the observer of a scenario (its model M, D scaled for the uncertainty case; its
/// mass-scaled gains scaled with the nominal M).
pub fn build_observer(bundle: &ScenarioBundle, plant: &Plant) -> Result<Option<Observer>, String> {
    let s = &bundle.scenario;
    if !s.observer.enabled {
        return Ok(None);
    }
    let (m, d) = plant.observer_model(&s.observer);
    Observer::new(
        &bundle.gains.resolve(),
        m,
        d,
        Vec3::from(s.controller.setpoint),
        plant.crane_geometry(),
    )
    .map(|o| Some(o.with_gain_mass(plant.nominal_observer_mass())))
}

pub use dp_model::math::dp3;

impl ClosedLoop {
    pub fn new(bundle: &ScenarioBundle, data: &VesselData, seed: u64) -> Result<Self, String> {
        let s = &bundle.scenario;
        let mut scenario = s.clone();
        scenario.seed = seed;
        let mut plant = Plant::new(&scenario, &bundle.vessel, data)?;
        let mut observer = build_observer(bundle, &plant)?;
        let tau_env = plant.mean_environment_load();
        let env = dp3(&tau_env);
        let psi0 = s.controller.setpoint[2];
        if let Some(o) = observer.as_mut()
            && s.observer.initialise_bias
        {
            o.set_bias(dp_model::math::initial_bias(&tau_env, psi0));
        }
        let controller = s.controller.enabled.then(|| {
            let mut pid = Pid::new(&s.controller);
            if s.controller.initialise_integrator {
                pid.initialise_integral(&env, psi0);
            }
            Controller {
                pid,
                allocation: Allocation::new(&bundle.vessel.propulsion.allocation),
                feedback: s.controller.feedback,
            }
        });
        Ok(Self {
            plant,
            sensors: Sensors::new(&s.sensors, seed),
            observer,
            controller,
            tick: 0,
            substeps: s.rates.substeps(),
            control_dt: s.rates.control_dt(),
            last_tau: Vec3::zeros(),
        })
    }

    pub fn tick_index(&self) -> u64 {
        self.tick
    }

    /// Plant sub-steps per control tick.
    pub fn substeps(&self) -> usize {
        self.substeps
    }

    /// Control step (s): sensors, observer and controller.
    pub fn control_dt(&self) -> f64 {
        self.control_dt
    }

    /// Sensor sample of a truth (the sensors process's step).
    pub fn sense(sensors: &mut Sensors, truth: &PlantOutput) -> Measurement {
        let e = &truth.eta;
        sensors.sample(e[0], e[1], e[5], e[3], e[4], truth.tension)
    }

    /// Observer step with the divergence turned into a loop error (the observer process's step).
    pub fn observe(
        observer: &mut Observer,
        meas: &Measurement,
        tau_prev: &Vec3,
        dt: f64,
        tick: u64,
        t: f64,
    ) -> Result<Estimate, LoopError> {
        observer.step(meas, tau_prev, dt).map_err(|why| {
            let (_, eta) = observer.wave_state();
            let mut s = [0.0; 12];
            s[..3].copy_from_slice(eta.as_slice());
            LoopError::Diverged {
                tick,
                t,
                why,
                estimate: Box::new(s),
            }
        })
    }

    /// One control tick: returns the row of tick k and advances the plant to tick k + 1.
    pub fn tick(&mut self) -> Result<TickRecord, LoopError> {
        let truth = self.plant.output();
        let meas = Self::sense(&mut self.sensors, &truth);
        let est = match self.observer.as_mut() {
            Some(o) => Some(Self::observe(
                o,
                &meas,
                &self.last_tau,
                self.control_dt,
                self.tick,
                truth.t,
            )?),
            None => None,
        };
        let act = match self.controller.as_mut() {
            Some(c) => c.step(&truth, est.as_ref(), self.control_dt),
            None => Actuation::default(),
        };
        let record = TickRecord {
            tick: self.tick,
            truth,
            meas,
            est,
            act,
        };
        for _ in 0..self.substeps {
            self.plant.step(&act.demands);
        }
        self.last_tau = act.command.tau;
        self.tick += 1;
        Ok(record)
    }
}
