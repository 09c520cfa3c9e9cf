//! The plant's RK4 step is converged at the default 0.01 s. The accuracy scenarios
//! (`config/scenarios/accuracy/`: sea state 2, 500 t ramping on, a steady wind; everything drawn
//! independently of the step size) at 100 Hz and 200 Hz must give the same motion and crane
//! load to well under what an engineer reads off a plot, and must not be identical (the step
//! size is really used). Over the whole 1800 s run the difference is 9e-7 m RMS in north
//! (docs/benchmarks.md, "Third round"); this test takes the first 300 s, into the lift.

use dp_sim::ClosedLoop;

mod common;

use common::{data, scenario};

fn run(hz: u32, seconds: f64) -> Vec<(f64, f64, f64, f64)> {
    let b = scenario(&format!("accuracy/ss2_steady_wind_{hz}hz"));
    let d = data(&b);
    let mut lp = ClosedLoop::new(&b, &d, b.scenario.seed).unwrap();
    let n = (seconds * b.scenario.rates.control_hz) as usize;
    (0..n)
        .map(|_| {
            let r = lp.tick().expect("no divergence");
            (r.truth.eta[0], r.truth.eta[1], r.truth.eta[5], r.truth.tension)
        })
        .collect()
}

#[test]
fn halving_the_plant_step_changes_the_motion_by_rounding_and_truncation_only() {
    let (a, b) = (run(100, 300.0), run(200, 300.0));
    assert_eq!(a.len(), b.len());
    let (mut dx, mut dy, mut dpsi, mut dt_rel, mut moved, mut peak) = (0.0f64, 0.0f64, 0.0f64, 0.0f64, 0.0f64, 0.0f64);
    for (p, q) in a.iter().zip(&b) {
        dx = dx.max((p.0 - q.0).abs());
        dy = dy.max((p.1 - q.1).abs());
        dpsi = dpsi.max((p.2 - q.2).abs());
        dt_rel = dt_rel.max((p.3 - q.3).abs());
        peak = peak.max(q.3.abs());
        moved = moved.max(p.0.abs()).max(p.1.abs());
    }
    // The vessel moves by up to 0.18 m; the step changes that by less than 0.1 mm (measured:
    // 1.3e-6 m north, 4.1e-6 m east at most), the heading by less than 1e-5 rad (measured
    // 1.1e-7) and the wire tension by less than 2 % of its peak (measured 0.5 %, 8 kN of
    // 1.56 MN: the stiff wire's wave-frequency content is where the step shows).
    let dt_rel = dt_rel / peak;
    assert!(moved > 0.01, "the vessel should move by centimetres: {moved}");
    assert!(dx < 1e-4 && dy < 1e-4, "north {dx:e} m, east {dy:e} m");
    assert!(dpsi < 1e-5, "heading {dpsi:e} rad");
    assert!(dt_rel < 2e-2, "tension {dt_rel:e} of its peak");
    assert!(dx > 0.0 || dy > 0.0, "the two step sizes gave the same positions");
}
