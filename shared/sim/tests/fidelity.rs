//! Beyond the paper: the levelled vessel (ballast on, fluid-memory plant: config/scenarios/beyond/),
//! its station keeping and the pump limit; and the uncertainty case against the seed spread.

use dp_config::ScenarioBundle;
use dp_sim::record::TickRecord;
use dp_sim::{ClosedLoop, Metrics};

mod common;

use common::{data, scenario};

fn records(b: &ScenarioBundle) -> Vec<TickRecord> {
    let d = data(b);
    let mut lp = ClosedLoop::new(b, &d, b.scenario.seed).unwrap();
    let n = (b.scenario.duration_s * b.scenario.rates.control_hz) as usize;
    (0..n).map(|_| lp.tick().expect("no divergence")).collect()
}

fn peak_in(rows: &[TickRecord], t0: f64, t1: f64, f: impl Fn(&TickRecord) -> f64) -> f64 {
    rows.iter()
        .filter(|r| r.truth.t >= t0 && r.truth.t <= t1)
        .map(|r| f(r).abs())
        .fold(0.0, f64::max)
}

#[test]
fn ballast_levels_the_vessel_under_500_t() {
    // Sea state 0, 500 t at the tip x = −115 m: unbalanced, 5.64e8 N m pitches the ship
    // 5.64e8 / C55 (5.03e10) = 0.0112 rad. The levelling system moves
    // 500 t · 115 m / 120 m = 479 t forward and keeps |θ| ≤ 1e-3 rad in the hold.
    let on = scenario("beyond/levelled_sea_state_0");
    let mut off = on.clone();
    off.scenario.ballast.enabled = false;
    let (r_on, r_off) = (records(&on), records(&off));
    let theta_off = peak_in(&r_off, 800.0, 1000.0, |r| r.truth.eta[4]);
    assert!((theta_off - 0.0112).abs() < 0.0005, "unlevelled pitch {theta_off}");
    let theta_on = peak_in(&r_on, 800.0, 1000.0, |r| r.truth.eta[4]);
    assert!(theta_on <= 1e-3, "levelled pitch in the hold {theta_on}");
    // The water moved: the feed-forward's 479 t less what the feedback finds the hull already
    // does. The load sinks the level ship by F / C33 = 4.905e6 / 3.168e7 = 0.155 m, and the
    // heave–pitch coupling C35 = 2.189e8 N m/m turns that into a bow-down 3.39e7 N m, worth
    // 28.8 t at 120 m: 450 t, within 2 % (the wire's horizontal pull at the tip adds a little).
    let moved = r_on[9000].truth.ballast.trim_t;
    assert!((moved / 450.4 - 1.0).abs() < 0.02, "ballast moved {moved} t");
    // The pump never exceeds its 3000 t/h and the tank limit holds.
    assert!(
        r_on.iter()
            .all(|r| r.truth.ballast.trim_rate_t_per_h.abs() <= 3000.0 + 1e-9)
    );
    // Without the pitch the tip does not swing aft: the surge offset during loading (50–800 s)
    // drops from ≈ 0.7 m to ≤ 0.10 m.
    let x_on = peak_in(&r_on, 50.0, 800.0, |r| r.truth.eta[0]);
    let x_off = peak_in(&r_off, 50.0, 800.0, |r| r.truth.eta[0]);
    assert!(x_on <= 0.10, "levelled surge offset {x_on} m");
    assert!(x_off > 0.5, "unlevelled surge offset {x_off} m");
    // No ballast columns move without the system.
    assert!(
        r_off
            .iter()
            .all(|r| r.truth.ballast.trim_t == 0.0 && r.truth.loads.ballast[4] == 0.0)
    );
}

fn metrics(b: &ScenarioBundle, seed: u64) -> Metrics {
    common::run_metrics(b, Some(seed))
}

#[test]
fn levelled_sea_state_2_holds_settles_and_returns_to_the_set_point() {
    let b = scenario("beyond/levelled_sea_state_2");
    let rows = records(&b);
    let hor = |r: &TickRecord| r.truth.eta[0].hypot(r.truth.eta[1]);
    let during = peak_in(&rows, 50.0, 800.0, hor);
    assert!(during <= 0.20, "max horizontal offset during loading {during} m");
    let m = metrics(&b, b.scenario.seed);
    assert!(
        m.evaluation.dp.settle_after_loading_s.is_some(),
        "not settled within the hold"
    );
    // After the offload (1750 s) the mean offset over the last 50 s is back inside 0.1 m.
    let tail: Vec<_> = rows.iter().filter(|r| r.truth.t >= 1750.0).collect();
    let mean_x = tail.iter().map(|r| r.truth.eta[0]).sum::<f64>() / tail.len() as f64;
    assert!(mean_x.abs() < 0.1, "mean surge offset after the offload {mean_x} m");
}

#[test]
fn the_pump_limit_shows_as_residual_trim_at_high_load() {
    // 1000 t at double rate: the feed-forward asks 958 t over the 750 s ramp ≈ 4600 t/h
    // against the 3000 t/h pumps: the pump runs at its limit and the trim lags.
    let rows = records(&scenario("beyond/levelled_high_load"));
    let saturated = rows
        .iter()
        .filter(|r| r.truth.t > 100.0 && r.truth.t < 400.0)
        .all(|r| (r.truth.ballast.trim_rate_t_per_h - 3000.0).abs() < 1e-6);
    assert!(saturated, "the pump is not at its capacity during the ramp");
    let theta = peak_in(&rows, 450.0, 500.0, |r| r.truth.eta[4]);
    assert!(theta > 1e-3, "high-load residual trim {theta}");
}

#[test]
fn uncertainty_differs_from_sea_state_2_beyond_the_seed_spread() {
    // With K3/K4 scaled by the nominal M, the observer's halved M and D are a real model error:
    // the surge crane-load RMSE rises and the position lag falls, in every seed, by more than
    // three standard deviations of the nominal case's seed-to-seed spread (20-seed sweep:
    // surge crane RMSE 3075 ± 46 N → 3300 ± 51 N; north lag 1.57 ± 0.03 s → 0.59 ± 0.03 s).
    // On the levelled fluid-memory plant (beyond the paper) where these figures were taken.
    let levelled = |name: &str| {
        let mut b = scenario(name);
        b.scenario.ballast.enabled = true;
        b.vessel.hydrodynamics = dp_config::vessel::Hydrodynamics::FluidMemory;
        b
    };
    let (nominal, unc) = (levelled("sea_state_2"), levelled("uncertainty"));
    let seeds = [1u64, 2, 3];
    let pairs: Vec<(Metrics, Metrics)> = seeds
        .iter()
        .map(|&s| (metrics(&nominal, s), metrics(&unc, s)))
        .collect();
    let fx = |m: &Metrics| m.evaluation.crane.as_ref().unwrap().fx.rmse;
    let lag = |m: &Metrics| m.evaluation.position.as_ref().unwrap().x.lag_s;
    for (a, b) in &pairs {
        assert!(fx(b) - fx(a) > 3.0 * 46.0, "surge crane RMSE {} vs {}", fx(b), fx(a));
        assert!(lag(a) - lag(b) > 3.0 * 0.03, "north lag {} vs {}", lag(b), lag(a));
    }
}
