//! What the four pipeline processes share: their command line (given by `dp run`: the stage's
//! transport options and the scenario), the loading of their part of the loop, and the `main`
//! that joins the run, runs the role on the stage driver and reports a failure.

use anyhow::{Context, Result, anyhow};
use dp_config::ScenarioBundle;
use dp_config::data::DataDir;
use dp_model::plant::VesselData;
use dp_model::stages::Design;
use dp_msgs::{LatencySource, ProcessState, Role};
use dp_transport::RunIpc;
use dp_transport::stage::{Common, Monitor, StageArgs};
use std::path::PathBuf;
use std::process::ExitCode;

/// The command line of a pipeline process (set by `dp run`; not meant for people).
#[derive(clap::Parser, Debug, Clone)]
#[command(about = "A process of the dp pipeline; started by `dp run`, which passes these options")]
pub struct ChildArgs {
    #[command(flatten)]
    pub stage: StageArgs,
    /// Scenario file.
    #[arg(long)]
    pub scenario: PathBuf,
    /// Seed of the random streams.
    #[arg(long)]
    pub seed: u64,
    /// S-175 data directory.
    #[arg(long)]
    pub data_dir: Option<PathBuf>,
    /// Observer gain file instead of the scenario's.
    #[arg(long)]
    pub gains: Option<PathBuf>,
}

impl ChildArgs {
    /// The scenario with its vessel and gains.
    pub fn bundle(&self) -> Result<ScenarioBundle> {
        ScenarioBundle::load_with_gains(&self.scenario, self.gains.as_deref()).map_err(|e| anyhow!("{e}"))
    }

    /// The vessel data of a bundle.
    pub fn data(&self, bundle: &ScenarioBundle) -> Result<VesselData> {
        let dir = DataDir::resolve(self.data_dir.as_deref()).map_err(|e| anyhow!("{e}"))?;
        VesselData::load(&dir, &bundle.vessel).map_err(|e| anyhow!("{e}"))
    }

    /// The design figures the observer and the controller start from (the same as `dp simulate`'s).
    pub fn design(&self, bundle: &ScenarioBundle) -> Result<Design> {
        Design::new(bundle, &self.data(bundle)?, self.seed).map_err(|e| anyhow!("{e}"))
    }
}

/// One pipeline process: its part of the loop, built from the command line before it joins the
/// run, and its run on the stage driver.
pub trait Process: Sized {
    const ROLE: Role;
    /// The latency sources it reports.
    const SOURCES: &'static [LatencySource];
    fn build(args: &ChildArgs) -> Result<Self>;
    fn run(self, c: &Common, mon: &mut Monitor, args: &StageArgs) -> Result<()>;
}

/// The `main` of a pipeline process: parse the options, build the role's part, join the run,
/// run the role, report a failure on the status channel and stderr (naming the process), and
/// exit non-zero on error.
pub fn main<P: Process>() -> ExitCode {
    use clap::Parser;
    let role = P::ROLE;
    let args = ChildArgs::parse();
    let started = (|| -> Result<(P, Common, Monitor)> {
        dp_transport::sys::trace(role.name(), "start");
        let part = P::build(&args)?;
        dp_transport::sys::trace(role.name(), "part built");
        let ipc = RunIpc::from_parts(&args.stage.ipc_prefix, &args.stage.ipc_root)?;
        let common = Common::join(role, &ipc)?;
        let mon = Monitor::new(role, P::SOURCES);
        mon.status(&common, ProcessState::Starting, "ports created")?;
        dp_transport::sys::trace(role.name(), "common ports created");
        Ok((part, common, mon))
    })()
    .with_context(|| format!("{} start-up", role.name()));
    let (part, common, mut mon) = match started {
        Ok(s) => s,
        Err(e) => {
            eprintln!("{}: error: {e:#}", role.name());
            return ExitCode::FAILURE;
        }
    };
    match part.run(&common, &mut mon, &args.stage) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            let msg = format!("{e:#}");
            let _ = mon.report(&common, ProcessState::Failed, &msg);
            eprintln!("{}: error at tick {}: {msg}", role.name(), mon.tick);
            ExitCode::FAILURE
        }
    }
}
