//! One row per control tick: the truth, the measurement, the estimate and the command, in one
//! fixed column order shared by every runner, and a CSV writer that only ever writes whole rows
//! and flushes at every tick, so a crash never leaves a truncated row.
//!
//! Units: m, rad, m/s, rad/s, N, N m; body axes for loads and velocities, earth frame (NED) for
//! positions. Row k holds the state at t_k, the measurement of t_k, the estimate after the
//! observer step of tick k (which used the command of row k−1), and the command of tick k.

use dp_model::control::Actuation;
use dp_model::observer::Estimate;
use dp_model::plant::PlantOutput;
use dp_model::sensors::Measurement;
use std::fs::File;
use std::io::Write as _;
use std::path::{Path, PathBuf};

/// Everything known about one control tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TickRecord {
    pub tick: u64,
    pub truth: PlantOutput,
    pub meas: Measurement,
    pub est: Option<Estimate>,
    pub act: Actuation,
}

type Getter = fn(&TickRecord) -> f64;
type EstGetter = fn(&Estimate) -> f64;

macro_rules! six {
    ($p:literal, $f:ident) => {
        [
            (concat!($p, "_fx"), (|r: &TickRecord| r.truth.loads.$f[0]) as Getter),
            (concat!($p, "_fy"), |r: &TickRecord| r.truth.loads.$f[1]),
            (concat!($p, "_fz"), |r: &TickRecord| r.truth.loads.$f[2]),
            (concat!($p, "_mx"), |r: &TickRecord| r.truth.loads.$f[3]),
            (concat!($p, "_my"), |r: &TickRecord| r.truth.loads.$f[4]),
            (concat!($p, "_mz"), |r: &TickRecord| r.truth.loads.$f[5]),
        ]
    };
}

/// Truth columns (always present), before the per-unit columns.
fn truth_columns() -> Vec<(&'static str, Getter)> {
    let mut c: Vec<(&'static str, Getter)> = vec![
        ("t", |r| r.truth.t),
        ("x", |r| r.truth.eta[0]),
        ("y", |r| r.truth.eta[1]),
        ("z", |r| r.truth.eta[2]),
        ("phi", |r| r.truth.eta[3]),
        ("theta", |r| r.truth.eta[4]),
        ("psi", |r| r.truth.eta[5]),
        ("u", |r| r.truth.nu[0]),
        ("v", |r| r.truth.nu[1]),
        ("w", |r| r.truth.nu[2]),
        ("p", |r| r.truth.nu[3]),
        ("q", |r| r.truth.nu[4]),
        ("r", |r| r.truth.nu[5]),
    ];
    c.extend([
        ("wind_speed", (|r: &TickRecord| r.truth.wind.0) as Getter),
        ("wind_from", |r| r.truth.wind.1),
    ]);
    c.extend(six!("wind", wind));
    c.extend(six!("wave1", wave1));
    c.extend(six!("wave2", wave2));
    c.extend(six!("current", current));
    c.extend([
        (
            "crane_fx",
            (|r: &TickRecord| r.truth.loads.crane_horizontal[0]) as Getter,
        ),
        ("crane_fy", |r| r.truth.loads.crane_horizontal[1]),
        ("crane_mz", |r| r.truth.loads.crane_horizontal[2]),
    ]);
    c.extend(six!("crane_body", crane));
    c.extend([
        ("tension", (|r: &TickRecord| r.truth.tension) as Getter),
        ("tension_demand", |r| r.truth.tension_demand),
        ("wire_length", |r| r.truth.wire_length),
        ("wire_unstretched", |r| r.truth.wire_unstretched),
        ("ballast_trim_t", |r| r.truth.ballast.trim_t),
        ("ballast_heel_t", |r| r.truth.ballast.heel_t),
        ("ballast_trim_rate_t_per_h", |r| r.truth.ballast.trim_rate_t_per_h),
        ("ballast_heel_rate_t_per_h", |r| r.truth.ballast.heel_rate_t_per_h),
        ("ballast_trim_target_t", |r| r.truth.ballast.trim_target_t),
        ("ballast_heel_target_t", |r| r.truth.ballast.heel_target_t),
        ("ballast_mx", |r| r.truth.loads.ballast[3]),
        ("ballast_my", |r| r.truth.loads.ballast[4]),
        ("thr_fx", |r| r.truth.loads.thrust[0]),
        ("thr_fy", |r| r.truth.loads.thrust[1]),
        ("thr_mz", |r| r.truth.loads.thrust[5]),
        ("ctl_fx", |r| r.act.command.tau[0]),
        ("ctl_fy", |r| r.act.command.tau[1]),
        ("ctl_mz", |r| r.act.command.tau[2]),
        ("ff_fx", |r| r.act.command.feedforward[0]),
        ("ff_fy", |r| r.act.command.feedforward[1]),
        ("ff_mz", |r| r.act.command.feedforward[2]),
        ("meas_x", |r| r.meas.north),
        ("meas_y", |r| r.meas.east),
        ("meas_psi", |r| r.meas.heading),
        ("meas_phi", |r| r.meas.roll),
        ("meas_theta", |r| r.meas.pitch),
        ("meas_tension", |r| r.meas.tension),
        ("meas_wind_speed", |r| r.meas.wind_speed),
        ("meas_wind_from", |r| r.meas.wind_from),
    ]);
    c
}

/// Estimate columns (empty cells when the run has no observer).
fn estimate_columns() -> Vec<(&'static str, EstGetter)> {
    vec![
        ("est_x", |e| e.eta[0]),
        ("est_y", |e| e.eta[1]),
        ("est_psi", |e| e.eta[2]),
        ("est_u", |e| e.nu[0]),
        ("est_v", |e| e.nu[1]),
        ("est_r", |e| e.nu[2]),
        ("est_bias_x", |e| e.bias[0]),
        ("est_bias_y", |e| e.bias[1]),
        ("est_bias_n", |e| e.bias[2]),
        ("est_crane_fx", |e| e.crane[0]),
        ("est_crane_fy", |e| e.crane[1]),
        ("est_crane_mz", |e| e.crane[2]),
        ("est_k0", |e| e.k0),
    ]
}

/// The column names for a vessel with `n_units` thrusters: truth, then per unit
/// `thr{i}_demand` (the controller's demand of this tick, N), `thr{i}_thrust` (delivered, N),
/// `thr{i}_rps` (propeller speed), then the estimate.
pub fn header(n_units: usize) -> Vec<String> {
    let mut h: Vec<String> = truth_columns().iter().map(|(n, _)| n.to_string()).collect();
    for i in 1..=n_units {
        h.push(format!("thr{i}_demand"));
        h.push(format!("thr{i}_thrust"));
        h.push(format!("thr{i}_rps"));
    }
    h.extend(estimate_columns().iter().map(|(n, _)| n.to_string()));
    h
}

/// Formats one row into `out` (no trailing newline). f64 values use Rust's shortest
/// round-trip form (`Display`'s text, written by [`crate::fastfmt::push_f64`] without
/// `core::fmt`), so parsing a cell gives back the exact number.
pub struct RowFormat {
    truth: Vec<(&'static str, Getter)>,
    est: Vec<(&'static str, EstGetter)>,
    n_units: usize,
}

impl RowFormat {
    pub fn new(n_units: usize) -> Self {
        Self {
            truth: truth_columns(),
            est: estimate_columns(),
            n_units,
        }
    }

    pub fn header(&self) -> Vec<String> {
        header(self.n_units)
    }

    pub fn write(&self, r: &TickRecord, out: &mut String) {
        let mut first = true;
        let mut cell = |out: &mut String, v: Option<f64>| {
            if !first {
                out.push(',');
            }
            first = false;
            if let Some(v) = v {
                crate::fastfmt::push_f64(out, v);
            }
        };
        for (_, g) in &self.truth {
            cell(out, Some(g(r)));
        }
        for i in 0..self.n_units {
            cell(out, Some(r.act.demands[i]));
            cell(out, Some(r.truth.units[i].thrust));
            cell(out, Some(r.truth.units[i].speed));
        }
        for (_, g) in &self.est {
            cell(out, r.est.as_ref().map(g));
        }
    }
}

/// Appends whole rows to a CSV file and flushes them at every tick.
pub struct RowWriter {
    path: PathBuf,
    file: File,
    format: RowFormat,
    line: String,
    rows: u64,
}

impl RowWriter {
    pub fn create(path: &Path, n_units: usize) -> std::io::Result<Self> {
        let mut file = File::create(path)?;
        let format = RowFormat::new(n_units);
        let mut head = format.header().join(",");
        head.push('\n');
        file.write_all(head.as_bytes())?;
        Ok(Self {
            path: path.to_path_buf(),
            file,
            format,
            line: String::with_capacity(4096),
            rows: 0,
        })
    }

    /// Writes one row in a single `write` call (whole rows only).
    pub fn push(&mut self, r: &TickRecord) -> std::io::Result<()> {
        self.line.clear();
        self.format.write(r, &mut self.line);
        self.line.push('\n');
        self.file.write_all(self.line.as_bytes())?;
        self.rows += 1;
        Ok(())
    }

    pub fn rows(&self) -> u64 {
        self.rows
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    pub fn finish(mut self) -> std::io::Result<u64> {
        self.file.flush()?;
        self.file.sync_data()?;
        Ok(self.rows)
    }
}
