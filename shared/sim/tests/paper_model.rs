//! The paper's own model: no ballast and the eq. 1 plant in every paper scenario, the wind load
//! as a known input of the observer (eq. 24), and a winch that takes up slack without snatching
//! the wire.

use dp_config::ScenarioBundle;
use dp_config::scenario::{Feedback, GustSpectrum, Wind};
use dp_config::vessel::Hydrodynamics;
use dp_model::plant::VesselData;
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

/// The largest |sway| (m) and |heading| (rad) of the 1000 t hold (800–1500 s) of `high_load`
/// with `change` applied to the scenario and the vessel data.
fn high_load_hold(change: impl FnOnce(&mut ScenarioBundle, &mut VesselData)) -> (f64, f64) {
    let mut b = common::scenario("high_load");
    let mut d = data(&b);
    change(&mut b, &mut d);
    let mut lp = ClosedLoop::new(&b, &d, b.scenario.seed).unwrap();
    let hold = (800.0 * b.scenario.rates.control_hz) as usize;
    let end = (1500.0 * b.scenario.rates.control_hz) as usize;
    (0..end).fold((0.0, 0.0), |(y, psi), i| {
        let r = lp.tick().expect("no divergence");
        if i < hold {
            return (y, psi);
        }
        (f64::max(y, r.truth.eta[1].abs()), f64::max(psi, r.truth.eta[5].abs()))
    })
}

#[test]
fn the_high_load_sway_oscillation_is_the_dp_sway_damping_and_the_roll_not_the_observer() {
    // docs/reproduction.md, "What is not done yet": on eq. 1's plant the DP's sway mode keeps a
    // few percent of damping (B₂₂(ω_min) + B_v,22 ≈ 3.6e5 N s/m against 2 m ω_n ≈ 5.6e6, the
    // paper's K_d 500 N s/m, the 1 s thrust delay taking ≈ K_p τ = 2e5 back), and with the
    // 1000 t wire at the 79 m tip against a GM_T of 1.0 m the vessel swings about the tip by
    // metres. The paper scenario keeps it; these runs pin the cause. The reproduction: 4.2 m,
    // 0.035 rad; the other figures are in that table.
    let (y, psi) = high_load_hold(|_, _| {});
    assert!(y > 2.0 && psi > 0.015, "the reproduction: {y:.2} m, {psi:.4} rad");
    // Not the observer: the PID on the true state swings as far (4.9 m).
    let (y_truth, _) = high_load_hold(|b, _| b.scenario.controller.feedback = Feedback::Truth);
    assert!(y_truth > 2.0, "PID on the truth: {y_truth:.2} m");
    // The sway damping: K_d,sway 1e6 N s/m (+0.18 of damping ratio) leaves the hold's wave
    // motion and noise (0.13 m).
    let (y_kd, psi_kd) = high_load_hold(|b, _| b.scenario.controller.kd[1] = 1.0e6);
    assert!(
        y_kd < 0.3 && psi_kd < 0.01,
        "sway K_d 1e6: {y_kd:.2} m, {psi_kd:.4} rad"
    );
    // The roll: three times C₄₄ (GM_T 3 m) as well (0.03 m in the hold).
    let (y_gm, psi_gm) = high_load_hold(|_, d| d.hydro.c[3][3] *= 3.0);
    eprintln!(
        "1000 t hold, max |y| / |ψ|: reproduction {y:.2} m / {psi:.4} rad, PID on truth {y_truth:.2} m, \
         sway K_d 1e6 {y_kd:.2} m / {psi_kd:.4}, C44 × 3 {y_gm:.2} m / {psi_gm:.4}"
    );
    assert!(y_gm < 0.3 && psi_gm < 0.01, "C44 × 3: {y_gm:.2} m, {psi_gm:.4} rad");
}

#[test]
fn a_140_m_wire_heels_the_unlevelled_hull_past_its_deck_edge_and_the_run_stops_there() {
    // The load's weight at the 79 m tip rolls the hull further as it heels (T h φ); the wire's
    // pull back to the platform rights it (T h² φ / L). With L = 140 m the weight wins once
    // T h (1 − h/L) passes C₄₄ (≈ 7 MN by that estimate): the roll diverges during the lift and
    // the run stops at the deck edge (24.9° for the S-175's 15.4 m depth), not at the observer.
    let mut b = common::scenario("high_load");
    b.vessel.crane.wire_length_m = 140.0;
    let d = data(&b);
    let mut lp = ClosedLoop::new(&b, &d, b.scenario.seed).unwrap();
    let limit = lp.plant.deck_edge.expect("the S-175 file gives its depth").heel_rad;
    let stop = (0..18_000)
        .find_map(|_| lp.tick().err())
        .expect("the hull heels past its deck edge");
    let dp_sim::closed_loop::LoopError::DeckEdge { t, why, .. } = stop else {
        panic!("stopped otherwise: {stop}");
    };
    assert_eq!(why.what, "roll", "{why}");
    assert!(why.angle.abs() > limit && why.angle.abs() < limit + 0.1, "{why}");
    assert!((500.0..650.0).contains(&t), "stopped at {t} s");
}
