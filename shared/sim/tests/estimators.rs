//! Estimator baselines (docs/estimators.md): the EKFs converge and stay bounded, the crane EKF
//! estimates the crane load, and the comparison runner's joint observer is the run's own
//! observer (its numbers are the run's metrics.json).

use dp_sim::estimators::{ESTIMATORS, EstimatorResult, ScenarioComparison, compare};
use dp_sim::metrics::ErrorStats;
use dp_sim::run::{RunOptions, simulate};

mod common;

use common::{data, scenario};

fn run(name: &str, seconds: f64) -> ScenarioComparison {
    let b = scenario(name);
    compare(&b, &data(&b), b.scenario.seed, seconds).unwrap()
}

fn by_name<'a>(c: &'a ScenarioComparison, name: &str) -> &'a EstimatorResult {
    c.estimators.iter().find(|e| e.name == name).unwrap()
}

#[test]
fn the_ekfs_converge_on_300_s_of_sea_state_2() {
    let c = run("sea_state_2", 300.0);
    let sigma = scenario("sea_state_2").scenario.sensors.position_sigma;
    for name in ["EKF", "EKF + crane"] {
        let e = by_name(&c, name);
        assert!(e.error.is_none(), "{name}: {:?}", e.error);
        assert_eq!(e.steps, 3000, "{name}");
        let p = e.position.unwrap();
        // Better than the raw position fix (σ = 0.02 m, 1e-3 rad) although the truth it is
        // judged against includes the wave-frequency motion it filters out, and unbiased.
        assert!(p.x.rmse < 0.6 * sigma[0] && p.y.rmse < 0.6 * sigma[1], "{name}: {p:?}");
        assert!(p.psi.rmse < 0.5 * sigma[2], "{name}: {p:?}");
        assert!(
            p.x.signed_mean.abs() < 2e-3 && p.y.signed_mean.abs() < 2e-3,
            "{name}: {p:?}"
        );
        assert!(p.x.max_abs < 0.1 && p.y.max_abs < 0.1, "{name}: {p:?}");
        // The surge and sway speed come from the model: well below the passive observer's, whose
        // ν̂ carries the wave-frequency motion and the fix noise (docs/estimators.md).
        let v = e.velocity_rmse.unwrap();
        let plain = by_name(&c, "passive observer").velocity_rmse.unwrap();
        assert!(
            v[0] < 0.5 * plain[0] && v[1] < 0.5 * plain[1],
            "{name}: {v:?} vs {plain:?}"
        );
        assert!(v[2] < 1.5e-4, "{name}: yaw rate RMSE {}", v[2]);
    }
}

#[test]
fn the_crane_ekf_estimates_the_crane_load_like_the_joint_observer() {
    // Calm water, 400 s, the unlevelled vessel (ballast off): the load reaches 227 t; the crane
    // load is low-frequency only, mostly surge (the pitch-shifted tip; sway and yaw stay below
    // 0.1 kN and 10 kN m). With the levelling on, the surge load stays at tens of newtons and
    // there is nothing to compare.
    let mut b = scenario("sea_state_0");
    b.scenario.ballast.enabled = false;
    let c = compare(&b, &data(&b), b.scenario.seed, 400.0).unwrap();
    let joint = by_name(&c, ESTIMATORS[0]).crane.unwrap();
    let ekf = by_name(&c, "EKF + crane").crane.unwrap();
    let peak = c.run.peaks.crane_fx_n;
    assert!(peak > 3.0e3, "surge crane load peak {peak} N");
    assert!(
        ekf.fx.rmse < 0.15 * peak,
        "surge RMSE {} against a peak of {peak}",
        ekf.fx.rmse
    );
    assert!(ekf.fx.signed_mean.abs() < 0.1 * peak, "surge ē {}", ekf.fx.signed_mean);
    let pairs: [(&ErrorStats, &ErrorStats); 3] = [(&ekf.fx, &joint.fx), (&ekf.fy, &joint.fy), (&ekf.mz, &joint.mz)];
    for (i, (e, j)) in pairs.iter().enumerate() {
        assert!(
            e.rmse < 1.5 * j.rmse,
            "DOF {i}: EKF {} vs joint observer {}",
            e.rmse,
            j.rmse
        );
    }
    // The plain estimators have no crane-load estimate.
    assert!(by_name(&c, "EKF").crane.is_none() && by_name(&c, "passive observer").crane.is_none());
    let s = by_name(&c, "EKF + crane").final_stiffness_scale.unwrap();
    assert!(s.abs() < 0.15, "stiffness scale {s}");
}

#[test]
fn every_estimator_stays_bounded_in_every_paper_scenario() {
    // 150 s of each of the seven scenarios (the full runs are in docs/estimators.md).
    for name in [
        "sea_state_0",
        "sea_state_2",
        "high_load",
        "low_load",
        "high_noise",
        "uncertainty",
        "current",
    ] {
        let c = run(name, 150.0);
        assert!(c.run_error.is_none(), "{name}: {:?}", c.run_error);
        assert!(c.joint_matches_run, "{name}");
        for e in &c.estimators {
            assert!(e.error.is_none(), "{name} / {}: {:?}", e.name, e.error);
            let p = e.position.unwrap();
            assert!(
                p.x.rmse < 0.05 && p.y.rmse < 0.05 && p.psi.rmse < 2e-3,
                "{name} / {}: {p:?}",
                e.name
            );
        }
    }
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-12 * a.abs().max(b.abs()) || a == b
}

fn same(a: &ErrorStats, b: &serde_json::Value) -> bool {
    close(a.signed_mean, b["signed_mean"].as_f64().unwrap())
        && close(a.rmse, b["rmse"].as_f64().unwrap())
        && close(a.max_abs, b["max_abs"].as_f64().unwrap())
        && close(a.lag_s, b["lag_s"].as_f64().unwrap())
}

#[test]
fn the_joint_observer_of_the_comparison_gives_the_runs_metrics() {
    // The current scenario starts the observer's bias at the mean environment: the comparison
    // must reproduce that too.
    let b = scenario("current");
    let d = data(&b);
    let dir = tempfile::tempdir().unwrap();
    let opts = RunOptions {
        out: dir.path().to_path_buf(),
        seed: None,
        duration: Some(200.0),
        plots: false,
        output: Default::default(),
    };
    simulate(&b, &d, &opts, &mut |_, _| {}).unwrap();
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("metrics.json")).unwrap()).unwrap();
    let c = compare(&b, &d, b.scenario.seed, 200.0).unwrap();
    assert!(
        c.joint_matches_run,
        "the joint observer's estimates differ from the run's"
    );
    let j = by_name(&c, ESTIMATORS[0]);
    let (p, k) = (j.position.unwrap(), j.crane.unwrap());
    for (name, ours, theirs) in [
        ("x", &p.x, &m["position"]["x"]),
        ("y", &p.y, &m["position"]["y"]),
        ("psi", &p.psi, &m["position"]["psi"]),
        ("fx", &k.fx, &m["crane"]["fx"]),
        ("fy", &k.fy, &m["crane"]["fy"]),
        ("mz", &k.mz, &m["crane"]["mz"]),
    ] {
        assert!(same(ours, theirs), "{name}: {ours:?} vs metrics.json {theirs}");
    }
    let t = j.crane_tracking_rmse.unwrap();
    for (i, k) in ["fx_rmse", "fy_rmse", "mz_rmse"].iter().enumerate() {
        let theirs = m["crane_tracking"][k].as_f64().unwrap();
        assert!(close(t[i], theirs), "crane_tracking.{k}: {} vs {theirs}", t[i]);
    }
    // The plain observer is a different estimator: its numbers differ.
    let plain = by_name(&c, "passive observer").position.unwrap();
    assert!(!same(&plain.x, &m["position"]["x"]));
}
