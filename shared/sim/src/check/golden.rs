//! Golden runs: `dp check --bless` records each case's figures and a digest of its
//! `timeseries.csv` in one file beside the suite (`SUITE.golden.json`); later runs compare.
//!
//! The record of a run is every leaf of its `metrics.json` but the wall clock (`wall_clock` is
//! not deterministic), written in serde_json's shortest round-trip form and read back with
//! [`crate::sweep::exact_json`], so a number comes back to the bit; and of its `timeseries.csv`
//! the SHA-256 of the file, the number of rows and a 32-bit digest of each line (8 hex digits
//! per line, about 5 bytes of golden file per row), which names the first line that differs
//! without storing the series.

use super::CheckError;
use serde::{Deserialize, Serialize};
use serde_json::Value;
use sha2::{Digest, Sha256};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// How a case is compared with its golden record.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum GoldenMode {
    /// Every figure to the bit and `timeseries.csv` byte for byte.
    Exact,
    /// Every figure within `golden_rel` (relative) or `golden_abs`; the series is not compared.
    Tolerance,
    /// No comparison (and nothing recorded by `--bless`).
    Off,
}

/// A case's golden comparison.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GoldenPolicy {
    pub mode: GoldenMode,
    /// Relative tolerance (of the larger magnitude) in `tolerance` mode.
    pub rel: f64,
    /// Absolute tolerance (the figure's unit) in `tolerance` mode.
    pub abs: f64,
    /// Did the suite say the mode? (A stated `exact` without a record fails; the default
    /// `tolerance` without a golden file is skipped.)
    pub stated: bool,
}

impl Default for GoldenPolicy {
    fn default() -> Self {
        Self {
            mode: GoldenMode::Tolerance,
            rel: 1e-6,
            abs: 0.0,
            stated: false,
        }
    }
}

/// The digest of a `timeseries.csv`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct RowDigest {
    pub sha256: String,
    /// Lines, the header included.
    pub lines: u64,
    /// 8 hex digits per line (the first 32 bits of the line's SHA-256), the header first.
    pub line_digests: String,
}

impl RowDigest {
    /// The digest of the file at `path`.
    pub fn of_file(path: &Path) -> Result<Self, CheckError> {
        let bytes = std::fs::read(path).map_err(|e| CheckError::file(path, format!("cannot read: {e}")))?;
        Ok(Self::of_bytes(&bytes))
    }

    pub fn of_bytes(bytes: &[u8]) -> Self {
        let mut line_digests = String::new();
        let mut lines = 0;
        for line in bytes.split(|b| *b == b'\n').filter(|l| !l.is_empty()) {
            let h = Sha256::digest(line);
            line_digests.push_str(&hex(&h[..4]));
            lines += 1;
        }
        Self {
            sha256: hex(&Sha256::digest(bytes)),
            lines,
            line_digests,
        }
    }

    /// The first line (0: the header) where `self` differs from `golden`, if any.
    pub fn first_difference(&self, golden: &RowDigest) -> Option<u64> {
        if self.sha256 == golden.sha256 {
            return None;
        }
        let a = self.line_digests.as_bytes().chunks(8);
        let b = golden.line_digests.as_bytes().chunks(8);
        let same = a.zip(b).take_while(|(x, y)| x == y).count() as u64;
        Some(same.min(self.lines.max(golden.lines)))
    }
}

fn hex(b: &[u8]) -> String {
    b.iter().map(|x| format!("{x:02x}")).collect()
}

/// The golden record of one run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GoldenRun {
    /// Every leaf of `metrics.json` but `wall_clock`, by dotted path.
    pub figures: BTreeMap<String, Value>,
    pub timeseries: RowDigest,
}

impl GoldenRun {
    /// The record of a run from its `metrics.json` value and its `timeseries.csv`.
    pub fn of_run(metrics: &Value, timeseries: &Path) -> Result<Self, CheckError> {
        Ok(Self {
            figures: super::leaves(metrics, &["wall_clock"]).into_iter().collect(),
            timeseries: RowDigest::of_file(timeseries)?,
        })
    }
}

/// The golden file of a suite: per case, per seed, the record.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GoldenFile {
    /// The `dp` version that blessed it.
    pub dp_version: String,
    /// The suite file it belongs to, as given.
    pub suite: String,
    /// Case name → seed (as text) → record.
    pub cases: BTreeMap<String, BTreeMap<String, GoldenRun>>,
}

impl GoldenFile {
    /// The golden file's path for a suite: `dir/name.toml` → `dir/name.golden.json`.
    pub fn path_for(suite: &Path) -> PathBuf {
        let stem = suite
            .file_stem()
            .map(|s| s.to_string_lossy().to_string())
            .unwrap_or_default();
        suite.with_file_name(format!("{stem}.golden.json"))
    }

    /// Reads a golden file (`None` when there is none).
    pub fn read(path: &Path) -> Result<Option<Self>, CheckError> {
        let text = match std::fs::read_to_string(path) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(CheckError::file(path, format!("cannot read: {e}"))),
        };
        let bad = |m: String| CheckError::Golden {
            path: path.to_path_buf(),
            message: format!("{m} (bless it again with `dp check --bless`)"),
        };
        let v = crate::sweep::exact_json::parse(&text).map_err(|e| bad(e.to_string()))?;
        serde_json::from_value(v).map(Some).map_err(|e| bad(e.to_string()))
    }

    pub fn write(&self, path: &Path) -> Result<(), CheckError> {
        let text = serde_json::to_string_pretty(self).map_err(|e| CheckError::file(path, e))? + "\n";
        crate::run::write_atomic(path, &text).map_err(|e| CheckError::file(path, e))
    }

    pub fn run(&self, case: &str, seed: u64) -> Option<&GoldenRun> {
        self.cases.get(case)?.get(&seed.to_string())
    }
}

/// Are two figures the same under the policy? Numbers to the bit in `exact` mode, else within
/// the tolerances; everything else equal.
fn same(policy: &GoldenPolicy, a: &Value, b: &Value) -> bool {
    match (a.as_f64(), b.as_f64()) {
        (Some(x), Some(y)) if policy.mode == GoldenMode::Exact => x.to_bits() == y.to_bits(),
        (Some(x), Some(y)) => (x - y).abs() <= policy.abs + policy.rel * x.abs().max(y.abs()),
        _ => a == b,
    }
}

fn show(v: Option<&Value>) -> String {
    match v {
        None => "absent".to_string(),
        Some(Value::Number(n)) => match n.as_f64() {
            Some(x) if n.is_f64() => format!("{x:e} (bits {:#018x})", x.to_bits()),
            _ => n.to_string(),
        },
        Some(v) => v.to_string(),
    }
}

/// Compares a run with its golden record; `Ok` with a note, or `Err` naming the first figure
/// that differs (path, both values) and, in `exact` mode, the first line of `timeseries.csv`
/// that differs (with its time, read from the current file at `timeseries`).
pub fn compare(
    policy: &GoldenPolicy,
    golden: &GoldenRun,
    now: &GoldenRun,
    timeseries: &Path,
) -> Result<String, String> {
    let mut problems = Vec::new();
    let paths: std::collections::BTreeSet<&String> = golden.figures.keys().chain(now.figures.keys()).collect();
    let differing: Vec<&String> = paths
        .into_iter()
        .filter(|p| match (golden.figures.get(*p), now.figures.get(*p)) {
            (Some(a), Some(b)) => !same(policy, a, b),
            _ => true,
        })
        .collect();
    if let Some(first) = differing.first() {
        problems.push(format!(
            "{} figure{} differ{}; first `{first}`: golden {}, now {}",
            differing.len(),
            if differing.len() == 1 { "" } else { "s" },
            if differing.len() == 1 { "s" } else { "" },
            show(golden.figures.get(*first)),
            show(now.figures.get(*first)),
        ));
    }
    if policy.mode == GoldenMode::Exact
        && let Some(line) = now.timeseries.first_difference(&golden.timeseries)
    {
        problems.push(format!(
            "timeseries.csv differs from line {} on{} (golden {} lines, sha256 {}; now {} lines, sha256 {})",
            line + 1,
            line_label(timeseries, line),
            golden.timeseries.lines,
            &golden.timeseries.sha256[..16],
            now.timeseries.lines,
            &now.timeseries.sha256[..16],
        ));
    }
    if problems.is_empty() {
        Ok(match policy.mode {
            GoldenMode::Exact => format!(
                "{} figures bit-exact, timeseries.csv identical ({} lines)",
                now.figures.len(),
                now.timeseries.lines
            ),
            _ => format!(
                "{} figures within rel {} / abs {}",
                now.figures.len(),
                policy.rel,
                policy.abs
            ),
        })
    } else {
        Err(problems.join("; "))
    }
}

/// ` (the header)` or ` (t = 12.3 s)` for line `line` (0-based) of the CSV.
fn line_label(csv: &Path, line: u64) -> String {
    if line == 0 {
        return " (the header: the columns changed)".to_string();
    }
    let Ok(text) = std::fs::read_to_string(csv) else {
        return String::new();
    };
    match text.lines().nth(line as usize).and_then(|l| l.split(',').next()) {
        Some(t) => format!(" (t = {t} s)"),
        None => " (past the end of the current file)".to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn the_first_differing_line_is_named() {
        let a = RowDigest::of_bytes(b"t,x\n0,1\n0.1,2\n0.2,3\n");
        let b = RowDigest::of_bytes(b"t,x\n0,1\n0.1,2.0000001\n0.2,3\n");
        assert_eq!(a.lines, 4);
        assert_eq!(a.first_difference(&a), None);
        assert_eq!(b.first_difference(&a), Some(2));
        let short = RowDigest::of_bytes(b"t,x\n0,1\n");
        assert_eq!(short.first_difference(&a), Some(2));
    }

    #[test]
    fn figures_compare_to_the_bit_or_within_tolerance() {
        let x = 0.1f64;
        let up = f64::from_bits(x.to_bits() + 1);
        let digest = RowDigest::of_bytes(b"t\n0\n");
        let g = GoldenRun {
            figures: [("a.b".to_string(), json!(x)), ("ok".to_string(), json!(true))].into(),
            timeseries: digest.clone(),
        };
        let mut n = g.clone();
        n.figures.insert("a.b".into(), json!(up));
        let exact = GoldenPolicy {
            mode: GoldenMode::Exact,
            ..GoldenPolicy::default()
        };
        let e = compare(&exact, &g, &n, Path::new("/nonexistent")).unwrap_err();
        assert!(e.contains("1 figure differs; first `a.b`"), "{e}");
        assert!(compare(&GoldenPolicy::default(), &g, &n, Path::new("/nonexistent")).is_ok());
        assert!(compare(&exact, &g, &g, Path::new("/nonexistent")).is_ok());
    }
}
