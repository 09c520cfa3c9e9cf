//! `dp estimators`: the joint observer, the plain passive observer and two EKFs on the same
//! inputs over every scenario of a folder (docs/estimators.md).

use crate::simulate::load;
use anyhow::{Context, Result, anyhow, bail};
use dp_sim::estimators::{ScenarioComparison, compare, markdown, sort_paper_order};
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct Args {
    /// Folder of the scenarios (every *.toml directly in it): a folder on disk, else a built-in
    /// folder (scenarios, feedforward).
    #[arg(long, default_value = "scenarios")]
    scenarios_dir: PathBuf,
    /// Output directory for estimators.md and estimators.json (created if missing).
    #[arg(long, default_value = "out/estimators")]
    out: PathBuf,
    #[command(flatten)]
    run: crate::common::RunArgs,
}

pub fn run(a: Args) -> Result<()> {
    dp_sim::run::check_duration("--duration", a.run.duration).map_err(|e| anyhow!(e))?;
    let files = dp_config::embedded::resolve_scenarios_dir(&a.scenarios_dir)?;
    let mut all: Vec<ScenarioComparison> = Vec::new();
    for f in &files {
        let (bundle, data) = load(f, None, a.run.data_dir.as_deref())?;
        let seed = a.run.seed.unwrap_or(bundle.scenario.seed);
        let duration = a.run.duration.unwrap_or(bundle.scenario.duration_s);
        let c = compare(&bundle, &data, seed, duration).map_err(|e| anyhow!("{}: {e}", f.display()))?;
        eprintln!(
            "{}: {}",
            c.scenario,
            c.estimators
                .iter()
                .map(|e| format!("{} {:.0} ns/step", e.name, e.ns_per_step))
                .collect::<Vec<_>>()
                .join(", ")
        );
        all.push(c);
    }
    sort_paper_order(&mut all);
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let mut md = String::from("# Estimators on the same inputs\n\n");
    md.push_str(&format!(
        "Scenarios of `{}`; each run's own seed and length unless overridden. Command: `dp estimators --scenarios-dir {}{}{}`.\n\n",
        a.scenarios_dir.display(),
        a.scenarios_dir.display(),
        a.run.seed.map_or(String::new(), |s| format!(" --seed {s}")),
        a.run.duration.map_or(String::new(), |d| format!(" --duration {d}")),
    ));
    md.push_str(&markdown(&all));
    dp_sim::run::write_atomic(&a.out.join("estimators.md"), &md).map_err(|e| anyhow!(e))?;
    let json = serde_json::to_string_pretty(&all)? + "\n";
    dp_sim::run::write_atomic(&a.out.join("estimators.json"), &json).map_err(|e| anyhow!(e))?;
    eprintln!("-> {}", a.out.join("estimators.md").display());
    let bad: Vec<&str> = all
        .iter()
        .filter(|c| !c.joint_matches_run)
        .map(|c| c.scenario.as_str())
        .collect();
    if !bad.is_empty() {
        bail!(
            "the joint observer did not reproduce the run's estimates in: {}",
            bad.join(", ")
        );
    }
    Ok(())
}
