//! `dp`: the crane-vessel DP simulator's command line.

mod observe;
mod simulate;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "dp",
    version,
    about = "Heavy-lift crane vessel on DP: simulation and joint position / crane-force estimation",
    long_about = "Simulates the S-175 crane vessel moored to a platform by its crane wires, on dynamic \
positioning, and estimates its low-frequency position and the horizontal crane force from position \
and wire tension (Ye, Godjevac, Baldi, Hopman). Units: m, rad, m/s, rad/s, N, N m."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a scenario in one process (the reference runner) and write timeseries.csv,
    /// metrics.json, report.md and plots/.
    Simulate(simulate::Args),
    /// Run the observer offline over recorded measurements (a CSV) and write its estimates.
    Observe(observe::Args),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Simulate(a) => simulate::run(a),
        Command::Observe(a) => observe::run(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
