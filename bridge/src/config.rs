//! What one bridge does ([`BridgeConfig`]) and the Zenoh session it opens with.

use crate::auth;
use anyhow::{Result, anyhow};
use dp_msgs::Channel;
use dp_transport::RunIpc;
use std::path::Path;
use std::time::Duration;

/// What one bridge does.
#[derive(Debug, Clone)]
pub struct BridgeConfig {
    /// The run's name in the key expressions (`dp/<run>/…`); the same on every host.
    pub run: String,
    /// This host's iceoryx2 domain of the run (`RunIpc::for_run(run)` or `from_parts`).
    pub ipc: RunIpc,
    /// The Zenoh configuration (Zenoh's JSON5 file format), with the authentication.
    pub zenoh: zenoh::Config,
    /// Where [`BridgeConfig::zenoh`] came from, for messages.
    pub zenoh_source: String,
    /// Endpoints to listen on (`quic/0.0.0.0:7447`), added to the file's.
    pub listen: Vec<String>,
    /// Endpoints to connect to (`quic/vessel-a:7447`), added to the file's.
    pub connect: Vec<String>,
    pub to_zenoh: Vec<Channel>,
    pub from_zenoh: Vec<Channel>,
    /// Peer bridges to wait for (and check) before forwarding. `0` **serves**: forward at once,
    /// check every peer that comes, and let peers leave without a fault (a run's side of its
    /// remote TUIs, which come and go; [`Health::peers`] are the ones connected now).
    pub peers: usize,
    /// Longest wait for the connection, the peers and their subscribers.
    pub connect_timeout: Duration,
    /// Zenoh's link lease: a link silent for this long is closed, and its peer's token with it
    /// (keep-alives every quarter of it). 800 ms notices a cut link within 1 s (plus the keep-alive wake-up and the supervisor's poll).
    pub lease: Duration,
    /// This host's name in the peers' messages (default: the host name).
    pub label: String,
    /// Zenoh → iceoryx2: write each sample into iceoryx2 from Zenoh's subscriber callback
    /// (iceoryx2's thread-safe `ipc_threadsafe` ports, the same shared memory as the run's
    /// `ipc` ones) instead of handing it to a thread of the bridge through a queue: one thread
    /// wake-up less per sample (docs/benchmarks.md). A lossless sample then blocks Zenoh's
    /// receive task while the local receiver is full, as the full queue did.
    pub direct: bool,
}

impl BridgeConfig {
    /// A bridge of `run` on `ipc`, with the Zenoh configuration file `zenoh_file` and defaults
    /// for the rest (one peer, 10 s to connect, 800 ms lease, no channel yet).
    pub fn new(run: &str, ipc: RunIpc, zenoh_file: &Path) -> Result<Self> {
        let zenoh = zenoh::Config::from_file(zenoh_file)
            .map_err(|e| anyhow!("reading the Zenoh config {}: {e}", zenoh_file.display()))?;
        Ok(Self::with_zenoh(run, ipc, zenoh, &zenoh_file.display().to_string()))
    }

    /// Like [`BridgeConfig::new`] with a Zenoh configuration already read (`source` names it).
    pub fn with_zenoh(run: &str, ipc: RunIpc, zenoh: zenoh::Config, source: &str) -> Self {
        Self {
            run: run.to_string(),
            ipc,
            zenoh,
            zenoh_source: source.to_string(),
            listen: Vec::new(),
            connect: Vec::new(),
            to_zenoh: Vec::new(),
            from_zenoh: Vec::new(),
            peers: 1,
            connect_timeout: Duration::from_secs(10),
            lease: Duration::from_millis(800),
            label: host_name(),
            direct: true,
        }
    }
}

/// The host name (for messages).
pub fn host_name() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .map(|s| s.trim().to_string())
        .ok()
        .filter(|s| !s.is_empty())
        .unwrap_or_else(|| "localhost".into())
}

/// The endpoints the session opens, and how each is authenticated.
#[derive(Debug, Clone, Default)]
pub struct Endpoints {
    pub listen: Vec<String>,
    pub connect: Vec<String>,
    /// e.g. `quic/0.0.0.0:7447: mutual TLS`.
    pub auth: String,
}

/// The Zenoh configuration the bridge opens with: the file's, plus the extra endpoints,
/// multicast scouting off (peers are named by their endpoints; nothing is sent to a multicast
/// group), the lease, and a failed connect being an error.
/// Also returns the endpoints (listen, connect) and how each is authenticated.
pub(crate) fn session_config(c: &BridgeConfig) -> Result<(zenoh::Config, Endpoints)> {
    let mut z = c.zenoh.clone();
    let src = &c.zenoh_source;
    let insert = |z: &mut zenoh::Config, key: &str, value: String| {
        z.insert_json5(key, &value)
            .map_err(|e| anyhow!("Zenoh config {src}: setting {key} = {value}: {e}"))
    };
    let endpoints = |z: &zenoh::Config, key: &str| -> Result<Vec<String>> {
        let j = z.get_json(key).map_err(|e| anyhow!("Zenoh config {src}: {key}: {e}"))?;
        let v: serde_json::Value = serde_json::from_str(&j)?;
        Ok(auth::endpoint_list(&v))
    };
    let mut listen = endpoints(&z, "listen/endpoints")?;
    let mut connect = endpoints(&z, "connect/endpoints")?;
    for e in &c.listen {
        if !listen.contains(e) {
            listen.push(e.clone());
        }
    }
    for e in &c.connect {
        if !connect.contains(e) {
            connect.push(e.clone());
        }
    }
    insert(&mut z, "listen/endpoints", serde_json::to_string(&listen)?)?;
    insert(&mut z, "connect/endpoints", serde_json::to_string(&connect)?)?;
    insert(&mut z, "scouting/multicast/enabled", "false".into())?;
    insert(&mut z, "transport/link/tx/lease", c.lease.as_millis().to_string())?;
    insert(&mut z, "transport/link/tx/keep_alive", "4".into())?;
    insert(&mut z, "connect/exit_on_failure", "true".into())?;
    insert(&mut z, "connect/timeout_ms", c.connect_timeout.as_millis().to_string())?;
    let auth = auth::require(&z, src, &listen, &connect)?;
    Ok((z, Endpoints { listen, connect, auth }))
}
