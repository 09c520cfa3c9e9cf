//! Estimator baselines on the same inputs (docs/estimators.md): the paper's joint observer, the
//! plain passive observer without the crane term (the paper's starting point), an EKF without a
//! crane state and an EKF with the crane term and a stiffness-scale state
//! ([`dp_model::ekf`]).
//!
//! Design. Each scenario's closed loop runs as always ([`ClosedLoop`], DP on the scenario's own
//! observer). Its measurements and commands are recorded, and every estimator is then stepped
//! over them: at tick k with the measurement of tick k and the command of tick k−1, exactly what
//! the loop's observer saw. None of the estimators feeds back into the loop, so replaying the
//! recorded inputs is the same as stepping them inside the loop; it also lets each estimator be
//! timed alone (the best of three replays, wall clock, not part of any deterministic output).
//! The joint observer is the loop's own observer, cloned before the first tick: its estimates
//! must equal the run's estimate columns bit for bit ([`ScenarioComparison::joint_matches_run`]).
//!
//! Every estimator is evaluated against the truth with [`crate::metrics::stats`]: the pose
//! against the true pose, the crane load against the plant's level-frame horizontal crane load.
//! The plain observer and the plain EKF estimate no crane load (their bias carries it, together
//! with wind, drift and current): their crane columns are empty.

use crate::closed_loop::ClosedLoop;
use crate::metrics::{CraneStats, Evaluation, PositionStats, evaluate, stats};
use crate::report::{MISSING, PAPER_TABLE_I, sci};
use crate::series::Series;
use dp_config::ScenarioBundle;
use dp_model::Vec3;
use dp_model::ekf::{CraneEkf, EkfTuning, PlainEkf};
use dp_model::observer::{Divergence, Estimate, Observer};
use dp_model::plant::VesselData;
use dp_model::sensors::Measurement;
use dp_model::stages::Design;
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::time::Instant;

/// The estimators, in table order.
pub const ESTIMATORS: [&str; 4] = ["joint observer", "passive observer", "EKF", "EKF + crane"];

/// How one estimator did over one run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EstimatorResult {
    pub name: String,
    /// Pose error statistics (None if it diverged).
    pub position: Option<PositionStats>,
    /// Crane-load error statistics (None for the estimators without a crane load, or diverged).
    pub crane: Option<CraneStats>,
    /// The low-frequency tracking of the crane load: RMSE between the 30 s centred moving
    /// averages of estimate and truth (as `crane_tracking` of metrics.json), N, N, N m.
    pub crane_tracking_rmse: Option<[f64; 3]>,
    /// RMSE of the velocity estimate ν̂ = [u, v, r] (m/s, m/s, rad/s) against the truth's
    /// low-frequency velocity (its centred moving average over [`VELOCITY_WINDOW_S`]).
    pub velocity_rmse: Option<[f64; 3]>,
    /// Why it stopped, if it diverged.
    pub error: Option<String>,
    /// Steps taken.
    pub steps: u64,
    /// Wall-clock cost of one step (ns), the best of three replays. Not deterministic.
    pub ns_per_step: f64,
    /// The EKF's stiffness scale s at the end of the run (the crane EKF only).
    pub final_stiffness_scale: Option<f64>,
}

/// The estimators over one scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScenarioComparison {
    pub scenario: String,
    pub seed: u64,
    pub duration_s: f64,
    /// Why the closed loop stopped early, if it did.
    pub run_error: Option<String>,
    /// The run's own evaluation, as its `metrics.json` holds it.
    pub run: Evaluation,
    /// The joint observer's estimates are the run's estimate columns, bit for bit.
    pub joint_matches_run: bool,
    pub estimators: Vec<EstimatorResult>,
}

/// Window of the centred moving average that gives the truth's low-frequency velocity (s):
/// longer than the wave periods (4–12 s), short against the low-frequency motion (≥ 50 s).
pub const VELOCITY_WINDOW_S: f64 = 20.0;

/// What the loop recorded: the inputs every estimator gets and the truth it is judged by.
struct Recorded {
    meas: Vec<Measurement>,
    tau_prev: Vec<Vec3>,
    run_est: Vec<Estimate>,
    series: Series,
    /// The truth's low-frequency u, v, r.
    truth_nu: [Vec<f64>; 3],
}

/// The estimate columns the evaluation needs: pose, crane load, velocity.
type Columns = Vec<[f64; 9]>;

fn columns(e: &Estimate) -> [f64; 9] {
    [
        e.eta[0], e.eta[1], e.eta[2], e.crane[0], e.crane[1], e.crane[2], e.nu[0], e.nu[1], e.nu[2],
    ]
}

/// Steps an estimator over the recorded inputs three times (from a fresh copy each time) and
/// returns the estimate columns, the divergence if any, and the best time per step (ns).
fn replay<E: Clone>(
    start: &E,
    rec: &Recorded,
    dt: f64,
    step: impl Fn(&mut E, &Measurement, &Vec3, f64) -> Result<Estimate, Divergence>,
) -> (Columns, Option<String>, f64, E) {
    let n = rec.meas.len();
    let mut best = f64::INFINITY;
    let mut out = (Vec::new(), None, start.clone());
    for _ in 0..3 {
        let mut e = start.clone();
        let mut cols: Columns = Vec::with_capacity(n);
        let mut error = None;
        let t0 = Instant::now();
        for k in 0..n {
            match step(&mut e, &rec.meas[k], &rec.tau_prev[k], dt) {
                Ok(est) => cols.push(columns(&est)),
                Err(why) => {
                    error = Some(format!("diverged at tick {k} (t = {:.1} s): {why}", rec.series.t[k]));
                    break;
                }
            }
        }
        let ns = t0.elapsed().as_nanos() as f64 / cols.len().max(1) as f64;
        best = best.min(ns);
        out = (cols, error, e);
    }
    (out.0, out.1, best, out.2)
}

fn evaluate_columns(
    name: &str,
    cols: &Columns,
    error: Option<String>,
    ns: f64,
    rec: &Recorded,
    crane: bool,
) -> EstimatorResult {
    let s = &rec.series;
    let dt = s.dt();
    let complete = error.is_none() && cols.len() == s.len();
    let col = |i: usize| cols.iter().map(|c| c[i]).collect::<Vec<f64>>();
    let position = complete.then(|| PositionStats {
        x: stats(&col(0), &s.x, dt, false),
        y: stats(&col(1), &s.y, dt, false),
        psi: stats(&col(2), &s.psi, dt, true),
    });
    let crane = (complete && crane).then(|| CraneStats {
        fx: stats(&col(3), &s.crane_fx, dt, false),
        fy: stats(&col(4), &s.crane_fy, dt, false),
        mz: stats(&col(5), &s.crane_mz, dt, false),
    });
    let ma = |x: &[f64]| crate::metrics::moving_average(x, dt, 30.0);
    let crane_tracking_rmse = crane.is_some().then(|| {
        let truth = [&s.crane_fx, &s.crane_fy, &s.crane_mz];
        [0, 1, 2].map(|i| crate::metrics::rms_difference(&ma(&col(3 + i)), &ma(truth[i])))
    });
    let velocity_rmse =
        complete.then(|| [0, 1, 2].map(|i| crate::metrics::rms_difference(&col(6 + i), &rec.truth_nu[i])));
    EstimatorResult {
        name: name.to_string(),
        position,
        crane,
        crane_tracking_rmse,
        velocity_rmse,
        error,
        steps: cols.len() as u64,
        ns_per_step: ns,
        final_stiffness_scale: None,
    }
}

/// The baseline estimators of a scenario, built with the scenario's model set-up (mass and
/// damping scales, set-point, initial bias) and its gain file's wave model, T_b, q and tip
/// reading.
struct Baselines {
    plain: Observer,
    ekf: PlainEkf,
    ekf_crane: Option<CraneEkf>,
}

/// What a comparison of the estimators can fail on.
#[derive(Debug, thiserror::Error)]
pub enum CompareError {
    /// The scenario's model or an estimator could not be built.
    #[error(transparent)]
    Model(#[from] dp_model::ModelError),
    /// A scenario the comparison cannot run (the message names it).
    #[error("{0}")]
    Scenario(String),
}

fn baselines(bundle: &ScenarioBundle, design: &Design) -> Result<Baselines, CompareError> {
    let s = &bundle.scenario;
    let gains = bundle.gains.resolve();
    let (m, d, setpoint) = (design.m, design.d, design.setpoint);
    let sigma = s.sensors.position_sigma;
    let mut plain = Observer::new(&gains, m, d, setpoint, None)?.with_gain_mass(design.nominal_m);
    let mut ekf = PlainEkf::new(&gains, m, d, setpoint, None, &EkfTuning::new(sigma, false))?;
    let mut ekf_crane = match design.crane {
        Some(c) => Some(CraneEkf::new(
            &gains,
            m,
            d,
            setpoint,
            Some(c),
            &EkfTuning::new(sigma, true),
        )?),
        None => None,
    };
    if s.observer.initialise_bias {
        // The same initial bias as the loop's observer: the mean environment at the start.
        let b = design.initial_bias();
        plain.set_bias(b);
        ekf.set_bias(b);
        if let Some(e) = ekf_crane.as_mut() {
            e.set_bias(b);
        }
    }
    Ok(Baselines { plain, ekf, ekf_crane })
}

/// Runs the scenario's closed loop for `duration` seconds with `seed` and compares the four
/// estimators on its inputs.
pub fn compare(
    bundle: &ScenarioBundle,
    data: &VesselData,
    seed: u64,
    duration: f64,
) -> Result<ScenarioComparison, CompareError> {
    let s = &bundle.scenario;
    if !s.observer.enabled {
        return Err(CompareError::Scenario(format!(
            "{}: the comparison needs the scenario's observer (observer.enabled = false)",
            s.name
        )));
    }
    let mut lp = ClosedLoop::new(bundle, data, seed)?;
    let joint = lp
        .observer
        .as_ref()
        .map(|o| o.observer.clone())
        .ok_or(CompareError::Scenario("the scenario has no observer".into()))?;
    let base = baselines(bundle, &lp.design)?;
    let info = crate::run::RunInfo::new(bundle, seed, duration);
    let ticks = info.ticks() as usize;
    let mut rec = Recorded {
        meas: Vec::with_capacity(ticks),
        tau_prev: Vec::with_capacity(ticks),
        run_est: Vec::with_capacity(ticks),
        series: Series::default(),
        truth_nu: Default::default(),
    };
    rec.series.setpoint = info.setpoint;
    rec.series.profile = info.profile;
    let mut last_tau = Vec3::zeros();
    let mut run_error = None;
    for _ in 0..ticks {
        match lp.tick() {
            Ok(r) => {
                rec.meas.push(r.meas);
                rec.tau_prev.push(last_tau);
                if let Some(e) = r.est {
                    rec.run_est.push(e);
                }
                rec.series.push(&r);
                for (i, j) in [0, 1, 5].into_iter().enumerate() {
                    rec.truth_nu[i].push(r.truth.nu[j]);
                }
                last_tau = r.act.command.tau;
            }
            Err(e) => {
                run_error = Some(e.to_string());
                break;
            }
        }
    }
    let dt = lp.control_dt();
    for v in rec.truth_nu.iter_mut() {
        *v = crate::metrics::moving_average(v, dt, VELOCITY_WINDOW_S);
    }
    let series = &rec.series;
    let mut results = Vec::new();

    let (cols, err, ns, _) = replay(&joint, &rec, dt, |o, y, t, dt| o.step(y, t, dt));
    let joint_matches_run = cols.len() == rec.run_est.len()
        && cols
            .iter()
            .zip(&rec.run_est)
            .all(|(c, e)| c.iter().zip(columns(e)).all(|(a, b)| a.to_bits() == b.to_bits()));
    results.push(evaluate_columns(ESTIMATORS[0], &cols, err, ns, &rec, true));

    let (cols, err, ns, _) = replay(&base.plain, &rec, dt, |o, y, t, dt| o.step(y, t, dt));
    results.push(evaluate_columns(ESTIMATORS[1], &cols, err, ns, &rec, false));

    let (cols, err, ns, _) = replay(&base.ekf, &rec, dt, |o, y, t, dt| o.step(y, t, dt));
    results.push(evaluate_columns(ESTIMATORS[2], &cols, err, ns, &rec, false));

    if let Some(e) = &base.ekf_crane {
        let (cols, err, ns, end) = replay(e, &rec, dt, |o, y, t, dt| o.step(y, t, dt));
        let mut r = evaluate_columns(ESTIMATORS[3], &cols, err, ns, &rec, true);
        r.final_stiffness_scale = Some(end.stiffness_scale());
        results.push(r);
    } else {
        results.push(EstimatorResult {
            name: ESTIMATORS[3].into(),
            position: None,
            crane: None,
            crane_tracking_rmse: None,
            velocity_rmse: None,
            error: Some("the scenario has no crane".into()),
            steps: 0,
            ns_per_step: 0.0,
            final_stiffness_scale: None,
        });
    }
    Ok(ScenarioComparison {
        scenario: s.name.clone(),
        seed,
        duration_s: duration,
        run_error,
        run: evaluate(series),
        joint_matches_run,
        estimators: results,
    })
}

/// Paper scenarios first (in the paper's order), then the others by name.
pub fn sort_paper_order(c: &mut [ScenarioComparison]) {
    c.sort_by_key(|s| {
        (
            PAPER_TABLE_I
                .iter()
                .position(|p| p.scenario == s.scenario)
                .unwrap_or(usize::MAX),
            s.scenario.clone(),
        )
    });
}

fn triple(out: &mut String, e: Option<&crate::metrics::ErrorStats>) {
    match e {
        Some(e) => {
            let _ = write!(out, " {} | {} | {:.2} |", sci(e.signed_mean), sci(e.rmse), e.lag_s);
        }
        None => {
            let _ = write!(out, " {MISSING} | {MISSING} | {MISSING} |");
        }
    }
}

/// The Markdown tables of a set of comparisons: position, crane load, step cost.
pub fn markdown(all: &[ScenarioComparison]) -> String {
    let mut r = String::new();
    let _ = writeln!(
        r,
        "Error e = estimate − truth; ē is eq. 67, the signed mean (1/t_end)∫e dt; lag is the estimate's delay \
         behind the truth by cross-correlation (s). {MISSING}: the estimator has no crane-load estimate (its bias \
         carries the crane load with the environment), or it diverged.\n"
    );
    let _ = writeln!(r, "### Position\n");
    let _ = writeln!(
        r,
        "| Scenario | Estimator | ē_N [m] | RMSE N [m] | lag N | ē_E [m] | RMSE E [m] | lag E | ē_ψ [rad] | RMSE ψ [rad] | lag ψ |"
    );
    let _ = writeln!(r, "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    for c in all {
        for e in &c.estimators {
            let _ = write!(r, "| `{}` | {} |", c.scenario, e.name);
            let p = e.position.as_ref();
            triple(&mut r, p.map(|p| &p.x));
            triple(&mut r, p.map(|p| &p.y));
            triple(&mut r, p.map(|p| &p.psi));
            r.push('\n');
        }
    }
    let _ = writeln!(r, "\n### Horizontal crane load (level frame)\n");
    let _ = writeln!(
        r,
        "| Scenario | Estimator | ē_fx [N] | RMSE fx [N] | lag fx | ē_fy [N] | RMSE fy [N] | lag fy | ē_mz [N m] | RMSE mz [N m] | lag mz |"
    );
    let _ = writeln!(r, "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    for c in all {
        for e in &c.estimators {
            let _ = write!(r, "| `{}` | {} |", c.scenario, e.name);
            let k = e.crane.as_ref();
            triple(&mut r, k.map(|k| &k.fx));
            triple(&mut r, k.map(|k| &k.fy));
            triple(&mut r, k.map(|k| &k.mz));
            r.push('\n');
        }
    }
    let _ = writeln!(
        r,
        "\n### Crane load, low-frequency tracking (RMSE of the 30 s centred moving averages)\n"
    );
    let _ = writeln!(r, "| Scenario | Estimator | surge [N] | sway [N] | yaw [N m] |");
    let _ = writeln!(r, "|---|---|---:|---:|---:|");
    for c in all {
        for e in c.estimators.iter().filter(|e| e.crane.is_some()) {
            if let Some(v) = e.crane_tracking_rmse {
                let _ = writeln!(
                    r,
                    "| `{}` | {} | {} | {} | {} |",
                    c.scenario,
                    e.name,
                    sci(v[0]),
                    sci(v[1]),
                    sci(v[2])
                );
            }
        }
    }
    let _ = writeln!(
        r,
        "\n### Velocity (RMSE against the truth's {VELOCITY_WINDOW_S} s centred moving average)\n"
    );
    let _ = writeln!(r, "| Scenario | Estimator | u [m/s] | v [m/s] | r [rad/s] |");
    let _ = writeln!(r, "|---|---|---:|---:|---:|");
    for c in all {
        for e in &c.estimators {
            let _ = write!(r, "| `{}` | {} |", c.scenario, e.name);
            match e.velocity_rmse {
                Some(v) => {
                    let _ = writeln!(r, " {} | {} | {} |", sci(v[0]), sci(v[1]), sci(v[2]));
                }
                None => {
                    let _ = writeln!(r, " {MISSING} | {MISSING} | {MISSING} |");
                }
            }
        }
    }
    let _ = writeln!(r, "\n### Step cost (ns per step, wall clock, best of three replays)\n");
    let _ = write!(r, "| Estimator |");
    for c in all {
        let _ = write!(r, " `{}` |", c.scenario);
    }
    let _ = writeln!(r, " mean |");
    let _ = writeln!(r, "|---|{}---:|", "---:|".repeat(all.len()));
    for (i, name) in ESTIMATORS.iter().enumerate() {
        let _ = write!(r, "| {name} |");
        let mut sum = 0.0;
        for c in all {
            let ns = c.estimators.get(i).map_or(0.0, |e| e.ns_per_step);
            sum += ns;
            let _ = write!(r, " {ns:.0} |");
        }
        let _ = writeln!(r, " {:.0} |", sum / all.len().max(1) as f64);
    }
    let _ = writeln!(r, "\n### Checks\n");
    let _ = writeln!(
        r,
        "| Scenario | seed | run | joint = run's estimates | diverged | EKF + crane: final s |"
    );
    let _ = writeln!(r, "|---|---:|---|---|---|---:|");
    for c in all {
        let diverged: Vec<String> = c
            .estimators
            .iter()
            .filter_map(|e| e.error.as_ref().map(|why| format!("{}: {why}", e.name)))
            .collect();
        let scale = c
            .estimators
            .get(3)
            .and_then(|e| e.final_stiffness_scale)
            .map_or_else(|| MISSING.to_string(), |s| format!("{s:+.3}"));
        let _ = writeln!(
            r,
            "| `{}` | {} | {} | {} | {} | {scale} |",
            c.scenario,
            c.seed,
            c.run_error.as_deref().unwrap_or("complete"),
            if c.joint_matches_run {
                "yes, bit for bit"
            } else {
                "**no**"
            },
            if diverged.is_empty() {
                "none".to_string()
            } else {
                diverged.join("; ")
            },
        );
    }
    r
}
