//! The four roles of the DP loop as steps, each with its set-up from the scenario bundle: what the
//! in-process runner (`dp simulate`) and one pipeline process (`dp run`) build for their part of
//! the loop, and nothing else.
//!
//! Per control tick k (docs/architecture.md, "Tick protocol"):
//!
//! 1. [`PlantStage::output`]: the truth at t_k;
//! 2. [`SensorStage::step`]: the measurement of it (eqs. 25–26);
//! 3. [`ObserverStage::step`]: the estimate from meas_k and τ_ctl,k−1 (eqs. 35–42);
//! 4. [`ControllerStage::step`]: τ_ctl,k from est_k (or the truth) and its allocation (eqs. 43–47);
//! 5. [`PlantStage::advance`]: the plant from t_k to t_{k+1} under the demands of tick k.
//!
//! The observer and the controller start in the steady state of the job: the observer's bias and
//! the PID's integral hold the mean environmental load at the set-point ([`Design`]).

use crate::Vec3;
use crate::control::{Actuation, Allocation, Pid};
use crate::math::{dp3, initial_bias};
use crate::observer::{CraneGeometry, Divergence, Estimate, Observer};
use crate::plant::{MAX_UNITS, Plant, PlantOutput, VesselData};
use crate::sensors::{Measurement, Sensors};
use crate::wind::WindLoadModel;
use crate::{Mat3, Vec6};
use dp_config::ScenarioBundle;
use dp_config::scenario::{Feedback, FeedforwardMode};

/// What the DP system's designer knows of the vessel and the job before the first tick: the
/// low-frequency 3-DOF model the estimators use, the crane geometry, and the mean environmental
/// load at the set-point. Computed from the same constructors as the plant (the wave drift
/// depends on the seeded wave realisation), so the estimators and the DP start in the plant's
/// steady state whichever process builds them.
#[derive(Debug, Clone, PartialEq)]
pub struct Design {
    /// Observer model: surge–sway–yaw inertia (kg, kg m²) and damping (N s/m, N m s), scaled
    /// by the scenario's observer set-up (the uncertainty case uses 0.5).
    pub m: Mat3,
    pub d: Mat3,
    /// Nominal (unscaled) inertia: what mass-scaled gains (K3, K4) are scaled with.
    pub nominal_m: Mat3,
    /// Crane tip in body axes (m) and the initial wire length (m), when the crane is on.
    pub crane: Option<CraneGeometry>,
    /// Mean wind, wave-drift and current load at the set-point, vessel at rest (body axes:
    /// N, N, N, N m, N m, N m).
    pub mean_environment: Vec6,
    /// Its wind part (body axes, N and N m).
    pub mean_wind: Vec6,
    /// The wind load model the observer takes τ_wind from (eq. 24), when the scenario's
    /// observer has the wind term.
    pub wind: Option<WindLoadModel>,
    /// Set-point [N (m), E (m), ψ (rad)].
    pub setpoint: Vec3,
    /// Control step (s).
    pub control_dt: f64,
}

impl Design {
    /// The design figures of a scenario with its vessel data and seed.
    pub fn new(bundle: &ScenarioBundle, data: &VesselData, seed: u64) -> Result<Self, crate::ModelError> {
        let mut scenario = bundle.scenario.clone();
        scenario.seed = seed;
        let mut plant = Plant::new(&scenario, &bundle.vessel, data)?;
        Ok(Self::of(bundle, &mut plant))
    }

    /// The design figures of a plant just built (at rest at the set-point).
    pub fn of(bundle: &ScenarioBundle, plant: &mut Plant) -> Self {
        let s = &bundle.scenario;
        let (m, d) = plant.observer_model(&s.observer);
        Self {
            m,
            d,
            nominal_m: plant.nominal_observer_mass(),
            crane: plant.crane_geometry(),
            mean_environment: plant.mean_environment_load(),
            mean_wind: plant.mean_wind_load(),
            wind: s.observer.wind_load.then(|| plant.wind_model().clone()),
            setpoint: Vec3::from(s.controller.setpoint),
            control_dt: s.rates.control_dt(),
        }
    }

    /// The bias that balances the mean environment, in the earth frame at the set-point heading
    /// (N, N, N m): the observer's b̂(0) when the scenario initialises it. With the wind term
    /// the observer knows the wind load, so the bias holds only the rest (drift, current).
    pub fn initial_bias(&self) -> Vec3 {
        let unknown = match self.wind {
            Some(_) => self.mean_environment - self.mean_wind,
            None => self.mean_environment,
        };
        initial_bias(&unknown, self.setpoint[2])
    }
}

/// The plant process's part: the 6-DOF vessel with its environment, crane and propulsion, and
/// the plant sub-steps per control tick.
#[derive(Debug, Clone)]
pub struct PlantStage {
    pub plant: Plant,
    substeps: usize,
    /// The heel and trim at which the deck edge immerses (no check without `[hull]`).
    pub deck_edge: Option<DeckEdge>,
}

/// The heel and trim (rad) at which the deck edge immerses, for a wall-sided hull at even keel:
/// atan((D − T) / (B/2)) and atan((D − T) / (L_pp/2)) with the depth D, draught T, beam B and
/// length L_pp (m). Past them the linear hydrostatics g(η) = G η of eq. 1 (docs/model.md §2)
/// no longer describe the vessel: a run stops there.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DeckEdge {
    pub heel_rad: f64,
    pub trim_rad: f64,
}

impl DeckEdge {
    /// From the hull's depth and the data set's draught, beam and length (m); `None` unless
    /// the depth exceeds the draught.
    pub fn of(depth: f64, draught: f64, beam: f64, lpp: f64) -> Option<Self> {
        let freeboard = depth - draught;
        (freeboard > 0.0).then(|| Self {
            heel_rad: (freeboard / (0.5 * beam)).atan(),
            trim_rad: (freeboard / (0.5 * lpp)).atan(),
        })
    }

    /// The first of roll and pitch in `eta` (η = [x, y, z, φ, θ, ψ]) past its limit.
    pub fn immersed(&self, eta: &crate::Vec6) -> Option<Immersion> {
        [("roll", eta[3], self.heel_rad), ("pitch", eta[4], self.trim_rad)]
            .into_iter()
            .find(|(_, angle, limit)| angle.abs() > *limit || angle.is_nan())
            .map(|(what, angle, limit)| Immersion { what, angle, limit })
    }
}

/// A roll or pitch past the deck-edge immersion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Immersion {
    /// "roll" or "pitch".
    pub what: &'static str,
    /// The angle reached (rad).
    pub angle: f64,
    /// The deck-edge immersion angle (rad).
    pub limit: f64,
}

impl std::fmt::Display for Immersion {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "the vessel's {} reached {:.3} rad ({:.1}°), past the deck-edge immersion at {:.3} rad ({:.1}°): \
             the linear hydrostatics of eq. 1 no longer hold",
            self.what,
            self.angle,
            self.angle.to_degrees(),
            self.limit,
            self.limit.to_degrees()
        )
    }
}

impl PlantStage {
    pub fn build(bundle: &ScenarioBundle, data: &VesselData, seed: u64) -> Result<Self, crate::ModelError> {
        let mut scenario = bundle.scenario.clone();
        scenario.seed = seed;
        let h = &data.hydro;
        let deck_edge = match &bundle.vessel.hull {
            None => None,
            Some(hull) => Some(DeckEdge::of(hull.depth_m, h.draught, h.beam, h.lpp).ok_or_else(|| {
                crate::ModelError::Data(format!(
                    "hull.depth_m: {} m must exceed the draught of {} ({} m)",
                    hull.depth_m,
                    h.file.display(),
                    h.draught
                ))
            })?),
        };
        Ok(Self {
            plant: Plant::new(&scenario, &bundle.vessel, data)?,
            substeps: scenario.rates.substeps(),
            deck_edge,
        })
    }

    /// `truth` (this plant's output at `tick`) against the deck edge: the error that ends the
    /// run past it.
    pub fn check(&self, tick: u64, truth: &PlantOutput) -> Result<(), LoopError> {
        match self.deck_edge.and_then(|d| d.immersed(&truth.eta)) {
            Some(why) => Err(LoopError::DeckEdge { tick, t: truth.t, why }),
            None => Ok(()),
        }
    }

    /// The truth at the current tick's time (advances nothing).
    pub fn output(&mut self) -> PlantOutput {
        self.plant.output()
    }

    /// One control tick: the plant's RK4 sub-steps from t_k to t_{k+1} with the thrust demands
    /// (N) of tick k.
    pub fn advance(&mut self, demands: &[f64; MAX_UNITS]) {
        for _ in 0..self.substeps {
            self.plant.step(demands);
        }
    }

    /// Plant sub-steps per control tick.
    pub fn substeps(&self) -> usize {
        self.substeps
    }

    /// Thrusters of the vessel.
    pub fn units(&self) -> usize {
        self.plant.propulsion().len()
    }
}

/// The sensors process's part: position fix, attitude and wire tension with their noise.
#[derive(Debug, Clone)]
pub struct SensorStage {
    pub sensors: Sensors,
}

impl SensorStage {
    pub fn build(bundle: &ScenarioBundle, seed: u64) -> Self {
        Self {
            sensors: Sensors::new(&bundle.scenario.sensors, seed),
        }
    }

    /// The measurement of a truth (eqs. 25–26).
    pub fn step(&mut self, truth: &PlantOutput) -> Measurement {
        let e = &truth.eta;
        self.sensors
            .sample(e[0], e[1], e[5], e[3], e[4], truth.tension, truth.wind)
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
    /// The truth of `tick` heels or trims past the deck edge ([`DeckEdge`]).
    DeckEdge { tick: u64, t: f64, why: Immersion },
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
            LoopError::DeckEdge { tick, t, why } => write!(f, "the run stops at tick {tick} (t = {t:.1} s): {why}"),
        }
    }
}

impl std::error::Error for LoopError {}

/// The observer process's part: the joint position / crane-force observer of the scenario.
#[derive(Debug, Clone)]
pub struct ObserverStage {
    pub observer: Observer,
    dt: f64,
}

impl ObserverStage {
    /// The scenario's observer (None when it is disabled): its model M, D from the design, its
    /// mass-scaled gains scaled with the nominal M, its bias initialised when asked.
    pub fn build(bundle: &ScenarioBundle, design: &Design) -> Result<Option<Self>, crate::ModelError> {
        let s = &bundle.scenario;
        if !s.observer.enabled {
            return Ok(None);
        }
        let mut observer = Observer::new(
            &bundle.gains.resolve(),
            design.m,
            design.d,
            design.setpoint,
            design.crane,
        )?
        .with_gain_mass(design.nominal_m)
        .with_wind_model(design.wind.clone());
        if s.observer.initialise_bias {
            observer.set_bias(design.initial_bias());
        }
        Ok(Some(Self {
            observer,
            dt: design.control_dt,
        }))
    }

    /// A step of eqs. 35–42 on `scratch`, made a copy of this stage's observer first, with a
    /// previous tick's inputs; the result is discarded and nothing of `self` changes. A paced
    /// process calls it shortly before its input is due, so that the real step (≈ 50 ns warm,
    /// several µs after 100 ms asleep) finds its code and data in cache. `clone_from` into a
    /// kept scratch copies without allocating.
    pub fn warm(&self, scratch: &mut Observer, meas: &Measurement, tau_prev: &Vec3) {
        scratch.clone_from(&self.observer);
        let _ = std::hint::black_box(scratch.step(meas, tau_prev, self.dt));
    }

    /// One observer step (eqs. 35–42) with meas_k and the command of tick k − 1 (zeros at
    /// k = 0); a divergence becomes the error that ends the run, with the last state.
    pub fn step(&mut self, meas: &Measurement, tau_prev: &Vec3, tick: u64, t: f64) -> Result<Estimate, LoopError> {
        self.observer.step(meas, tau_prev, self.dt).map_err(|why| {
            let (_, eta) = self.observer.wave_state();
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
}

/// The controller process's part: PID (with the crane feed-forward), allocation and which
/// feedback it uses.
#[derive(Debug, Clone)]
pub struct ControllerStage {
    pub pid: Pid,
    pub allocation: Allocation,
    pub feedback: Feedback,
    dt: f64,
    /// After an actuator failure: the time (s) the DP detects it and the allocation without
    /// the lost unit it switches to then ([`Allocation::without`]).
    reallocation: Option<(f64, Allocation)>,
}

impl ControllerStage {
    /// The scenario's controller (None when it is disabled), its integral initialised to the
    /// mean environment when asked.
    pub fn build(bundle: &ScenarioBundle, design: &Design) -> Option<Self> {
        let s = &bundle.scenario;
        s.controller.enabled.then(|| {
            let mut pid = Pid::new(&s.controller);
            if s.controller.initialise_integrator {
                pid.initialise_integral(&dp3(&design.mean_environment), design.setpoint[2]);
            }
            Self {
                pid,
                allocation: Allocation::new(&bundle.vessel.propulsion.allocation),
                feedback: s.controller.feedback,
                dt: design.control_dt,
                reallocation: Self::reallocation(bundle),
            }
        })
    }

    /// The scenario's failure as the DP sees it: when it is detected and the allocation
    /// without the lost unit (none without a failure or for a name the vessel lacks, which
    /// the plant refuses).
    fn reallocation(bundle: &ScenarioBundle) -> Option<(f64, Allocation)> {
        let f = bundle.scenario.failure.as_ref()?;
        let cfg = &bundle.vessel.propulsion;
        let lost = cfg.thrusters.iter().position(|t| t.name == f.unit)?;
        let t = crate::propulsion::Propulsion::new(cfg, bundle.scenario.rates.plant_dt()).configuration();
        let intact = Allocation::new(&cfg.allocation);
        Some((f.at_s + f.detection_delay_s, intact.without(&t, lost)))
    }

    /// One controller tick on the estimate (or the truth, by configuration): τ_ctl (eqs. 43–46)
    /// and its allocation to the thrusters (eq. 47).
    pub fn step(&mut self, truth: &PlantOutput, est: Option<&Estimate>) -> Actuation {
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
        let command = self.pid.step(&eta, &nu, &crane, self.dt);
        // Half a tick of tolerance: the detection time falls on the tick at or after it.
        if self
            .reallocation
            .as_ref()
            .is_some_and(|(at, _)| truth.t >= at - 0.5 * self.dt)
            && let Some((_, a)) = self.reallocation.take()
        {
            self.allocation = a;
        }
        let mut demands = [0.0; MAX_UNITS];
        self.allocation
            .allocate(&command.tau, &mut demands[..self.allocation.len()]);
        Actuation { command, demands }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_s175_deck_edge_immerses_at_25_degrees_of_heel_and_4_of_trim() {
        // D 15.4 m, T 9.5 m, B 25.4 m, L_pp 175 m: 5.9 m of freeboard over half the beam and
        // half the length.
        let d = DeckEdge::of(15.4, 9.5, 25.4, 175.0).unwrap();
        assert!(
            (d.heel_rad.to_degrees() - 24.92).abs() < 0.01,
            "{}",
            d.heel_rad.to_degrees()
        );
        assert!(
            (d.trim_rad.to_degrees() - 3.86).abs() < 0.01,
            "{}",
            d.trim_rad.to_degrees()
        );
        let eta = |roll: f64, pitch: f64| crate::Vec6::new(3.0, -2.0, 0.5, roll, pitch, 1.0);
        assert_eq!(d.immersed(&eta(0.43, 0.06)), None);
        let heel = d.immersed(&eta(-0.44, 0.0)).unwrap();
        assert_eq!((heel.what, heel.angle), ("roll", -0.44));
        assert_eq!(d.immersed(&eta(0.0, 0.07)).unwrap().what, "pitch");
        assert_eq!(
            d.immersed(&eta(f64::NAN, 0.0)).unwrap().what,
            "roll",
            "a NaN state stops too"
        );
        let text = heel.to_string();
        assert!(
            text.contains("roll reached -0.440 rad") && text.contains("24.9°"),
            "{text}"
        );
        // No freeboard, no deck edge to compute.
        assert_eq!(DeckEdge::of(9.5, 9.5, 25.4, 175.0), None);
    }
}
