//! `dp bench`: the pipeline's latencies next to a raw iceoryx2 ping-pong baseline (and, with
//! `--throughput`, whole-scenario throughput of `dp simulate` and `dp run`), in one invocation.
//!
//! 1. The ping-pong baseline, first half: for each hop's payload (Truth, Meas, Est, Ctl) a
//!    ping-pong between this process and `dp-pingpong` with the pipeline's QoS helper, ports,
//!    waiting mode and pinning, in its own run prefix (`dp_<NAME>-pp-<payload>.`, removed
//!    afterwards); one-way = round trip / 2 ([`dp_pipeline::bench`]).
//! 2. The pipeline in lockstep on the scenario (`dp_pipeline::launch`, run `<NAME>`), whose
//!    processes publish their latency histograms (latency.json).
//! 3. The second half of the ping-pong round trips (the two halves are merged, so a change of
//!    the machine's load during the pipeline run affects both sides alike).
//! 4. With `--throughput`: the whole scenario in `dp simulate` (in this process) and `dp run`.
//!
//! Writes bench.md, bench.json and latency.png into `--out` (the pipeline's own files go to
//! `<out>/pipeline/`, the throughput runs' to `<out>/throughput/`).

use anyhow::{Context, Result, anyhow, bail};
use dp_config::ScenarioBundle;
use dp_config::data::DataDir;
use dp_model::plant::VesselData;
use dp_msgs::LatencySource;
use dp_pipeline::bench::{Extra, Payload, PingPongOptions, Stats, ping_pong};
use dp_pipeline::launcher::{LaunchOptions, launch};
use dp_pipeline::{Mode, Waiting};
use dp_transport::latency::{ALL_SOURCES, histogram, source_key, source_meaning};
use hdrhistogram::Histogram;
use serde_json::json;
use std::path::{Path, PathBuf};
use std::time::{Instant, SystemTime, UNIX_EPOCH};

/// The target: every hop within this factor of the ping-pong baseline (p50 and p99).
pub const TARGET_RATIO: f64 = 1.5;
/// Longest `--name`: the ping-pong runs append `-pp-truth`, and a run name of more than 24
/// characters makes the listeners' socket paths too long (iceoryx2 `ResourceCreationFailed`).
const MAX_NAME: usize = 15;

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum BenchMode {
    /// Every process blocks in its WaitSet until the input's event arrives (`dp run`'s default).
    Blocking,
    /// Every process busy-polls its input (`dp run --waiting spin`, or spin-then-block with
    /// --spin-us); the baseline polls the same way.
    Spin,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Pin {
    On,
    Off,
}

#[derive(clap::Args)]
pub struct Args {
    /// Scenario file (TOML); relative paths also resolve from the repository root.
    #[arg(default_value = "sea_state_2")]
    scenario: PathBuf,
    /// blocking: WaitSet wake-ups (pinned to one CPU with --pin on); spin: busy-polling (unpinned).
    #[arg(long, value_enum, default_value = "blocking")]
    mode: BenchMode,
    /// Output directory (created if missing).
    #[arg(long, default_value = "out/bench")]
    out: PathBuf,
    /// Simulated seconds of the pipeline run (10 ticks per second in the shipped scenarios).
    #[arg(long, default_value_t = 900.0)]
    duration: f64,
    /// S-175 data directory to use instead of the built-in data (default: $DP_DATA_DIR, else built in).
    #[arg(long)]
    data_dir: Option<PathBuf>,
    /// Measured ping-pong round trips per payload (half before, half after the pipeline run).
    #[arg(long, default_value_t = 20_000)]
    round_trips: u64,
    /// Blocking mode: put the pipeline and the ping-pong on one CPU (as `dp run --pin on`).
    #[arg(long, value_enum, default_value = "on")]
    pin: Pin,
    /// Spin mode: poll for this many µs and then block (spin-then-block) instead of polling
    /// without a budget (--waiting spin).
    #[arg(long)]
    spin_us: Option<u64>,
    /// Also run the whole scenario in `dp simulate` and `dp run` (lockstep, this mode) and
    /// report simulated seconds per wall-clock second.
    #[arg(long)]
    throughput: bool,
    /// Simulated seconds of the throughput runs (default: the scenario's).
    #[arg(long)]
    throughput_duration: Option<f64>,
    /// Run name: iceoryx2 prefixes dp_<NAME>. (pipeline), dp_<NAME>-pp-<payload>. (ping-pong),
    /// dp_<NAME>-tp. (throughput run); at most 15 characters. Default: bench<PID>.
    #[arg(long)]
    name: Option<String>,
    /// Experiment: run the launcher (the recorder) at this much higher nice value than the
    /// processes while it supervises (0: as `dp run`).
    #[arg(long, default_value_t = 0, allow_negative_numbers = true)]
    recorder_nice: i32,
    /// Skip latency.png.
    #[arg(long)]
    no_plots: bool,
    /// Let an outside program take a role of the pipeline run, as `dp run --exec` (e.g.
    /// observer='python3 clients/python/examples/observer.py'). The hops it receives on are
    /// not measured unless it publishes latency histograms; the hop it sends on is, by the
    /// Rust stage that receives it.
    #[arg(long = "exec", value_name = "ROLE=COMMAND")]
    exec: Vec<String>,
}

/// The four hops: pipeline source and the payload that travels on it.
const HOPS: [(LatencySource, Payload); 4] = [
    (LatencySource::TruthChannel, Payload::Truth),
    (LatencySource::MeasChannel, Payload::Meas),
    (LatencySource::EstChannel, Payload::Est),
    (LatencySource::CtlChannel, Payload::Ctl),
];

fn us(ns: u64) -> f64 {
    ns as f64 / 1e3
}

/// The machine, for the record.
struct Machine {
    cpu_model: String,
    cores: usize,
    allowed_cpus: Vec<usize>,
    mhz: Option<f64>,
    kernel: String,
}

fn machine() -> Machine {
    let info = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
    let field = |name: &str| {
        info.lines()
            .find(|l| l.starts_with(name))
            .and_then(|l| l.split_once(':'))
            .map(|(_, v)| v.trim().to_string())
    };
    Machine {
        cpu_model: field("model name").unwrap_or_else(|| "unknown".into()),
        cores: info.lines().filter(|l| l.starts_with("processor")).count(),
        allowed_cpus: dp_transport::sys::allowed_cpus(),
        mhz: field("cpu MHz").and_then(|v| v.parse().ok()),
        kernel: std::fs::read_to_string("/proc/sys/kernel/osrelease")
            .map(|s| s.trim().to_string())
            .unwrap_or_default(),
    }
}

/// The 1-, 5- and 15-minute load averages.
fn loadavg() -> [f64; 3] {
    let s = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    let mut v = s.split_whitespace().map(|x| x.parse().unwrap_or(f64::NAN));
    [
        v.next().unwrap_or(f64::NAN),
        v.next().unwrap_or(f64::NAN),
        v.next().unwrap_or(f64::NAN),
    ]
}

/// UTC date and time now, "YYYY-MM-DD HH:MM:SS UTC".
fn utc_now() -> String {
    let secs = SystemTime::now().duration_since(UNIX_EPOCH).map_or(0, |d| d.as_secs()) as i64;
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    // Civil date from days since 1970-01-01 (H. Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02} {:02}:{:02}:{:02} UTC",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

/// The pipeline's waiting mode for a bench mode.
fn waiting(mode: BenchMode, spin_us: Option<u64>) -> (Waiting, u64) {
    match (mode, spin_us) {
        (BenchMode::Blocking, _) => (Waiting::Block, 0),
        (BenchMode::Spin, None) => (Waiting::Spin, 0),
        (BenchMode::Spin, Some(n)) => (Waiting::SpinThenBlock, n),
    }
}

/// One lockstep `dp run` with this bench's options; restores this process's CPU affinity.
fn run_pipeline(
    scenario: &Path,
    out: &Path,
    duration: Option<f64>,
    a: &Args,
    name: &str,
) -> Result<(dp_pipeline::Outcome, f64)> {
    let (w, spin_us) = waiting(a.mode, a.spin_us);
    let opts = LaunchOptions {
        scenario: scenario.to_path_buf(),
        gains: None,
        out: out.to_path_buf(),
        mode: Mode::Lockstep,
        speed: 1.0,
        seed: None,
        duration,
        data_dir: a.data_dir.clone(),
        name: Some(name.to_string()),
        plots: false,
        waiting: w,
        spin_us,
        fail: None,
        bin_dir: None,
        pin: a.pin == Pin::On,
        recorder_nice: a.recorder_nice,
        exec: a
            .exec
            .iter()
            .map(|e| dp_pipeline::launcher::parse_exec(e))
            .collect::<Result<_>>()?,
    };
    let saved = dp_transport::sys::allowed_cpus();
    let t0 = Instant::now();
    let r = launch(&opts, &mut |_, _| {});
    let wall = t0.elapsed().as_secs_f64();
    if !saved.is_empty() {
        let _ = dp_transport::sys::pin_self(&saved);
    }
    let o = r?;
    if let Some(e) = &o.error {
        bail!("the pipeline run {name:?} failed: {e}");
    }
    if !o.leftovers.is_empty() {
        bail!(
            "the pipeline run {name:?} left iceoryx2 files: {}",
            o.leftovers
                .iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    Ok((o, wall))
}

/// The ping-pong of every entry of `acc`, `round_trips` each; adds to the entries.
fn ping_all(a: &Args, name: &str, round_trips: u64, acc: &mut [PpAcc]) -> Result<()> {
    let (w, spin_us) = waiting(a.mode, a.spin_us);
    // Pinned like the pipeline: `dp run` pins only when its processes block.
    let cpu = (a.pin == Pin::On && w == Waiting::Block)
        .then(|| dp_transport::sys::allowed_cpus().last().copied())
        .flatten();
    for acc in acc.iter_mut() {
        let o = PingPongOptions {
            payload: acc.payload,
            round_trips,
            warmup: (round_trips / 10).clamp(1, 1000),
            waiting: w,
            spin_us,
            cpu,
            name: format!("{name}-{}-{}", acc.tag(), acc.payload.name()),
            bin_dir: None,
            extra: acc.extra,
        };
        let r = ping_pong(&o).with_context(|| format!("the {} ping-pong", acc.label()))?;
        if !r.leftovers.is_empty() {
            bail!(
                "the {} ping-pong left iceoryx2 files: {:?}",
                acc.payload.name(),
                r.leftovers
            );
        }
        acc.one_way.add(&r.one_way).map_err(|e| anyhow!("{e:?}"))?;
        acc.delivery.add(&r.delivery).map_err(|e| anyhow!("{e:?}"))?;
        acc.forward.add(&r.forward).map_err(|e| anyhow!("{e:?}"))?;
        acc.seconds += r.seconds;
        acc.cpu = cpu;
    }
    Ok(())
}

/// A payload's ping-pong (over both halves for the baseline).
struct PpAcc {
    payload: Payload,
    extra: Extra,
    one_way: Histogram<u64>,
    delivery: Histogram<u64>,
    forward: Histogram<u64>,
    seconds: f64,
    cpu: Option<usize>,
}

impl PpAcc {
    fn new(payload: Payload, extra: Extra) -> Self {
        Self {
            payload,
            extra,
            one_way: histogram(),
            delivery: histogram(),
            forward: histogram(),
            seconds: 0.0,
            cpu: None,
        }
    }

    /// Run-name part: `pp` for the baseline, `dx` for a diagnostic variant.
    fn tag(&self) -> &'static str {
        if self.extra == Extra::None { "pp" } else { "dx" }
    }

    fn label(&self) -> String {
        let p = format!("{} ({} B)", self.payload.name(), self.payload.bytes());
        match self.extra {
            Extra::None => format!("baseline {p}"),
            Extra::IdlePollers { n } => format!("{p} + {n} idle pollers"),
        }
    }
}

/// CPU time (user + system, ns) of this process and of its reaped children so far.
fn cpu_ns() -> (u64, u64) {
    let get = |who| {
        // SAFETY: getrusage fills the struct.
        let mut u: libc::rusage = unsafe { std::mem::zeroed() };
        unsafe { libc::getrusage(who, &mut u) };
        let t = |tv: libc::timeval| tv.tv_sec as u64 * 1_000_000_000 + tv.tv_usec as u64 * 1000;
        t(u.ru_utime) + t(u.ru_stime)
    };
    (get(libc::RUSAGE_SELF), get(libc::RUSAGE_CHILDREN))
}

/// One hop against its baseline.
struct Hop {
    source: LatencySource,
    payload: Payload,
    pipe: Stats,
    base: Stats,
}

impl Hop {
    fn r50(&self) -> f64 {
        self.pipe.p50_ns as f64 / self.base.p50_ns.max(1) as f64
    }
    fn r99(&self) -> f64 {
        self.pipe.p99_ns as f64 / self.base.p99_ns.max(1) as f64
    }
}

struct Throughput {
    runner: &'static str,
    simulated_s: f64,
    wall_s: f64,
    loop_s: f64,
}

impl Throughput {
    fn factor(&self) -> f64 {
        self.simulated_s / self.wall_s
    }
}

pub fn run(a: Args) -> Result<()> {
    let scenario = dp_config::embedded::resolve_scenario(Some(&a.scenario)).map_err(|e| anyhow!(e))?;
    let bundle = ScenarioBundle::load(&scenario).map_err(|e| anyhow!("{e}"))?;
    dp_sim::run::check_duration("--duration", Some(a.duration)).map_err(|e| anyhow!(e))?;
    dp_sim::run::check_duration("--throughput-duration", a.throughput_duration).map_err(|e| anyhow!(e))?;
    if a.round_trips < 2 {
        bail!("--round-trips must be at least 2");
    }
    if a.throughput && !a.exec.is_empty() {
        bail!("--throughput compares dp run with dp simulate byte for byte: it cannot go with --exec");
    }
    let name = match &a.name {
        Some(n) => {
            if n.len() > MAX_NAME {
                bail!("--name may have at most {MAX_NAME} characters");
            }
            dp_transport::RunIpc::for_run(n)?;
            n.clone()
        }
        None => format!("bench{}", std::process::id()),
    };
    // Checks the data directory before anything starts.
    let dir = DataDir::resolve(a.data_dir.as_deref()).map_err(|e| anyhow!("{e}"))?;
    let data = VesselData::load(&dir, &bundle.vessel).map_err(|e| anyhow!("{e}"))?;
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let (w, spin_us) = waiting(a.mode, a.spin_us);
    let pinned = a.pin == Pin::On && w == Waiting::Block;

    let date = utc_now();
    let m = machine();
    let load_before = loadavg();
    let t_start = Instant::now();
    let mut pp: Vec<PpAcc> = Payload::ALL.iter().map(|&p| PpAcc::new(p, Extra::None)).collect();
    let first = a.round_trips / 2;
    eprintln!(
        "dp bench: ping-pong baseline ({} mode, {first} round trips per payload) ...",
        w.name()
    );
    ping_all(&a, &name, first, &mut pp)?;
    eprintln!("dp bench: pipeline, lockstep, {} s simulated ...", a.duration);
    let load_mid = loadavg();
    let cpu0 = cpu_ns();
    let (outcome, pipe_wall) = run_pipeline(&scenario, &a.out.join("pipeline"), Some(a.duration), &a, &name)?;
    let cpu1 = cpu_ns();
    let ticks = outcome.metrics.steps.max(1);
    // CPU per tick: the launcher (this process during the run, with its set-up and the
    // evaluation at the end) and the four processes together.
    let launcher_cpu_tick = (cpu1.0 - cpu0.0) / ticks;
    let procs_cpu_tick = (cpu1.1 - cpu0.1) / ticks;
    eprintln!(
        "dp bench: ping-pong baseline, second half ({} round trips per payload) ...",
        a.round_trips - first
    );
    ping_all(&a, &name, a.round_trips - first, &mut pp)?;
    // Diagnostic variants: what a hop has and the plain ping-pong has not.
    // In spin mode: the ping-pong with two more processes polling (as the pipeline has four
    // pollers on the machine's CPUs while one hop is under way).
    let mut dx: Vec<PpAcc> = match w {
        Waiting::Block => Vec::new(),
        _ => Payload::ALL
            .iter()
            .map(|&p| PpAcc::new(p, Extra::IdlePollers { n: 2 }))
            .collect(),
    };
    if !dx.is_empty() {
        eprintln!("dp bench: ping-pongs with 2 idle pollers ({first} round trips each) ...");
        ping_all(&a, &name, first, &mut dx)?;
    }
    let load_after = loadavg();
    let bench_s = t_start.elapsed().as_secs_f64();

    let mut throughput = Vec::new();
    if a.throughput {
        let td = a.throughput_duration.unwrap_or(bundle.scenario.duration_s);
        eprintln!("dp bench: throughput, dp simulate, {td} s simulated ...");
        let sim_out = a.out.join("throughput/simulate");
        let t0 = Instant::now();
        let metrics = dp_sim::run::simulate(
            &bundle,
            &data,
            &dp_sim::run::RunOptions {
                out: sim_out.clone(),
                seed: None,
                duration: Some(td),
                plots: false,
            },
            &mut |_, _| {},
        )
        .map_err(|e| anyhow!("dp simulate: {e}"))?;
        let wall = t0.elapsed().as_secs_f64();
        let simulated = metrics.steps as f64 / bundle.scenario.rates.control_hz;
        throughput.push(Throughput {
            runner: "dp simulate",
            simulated_s: simulated,
            wall_s: wall,
            loop_s: metrics.wall_clock.seconds,
        });
        eprintln!(
            "dp bench: throughput, dp run (lockstep, {}), {td} s simulated ...",
            w.name()
        );
        let run_out = a.out.join("throughput/run");
        let (o, wall) = run_pipeline(&scenario, &run_out, Some(td), &a, &format!("{name}-tp"))?;
        throughput.push(Throughput {
            runner: "dp run",
            simulated_s: o.metrics.steps as f64 / bundle.scenario.rates.control_hz,
            wall_s: wall,
            loop_s: o.metrics.wall_clock.seconds,
        });
        let same =
            std::fs::read(sim_out.join("timeseries.csv")).ok() == std::fs::read(run_out.join("timeseries.csv")).ok();
        if !same {
            bail!("the throughput runs' timeseries.csv differ (dp run must equal dp simulate in lockstep)");
        }
    }

    // Results.
    let lat = &outcome.latency;
    let pipe_stats = |s: LatencySource| lat.histogram(s).map(Stats::of);
    let mut hops = Vec::new();
    let mut unmeasured = Vec::new();
    for (s, p) in HOPS {
        let Some(pipe) = pipe_stats(s) else {
            if a.exec.is_empty() {
                bail!("the pipeline reported no {} latency", source_key(s));
            }
            // Its receiver is an outside stage that publishes no latency histograms.
            unmeasured.push(source_key(s));
            continue;
        };
        let acc = pp.iter().find(|x| x.payload == p).expect("every payload");
        hops.push(Hop {
            source: s,
            payload: p,
            pipe,
            base: Stats::of(&acc.one_way),
        });
    }
    let mode_text = match (a.mode, w) {
        (BenchMode::Blocking, _) => format!(
            "blocking (event + WaitSet), {}",
            if pinned {
                "pinned to one CPU (`--pin on`)"
            } else {
                "unpinned (`--pin off`)"
            }
        ),
        (BenchMode::Spin, Waiting::SpinThenBlock) => {
            format!("spin-then-block, {spin_us} µs poll before blocking, unpinned")
        }
        _ => "spin: busy-poll with sched_yield between polls, no budget (`--waiting spin`), unpinned".to_string(),
    };
    let mode_text = if a.recorder_nice != 0 {
        format!(
            "{mode_text}; the launcher at nice +{} while it supervises",
            a.recorder_nice
        )
    } else {
        mode_text
    };
    let command = std::env::args().collect::<Vec<_>>().join(" ");
    let md = markdown(&MdInput {
        date: &date,
        m: &m,
        loads: [load_before, load_mid, load_after],
        command: &command,
        mode_text: &mode_text,
        scenario: &scenario,
        duration: a.duration,
        ticks: outcome.metrics.steps,
        pipe_wall,
        loop_s: outcome.metrics.wall_clock.seconds,
        round_trips: a.round_trips,
        hops: &hops,
        lat,
        pp: &pp,
        dx: &dx,
        cpu_tick: (launcher_cpu_tick, procs_cpu_tick),
        throughput: &throughput,
        plot: !a.no_plots,
        bench_s,
        exec: &a.exec,
        unmeasured: &unmeasured,
    });
    let sources: serde_json::Map<String, serde_json::Value> = ALL_SOURCES
        .iter()
        .filter_map(|&s| {
            pipe_stats(s).map(|st| {
                (
                    source_key(s).to_string(),
                    json!({ "meaning": source_meaning(s), "stats": st }),
                )
            })
        })
        .collect();
    let pp_json = |x: &PpAcc| {
        json!({
            "label": x.label(),
            "payload": x.payload.name(),
            "payload_bytes": x.payload.bytes(),
            "channel": x.payload.channel().name(),
            "extra": x.extra,
            "run_prefix": format!("dp_{name}-{}-{}.", x.tag(), x.payload.name()),
            "cpu": x.cpu,
            "measured_seconds": x.seconds,
            "one_way_rtt_half": Stats::of(&x.one_way),
            "echo_delivery_stamp": Stats::of(&x.delivery),
            "forward_stamp": Stats::of(&x.forward),
        })
    };
    let baseline: serde_json::Map<String, serde_json::Value> =
        pp.iter().map(|x| (x.payload.name().to_string(), pp_json(x))).collect();
    let v = json!({
        "date": date,
        "command": command,
        "machine": {
            "cpu_model": m.cpu_model,
            "cores": m.cores,
            "allowed_cpus": m.allowed_cpus,
            "cpu_mhz": m.mhz,
            "kernel": m.kernel,
            "loadavg_before": load_before,
            "loadavg_before_pipeline": load_mid,
            "loadavg_after": load_after,
        },
        "mode": match a.mode { BenchMode::Blocking => "blocking", BenchMode::Spin => "spin" },
        "waiting": w.name(),
        "spin_us": if w == Waiting::SpinThenBlock { Some(spin_us) } else { None },
        "pinned": pinned,
        "recorder_nice": a.recorder_nice,
        "unit": "ns",
        "scenario": scenario.display().to_string(),
        "pipeline": {
            "run_prefix": format!("dp_{name}."),
            "simulated_s": a.duration,
            "ticks": outcome.metrics.steps,
            "wall_s": pipe_wall,
            "loop_s": outcome.metrics.wall_clock.seconds,
            "launcher_cpu_per_tick_ns": launcher_cpu_tick,
            "processes_cpu_per_tick_ns": procs_cpu_tick,
            "sources": sources,
        },
        "baseline": {
            "round_trips_per_payload": a.round_trips,
            "method": "ping-pong between two processes, one-way = round trip / 2; halves before and after the pipeline run, merged",
            "payloads": baseline,
        },
        "diagnostics": dx.iter().map(pp_json).collect::<Vec<_>>(),
        "hops": hops.iter().map(|h| json!({
            "source": source_key(h.source),
            "payload": h.payload.name(),
            "payload_bytes": h.payload.bytes(),
            "pipeline_p50_ns": h.pipe.p50_ns,
            "pipeline_p99_ns": h.pipe.p99_ns,
            "baseline_p50_ns": h.base.p50_ns,
            "baseline_p99_ns": h.base.p99_ns,
            "ratio_p50": h.r50(),
            "ratio_p99": h.r99(),
            "within_target_p50": h.r50() <= TARGET_RATIO,
            "within_target_p99": h.r99() <= TARGET_RATIO,
        })).collect::<Vec<_>>(),
        "target_ratio": TARGET_RATIO,
        "exec": a.exec,
        "unmeasured_hops": unmeasured,
        "throughput": throughput.iter().map(|t| json!({
            "runner": t.runner,
            "simulated_s": t.simulated_s,
            "wall_s": t.wall_s,
            "loop_s": t.loop_s,
            "simulated_s_per_wall_s": t.factor(),
        })).collect::<Vec<_>>(),
        "bench_seconds": bench_s,
    });
    if !a.no_plots {
        let all: Vec<&PpAcc> = pp.iter().chain(&dx).collect();
        plot(&a.out.join("latency.png"), lat, &all, &mode_text).map_err(|e| anyhow!(e))?;
    }
    dp_sim::run::write_atomic(&a.out.join("bench.json"), &(serde_json::to_string_pretty(&v)? + "\n"))
        .map_err(|e| anyhow!(e))?;
    dp_sim::run::write_atomic(&a.out.join("bench.md"), &md).map_err(|e| anyhow!(e))?;
    eprint!("{}", summary(&hops));
    eprintln!("dp bench: {:.1} s -> {}", bench_s, a.out.join("bench.md").display());
    Ok(())
}

fn summary(hops: &[Hop]) -> String {
    let mut s = String::from("hop (us)          pipeline p50/p99   baseline p50/p99   ratio p50/p99\n");
    for h in hops {
        s.push_str(&format!(
            "  {:<15} {:>8.1} {:>8.1}  {:>8.1} {:>8.1}    {:>5.2} {:>5.2}{}\n",
            source_key(h.source),
            us(h.pipe.p50_ns),
            us(h.pipe.p99_ns),
            us(h.base.p50_ns),
            us(h.base.p99_ns),
            h.r50(),
            h.r99(),
            if h.r50() <= TARGET_RATIO && h.r99() <= TARGET_RATIO {
                ""
            } else {
                "  (over 1.5x)"
            }
        ));
    }
    s
}

struct MdInput<'a> {
    date: &'a str,
    m: &'a Machine,
    loads: [[f64; 3]; 3],
    command: &'a str,
    mode_text: &'a str,
    scenario: &'a Path,
    duration: f64,
    ticks: u64,
    pipe_wall: f64,
    loop_s: f64,
    round_trips: u64,
    hops: &'a [Hop],
    lat: &'a dp_transport::latency::LatencyTotals,
    pp: &'a [PpAcc],
    dx: &'a [PpAcc],
    /// CPU per tick (ns): the launcher, the four processes.
    cpu_tick: (u64, u64),
    throughput: &'a [Throughput],
    plot: bool,
    bench_s: f64,
    /// `--exec` roles, and the hops nobody measured (received by an outside stage).
    exec: &'a [String],
    unmeasured: &'a [&'static str],
}

fn row(name: &str, s: &Stats) -> String {
    format!(
        "| {name} | {} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} |\n",
        s.count,
        us(s.p50_ns),
        us(s.p90_ns),
        us(s.p99_ns),
        us(s.p99_9_ns),
        us(s.max_ns)
    )
}

fn markdown(i: &MdInput) -> String {
    let l = |x: &[f64; 3]| format!("{:.2} / {:.2} / {:.2}", x[0], x[1], x[2]);
    let mut s = String::from("# Pipeline latency (dp bench)\n\n");
    s.push_str(&format!(
        "- Date: {}\n- Machine: `{}`{}, {} cores (allowed CPUs {:?}), Linux {}\n\
         - Load average (1/5/15 min): {} before, {} before the pipeline run, {} after\n\
         - Command: `{}`\n- Waiting: {}\n\
         - Pipeline: lockstep, {} ({} s simulated, {} ticks) in {:.2} s ({:.2} s barrier to last row); \
         CPU per tick {:.1} µs in the launcher (with its set-up and the evaluation at the end), \
         {:.1} µs in the four processes together\n\
         - Baseline: raw iceoryx2 ping-pong between two processes per payload, same QoS helper, \
         ports, waiting and pinning, own run prefix; {} round trips per payload (half before, half \
         after the pipeline run); one-way = round trip / 2\n- Latency part of the benchmark (ping-pongs and pipeline run): {:.1} s\n\n",
        i.date,
        i.m.cpu_model,
        i.m.mhz.map_or(String::new(), |f| format!(" ({f:.0} MHz)")),
        i.m.cores,
        i.m.allowed_cpus,
        i.m.kernel,
        l(&i.loads[0]),
        l(&i.loads[1]),
        l(&i.loads[2]),
        i.command,
        i.mode_text,
        i.scenario.display(),
        i.duration,
        i.ticks,
        i.pipe_wall,
        i.loop_s,
        us(i.cpu_tick.0),
        us(i.cpu_tick.1),
        i.round_trips,
        i.bench_s,
    ));
    s.push_str(&format!(
        "## Each hop against the ping-pong baseline (µs; target: within {TARGET_RATIO}×)\n\n\
         | hop | payload | pipeline p50 | baseline p50 | ratio p50 | pipeline p99 | baseline p99 | ratio p99 | within {TARGET_RATIO}× |\n\
         |---|---|---|---|---|---|---|---|---|\n"
    ));
    for h in i.hops {
        let ok = |r: f64| if r <= TARGET_RATIO { "yes" } else { "no" };
        s.push_str(&format!(
            "| {} | {} ({} B) | {:.1} | {:.1} | {:.2} | {:.1} | {:.1} | {:.2} | p50 {}, p99 {} |\n",
            source_key(h.source),
            h.payload.name(),
            h.payload.bytes(),
            us(h.pipe.p50_ns),
            us(h.base.p50_ns),
            h.r50(),
            us(h.pipe.p99_ns),
            us(h.base.p99_ns),
            h.r99(),
            ok(h.r50()),
            ok(h.r99()),
        ));
    }
    if !i.exec.is_empty() {
        s.push_str(&format!(
            "\nOutside stages (`--exec`): {}. Hops they receive on are timed only if they publish \
             latency histograms; not measured here: {}.\n",
            i.exec.iter().map(|e| format!("`{e}`")).collect::<Vec<_>>().join(", "),
            if i.unmeasured.is_empty() {
                "none".to_string()
            } else {
                i.unmeasured.join(", ")
            }
        ));
    }
    let base_sum: u64 = i.hops.iter().map(|h| h.base.p50_ns).sum();
    if let Some(e2e) = i.lat.histogram(LatencySource::EndToEnd) {
        s.push_str(&format!(
            "\nEnd-to-end (Truth_k published → Ctl_k received by the plant) p50 {:.1} µs: four hand-overs \
             (the four baseline p50s add up to {:.1} µs) plus the sensors, observer and controller steps.\n",
            us(e2e.value_at_quantile(0.5)),
            us(base_sum)
        ));
    }
    if !i.dx.is_empty() {
        s.push_str(
            "\n## Diagnostic ping-pongs (µs): the baseline plus what a pipeline hop also has\n\n\
             | variant | forward p50 | forward p99 | RTT/2 p50 | plain baseline: forward p50, RTT/2 p50 | pipeline hop p50 |\n|---|---|---|---|---|---|\n",
        );
        for x in i.dx {
            let fw = Stats::of(&x.forward);
            let base = i.hops.iter().find(|h| h.payload == x.payload);
            let plain = i.pp.iter().find(|p| p.payload == x.payload);
            s.push_str(&format!(
                "| {} | {:.1} | {:.1} | {:.1} | {} | {} |\n",
                x.label(),
                us(fw.p50_ns),
                us(fw.p99_ns),
                us(x.one_way.value_at_quantile(0.5)),
                plain.map_or("-".into(), |p| format!(
                    "{:.1}, {:.1}",
                    us(p.forward.value_at_quantile(0.5)),
                    us(p.one_way.value_at_quantile(0.5))
                )),
                base.map_or("-".into(), |h| format!(
                    "{:.1} ({})",
                    us(h.pipe.p50_ns),
                    source_key(h.source)
                )),
            ));
        }
    }
    s.push_str("\n## Every distribution (µs)\n\n| source | count | p50 | p90 | p99 | p99.9 | max |\n|---|---|---|---|---|---|---|\n");
    for src in ALL_SOURCES {
        if let Some(h) = i.lat.histogram(src) {
            s.push_str(&row(
                &format!("{} — {}", source_key(src), source_meaning(src)),
                &Stats::of(h),
            ));
        }
    }
    for x in i.pp.iter().chain(i.dx) {
        s.push_str(&row(&format!("{} — round trip / 2", x.label()), &Stats::of(&x.one_way)));
        s.push_str(&row(
            &format!("{} — forward, send stamp to the echo's send stamp", x.label()),
            &Stats::of(&x.forward),
        ));
        s.push_str(&row(
            &format!("{} — echo delivery, stamp to receive", x.label()),
            &Stats::of(&x.delivery),
        ));
    }
    if !i.throughput.is_empty() {
        s.push_str(
            "\n## Whole-scenario throughput\n\n| runner | simulated | wall (whole call) | loop | simulated s per wall-clock s |\n|---|---|---|---|---|\n",
        );
        for t in i.throughput {
            s.push_str(&format!(
                "| {} | {:.0} s | {:.2} s | {:.2} s | {:.0} |\n",
                t.runner,
                t.simulated_s,
                t.wall_s,
                t.loop_s,
                t.factor()
            ));
        }
        s.push_str("\nBoth runs wrote the same timeseries.csv (compared byte for byte).\n");
    }
    if i.plot {
        s.push_str("\n![latency distributions](latency.png)\n");
    }
    s
}

/// Share of samples per logarithmic bin (20 per decade) against the bin's centre (µs).
fn log_bins(h: &Histogram<u64>) -> Vec<(f64, f64)> {
    const PER_DECADE: f64 = 20.0;
    let n = h.len().max(1) as f64;
    let mut bins: std::collections::BTreeMap<i64, u64> = std::collections::BTreeMap::new();
    for v in h.iter_recorded() {
        let x = (v.value_iterated_to() as f64 / 1e3).max(1e-3);
        *bins.entry((x.log10() * PER_DECADE).floor() as i64).or_default() += v.count_at_value();
    }
    let (Some(&lo), Some(&hi)) = (bins.keys().next(), bins.keys().next_back()) else {
        return Vec::new();
    };
    (lo - 1..=hi + 1)
        .map(|b| {
            let c = bins.get(&b).copied().unwrap_or(0);
            (10f64.powf((b as f64 + 0.5) / PER_DECADE), 100.0 * c as f64 / n)
        })
        .collect()
}

fn plot(path: &Path, lat: &dp_transport::latency::LatencyTotals, pp: &[&PpAcc], mode: &str) -> Result<(), String> {
    use plotters::prelude::*;
    dp_sim::plots::register_font()?;
    let colors = dp_sim::plots::SERIES_COLOURS;
    let mut top: Vec<(String, Vec<(f64, f64)>)> = Vec::new();
    for (s, _) in HOPS {
        if let Some(h) = lat.histogram(s) {
            top.push((format!("{} (pipeline)", source_key(s)), log_bins(h)));
        }
    }
    for s in [LatencySource::EndToEnd, LatencySource::ObserverStep] {
        if let Some(h) = lat.histogram(s) {
            top.push((source_key(s).to_string(), log_bins(h)));
        }
    }
    let bottom: Vec<(String, Vec<(f64, f64)>)> = pp
        .iter()
        .map(|x| (format!("{} (RTT/2)", x.label()), log_bins(&x.one_way)))
        .collect();
    let all = top.iter().chain(&bottom).flat_map(|(_, p)| p.iter());
    let (mut xmin, mut xmax, mut ymax) = (f64::MAX, f64::MIN, 0.0f64);
    for &(x, y) in all {
        if y > 0.0 {
            xmin = xmin.min(x);
            xmax = xmax.max(x);
        }
        ymax = ymax.max(y);
    }
    if xmin >= xmax {
        xmin = 0.1;
        xmax = 1e4;
    }
    let xr = (xmin / 1.5)..(xmax * 1.5);
    let yr = 0.0..(ymax * 1.1).max(1.0);
    let err = |e: DrawingAreaErrorKind<_>| format!("{}: {e}", path.display());
    let root = BitMapBackend::new(path, (1400, 1100)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let (a, b) = root.split_vertically(550);
    for (area, lines, title) in [
        (&a, &top, format!("Pipeline latency distributions — {mode}")),
        (
            &b,
            &bottom,
            "Raw iceoryx2 ping-pong baseline, same waiting mode".to_string(),
        ),
    ] {
        let mut chart = ChartBuilder::on(area)
            .caption(title, ("sans-serif", 22))
            .margin(12)
            .x_label_area_size(45)
            .y_label_area_size(70)
            .build_cartesian_2d(xr.clone().log_scale(), yr.clone())
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("latency (µs, log scale)")
            .y_desc("samples per bin (%, 20 bins per decade)")
            .label_style(("sans-serif", 15))
            .axis_desc_style(("sans-serif", 16))
            .draw()
            .map_err(err)?;
        for (k, (label, pts)) in lines.iter().enumerate() {
            let c = colors[k % colors.len()];
            chart
                .draw_series(LineSeries::new(pts.iter().copied(), c.stroke_width(2)))
                .map_err(err)?
                .label(label.clone())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 15))
            .draw()
            .map_err(err)?;
    }
    root.present().map_err(err)?;
    Ok(())
}
