//! The split run's flags (`dp run --roles … --zenoh-listen/--zenoh-connect … --zenoh-config …`)
//! and `dp zenoh-certs DIR`: the pipeline on two hosts, each side's iceoryx2 domain joined to
//! the other's by an in-process dp-bridge over authenticated Zenoh (docs/architecture.md,
//! "Across machines").

use anyhow::{Context, Result, anyhow, bail};
use dp_bridge::{Bridge, BridgeConfig, certs};
use dp_msgs::Role;
use dp_pipeline::launcher::LaunchOptions;
use dp_pipeline::launcher::split::{Link, Plan, parse_roles};
use dp_transport::RunIpc;
use std::path::PathBuf;
use std::time::Duration;

/// The split run's part of `dp run`'s command line.
#[derive(clap::Args, Debug, Clone, Default)]
pub struct SplitArgs {
    /// Split run: the roles this host runs (comma-separated: plant, sensors, observer,
    /// controller); the other host runs the rest. The host with the plant records
    /// timeseries.csv and starts and stops the run. Needs --zenoh-config (its endpoints are used
    /// unless --zenoh-listen / --zenoh-connect replace them).
    #[arg(long, value_name = "ROLES")]
    pub roles: Option<String>,
    /// Split run: a Zenoh endpoint to listen on, e.g. quic/0.0.0.0:7447 (repeatable; replaces the
    /// config file's listening endpoints).
    #[arg(long, value_name = "ENDPOINT", requires = "roles")]
    pub zenoh_listen: Vec<String>,
    /// Split run: the other host's Zenoh endpoint, e.g. quic/vessel-a:7447 (repeatable; replaces
    /// the config file's connecting endpoints).
    #[arg(long, value_name = "ENDPOINT", requires = "roles")]
    pub zenoh_connect: Vec<String>,
    /// Split run: the Zenoh config file (Zenoh's JSON5 format) with the authentication, mutual
    /// TLS and/or user/password (`dp zenoh-certs DIR` writes a test set).
    #[arg(long, value_name = "FILE", requires = "roles")]
    pub zenoh_config: Option<PathBuf>,
    /// Split run: the run's name on Zenoh (key expressions dp/<NAME>/<service>), the same on
    /// both hosts (default: --name). Two sides on one machine need two --name (two iceoryx2
    /// domains) and one --zenoh-run.
    #[arg(long, value_name = "NAME", requires = "roles")]
    pub zenoh_run: Option<String>,
    /// Split run: how long to wait for the other host (s).
    #[arg(long, default_value_t = 30.0, requires = "roles")]
    pub zenoh_timeout_s: f64,
    /// Split run: Zenoh's link lease (ms); a cut link is noticed after this long.
    #[arg(long, default_value_t = 800, requires = "roles")]
    pub zenoh_lease_ms: u64,
}

/// A split run's side, checked.
pub struct Side {
    pub plan: Plan,
    zenoh_run: String,
    config: PathBuf,
    listen: Vec<String>,
    connect: Vec<String>,
    timeout: Duration,
    lease: Duration,
}

impl SplitArgs {
    /// The side this host runs, if `--roles` was given.
    pub fn side(&self, name: Option<&str>) -> Result<Option<Side>> {
        let Some(roles) = &self.roles else { return Ok(None) };
        let plan = Plan::of(&parse_roles(roles)?)?;
        let config = self.zenoh_config.clone().ok_or_else(|| {
            anyhow!(
                "--roles needs --zenoh-config FILE: the link must be authenticated (`dp zenoh-certs DIR` writes a test set)"
            )
        })?;
        let zenoh_run = self
            .zenoh_run
            .clone()
            .or_else(|| name.map(str::to_string))
            .ok_or_else(|| {
                anyhow!("--roles needs the run's name, the same on both hosts: --name NAME (or --zenoh-run NAME)")
            })?;
        dp_bridge::keys::check_run_name(&zenoh_run).context("--zenoh-run")?;
        if !(self.zenoh_timeout_s > 0.0 && self.zenoh_timeout_s.is_finite()) {
            bail!(
                "--zenoh-timeout-s must be a positive number of seconds (got {})",
                self.zenoh_timeout_s
            );
        }
        if self.zenoh_lease_ms < 100 {
            bail!(
                "--zenoh-lease-ms {} is below 100 ms: keep-alives could not keep up",
                self.zenoh_lease_ms
            );
        }
        Ok(Some(Side {
            plan,
            zenoh_run,
            config,
            listen: self.zenoh_listen.clone(),
            connect: self.zenoh_connect.clone(),
            timeout: Duration::from_secs_f64(self.zenoh_timeout_s),
            lease: Duration::from_millis(self.zenoh_lease_ms),
        }))
    }
}

impl Side {
    /// Starts this side's bridge in `ipc` (whose services exist): the plan's channels both ways.
    pub fn start_link(&self, ipc: &RunIpc, plan: &Plan) -> Result<Box<dyn Link>> {
        let mut c = BridgeConfig::new(&self.zenoh_run, ipc.clone(), &self.config)?;
        // The flags replace the file's endpoints of their kind (`dp zenoh-certs` writes some).
        for (key, flag, v) in [
            ("listen/endpoints", "--zenoh-listen", &self.listen),
            ("connect/endpoints", "--zenoh-connect", &self.connect),
        ] {
            if !v.is_empty() {
                c.zenoh
                    .insert_json5(key, &serde_json::to_string(v)?)
                    .map_err(|e| anyhow!("{flag} {v:?}: {e}"))?;
            }
        }
        if self.listen.is_empty() && self.connect.is_empty() {
            c.zenoh_source = format!("{} (its own endpoints)", c.zenoh_source);
        }
        c.to_zenoh = plan.to_link.clone();
        c.from_zenoh = plan.from_link.clone();
        c.peers = 1;
        c.connect_timeout = self.timeout;
        c.lease = self.lease;
        let roles: Vec<&str> = plan.local.iter().map(|r| dp_pipeline::launcher::role_key(*r)).collect();
        c.label = format!("{} ({})", c.label, roles.join(","));
        let b = Bridge::start(c).context("starting the split run's bridge")?;
        let h = b.health();
        eprintln!(
            "dp run: split run {:?}: this host runs {}; linked ({}) to {}",
            self.zenoh_run,
            roles.join(", "),
            b.endpoints().auth,
            h.peers
                .iter()
                .map(|p| format!("{} ({})", p.label, p.zid))
                .collect::<Vec<_>>()
                .join(", ")
        );
        Ok(Box::new(ZenohLink(b)))
    }
}

/// The dp-bridge as the launcher's link.
struct ZenohLink(Bridge);

impl Link for ZenohLink {
    fn fault(&self) -> Option<String> {
        self.0.wait_fault(Duration::ZERO).map(|f| f.message)
    }

    fn wait_gone(&self, timeout: Duration) -> bool {
        self.0.wait_fault(timeout).is_some()
    }

    fn summary(&self) -> serde_json::Value {
        let h = self.0.health();
        let counts = |v: &[(dp_msgs::Channel, u64)]| {
            v.iter()
                .map(|(c, n)| (c.name().to_string(), serde_json::json!(n)))
                .collect::<serde_json::Map<_, _>>()
        };
        serde_json::json!({
            "zid": h.zid,
            "auth": self.0.endpoints().auth,
            "peers": h.peers.iter().map(|p| format!("{} ({})", p.label, p.zid)).collect::<Vec<_>>(),
            "to_zenoh": counts(&h.to_zenoh),
            "from_zenoh": counts(&h.from_zenoh),
            "monitoring_dropped": h.dropped,
            "lossless_undelivered": h.undelivered,
            "fault": h.fault.map(|f| f.message),
        })
    }
}

/// `dp zenoh-certs DIR`.
#[derive(clap::Args)]
pub struct CertsArgs {
    /// Where to write the set (created if missing).
    dir: PathBuf,
    /// A DNS name or IP address of the listening host for its certificate (repeatable; default
    /// localhost, 127.0.0.1, ::1).
    #[arg(long = "san")]
    names: Vec<String>,
    /// The listening host's address (HOST:PORT), written into the connecting host's configs.
    #[arg(long, default_value = "127.0.0.1:7447")]
    address: String,
}

pub fn certs(a: CertsArgs) -> Result<()> {
    let names = if a.names.is_empty() {
        certs::default_names()
    } else {
        a.names
    };
    let set = certs::write(&a.dir, &names, &a.address)?;
    println!(
        "wrote a test CA, server and client certificates and the user {user} to {dir}\n\
         (test use only: see docs/architecture.md, \"Security set-up\", for real certificates)\n\n\
         host with the plant (listens on quic/, UDP: mutual TLS + user/password):\n  \
         dp run SCENARIO --name NAME --roles plant,sensors --zenoh-config {listen}\n\
         other host (connects):\n  \
         dp run SCENARIO --name NAME --roles observer,controller --zenoh-config {connect}\n\n\
         over plain tcp/ with user/password only (trusted link): {listen_tcp} and {connect_tcp}\n\
         (the configs listen on and connect to {addr}, UDP for quic/ and TCP for tcp/; \
         --zenoh-listen / --zenoh-connect replace that)\n\
         the server certificate names {names} (a connecting host checks the name it connects to)",
        user = certs::USER,
        dir = set.dir.display(),
        listen = set.listen.display(),
        connect = set.connect.display(),
        listen_tcp = set.listen_tcp.display(),
        connect_tcp = set.connect_tcp.display(),
        addr = a.address,
        names = set.names.join(", "),
    );
    Ok(())
}

/// Which of the roles a side runs, for messages.
fn role_list(roles: &[Role]) -> String {
    roles
        .iter()
        .map(|r| dp_pipeline::launcher::role_key(*r))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The side without the plant: its roles, until the leading host stops the run.
pub fn follow(opts: &LaunchOptions, side: &Side) -> Result<()> {
    let o = dp_pipeline::launcher::split::follow(opts, &side.plan, &mut |ipc, plan| side.start_link(ipc, plan))?;
    let last = o.last_tick.map_or("none".to_string(), |t| t.to_string());
    eprintln!(
        "dp run: split run {:?}, this host's side ({}): last tick {last} of {}, run {:?} -> {}",
        side.zenoh_run,
        role_list(&side.plan.local),
        o.ticks,
        o.run_name,
        opts.out.join("split.json").display()
    );
    if !o.leftovers.is_empty() {
        crate::common::warn_leftovers(&o.leftovers);
    }
    match o.error {
        Some(e) => bail!("{e}"),
        None if o.last_tick.is_none_or(|t| t + 1 < o.ticks) => bail!(
            "the leading host stopped the run after tick {last} of {} (its dp run names the reason)",
            o.ticks
        ),
        None => Ok(()),
    }
}
