//! Property test of the observer step: finite inputs with valid gains give finite
//! outputs, or a reported divergence — never a non-finite estimate.

mod common;

use common::*;
use dp_model::Vec3;
use dp_model::observer::{CraneGeometry, Observer};
use dp_model::sensors::Measurement;
use proptest::prelude::*;

fn gains(file: &str) -> dp_config::gains::ObserverGains {
    let p = workspace().join("config/gains").join(file);
    dp_config::ScenarioBundle::load_gains(&p).unwrap().resolve()
}

fn observer(file: &str, mass_scale: f64) -> Observer {
    let b = bundle();
    let v = dp_model::vessel::VesselModel::new(&data().hydro, b.vessel.hydrodynamics).unwrap();
    let crane = CraneGeometry {
        tip: Vec3::from(b.vessel.crane_tip_m()),
        l0: b.vessel.crane.wire_length_m,
    };
    Observer::new(
        &gains(file),
        v.dp_mass * mass_scale,
        v.dp_damping * mass_scale,
        Vec3::zeros(),
        Some(crane),
    )
    .unwrap()
}

prop_compose! {
    /// A measurement near the set-point: offsets up to 5 m, heading up to 0.2 rad, attitude up
    /// to 0.05 rad, tension up to 1.2e7 N.
    fn measurement()(n in -5.0..5.0f64, e in -5.0..5.0f64, h in -0.2..0.2f64,
                     r in -0.05..0.05f64, p in -0.05..0.05f64, f in 0.0..1.2e7f64) -> Measurement {
        Measurement { north: n, east: e, heading: h, roll: r, pitch: p, tension: f, ..Measurement::default() }
    }
}

prop_compose! {
    fn command()(x in -4e5..4e5f64, y in -6e5..6e5f64, n in -3e7..3e7f64) -> Vec3 { Vec3::new(x, y, n) }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn finite_inputs_give_finite_estimates(
        file in prop_oneof![Just("default.toml"), Just("paper.toml"), Just("design_form.toml"), Just("paper_q_mass_scaled.toml")],
        scale in 0.5..1.5f64,
        steps in prop::collection::vec((measurement(), command()), 50..300),
    ) {
        let mut o = observer(file, scale);
        for (m, tau) in &steps {
            let e = o.step(m, tau, 0.1).expect("bounded inputs near the set-point do not diverge");
            let all = e.eta.iter().chain(e.nu.iter()).chain(e.bias.iter()).chain(e.crane.iter()).chain(e.crane_at_setpoint.iter());
            prop_assert!(all.copied().chain([e.k0]).all(f64::is_finite), "non-finite estimate {:?}", e);
        }
    }

    #[test]
    fn wild_finite_inputs_are_finite_or_reported(
        steps in prop::collection::vec((-1e6..1e6f64, -1e6..1e6f64, -10.0..10.0f64, 0.0..1e9f64), 1..200),
    ) {
        let mut o = observer("default.toml", 1.0);
        for (n, e, h, f) in &steps {
            let m = Measurement { north: *n, east: *e, heading: *h, roll: 0.0, pitch: 0.0, tension: *f, ..Measurement::default() };
            match o.step(&m, &Vec3::zeros(), 0.1) {
                Ok(est) => prop_assert!(est.eta.iter().chain(est.nu.iter()).chain(est.crane.iter()).all(|v| v.is_finite())),
                Err(d) => { prop_assert!(!d.reason.is_empty()); break; }
            }
        }
    }
}
