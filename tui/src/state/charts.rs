//! The live chart data: one time series per plotted line, over a scrolling window of simulated
//! time. Points are kept in plain vectors so that the view can hand ratatui a slice without
//! copying; old points are dropped in batches.

use dp_msgs::Telemetry;

/// Longest window the charts can show (s of simulated time); older points are dropped.
pub const MAX_WINDOW_S: f64 = 600.0;

/// The windows `w` cycles through (s of simulated time).
pub const WINDOWS_S: [f64; 5] = [30.0, 60.0, 120.0, 300.0, 600.0];

/// Samples of one plotted line: (simulated time s, value in display units).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Series {
    points: Vec<(f64, f64)>,
}

impl Series {
    fn push(&mut self, t: f64, v: f64) {
        self.points.push((t, v));
        // Drop in batches: only when the oldest point is half a window beyond the longest one.
        if let Some(&(t0, _)) = self.points.first()
            && t - t0 > 1.5 * MAX_WINDOW_S
        {
            let keep = self.points.partition_point(|p| p.0 < t - MAX_WINDOW_S);
            self.points.drain(..keep);
        }
    }

    /// The points with t ≥ `t_from`.
    pub fn since(&self, t_from: f64) -> &[(f64, f64)] {
        let start = self.points.partition_point(|p| p.0 < t_from);
        &self.points[start..]
    }

    pub fn len(&self) -> usize {
        self.points.len()
    }

    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }
}

/// What a line shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LineKind {
    Truth,
    Measurement,
    Estimate,
    /// The shadow observer's estimate (draft gains).
    Shadow,
}

impl LineKind {
    pub fn name(self) -> &'static str {
        match self {
            LineKind::Truth => "truth",
            LineKind::Measurement => "meas",
            LineKind::Estimate => "est",
            LineKind::Shadow => "shadow",
        }
    }
}

/// One chart: its title, unit and lines (index into [`Charts::series`]).
#[derive(Debug, Clone, Copy)]
pub struct ChartSpec {
    pub title: &'static str,
    pub unit: &'static str,
    pub lines: &'static [(LineKind, usize)],
}

/// The charts, in the order the main screen lays them out: position (N, E, ψ), horizontal crane
/// load (surge, sway, yaw) and the wire tension.
pub const CHARTS: [ChartSpec; 7] = [
    ChartSpec {
        title: "North",
        unit: "m",
        lines: &[
            (LineKind::Measurement, 1),
            (LineKind::Truth, 0),
            (LineKind::Estimate, 2),
            (LineKind::Shadow, 16),
        ],
    },
    ChartSpec {
        title: "East",
        unit: "m",
        lines: &[
            (LineKind::Measurement, 4),
            (LineKind::Truth, 3),
            (LineKind::Estimate, 5),
            (LineKind::Shadow, 17),
        ],
    },
    ChartSpec {
        title: "Heading ψ",
        unit: "deg",
        lines: &[
            (LineKind::Measurement, 7),
            (LineKind::Truth, 6),
            (LineKind::Estimate, 8),
            (LineKind::Shadow, 18),
        ],
    },
    ChartSpec {
        title: "Crane load surge",
        unit: "kN",
        lines: &[(LineKind::Truth, 9), (LineKind::Estimate, 10), (LineKind::Shadow, 19)],
    },
    ChartSpec {
        title: "Crane load sway",
        unit: "kN",
        lines: &[(LineKind::Truth, 11), (LineKind::Estimate, 12), (LineKind::Shadow, 20)],
    },
    ChartSpec {
        title: "Crane load yaw",
        unit: "kN m",
        lines: &[(LineKind::Truth, 13), (LineKind::Estimate, 14), (LineKind::Shadow, 21)],
    },
    ChartSpec {
        title: "Wire tension",
        unit: "kN",
        lines: &[(LineKind::Truth, 15)],
    },
];

const N_SERIES: usize = 22;

/// Where the shadow's lines start in [`Charts::series`]: N, E, ψ, crane surge, sway, yaw.
pub const SHADOW_SERIES: usize = 16;

/// All plotted lines of a run, in display units (m, deg, kN, kN m).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Charts {
    pub series: [Series; N_SERIES],
    /// Simulated time of the newest sample (s).
    pub latest_t: Option<f64>,
    /// Whether the run has an estimate (no observer: the estimate lines stay empty).
    pub has_estimate: bool,
}

impl Charts {
    /// Appends one telemetry row. A row older than the newest means a new run: start over.
    pub fn push(&mut self, m: &Telemetry) {
        if self.latest_t.is_some_and(|t| m.t < t) {
            *self = Charts::default();
        }
        let t = m.t;
        let deg = 180.0 / std::f64::consts::PI;
        let kilo = 1.0e-3;
        let has_est = m.has_estimate != 0;
        let values: [Option<f64>; SHADOW_SERIES] = [
            Some(m.truth[0]),
            Some(m.meas[0]),
            has_est.then_some(m.est[0]),
            Some(m.truth[1]),
            Some(m.meas[1]),
            has_est.then_some(m.est[1]),
            Some(m.truth[2] * deg),
            Some(m.meas[2] * deg),
            has_est.then_some(m.est[2] * deg),
            Some(m.crane[0] * kilo),
            has_est.then_some(m.est_crane[0] * kilo),
            Some(m.crane[1] * kilo),
            has_est.then_some(m.est_crane[1] * kilo),
            Some(m.crane[2] * kilo),
            has_est.then_some(m.est_crane[2] * kilo),
            Some(m.tension * kilo),
        ];
        for (s, v) in self.series.iter_mut().zip(values) {
            if let Some(v) = v.filter(|v| v.is_finite()) {
                s.push(t, v);
            }
        }
        self.latest_t = Some(t);
        self.has_estimate = has_est;
    }

    /// Appends the shadow's estimate of one tick: η̂ (m, m, rad) and the crane load (N, N, N m).
    pub fn push_shadow(&mut self, t: f64, eta: [f64; 3], crane: [f64; 3]) {
        let deg = 180.0 / std::f64::consts::PI;
        let kilo = 1.0e-3;
        let values = [
            eta[0],
            eta[1],
            eta[2] * deg,
            crane[0] * kilo,
            crane[1] * kilo,
            crane[2] * kilo,
        ];
        for (s, v) in self.series[SHADOW_SERIES..].iter_mut().zip(values) {
            if v.is_finite() {
                s.push(t, v);
            }
        }
    }

    /// A copy holding only the last `window_s` seconds (what a frozen view needs).
    pub fn snapshot(&self, window_s: f64) -> Charts {
        let from = self.latest_t.unwrap_or(0.0) - window_s;
        let mut c = Charts {
            latest_t: self.latest_t,
            has_estimate: self.has_estimate,
            ..Charts::default()
        };
        for (dst, src) in c.series.iter_mut().zip(&self.series) {
            dst.points = src.since(from).to_vec();
        }
        c
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(t: f64) -> Telemetry {
        Telemetry {
            t,
            truth: [1.0, 2.0, 0.1],
            meas: [1.1, 2.1, 0.11],
            est: [1.05, 2.05, 0.105],
            crane: [1000.0, -2000.0, 3000.0],
            est_crane: [900.0, -1900.0, 2900.0],
            tension: 5.0e6,
            has_estimate: 1,
            ..Telemetry::default()
        }
    }

    #[test]
    fn rows_go_to_their_series_in_display_units() {
        let mut c = Charts::default();
        c.push(&row(0.0));
        assert_eq!(c.series[0].since(0.0), &[(0.0, 1.0)]);
        assert!((c.series[6].since(0.0)[0].1 - 0.1_f64.to_degrees()).abs() < 1e-12);
        assert_eq!(c.series[9].since(0.0), &[(0.0, 1.0)]);
        assert_eq!(c.series[15].since(0.0), &[(0.0, 5000.0)]);
    }

    #[test]
    fn old_points_are_dropped_beyond_the_longest_window() {
        let mut c = Charts::default();
        for k in 0..20_000 {
            c.push(&row(k as f64 * 0.1));
        }
        let n = c.series[0].len();
        assert!(n <= (1.5 * MAX_WINDOW_S / 0.1) as usize + 2, "{n}");
        assert!(c.series[0].since(1999.9 - MAX_WINDOW_S).len() >= 5999);
    }

    #[test]
    fn no_estimate_leaves_estimate_lines_empty_and_time_going_back_restarts() {
        let mut c = Charts::default();
        let mut r = row(5.0);
        r.has_estimate = 0;
        c.push(&r);
        assert!(c.series[2].is_empty());
        assert!(!c.has_estimate);
        c.push(&row(1.0));
        assert_eq!(c.series[0].len(), 1);
        assert_eq!(c.latest_t, Some(1.0));
    }
}
