//! `dp bench`'s baseline: a raw iceoryx2 ping-pong between two processes with a pipeline
//! payload, the same QoS helper, the same ports ([`Out`], [`In`]), the same wake-up code
//! ([`Attached::wait_for`]) and the same isolation (its own run prefix, removed afterwards) as
//! the pipeline — only nothing else happens between a receive and the next send.
//!
//! The ping side (the `dp bench` process) creates the two services: the forward one named after
//! the hop's channel (e.g. `dp/truth` for the Truth payload) and the reply one on the name of
//! [`REPLY`]; both are lossless channels, so they get the same QoS from
//! [`dp_msgs::services::pubsub`] (safe overflow off, buffer 16, `RetryUntilDelivered`). It
//! spawns the peer (`dp-pingpong`), waits until the peer's ports exist, then sends sample i
//! (tick i, CLOCK_MONOTONIC stamp), waits for the echo of tick i and records
//! one-way = (receive − stamp) / 2. The peer echoes every sample it receives.
//!
//! The lab (`lab/`, `dp-lab`) has an instrumented copy of this ping-pong (idle pollers, work
//! between receive and send, a cold hop) for the figures that explain the baseline.

use anyhow::{Context, Result, anyhow, bail};
use dp_msgs::services::{self, Channel};
use dp_msgs::{Ctl, Est, Meas, Truth};
use dp_transport::RunIpc;
use dp_transport::latency::histogram;
use dp_transport::ports::{In, Out, Stamped, node};
use dp_transport::stage::Waiting;
use dp_transport::sys::{allowed_cpus, pin_self, spawn_bound_to_parent};
use dp_transport::wait::{Attached, Poll, Wake, waitset};
use hdrhistogram::Histogram;
use iceoryx2::prelude::*;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitCode, Stdio};
use std::time::{Duration, Instant};

/// The peer's program (found like the pipeline programs: `$DP_BIN_DIR`, else next to `dp`).
pub const PEER: &str = "dp-pingpong";
/// The channel whose name (and, like every lossless channel, QoS) the echo travels on.
pub const REPLY: Channel = Channel::Gains;
/// How long the peer may take to create its ports.
pub const PEER_READY_TIMEOUT: Duration = Duration::from_secs(20);
/// Longest wait for one echo before the ping-pong is declared broken.
pub const REPLY_TIMEOUT: Duration = Duration::from_secs(10);

/// The pipeline payloads a ping-pong can carry (one per hop).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Payload {
    Truth,
    Meas,
    Est,
    Ctl,
}

impl Payload {
    pub const ALL: [Payload; 4] = [Payload::Truth, Payload::Meas, Payload::Est, Payload::Ctl];

    pub fn name(self) -> &'static str {
        match self {
            Payload::Truth => "truth",
            Payload::Meas => "meas",
            Payload::Est => "est",
            Payload::Ctl => "ctl",
        }
    }

    /// The pipeline channel (hop) that carries this payload.
    pub fn channel(self) -> Channel {
        match self {
            Payload::Truth => Channel::Truth,
            Payload::Meas => Channel::Meas,
            Payload::Est => Channel::Est,
            Payload::Ctl => Channel::Ctl,
        }
    }

    /// Size of the payload type (bytes).
    pub fn bytes(self) -> usize {
        match self {
            Payload::Truth => std::mem::size_of::<Truth>(),
            Payload::Meas => std::mem::size_of::<Meas>(),
            Payload::Est => std::mem::size_of::<Est>(),
            Payload::Ctl => std::mem::size_of::<Ctl>(),
        }
    }
}

pub use dp_msgs::probe::Probe;

pub use dp_transport::latency::Stats;

/// One ping-pong.
#[derive(Debug, Clone)]
pub struct PingPongOptions {
    pub payload: Payload,
    /// Measured round trips (after the warm-up).
    pub round_trips: u64,
    /// Round trips before the measurement (not recorded).
    pub warmup: u64,
    /// The pipeline's waiting mode: block in the WaitSet, or poll first ([`Poll::of`]).
    pub waiting: Waiting,
    pub spin_us: u64,
    /// Put both processes on this CPU (as `dp run --pin on` does with its processes).
    pub cpu: Option<usize>,
    /// Run name (selects the iceoryx2 prefix `dp_<NAME>.`).
    pub name: String,
    /// Where `dp-pingpong` is (default: `$DP_BIN_DIR`, else next to this executable).
    pub bin_dir: Option<PathBuf>,
}

/// What a ping-pong measured.
pub struct PingPongResult {
    /// Round trip / 2 (ns).
    pub one_way: Histogram<u64>,
    /// The echo's delivery, stamp at the peer's send to receive here: the pipeline's method.
    pub delivery: Histogram<u64>,
    /// The forward delivery and the echo's turn: this side's send stamp to the peer's send
    /// stamp (the pipeline's method for the forward direction, plus the peer's receive, copy
    /// and stamp).
    pub forward: Histogram<u64>,
    pub seconds: f64,
    /// Files of the run's prefix still present after the clean-up (should be empty).
    pub leftovers: Vec<PathBuf>,
}

/// Runs one ping-pong to the end and removes its iceoryx2 files.
pub fn ping_pong(o: &PingPongOptions) -> Result<PingPongResult> {
    match o.payload {
        Payload::Truth => ping::<Truth>(o),
        Payload::Meas => ping::<Meas>(o),
        Payload::Est => ping::<Est>(o),
        Payload::Ctl => ping::<Ctl>(o),
    }
}

fn ping<T: Probe + Stamped>(o: &PingPongOptions) -> Result<PingPongResult> {
    let ipc = RunIpc::for_run(&o.name)?;
    if !ipc.alive_nodes()?.is_empty() {
        bail!("a run named {:?} is already active", o.name);
    }
    ipc.remove_leftovers()?;
    let peer = crate::launcher::bin_dir(o.bin_dir.as_deref())?.join(PEER);
    if !peer.is_file() {
        bail!(
            "cannot find {} (build it with `cargo build --bins`, or set ${})",
            peer.display(),
            crate::launcher::BIN_DIR_ENV
        );
    }
    let saved = allowed_cpus();
    if let Some(cpu) = o.cpu {
        pin_self(&[cpu]).with_context(|| format!("pinning the ping-pong to CPU {cpu}"))?;
    }
    let r = run_ping::<T>(o, &ipc, &peer);
    if o.cpu.is_some() && !saved.is_empty() {
        let _ = pin_self(&saved);
    }
    let cleanup = ipc.remove_leftovers();
    let mut res = r?;
    cleanup.with_context(|| format!("removing the ping-pong's iceoryx2 files ({})", ipc.prefix()))?;
    res.leftovers = ipc.leftovers();
    Ok(res)
}

fn run_ping<T: Probe + Stamped>(o: &PingPongOptions, ipc: &RunIpc, peer: &Path) -> Result<PingPongResult> {
    let ch = o.payload.channel();
    let node = node(ipc, "dp-bench-ping", SignalHandlingMode::Disabled)?;
    let create = |c: Channel| -> Result<_> {
        let ps = services::pubsub::<T>(&node, c)
            .create()
            .map_err(|e| anyhow!("creating the service {}: {e:?}", c.name()))?;
        let ev = services::event(&node, c)
            .create()
            .map_err(|e| anyhow!("creating the event service {}: {e:?}", c.name()))?;
        Ok((ps, ev))
    };
    let (fwd_ps, fwd_ev) = create(ch)?;
    let (back_ps, back_ev) = create(REPLY)?;
    let out = Out::<T>::open(&node, ch)?;
    let inp = In::<T>::open(&node, REPLY, true)?;
    let total = o.warmup + o.round_trips;
    let mut child = spawn_echo(o, ipc, peer, total)?;
    let r = (|| -> Result<PingPongResult> {
        // The echo's ports: subscriber and listener on the forward channel, publisher and
        // notifier on the reply channel.
        wait_ready(&mut child, &|| {
            fwd_ps.dynamic_config().number_of_subscribers() >= 1
                && fwd_ev.dynamic_config().number_of_listeners() >= 1
                && back_ps.dynamic_config().number_of_publishers() >= 1
                && back_ev.dynamic_config().number_of_notifiers() >= 1
        })?;
        out.update_connections()?;
        let r = measure(o, &out, &inp, &mut child)?;
        wait_exit(&mut child)?;
        Ok(r)
    })();
    if r.is_err() {
        dp_transport::sys::send_signal(child.id(), libc::SIGKILL);
    }
    let _ = child.wait();
    r
}

/// Starts the echo for `total` samples.
fn spawn_echo(o: &PingPongOptions, ipc: &RunIpc, peer: &Path, total: u64) -> Result<Child> {
    let mut cmd = Command::new(peer);
    cmd.arg("--ipc-prefix")
        .arg(ipc.prefix())
        .arg("--ipc-root")
        .arg(ipc.root())
        .arg("--payload")
        .arg(o.payload.name())
        .arg("--count")
        .arg(total.to_string())
        .arg("--waiting")
        .arg(o.waiting.name())
        .arg("--spin-us")
        .arg(o.spin_us.to_string())
        .stdin(Stdio::null());
    spawn_bound_to_parent(&mut cmd).with_context(|| format!("starting {}", peer.display()))
}

/// Waits until `ready()`, naming an echo that died meanwhile.
fn wait_ready(child: &mut Child, ready: &dyn Fn() -> bool) -> Result<()> {
    let t0 = Instant::now();
    while !ready() {
        if let Some(st) = child.try_wait()? {
            bail!("{PEER} {} before it was ready", dp_transport::sys::describe_exit(&st));
        }
        if t0.elapsed() > PEER_READY_TIMEOUT {
            bail!("{PEER} created no ports within {} s", PEER_READY_TIMEOUT.as_secs());
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    Ok(())
}

/// The warm-up and the measured round trips.
fn measure<T: Probe + Stamped>(
    o: &PingPongOptions,
    out: &Out<T>,
    inp: &In<T>,
    child: &mut Child,
) -> Result<PingPongResult> {
    let ws = waitset(SignalHandlingMode::Disabled)?;
    let att = Attached::new(&ws, &[inp.listener().expect("wakes")])?;
    let poll = Poll::of(o.waiting, o.spin_us);
    let (mut one_way, mut delivery, mut forward) = (histogram(), histogram(), histogram());
    let mut measured_from = Instant::now();
    for i in 0..o.warmup + o.round_trips {
        if i == o.warmup {
            measured_from = Instant::now();
        }
        let sent = out.send_stamped(T::probe(i))?;
        let mut waited = Duration::ZERO;
        let (received, stamp) = loop {
            if let Some(m) = inp.next()? {
                let now = dp_msgs::monotonic_ns();
                if m.tick() != i {
                    bail!("the ping-pong lost step: sent {i}, the echo is of {}", m.tick());
                }
                break (now, m.stamp_ns());
            }
            let slice = Duration::from_secs(1);
            if att.wait_for(Some(slice), poll, || inp.has_samples())? == Wake::Timeout {
                waited += slice;
                if let Some(st) = child.try_wait()? {
                    bail!("{PEER} {} after {i} round trips", dp_transport::sys::describe_exit(&st));
                }
                if waited >= REPLY_TIMEOUT {
                    bail!("no echo of sample {i} within {} s", REPLY_TIMEOUT.as_secs());
                }
            }
        };
        if i >= o.warmup {
            one_way.saturating_record((received.saturating_sub(sent) / 2).max(1));
            delivery.saturating_record(received.saturating_sub(stamp).max(1));
            forward.saturating_record(stamp.saturating_sub(sent).max(1));
        }
    }
    Ok(PingPongResult {
        one_way,
        delivery,
        forward,
        seconds: measured_from.elapsed().as_secs_f64(),
        leftovers: Vec::new(),
    })
}

/// The echo leaves after its last sample.
fn wait_exit(child: &mut Child) -> Result<()> {
    let t1 = Instant::now();
    loop {
        if let Some(st) = child.try_wait()? {
            if !st.success() {
                bail!("{PEER} {}", dp_transport::sys::describe_exit(&st));
            }
            return Ok(());
        }
        if t1.elapsed() > Duration::from_secs(5) {
            bail!("{PEER} did not leave after the last sample");
        }
        std::thread::sleep(Duration::from_millis(1));
    }
}

/// The peer's command line (given by `dp bench`).
#[derive(clap::Parser, Debug)]
#[command(about = "The echo side of `dp bench`'s iceoryx2 ping-pong; started by `dp bench`")]
pub struct PeerArgs {
    #[arg(long)]
    pub ipc_prefix: String,
    #[arg(long)]
    pub ipc_root: PathBuf,
    #[arg(long, value_enum)]
    pub payload: Payload,
    /// Samples to echo before leaving.
    #[arg(long)]
    pub count: u64,
    #[arg(long, value_enum, default_value = "block")]
    pub waiting: Waiting,
    #[arg(long, default_value_t = 50)]
    pub spin_us: u64,
}

/// The `main` of `dp-pingpong`.
pub fn peer_main() -> ExitCode {
    use clap::Parser;
    let a = PeerArgs::parse();
    let r = match a.payload {
        Payload::Truth => echo::<Truth>(&a),
        Payload::Meas => echo::<Meas>(&a),
        Payload::Est => echo::<Est>(&a),
        Payload::Ctl => echo::<Ctl>(&a),
    };
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{PEER}: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn echo<T: Probe + Stamped>(a: &PeerArgs) -> Result<()> {
    let ipc = RunIpc::from_parts(&a.ipc_prefix, &a.ipc_root)?;
    let node = node(&ipc, "dp-bench-echo", SignalHandlingMode::Disabled)?;
    let inp = In::<T>::open(&node, a.payload.channel(), true)?;
    let out = Out::<T>::open(&node, REPLY)?;
    let ws = waitset(SignalHandlingMode::Disabled)?;
    let att = Attached::new(&ws, &[inp.listener().expect("wakes")])?;
    let poll = Poll::of(a.waiting, a.spin_us);
    let mut k = 0u64;
    let mut idle = Duration::ZERO;
    while k < a.count {
        let mut got = false;
        while let Some(m) = inp.next()? {
            if m.tick() != k {
                bail!("expected sample {k}, received {}", m.tick());
            }
            out.send_stamped(m)?;
            k += 1;
            got = true;
        }
        if got {
            idle = Duration::ZERO;
            continue;
        }
        let slice = Duration::from_secs(1);
        if att.wait_for(Some(slice), poll, || inp.has_samples())? == Wake::Timeout {
            idle += slice;
            if idle >= REPLY_TIMEOUT {
                bail!("no sample {k} within {} s", REPLY_TIMEOUT.as_secs());
            }
        }
    }
    Ok(())
}
