//! The dynamically sized baseline observer of the step benchmark (benches/common/observer_baseline.rs)
//! computes what the fixed-size `Observer` computes: both over runs of noisy, loaded inputs.

#[path = "../benches/common/observer_baseline.rs"]
mod observer_baseline;

use dp_config::gains::{K5Form, ObserverGains, Scaling, TipCorrection};
use dp_model::math::{Mat3, Vec3};
use dp_model::observer::Observer;
use dp_model::sensors::Measurement;
use dp_model::test_support::{paper_crane, paper_gains};
use observer_baseline::BaselineObserver;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

fn gains(k5_form: K5Form, tip_correction: TipCorrection) -> ObserverGains {
    paper_gains(Scaling::MassScaled, k5_form, tip_correction)
}

const M: [[f64; 3]; 3] = [
    [2.6415e7, 0.0, 0.0],
    [0.0, 3.9720e7, 1.2129e7],
    [0.0, 1.2129e7, 7.6400e10],
];
const D: [[f64; 3]; 3] = [[4.759e5, 0.0, 0.0], [0.0, 3.588e5, 0.0], [0.0, 0.0, 3.442e9]];

fn m3(a: &[[f64; 3]; 3]) -> Mat3 {
    Mat3::from_fn(|i, j| a[i][j])
}

fn close(a: &Vec3, b: &Vec3, what: &str, k: usize) {
    for i in 0..3 {
        let tol = 1e-9 * a[i].abs().max(b[i].abs()) + 1e-300;
        assert!((a[i] - b[i]).abs() <= tol, "step {k}: {what}[{i}] {} vs {}", a[i], b[i]);
    }
}

/// Both implementations over 600 steps of a noisy, loaded, slightly offset vessel.
fn compare(k5_form: K5Form, tip: TipCorrection) {
    let g = gains(k5_form, tip);
    let crane = paper_crane();
    let eta_ref = [0.0, 0.0, 0.0];
    let mut fixed = Observer::new(&g, m3(&M), m3(&D), Vec3::from(eta_ref), Some(crane)).unwrap();
    let mut dynamic = BaselineObserver::new(&g, &M, &D, eta_ref, Some(crane)).unwrap();
    let bias = [1.0e5, -4.0e4, 2.0e6];
    fixed.set_bias(Vec3::from(bias));
    dynamic.set_bias(bias);
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut n = move || -> f64 { StandardNormal.sample(&mut rng) };
    let dt = 0.1;
    for k in 0..600 {
        let t = k as f64 * dt;
        let y = Measurement {
            north: 0.3 + 0.05 * (0.8 * t).sin() + 0.02 * n(),
            east: -0.1 + 0.03 * (0.8 * t + 1.0).sin() + 0.02 * n(),
            heading: 0.002 * (0.05 * t).sin() + 0.001 * n(),
            roll: 0.002 * (0.7 * t).sin(),
            pitch: 0.011 + 0.001 * (0.9 * t).sin(),
            tension: 4.905e6 * (1.0 + 4e-4 * n()),
            ..Measurement::default()
        };
        let tau = Vec3::new(-2.0e5 + 1e4 * n(), 5.0e4, -1.0e6);
        let a = fixed.step(&y, &tau, dt).unwrap();
        let b = dynamic.step(&y, &tau, dt).unwrap();
        close(&a.eta, &b.eta, "eta", k);
        close(&a.nu, &b.nu, "nu", k);
        close(&a.bias, &b.bias, "bias", k);
        close(&a.crane, &b.crane, "crane", k);
        close(&a.crane_at_setpoint, &b.crane_at_setpoint, "crane_at_setpoint", k);
        close(&a.innovation, &b.innovation, "innovation", k);
        assert_eq!(a.k0, b.k0);
    }
}

#[test]
fn baseline_matches_the_fixed_size_observer() {
    compare(K5Form::Additive, TipCorrection::Rotation);
}

#[test]
fn baseline_matches_with_the_other_crane_readings() {
    compare(K5Form::Relative, TipCorrection::Printed);
    compare(K5Form::Additive, TipCorrection::None);
}

#[test]
fn baseline_without_crane_matches() {
    let g = gains(K5Form::Additive, TipCorrection::Rotation);
    let mut fixed = Observer::new(&g, m3(&M), m3(&D), Vec3::zeros(), None).unwrap();
    let mut dynamic = BaselineObserver::new(&g, &M, &D, [0.0; 3], None).unwrap();
    for k in 0..300 {
        let t = k as f64 * 0.1;
        let y = Measurement {
            north: (0.3 * t).sin(),
            east: 0.5,
            heading: 0.01,
            ..Measurement::default()
        };
        let a = fixed.step(&y, &Vec3::new(1e5, 0.0, 0.0), 0.1).unwrap();
        let b = dynamic.step(&y, &Vec3::new(1e5, 0.0, 0.0), 0.1).unwrap();
        close(&a.eta, &b.eta, "eta", k);
        close(&a.nu, &b.nu, "nu", k);
    }
}
