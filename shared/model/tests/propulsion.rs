//! Propulsion and allocation facts.

mod common;

use common::*;
use dp_model::Vec6;
use dp_model::control::Allocation;
use dp_model::propulsion::{Propulsion, UNIT_STATES, UnitOutput};

#[test]
fn allocation_is_a_right_inverse_of_the_configuration() {
    let b = bundle();
    let p = Propulsion::new(&b.vessel.propulsion, 0.01);
    let t = p.configuration();
    let a = Allocation::new(&b.vessel.propulsion.allocation).matrix();
    let prod = &t * &a;
    let err = (&prod - nalgebra::DMatrix::<f64>::identity(3, 3)).abs().max();
    assert!(err < 1e-12, "T B_TA − I = {err:e}\n{prod}");
}

/// Integrates the propulsion states with RK4 at `dt` for a vessel held at rest, feeding
/// `demand(t)` (N per unit) through the delay line; returns each step's unit outputs.
fn run(demand: impl Fn(f64) -> f64, seconds: f64) -> Vec<(f64, UnitOutput)> {
    let b = bundle();
    let dt = 0.01;
    let mut p = Propulsion::new(&b.vessel.propulsion, dt);
    let n = p.len();
    let mut x = vec![0.0; UNIT_STATES * n];
    let mut out = vec![UnitOutput::default(); n];
    let mut history = Vec::new();
    let nu = Vec6::zeros();
    let mut delayed = vec![0.0; n];
    for step in 0..(seconds / dt) as usize {
        let t = step as f64 * dt;
        p.delay(&vec![demand(t); n], &mut delayed);
        let f = |x: &[f64], out: &mut [UnitOutput]| {
            let mut dx = vec![0.0; x.len()];
            p.derivative(&nu, &delayed, x, &mut dx, out);
            dx
        };
        let k1 = f(&x, &mut out);
        history.push((t, out[0]));
        let shifted = |k: &[f64], h: f64| x.iter().zip(k).map(|(a, b)| a + h * dt * b).collect::<Vec<_>>();
        let k2 = f(&shifted(&k1, 0.5), &mut out);
        let k3 = f(&shifted(&k2, 0.5), &mut out);
        let k4 = f(&shifted(&k3, 1.0), &mut out);
        for i in 0..x.len() {
            x[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
    }
    history
}

#[test]
fn bollard_pull_at_rated_power() {
    // Bollard thrust ≈ 164 kN per unit at 960 kW (D = 3 m, the Wageningen B4-70 fit K_T = 0.4555 at
    // J = 0, n ≈ 2.1 rps from P = 2π n Q); within 5 %.
    let h = run(|_| 1.0e6, 60.0);
    let last = h.last().unwrap().1;
    assert!(
        (last.thrust / 164.0e3 - 1.0).abs() < 0.05,
        "bollard thrust {:.0} N",
        last.thrust
    );
    assert!(
        (last.fuel_index - 1.0).abs() < 1e-12,
        "the governor saturates at full fuel"
    );
    // Rated torque at (just below) rated speed: the power is within 2 % of 960 kW.
    let b = bundle();
    let e = &b.vessel.propulsion.engine;
    let power = last.engine_torque * std::f64::consts::TAU * last.speed * e.gear_ratio;
    assert!((power / 960.0e3 - 1.0).abs() < 0.02, "engine power {power:.0} W");
}

#[test]
fn step_demand_follows_after_the_delay_and_settles() {
    // A 100 kN step at t = 10 s: nothing before 10 s + the 1 s delay, then within 2 % of the
    // demand by 10 + 1 + 6 s (docs/model.md gives the measured settling time).
    let demand = 100.0e3;
    let h = run(|t| if t >= 10.0 { demand } else { 0.0 }, 40.0);
    for (t, o) in &h {
        if *t <= 11.0 {
            assert!(
                o.thrust.abs() < 1.0,
                "thrust {} N at t = {t} before the delay is over",
                o.thrust
            );
        }
    }
    let settled = h
        .iter()
        .rev()
        .find(|(_, o)| (o.thrust / demand - 1.0).abs() > 0.02)
        .map(|(t, _)| *t)
        .unwrap();
    assert!(
        settled - 11.0 < 6.0,
        "2 % settling {:.2} s after the delay",
        settled - 11.0
    );
    assert!(
        settled - 11.0 > 0.5,
        "settles implausibly fast: {:.2} s",
        settled - 11.0
    );
    let last = h.last().unwrap().1;
    assert!((last.thrust / demand - 1.0).abs() < 0.005);
    // Reversible: a negative demand gives a negative thrust of the same size (n|n|).
    let r = run(|_| -demand, 30.0).last().unwrap().1;
    assert!(
        (r.thrust + demand).abs() < 0.005 * demand,
        "reverse thrust {}",
        r.thrust
    );
    eprintln!("100 kN step: 2 % settling {:.2} s after the 1 s delay", settled - 11.0);
}
