//! Offline estimation (`dp observe`): the same observer, step for step, over recorded
//! measurements. Input columns `t, meas_x, meas_y, meas_psi, meas_tension, ctl_fx, ctl_fy,
//! ctl_mz` (and, when present, `meas_phi, meas_theta` for the tip correction); row k's
//! observer step uses the command of row k−1, exactly as the closed loop does, so running it on
//! a `dp simulate` output reproduces that run's estimate columns bit for bit.

use dp_model::Vec3;
use dp_model::observer::{Estimate, Observer};
use dp_model::sensors::Measurement;
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::Path;

/// Required input columns.
pub const REQUIRED: [&str; 8] = [
    "t",
    "meas_x",
    "meas_y",
    "meas_psi",
    "meas_tension",
    "ctl_fx",
    "ctl_fy",
    "ctl_mz",
];
/// Optional input columns (roll and pitch for the tip correction; zero when absent).
pub const OPTIONAL: [&str; 2] = ["meas_phi", "meas_theta"];
/// Optional wind-sensor columns (speed m/s, direction from rad) for the observer's wind term
/// (eq. 24); without them the observer runs without it.
pub const WIND: [&str; 2] = ["meas_wind_speed", "meas_wind_from"];

/// One good input row.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InputRow {
    pub line: u64,
    pub t: f64,
    pub meas: Measurement,
    pub ctl: Vec3,
}

/// A problem in the input, with its place.
#[derive(Debug, Clone, PartialEq)]
pub struct BadRow {
    pub line: u64,
    pub column: String,
    pub message: String,
}

impl std::fmt::Display for BadRow {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "line {}: column `{}`: {}", self.line, self.column, self.message)
    }
}

/// The input read: good rows and the rows that were refused.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Input {
    pub rows: Vec<InputRow>,
    pub bad: Vec<BadRow>,
    pub has_attitude: bool,
    pub has_wind: bool,
}

/// A check of one parsed row beyond its cells being finite numbers (e.g. physical bounds):
/// the column at fault and what is wrong with it.
pub type RowCheck<'a> = &'a dyn Fn(&InputRow) -> Result<(), (String, String)>;

/// What `dp observe`'s input and output can fail on; every message names the file (and the
/// line).
#[derive(Debug, thiserror::Error)]
pub enum ObserveError {
    /// The input cannot be opened.
    #[error("cannot open: {0}")]
    Open(#[from] crate::columnar::ReadError),
    /// The input is not what the observer needs (its name, the line, what is wrong).
    #[error("{0}")]
    Input(String),
    /// The estimates cannot be written.
    #[error(transparent)]
    Write(#[from] crate::record::WriteError),
    /// The observer diverged on a row; the rows before it are written.
    #[error("{0}")]
    Diverged(String),
}

/// Reads and checks the measurements: a CSV, a run's Parquet log or its directory
/// ([`crate::columnar::open_timeseries`]). With `skip_bad` false the first bad row is an error;
/// otherwise bad rows are collected and skipped. Missing columns are always an error.
pub fn read_input(path: &Path, skip_bad: bool) -> Result<Input, ObserveError> {
    read_input_checked(path, skip_bad, &|_| Ok(()))
}

/// [`read_input`] with `check` applied to every row that parsed (a refused row is a bad row,
/// with its line and column).
pub fn read_input_checked(path: &Path, skip_bad: bool, check: RowCheck) -> Result<Input, ObserveError> {
    let (rows, name) = crate::columnar::open_timeseries(path)?;
    read_input_from_checked(rows, &name, skip_bad, check)
}

/// [`read_input`] from any reader; `name` labels the errors.
pub fn read_input_from(reader: impl std::io::Read, name: &str, skip_bad: bool) -> Result<Input, ObserveError> {
    read_input_from_checked(reader, name, skip_bad, &|_| Ok(()))
}

/// [`read_input_checked`] from any reader; `name` labels the errors.
pub fn read_input_from_checked(
    reader: impl std::io::Read,
    name: &str,
    skip_bad: bool,
    check: RowCheck,
) -> Result<Input, ObserveError> {
    let mut rd = csv::ReaderBuilder::new().flexible(true).from_reader(reader);
    let head: Vec<String> = rd
        .headers()
        .map_err(|e| ObserveError::Input(format!("{name}: cannot read the header: {e}")))?
        .iter()
        .map(|h| h.trim().to_string())
        .collect();
    let find = |c: &str| head.iter().position(|h| h == c);
    let missing: Vec<&str> = REQUIRED.iter().copied().filter(|c| find(c).is_none()).collect();
    if !missing.is_empty() {
        return Err(ObserveError::Input(format!(
            "{name}: line 1: missing column(s) {}; the input needs {} (and optionally {})",
            missing.iter().map(|c| format!("`{c}`")).collect::<Vec<_>>().join(", "),
            REQUIRED.join(", "),
            OPTIONAL.join(", ")
        )));
    }
    let idx: Vec<usize> = REQUIRED.iter().map(|c| find(c).expect("checked")).collect();
    let att: Option<[usize; 2]> = match (find(OPTIONAL[0]), find(OPTIONAL[1])) {
        (Some(a), Some(b)) => Some([a, b]),
        _ => None,
    };
    let wind: Option<[usize; 2]> = match (find(WIND[0]), find(WIND[1])) {
        (Some(a), Some(b)) => Some([a, b]),
        _ => None,
    };
    let mut input = Input {
        has_attitude: att.is_some(),
        has_wind: wind.is_some(),
        ..Input::default()
    };
    let mut last_t = f64::NEG_INFINITY;
    for rec in rd.records() {
        let rec = rec.map_err(|e| ObserveError::Input(format!("{name}: {e}")))?;
        let line = rec.position().map_or(0, |p| p.line());
        let cell = |i: usize, col: &str| -> Result<f64, BadRow> {
            let raw = rec.get(i).unwrap_or("").trim();
            let bad = |m: String| BadRow {
                line,
                column: col.to_string(),
                message: m,
            };
            if raw.is_empty() {
                return Err(bad("empty cell".into()));
            }
            let v: f64 = raw.parse().map_err(|_| bad(format!("`{raw}` is not a number")))?;
            if !v.is_finite() {
                return Err(bad(format!("`{raw}` is not a finite number")));
            }
            Ok(v)
        };
        let parsed = (|| -> Result<InputRow, BadRow> {
            let mut v = [0.0; 8];
            for (k, (i, c)) in idx.iter().zip(REQUIRED).enumerate() {
                v[k] = cell(*i, c)?;
            }
            let (roll, pitch) = match att {
                Some([a, b]) => (cell(a, OPTIONAL[0])?, cell(b, OPTIONAL[1])?),
                None => (0.0, 0.0),
            };
            let (wind_speed, wind_from) = match wind {
                Some([a, b]) => (cell(a, WIND[0])?, cell(b, WIND[1])?),
                None => (0.0, 0.0),
            };
            if v[0] <= last_t {
                return Err(BadRow {
                    line,
                    column: "t".into(),
                    message: format!("time {} does not increase (previous row {})", num(v[0]), num(last_t)),
                });
            }
            let row = InputRow {
                line,
                t: v[0],
                meas: Measurement {
                    north: v[1],
                    east: v[2],
                    heading: v[3],
                    roll,
                    pitch,
                    tension: v[4],
                    wind_speed,
                    wind_from,
                },
                ctl: Vec3::new(v[5], v[6], v[7]),
            };
            check(&row).map_err(|(column, message)| BadRow { line, column, message })?;
            Ok(row)
        })();
        match parsed {
            Ok(r) => {
                last_t = r.t;
                input.rows.push(r);
            }
            Err(b) if skip_bad => input.bad.push(b),
            Err(b) => {
                return Err(ObserveError::Input(format!(
                    "{name}: {b} (use --skip-bad-rows to skip such rows)"
                )));
            }
        }
    }
    if input.rows.is_empty() {
        return Err(ObserveError::Input(format!("{name}: no usable data rows")));
    }
    Ok(input)
}

/// A number for a message: as written when of ordinary size, in scientific notation when huge
/// or tiny (an f64 of 1e300 printed in full has 301 digits).
pub fn num(v: f64) -> String {
    if v == 0.0 || !v.is_finite() || (1e-4..1e9).contains(&v.abs()) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

/// Observer step (s) from the time column: 1/rate with the rate rounded to a whole number of
/// Hz from the median interval, so 10 Hz data gives exactly 1.0/10.0 like the closed loop.
pub fn infer_dt(rows: &[InputRow]) -> Option<f64> {
    let mut d: Vec<f64> = rows.windows(2).map(|w| w[1].t - w[0].t).collect();
    if d.is_empty() {
        return None;
    }
    d.sort_by(f64::total_cmp);
    let median = d[d.len() / 2];
    let rate = (1.0 / median).round();
    (rate >= 1.0).then_some(1.0 / rate)
}

/// Output column names (the same as `timeseries.csv`'s estimate columns).
pub const OUTPUT: [&str; 14] = [
    "t",
    "est_x",
    "est_y",
    "est_psi",
    "est_u",
    "est_v",
    "est_r",
    "est_bias_x",
    "est_bias_y",
    "est_bias_n",
    "est_crane_fx",
    "est_crane_fy",
    "est_crane_mz",
    "est_k0",
];

fn write_row(out: &mut String, t: f64, e: &Estimate) {
    let _ = write!(out, "{t}");
    for v in [
        e.eta[0], e.eta[1], e.eta[2], e.nu[0], e.nu[1], e.nu[2], e.bias[0], e.bias[1], e.bias[2], e.crane[0],
        e.crane[1], e.crane[2], e.k0,
    ] {
        let _ = write!(out, ",{v}");
    }
    out.push('\n');
}

/// Runs `observer` over `input` with step `dt` and writes the estimates to `out` (flushing
/// whole rows). Stops at a divergence with the line and the reason (rows before it are kept).
pub fn run(observer: &mut Observer, input: &Input, dt: f64, out: &Path) -> Result<u64, ObserveError> {
    let mut f = std::fs::File::create(out).map_err(crate::record::WriteError::at(out))?;
    let mut line = OUTPUT.join(",");
    line.push('\n');
    f.write_all(line.as_bytes())
        .map_err(crate::record::WriteError::at(out))?;
    let mut prev = Vec3::zeros();
    let mut n = 0;
    for r in &input.rows {
        let e = observer.step(&r.meas, &prev, dt).map_err(|why| {
            ObserveError::Diverged(format!(
                "input line {} (t = {}): the observer diverged: {why}; {n} rows written to {}",
                r.line,
                num(r.t),
                out.display()
            ))
        })?;
        line.clear();
        write_row(&mut line, r.t, &e);
        f.write_all(line.as_bytes())
            .map_err(crate::record::WriteError::at(out))?;
        prev = r.ctl;
        n += 1;
    }
    f.sync_data().map_err(crate::record::WriteError::at(out))?;
    Ok(n)
}

#[cfg(test)]
mod tests {
    use super::*;

    const HEAD: &str = "t,meas_x,meas_y,meas_psi,meas_tension,ctl_fx,ctl_fy,ctl_mz\n";

    #[test]
    fn missing_columns_are_named() {
        let e = read_input_from("t,meas_x\n0,1\n".as_bytes(), "in.csv", false)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("`meas_y`") && e.contains("`ctl_mz`") && e.contains("line 1"),
            "{e}"
        );
    }

    #[test]
    fn bad_cells_name_line_and_column() {
        let text = format!(
            "{HEAD}0,0,0,0,1,0,0,0\n0.1,0,abc,0,1,0,0,0\n0.2,0,0,NaN,1,0,0,0\n0.0,0,0,0,1,0,0,0\n0.3,0,0,0,1,0,0,0\n"
        );
        let e = read_input_from(text.as_bytes(), "in.csv", false)
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 3: column `meas_y`: `abc` is not a number"), "{e}");
        let i = read_input_from(text.as_bytes(), "in.csv", true).unwrap();
        assert_eq!(i.rows.len(), 2);
        let lines: Vec<(u64, &str)> = i.bad.iter().map(|b| (b.line, b.column.as_str())).collect();
        assert_eq!(lines, vec![(3, "meas_y"), (4, "meas_psi"), (5, "t")]);
        assert!(i.bad[2].message.contains("does not increase"));
    }

    #[test]
    fn dt_is_inferred_as_a_whole_rate() {
        let text = format!(
            "{HEAD}0,0,0,0,1,0,0,0\n0.1,0,0,0,1,0,0,0\n0.20000000000000004,0,0,0,1,0,0,0\n0.30000000000000004,0,0,0,1,0,0,0\n"
        );
        let i = read_input_from(text.as_bytes(), "in.csv", false).unwrap();
        assert_eq!(infer_dt(&i.rows), Some(1.0 / 10.0));
    }
}
