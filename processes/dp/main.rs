//! `dp`: the crane-vessel DP simulator's command line.

mod bench;
mod capability;
mod capability_watch;
mod check;
mod common;
mod estimators;
mod fmu;
mod observe;
mod protocol;
mod remote;
mod run;
mod scenarios;
mod simulate;
mod split;
mod sweep;
mod tui;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "dp",
    version,
    about = "Heavy-lift crane vessel on DP: simulation and joint position / crane-force estimation",
    long_about = "Simulates the S-175 crane vessel moored to a platform by its crane wires, on dynamic \
positioning, and estimates its low-frequency position and the horizontal crane force from position \
and wire tension (Ye, Godjevac, Baldi, Hopman). Units: m, rad, m/s, rad/s, N, N m.\n\n\
Everything the main job needs is built in: the S-175 data (MSS toolbox, MIT licence), the seven \
scenarios, the vessel and the gain files. Vessel data: --data-dir DIR, else $DP_DATA_DIR, else the \
built-in data. Scenarios and gain files: a path on disk, else a built-in name (`dp scenarios` lists \
them; `dp scenarios --export DIR` writes them out to edit)."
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
    /// Run a scenario in the four-process iceoryx2 pipeline (plant, sensors, observer,
    /// controller) and write the same files as `simulate`, plus latency.json.
    Run(run::Args),
    /// Run the observer offline over recorded measurements (a CSV) and write its estimates.
    Observe(observe::Args),
    /// The tuning terminal: start a paced pipeline (or --attach to one) and watch the estimates,
    /// retune the observer gains live and read the latency histograms.
    Tui(tui::Args),
    /// Compare the joint observer, the plain passive observer and two EKFs on the same inputs
    /// over every scenario of a folder; writes estimators.md and estimators.json.
    Estimators(estimators::Args),
    /// Monte Carlo: N seeded runs of a scenario in parallel (optionally varying scenario keys),
    /// with mean, standard deviation and worst case of every metric; sweep.md, sweep.json, plot.
    /// `--shard I/N` runs one part of it; `dp sweep merge` joins the parts.
    Sweep(sweep::Args),
    /// DP capability of a lift: per direction the limiting wind speed, Level 1 static and by
    /// bisection of time-domain runs over seeds, intact and after each single failure;
    /// capability.json, capability.md, the polar. `--shard I/N` and `dp capability merge`.
    Capability(capability::Args),
    /// Pipeline latency per hop (observer step, each channel, end to end) next to a raw
    /// iceoryx2 ping-pong baseline in the same waiting mode; bench.md, bench.json, latency.png.
    /// With --throughput also simulated seconds per wall-clock second of simulate and run.
    Bench(bench::Args),
    /// List the built-in scenarios, vessel and gain files; --export writes them out as TOML,
    /// --export-data the S-175 data.
    Scenarios(scenarios::Args),
    /// The wire protocol for processes in other languages: services, type names, QoS and the
    /// byte layout of every payload (--json for programs).
    Protocol(protocol::Args),
    /// Pack the observer as an FMI 2.0 co-simulation FMU (shared library, modelDescription.xml,
    /// the gain file's values and the vessel's observer model as parameter defaults).
    Fmu(fmu::Args),
    /// Write a test CA, certificates, a user/password file and ready Zenoh configs for a split
    /// run (`dp run --roles … --zenoh-config FILE`) into DIR; prints which file each host uses.
    ZenohCerts(split::CertsArgs),
    /// Headless tests: run a suite's cases (scenario, seeds, gains, outside roles) and check
    /// expectations on their metrics.json figures and golden runs; JUnit, JSON and markdown
    /// reports. Exit 0 all passed, 1 a check failed, 2 bad input, 3 could not finish.
    Check(check::Args),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Check(a) => return check::main(a),
        Command::Simulate(a) => simulate::run(a),
        Command::Run(a) => run::run(a),
        Command::Observe(a) => observe::run(a),
        Command::Tui(a) => tui::run(a),
        Command::Estimators(a) => estimators::run(a),
        Command::Sweep(a) => sweep::run(a),
        Command::Capability(a) => capability::run(a),
        Command::Bench(a) => bench::run(a),
        Command::Scenarios(a) => scenarios::run(a),
        Command::Protocol(a) => protocol::run(a),
        Command::Fmu(a) => fmu::run(a),
        Command::ZenohCerts(a) => split::certs(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
