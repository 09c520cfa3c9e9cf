//! The files of a sweep: per scenario `sweep.{md,json,png,svg}` and `runs/seed_<S>/metrics.json`,
//! with several scenarios `summary.{md,json,png,svg}`, and `timing.json`.

use super::{Merged, SweepError, SweepResult, markdown, sort_paper_order, summary_markdown, write_spread_plot};
use std::path::{Path, PathBuf};

/// Writes a sweep's files into `dir`: `sweep.md`, `sweep.json`, `runs/seed_<S>/metrics.json`
/// and (with `plots`) `sweep.png`/`.svg`. All deterministic.
pub fn write_outputs(s: &SweepResult, dir: &Path, plots: bool) -> Result<Vec<PathBuf>, SweepError> {
    std::fs::create_dir_all(dir).map_err(|e| SweepError::Input(format!("{}: {e}", dir.display())))?;
    let mut written = Vec::new();
    for run in &s.runs {
        let d = dir.join("runs").join(format!("seed_{}", run.seed));
        std::fs::create_dir_all(&d).map_err(|e| SweepError::Input(format!("{}: {e}", d.display())))?;
        let text = serde_json::to_string_pretty(&run.metrics).map_err(|e| SweepError::Input(e.to_string()))? + "\n";
        crate::run::write_atomic(&d.join("metrics.json"), &text)?;
        written.push(d.join("metrics.json"));
    }
    let plot = if plots {
        written.extend(write_spread_plot(
            &[s],
            &format!("{}: spread over {} seeds", s.scenario, s.seeds.len()),
            dir,
            "sweep",
        )?);
        Some("sweep.png")
    } else {
        None
    };
    crate::run::write_atomic(&dir.join("sweep.md"), &markdown(s, plot))?;
    let json = serde_json::to_string_pretty(s).map_err(|e| SweepError::Input(e.to_string()))? + "\n";
    crate::run::write_atomic(&dir.join("sweep.json"), &json)?;
    written.extend([dir.join("sweep.md"), dir.join("sweep.json")]);
    Ok(written)
}

/// Writes a whole (or merged) sweep into `out`: with one scenario its files (above) in `out`;
/// with several, each scenario's in `out/<file stem>/` and `summary.{md,json,png,svg}` in
/// `out`; and `timing.json`, the only file that is not deterministic. Returns the files written.
pub fn write_sweep(m: &Merged, out: &Path, plots: bool) -> Result<Vec<PathBuf>, SweepError> {
    std::fs::create_dir_all(out).map_err(|e| SweepError::Input(format!("{}: {e}", out.display())))?;
    let mut written = Vec::new();
    let several = m.results.len() > 1;
    for s in &m.results {
        let dir = if several {
            out.join(
                Path::new(&s.scenario_file)
                    .file_stem()
                    .map(|s| s.to_string_lossy().to_string())
                    .unwrap_or_default(),
            )
        } else {
            out.to_path_buf()
        };
        written.extend(write_outputs(s, &dir, plots)?);
    }
    if several {
        let mut sorted = m.results.clone();
        sort_paper_order(&mut sorted);
        let refs: Vec<&SweepResult> = sorted.iter().collect();
        let plot = if plots {
            written.extend(write_spread_plot(&refs, "Spread over the seeds", out, "summary")?);
            Some("summary.png")
        } else {
            None
        };
        let mut md = summary_markdown(&refs, plot);
        md.push_str(&format!("Command: `{}`\n", m.identity.command));
        crate::run::write_atomic(&out.join("summary.md"), &md)?;
        let json = serde_json::to_string_pretty(&sorted).map_err(|e| SweepError::Input(e.to_string()))? + "\n";
        crate::run::write_atomic(&out.join("summary.json"), &json)?;
        written.extend([out.join("summary.md"), out.join("summary.json")]);
    }
    let json = serde_json::to_string_pretty(&m.timing).map_err(|e| SweepError::Input(e.to_string()))? + "\n";
    crate::run::write_atomic(&out.join("timing.json"), &json)?;
    written.push(out.join("timing.json"));
    Ok(written)
}
