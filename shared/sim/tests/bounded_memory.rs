//! The end-of-run figures computed as the run goes, in constant memory: the same figures, bit
//! for bit, as the whole-series computation they replace for a 30-minute scenario, and within
//! the stated resolution for a run longer than the bounded series; the plot series of a long
//! run stays within its capacity and keeps every peak.

use dp_config::ScenarioBundle;
use dp_model::math::ssa;
use dp_sim::ClosedLoop;
use dp_sim::metrics::{
    CraneStats, DpPerformance, ErrorStats, Evaluation, Evaluator, LAG_CAPACITY, MAX_LAG_S, Peaks, PositionStats,
    SETTLE_BAND_M, Sample, Tracking, lag, moving_average, rms_difference,
};
use dp_sim::series::Series;

mod common;

use common::data;

/// The whole-series computation (the figures as every run computed them before they were
/// streamed): slices of the whole run.
fn whole_series_stats(est: &[f64], truth: &[f64], dt: f64, angle: bool) -> ErrorStats {
    let e: Vec<f64> = est
        .iter()
        .zip(truth)
        .map(|(e, t)| if angle { ssa(e - t) } else { e - t })
        .collect();
    let n = e.len().max(1) as f64;
    ErrorStats {
        signed_mean: e.iter().sum::<f64>() / n,
        rmse: (e.iter().map(|v| v * v).sum::<f64>() / n).sqrt(),
        max_abs: e.iter().fold(0.0, |m, v| m.max(v.abs())),
        lag_s: lag(est, truth, dt, MAX_LAG_S),
    }
}

fn whole_series(s: &Series) -> Evaluation {
    let dt = s.dt();
    let peak = |x: &[f64]| x.iter().fold(0.0, |m: f64, v| m.max(v.abs()));
    let ma = |x: &[f64]| moving_average(x, dt, 30.0);
    let [sp_x, sp_y, sp_psi] = s.setpoint;
    let [start, end, hold_end, _] = s.profile;
    let off = |i: usize| (s.x[i] - sp_x, s.y[i] - sp_y, ssa(s.psi[i] - sp_psi));
    let mut max_offset_loading = [0.0f64; 3];
    for i in (0..s.len()).filter(|&i| s.t[i] >= start && s.t[i] <= end) {
        let (x, y, p) = off(i);
        max_offset_loading = [
            max_offset_loading[0].max(x.abs()),
            max_offset_loading[1].max(y.abs()),
            max_offset_loading[2].max(p.abs()),
        ];
    }
    let after: Vec<usize> = (0..s.len()).filter(|&i| s.t[i] >= end && s.t[i] <= hold_end).collect();
    let outside = after.iter().rposition(|&i| {
        let (x, y, _) = off(i);
        x.hypot(y) >= SETTLE_BAND_M
    });
    let settle_after_loading_s = match outside {
        None if !after.is_empty() => Some(0.0),
        Some(k) if k + 1 < after.len() => Some(s.t[after[k + 1]] - end),
        _ => None,
    };
    let n = s.len().max(1) as f64;
    let mean = |v: &[f64]| v.iter().map(|x| x.abs()).sum::<f64>() / n;
    Evaluation {
        position: Some(PositionStats {
            x: whole_series_stats(&s.est_x, &s.x, dt, false),
            y: whole_series_stats(&s.est_y, &s.y, dt, false),
            psi: whole_series_stats(&s.est_psi, &s.psi, dt, true),
        }),
        crane: Some(CraneStats {
            fx: whole_series_stats(&s.est_crane_fx, &s.crane_fx, dt, false),
            fy: whole_series_stats(&s.est_crane_fy, &s.crane_fy, dt, false),
            mz: whole_series_stats(&s.est_crane_mz, &s.crane_mz, dt, false),
        }),
        crane_tracking: Some(Tracking {
            window_s: 30.0,
            fx_rmse: rms_difference(&ma(&s.est_crane_fx), &ma(&s.crane_fx)),
            fy_rmse: rms_difference(&ma(&s.est_crane_fy), &ma(&s.crane_fy)),
            mz_rmse: rms_difference(&ma(&s.est_crane_mz), &ma(&s.crane_mz)),
        }),
        peaks: Peaks {
            x_m: peak(&s.x),
            y_m: peak(&s.y),
            psi_rad: peak(&s.psi),
            crane_fx_n: peak(&s.crane_fx),
            crane_fy_n: peak(&s.crane_fy),
            crane_mz_n_m: peak(&s.crane_mz),
            tension_n: peak(&s.tension),
        },
        dp: DpPerformance {
            max_offset_loading,
            settle_after_loading_s,
            mean_abs_thrust: [mean(&s.thr_fx), mean(&s.thr_fy), mean(&s.thr_mz)],
            max_thrust_n: s
                .thr_fx
                .iter()
                .zip(&s.thr_fy)
                .map(|(a, b)| a.hypot(*b))
                .fold(0.0, f64::max),
        },
    }
}

/// Runs `name` for `seconds`: the whole series, the streamed evaluation and the bounded plot
/// series of `capacity` entries.
fn run(name: &str, seconds: f64, capacity: usize) -> (Series, Evaluation, Series) {
    let path = dp_config::embedded::builtin_name("scenarios", name).expect("built-in scenario");
    let b = ScenarioBundle::load(&path).unwrap_or_else(|e| panic!("{e}"));
    let d = data(&b);
    let s = &b.scenario;
    let setpoint = s.controller.setpoint;
    let profile = [
        s.crane.ramp_up_s[0],
        s.crane.ramp_up_s[1],
        s.crane.ramp_down_s[0],
        s.crane.ramp_down_s[1],
    ];
    let mut whole = Series::default();
    (whole.setpoint, whole.profile) = (setpoint, profile);
    let mut bounded = Series::bounded(capacity);
    let mut ev = Evaluator::new(setpoint, profile);
    let mut lp = ClosedLoop::new(&b, &d, s.seed).unwrap();
    for _ in 0..(seconds * s.rates.control_hz).round() as usize {
        let r = lp.tick().expect("no divergence");
        whole.push(&r);
        bounded.push(&r);
        ev.push(&Sample::of(&r));
    }
    (whole, ev.finish(), bounded)
}

#[test]
fn the_30_minute_scenarios_have_the_same_figures_bit_for_bit() {
    let names: Vec<&str> = dp_config::embedded::builtin_names("scenarios")
        .into_iter()
        .filter(|n| !n.contains('/'))
        .collect();
    assert_eq!(names.len(), 7, "{names:?}");
    for name in names {
        let (whole, streamed, bounded) = run(name, 1800.0, dp_sim::run::PLOT_CAPACITY);
        assert_eq!(whole.len(), 18_000);
        assert!(whole.len() < LAG_CAPACITY);
        assert!(whole.has_estimate(), "{name}");
        let reference = whole_series(&whole);
        assert_eq!(streamed, reference, "{name}");
        // serde_json prints the shortest round-trip text: equal bits, equal metrics.json.
        assert_eq!(
            serde_json::to_string(&streamed).unwrap(),
            serde_json::to_string(&reference).unwrap()
        );
        assert_eq!(streamed, dp_sim::metrics::evaluate(&whole));
        // Below its capacity the plot series is the whole series.
        assert_eq!(bounded.t, whole.t);
        assert_eq!(bounded.est_crane_fy, whole.est_crane_fy);
        assert_eq!(bounded.ticks_per_bucket, 0);
    }
}

#[test]
fn a_run_longer_than_the_bounded_series_keeps_its_sums_exact_and_its_lag_within_resolution() {
    // 2 h at 10 Hz: 72 000 ticks, past the lag series' 32 768; the plot series is made small
    // (4 096 entries) so it is decimated several times.
    let (whole, streamed, bounded) = run("sea_state_0", 7200.0, 4096);
    let reference = whole_series(&whole);
    let (p, r) = (streamed.position.unwrap(), reference.position.unwrap());
    let (c, rc) = (streamed.crane.unwrap(), reference.crane.unwrap());
    // The lag series averages pairs of ticks once: resolution 2 ticks (0.2 s); the parabola
    // through the peak refines within it, so one resolution step is the bound.
    let resolution = 2.0 * whole.dt();
    for (a, b) in [
        (p.x, r.x),
        (p.y, r.y),
        (p.psi, r.psi),
        (c.fx, rc.fx),
        (c.fy, rc.fy),
        (c.mz, rc.mz),
    ] {
        assert_eq!(a.signed_mean, b.signed_mean);
        assert_eq!(a.rmse, b.rmse);
        assert_eq!(a.max_abs, b.max_abs);
        assert!(
            (a.lag_s - b.lag_s).abs() <= resolution,
            "lag {} vs {}",
            a.lag_s,
            b.lag_s
        );
    }
    assert_eq!(streamed.crane_tracking, reference.crane_tracking);
    assert_eq!(streamed.peaks, reference.peaks);
    assert_eq!(streamed.dp, reference.dp);

    // The plot series: within capacity, its first and last times kept, and every column's
    // extremes are the whole run's (min/max buckets keep the peaks).
    assert!(bounded.len() <= 4096, "{} entries", bounded.len());
    assert!(
        bounded.ticks_per_bucket >= 32,
        "{} ticks per bucket",
        bounded.ticks_per_bucket
    );
    assert_eq!(bounded.t.first(), whole.t.first());
    assert_eq!(bounded.t.last(), whole.t.last());
    assert!(bounded.t.windows(2).all(|w| w[0] <= w[1]), "times out of order");
    let max = |v: &[f64]| v.iter().copied().fold(f64::MIN, f64::max);
    let min = |v: &[f64]| v.iter().copied().fold(f64::MAX, f64::min);
    for (name, a, b) in [
        ("x", &bounded.x, &whole.x),
        ("est_y", &bounded.est_y, &whole.est_y),
        ("tension", &bounded.tension, &whole.tension),
        ("crane_fy", &bounded.crane_fy, &whole.crane_fy),
        ("wave1_fy", &bounded.wave1_fy, &whole.wave1_fy),
    ] {
        assert_eq!(a.len(), bounded.len(), "{name}");
        assert_eq!(max(a), max(b), "{name}: max");
        assert_eq!(min(a), min(b), "{name}: min");
    }
}
