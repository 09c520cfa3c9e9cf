//! Evaluation of a run (paper §IV-I and beyond): the integrated error of eq. 67 (the signed
//! mean of estimate − truth, in which oscillating errors cancel), RMSE, the largest absolute
//! error, and the estimate's lag behind the truth by cross-correlation.
//!
//! Every figure is computed as the run goes, in constant memory ([`Evaluator`]): sums, sums of
//! squares and extremes in tick order (the same additions in the same order as over the whole
//! series, so the same bits), the 30 s centred moving averages through a window of running sums,
//! and the lag over a bounded series ([`LAG_CAPACITY`] ticks, then averaged in pairs, so its
//! resolution is the tick step times [`LagSeries::ticks_per_sample`]).

use crate::record::TickRecord;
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
    let mut acc = ErrorSums::default();
    for (e, t) in est.iter().zip(truth) {
        acc.push(if angle { ssa(e - t) } else { e - t });
    }
    acc.stats(lag(est, truth, dt, MAX_LAG_S))
}

/// Running sum, sum of squares and largest magnitude of an error signal.
#[derive(Debug, Clone, Copy, PartialEq)]
struct ErrorSums {
    n: u64,
    sum: f64,
    sq: f64,
    max_abs: f64,
}

impl Default for ErrorSums {
    fn default() -> Self {
        // −0.0: the start of `Iterator::sum` over f64, so the same bits.
        Self {
            n: 0,
            sum: -0.0,
            sq: -0.0,
            max_abs: 0.0,
        }
    }
}

impl ErrorSums {
    fn push(&mut self, e: f64) {
        self.n += 1;
        self.sum += e;
        self.sq += e * e;
        self.max_abs = self.max_abs.max(e.abs());
    }

    fn stats(&self, lag_s: f64) -> ErrorStats {
        let n = self.n.max(1) as f64;
        ErrorStats {
            signed_mean: self.sum / n,
            rmse: (self.sq / n).sqrt(),
            max_abs: self.max_abs,
            lag_s,
        }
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

/// Everything `metrics.json` holds except the run's identity and wall-clock fields.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Evaluation {
    pub position: Option<PositionStats>,
    pub crane: Option<CraneStats>,
    pub crane_tracking: Option<Tracking>,
    pub peaks: Peaks,
    pub dp: DpPerformance,
}

/// One tick's values that the evaluation reads: time (s), true pose (N, E in m; ψ in rad),
/// the true horizontal crane load (N, N, N m), the estimate (pose, crane load) if the run has
/// one, the wire tension (N) and the delivered thrust (body axes: N, N, N m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    pub t: f64,
    pub pose: [f64; 3],
    pub crane: [f64; 3],
    pub est: Option<([f64; 3], [f64; 3])>,
    pub tension: f64,
    pub thrust: [f64; 3],
}

impl Sample {
    /// Tick `i` of a whole series (one with an estimate at every tick, or none).
    pub fn of_series(s: &Series, i: usize) -> Self {
        let est = s.has_estimate().then(|| {
            (
                [s.est_x[i], s.est_y[i], s.est_psi[i]],
                [s.est_crane_fx[i], s.est_crane_fy[i], s.est_crane_mz[i]],
            )
        });
        Self {
            t: s.t[i],
            pose: [s.x[i], s.y[i], s.psi[i]],
            crane: [s.crane_fx[i], s.crane_fy[i], s.crane_mz[i]],
            est,
            tension: s.tension[i],
            thrust: [s.thr_fx[i], s.thr_fy[i], s.thr_mz[i]],
        }
    }

    pub fn of(r: &TickRecord) -> Self {
        let tr = &r.truth;
        let l = &tr.loads;
        Self {
            t: tr.t,
            pose: [tr.eta[0], tr.eta[1], tr.eta[5]],
            crane: l.crane_horizontal.into(),
            est: r.est.map(|e| (e.eta.into(), e.crane.into())),
            tension: tr.tension,
            thrust: [l.thrust[0], l.thrust[1], l.thrust[5]],
        }
    }
}

/// Most ticks the lag's series keeps before it averages them in pairs (≈ 55 min at 10 Hz: a
/// 30-minute scenario keeps every tick, and its lag is the whole series' lag).
pub const LAG_CAPACITY: usize = 1 << 15;

/// Estimate and truth of the six estimated signals (N, E, ψ; crane surge, sway, yaw), every
/// tick up to [`LAG_CAPACITY`], then each pair of samples replaced by its mean.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LagSeries {
    est: [Vec<f64>; 6],
    truth: [Vec<f64>; 6],
    /// Ticks averaged into each sample (1, 2, 4, …).
    pub ticks_per_sample: usize,
    /// The ticks of the sample being filled, and their sums.
    open: usize,
    open_est: [f64; 6],
    open_truth: [f64; 6],
}

impl LagSeries {
    fn push(&mut self, est: [f64; 6], truth: [f64; 6]) {
        let per = self.ticks_per_sample.max(1);
        for d in 0..6 {
            self.open_est[d] += est[d];
            self.open_truth[d] += truth[d];
        }
        self.open += 1;
        if self.open < per {
            return;
        }
        for d in 0..6 {
            // One tick per sample: the value itself (the same bits as the series).
            let k = per as f64;
            self.est[d].push(if per == 1 { est[d] } else { self.open_est[d] / k });
            self.truth[d].push(if per == 1 { truth[d] } else { self.open_truth[d] / k });
        }
        self.open = 0;
        self.open_est = [0.0; 6];
        self.open_truth = [0.0; 6];
        if self.est[0].len() >= LAG_CAPACITY {
            for v in self.est.iter_mut().chain(self.truth.iter_mut()) {
                *v = v.chunks(2).map(|p| p.iter().sum::<f64>() / p.len() as f64).collect();
            }
            self.ticks_per_sample = 2 * per;
        }
    }

    /// The lag of signal `d` (s) for ticks `dt` apart.
    fn lag(&self, d: usize, dt: f64) -> f64 {
        lag(
            &self.est[d],
            &self.truth[d],
            dt * self.ticks_per_sample.max(1) as f64,
            MAX_LAG_S,
        )
    }
}

/// The moving average of [`Tracking`]: the RMS difference of the centred moving averages of
/// two signals (window 2·half + 1 ticks, shorter at the ends), from running sums kept over one
/// window.
#[derive(Debug, Clone, PartialEq)]
struct MovingRms {
    half: usize,
    /// Running sums of a and b before tick i, for the last 2·half + 2 values of i.
    prefix: std::collections::VecDeque<(u64, f64, f64)>,
    /// Ticks pushed; the moving average is known up to tick n − half − 1.
    n: u64,
    sq: f64,
}

impl MovingRms {
    fn new(half: usize) -> Self {
        let mut prefix = std::collections::VecDeque::with_capacity(2 * half + 3);
        prefix.push_back((0, 0.0, 0.0));
        Self {
            half,
            prefix,
            n: 0,
            sq: -0.0,
        }
    }

    fn sum_at(&self, i: u64) -> (f64, f64) {
        let first = self.prefix.front().expect("prefix").0;
        let (_, a, b) = self.prefix[(i - first) as usize];
        (a, b)
    }

    /// The squared difference of the averages at tick i over [lo, hi).
    fn add(&mut self, i: u64, hi: u64) {
        let lo = i.saturating_sub(self.half as u64);
        let ((a_lo, b_lo), (a_hi, b_hi)) = (self.sum_at(lo), self.sum_at(hi));
        let w = (hi - lo) as f64;
        let d = (a_hi - a_lo) / w - (b_hi - b_lo) / w;
        self.sq += d * d;
    }

    fn push(&mut self, a: f64, b: f64) {
        let &(_, pa, pb) = self.prefix.back().expect("prefix");
        self.n += 1;
        self.prefix.push_back((self.n, pa + a, pb + b));
        if self.prefix.len() > 2 * self.half + 2 {
            self.prefix.pop_front();
        }
        let half = self.half as u64;
        if self.n > half {
            self.add(self.n - 1 - half, self.n);
        }
    }

    fn rms(mut self) -> f64 {
        let half = self.half as u64;
        for i in self.n.saturating_sub(half)..self.n {
            self.add(i, self.n);
        }
        (self.sq / self.n.max(1) as f64).sqrt()
    }
}

/// The evaluation of a run, pushed one tick at a time: every figure of [`Evaluation`] in
/// constant memory.
#[derive(Debug, Clone)]
pub struct Evaluator {
    setpoint: [f64; 3],
    profile: [f64; 4],
    n: u64,
    /// Times of the first two ticks (the step).
    t01: [Option<f64>; 2],
    t_last: f64,
    /// Every tick so far had an estimate.
    all_estimated: bool,
    errors: [ErrorSums; 6],
    lag: LagSeries,
    tracking: Option<[MovingRms; 3]>,
    peaks: [f64; 7],
    max_offset_loading: [f64; 3],
    /// Hold after loading: ticks seen, whether the last one was outside the band, and the time
    /// of the first tick inside after the last one outside.
    hold_ticks: u64,
    hold_ever_outside: bool,
    hold_last_outside: bool,
    hold_back_inside_t: Option<f64>,
    thrust_abs: [f64; 3],
    max_thrust: f64,
}

/// Window of the crane load's moving-average tracking (s).
pub const TRACKING_WINDOW_S: f64 = 30.0;

impl Evaluator {
    /// A run with this DP set-point (m, m, rad) and load profile [up start, up end, down
    /// start, down end] (s).
    pub fn new(setpoint: [f64; 3], profile: [f64; 4]) -> Self {
        Self {
            setpoint,
            profile,
            n: 0,
            t01: [None; 2],
            t_last: 0.0,
            all_estimated: true,
            errors: [ErrorSums::default(); 6],
            lag: LagSeries::default(),
            tracking: None,
            peaks: [0.0; 7],
            max_offset_loading: [0.0; 3],
            hold_ticks: 0,
            hold_ever_outside: false,
            hold_last_outside: false,
            hold_back_inside_t: None,
            thrust_abs: [-0.0; 3],
            max_thrust: 0.0,
        }
    }

    /// Ticks pushed.
    pub fn ticks(&self) -> u64 {
        self.n
    }

    /// Ticks averaged into each sample of the lag's series so far (1: every tick).
    pub fn lag_ticks_per_sample(&self) -> usize {
        self.lag.ticks_per_sample.max(1)
    }

    /// Time of the last tick (s).
    pub fn t_end(&self) -> f64 {
        self.t_last
    }

    fn dt(&self) -> f64 {
        match self.t01 {
            [Some(a), Some(b)] => b - a,
            _ => 0.0,
        }
    }

    pub fn push(&mut self, s: &Sample) {
        match self.t01 {
            [None, _] => self.t01[0] = Some(s.t),
            [Some(_), None] => self.t01[1] = Some(s.t),
            _ => {}
        }
        self.n += 1;
        self.t_last = s.t;
        self.push_estimate(s);
        self.push_truth(s);
    }

    fn push_estimate(&mut self, s: &Sample) {
        let Some((pose, crane)) = s.est.filter(|_| self.all_estimated) else {
            self.all_estimated = false;
            return;
        };
        let est = [pose[0], pose[1], pose[2], crane[0], crane[1], crane[2]];
        let truth = [s.pose[0], s.pose[1], s.pose[2], s.crane[0], s.crane[1], s.crane[2]];
        for d in 0..6 {
            let e = est[d] - truth[d];
            self.errors[d].push(if d == 2 { ssa(e) } else { e });
        }
        self.lag.push(est, truth);
        if self.tracking.is_none() && self.n == 2 {
            let half = (TRACKING_WINDOW_S / self.dt() / 2.0).round() as usize;
            self.tracking = Some(std::array::from_fn(|_| MovingRms::new(half)));
            // The first tick is replayed from the lag series, which holds it as it was.
            for (d, m) in self.tracking.iter_mut().flatten().enumerate() {
                m.push(self.lag.est[d + 3][0], self.lag.truth[d + 3][0]);
            }
        }
        if let Some(tr) = &mut self.tracking {
            for (d, m) in tr.iter_mut().enumerate() {
                m.push(crane[d], s.crane[d]);
            }
        }
    }

    fn push_truth(&mut self, s: &Sample) {
        let values = [
            s.pose[0], s.pose[1], s.pose[2], s.crane[0], s.crane[1], s.crane[2], s.tension,
        ];
        for (p, v) in self.peaks.iter_mut().zip(values) {
            *p = p.max(v.abs());
        }
        let [sp_x, sp_y, sp_psi] = self.setpoint;
        let [start, end, hold_end, _] = self.profile;
        let off = [s.pose[0] - sp_x, s.pose[1] - sp_y, ssa(s.pose[2] - sp_psi)];
        if s.t >= start && s.t <= end {
            for (m, o) in self.max_offset_loading.iter_mut().zip(off) {
                *m = m.max(o.abs());
            }
        }
        if s.t >= end && s.t <= hold_end {
            self.hold_ticks += 1;
            let outside = off[0].hypot(off[1]) >= SETTLE_BAND_M;
            if !outside && self.hold_last_outside {
                self.hold_back_inside_t = Some(s.t);
            }
            self.hold_ever_outside |= outside;
            self.hold_last_outside = outside;
        }
        for (a, v) in self.thrust_abs.iter_mut().zip(s.thrust) {
            *a += v.abs();
        }
        self.max_thrust = self.max_thrust.max(s.thrust[0].hypot(s.thrust[1]));
    }

    /// Time from the end of loading until the offset stays inside the band (s): None without
    /// hold ticks or when the last one is outside, 0 when none is.
    fn settle(&self) -> Option<f64> {
        if self.hold_ticks == 0 || self.hold_last_outside {
            return None;
        }
        match self.hold_back_inside_t {
            Some(t) if self.hold_ever_outside => Some(t - self.profile[1]),
            _ => Some(0.0),
        }
    }

    pub fn finish(self) -> Evaluation {
        let dt = self.dt();
        let estimated = self.all_estimated && self.n > 0;
        let stats = |d: usize| self.errors[d].stats(self.lag.lag(d, dt));
        let position = estimated.then(|| PositionStats {
            x: stats(0),
            y: stats(1),
            psi: stats(2),
        });
        let crane = estimated.then(|| CraneStats {
            fx: stats(3),
            fy: stats(4),
            mz: stats(5),
        });
        let settle_after_loading_s = self.settle();
        let crane_tracking = match (estimated, self.tracking) {
            (true, Some([fx, fy, mz])) => Some(Tracking {
                window_s: TRACKING_WINDOW_S,
                fx_rmse: fx.rms(),
                fy_rmse: fy.rms(),
                mz_rmse: mz.rms(),
            }),
            _ => None,
        };
        let n = self.n.max(1) as f64;
        let p = self.peaks;
        Evaluation {
            position,
            crane,
            crane_tracking,
            peaks: Peaks {
                x_m: p[0],
                y_m: p[1],
                psi_rad: p[2],
                crane_fx_n: p[3],
                crane_fy_n: p[4],
                crane_mz_n_m: p[5],
                tension_n: p[6],
            },
            dp: DpPerformance {
                max_offset_loading: self.max_offset_loading,
                settle_after_loading_s,
                mean_abs_thrust: self.thrust_abs.map(|v| v / n),
                max_thrust_n: self.max_thrust,
            },
        }
    }
}

/// Evaluates a run's (whole) series.
pub fn evaluate(s: &Series) -> Evaluation {
    let mut ev = Evaluator::new(s.setpoint, s.profile);
    for i in 0..s.len() {
        ev.push(&Sample::of_series(s, i));
    }
    ev.finish()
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
