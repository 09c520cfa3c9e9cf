//! Plots of a run (PNG and SVG). Being written by a helper; this minimal version draws nothing.

use crate::series::Series;
use std::path::{Path, PathBuf};

/// Writes the run's plots into `dir` and returns their paths.
pub fn write_run_plots(_s: &Series, _title: &str, _dir: &Path) -> Result<Vec<PathBuf>, String> {
    Ok(Vec::new())
}
