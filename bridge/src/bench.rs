//! `dp-bridge bench`: the latency of a bridged hop against a raw Zenoh ping-pong of the same
//! payloads on the same link.
//!
//! Two iceoryx2 domains of one run on this machine (two roots, as on two hosts) and two bridges
//! joined over loopback (`tcp/` with user/password, or `quic/` with mutual TLS: the same config
//! files `dp-bridge certs` writes). A process on domain A sends `Truth` (960 bytes) on
//! `dp/truth`; bridge A carries it to Zenoh, bridge B into domain B, where an echo answers each
//! with a `Command` (152 bytes) on `dp/command`, carried back the same way. Each hop is timed
//! one way from the sender's `CLOCK_MONOTONIC` stamp to the receiver's wake-up (one clock: one
//! machine), ping-pong paced (one sample in flight, as in lockstep).
//!
//! The baseline is the same exchange with plain Zenoh: two sessions with the same config,
//! publishers of the same QoS (blocking, real-time, express), payloads of the same sizes, and
//! the receivers waiting on Zenoh's default subscriber channel.

use crate::{Bridge, BridgeConfig};
use crate::{certs, keys, wire};
use anyhow::{Context, Result, anyhow, bail};
use dp_msgs::{Channel, Ctl, Truth};
use dp_transport::RunIpc;
use dp_transport::ports::{In, Out, Services, Svc, node};
use dp_transport::wait::{Attached, Wake, waitset};
use hdrhistogram::Histogram;
use iceoryx2::prelude::*;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
use zenoh::Wait;
use zenoh::qos::{CongestionControl, Priority};

#[derive(Debug, Clone)]
pub struct BenchOptions {
    /// Timed round trips.
    pub samples: usize,
    /// Untimed round trips first.
    pub warmup: usize,
    /// `quic/` with mutual TLS instead of `tcp/` with user/password.
    pub tls: bool,
    /// The bridges write into iceoryx2 from Zenoh's callback ([`BridgeConfig::direct`]);
    /// false: through the queue and the bridge's thread.
    pub direct: bool,
}

impl Default for BenchOptions {
    fn default() -> Self {
        Self {
            samples: 5000,
            warmup: 500,
            tls: false,
            direct: true,
        }
    }
}

/// One hop's one-way latency.
#[derive(Debug, Clone, Serialize)]
pub struct HopStats {
    pub hop: String,
    pub bytes: usize,
    pub n: u64,
    pub p50_us: f64,
    pub p99_us: f64,
    pub max_us: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct BenchReport {
    pub link: String,
    pub samples: usize,
    /// Truth A → B, Command B → A, and the round trip, through the bridges.
    pub bridged: Vec<HopStats>,
    /// The same with plain Zenoh.
    pub raw: Vec<HopStats>,
}

impl BenchReport {
    /// bridged / raw of each hop: (p50 ratio, p99 ratio).
    pub fn ratios(&self) -> Vec<(String, f64, f64)> {
        self.bridged
            .iter()
            .zip(&self.raw)
            .map(|(b, r)| (b.hop.clone(), b.p50_us / r.p50_us, b.p99_us / r.p99_us))
            .collect()
    }

    pub fn markdown(&self) -> String {
        let mut s = format!(
            "dp-bridge bench: {} round trips over {}, one sample in flight\n\n\
             | hop | bytes | bridged p50 (µs) | bridged p99 (µs) | raw Zenoh p50 (µs) | raw Zenoh p99 (µs) | p50 ratio | p99 ratio |\n\
             |---|---|---|---|---|---|---|---|\n",
            self.samples, self.link
        );
        for ((b, r), (_, q50, q99)) in self.bridged.iter().zip(&self.raw).zip(self.ratios()) {
            s.push_str(&format!(
                "| {} | {} | {:.1} | {:.1} | {:.1} | {:.1} | {:.2} | {:.2} |\n",
                b.hop, b.bytes, b.p50_us, b.p99_us, r.p50_us, r.p99_us, q50, q99
            ));
        }
        s
    }
}

fn histogram() -> Histogram<u64> {
    Histogram::new_with_bounds(1, 60_000_000_000, 3).expect("valid histogram bounds")
}

fn stats(hop: &str, bytes: usize, h: &Histogram<u64>) -> HopStats {
    HopStats {
        hop: hop.into(),
        bytes,
        n: h.len(),
        p50_us: h.value_at_quantile(0.5) as f64 / 1e3,
        p99_us: h.value_at_quantile(0.99) as f64 / 1e3,
        max_us: h.max() as f64 / 1e3,
    }
}

/// A free TCP port on loopback (bound once and released).
pub fn free_port() -> Result<u16> {
    let l = std::net::TcpListener::bind("127.0.0.1:0").context("binding a loopback port")?;
    Ok(l.local_addr()?.port())
}

/// A Zenoh config from `file` with its endpoints replaced by `listen` and `connect`.
pub fn config_with(file: &Path, listen: &[String], connect: &[String]) -> Result<zenoh::Config> {
    let mut z = zenoh::Config::from_file(file).map_err(|e| anyhow!("reading {}: {e}", file.display()))?;
    z.insert_json5("listen/endpoints", &serde_json::to_string(listen)?)
        .map_err(|e| anyhow!("{e}"))?;
    z.insert_json5("connect/endpoints", &serde_json::to_string(connect)?)
        .map_err(|e| anyhow!("{e}"))?;
    Ok(z)
}

/// Two bridged iceoryx2 domains of one run on this machine (what the tests and the bench use).
pub struct Pair {
    pub run: String,
    pub a: RunIpc,
    pub b: RunIpc,
    /// The run's services in each domain, as the launcher creates them.
    _services: Vec<(Node<Svc>, Services)>,
}

impl Pair {
    /// Two fresh domains `<run>-a` and `<run>-b` with every service of a run created.
    pub fn new(run: &str) -> Result<Self> {
        let a = RunIpc::for_run(&format!("{run}-a"))?;
        let b = RunIpc::for_run(&format!("{run}-b"))?;
        let mut services = Vec::new();
        for ipc in [&a, &b] {
            ipc.remove_leftovers()?;
            let n = node(ipc, "dp-bench-launcher", SignalHandlingMode::Disabled)?;
            let s = Services::create(&n)?;
            services.push((n, s));
        }
        Ok(Self {
            run: run.to_string(),
            a,
            b,
            _services: services,
        })
    }
}

impl Drop for Pair {
    fn drop(&mut self) {
        self._services.clear();
        let _ = self.a.remove_leftovers();
        let _ = self.b.remove_leftovers();
    }
}

/// Starts the listening and the connecting bridge together (each waits for the other).
pub fn start_pair(a: BridgeConfig, b: BridgeConfig) -> Result<(Bridge, Bridge)> {
    let ta = std::thread::spawn(move || Bridge::start(a));
    std::thread::sleep(Duration::from_millis(100));
    let rb = Bridge::start(b);
    let ra = ta.join().map_err(|_| anyhow!("bridge A's start panicked"))?;
    Ok((ra.context("bridge A")?, rb.context("bridge B")?))
}

/// A payload of plain data with every byte set from `seed` (tests and bench).
pub fn pattern<T: wire::Payload>(ch: Channel, seed: u64) -> T {
    let n = std::mem::size_of::<T>();
    let bytes: Vec<u8> = (0..n)
        .map(|i| (seed.wrapping_mul(31).wrapping_add(i as u64 * 7) % 251) as u8)
        .collect();
    wire::from_bytes(ch, &bytes).expect("a payload of plain data takes any bytes")
}

struct Dir(PathBuf);
impl Drop for Dir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// The bridges' link lease in the bench.
const BENCH_LEASE: Duration = Duration::from_secs(5);

/// Runs the benchmark (about `2 × samples` round trips).
pub fn run(opts: &BenchOptions) -> Result<BenchReport> {
    crate::log::init();
    let tag = format!("bzb{}", std::process::id());
    let dir = Dir(std::env::temp_dir().join(format!("dp-bridge-bench-{}", std::process::id())));
    let proto = if opts.tls { "quic" } else { "tcp" };
    let set = certs::write(&dir.0, &certs::default_names(), &format!("{proto}/127.0.0.1:0"))?;
    let (lfile, cfile) = if opts.tls {
        (&set.listen, &set.connect)
    } else {
        (&set.listen_tcp, &set.connect_tcp)
    };
    let link = format!(
        "{proto}/127.0.0.1 ({}; into iceoryx2 {})",
        if opts.tls {
            "mutual TLS + user/password"
        } else {
            "user/password"
        },
        if opts.direct {
            "from Zenoh's callback"
        } else {
            "through the bridge's queue and thread"
        }
    );

    // Bridged.
    let pair = Pair::new(&tag)?;
    let ep = format!("{proto}/127.0.0.1:{}", free_port()?);
    let mut a = BridgeConfig::with_zenoh(
        &tag,
        pair.a.clone(),
        config_with(lfile, std::slice::from_ref(&ep), &[])?,
        "listen",
    );
    a.to_zenoh = vec![Channel::Truth];
    a.from_zenoh = vec![Channel::Ctl];
    a.label = "bench-a".into();
    a.direct = opts.direct;
    let mut b = BridgeConfig::with_zenoh(&tag, pair.b.clone(), config_with(cfile, &[], &[ep])?, "connect");
    b.to_zenoh = vec![Channel::Ctl];
    b.from_zenoh = vec![Channel::Truth];
    b.label = "bench-b".into();
    b.direct = opts.direct;
    // The bench measures latency, not fault detection: a lease of seconds instead of the
    // bridge's 800 ms, so that a keep-alive held up on a loaded machine cannot end it. (The
    // peers lost in earlier loaded runs over tls/, 1 in 10 at load 6, were most likely Zenoh's
    // tls/ race rather than the lease: see dp_bridge::auth.)
    a.lease = BENCH_LEASE;
    b.lease = BENCH_LEASE;
    let (ba, bb) = start_pair(a, b)?;
    let bridged = bridged_pingpong(&pair, opts)?;
    if let Some(f) = ba.health().fault.or(bb.health().fault) {
        bail!("a bridge failed during the bench: {f}");
    }
    drop((ba, bb));
    drop(pair);

    // Raw Zenoh on the same kind of link, with the same config files.
    let ep = format!("{proto}/127.0.0.1:{}", free_port()?);
    let raw = raw_pingpong(
        &tag,
        config_with(lfile, std::slice::from_ref(&ep), &[])?,
        config_with(cfile, &[], &[ep])?,
        opts,
    )?;
    Ok(BenchReport {
        link,
        samples: opts.samples,
        bridged,
        raw,
    })
}

fn bridged_pingpong(pair: &Pair, opts: &BenchOptions) -> Result<Vec<HopStats>> {
    let total = (opts.samples + opts.warmup) as u64;
    let warm = opts.warmup as u64;
    let b = pair.b.clone();
    let (ready_tx, ready_rx) = std::sync::mpsc::sync_channel::<Result<()>>(1);
    let echo = std::thread::spawn(move || -> Result<Histogram<u64>> {
        let run = || -> Result<Histogram<u64>> {
            let n = node(&b, "dp-bench-echo", SignalHandlingMode::Disabled)?;
            let truth = In::<Truth>::open(&n, Channel::Truth, true)?;
            let ctl = Out::<Ctl>::open(&n, Channel::Ctl)?;
            let ws = waitset(SignalHandlingMode::Disabled)?;
            let att = Attached::new(&ws, &[truth.listener().expect("listener")])?;
            let _ = ready_tx.send(Ok(()));
            let mut h = histogram();
            let mut seen = 0u64;
            let mut reply: Ctl = pattern(Channel::Ctl, 1);
            while seen < total {
                if att.wait(Some(Duration::from_secs(10)))? == Wake::Timeout {
                    bail!("the echo heard nothing for 10 s after {seen} samples");
                }
                while let Some(t) = truth.next()? {
                    let now = dp_msgs::monotonic_ns();
                    if t.tick >= warm {
                        h.record(now.saturating_sub(t.stamp_ns).max(1))?;
                    }
                    reply.tick = t.tick;
                    ctl.send_stamped(reply)?;
                    seen += 1;
                }
            }
            Ok(h)
        };
        let r = run();
        if let Err(e) = &r {
            let _ = ready_tx.send(Err(anyhow!("{e:#}")));
        }
        r
    });
    ready_rx.recv().map_err(|_| anyhow!("the echo ended at start"))??;
    let n = node(&pair.a, "dp-bench-ping", SignalHandlingMode::Disabled)?;
    let truth = Out::<Truth>::open(&n, Channel::Truth)?;
    let ctl = In::<Ctl>::open(&n, Channel::Ctl, true)?;
    let ws = waitset(SignalHandlingMode::Disabled)?;
    let att = Attached::new(&ws, &[ctl.listener().expect("listener")])?;
    let (mut back, mut rtt) = (histogram(), histogram());
    let mut ping: Truth = pattern(Channel::Truth, 2);
    for k in 0..total {
        ping.tick = k;
        let sent = truth.send_stamped(ping)?;
        let c = loop {
            if let Some(c) = ctl.next()? {
                break c;
            }
            if att.wait(Some(Duration::from_secs(10)))? == Wake::Timeout {
                bail!("no command back for tick {k} within 10 s");
            }
        };
        let now = dp_msgs::monotonic_ns();
        if c.tick != k {
            bail!("command of tick {} came back for tick {k}", c.tick);
        }
        if k >= warm {
            back.record(now.saturating_sub(c.stamp_ns).max(1))?;
            rtt.record(now.saturating_sub(sent).max(1))?;
        }
    }
    let fwd = echo.join().map_err(|_| anyhow!("the echo panicked"))??;
    Ok(vec![
        stats("dp/truth A → B", std::mem::size_of::<Truth>(), &fwd),
        stats("dp/command B → A", std::mem::size_of::<Ctl>(), &back),
        stats("round trip", 0, &rtt),
    ])
}

fn wait_matching(p: &zenoh::pubsub::Publisher<'_>) -> Result<()> {
    let until = Instant::now() + Duration::from_secs(10);
    while !p.matching_status().wait().map_err(|e| anyhow!("{e}"))?.matching() {
        if Instant::now() > until {
            bail!("no subscriber of {} within 10 s", p.key_expr());
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    Ok(())
}

/// A Zenoh session of the raw ping-pong: the file's configuration with the bench's lease and
/// no multicast scouting.
fn raw_session(mut z: zenoh::Config) -> Result<zenoh::Session> {
    for (k, v) in [
        ("scouting/multicast/enabled", "false"),
        ("transport/link/tx/lease", &BENCH_LEASE.as_millis().to_string()),
        ("transport/link/tx/keep_alive", "4"),
    ] {
        z.insert_json5(k, v).map_err(|e| anyhow!("{e}"))?;
    }
    zenoh::open(z).wait().map_err(|e| anyhow!("{e}"))
}

/// Writes `tick` and the send stamp at bytes 0 and 8 (the payloads' layout); returns the stamp.
fn stamp_into(buf: &mut [u8], tick: u64) -> u64 {
    let now = dp_msgs::monotonic_ns();
    buf[0..8].copy_from_slice(&tick.to_ne_bytes());
    buf[8..16].copy_from_slice(&now.to_ne_bytes());
    now
}

/// The next raw sample within 10 s: (tick, send stamp, receive time).
fn recv_raw(
    sub: &zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>,
    what: &str,
) -> Result<(u64, u64, u64)> {
    let s = sub
        .recv_timeout(Duration::from_secs(10))
        .map_err(|e| anyhow!("{e}"))?
        .ok_or_else(|| anyhow!("no {what} within 10 s"))?;
    let now = dp_msgs::monotonic_ns();
    let b = s.payload().to_bytes();
    let word = |i: usize| u64::from_ne_bytes(b[i..i + 8].try_into().expect("8 bytes"));
    Ok((word(0), word(8), now))
}

/// B's side: answers each of `total` pings with a `reply_size`-byte pong; the one-way times of
/// the pings after `warm`.
fn raw_echo(
    ping_sub: zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>,
    pong_pub: zenoh::pubsub::Publisher<'static>,
    total: u64,
    warm: u64,
    reply_size: usize,
) -> Result<Histogram<u64>> {
    let mut h = histogram();
    let mut reply = vec![3u8; reply_size];
    for _ in 0..total {
        let (tick, stamp, now) = recv_raw(&ping_sub, "raw ping")?;
        if tick >= warm {
            h.record(now.saturating_sub(stamp).max(1))?;
        }
        stamp_into(&mut reply, tick);
        pong_pub.put(reply.clone()).wait().map_err(|e| anyhow!("{e}"))?;
    }
    Ok(h)
}

fn raw_pingpong(
    run: &str,
    listen: zenoh::Config,
    connect: zenoh::Config,
    opts: &BenchOptions,
) -> Result<Vec<HopStats>> {
    let ping_key = format!("dp/{run}/raw-ping");
    let pong_key = format!("dp/{run}/raw-pong");
    keys::check_run_name(run)?;
    let zerr = |e: zenoh::Error| anyhow!("{e}");
    let p = raw_session(listen)?;
    let q = raw_session(connect)?;
    let qos = |s: &zenoh::Session, k: &str| {
        s.declare_publisher(k.to_string())
            .congestion_control(CongestionControl::Block)
            .priority(Priority::RealTime)
            .express(true)
            .wait()
            .map_err(zerr)
    };
    let ping_sub = q.declare_subscriber(ping_key.clone()).wait().map_err(zerr)?;
    let pong_pub = qos(&q, &pong_key)?;
    let pong_sub = p.declare_subscriber(pong_key.clone()).wait().map_err(zerr)?;
    let ping_pub = qos(&p, &ping_key)?;
    wait_matching(&ping_pub)?;
    wait_matching(&pong_pub)?;
    let total = (opts.samples + opts.warmup) as u64;
    let warm = opts.warmup as u64;
    let (tsize, csize) = (std::mem::size_of::<Truth>(), std::mem::size_of::<Ctl>());
    let echo = std::thread::spawn(move || raw_echo(ping_sub, pong_pub, total, warm, csize));
    let (mut back, mut rtt) = (histogram(), histogram());
    let mut ping = vec![5u8; tsize];
    for k in 0..total {
        let sent = stamp_into(&mut ping, k);
        ping_pub.put(ping.clone()).wait().map_err(zerr)?;
        let (tick, stamp, now) = recv_raw(&pong_sub, &format!("raw pong for {k}"))?;
        if tick != k {
            bail!("raw pong of {tick} came back for {k}");
        }
        if k >= warm {
            back.record(now.saturating_sub(stamp).max(1))?;
            rtt.record(now.saturating_sub(sent).max(1))?;
        }
    }
    let fwd = echo.join().map_err(|_| anyhow!("the raw echo panicked"))??;
    let _ = q.close().wait();
    let _ = p.close().wait();
    Ok(vec![
        stats("dp/truth A → B", tsize, &fwd),
        stats("dp/command B → A", csize, &back),
        stats("round trip", 0, &rtt),
    ])
}
