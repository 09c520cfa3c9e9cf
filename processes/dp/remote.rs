//! The remote TUI over Zenoh: `dp run … --name R --tui-listen quic/0.0.0.0:7448
//! --tui-zenoh-config listen.json5` on the run's host, `dp tui --attach R --zenoh-connect
//! quic/HOST:7448 --zenoh-config connect.json5` on the engineer's laptop.
//!
//! - **Run side** ([`serve`]): once the launcher has created the run's services, a
//!   [`dp_bridge::Bridge`] in this process carries [`TO_TUI`] from the run's iceoryx2 domain to
//!   Zenoh and [`FROM_TUI`] back. It *serves* (`peers = 0`): remote TUIs come and go, none is
//!   waited for, one that leaves is no fault.
//! - **TUI side** ([`TuiLink::start`]): a private iceoryx2 domain on the laptop
//!   (`dp_rtui-<pid>-<time>.`) holding a copy of the run's services, and a bridge carrying the
//!   same channels the other way; the TUI attaches to that domain as to a local run. The first
//!   connection must succeed (a refused peer, a missing certificate, nobody listening: an error
//!   before the screen opens, naming the config file); a link lost later is shown in the TUI
//!   (named, within the 800 ms lease) and re-established every second, and gains typed while
//!   it is down are refused.
//!
//! docs/architecture.md ("The remote TUI") has the deployment.

use anyhow::{Context, Result, anyhow, bail};
use dp_bridge::{Bridge, BridgeConfig};
use dp_msgs::{Channel, Role};
use dp_transport::RunIpc;
use dp_transport::ports::{Services, node};
use dp_tui::ipc::{Link, LinkState, Target};
use iceoryx2::prelude::SignalHandlingMode;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// What a TUI reads: the run's monitoring channels, the gain acknowledgements and the
/// recorder's lossy taps (the shadow observer's input). Run → TUI.
pub const TO_TUI: [Channel; 8] = [
    Channel::Telemetry,
    Channel::Status,
    Channel::Latency,
    Channel::GainAck,
    Channel::TapTruth,
    Channel::TapMeas,
    Channel::TapEst,
    Channel::TapCtl,
];

/// What a TUI writes: gain updates and run control. TUI → run.
pub const FROM_TUI: [Channel; 2] = [Channel::Gains, Channel::Control];

/// How long the run side waits for the launcher's services.
const SERVICES_TIMEOUT: Duration = Duration::from_secs(60);
/// The TUI side's pause between two attempts to re-establish a lost link.
const RETRY: Duration = Duration::from_secs(1);

/// `dp run`'s flags for serving remote TUIs.
#[derive(clap::Args, Debug, Clone, Default)]
pub struct ServeArgs {
    /// Serve remote TUIs (`dp tui --attach NAME --zenoh-connect …`) on this Zenoh endpoint,
    /// e.g. quic/0.0.0.0:7448 (repeatable; needs --name and --tui-zenoh-config). An in-process
    /// dp-bridge carries telemetry, status, latency, gain-ack and the taps out, gains and
    /// control in.
    #[arg(long, value_name = "ENDPOINT", requires = "tui_zenoh_config")]
    pub tui_listen: Vec<String>,
    /// Zenoh config file (Zenoh's JSON5) of that bridge, with its authentication (mutual TLS
    /// and/or user/password: `dp-bridge certs DIR` writes listen.json5).
    #[arg(long, value_name = "FILE")]
    pub tui_zenoh_config: Option<PathBuf>,
}

fn read_config(run: &str, ipc: RunIpc, file: &Path) -> Result<BridgeConfig> {
    BridgeConfig::new(run, ipc, file)
}

/// The run side's bridge, started on its own thread once the launcher's services exist.
pub struct Served {
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl Served {
    /// Stops the bridge (it removes the run's iceoryx2 files if it is their last node).
    pub fn stop(mut self) {
        self.shutdown();
    }

    fn shutdown(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Drop for Served {
    fn drop(&mut self) {
        self.shutdown();
    }
}

/// Starts serving remote TUIs for the run `name` (`None` when not asked for). The config file
/// is read and checked here, before the run starts; the bridge itself starts when the
/// launcher's node and services exist.
pub fn serve(a: &ServeArgs, name: Option<&str>) -> Result<Option<Served>> {
    let Some(file) = &a.tui_zenoh_config else {
        return Ok(None);
    };
    let Some(name) = name else {
        bail!("--tui-zenoh-config needs --name: the remote TUI attaches by the run's name");
    };
    let ipc = RunIpc::for_run(name)?;
    let mut c = read_config(name, ipc.clone(), file)?;
    c.listen = a.tui_listen.clone();
    c.to_zenoh = TO_TUI.to_vec();
    c.from_zenoh = FROM_TUI.to_vec();
    c.peers = 0;
    c.label = format!("dp run {name} on {}", dp_bridge::host_name());
    let stop = Arc::new(AtomicBool::new(false));
    let (flag, run) = (stop.clone(), name.to_string());
    let thread = spawn_signals_blocked("dp-run-tui-bridge", move || serve_thread(c, &ipc, &run, &flag))?;
    Ok(Some(Served {
        stop,
        thread: Some(thread),
    }))
}

/// Spawns a thread with every signal blocked: the launcher reads SIGCHLD, SIGINT and SIGTERM
/// from a `signalfd` and blocks them only in its own thread, so a thread that does not block
/// them (this one, and Zenoh's runtime threads it starts, which inherit its mask) could take a
/// SIGCHLD the launcher then never sees, or die of a SIGINT meant for it.
fn spawn_signals_blocked(name: &str, f: impl FnOnce() + Send + 'static) -> Result<JoinHandle<()>> {
    // SAFETY: sigfillset/pthread_sigmask on local, initialised sigset_t values.
    let old = unsafe {
        let mut all: libc::sigset_t = std::mem::zeroed();
        let mut old: libc::sigset_t = std::mem::zeroed();
        libc::sigfillset(&mut all);
        libc::pthread_sigmask(libc::SIG_BLOCK, &all, &mut old);
        old
    };
    let r = std::thread::Builder::new().name(name.into()).spawn(f);
    // SAFETY: restores this thread's mask saved above.
    unsafe {
        libc::pthread_sigmask(libc::SIG_SETMASK, &old, std::ptr::null_mut());
    }
    Ok(r?)
}

fn launcher_alive(ipc: &RunIpc) -> bool {
    ipc.alive_nodes()
        .is_ok_and(|n| n.iter().any(|(_, name)| name == Role::Launcher.name()))
}

fn serve_thread(c: BridgeConfig, ipc: &RunIpc, run: &str, stop: &AtomicBool) {
    let t0 = Instant::now();
    // The launcher's services first (it creates them right after its node).
    let bridge = loop {
        if stop.load(Ordering::SeqCst) {
            return;
        }
        if launcher_alive(ipc) {
            match Bridge::start(c.clone()) {
                Ok(b) => break b,
                Err(e) if t0.elapsed() > SERVICES_TIMEOUT => {
                    eprintln!("dp run: remote TUIs of run {run} are not served: {e:#}");
                    return;
                }
                Err(e) if format!("{e:#}").contains("opening the run's services") => {}
                Err(e) => {
                    eprintln!("dp run: remote TUIs of run {run} are not served: {e:#}");
                    return;
                }
            }
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    eprintln!(
        "dp run: serving remote TUIs of run {run} ({}; dp tui --attach {run} --zenoh-connect …)",
        bridge.endpoints().auth
    );
    let mut known: Vec<String> = Vec::new();
    while !stop.load(Ordering::SeqCst) {
        let h = bridge.health();
        let now: Vec<String> = h.peers.iter().map(|p| format!("{} ({})", p.label, p.zid)).collect();
        for p in now.iter().filter(|p| !known.contains(p)) {
            eprintln!("dp run: remote TUI {p} attached to run {run}");
        }
        for p in known.iter().filter(|p| !now.contains(p)) {
            eprintln!("dp run: remote TUI {p} left run {run}");
        }
        known = now;
        if let Some(f) = h.fault {
            eprintln!("dp run: the TUI bridge of run {run} stopped: {f}");
            break;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    bridge.stop();
}

/// `dp tui`'s side: a private domain, the bridge into it, and the link's state for the TUI.
pub struct TuiLink {
    shared: Arc<LinkShared>,
    thread: Option<JoinHandle<()>>,
    holder: Option<(JoinHandle<()>, std::sync::mpsc::Sender<()>)>,
    ipc: RunIpc,
}

struct LinkShared {
    state: Mutex<LinkState>,
    stop: AtomicBool,
}

struct LinkView(Arc<LinkShared>);

impl Link for LinkView {
    fn state(&self) -> LinkState {
        self.0.state.lock().expect("link state").clone()
    }
}

/// The node that holds the private domain's services (the TUI waits for it as for a launcher).
pub const HOLDER: &str = "dp-remote-tui";

/// Creates the services of a run in `ipc` on a thread of their own (iceoryx2 ports stay on the
/// thread that made them), kept until the sender is dropped or sent to.
fn hold_services(ipc: &RunIpc) -> Result<(JoinHandle<()>, std::sync::mpsc::Sender<()>)> {
    let (ready_tx, ready_rx) = std::sync::mpsc::sync_channel::<Result<()>>(1);
    let (stop_tx, stop_rx) = std::sync::mpsc::channel::<()>();
    let ipc = ipc.clone();
    let t = std::thread::Builder::new()
        .name("dp-tui-services".into())
        .spawn(move || {
            let made = (|| -> Result<_> {
                let n = node(&ipc, HOLDER, SignalHandlingMode::Disabled)?;
                let s = Services::create(&n)?;
                Ok((n, s))
            })();
            match made {
                Ok(kept) => {
                    let _ = ready_tx.send(Ok(()));
                    let _ = stop_rx.recv();
                    drop(kept);
                }
                Err(e) => {
                    let _ = ready_tx.send(Err(e));
                }
            }
        })?;
    ready_rx
        .recv()
        .map_err(|_| anyhow!("the thread holding the TUI's services ended at start"))??;
    Ok((t, stop_tx))
}

fn peer_text(b: &Bridge) -> String {
    let h = b.health();
    let peers: Vec<String> = h.peers.iter().map(|p| format!("{} ({})", p.label, p.zid)).collect();
    format!("{} over {}", peers.join(", "), b.endpoints().auth)
}

impl TuiLink {
    /// Connects to the run `run` through `endpoints` (added to the config file's) with the Zenoh
    /// config `file`; returns the target the TUI attaches to.
    pub fn start(run: &str, file: &Path, endpoints: &[String]) -> Result<(TuiLink, Target)> {
        let ipc = RunIpc::for_run(&format!("rtui-{}", RunIpc::unique_name()))?;
        ipc.remove_leftovers()?;
        let mut c = read_config(run, ipc.clone(), file)?;
        c.connect = endpoints.to_vec();
        c.to_zenoh = FROM_TUI.to_vec();
        c.from_zenoh = TO_TUI.to_vec();
        c.peers = 1;
        c.connect_timeout = Duration::from_secs(5);
        c.label = format!("dp tui on {}", dp_bridge::host_name());
        let holder = hold_services(&ipc)?;
        let first = match Bridge::start(c.clone()) {
            Ok(b) => b,
            Err(e) => {
                // The holder's node must be gone before its files are removed: a refused TUI
                // exits right after this, and a holder still alive kept its domain in /dev/shm.
                release(holder);
                let _ = ipc.remove_leftovers();
                return Err(e).with_context(|| {
                    format!(
                        "the remote TUI could not reach run {run} (Zenoh config {}, endpoints {endpoints:?})",
                        file.display()
                    )
                });
            }
        };
        let shared = Arc::new(LinkShared {
            state: Mutex::new(LinkState::Up(peer_text(&first))),
            stop: AtomicBool::new(false),
        });
        let sh = shared.clone();
        let thread = std::thread::Builder::new()
            .name("dp-tui-link".into())
            .spawn(move || link_thread(first, c, &sh))?;
        let target = Target {
            ipc: ipc.clone(),
            owner: HOLDER.to_string(),
            link: Some(Arc::new(LinkView(shared.clone()))),
        };
        Ok((
            TuiLink {
                shared,
                thread: Some(thread),
                holder: Some(holder),
                ipc,
            },
            target,
        ))
    }
}

/// Ends the thread holding the private domain's services and waits until its node is gone.
fn release((t, stop): (JoinHandle<()>, std::sync::mpsc::Sender<()>)) {
    let _ = stop.send(());
    let _ = t.join();
}

/// Watches the bridge; re-establishes a lost link every [`RETRY`].
fn link_thread(first: Bridge, c: BridgeConfig, sh: &LinkShared) {
    let mut bridge = Some(first);
    let mut lost = String::new();
    let set = |v: LinkState| *sh.state.lock().expect("link state") = v;
    while !sh.stop.load(Ordering::SeqCst) {
        match &bridge {
            Some(b) => {
                if let Some(f) = b.wait_fault(Duration::from_millis(50)) {
                    lost = f.to_string();
                    set(LinkState::Down(format!("{lost}; reconnecting")));
                    if let Some(b) = bridge.take() {
                        b.stop();
                    }
                }
            }
            None => {
                std::thread::sleep(RETRY);
                if sh.stop.load(Ordering::SeqCst) {
                    break;
                }
                match Bridge::start(c.clone()) {
                    Ok(b) => {
                        set(LinkState::Up(peer_text(&b)));
                        bridge = Some(b);
                    }
                    Err(e) => {
                        let why = format!("{e:#}");
                        let first = why.split(". ").next().unwrap_or(&why).to_string();
                        set(LinkState::Down(format!("{lost}; reconnecting (last attempt: {first})")));
                    }
                }
            }
        }
    }
    if let Some(b) = bridge {
        b.stop();
    }
}

impl Drop for TuiLink {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::SeqCst);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
        if let Some(h) = self.holder.take() {
            release(h);
        }
        if let Err(e) = self.ipc.remove_leftovers() {
            eprintln!("dp tui: warning: removing the remote TUI's iceoryx2 files: {e:#}");
        }
    }
}
