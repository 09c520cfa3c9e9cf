//! `dp scenarios`: the scenarios, vessel and gain files built into `dp`, and writing them out
//! as editable TOML (with `--export`) or the vessel data (with `--export-data`).

use anyhow::{Result, bail};
use dp_config::embedded::{self, CONFIG_FILES};
use std::path::PathBuf;

#[derive(clap::Args)]
#[command(after_help = "Examples:\n  dp scenarios\n  dp scenarios --export my-config   \
# then edit my-config/scenarios/sea_state_2.toml\n  dp simulate my-config/scenarios/sea_state_2.toml --out out/mine\n  \
dp scenarios --export-data my-data      # then dp simulate --data-dir my-data ...")]
pub struct Args {
    /// Write the built-in configuration tree (scenarios/, vessels/, gains/) into DIR, with the
    /// relative references between the files intact.
    #[arg(long, value_name = "DIR")]
    export: Option<PathBuf>,
    /// Write the built-in S-175 data files and their licence (LICENSE-MSS) into DIR, to edit and
    /// pass with --data-dir.
    #[arg(long, value_name = "DIR")]
    export_data: Option<PathBuf>,
    /// Replace files that exist already.
    #[arg(long)]
    force: bool,
}

/// The `description` of a built-in scenario (or its `name`).
fn description(text: &str) -> String {
    let v: toml::Table = toml::from_str(text).unwrap_or_default();
    v.get("description")
        .or_else(|| v.get("name"))
        .and_then(|d| d.as_str())
        .unwrap_or("")
        .to_string()
}

pub fn run(a: Args) -> Result<()> {
    if a.export.is_none() && a.export_data.is_none() {
        if a.force {
            bail!("--force goes with --export or --export-data");
        }
        let width = embedded::builtin_names("scenarios")
            .iter()
            .map(|n| n.len())
            .max()
            .unwrap_or(0);
        println!(
            "Built-in scenarios (dp simulate NAME; default {}):",
            embedded::DEFAULT_SCENARIO
        );
        for f in CONFIG_FILES.iter().filter(|f| f.path.starts_with("scenarios/")) {
            let name = f.path.trim_start_matches("scenarios/").trim_end_matches(".toml");
            println!("  {name:<width$}  {}", description(f.text));
        }
        println!("Vessel: {}", embedded::builtin_names("vessels").join(", "));
        println!(
            "Gain files (--gains NAME): {}",
            embedded::builtin_names("gains").join(", ")
        );
        println!(
            "Data: {} (MSS toolbox, MIT licence), overridden by --data-dir or ${}",
            embedded::DATA_FILES
                .iter()
                .map(|f| f.path)
                .collect::<Vec<_>>()
                .join(", "),
            dp_config::data::DATA_DIR_ENV
        );
        return Ok(());
    }
    if let Some(dir) = &a.export {
        let written = embedded::export_config(dir, a.force)?;
        eprintln!("wrote {} files into {}", written.len(), dir.display());
    }
    if let Some(dir) = &a.export_data {
        let written = embedded::export_data(dir, a.force)?;
        eprintln!(
            "wrote {} files into {} (with the MSS licence)",
            written.len(),
            dir.display()
        );
    }
    Ok(())
}
