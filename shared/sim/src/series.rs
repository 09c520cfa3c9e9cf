//! Column series of a run for plots and reports, filled from tick records as they are written
//! (or read back from a `timeseries.csv`). The recorder's series is bounded
//! ([`Series::bounded`]): past its capacity it keeps, per column, the smallest and the largest
//! value of each bucket of ticks (min/max decimation), so a plot of any run length still shows
//! every peak, in constant memory.

use crate::columnar::ReadError;
use crate::record::TickRecord;
use std::path::Path;

type Column = fn(&mut Series) -> &mut Vec<f64>;
type Value = fn(&TickRecord) -> Option<f64>;

/// The signals the evaluation needs, one value per control tick.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Series {
    pub t: Vec<f64>,
    /// True pose north, east (m), heading (rad), roll, pitch (rad).
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub psi: Vec<f64>,
    pub phi: Vec<f64>,
    pub theta: Vec<f64>,
    /// Measured position and tension.
    pub meas_x: Vec<f64>,
    pub meas_y: Vec<f64>,
    pub meas_psi: Vec<f64>,
    pub meas_tension: Vec<f64>,
    /// Estimated pose (empty when the run had no observer).
    pub est_x: Vec<f64>,
    pub est_y: Vec<f64>,
    pub est_psi: Vec<f64>,
    /// True horizontal crane load on the vessel (level frame, N, N, N m).
    pub crane_fx: Vec<f64>,
    pub crane_fy: Vec<f64>,
    pub crane_mz: Vec<f64>,
    /// Estimated horizontal crane load (same frame).
    pub est_crane_fx: Vec<f64>,
    pub est_crane_fy: Vec<f64>,
    pub est_crane_mz: Vec<f64>,
    /// Wire tension (N), its demand (N) and the wire length (m).
    pub tension: Vec<f64>,
    pub tension_demand: Vec<f64>,
    pub wire_length: Vec<f64>,
    /// Control command (body axes, N, N, N m) and total delivered thrust.
    pub ctl_fx: Vec<f64>,
    pub ctl_fy: Vec<f64>,
    pub ctl_mz: Vec<f64>,
    pub thr_fx: Vec<f64>,
    pub thr_fy: Vec<f64>,
    pub thr_mz: Vec<f64>,
    /// Environmental loads in body axes, surge/sway force (N) and yaw moment (N m): wind,
    /// first- and second-order waves, current.
    pub wind_fx: Vec<f64>,
    pub wind_fy: Vec<f64>,
    pub wind_mz: Vec<f64>,
    pub wave1_fx: Vec<f64>,
    pub wave1_fy: Vec<f64>,
    pub wave1_mz: Vec<f64>,
    pub wave2_fx: Vec<f64>,
    pub wave2_fy: Vec<f64>,
    pub wave2_mz: Vec<f64>,
    pub current_fx: Vec<f64>,
    pub current_fy: Vec<f64>,
    pub current_mz: Vec<f64>,
    /// Ballast water moved forward by the levelling system (t).
    pub ballast_trim_t: Vec<f64>,
    /// Set-point (north, east, heading) and the load profile's times: ramp-up start and end,
    /// ramp-down start and end (s). Filled in by the recorder from the run's info.
    pub setpoint: [f64; 3],
    pub profile: [f64; 4],
    /// Bounded series only: the most entries a column holds ([`Series::bounded`]).
    pub capacity: Option<usize>,
    /// Ticks per bucket: 1 while every tick is kept; past the capacity 4, 8, 16, … (each bucket
    /// then holds two entries per column: its two extremes in the order they occurred, and the
    /// times of its first and last tick).
    pub ticks_per_bucket: usize,
    /// Ticks in the last, still open bucket.
    open: usize,
}

/// Every column: its CSV name, where it is kept and its value in a tick record (None: the
/// run has no estimate).
const COLUMNS: [(&str, Column, Value); 41] = [
    ("t", |s| &mut s.t, |r| Some(r.truth.t)),
    ("x", |s| &mut s.x, |r| Some(r.truth.eta[0])),
    ("y", |s| &mut s.y, |r| Some(r.truth.eta[1])),
    ("psi", |s| &mut s.psi, |r| Some(r.truth.eta[5])),
    ("phi", |s| &mut s.phi, |r| Some(r.truth.eta[3])),
    ("theta", |s| &mut s.theta, |r| Some(r.truth.eta[4])),
    ("meas_x", |s| &mut s.meas_x, |r| Some(r.meas.north)),
    ("meas_y", |s| &mut s.meas_y, |r| Some(r.meas.east)),
    ("meas_psi", |s| &mut s.meas_psi, |r| Some(r.meas.heading)),
    ("meas_tension", |s| &mut s.meas_tension, |r| Some(r.meas.tension)),
    ("est_x", |s| &mut s.est_x, |r| r.est.map(|e| e.eta[0])),
    ("est_y", |s| &mut s.est_y, |r| r.est.map(|e| e.eta[1])),
    ("est_psi", |s| &mut s.est_psi, |r| r.est.map(|e| e.eta[2])),
    (
        "crane_fx",
        |s| &mut s.crane_fx,
        |r| Some(r.truth.loads.crane_horizontal[0]),
    ),
    (
        "crane_fy",
        |s| &mut s.crane_fy,
        |r| Some(r.truth.loads.crane_horizontal[1]),
    ),
    (
        "crane_mz",
        |s| &mut s.crane_mz,
        |r| Some(r.truth.loads.crane_horizontal[2]),
    ),
    ("est_crane_fx", |s| &mut s.est_crane_fx, |r| r.est.map(|e| e.crane[0])),
    ("est_crane_fy", |s| &mut s.est_crane_fy, |r| r.est.map(|e| e.crane[1])),
    ("est_crane_mz", |s| &mut s.est_crane_mz, |r| r.est.map(|e| e.crane[2])),
    ("tension", |s| &mut s.tension, |r| Some(r.truth.tension)),
    (
        "tension_demand",
        |s| &mut s.tension_demand,
        |r| Some(r.truth.tension_demand),
    ),
    ("wire_length", |s| &mut s.wire_length, |r| Some(r.truth.wire_length)),
    ("ctl_fx", |s| &mut s.ctl_fx, |r| Some(r.act.command.tau[0])),
    ("ctl_fy", |s| &mut s.ctl_fy, |r| Some(r.act.command.tau[1])),
    ("ctl_mz", |s| &mut s.ctl_mz, |r| Some(r.act.command.tau[2])),
    ("thr_fx", |s| &mut s.thr_fx, |r| Some(r.truth.loads.thrust[0])),
    ("thr_fy", |s| &mut s.thr_fy, |r| Some(r.truth.loads.thrust[1])),
    ("thr_mz", |s| &mut s.thr_mz, |r| Some(r.truth.loads.thrust[5])),
    ("wind_fx", |s| &mut s.wind_fx, |r| Some(r.truth.loads.wind[0])),
    ("wind_fy", |s| &mut s.wind_fy, |r| Some(r.truth.loads.wind[1])),
    ("wind_mz", |s| &mut s.wind_mz, |r| Some(r.truth.loads.wind[5])),
    ("wave1_fx", |s| &mut s.wave1_fx, |r| Some(r.truth.loads.wave1[0])),
    ("wave1_fy", |s| &mut s.wave1_fy, |r| Some(r.truth.loads.wave1[1])),
    ("wave1_mz", |s| &mut s.wave1_mz, |r| Some(r.truth.loads.wave1[5])),
    ("wave2_fx", |s| &mut s.wave2_fx, |r| Some(r.truth.loads.wave2[0])),
    ("wave2_fy", |s| &mut s.wave2_fy, |r| Some(r.truth.loads.wave2[1])),
    ("wave2_mz", |s| &mut s.wave2_mz, |r| Some(r.truth.loads.wave2[5])),
    ("current_fx", |s| &mut s.current_fx, |r| Some(r.truth.loads.current[0])),
    ("current_fy", |s| &mut s.current_fy, |r| Some(r.truth.loads.current[1])),
    ("current_mz", |s| &mut s.current_mz, |r| Some(r.truth.loads.current[5])),
    (
        "ballast_trim_t",
        |s| &mut s.ballast_trim_t,
        |r| Some(r.truth.ballast.trim_t),
    ),
];

/// The two entries that stand for `group` (consecutive entries of one column, in time order):
/// its smallest and its largest value, in the order they occurred.
fn extremes(group: &[f64]) -> [f64; 2] {
    let (mut lo, mut hi) = (0, 0);
    for (i, v) in group.iter().enumerate() {
        if *v < group[lo] {
            lo = i;
        }
        if *v > group[hi] {
            hi = i;
        }
    }
    [group[lo.min(hi)], group[lo.max(hi)]]
}

/// Folds `v`, the newest tick, into an open bucket's two entries `pair`: a new extreme
/// replaces the older one's partner and comes second (it occurred last).
fn fold_into(pair: &mut [f64], v: f64) {
    let (lo, hi) = (pair[0].min(pair[1]), pair[0].max(pair[1]));
    if v > hi {
        pair.copy_from_slice(&[lo, v]);
    } else if v < lo {
        pair.copy_from_slice(&[hi, v]);
    }
}

impl Series {
    /// A series that keeps every tick up to `capacity` entries per column (a multiple of 4),
    /// then min/max buckets ([`Series::ticks_per_bucket`]).
    pub fn bounded(capacity: usize) -> Self {
        assert!(capacity >= 8 && capacity.is_multiple_of(4), "capacity {capacity}");
        Self {
            capacity: Some(capacity),
            ..Self::default()
        }
    }

    pub fn push(&mut self, r: &TickRecord) {
        let per = self.ticks_per_bucket.max(1);
        if per > 1 && self.open > 0 && self.open < per {
            // Into the open bucket: the first tick of a bucket is one entry, the next ones
            // make it two and then move its extremes (the time column's second entry is
            // always the latest time: times only grow).
            let (n, open) = (self.t.len(), self.open);
            for (_, col, value) in COLUMNS {
                let Some(v) = value(r) else { continue };
                let c = col(self);
                if open == 1 && c.len() == n {
                    c.push(v);
                } else if c.len() == n {
                    fold_into(&mut c[n - 2..], v);
                }
            }
            self.open += 1;
            return;
        }
        if self.capacity.is_some_and(|cap| self.t.len() >= cap) {
            self.decimate();
        }
        for (_, col, value) in COLUMNS {
            if let Some(v) = value(r) {
                col(self).push(v);
            }
        }
        self.open = 1;
    }

    /// Halves every column: each group of four entries (four ticks, or two buckets) becomes one
    /// bucket of two entries, its extremes; the time column keeps each group's first and last
    /// time. A column shorter than the time column (an estimate that was absent at some ticks)
    /// cannot be bucketed with it and is emptied.
    fn decimate(&mut self) {
        let n = self.t.len();
        let whole = n - n % 4;
        for (name, col, _) in COLUMNS {
            let c = col(self);
            if c.len() != n {
                c.clear();
                continue;
            }
            let mut out = Vec::with_capacity(n / 2 + 2);
            for g in c[..whole].chunks(4) {
                if name == "t" {
                    out.extend([g[0], g[3]]);
                } else {
                    out.extend(extremes(g));
                }
            }
            out.extend_from_slice(&c[whole..]);
            *c = out;
        }
        // A group of four ticks the first time, of two buckets after.
        self.ticks_per_bucket = match self.ticks_per_bucket {
            0 | 1 => 4,
            per => 2 * per,
        };
    }

    pub fn len(&self) -> usize {
        self.t.len()
    }

    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    pub fn has_estimate(&self) -> bool {
        !self.est_x.is_empty() && self.est_x.len() == self.t.len()
    }

    /// Control step (s), from the first two samples.
    pub fn dt(&self) -> f64 {
        if self.t.len() >= 2 { self.t[1] - self.t[0] } else { 0.0 }
    }

    /// Reads the series back from a run's time series, CSV or Parquet (a file, an index or the
    /// run's directory: [`crate::columnar::open_timeseries`]).
    pub fn read(path: &Path) -> Result<Self, ReadError> {
        let (rows, _) = crate::columnar::open_timeseries(path)?;
        let fail = |message: String| ReadError {
            path: path.to_path_buf(),
            message,
        };
        let mut rd = csv::Reader::from_reader(rows);
        let head: Vec<String> = rd
            .headers()
            .map_err(|e| fail(e.to_string()))?
            .iter()
            .map(str::to_string)
            .collect();
        let idx = |name: &str| head.iter().position(|h| h == name);
        let mut s = Series::default();
        let found: Vec<(usize, Column)> = COLUMNS.iter().filter_map(|(n, f, _)| idx(n).map(|i| (i, *f))).collect();
        for (line, rec) in rd.records().enumerate() {
            let rec = rec.map_err(|e| fail(e.to_string()))?;
            for (i, f) in &found {
                let cell = rec.get(*i).unwrap_or("");
                if cell.is_empty() {
                    continue;
                }
                let v: f64 = cell.parse().map_err(|_| {
                    fail(format!(
                        "line {}: column `{}`: `{cell}` is not a number",
                        line + 2,
                        head[*i]
                    ))
                })?;
                f(&mut s).push(v);
            }
        }
        Ok(s)
    }
}
