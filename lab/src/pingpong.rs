//! The instrumented iceoryx2 ping-pong of the lab: the product's baseline (`dp bench`,
//! [`dp_pipeline::bench`]) with the same payloads, QoS helper, ports, wake-up code and isolation,
//! plus what a pipeline hop has and a bare ping-pong has not ([`Extra`]):
//!
//! - idle pollers: processes that busy-poll an input that stays empty, as the pipeline's four
//!   polling processes do while one of them has work;
//! - work: each side touches its own memory between its receive and its send, as a stage's
//!   step pulls its state into the cache and evicts the other processes' (the wake-up path of
//!   the next receiver among them);
//! - cold: the ping side sleeps a tick before each send: one hop of a paced run at 1x, nothing
//!   else running.
//!
//! The peer is this program (`dp-lab peer ...`). One-way = round trip / 2.

use anyhow::{Context, Result, anyhow, bail};
use dp_msgs::services::{self, Channel};
use dp_msgs::{Ctl, Est, Meas, Truth};
use dp_pipeline::bench::{PEER_READY_TIMEOUT, Payload, Probe, REPLY, REPLY_TIMEOUT};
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
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// How the peer is named in messages.
const PEER: &str = "dp-lab peer";
/// The channel whose name the idle pollers' stop sample travels on.
pub const IDLE: Channel = Channel::Control;

/// What else takes part in a ping-pong.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Extra {
    /// Only the two processes.
    None,
    /// `n` processes that poll (with the ping-pong's waiting mode) an input that stays empty.
    IdlePollers { n: usize },
    /// Each side touches `kb` KB of its own memory before each send ([`Work`]).
    Work { kb: usize },
    /// The ping side sleeps `interval_ms` before each send, as a paced tick's hops come after
    /// the receiver slept a whole tick on a CPU that may have gone idle: the floor of one hop
    /// of a paced run, with cold caches, for the real-time study.
    Cold { interval_ms: u64 },
}

/// A stage's step as the caches see it: a read-modify-write of one word in every 64-byte line
/// of `kb` KB of this process's memory. Done before the send stamp, so its time is not in the
/// measured hop; what it leaves in the caches (and evicts from them) is.
pub struct Work(Vec<u64>);

impl Work {
    pub fn new(kb: usize) -> Self {
        Work(vec![1; kb * 1024 / 8])
    }

    #[inline(never)]
    pub fn touch(&mut self) {
        for w in self.0.iter_mut().step_by(8) {
            *w = w.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1);
        }
        std::hint::black_box(&mut self.0);
    }
}

/// Which part a `dp-lab peer` process plays.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum PeerRole {
    /// Echoes every forward sample on the reply channel.
    Echo,
    /// Polls an input that stays empty until the stop sample.
    Idle,
}

impl PeerRole {
    fn name(self) -> &'static str {
        match self {
            PeerRole::Echo => "echo",
            PeerRole::Idle => "idle",
        }
    }
}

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
    pub extra: Extra,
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
    let peer = std::env::current_exe().context("finding this program (the ping-pong's peer)")?;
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
    let (idle_ps, _idle_ev) = create(IDLE)?;
    let out = Out::<T>::open(&node, ch)?;
    let inp = In::<T>::open(&node, REPLY, true)?;
    let stop = Out::<T>::open(&node, IDLE)?;
    let total = o.warmup + o.round_trips;
    let mut children: Vec<Child> = Vec::new();
    let r = (|| -> Result<PingPongResult> {
        if let Extra::IdlePollers { n } = o.extra {
            for _ in 0..n {
                children.push(spawn_peer(o, ipc, peer, total, PeerRole::Idle)?);
            }
            wait_ready(&mut children, &|| idle_ps.dynamic_config().number_of_subscribers() >= n)?;
        }
        children.push(spawn_peer(o, ipc, peer, total, PeerRole::Echo)?);
        // The echo's ports: subscriber and listener on the forward channel, publisher and
        // notifier on the reply channel.
        wait_ready(&mut children, &|| {
            fwd_ps.dynamic_config().number_of_subscribers() >= 1
                && fwd_ev.dynamic_config().number_of_listeners() >= 1
                && back_ps.dynamic_config().number_of_publishers() >= 1
                && back_ev.dynamic_config().number_of_notifiers() >= 1
        })?;
        out.update_connections()?;
        stop.update_connections()?;
        let r = measure(o, &out, &inp, &mut children)?;
        stop.send(T::probe(total))?;
        wait_exit(&mut children)?;
        Ok(r)
    })();
    for c in children.iter_mut() {
        if r.is_err() {
            dp_transport::sys::send_signal(c.id(), libc::SIGKILL);
        }
        let _ = c.wait();
    }
    r
}

/// The bytes each side touches before its send ([`Work`]).
fn work_kb(o: &PingPongOptions) -> usize {
    match o.extra {
        Extra::Work { kb } => kb,
        _ => 0,
    }
}

/// Starts a peer in `role` for `total` samples.
fn spawn_peer(o: &PingPongOptions, ipc: &RunIpc, peer: &Path, total: u64, role: PeerRole) -> Result<Child> {
    let mut cmd = Command::new(peer);
    cmd.arg("peer")
        .arg("--ipc-prefix")
        .arg(ipc.prefix())
        .arg("--ipc-root")
        .arg(ipc.root())
        .arg("--payload")
        .arg(o.payload.name())
        .arg("--role")
        .arg(role.name())
        .arg("--count")
        .arg(total.to_string())
        .arg("--waiting")
        .arg(o.waiting.name())
        .arg("--spin-us")
        .arg(o.spin_us.to_string())
        .arg("--work-kb")
        .arg(work_kb(o).to_string())
        .stdin(Stdio::null());
    spawn_bound_to_parent(&mut cmd).with_context(|| format!("starting {}", peer.display()))
}

/// Waits until `ready()`, naming a peer that died meanwhile.
fn wait_ready(children: &mut [Child], ready: &dyn Fn() -> bool) -> Result<()> {
    let t0 = Instant::now();
    while !ready() {
        for c in children.iter_mut() {
            if let Some(st) = c.try_wait()? {
                bail!("{PEER} {} before it was ready", dp_transport::sys::describe_exit(&st));
            }
        }
        if t0.elapsed() > PEER_READY_TIMEOUT {
            bail!("{PEER} created no ports within {} s", PEER_READY_TIMEOUT.as_secs());
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    Ok(())
}

/// The warm-up and the measured round trips, with the variant's sleep and work before each send.
fn measure<T: Probe + Stamped>(
    o: &PingPongOptions,
    out: &Out<T>,
    inp: &In<T>,
    children: &mut [Child],
) -> Result<PingPongResult> {
    let ws = waitset(SignalHandlingMode::Disabled)?;
    let att = Attached::new(&ws, &[inp.listener().expect("wakes")])?;
    let poll = Poll::of(o.waiting, o.spin_us);
    let mut work = Work::new(work_kb(o));
    let (mut one_way, mut delivery, mut forward) = (histogram(), histogram(), histogram());
    let mut measured_from = Instant::now();
    for i in 0..o.warmup + o.round_trips {
        if i == o.warmup {
            measured_from = Instant::now();
        }
        if let Extra::Cold { interval_ms } = o.extra {
            std::thread::sleep(Duration::from_millis(interval_ms));
        }
        work.touch();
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
                for c in children.iter_mut() {
                    if let Some(st) = c.try_wait()? {
                        bail!("{PEER} {} after {i} round trips", dp_transport::sys::describe_exit(&st));
                    }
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

/// Every peer leaves after its last sample (the idle ones after the stop sample).
fn wait_exit(children: &mut [Child]) -> Result<()> {
    let t1 = Instant::now();
    for c in children.iter_mut() {
        loop {
            if let Some(st) = c.try_wait()? {
                if !st.success() {
                    bail!("{PEER} {}", dp_transport::sys::describe_exit(&st));
                }
                break;
            }
            if t1.elapsed() > Duration::from_secs(5) {
                bail!("{PEER} did not leave after the last sample");
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    }
    Ok(())
}

/// The peer's command line (`dp-lab peer ...`, given by [`ping_pong`]).
#[derive(clap::Args, Debug)]
pub struct PeerArgs {
    #[arg(long)]
    pub ipc_prefix: String,
    #[arg(long)]
    pub ipc_root: PathBuf,
    #[arg(long, value_enum)]
    pub payload: Payload,
    #[arg(long, value_enum, default_value = "echo")]
    pub role: PeerRole,
    /// Samples to echo before leaving.
    #[arg(long)]
    pub count: u64,
    #[arg(long, value_enum, default_value = "block")]
    pub waiting: Waiting,
    #[arg(long, default_value_t = 50)]
    pub spin_us: u64,
    /// KB of its own memory the echo touches before each reply ([`Work`]).
    #[arg(long, default_value_t = 0)]
    pub work_kb: usize,
}

/// The peer: echoes (or idles) until its count.
pub fn peer_main(a: &PeerArgs) -> Result<()> {
    match a.payload {
        Payload::Truth => echo::<Truth>(a),
        Payload::Meas => echo::<Meas>(a),
        Payload::Est => echo::<Est>(a),
        Payload::Ctl => echo::<Ctl>(a),
    }
}

fn echo<T: Probe + Stamped>(a: &PeerArgs) -> Result<()> {
    let ipc = RunIpc::from_parts(&a.ipc_prefix, &a.ipc_root)?;
    let node = node(
        &ipc,
        &format!("dp-bench-{}", a.role.name()),
        SignalHandlingMode::Disabled,
    )?;
    let inp = match a.role {
        PeerRole::Echo => In::<T>::open(&node, a.payload.channel(), true)?,
        PeerRole::Idle => In::<T>::open(&node, IDLE, true)?,
    };
    let out = match a.role {
        PeerRole::Echo => Some(Out::<T>::open(&node, REPLY)?),
        PeerRole::Idle => None,
    };
    let ws = waitset(SignalHandlingMode::Disabled)?;
    let att = Attached::new(&ws, &[inp.listener().expect("wakes")])?;
    let poll = Poll::of(a.waiting, a.spin_us);
    let count = if a.role == PeerRole::Idle { 1 } else { a.count };
    let mut work = Work::new(a.work_kb);
    let mut k = 0u64;
    let mut idle = Duration::ZERO;
    while k < count {
        let mut got = false;
        while let Some(m) = inp.next()? {
            if a.role != PeerRole::Idle && m.tick() != k {
                bail!("expected sample {k}, received {}", m.tick());
            }
            if let Some(out) = &out {
                work.touch();
                out.send_stamped(m)?;
            }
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
            // An idle poller waits as long as the ping-pong lasts (it dies with its parent).
            if a.role != PeerRole::Idle && idle >= REPLY_TIMEOUT {
                bail!("no sample {k} within {} s", REPLY_TIMEOUT.as_secs());
            }
        }
    }
    Ok(())
}
