//! dp-lab: the experiments behind the figures of docs/benchmarks.md that explain a figure of
//! `dp bench` rather than measure the product: the floor under `dp run`'s throughput (a ring of
//! four processes passing a token through futex words or `sched_yield` pollers), ping-pongs
//! with what a pipeline hop also has (idle pollers, a step's memory traffic), the plant and
//! observer step replayed warm, the cold ping-pong under a paced tick, and the launcher at a
//! higher nice value. Each study writes `<study>.md` and `<study>.json` into `--out`.

mod acc;
mod cold;
mod diag;
mod floor;
mod nice;
mod pingpong;
mod ring;
mod steps;

use anyhow::{Result, anyhow, bail};
use clap::{Parser, Subcommand};
use dp_pipeline::Waiting;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "dp-lab",
    about = "The experiments behind docs/benchmarks.md (not part of the product)"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// The floor under dp run / dp simulate: dp simulate's wall time plus four hand-overs a tick,
    /// each the iceoryx2 ping-pong baseline's or a ring of four processes' (floor.md, floor.json).
    Floor(floor::Args),
    /// Ping-pongs with what a pipeline hop also has: idle pollers, a step's memory traffic
    /// on each side, beside the plain baseline (pingpong.md, pingpong.json).
    Pingpong(diag::Args),
    /// The plant step and the observer step of a scenario, warm, against their targets
    /// (steps.md, steps.json).
    Steps(steps::Args),
    /// The floor under a paced tick: an iceoryx2 ping-pong that sleeps a tick before each send,
    /// unpinned, on one CPU and polling (cold.md, cold.json).
    Cold(cold::Args),
    /// A lockstep pipeline run with the launcher (the recorder) at a higher nice value while it
    /// supervises: each hop's p50 / p99 (nice.md, nice.json).
    Nice(nice::Args),
    /// A process of the ring (started by `dp-lab floor`).
    #[command(hide = true)]
    RingPeer(ring::RingPeerArgs),
    /// The echo or an idle poller of the ping-pong (started by the ping-pong studies).
    #[command(hide = true)]
    Peer(pingpong::PeerArgs),
}

/// How the processes of a study wait and where they run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum BenchMode {
    /// Block until the input's event arrives (`dp run`'s default).
    Blocking,
    /// Busy-poll (with sched_yield), or spin-then-block with --spin-us.
    Spin,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Pin {
    On,
    Off,
}

/// The transport options shared by the ping-pong studies, as `dp bench` has them.
#[derive(clap::Args, Clone)]
pub struct Transport {
    /// blocking: WaitSet wake-ups (pinned to one CPU with --pin on); spin: busy-polling (unpinned).
    #[arg(long, value_enum, default_value = "blocking")]
    pub mode: BenchMode,
    /// Blocking mode: put every process on one CPU (as `dp run --pin on`).
    #[arg(long, value_enum, default_value = "on")]
    pub pin: Pin,
    /// Spin mode: poll for this many µs and then block instead of polling without a budget.
    #[arg(long)]
    pub spin_us: Option<u64>,
    /// Measured round trips per ping-pong (and rounds of the ring).
    #[arg(long, default_value_t = 20_000)]
    pub round_trips: u64,
    /// Run name: iceoryx2 prefixes dp_<NAME>-… (at most 15 characters). Default: lab<PID>.
    #[arg(long)]
    pub name: Option<String>,
}

/// Longest `--name` (the ping-pongs append `-pp-truth`; longer prefixes make the listeners'
/// socket paths too long for iceoryx2).
const MAX_NAME: usize = 15;

impl Transport {
    /// The waiting mode and spin budget (µs).
    pub fn waiting(&self) -> (Waiting, u64) {
        match (self.mode, self.spin_us) {
            (BenchMode::Blocking, _) => (Waiting::Block, 0),
            (BenchMode::Spin, None) => (Waiting::Spin, 0),
            (BenchMode::Spin, Some(n)) => (Waiting::SpinThenBlock, n),
        }
    }

    /// The CPU every process goes on: the last allowed one when pinned and blocking.
    pub fn cpu(&self) -> Option<usize> {
        (self.pin == Pin::On && self.waiting().0 == Waiting::Block)
            .then(|| dp_transport::sys::allowed_cpus().last().copied())
            .flatten()
    }

    /// The checked run name.
    pub fn name(&self) -> Result<String> {
        if self.round_trips < 2 {
            bail!("--round-trips must be at least 2");
        }
        match &self.name {
            Some(n) if n.len() > MAX_NAME => bail!("--name may have at most {MAX_NAME} characters"),
            Some(n) => {
                dp_transport::RunIpc::for_run(n)?;
                Ok(n.clone())
            }
            None => Ok(format!("lab{}", std::process::id())),
        }
    }
}

/// ns → µs.
pub fn us(ns: u64) -> f64 {
    ns as f64 / 1e3
}

/// Writes `<out>/<stem>.md` and `<out>/<stem>.json`.
pub fn write_study(out: &Path, stem: &str, md: &str, json: &serde_json::Value) -> Result<()> {
    std::fs::create_dir_all(out).map_err(|e| anyhow!("creating {}: {e}", out.display()))?;
    dp_sim::run::write_atomic(&out.join(format!("{stem}.md")), md).map_err(|e| anyhow!(e))?;
    dp_sim::run::write_atomic(
        &out.join(format!("{stem}.json")),
        &(serde_json::to_string_pretty(json)? + "\n"),
    )
    .map_err(|e| anyhow!(e))?;
    eprintln!("dp-lab: -> {}", out.join(format!("{stem}.md")).display());
    Ok(())
}

/// The scenario of a study, resolved as `dp` resolves it.
pub fn scenario(path: &Path) -> Result<PathBuf> {
    Ok(dp_config::embedded::resolve_scenario(Some(path))?)
}

fn main() -> ExitCode {
    let r = match Cli::parse().command {
        Command::Floor(a) => floor::run(&a),
        Command::Pingpong(a) => diag::run(&a),
        Command::Steps(a) => steps::run(&a),
        Command::Cold(a) => cold::run(&a),
        Command::Nice(a) => nice::run(&a),
        Command::RingPeer(a) => ring::pass_on(&a),
        Command::Peer(a) => pingpong::peer_main(&a),
    };
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("dp-lab: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
