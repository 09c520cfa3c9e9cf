//! Headless tests of a user's DP code (`dp check SUITE.toml`, docs/check.md): a suite file lists
//! cases (scenario, seeds, gains, vessel, duration, mode, outside roles) and expectations on the
//! figures of each run's `metrics.json`; golden records pin a case's figures and its
//! `timeseries.csv`; the verdicts go to JUnit XML, JSON and markdown.
//!
//! - [`suite`]: reading and checking a suite file (errors name the suite's file:line:column).
//! - [`expect`]: one expectation (`position.y.rmse <= 0.02`, `mean crane.fx.signed_mean within
//!   0 +- 300`), the metrics paths it may name, and its verdict over the seeds of a case.
//! - [`golden`]: the golden file beside the suite (`SUITE.golden.json`), its record of a run and
//!   the comparison that names the first differing figure and row.
//! - [`report`]: the verdicts of a whole suite as JUnit XML, JSON and markdown.

pub mod expect;
pub mod golden;
pub mod report;
pub mod suite;

pub use expect::{Expectation, Kind, Op, Over, Verdict, schema};
pub use golden::{GoldenFile, GoldenMode, GoldenPolicy, GoldenRun, RowDigest};
pub use report::{CaseReport, Report, RunReport};
pub use suite::{Case, Mode, Suite};

use std::path::PathBuf;

/// Why a suite could not be checked (as opposed to a check that failed).
#[derive(Debug, thiserror::Error)]
pub enum CheckError {
    /// The suite file is malformed: every problem, located in the suite's text.
    #[error("{0}")]
    Suite(#[from] dp_config::ConfigErrors),
    /// A file could not be read or written.
    #[error("{path}: {message}")]
    File { path: PathBuf, message: String },
    /// The golden file does not parse or does not describe this suite.
    #[error("{path}: {message}")]
    Golden { path: PathBuf, message: String },
}

impl CheckError {
    pub(crate) fn file(path: impl Into<PathBuf>, message: impl std::fmt::Display) -> Self {
        Self::File {
            path: path.into(),
            message: message.to_string(),
        }
    }
}

/// The value at a dotted metrics path (`position.y.rmse`, `dp.max_offset_loading[0]`) of a
/// `metrics.json` value; `None` when the path is absent.
pub fn lookup<'a>(v: &'a serde_json::Value, path: &str) -> Option<&'a serde_json::Value> {
    let mut cur = v;
    for part in path.split('.') {
        let (name, indices) = match part.find('[') {
            Some(b) => (&part[..b], &part[b..]),
            None => (part, ""),
        };
        if !name.is_empty() {
            cur = cur.get(name)?;
        }
        let mut rest = indices;
        while let Some(r) = rest.strip_prefix('[') {
            let end = r.find(']')?;
            let i: usize = r[..end].parse().ok()?;
            cur = cur.get(i)?;
            rest = &r[end + 1..];
        }
        if !rest.is_empty() {
            return None;
        }
    }
    Some(cur)
}

pub use crate::sweep::leaves;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lookup_follows_keys_and_indices() {
        let v = serde_json::json!({"a": {"b": [1.5, 2.5]}, "c": true});
        assert_eq!(lookup(&v, "a.b[1]"), Some(&serde_json::json!(2.5)));
        assert_eq!(lookup(&v, "c"), Some(&serde_json::json!(true)));
        assert_eq!(lookup(&v, "a.b[2]"), None);
        assert_eq!(lookup(&v, "a.x"), None);
        let l = leaves(&v, &["c"]);
        assert_eq!(l.len(), 2);
        assert_eq!(l[1].0, "a.b[1]");
    }
}
