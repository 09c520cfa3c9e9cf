//! Evaluation of a run (paper §IV-I and beyond): the integrated error of eq. 67 (the signed
//! mean of estimate − truth, in which oscillating errors cancel), RMSE, the largest absolute
//! error, and the estimate's lag behind the truth by cross-correlation.

use crate::series::Series;
use dp_model::math::ssa;
use serde::{Deserialize, Serialize};

/// Error statistics of one estimated signal against its truth.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ErrorStats {
    /// Eq. 67: (1/t_end) ∫ (est − truth) dt.
    pub signed_mean: f64,
    pub rmse: f64,
    pub max_abs: f64,
    /// Delay of the estimate behind the truth (s), by cross-correlation.
    pub lag_s: f64,
}

/// Longest lag searched by [`lag`] (s).
pub const MAX_LAG_S: f64 = 30.0;

/// Errors est − truth, with the heading wrapped when `angle`.
pub fn errors(est: &[f64], truth: &[f64], angle: bool) -> Vec<f64> {
    est.iter()
        .zip(truth)
        .map(|(e, t)| if angle { ssa(e - t) } else { e - t })
        .collect()
}

/// The statistics of `est` against `truth` sampled every `dt` seconds.
pub fn stats(est: &[f64], truth: &[f64], dt: f64, angle: bool) -> ErrorStats {
    let e = errors(est, truth, angle);
    let n = e.len().max(1) as f64;
    ErrorStats {
        signed_mean: e.iter().sum::<f64>() / n,
        rmse: (e.iter().map(|v| v * v).sum::<f64>() / n).sqrt(),
        max_abs: e.iter().fold(0.0, |m, v| m.max(v.abs())),
        lag_s: lag(est, truth, dt, MAX_LAG_S),
    }
}

/// Lag (s) of `est` behind `truth`: the shift L in [−max, max] that maximises the correlation
/// of est(t + L) with truth(t), both with their means removed, refined by a parabola through
/// the peak and its neighbours. Zero for constant signals.
pub fn lag(est: &[f64], truth: &[f64], dt: f64, max_lag_s: f64) -> f64 {
    let n = est.len().min(truth.len());
    if n < 4 || dt <= 0.0 {
        return 0.0;
    }
    let me = est[..n].iter().sum::<f64>() / n as f64;
    let mt = truth[..n].iter().sum::<f64>() / n as f64;
    let a: Vec<f64> = est[..n].iter().map(|v| v - me).collect();
    let b: Vec<f64> = truth[..n].iter().map(|v| v - mt).collect();
    let max = ((max_lag_s / dt).round() as usize).min(n / 2);
    let corr = |l: isize| -> f64 {
        let mut s = 0.0;
        let m = n - l.unsigned_abs();
        for k in 0..m {
            let (i, j) = if l >= 0 {
                (k + l as usize, k)
            } else {
                (k, k + (-l) as usize)
            };
            s += a[i] * b[j];
        }
        s / m as f64
    };
    let lags: Vec<isize> = (-(max as isize)..=max as isize).collect();
    let c: Vec<f64> = lags.iter().map(|l| corr(*l)).collect();
    let (best, cbest) = c.iter().enumerate().fold(
        (0, f64::MIN),
        |(bi, bv), (i, v)| if *v > bv { (i, *v) } else { (bi, bv) },
    );
    if cbest <= 0.0 {
        return 0.0;
    }
    let mut shift = lags[best] as f64;
    if best > 0 && best + 1 < c.len() {
        let (y0, y1, y2) = (c[best - 1], c[best], c[best + 1]);
        let den = y0 - 2.0 * y1 + y2;
        if den.abs() > 0.0 {
            shift += (0.5 * (y0 - y2) / den).clamp(-0.5, 0.5);
        }
    }
    shift * dt
}

/// Centred moving average over a window of `window_s` seconds (shorter at the ends).
pub fn moving_average(x: &[f64], dt: f64, window_s: f64) -> Vec<f64> {
    let half = (window_s / dt / 2.0).round() as usize;
    let mut prefix = Vec::with_capacity(x.len() + 1);
    prefix.push(0.0);
    for v in x {
        prefix.push(prefix.last().unwrap() + v);
    }
    (0..x.len())
        .map(|i| {
            let lo = i.saturating_sub(half);
            let hi = (i + half + 1).min(x.len());
            (prefix[hi] - prefix[lo]) / (hi - lo) as f64
        })
        .collect()
}

/// Root-mean-square difference of two equally long series.
pub fn rms_difference(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len()).max(1) as f64;
    (a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f64>() / n).sqrt()
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PositionStats {
    pub x: ErrorStats,
    pub y: ErrorStats,
    pub psi: ErrorStats,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CraneStats {
    pub fx: ErrorStats,
    pub fy: ErrorStats,
    pub mz: ErrorStats,
}

/// Largest absolute value of each truth signal: offsets and crane loads.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Peaks {
    pub x_m: f64,
    pub y_m: f64,
    pub psi_rad: f64,
    pub crane_fx_n: f64,
    pub crane_fy_n: f64,
    pub crane_mz_n_m: f64,
    pub tension_n: f64,
}

/// The 30 s moving-average tracking of the crane load: RMSE between the
/// moving averages of estimate and truth, beside the truth's peak.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Tracking {
    pub window_s: f64,
    pub fx_rmse: f64,
    pub fy_rmse: f64,
    pub mz_rmse: f64,
}

/// How well DP holds the vessel, and at what cost.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DpPerformance {
    /// Largest offset from the set-point during loading (the load ramp-up window): north,
    /// east (m), heading (rad).
    pub max_offset_loading: [f64; 3],
    /// Time from the end of loading until the horizontal offset stays below
    /// [`SETTLE_BAND_M`] for the rest of the hold at full load (s); None if it never does.
    pub settle_after_loading_s: Option<f64>,
    /// Mean absolute delivered thrust (N, N, N m) and its largest total horizontal force (N).
    pub mean_abs_thrust: [f64; 3],
    pub max_thrust_n: f64,
}

/// Offset band (m) for [`DpPerformance::settle_after_loading_s`].
pub const SETTLE_BAND_M: f64 = 0.1;

fn dp_performance(s: &Series) -> DpPerformance {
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
    DpPerformance {
        max_offset_loading,
        settle_after_loading_s,
        mean_abs_thrust: [mean(&s.thr_fx), mean(&s.thr_fy), mean(&s.thr_mz)],
        max_thrust_n: s
            .thr_fx
            .iter()
            .zip(&s.thr_fy)
            .map(|(a, b)| a.hypot(*b))
            .fold(0.0, f64::max),
    }
}

/// Everything `metrics.json` holds except the run's identity and wall-clock fields.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Evaluation {
    pub position: Option<PositionStats>,
    pub crane: Option<CraneStats>,
    pub crane_tracking: Option<Tracking>,
    pub peaks: Peaks,
    pub dp: DpPerformance,
}

fn peak(x: &[f64]) -> f64 {
    x.iter().fold(0.0, |m, v| m.max(v.abs()))
}

/// Evaluates a run's series.
pub fn evaluate(s: &Series) -> Evaluation {
    let dt = s.dt();
    let position = s.has_estimate().then(|| PositionStats {
        x: stats(&s.est_x, &s.x, dt, false),
        y: stats(&s.est_y, &s.y, dt, false),
        psi: stats(&s.est_psi, &s.psi, dt, true),
    });
    let crane = s.has_estimate().then(|| CraneStats {
        fx: stats(&s.est_crane_fx, &s.crane_fx, dt, false),
        fy: stats(&s.est_crane_fy, &s.crane_fy, dt, false),
        mz: stats(&s.est_crane_mz, &s.crane_mz, dt, false),
    });
    let window_s = 30.0;
    let crane_tracking = s.has_estimate().then(|| {
        let ma = |x: &[f64]| moving_average(x, dt, window_s);
        Tracking {
            window_s,
            fx_rmse: rms_difference(&ma(&s.est_crane_fx), &ma(&s.crane_fx)),
            fy_rmse: rms_difference(&ma(&s.est_crane_fy), &ma(&s.crane_fy)),
            mz_rmse: rms_difference(&ma(&s.est_crane_mz), &ma(&s.crane_mz)),
        }
    });
    Evaluation {
        position,
        crane,
        crane_tracking,
        peaks: Peaks {
            x_m: peak(&s.x),
            y_m: peak(&s.y),
            psi_rad: peak(&s.psi),
            crane_fx_n: peak(&s.crane_fx),
            crane_fy_n: peak(&s.crane_fy),
            crane_mz_n_m: peak(&s.crane_mz),
            tension_n: peak(&s.tension),
        },
        dp: dp_performance(s),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lag_of_a_delayed_sine_is_found() {
        let dt = 0.1;
        let t: Vec<f64> = (0..6000).map(|k| k as f64 * dt).collect();
        let truth: Vec<f64> = t.iter().map(|t| (0.05 * t).sin() + 0.3 * (0.013 * t).cos()).collect();
        let est: Vec<f64> = t
            .iter()
            .map(|t| (0.05 * (t - 1.9)).sin() + 0.3 * (0.013 * (t - 1.9)).cos())
            .collect();
        let l = lag(&est, &truth, dt, 30.0);
        assert!((l - 1.9).abs() < 0.05, "lag {l}");
        assert!(lag(&truth, &est, dt, 30.0) + 1.9 < 0.05);
    }

    #[test]
    fn stats_of_a_known_error() {
        let truth = vec![0.0; 100];
        let est: Vec<f64> = (0..100).map(|k| if k % 2 == 0 { 1.0 } else { -0.5 }).collect();
        let s = stats(&est, &truth, 0.1, false);
        assert!((s.signed_mean - 0.25).abs() < 1e-12);
        assert!((s.rmse - (0.625f64).sqrt()).abs() < 1e-12);
        assert_eq!(s.max_abs, 1.0);
    }

    #[test]
    fn heading_errors_wrap() {
        let e = errors(&[3.1], &[-3.1], true);
        assert!((e[0] - (6.2 - std::f64::consts::TAU)).abs() < 1e-12);
    }

    #[test]
    fn moving_average_of_a_ramp_is_the_ramp_inside() {
        let x: Vec<f64> = (0..100).map(|k| k as f64).collect();
        let m = moving_average(&x, 1.0, 10.0);
        assert!((m[50] - 50.0).abs() < 1e-12);
    }
}
