//! Physical facts of the vessel plant: the wave spectrum and its realisation, the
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
    // The spectrum itself integrates to Hs (the DNV form gives 4√m0 = 0.4996 m for Hs 0.5 m).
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
    // Natural periods from the data set's restoring and A(ω), iterated: heave 7.45 s, roll 18.2 s,
    // pitch 7.13 s; within 10 %.
    let b = quiet_bundle();
    for (dof, offset, expected) in [(2, 0.5, 7.45), (3, 0.02, 18.2), (4, 0.005, 7.13)] {
        for hydro in [
            dp_config::vessel::Hydrodynamics::FluidMemory,
            dp_config::vessel::Hydrodynamics::PaperEq1,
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
    // The earth-vertical load does not push the vessel sideways or ahead: no steady surge or
    // sway speed is left. The sudden load's heave–pitch transient couples into surge through
    // the added mass and damping (A15, B15), and with no surge restoring the vessel keeps what
    // that transient moved it: 25 mm with eq. 1's A(ω), B(ω) (under 10 mm with fluid memory),
    // small against the 0.87 m the pitch swings the tip.
    let nu = p.nu();
    assert!(nu[0].abs() < 1e-4 && nu[1].abs() < 1e-9, "speed {:?}", nu);
    assert!(eta[0].abs() < 0.05 && eta[1].abs() < 1e-6, "drift {:?}", eta);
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
    // Derived from the data set (mean drift 2∫D(ω,β)S(ω)dω, first-order rms (∫|F|²S dω)^½): beam sea Hs 0.5 m, ω_p 0.8 rad/s: mean sway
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
    // The fluid-memory plant: the current through the quadratic hull drag.
    let mut b = quiet_bundle();
    b.vessel.hydrodynamics = dp_config::vessel::Hydrodynamics::FluidMemory;
    b.scenario.environment.current = Some(current(0.5, 0.0));
    let mut p = Plant::new(&b.scenario, &b.vessel, data()).unwrap();
    // At rest in a 0.5 m/s current from north (u_r = +0.5 m/s): the ITTC-57 friction load
    // X = −½ρS(1 + k)C_f u_r² with Rn = 8.75e7, C_f = 0.075/(log10 Rn − 2)² = 2.124e-3:
    // −1.48 kN, towards south.
    let rn: f64 = 175.0 * 0.5 / 1e-6;
    let cf = 0.075 / (rn.log10() - 2.0).powi(2);
    let x = -0.5 * 1025.0 * 4927.6 * 1.1 * cf * 0.25;
    let o = p.output();
    assert!(
        (o.loads.current[0] / x - 1.0).abs() < 1e-3,
        "{} vs {x}",
        o.loads.current[0]
    );
    for _ in 0..3000 {
        p.step(&[0.0; 5]);
    }
    let o = p.output();
    // A current from north flows south: the free vessel is pushed south.
    assert!(o.eta[0] < 0.0 && o.nu[0] < 0.0, "{:?}", o.eta);
    assert!(o.loads.current[0] < 0.0);
}

/// Hand figures of the quadratic current load (ITTC-57 friction line in surge, Hoerner's
/// cross-flow drag in sway and yaw) for the S-175 at rest, heading 0: L 175 m, B 25.4 m,
/// T 9.5 m, S 4927.6 m², ρ 1025 kg/m³, B/2T = 1.337 → C_d2D = 0.754.
fn hand_current_load(speed: f64, from_deg: f64) -> (f64, f64) {
    let (u_c, v_c) = (
        -speed * from_deg.to_radians().cos(),
        -speed * from_deg.to_radians().sin(),
    );
    let (u_r, v_r) = (-u_c, -v_c);
    let rn = 175.0 * u_r.abs() / 1e-6;
    let cf = 0.075 / (f64::log10(rn) - 2.0).powi(2);
    let x = -0.5 * 1025.0 * 4927.6 * 1.1 * cf * u_r.abs() * u_r;
    let cd = 0.759941 + (0.691442 - 0.759941) * (25.4 / 19.0 - 1.30807) / (1.63918 - 1.30807);
    let y = -0.5 * 1025.0 * 9.5 * cd * 175.0 * v_r.abs() * v_r;
    (x, y)
}

#[test]
fn current_load_at_two_directions_matches_the_quadratic_formulas() {
    for (speed, from, x_hand, y_hand) in [
        // The current scenario: 0.6 m/s from 210°, u_c = 0.520, v_c = 0.300 m/s:
        // ≈ +1.6 kN surge, ≈ +58 kN sway (the hand figures of the load notes).
        (0.6, 210.0, 1.6e3, 58e3),
        // From the east (090°): a pure beam current towards port, −½ρTC_d L v² = −231 kN.
        (0.6, 90.0, 0.0, -231e3),
    ] {
        let mut b = quiet_bundle();
        b.vessel.hydrodynamics = dp_config::vessel::Hydrodynamics::FluidMemory;
        b.scenario.environment.current = Some(current(speed, from));
        let mut p = Plant::new(&b.scenario, &b.vessel, data()).unwrap();
        let l = p.output().loads.current;
        let (x, y) = hand_current_load(speed, from);
        // The formulas evaluated by hand to 3 %, and exactly (1e-6) by the same expressions;
        // the surge friction of a beam current is zero (u_r = 0).
        assert!(
            (x - x_hand).abs() <= 0.03 * x_hand.abs() + 1.0,
            "from {from}: X hand {x}"
        );
        assert!((y / y_hand - 1.0).abs() < 0.03, "from {from}: Y hand {y}");
        assert!(
            (l[0] - x).abs() <= 1e-6 * x.abs() + 1e-6,
            "from {from}: X {} vs {x}",
            l[0]
        );
        assert!((l[1] / y - 1.0).abs() < 1e-6, "from {from}: Y {} vs {y}", l[1]);
        // The mean environment load (bias and integrator start) is the same current load.
        let env = p.mean_environment_load();
        assert!((env[1] / y - 1.0).abs() < 1e-6, "from {from}: mean Y {}", env[1]);
    }
}

#[test]
fn eq1_current_load_is_the_linear_damping_on_the_relative_velocity() {
    // The paper's eq. 1: the current enters through D_s ν_r and C(ν_r) ν_r. At rest (ν = 0) in
    // a current ν_c: surge and sway are exactly (D_s ν_c), the Coriolis force rows vanish for a
    // translation; yaw adds the Munk moment (M₁₁ − M₂₂) u_r v_r of C(ν_r) ν_r (Fossen 2021,
    // Thm 3.2 with ν_r = −ν_c).
    for (speed, from) in [(0.6, 210.0), (0.6, 90.0), (0.3, 0.0)] {
        let mut b = quiet_bundle();
        assert_eq!(b.vessel.hydrodynamics, dp_config::vessel::Hydrodynamics::PaperEq1);
        b.scenario.environment.current = Some(current(speed, from));
        let mut p = Plant::new(&b.scenario, &b.vessel, data()).unwrap();
        let l = p.output().loads.current;
        let f = f64::to_radians(from);
        let (u_c, v_c) = (-speed * f.cos(), -speed * f.sin());
        let nu_c = Vec6::new(u_c, v_c, 0.0, 0.0, 0.0, 0.0);
        let want = p.vessel().linear_damping() * nu_c;
        let m = &p.vessel().m;
        let (u, v) = (-u_c, -v_c);
        let munk = (m[(0, 0)] * u + m[(0, 1)] * v) * v - (m[(1, 0)] * u + m[(1, 1)] * v) * u;
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * b.abs().max(1.0);
        assert!(close(l[0], want[0]), "from {from}: X {} vs D_s ν_c {}", l[0], want[0]);
        assert!(close(l[1], want[1]), "from {from}: Y {} vs D_s ν_c {}", l[1], want[1]);
        assert!(
            close(l[5], want[5] + munk),
            "from {from}: N {} vs {}",
            l[5],
            want[5] + munk
        );
        // The mean environment load (bias and DP start) is the same current load.
        let env = p.mean_environment_load();
        assert!(close(env[0], l[0]) && close(env[1], l[1]), "from {from}: mean {env:?}");
    }
    // The size the paper's plant gives the 0.6 m/s current from 210°: D(ω_min) ≈ diag(4.759e5,
    // 3.588e5, …) N s/m (parameters of the data set) times (0.520, 0.300) m/s ≈ 247 kN, 108 kN.
    let mut b = quiet_bundle();
    b.scenario.environment.current = Some(current(0.6, 210.0));
    let l = Plant::new(&b.scenario, &b.vessel, data())
        .unwrap()
        .output()
        .loads
        .current;
    assert!((l[0] / 247.3e3 - 1.0).abs() < 0.02, "X {}", l[0]);
    assert!((l[1] / 107.6e3 - 1.0).abs() < 0.03, "Y {}", l[1]);
}

#[test]
fn advance_speed_through_the_water_changes_thrust() {
    // Same propeller speeds, vessel at rest: a current from astern (flowing forward, u_r < 0)
    // lowers J to its clamp 0 — bollard; a current from ahead (u_r > 0) raises J and lowers
    // K_T = 0.4555 − 0.369 J, so the propellers give less thrust.
    let thrust = |cur: Option<(f64, f64)>| {
        let mut b = quiet_bundle();
        b.scenario.environment.current = cur.map(|(s, f)| current(s, f));
        let mut p = Plant::new(&b.scenario, &b.vessel, data()).unwrap();
        p.set_unit_speeds(&[1.5, 1.5, 0.0, 0.0, 0.0]);
        p.output().loads.thrust[0]
    };
    let still = thrust(None);
    let head = thrust(Some((1.0, 0.0)));
    // J = V_A / (n D) = 1.0 / (1.5 · 3) = 0.222: T/T_0 = 1 − 0.369 · 0.222 / 0.4555 = 0.82.
    assert!(still > 0.0, "{still}");
    assert!(
        (head / still - 0.820).abs() < 0.005,
        "head current {head} vs still {still}"
    );
    assert_eq!(
        thrust(Some((1.0, 180.0))),
        still,
        "a following current is clamped at J = 0"
    );
}
