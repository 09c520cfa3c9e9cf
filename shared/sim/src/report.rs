//! Markdown reports. Being written by a helper; this minimal version lists the metrics.

use crate::run::{Metrics, RunInfo};
use std::path::{Path, PathBuf};

pub fn run_report(info: &RunInfo, m: &Metrics, _plots: &[PathBuf], _out: &Path) -> String {
    format!(
        "# {}\n\n```json\n{}\n```\n",
        info.scenario,
        serde_json::to_string_pretty(m).unwrap_or_default()
    )
}

pub fn combined_report(runs: &[(RunInfo, Metrics)]) -> String {
    runs.iter().map(|(i, _)| format!("- {}\n", i.scenario)).collect()
}
