//! One row per control tick: the truth, the measurement, the estimate and the command, in one
//! fixed column order shared by every runner, and a CSV writer that only ever writes whole rows
//! and flushes at every tick, so a crash never leaves a truncated row (the Parquet log is in
//! [`crate::columnar`]).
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
        ("wind_speed", (|r: &TickRecord| r.truth.wind[0]) as Getter),
        ("wind_from", |r| r.truth.wind[1]),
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

/// The unit of a column by its name (the header's naming rule): positions and lengths m,
/// angles rad, velocities m/s and rad/s, forces N, moments N m, ballast t and t/h, propeller
/// speed 1/s, stiffness N/m.
pub fn unit(name: &str) -> &'static str {
    let base = name.strip_prefix("meas_").or(name.strip_prefix("est_")).unwrap_or(name);
    match base {
        "t" => "s",
        "x" | "y" | "z" | "wire_length" | "wire_unstretched" => "m",
        "phi" | "theta" | "psi" | "wind_from" => "rad",
        "u" | "v" | "w" | "wind_speed" => "m/s",
        "p" | "q" | "r" => "rad/s",
        "tension" | "tension_demand" | "bias_x" | "bias_y" => "N",
        "bias_n" => "N m",
        "k0" => "N/m",
        b if b.starts_with("ballast_") && b.ends_with("_rate_t_per_h") => "t/h",
        b if b.starts_with("ballast_") && b.ends_with("_t") => "t",
        b if b.ends_with("_fx") || b.ends_with("_fy") || b.ends_with("_fz") => "N",
        b if b.ends_with("_mx") || b.ends_with("_my") || b.ends_with("_mz") => "N m",
        b if b.starts_with("thr") && (b.ends_with("_demand") || b.ends_with("_thrust")) => "N",
        b if b.starts_with("thr") && b.ends_with("_rps") => "1/s",
        _ => "",
    }
}

/// Appends one row's cells to `out`, comma-separated (no trailing newline): f64 values in Rust's
/// shortest round-trip form (`Display`'s text, written by [`crate::fastfmt::push_f64`] without
/// `core::fmt`), so parsing a cell gives back the exact number; an absent value (no estimate)
/// is an empty cell. Every writer of rows as text uses it (the CSV, and Parquet read back).
pub fn push_cells(values: &[Option<f64>], out: &mut String) {
    for (i, v) in values.iter().enumerate() {
        if i > 0 {
            out.push(',');
        }
        if let Some(v) = v {
            crate::fastfmt::push_f64(out, *v);
        }
    }
}

/// A row's values in the header's order: truth, per unit, estimate.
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

    /// Columns that are absent (None) in a run without an observer: the estimate's.
    pub fn optional(&self) -> std::ops::Range<usize> {
        let first = self.truth.len() + 3 * self.n_units;
        first..first + self.est.len()
    }

    /// Appends row `r` as CSV cells to `out` ([`push_cells`]).
    pub fn write(&self, r: &TickRecord, out: &mut String) {
        let mut values = Vec::new();
        self.values(r, &mut values);
        push_cells(&values, out);
    }

    /// Row `r`'s values into `out` (cleared first).
    pub fn values(&self, r: &TickRecord, out: &mut Vec<Option<f64>>) {
        out.clear();
        out.extend(self.truth.iter().map(|(_, g)| Some(g(r))));
        for i in 0..self.n_units {
            out.extend([
                Some(r.act.demands[i]),
                Some(r.truth.units[i].thrust),
                Some(r.truth.units[i].speed),
            ]);
        }
        out.extend(self.est.iter().map(|(_, g)| r.est.as_ref().map(g)));
    }
}

/// A file (or the output directory) that could not be written: its path and why (e.g. the
/// disk is full).
#[derive(Debug, thiserror::Error)]
pub enum WriteError {
    #[error("{}: {source}", path.display())]
    File {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("cannot create the output directory {}: {source}", path.display())]
    Directory {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

impl WriteError {
    /// The error of writing the file at `path`.
    pub fn at(path: &Path) -> impl FnOnce(std::io::Error) -> Self + '_ {
        move |source| Self::File {
            path: path.to_path_buf(),
            source,
        }
    }

    /// The error of creating the directory `path`.
    pub fn directory(path: &Path) -> impl FnOnce(std::io::Error) -> Self + '_ {
        move |source| Self::Directory {
            path: path.to_path_buf(),
            source,
        }
    }
}

/// Appends whole rows to a CSV file and flushes them at every tick.
pub struct RowWriter {
    path: PathBuf,
    file: File,
    format: RowFormat,
    values: Vec<Option<f64>>,
    line: String,
    rows: u64,
    /// Bytes of the header and the whole rows written.
    bytes: u64,
}

impl RowWriter {
    pub fn create(path: &Path, n_units: usize) -> Result<Self, WriteError> {
        let mut file = File::create(path).map_err(WriteError::at(path))?;
        let format = RowFormat::new(n_units);
        let mut head = format.header().join(",");
        head.push('\n');
        file.write_all(head.as_bytes()).map_err(WriteError::at(path))?;
        Ok(Self {
            path: path.to_path_buf(),
            file,
            format,
            values: Vec::new(),
            line: String::with_capacity(4096),
            rows: 0,
            bytes: head.len() as u64,
        })
    }

    /// Writes one row in a single `write` call (whole rows only).
    pub fn push(&mut self, r: &TickRecord) -> Result<(), WriteError> {
        self.format.values(r, &mut self.values);
        self.line.clear();
        push_cells(&self.values, &mut self.line);
        self.line.push('\n');
        if let Err(e) = self.file.write_all(self.line.as_bytes()) {
            // Part of the row may be on disk (a full disk): cut it, so the file ends with
            // the last whole row.
            let _ = self.file.set_len(self.bytes);
            return Err(WriteError::at(&self.path)(e));
        }
        self.bytes += self.line.len() as u64;
        self.rows += 1;
        Ok(())
    }

    pub fn rows(&self) -> u64 {
        self.rows
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    pub fn finish(mut self) -> Result<u64, WriteError> {
        let at = WriteError::at(&self.path);
        self.file.flush().and_then(|()| self.file.sync_data()).map_err(at)?;
        Ok(self.rows)
    }
}
