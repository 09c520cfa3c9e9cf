//! Options every scenario-running command shares (`simulate`, `run`, `estimators`, `sweep`), written
//! once and flattened into each command's arguments, and what their endings share.

use std::path::PathBuf;

/// Seed, length and vessel data of a run.
#[derive(clap::Args, Debug, Clone, Default)]
pub struct RunArgs {
    /// Seed of the random streams (default: the scenario's).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Simulated run length in seconds (default: the scenario's).
    #[arg(long)]
    pub duration: Option<f64>,
    /// S-175 data directory to use instead of the built-in data (default: $DP_DATA_DIR, else built in).
    #[arg(long)]
    pub data_dir: Option<PathBuf>,
}

/// The time-series files of a run (docs/logs.md).
#[derive(clap::Args, Debug, Clone, Default)]
pub struct OutputArgs {
    /// Time-series files: csv (timeseries.csv, the default), parquet (timeseries.parquet, or
    /// rolled segments with an index) or both.
    #[arg(long, value_name = "csv|parquet|both")]
    pub format: Option<dp_sim::columnar::Format>,
    /// Roll the Parquet log into segments (timeseries-0001.parquet, …, timeseries.index.json)
    /// by size (64MB, 1GiB) or simulated time (30min, 1h).
    #[arg(long, value_name = "SIZE|TIME")]
    pub roll: Option<dp_sim::columnar::Roll>,
}

impl OutputArgs {
    /// The output, with `default` the format when none is given.
    pub fn output(&self, default: dp_sim::columnar::Output) -> anyhow::Result<dp_sim::columnar::Output> {
        let o = dp_sim::columnar::Output {
            format: self.format.unwrap_or(default.format),
            roll: self.roll.or(default.roll),
        };
        o.check().map_err(|e| anyhow::anyhow!(e))?;
        Ok(o)
    }
}

/// Runs longer than this (s) get a note when their Parquet log is not rolled.
const UNROLLED_NOTE_S: f64 = 6.0 * 3600.0;

/// The note for a long run whose Parquet file is not rolled: its writer keeps each row
/// group's metadata (≈ 60 kB per 4096 rows) until the footer (docs/logs.md).
pub fn note_unrolled(o: &dp_sim::columnar::Output, duration: Option<f64>) {
    if o.format.parquet() && o.roll.is_none() && duration.is_some_and(|d| d > UNROLLED_NOTE_S) {
        eprintln!(
            "note: an unrolled Parquet file keeps its footer's metadata in memory until the run ends \
             (about 0.5 MB per simulated hour at 10 Hz); --roll 1h keeps it bounded"
        );
    }
}

/// `--plant NAME`: a radiation model by its vessel-file name.
pub fn parse_plant(s: &str) -> Result<dp_config::vessel::Hydrodynamics, String> {
    match s {
        "paper_eq1" | "fixed_added_mass" => Ok(dp_config::vessel::Hydrodynamics::PaperEq1),
        "fluid_memory" => Ok(dp_config::vessel::Hydrodynamics::FluidMemory),
        other => Err(format!("unknown plant `{other}`; valid: paper_eq1, fluid_memory")),
    }
}

/// The warning for iceoryx2 files a run left behind.
pub fn warn_leftovers(files: &[PathBuf]) {
    eprintln!(
        "warning: iceoryx2 files of the run remain: {}",
        files
            .iter()
            .map(|p| p.display().to_string())
            .collect::<Vec<_>>()
            .join(", ")
    );
}
