//! Monte Carlo sweeps (docs/sweep.md): a tiny sweep is deterministic, independent of the number
//! of jobs, its runs are `dp simulate`'s runs and its statistics are theirs; `--vary` draws
//! deterministic values inside its range and rejects bad keys and ranges by name.

use dp_model::plant::VesselData;
use dp_sim::run::{RunOptions, simulate};
use dp_sim::sweep::{Prepared, SweepResult, Vary, aggregate, metric_values, sweep};

mod common;

use common::{data, scenario_path};

fn tiny(p: &Prepared, d: &VesselData, jobs: usize) -> SweepResult {
    sweep(p, d, &[1, 2, 3], Some(60.0), jobs, &|_, _| {}).unwrap()
}

#[test]
fn a_tiny_sweep_is_deterministic_and_its_statistics_are_those_of_the_runs() {
    let p = Prepared::new(&scenario_path("sea_state_2"), Vec::new()).unwrap();
    let d = data(&p.base);
    let a = tiny(&p, &d, 2);
    let b = tiny(&p, &d, 2);
    let c = tiny(&p, &d, 1);
    assert_eq!(a.stats, b.stats, "two sweeps differ");
    assert_eq!(a.stats, c.stats, "the number of jobs changed the numbers");
    assert_eq!(a.seeds, vec![1, 2, 3]);
    assert!(a.incomplete.is_empty());
    let evals = |s: &SweepResult| {
        s.runs
            .iter()
            .map(|r| (r.seed, r.metrics.evaluation))
            .collect::<Vec<_>>()
    };
    assert_eq!(evals(&a), evals(&b));
    // Each run is the run `dp simulate --seed S --duration 60` evaluates.
    let dir = tempfile::tempdir().unwrap();
    let mut individual = Vec::new();
    for (k, seed) in [1u64, 2, 3].into_iter().enumerate() {
        let opts = RunOptions {
            out: dir.path().join(seed.to_string()),
            seed: Some(seed),
            duration: Some(60.0),
            plots: false,
        };
        let m = simulate(&p.base, &d, &opts, &mut |_, _| {}).unwrap();
        assert_eq!(m.evaluation, a.runs[k].metrics.evaluation, "seed {seed}");
        assert_eq!(m.steps, a.runs[k].metrics.steps);
        individual.push(m);
    }
    // Seeds matter: the runs differ.
    assert_ne!(individual[0].evaluation.position, individual[1].evaluation.position);
    // Mean, std and worst of every metric are those of the individual runs.
    let values: Vec<_> = individual.iter().map(metric_values).collect();
    assert!(values[0].len() >= 40, "{} metrics", values[0].len());
    for (key, agg) in &a.stats {
        let col: Vec<(u64, f64)> = values.iter().zip([1u64, 2, 3]).map(|(v, s)| (s, v[key])).collect();
        let expect = aggregate(&col).unwrap();
        let close = |x: f64, y: f64| (x - y).abs() <= 1e-12 * x.abs().max(y.abs()).max(1e-300);
        assert!(
            close(agg.mean, expect.mean) && close(agg.std, expect.std),
            "{key}: {agg:?} vs {expect:?}"
        );
        assert_eq!(
            (agg.worst, agg.worst_seed, agg.n),
            (expect.worst, expect.worst_seed, 3),
            "{key}"
        );
    }
    let x: Vec<f64> = values.iter().map(|v| v["position.x.signed_mean"]).collect();
    let mean = x.iter().sum::<f64>() / 3.0;
    let std = (x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / 2.0).sqrt();
    let s = a.stats["position.x.signed_mean"];
    assert!(
        (s.mean - mean).abs() <= 1e-15 && (s.std - std).abs() <= 1e-15,
        "{s:?} vs {mean}, {std}"
    );
}

fn err(spec: &str) -> String {
    match Vary::parse(spec) {
        Err(e) => e,
        Ok(v) => Prepared::new(&scenario_path("sea_state_2"), vec![v])
            .map(|_| ())
            .unwrap_err(),
    }
}

#[test]
fn vary_errors_name_the_key() {
    for (spec, key, what) in [
        ("crane.max_lod_t=250..1000", "crane.max_lod_t", "unknown field"),
        ("crane.max_load_t=abc", "crane.max_load_t", "not lo..hi"),
        ("crane.max_load_t=900..100", "crane.max_load_t", "lo > hi"),
        ("crane.max_load_t=250..inf", "crane.max_load_t", "finite"),
        ("crane.max_load_t=250..5000", "crane.max_load_t", "rating"),
        (
            "environment.waves.hs_m=0.2..50",
            "environment.waves.hs_m",
            "out of range",
        ),
        (
            "environment.wavs.hs_m=0.2..0.5",
            "environment.wavs.hs_m",
            "unknown field",
        ),
        ("crane=1..2", "crane", "not a number"),
        (
            "sensors.position_sigma[7]=0.01..0.05",
            "sensors.position_sigma[7]",
            "out of range",
        ),
        ("seed=1..9", "seed", "sets the seed itself"),
    ] {
        let e = err(spec);
        assert!(e.contains(&format!("`{key}`")) && e.contains(what), "{spec}: {e}");
    }
    assert!(err("crane.max_load_t").contains("key=lo..hi"));
    // A key varied twice.
    let v = Vary::parse("crane.max_load_t=250..1000").unwrap();
    let e = Prepared::new(&scenario_path("sea_state_2"), vec![v.clone(), v]).unwrap_err();
    assert!(e.contains("twice"), "{e}");
}

#[test]
fn vary_draws_each_runs_values_from_its_seed_inside_the_range() {
    let vary = [
        "crane.max_load_t=250..1000",
        "environment.waves.hs_m=0.2..0.5",
        "sensors.position_sigma[1]=0.01..0.05",
        "environment.waves.components=60..200",
    ]
    .map(|s| Vary::parse(s).unwrap())
    .to_vec();
    let p = Prepared::new(&scenario_path("sea_state_2"), vary).unwrap();
    let mut first = Vec::new();
    for seed in 1..=20u64 {
        let v = p.values(seed);
        assert_eq!(v, p.values(seed), "not deterministic");
        assert!((250.0..=1000.0).contains(&v[0]) && (0.2..=0.5).contains(&v[1]) && (0.01..=0.05).contains(&v[2]));
        let b = p.bundle_with(&v).unwrap();
        let s = &b.scenario;
        assert_eq!(s.crane.max_load_t, v[0]);
        assert_eq!(s.environment.waves.as_ref().unwrap().hs_m, v[1]);
        assert_eq!(s.sensors.position_sigma, [0.02, v[2], 0.001]);
        assert_eq!(s.environment.waves.as_ref().unwrap().components, v[3].round() as usize);
        // Everything else is the scenario file's.
        let mut back = s.clone();
        back.crane.max_load_t = p.base.scenario.crane.max_load_t;
        back.sensors = p.base.scenario.sensors.clone();
        back.environment.waves = p.base.scenario.environment.waves.clone();
        assert_eq!(back, p.base.scenario);
        first.push(v[0]);
    }
    // The draws spread over the range.
    let (lo, hi) = first
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), x| (a.min(*x), b.max(*x)));
    assert!(lo < 400.0 && hi > 850.0, "{lo}..{hi}");
}
