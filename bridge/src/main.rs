//! `dp-bridge`: joins one run's iceoryx2 domain on this host to Zenoh (docs/bridge.md,
//! "What it does").

use anyhow::{Context, Result, anyhow};
use clap::{Parser, Subcommand};
use dp_bridge::bench::{self, BenchOptions};
use dp_bridge::{Bridge, BridgeConfig, certs, keys};
use dp_transport::RunIpc;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

#[derive(Parser)]
#[command(
    name = "dp-bridge",
    version,
    about = "Carries a dp run's iceoryx2 channels across machines over Zenoh (authenticated)"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Bridge a run: subscribe to its channels here and publish them on Zenoh, and/or the reverse.
    /// Runs until SIGINT/SIGTERM (exit 0) or a fault (a peer bridge lost, a layout mismatch:
    /// exit 2).
    Run(RunArgs),
    /// Write a test CA, server and client certificates, a user/password file and ready Zenoh
    /// config files (listen.json5, connect.json5, and their tcp/ variants) into DIR.
    Certs(CertsArgs),
    /// Latency of a bridged hop against a raw Zenoh ping-pong of the same payloads on the same
    /// link (two iceoryx2 domains and two bridges on this machine, loopback).
    Bench(BenchArgs),
}

#[derive(clap::Args)]
struct RunArgs {
    /// The run's name: the Zenoh keys are dp/NAME/<service>, and without --ipc-prefix/--ipc-root
    /// the iceoryx2 domain is the run NAME's on this host.
    #[arg(long)]
    name: String,
    /// The iceoryx2 prefix of the run's domain on this host (with --ipc-root).
    #[arg(long, requires = "ipc_root")]
    ipc_prefix: Option<String>,
    /// The iceoryx2 root directory of the run's domain on this host (with --ipc-prefix).
    #[arg(long, requires = "ipc_prefix")]
    ipc_root: Option<PathBuf>,
    /// Zenoh config file (Zenoh's JSON5 format) with the authentication: mutual TLS and/or
    /// user/password (`dp-bridge certs DIR` writes examples).
    #[arg(long)]
    zenoh_config: PathBuf,
    /// An endpoint to listen on besides the file's (quic/0.0.0.0:7447); repeatable.
    #[arg(long)]
    listen: Vec<String>,
    /// An endpoint to connect to besides the file's (quic/HOST:7447); repeatable.
    #[arg(long)]
    connect: Vec<String>,
    /// Channels to carry from iceoryx2 here to Zenoh: truth, measurement, estimate, command,
    /// gains, gain-ack, latency, status, control, telemetry (comma-separated, or `all`).
    #[arg(long, default_value = "")]
    to_zenoh: String,
    /// Channels to carry from Zenoh into iceoryx2 here (same names).
    #[arg(long, default_value = "")]
    from_zenoh: String,
    /// Peer bridges to wait for and check before forwarding (0: serve peers that come and go,
    /// e.g. remote TUIs; a peer leaving is then no fault).
    #[arg(long, default_value_t = 1)]
    peers: usize,
    /// Longest wait for the connection and the peers (s).
    #[arg(long, default_value_t = 10.0)]
    connect_timeout_s: f64,
    /// Zenoh's link lease (ms): a cut link is noticed after this long.
    #[arg(long, default_value_t = 800)]
    lease_ms: u64,
    /// This host's name in the peers' messages (default: the host name).
    #[arg(long)]
    label: Option<String>,
}

#[derive(clap::Args)]
struct CertsArgs {
    /// Where to write the set (created if missing).
    dir: PathBuf,
    /// A DNS name or IP address of the listening host for its certificate (repeatable; default
    /// localhost, 127.0.0.1, ::1).
    #[arg(long = "san")]
    names: Vec<String>,
    /// The listening endpoint written into the config files.
    #[arg(long, default_value = "127.0.0.1:7447")]
    address: String,
}

#[derive(clap::Args)]
struct BenchArgs {
    /// Timed round trips.
    #[arg(long, default_value_t = 5000)]
    samples: usize,
    /// Untimed round trips first.
    #[arg(long, default_value_t = 500)]
    warmup: usize,
    /// Over quic/ with mutual TLS (default tcp/ with user/password).
    #[arg(long)]
    tls: bool,
    /// Zenoh → iceoryx2 through a queue and the bridge's own thread (the earlier design)
    /// instead of from Zenoh's callback.
    #[arg(long)]
    queued: bool,
    /// Also write the figures as JSON here.
    #[arg(long)]
    json: Option<PathBuf>,
}

fn run(a: RunArgs) -> Result<ExitCode> {
    // Before any thread exists: SIGINT/SIGTERM only through this descriptor.
    let signals =
        dp_transport::sys::SignalFd::new(&[libc::SIGINT, libc::SIGTERM]).context("blocking SIGINT/SIGTERM")?;
    let ipc = match (&a.ipc_prefix, &a.ipc_root) {
        (Some(p), Some(r)) => RunIpc::from_parts(p, r)?,
        _ => RunIpc::for_run(&a.name)?,
    };
    let mut c = BridgeConfig::new(&a.name, ipc, &a.zenoh_config)?;
    c.listen = a.listen;
    c.connect = a.connect;
    c.to_zenoh = keys::parse_channels(&a.to_zenoh).context("--to-zenoh")?;
    c.from_zenoh = keys::parse_channels(&a.from_zenoh).context("--from-zenoh")?;
    c.peers = a.peers;
    if !(a.connect_timeout_s > 0.0 && a.connect_timeout_s.is_finite()) {
        return Err(anyhow!("--connect-timeout-s must be a positive number of seconds"));
    }
    c.connect_timeout = Duration::from_secs_f64(a.connect_timeout_s);
    if a.lease_ms < 100 {
        return Err(anyhow!(
            "--lease-ms {} is below 100 ms: keep-alives could not keep up",
            a.lease_ms
        ));
    }
    c.lease = Duration::from_millis(a.lease_ms);
    if let Some(l) = a.label {
        c.label = l;
    }
    let bridge = Bridge::start(c)?;
    let h = bridge.health();
    eprintln!(
        "dp-bridge: run {} bridged (zid {}; {}): to Zenoh {:?}, from Zenoh {:?}; peers {:?}",
        a.name,
        h.zid,
        bridge.endpoints().auth,
        h.to_zenoh.iter().map(|c| c.0.name()).collect::<Vec<_>>(),
        h.from_zenoh.iter().map(|c| c.0.name()).collect::<Vec<_>>(),
        h.peers
            .iter()
            .map(|p| format!("{} ({})", p.label, p.zid))
            .collect::<Vec<_>>()
    );
    loop {
        if let Some(f) = bridge.wait_fault(Duration::from_millis(50)) {
            eprintln!("dp-bridge: run {}: {f}", a.name);
            return Ok(ExitCode::from(2));
        }
        if !signals.drain().is_empty() {
            let h = bridge.health();
            eprintln!(
                "dp-bridge: run {}: stopping; forwarded to Zenoh {:?}, from Zenoh {:?}, {} monitoring samples dropped",
                a.name,
                h.to_zenoh
                    .iter()
                    .map(|(c, n)| format!("{} {n}", c.name()))
                    .collect::<Vec<_>>(),
                h.from_zenoh
                    .iter()
                    .map(|(c, n)| format!("{} {n}", c.name()))
                    .collect::<Vec<_>>(),
                h.dropped
            );
            bridge.stop();
            return Ok(ExitCode::SUCCESS);
        }
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let r = match cli.command {
        Command::Run(a) => run(a),
        Command::Certs(a) => {
            let names = if a.names.is_empty() {
                certs::default_names()
            } else {
                a.names
            };
            certs::write(&a.dir, &names, &a.address).map(|set| {
                println!(
                    "wrote the test CA, server and client certificates and user {} to {}\n  \
                     listening host:  dp-bridge run --zenoh-config {} ...\n  \
                     connecting host: dp-bridge run --zenoh-config {} ...\n  \
                     (plain tcp/ with user/password only: {}, {})\n  \
                     the server certificate names {}",
                    certs::USER,
                    set.dir.display(),
                    set.listen.display(),
                    set.connect.display(),
                    set.listen_tcp.display(),
                    set.connect_tcp.display(),
                    set.names.join(", ")
                );
                ExitCode::SUCCESS
            })
        }
        Command::Bench(a) => {
            let opts = BenchOptions {
                samples: a.samples,
                warmup: a.warmup,
                tls: a.tls,
                direct: !a.queued,
            };
            bench::run(&opts).and_then(|r| {
                print!("{}", r.markdown());
                if let Some(p) = a.json {
                    std::fs::write(&p, serde_json::to_string_pretty(&r)?)
                        .with_context(|| format!("writing {}", p.display()))?;
                }
                Ok(ExitCode::SUCCESS)
            })
        }
    };
    match r {
        Ok(c) => c,
        Err(e) => {
            eprintln!("dp-bridge: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
