//! The paper's own model: no ballast and the eq. 1 plant in every paper scenario, the wind load
//! as a known input of the observer (eq. 24), and a winch that takes up slack without snatching
//! the wire.

use dp_config::ScenarioBundle;
use dp_config::scenario::{Feedback, GustSpectrum, Wind};
use dp_config::vessel::Hydrodynamics;
use dp_sim::ClosedLoop;
use dp_sim::record::TickRecord;

mod common;

use common::data;

fn builtin(folder: &str) -> Vec<ScenarioBundle> {
    dp_config::embedded::builtin_folder(folder)
        .iter()
        .map(|p| ScenarioBundle::load(p).unwrap_or_else(|e| panic!("{e}")))
        .collect()
}

fn records(b: &ScenarioBundle, seconds: f64) -> Vec<TickRecord> {
    let d = data(b);
    let mut lp = ClosedLoop::new(b, &d, b.scenario.seed).unwrap();
    let n = (seconds * b.scenario.rates.control_hz) as usize;
    (0..n).map(|_| lp.tick().expect("no divergence")).collect()
}

#[test]
fn every_built_in_paper_scenario_runs_the_papers_plant_without_ballast() {
    // "The ballasting system on board is not modeled" (§II): the seven scenarios of the
    // reproduction run eq. 1's plant with the levelling off; the levelled ones live apart.
    let paper = builtin("scenarios");
    assert_eq!(paper.len(), 7);
    for b in &paper {
        assert!(!b.scenario.ballast.enabled, "{}: ballast on", b.scenario.name);
        assert_eq!(b.vessel.hydrodynamics, Hydrodynamics::PaperEq1, "{}", b.scenario.name);
        assert!(
            b.scenario.observer.wind_load,
            "{}: eq. 24's wind term off",
            b.scenario.name
        );
    }
    for b in builtin("scenarios/beyond") {
        assert!(b.scenario.ballast.enabled, "{}", b.scenario.name);
        assert_eq!(
            b.vessel.hydrodynamics,
            Hydrodynamics::FluidMemory,
            "{}",
            b.scenario.name
        );
    }
}

/// Calm water, no crane load, a steady 6 m/s beam wind (no gusts, no slow variation), DP on the
/// true position, the paper's literal gains. (At 8 m/s the yaw moment saturates the forward
/// tunnel, and the thrust that acts is no longer the command the observer is told.)
fn wind_only(wind_load: bool) -> ScenarioBundle {
    let path = common::scenario_path("sea_state_0");
    let gains = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/gains/paper.toml");
    let mut b = ScenarioBundle::load_with_gains(&path, Some(&gains)).unwrap();
    b.scenario.crane.enabled = false;
    b.scenario.controller.feedback = Feedback::Truth;
    b.scenario.observer.wind_load = wind_load;
    b.scenario.environment.wind = Some(Wind {
        mean_speed_m_s: 6.0,
        from_deg: 90.0,
        speed_sigma_m_s: 0.0,
        speed_time_constant_s: 300.0,
        direction_sigma_deg: 0.0,
        direction_time_constant_s: 300.0,
        gusts: GustSpectrum::None,
        gust_components: 0,
    });
    b
}

#[test]
fn with_the_wind_term_the_steady_sway_error_drops_to_the_noise_level() {
    // A 6 m/s beam wind loads the hull with ≈ 40 kN of sway, which the DP holds. Without τ_wind
    // in its model the literal-gain observer sees the DP's command push a vessel that does not
    // move, and must explain it by an innovation: ≈ 0.2 m of steady sway error (K3, K4 of
    // 0.1 and 1 N per metre cannot carry 40 kN). With it, the known load cancels the command
    // and what is left is the 20 mm position noise averaged over the last 300 s (3000 fixes):
    // a mean within a quarter of σ.
    let mean_sway_error = |rows: &[TickRecord]| {
        let tail: Vec<f64> = rows
            .iter()
            .filter(|r| r.truth.t >= 300.0)
            .map(|r| r.est.unwrap().eta[1] - r.truth.eta[1])
            .collect();
        tail.iter().sum::<f64>() / tail.len() as f64
    };
    let without = mean_sway_error(&records(&wind_only(false), 600.0));
    let with = mean_sway_error(&records(&wind_only(true), 600.0));
    let sigma = 0.02;
    assert!(without.abs() > 5.0 * sigma, "without the wind term: ē_y {without} m");
    assert!(with.abs() < 0.25 * sigma, "with the wind term: ē_y {with} m");
}

#[test]
fn no_scenario_snatches_the_wire_beyond_its_dynamics() {
    // The winch takes up a slack wire at v_take = 0.02 m/s and holds its torque integral empty
    // until the wire carries load. What can still overshoot the demand is the drum–wire mode
    // meeting the relative speed v_rel of tip and drum when the wire comes taut: the drum's
    // kinetic energy goes into the wire, F ≈ v_rel √(k_w J / 2) / r (the proportional torque
    // loop doubles the stiffness the drum sees), plus the wire damping c_w v_rel. v_rel is the
    // take-up speed plus the tip's own speed along the wire, the largest |dl/dt| while the
    // wire is slack or just taut. Every built-in scenario's first 120 s hold the take-up.
    for folder in ["scenarios", "scenarios/beyond", "scenarios/feedforward"] {
        for b in builtin(folder) {
            if !b.scenario.crane.enabled || b.scenario.crane.max_load_t == 0.0 {
                continue;
            }
            let c = &b.vessel.crane;
            let w = &c.winch;
            let rows = records(&b, 120.0);
            let dt = 1.0 / b.scenario.rates.control_hz;
            let tip_speed = rows
                .windows(2)
                .filter(|p| p[0].truth.tension < p[0].truth.tension_demand.max(1.0))
                .map(|p| (p[1].truth.wire_length - p[0].truth.wire_length).abs() / dt)
                .fold(0.0, f64::max);
            let v_rel = w.take_up_speed_m_s + tip_speed;
            let k = c.wire_stiffness_n_per_m;
            let bound = v_rel * ((k * w.drum_inertia_kg_m2 / 2.0).sqrt() / w.drum_radius_m + c.wire_damping_n_s_per_m);
            let over = rows
                .iter()
                .map(|r| r.truth.tension - r.truth.tension_demand)
                .fold(0.0, f64::max);
            assert!(
                over <= bound,
                "{}: tension {over:.0} N above the demand; the wire's dynamics allow {bound:.0} N (v_rel {v_rel:.3} m/s)",
                b.scenario.name
            );
        }
    }
}
