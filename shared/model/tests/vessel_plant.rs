//! Physical facts of the vessel plant (issue 2): the wave spectrum and its realisation, the
//! natural periods, static equilibrium under a crane-tip load, wave-load magnitudes against
//! the data set, the vessel at rest without input, and determinism.

mod common;

use common::*;
use dp_model::math::{Vec3, Vec6};
use dp_model::plant::{ExternalLoad, Plant};
use dp_model::rng::{Stream, stream};
use dp_model::waves::{Jonswap, WaveComponents, WaveLoads};

const SS2: Jonswap = Jonswap {
    hs: 0.5,
    omega_p: 0.8,
    gamma: 3.3,
};

#[test]
fn jonswap_realisation_has_the_significant_height_and_variance() {
    // The spectrum itself integrates to Hs (parameters.md: 0.4996 m for Hs 0.5 m).
    let n = 200_000;
    let (lo, hi) = (0.05, 6.0);
    let dw = (hi - lo) / n as f64;
    let m0: f64 = (0..n).map(|k| SS2.density(lo + (k as f64 + 0.5) * dw) * dw).sum();
    assert!(
        (4.0 * m0.sqrt() - 0.5).abs() < 0.005,
        "Hs of the spectrum {}",
        4.0 * m0.sqrt()
    );
    // The default realisation (120 components over 0.25-3.0 rad/s) integrates to Hs within 1 %.
    for seed in 1..=5 {
        let c = WaveComponents::realise(&SS2, 120, 0.25, 3.0, &mut stream(seed, Stream::Waves));
        assert!((c.hs() - 0.5).abs() < 0.01 * 0.5, "seed {seed}: realised Hs {}", c.hs());
    }
    // The sampled elevation's variance over a long record matches m0 within 5 %.
    let c = WaveComponents::realise(&SS2, 120, 0.25, 3.0, &mut stream(1, Stream::Waves));
    let (dt, steps) = (0.5, 200_000); // 27.8 h
    let var = (0..steps).map(|k| c.elevation(k as f64 * dt).powi(2)).sum::<f64>() / steps as f64;
    assert!((var / c.m0() - 1.0).abs() < 0.05, "variance {var} vs m0 {}", c.m0());
}

/// Mean period between upward zero crossings of a decaying signal.
fn zero_crossing_period(signal: &[(f64, f64)]) -> f64 {
    let ups: Vec<f64> = signal
        .windows(2)
        .filter(|w| w[0].1 < 0.0 && w[1].1 >= 0.0)
        .map(|w| w[0].0 + (-w[0].1) / (w[1].1 - w[0].1) * (w[1].0 - w[0].0))
        .collect();
    assert!(ups.len() >= 3, "too few oscillations");
    (ups[ups.len() - 1] - ups[0]) / (ups.len() - 1) as f64
}

#[test]
fn free_decay_natural_periods() {
    // parameters.md §1: heave 7.45 s, roll 18.2 s, pitch 7.13 s (derived); within 10 %.
    let b = quiet_bundle();
    for (dof, offset, expected) in [(2, 0.5, 7.45), (3, 0.02, 18.2), (4, 0.005, 7.13)] {
        for hydro in [
            dp_config::vessel::Hydrodynamics::FluidMemory,
            dp_config::vessel::Hydrodynamics::FixedAddedMass,
        ] {
            let mut v = b.vessel.clone();
            v.hydrodynamics = hydro;
            let mut p = Plant::new(&b.scenario, &v, data()).unwrap();
            let mut eta = Vec6::zeros();
            eta[dof] = offset;
            p.set_motion(&eta, &Vec6::zeros());
            let mut sig = Vec::new();
            for _ in 0..10_000 {
                p.step(&[0.0; 5]);
                sig.push((p.time(), p.eta()[dof]));
            }
            let t = zero_crossing_period(&sig);
            assert!(
                (t / expected - 1.0).abs() < 0.10,
                "{hydro:?} DOF {dof}: period {t:.3} s, expected {expected} s"
            );
        }
    }
}

#[test]
fn static_equilibrium_under_a_500_t_tip_load() {
    // A vertical 500 t load at the crane tip (x −115 m, z −79.28 m), applied along the earth
    // vertical. Heave and pitch settle where C33 z + C35 θ = F and C53 z + C55 θ = F a(θ),
    // a(θ) the tip's horizontal arm (115 m cos θ + 79.28 m sin θ): within 2 %.
    let b = quiet_bundle();
    let mut p = Plant::new(&b.scenario, &b.vessel, data()).unwrap();
    let f = 500.0e3 * 9.81;
    let tip = Vec3::from(b.vessel.crane_tip_m());
    p.set_external_load(ExternalLoad {
        ned_force: Vec3::new(0.0, 0.0, f),
        ned_point: tip,
        ..Default::default()
    });
    for _ in 0..80_000 {
        p.step(&[0.0; 5]);
    }
    let c = &data().hydro.c;
    let solve = |arm: f64| {
        let det = c[2][2] * c[4][4] - c[2][4] * c[4][2];
        (
            (f * c[4][4] - c[2][4] * f * arm) / det,
            (c[2][2] * f * arm - c[4][2] * f) / det,
        )
    };
    let (mut z, mut th) = solve(-tip.x);
    for _ in 0..20 {
        (z, th) = solve(-tip.x * th.cos() - tip.z * th.sin());
    }
    let eta = p.eta();
    assert!((th - 0.011).abs() < 0.0005, "restoring-equation pitch {th}");
    assert!((eta[2] / z - 1.0).abs() < 0.02, "heave {} vs {z}", eta[2]);
    assert!((eta[4] / th - 1.0).abs() < 0.02, "pitch {} vs {th}", eta[4]);
    // The earth-vertical load does not push the vessel sideways or ahead.
    assert!(eta[0].abs() < 0.01 && eta[1].abs() < 1e-6, "drift {:?}", eta);
}

fn wave_loads(from_deg: f64, seed: u64) -> WaveLoads {
    let d = data();
    let c = WaveComponents::realise(&SS2, 120, 0.25, 3.0, &mut stream(seed, Stream::Waves));
    let mut w = WaveLoads::new(&c, 0.1, &d.force_rao, &d.drift, true, true).unwrap();
    let travel = dp_model::env::wave_travel_direction(from_deg.to_radians());
    w.set_heading(dp_model::env::relative_wave_heading(travel, 0.0));
    w
}

#[test]
fn beam_and_head_sea_loads_match_the_data_set() {
    // parameters.md §1 (derived from the data set): beam sea Hs 0.5 m, ω_p 0.8 rad/s: mean sway
    // drift 30.5 kN, first-order sway rms 2.23e6 N; head sea: mean surge drift −1.77 kN. 10 %.
    // Beam sea: waves from the west travel east, towards starboard of a ship heading north.
    let mut sway_drift = 0.0;
    let mut rms = 0.0;
    let seeds = 4;
    for seed in 1..=seeds {
        let mut w = wave_loads(270.0, seed);
        sway_drift += w.drift()[1] / seeds as f64;
        // The vessel is held: the loads depend on time only. 3 h at 0.1 s.
        let steps = 108_000;
        let mut s2 = 0.0;
        for _ in 0..steps {
            let tau = w.load_now();
            s2 += tau[1] * tau[1];
            w.advance();
        }
        rms += (s2 / steps as f64).sqrt() / seeds as f64;
    }
    assert!(
        (sway_drift / 30.5e3 - 1.0).abs() < 0.10,
        "beam-sea sway drift {sway_drift:.0} N"
    );
    assert!(
        (rms / 2.23e6 - 1.0).abs() < 0.10,
        "beam-sea first-order sway rms {rms:.3e} N"
    );
    let head: f64 = (1..=seeds).map(|s| wave_loads(0.0, s).drift()[0]).sum::<f64>() / seeds as f64;
    assert!((head / -1.77e3 - 1.0).abs() < 0.10, "head-sea surge drift {head:.0} N");
}

#[test]
fn drift_yaw_sign_is_repaired_only_where_the_source_is_wrong() {
    // Headings 190–350°: X and Y already mirror the 0–180° values in the source; the yaw did not.
    let t = &data().drift;
    let fixed = dp_model::waves::repaired_drift(t);
    for h in 19..36 {
        let m = 36 - h;
        for f in 0..t.freqs.len() {
            assert_eq!(fixed[0][f][h], t.amp[0][f][h], "surge unchanged");
            assert_eq!(fixed[1][f][h], t.amp[1][f][h], "sway unchanged");
            assert_eq!(fixed[2][f][h], -t.amp[2][f][m], "yaw mirrored");
        }
    }
}

#[test]
fn without_environment_or_input_the_vessel_stays_at_rest() {
    let b = quiet_bundle();
    let mut p = Plant::new(&b.scenario, &b.vessel, data()).unwrap();
    for _ in 0..60_000 {
        p.step(&[0.0; 5]);
    }
    let e = p.eta();
    assert!(e.iter().all(|v| v.abs() < 1e-9), "η after 600 s: {e:?}");
}

fn run_waves(seed: u64) -> Vec<u64> {
    let mut b = quiet_bundle();
    b.scenario.seed = seed;
    b.scenario.environment.waves = Some(waves(0.5, 0.8, 210.0));
    b.scenario.environment.wind = Some(wind(2.5, 210.0));
    let mut p = Plant::new(&b.scenario, &b.vessel, data()).unwrap();
    let mut bits = Vec::new();
    for _ in 0..300 {
        for _ in 0..10 {
            p.step(&[0.0; 5]);
        }
        let o = p.output();
        bits.extend(
            o.eta
                .iter()
                .chain(o.loads.wave1.iter())
                .chain(o.loads.wind.iter())
                .map(|v| v.to_bits()),
        );
    }
    bits
}

#[test]
fn same_seed_same_bits_other_seed_other_waves() {
    let a = run_waves(11);
    assert_eq!(a, run_waves(11), "a rerun with the same seed differs");
    assert_ne!(a, run_waves(12), "another seed gives the same wave loads");
}

#[test]
fn current_pushes_the_vessel_downstream() {
    let mut b = quiet_bundle();
    b.scenario.environment.current = Some(current(0.5, 0.0));
    let mut p = Plant::new(&b.scenario, &b.vessel, data()).unwrap();
    for _ in 0..3000 {
        p.step(&[0.0; 5]);
    }
    let o = p.output();
    // A current from north flows south: the free vessel drifts south, with the current load.
    assert!(o.eta[0] < -0.5 && o.nu[0] < 0.0, "{:?}", o.eta);
    assert!(o.loads.current[0] < 0.0);
}
