//! The IPC thread: the TUI's iceoryx2 node and ports, on one thread (`ipc::Service` ports must
//! stay on the thread that made them). It turns Telemetry, Status, Latency and GainAck samples
//! into [`Action`]s on the loop's channel, and publishes the GainUpdate and RunControl messages
//! the loop hands it.
//!
//! It creates its node only after the launcher's node exists (`dp run` refuses to start a run
//! whose name already has a live node), and closes it when the launcher's node is gone, then
//! removes what the run left (the launcher cannot while another node of the run is alive).

use crate::rows::Assembler;
use crate::update::Action;
use anyhow::{Result, anyhow};
use dp_msgs::{
    Channel, Ctl, Est, GainAck, GainUpdate, HISTOGRAM_BYTES, Latency, Meas, Role, RunCommand, RunControl, Status,
    Telemetry, Truth,
};
use dp_transport::RunIpc;
use dp_transport::ports::{In, Out, Svc, node};
use iceoryx2::prelude::{Node, SignalHandlingMode};
use std::sync::Arc;
use std::sync::mpsc::{Receiver, Sender, TryRecvError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// What the loop asks the IPC thread to send.
#[derive(Debug, Clone)]
pub enum Outgoing {
    Gains(Box<GainUpdate>),
    Control(RunCommand, f64),
    /// Close the node now (the loop is quitting).
    Close,
}

/// How often the thread looks for samples and for messages to send.
const POLL: Duration = Duration::from_millis(10);
/// How often it checks that the launcher is still there.
const LAUNCHER_CHECK: Duration = Duration::from_secs(1);
/// How long it waits for the run's services once the launcher exists.
const OPEN_TIMEOUT: Duration = Duration::from_secs(30);

struct Ports {
    telemetry: In<Telemetry>,
    status: In<Status>,
    latency: In<Latency>,
    ack: In<GainAck>,
    gains: Out<GainUpdate>,
    control: Out<RunControl>,
    /// The shadow observer's inputs: the recorder's lossy copies of the tick channels
    /// (`dp/tap/*`, 256 samples each: 250 ms at 1024× of a 10 Hz run, against a poll every
    /// 10 ms); a lost sample is a gap the shadow notices, and the pipeline never waits for us.
    meas: In<Meas>,
    ctl: In<Ctl>,
    est: In<Est>,
    truth: In<Truth>,
}

impl Ports {
    fn open(n: &iceoryx2::prelude::Node<dp_transport::ports::Svc>) -> Result<Self> {
        Ok(Self {
            telemetry: In::open(n, Channel::Telemetry, false)?,
            status: In::open(n, Channel::Status, false)?,
            latency: In::open(n, Channel::Latency, false)?,
            ack: In::open(n, Channel::GainAck, false)?,
            gains: Out::open(n, Channel::Gains)?,
            control: Out::open(n, Channel::Control)?,
            // The recorder's lossy copies, never the tick channels themselves: a TUI that is
            // slow or suspended must not hold the pipeline (a lost row is a gap the shadow sees).
            meas: In::open(n, Channel::TapMeas, false)?,
            ctl: In::open(n, Channel::TapCtl, false)?,
            est: In::open(n, Channel::TapEst, false)?,
            truth: In::open(n, Channel::TapTruth, false)?,
        })
    }
}

fn owner_alive(ipc: &RunIpc, owner: &str) -> bool {
    ipc.alive_nodes()
        .is_ok_and(|nodes| nodes.iter().any(|(_, name)| name == owner))
}

/// The link of a remote TUI to its run (a Zenoh bridge, `dp tui --attach NAME --zenoh-connect`).
pub trait Link: Send + Sync {
    fn state(&self) -> LinkState;
}

/// A remote TUI's link as its bridge last saw it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LinkState {
    /// It carries the run's channels: the peer and the transport.
    Up(String),
    /// It does not: why, and whether it is reconnecting.
    Down(String),
}

/// Where the IPC thread finds the run.
#[derive(Clone)]
pub struct Target {
    /// The iceoryx2 domain of the run on this host.
    pub ipc: RunIpc,
    /// The node whose presence means the run's services are there: the launcher's, or for a
    /// remote TUI the node that holds this host's copy of them.
    pub owner: String,
    /// A remote TUI's link; `None` for a run on this host.
    pub link: Option<Arc<dyn Link>>,
}

impl Target {
    /// The run `name` on this host (`dp run --name NAME`).
    pub fn local(name: &str) -> Result<Self> {
        Ok(Self {
            ipc: RunIpc::for_run(name)?,
            owner: Role::Launcher.name().to_string(),
            link: None,
        })
    }
}

/// Starts the IPC thread for the run `name` found at `target`. `start` is the TUI's clock
/// origin (for the ms stamps of status and latency samples).
pub fn spawn(
    target: Target,
    name: String,
    start: Instant,
    tx: Sender<Action>,
    rx: Receiver<Outgoing>,
) -> Result<JoinHandle<()>> {
    let handle = std::thread::Builder::new().name("dp-tui-ipc".into()).spawn(move || {
        if let Err(e) = run(&target, &name, start, &tx, &rx) {
            let _ = tx.send(Action::Failed(format!("IPC: {e:#}")));
        }
    })?;
    Ok(handle)
}

/// The link's state, reported to the loop when it changes.
struct LinkWatch {
    link: Option<Arc<dyn Link>>,
    last: Option<LinkState>,
}

impl LinkWatch {
    /// Why the link is down, `None` while it is up (or there is no link).
    fn poll(&mut self, tx: &Sender<Action>) -> Option<String> {
        let link = self.link.as_ref()?;
        let now = link.state();
        if self.last.as_ref() != Some(&now) {
            let (up, text) = match &now {
                LinkState::Up(peer) => (true, peer.clone()),
                LinkState::Down(why) => (false, why.clone()),
            };
            let _ = tx.send(Action::Link { up, text });
            self.last = Some(now.clone());
        }
        match now {
            LinkState::Up(_) => None,
            LinkState::Down(why) => Some(why),
        }
    }
}
enum Flow {
    Continue,
    Stop,
}

/// Takes the messages waiting to be sent; `None` (not connected yet) drops them with a note,
/// as does a remote TUI's link that is down (`down`: why).
fn outgoing(
    rx: &Receiver<Outgoing>,
    tx: &Sender<Action>,
    ports: Option<&Ports>,
    down: Option<&str>,
    seq: &mut u64,
) -> Flow {
    loop {
        let msg = match rx.try_recv() {
            Ok(Outgoing::Close) | Err(TryRecvError::Disconnected) => return Flow::Stop,
            Ok(m) => m,
            Err(TryRecvError::Empty) => return Flow::Continue,
        };
        if let Some(why) = down {
            let what = match msg {
                Outgoing::Gains(_) => "the gains",
                _ => "the command",
            };
            let _ = tx.send(Action::Failed(format!(
                "{what} not sent: the link to the run is down ({why})"
            )));
            continue;
        }
        let Some(p) = ports else {
            let _ = tx.send(Action::Failed("not connected to the run yet: nothing sent".into()));
            continue;
        };
        let r = match msg {
            Outgoing::Gains(g) => p.gains.send(*g),
            Outgoing::Control(command, value) => {
                *seq += 1;
                p.control.send(RunControl {
                    seq: *seq,
                    command,
                    value,
                })
            }
            Outgoing::Close => unreachable!("handled above"),
        };
        if let Err(e) = r {
            let _ = tx.send(Action::Failed(format!("IPC: {e:#}")));
        }
    }
}

/// The TUI's side of a run, between its channels to the UI loop.
struct Session<'a> {
    tx: &'a Sender<Action>,
    rx: &'a Receiver<Outgoing>,
    link: LinkWatch,
    seq: u64,
}

impl Session<'_> {
    /// The link's state, then the UI loop's messages (sent on `ports` when open): Stop when the
    /// loop quits.
    fn outgoing(&mut self, ports: Option<&Ports>) -> Flow {
        let down = self.link.poll(self.tx);
        outgoing(self.rx, self.tx, ports, down.as_deref(), &mut self.seq)
    }
}

fn run(target: &Target, name: &str, start: Instant, tx: &Sender<Action>, rx: &Receiver<Outgoing>) -> Result<()> {
    let ipc = &target.ipc;
    let mut s = Session {
        tx,
        rx,
        link: LinkWatch {
            link: target.link.clone(),
            last: None,
        },
        seq: 0,
    };
    // 1. The launcher first.
    if let Flow::Stop = wait_for_launcher(&mut s, target, name, start) {
        return Ok(());
    }
    // 2. Our node, and the run's services once the launcher has created them.
    let node = node(ipc, Role::Tui.name(), SignalHandlingMode::Disabled)?;
    let Some(ports) = open_ports(&mut s, &node)? else {
        return Ok(());
    };
    let _ = tx.send(Action::Note(format!("connected to run {name}")));
    // 3. Samples in, messages out, until the loop quits or the launcher leaves.
    let ended = forward(&mut s, &ports, target, start);
    drop(ports);
    drop(node);
    if ended {
        // The launcher could not remove the run's files while this node was alive.
        let _ = tx.send(match ipc.remove_leftovers() {
            Ok(()) => Action::Note("the run has ended; its iceoryx2 resources are removed".into()),
            Err(e) => Action::Failed(format!("the run has ended; clean-up: {e:#}")),
        });
    }
    Ok(())
}

/// Waits until the run's launcher is alive (saying so after 3 s); Stop if the UI quits first.
fn wait_for_launcher(s: &mut Session, target: &Target, name: &str, start: Instant) -> Flow {
    let mut noted = false;
    while !owner_alive(&target.ipc, &target.owner) {
        if let Flow::Stop = s.outgoing(None) {
            return Flow::Stop;
        }
        if !noted && start.elapsed() > Duration::from_secs(3) {
            let _ = s.tx.send(Action::Note(format!(
                "waiting for a run named {name:?} (dp run --name {name})"
            )));
            noted = true;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    Flow::Continue
}

/// The run's ports, once the launcher has created its services (within [`OPEN_TIMEOUT`]);
/// None if the UI quits first.
fn open_ports(s: &mut Session, node: &Node<Svc>) -> Result<Option<Ports>> {
    let t0 = Instant::now();
    loop {
        match Ports::open(node) {
            Ok(p) => return Ok(Some(p)),
            Err(e) if t0.elapsed() > OPEN_TIMEOUT => return Err(e),
            Err(_) => {
                if let Flow::Stop = s.outgoing(None) {
                    return Ok(None);
                }
                std::thread::sleep(Duration::from_millis(50));
            }
        }
    }
}

/// Samples in, messages out, until the UI loop quits (false) or the launcher leaves (true).
fn forward(s: &mut Session, ports: &Ports, target: &Target, start: Instant) -> bool {
    let mut last_check = Instant::now();
    let mut rows = Assembler::default();
    loop {
        if let Flow::Stop = s.outgoing(Some(ports)) {
            return false;
        }
        let at_ms = start.elapsed().as_millis() as u64;
        let mut gone = false;
        let mut send = |a: Action| gone |= s.tx.send(a).is_err();
        if let Err(e) = drain(ports, &mut rows, at_ms, &mut send) {
            let _ = s.tx.send(Action::Failed(format!("IPC: {e:#}")));
            std::thread::sleep(LAUNCHER_CHECK);
        }
        if gone {
            return false;
        }
        if last_check.elapsed() >= LAUNCHER_CHECK {
            last_check = Instant::now();
            if !owner_alive(&target.ipc, &target.owner) {
                return true;
            }
        }
        std::thread::sleep(POLL);
    }
}

/// Everything the run's ports hold, as actions: telemetry, status, latency, acks, and the
/// rows assembled from the tick channels.
fn drain(ports: &Ports, rows: &mut Assembler, at_ms: u64, send: &mut dyn FnMut(Action)) -> Result<()> {
    ports.telemetry.drain(|m| send(Action::Telemetry(*m)))?;
    ports.status.drain(|st| {
        send(Action::Status {
            at_ms,
            status: Box::new(*st),
        })
    })?;
    ports.latency.drain(|l| {
        let n = (l.len as usize).min(HISTOGRAM_BYTES);
        send(Action::Latency {
            at_ms,
            source: l.source,
            tick: l.tick,
            bytes: l.bytes[..n].to_vec(),
        })
    })?;
    ports.ack.drain(|a| send(Action::GainAck(Box::new(*a))))?;
    ports.truth.drain(|t| rows.truth(t))?;
    ports.ctl.drain(|c| rows.ctl(c))?;
    ports.meas.drain(|m| rows.meas(m))?;
    ports.est.drain(|e| rows.est(e))?;
    let done = rows.take();
    if !done.is_empty() {
        send(Action::Rows(done));
    }
    Ok(())
}

/// Removes the run's iceoryx2 files once no node of it is alive (after the TUI's own node is
/// closed and the pipeline it started has exited).
pub fn remove_leftovers(name: &str) -> Result<()> {
    RunIpc::for_run(name)?.remove_leftovers().map_err(|e| anyhow!("{e:#}"))
}
