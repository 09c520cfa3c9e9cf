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
//! 5. With `--paced`: the pipeline paced at 1x in four real-time configurations; with
//!    `--zenoh`: each bridged hop against a raw Zenoh ping-pong.
//!
//! The experiments that explain these figures (the floors, instrumented ping-pongs, the warm
//! step replay) are the lab's: `dp-lab` (lab/).
//!
//! Writes bench.md, bench.json and latency.png into `--out` (the pipeline's own files go to
//! `<out>/pipeline/`, the throughput runs' to `<out>/throughput/`).

mod machine;
mod markdown;
mod paced;
mod pingpong;
mod plot;
mod zenoh;

use anyhow::{Context, Result, anyhow, bail};
use dp_config::ScenarioBundle;
use dp_config::data::DataDir;
use dp_model::plant::VesselData;
use dp_msgs::LatencySource;
use dp_pipeline::bench::{Payload, Stats};
use dp_pipeline::launcher::{LaunchOptions, launch};
use dp_pipeline::{Mode, Waiting};
use dp_transport::latency::{ALL_SOURCES, source_key, source_meaning};
use machine::{cpu_ns, loadavg, machine, utc_now};
use markdown::{MdInput, markdown, summary};
use pingpong::{PpAcc, ping_all};
use plot::plot;
use serde_json::json;
use std::path::{Path, PathBuf};
use std::time::Instant;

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
    pub(super) scenario: PathBuf,
    /// blocking: WaitSet wake-ups (pinned to one CPU with --pin on); spin: busy-polling (unpinned).
    #[arg(long, value_enum, default_value = "blocking")]
    pub(super) mode: BenchMode,
    /// Output directory (created if missing).
    #[arg(long, default_value = "out/bench")]
    pub(super) out: PathBuf,
    /// Simulated seconds of the pipeline run (10 ticks per second in the shipped scenarios).
    #[arg(long, default_value_t = 900.0)]
    pub(super) duration: f64,
    /// S-175 data directory to use instead of the built-in data (default: $DP_DATA_DIR, else built in).
    #[arg(long)]
    pub(super) data_dir: Option<PathBuf>,
    /// Measured ping-pong round trips per payload (half before, half after the pipeline run).
    #[arg(long, default_value_t = 20_000)]
    pub(super) round_trips: u64,
    /// Blocking mode: put the pipeline and the ping-pong on one CPU (as `dp run --pin on`).
    #[arg(long, value_enum, default_value = "on")]
    pub(super) pin: Pin,
    /// Spin mode: poll for this many µs and then block (spin-then-block) instead of polling
    /// without a budget (--waiting spin).
    #[arg(long)]
    pub(super) spin_us: Option<u64>,
    /// Also run the whole scenario in `dp simulate` and `dp run` (lockstep, this mode) and
    /// report simulated seconds per wall-clock second.
    #[arg(long)]
    pub(super) throughput: bool,
    /// Simulated seconds of the throughput runs (default: the scenario's).
    #[arg(long)]
    pub(super) throughput_duration: Option<f64>,
    /// Run name: iceoryx2 prefixes dp_<NAME>. (pipeline), dp_<NAME>-pp-<payload>. (ping-pong),
    /// dp_<NAME>-tp. (throughput run); at most 15 characters. Default: bench<PID>.
    #[arg(long)]
    pub(super) name: Option<String>,
    /// Skip latency.png.
    #[arg(long)]
    pub(super) no_plots: bool,
    /// Let an outside program take a role of the pipeline run, as `dp run --exec` (e.g.
    /// observer='python3 clients/python/examples/observer.py'). The hops it receives on are
    /// not measured unless it publishes latency histograms; the hop it sends on is, by the
    /// Rust stage that receives it.
    #[arg(long = "exec", value_name = "ROLE=COMMAND")]
    pub(super) exec: Vec<String>,
    /// Also the real-time study: paced runs at 1x of --paced-duration seconds, without and with
    /// the anticipation (--anticipate-us) and SCHED_FIFO with locked memory (--rt-priority),
    /// each alone and together (paced.md, paced.json, and a section of bench.md).
    #[arg(long)]
    pub(super) paced: bool,
    /// Wall-clock (= simulated) seconds of each paced run.
    #[arg(long, default_value_t = 30.0)]
    pub(super) paced_duration: f64,
    /// The anticipation of the paced study (µs).
    #[arg(long, default_value_t = 1500)]
    pub(super) anticipate_us: u64,
    /// The SCHED_FIFO priority of the paced study.
    #[arg(long, default_value_t = 50)]
    pub(super) rt_priority: i32,
    /// Also the Zenoh bridge: each bridged hop against a raw Zenoh ping-pong of the
    /// same payload on the same loopback link (a section of bench.md, `zenoh` in bench.json).
    #[arg(long)]
    pub(super) zenoh: bool,
    /// With --zenoh: over quic/ with mutual TLS (+ user/password) instead of tcp/ with
    /// user/password.
    #[arg(long, requires = "zenoh")]
    pub(super) tls: bool,
    /// With --zenoh: timed round trips of each ping-pong (bridged and raw).
    #[arg(long, default_value_t = 5000)]
    pub(super) zenoh_round_trips: usize,
    /// With --zenoh: simulated seconds of the split run timed against the one-host run
    /// (default: the scenario's duration, the whole scenario).
    #[arg(long, requires = "zenoh")]
    pub(super) zenoh_split_duration: Option<f64>,
}

/// The four hops: pipeline source and the payload that travels on it.
pub(super) const HOPS: [(LatencySource, Payload); 4] = [
    (LatencySource::TruthChannel, Payload::Truth),
    (LatencySource::MeasChannel, Payload::Meas),
    (LatencySource::EstChannel, Payload::Est),
    (LatencySource::CtlChannel, Payload::Ctl),
];

pub(super) fn us(ns: u64) -> f64 {
    ns as f64 / 1e3
}

/// The pipeline's waiting mode for a bench mode.
pub(super) fn waiting(mode: BenchMode, spin_us: Option<u64>) -> (Waiting, u64) {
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
        output: Default::default(),
        waiting: w,
        spin_us,
        fail: None,
        bin_dir: None,
        pin: a.pin == Pin::On,
        rt_priority: 0,
        anticipate_us: 0,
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

/// One hop against its baseline.
pub(super) struct Hop {
    pub(super) source: LatencySource,
    pub(super) payload: Payload,
    pub(super) pipe: Stats,
    pub(super) base: Stats,
}

impl Hop {
    pub(super) fn r50(&self) -> f64 {
        self.pipe.p50_ns as f64 / self.base.p50_ns.max(1) as f64
    }
    pub(super) fn r99(&self) -> f64 {
        self.pipe.p99_ns as f64 / self.base.p99_ns.max(1) as f64
    }
}

pub(super) struct Throughput {
    pub(super) runner: &'static str,
    pub(super) simulated_s: f64,
    pub(super) wall_s: f64,
    pub(super) loop_s: f64,
}

/// Targets for the whole scenario: `dp simulate` at least this many simulated
/// seconds per wall-clock second, `dp run` (lockstep) within this factor of `dp simulate`'s wall
/// time. Printed against the figures, never asserted.
pub(super) const TARGET_SIMULATE_FACTOR: f64 = 4000.0;
pub(super) const TARGET_RUN_RATIO: f64 = 1.3;

impl Throughput {
    pub(super) fn factor(&self) -> f64 {
        self.simulated_s / self.wall_s
    }

    /// This runner's figure against its target: (text, met).
    pub(super) fn against_target(&self, all: &[Throughput]) -> (String, bool) {
        let sim = all.iter().find(|t| t.runner == "dp simulate");
        match (self.runner, sim) {
            ("dp simulate", _) => (
                format!("≥ {TARGET_SIMULATE_FACTOR:.0}× real time"),
                self.factor() >= TARGET_SIMULATE_FACTOR,
            ),
            (_, Some(s)) => {
                let r = self.wall_s / s.wall_s;
                (
                    format!("{r:.2}× dp simulate (≤ {TARGET_RUN_RATIO}×)"),
                    r <= TARGET_RUN_RATIO,
                )
            }
            (_, None) => ("—".into(), true),
        }
    }
}

/// What the bench runs on: the scenario, its data and the run name, all checked up front.
struct Setup {
    scenario: PathBuf,
    bundle: ScenarioBundle,
    data: VesselData,
    name: String,
}

/// Checks every option and loads the scenario and the data before anything starts.
fn prepare(a: &Args) -> Result<Setup> {
    let scenario = dp_config::embedded::resolve_scenario(Some(&a.scenario))?;
    let bundle = ScenarioBundle::load(&scenario).map_err(|e| anyhow!("{e}"))?;
    dp_sim::run::check_duration("--duration", Some(a.duration)).map_err(|e| anyhow!(e))?;
    dp_sim::run::check_duration("--throughput-duration", a.throughput_duration).map_err(|e| anyhow!(e))?;
    if a.zenoh {
        dp_sim::run::check_duration("--zenoh-split-duration", a.zenoh_split_duration).map_err(|e| anyhow!(e))?;
    }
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
    let dir = DataDir::resolve(a.data_dir.as_deref()).map_err(|e| anyhow!("{e}"))?;
    let data = VesselData::load(&dir, &bundle.vessel).map_err(|e| anyhow!("{e}"))?;
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    Ok(Setup {
        scenario,
        bundle,
        data,
        name,
    })
}

/// The latency part: the baseline's two halves around the lockstep pipeline run.
struct LatencyPart {
    date: String,
    loads: [[f64; 3]; 3],
    pp: Vec<PpAcc>,
    outcome: dp_pipeline::Outcome,
    pipe_wall: f64,
    /// CPU per tick (ns): the launcher (this process during the run, with its set-up and the
    /// evaluation at the end), the four processes together.
    cpu_tick: (u64, u64),
    /// Wall-clock seconds of the ping-pongs and the pipeline run.
    seconds: f64,
}

fn latency_part(a: &Args, s: &Setup) -> Result<LatencyPart> {
    let (w, _) = waiting(a.mode, a.spin_us);
    let date = utc_now();
    let load_before = loadavg();
    let t_start = Instant::now();
    let mut pp: Vec<PpAcc> = Payload::ALL.iter().map(|&p| PpAcc::new(p)).collect();
    let first = a.round_trips / 2;
    eprintln!(
        "dp bench: ping-pong baseline ({} mode, {first} round trips per payload) ...",
        w.name()
    );
    ping_all(a, &s.name, first, &mut pp)?;
    eprintln!("dp bench: pipeline, lockstep, {} s simulated ...", a.duration);
    let load_mid = loadavg();
    let cpu0 = cpu_ns();
    let (outcome, pipe_wall) = run_pipeline(&s.scenario, &a.out.join("pipeline"), Some(a.duration), a, &s.name)?;
    let cpu1 = cpu_ns();
    let ticks = outcome.metrics.steps.max(1);
    eprintln!(
        "dp bench: ping-pong baseline, second half ({} round trips per payload) ...",
        a.round_trips - first
    );
    ping_all(a, &s.name, a.round_trips - first, &mut pp)?;
    Ok(LatencyPart {
        date,
        loads: [load_before, load_mid, loadavg()],
        pp,
        outcome,
        pipe_wall,
        cpu_tick: ((cpu1.0 - cpu0.0) / ticks, (cpu1.1 - cpu0.1) / ticks),
        seconds: t_start.elapsed().as_secs_f64(),
    })
}

/// The whole scenario in `dp simulate` (this process) and `dp run` (lockstep, this mode); both
/// must write the same timeseries.csv.
fn throughput(a: &Args, s: &Setup) -> Result<Vec<Throughput>> {
    let td = a.throughput_duration.unwrap_or(s.bundle.scenario.duration_s);
    let hz = s.bundle.scenario.rates.control_hz;
    eprintln!("dp bench: throughput, dp simulate, {td} s simulated ...");
    let sim_out = a.out.join("throughput/simulate");
    let t0 = Instant::now();
    let metrics = dp_sim::run::simulate(
        &s.bundle,
        &s.data,
        &dp_sim::run::RunOptions {
            out: sim_out.clone(),
            seed: None,
            duration: Some(td),
            plots: false,
            output: Default::default(),
        },
        &mut |_, _| {},
    )
    .map_err(|e| anyhow!("dp simulate: {e}"))?;
    let sim = Throughput {
        runner: "dp simulate",
        simulated_s: metrics.steps as f64 / hz,
        wall_s: t0.elapsed().as_secs_f64(),
        loop_s: metrics.wall_clock.seconds,
    };
    eprintln!(
        "dp bench: throughput, dp run (lockstep, {}), {td} s simulated ...",
        waiting(a.mode, a.spin_us).0.name()
    );
    let run_out = a.out.join("throughput/run");
    let (o, wall) = run_pipeline(&s.scenario, &run_out, Some(td), a, &format!("{}-tp", s.name))?;
    let run = Throughput {
        runner: "dp run",
        simulated_s: o.metrics.steps as f64 / hz,
        wall_s: wall,
        loop_s: o.metrics.wall_clock.seconds,
    };
    let same = std::fs::read(sim_out.join("timeseries.csv")).ok() == std::fs::read(run_out.join("timeseries.csv")).ok();
    if !same {
        bail!("the throughput runs' timeseries.csv differ (dp run must equal dp simulate in lockstep)");
    }
    Ok(vec![sim, run])
}

/// Each hop's pipeline figures against its baseline; the hops received by an outside stage
/// that publishes no histograms are listed as unmeasured.
fn hops(a: &Args, lat: &dp_transport::latency::LatencyTotals, pp: &[PpAcc]) -> Result<(Vec<Hop>, Vec<&'static str>)> {
    let mut hops = Vec::new();
    let mut unmeasured = Vec::new();
    for (s, p) in HOPS {
        let Some(pipe) = lat.histogram(s).map(Stats::of) else {
            if a.exec.is_empty() {
                bail!("the pipeline reported no {} latency", source_key(s));
            }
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
    Ok((hops, unmeasured))
}

/// The waiting mode and placement in words.
fn mode_text(a: &Args) -> String {
    let (w, spin_us) = waiting(a.mode, a.spin_us);
    match (a.mode, w) {
        (BenchMode::Blocking, _) if a.pin == Pin::On => {
            "blocking (event + WaitSet), pinned to one CPU (`--pin on`)".to_string()
        }
        (BenchMode::Blocking, _) => "blocking (event + WaitSet), unpinned (`--pin off`)".to_string(),
        (BenchMode::Spin, Waiting::SpinThenBlock) => {
            format!("spin-then-block, {spin_us} µs poll before blocking, unpinned")
        }
        _ => "spin: busy-poll with sched_yield between polls, no budget (`--waiting spin`), unpinned".to_string(),
    }
}

/// bench.json's machine section.
fn machine_json(m: &machine::Machine, loads: &[[f64; 3]; 3]) -> serde_json::Value {
    json!({
        "cpu_model": m.cpu_model,
        "cores": m.cores,
        "allowed_cpus": m.allowed_cpus,
        "cpu_mhz": m.mhz,
        "kernel": m.kernel,
        "loadavg_before": loads[0],
        "loadavg_before_pipeline": loads[1],
        "loadavg_after": loads[2],
    })
}

/// bench.json's pipeline section: the run and every latency source it reported.
fn pipeline_json(a: &Args, name: &str, l: &LatencyPart) -> serde_json::Value {
    let sources: serde_json::Map<String, serde_json::Value> = ALL_SOURCES
        .iter()
        .filter_map(|&s| {
            l.outcome.latency.histogram(s).map(|h| {
                (
                    source_key(s).to_string(),
                    json!({ "meaning": source_meaning(s), "stats": Stats::of(h) }),
                )
            })
        })
        .collect();
    json!({
        "run_prefix": format!("dp_{name}."),
        "simulated_s": a.duration,
        "ticks": l.outcome.metrics.steps,
        "wall_s": l.pipe_wall,
        "loop_s": l.outcome.metrics.wall_clock.seconds,
        "launcher_cpu_per_tick_ns": l.cpu_tick.0,
        "processes_cpu_per_tick_ns": l.cpu_tick.1,
        "sources": sources,
    })
}

/// bench.json's baseline section.
fn baseline_json(a: &Args, name: &str, pp: &[PpAcc]) -> serde_json::Value {
    let payloads: serde_json::Map<String, serde_json::Value> = pp
        .iter()
        .map(|x| {
            let v = json!({
                "label": x.label(),
                "payload": x.payload.name(),
                "payload_bytes": x.payload.bytes(),
                "channel": x.payload.channel().name(),
                "run_prefix": format!("dp_{name}-pp-{}.", x.payload.name()),
                "cpu": x.cpu,
                "measured_seconds": x.seconds,
                "one_way_rtt_half": Stats::of(&x.one_way),
                "echo_delivery_stamp": Stats::of(&x.delivery),
                "forward_stamp": Stats::of(&x.forward),
            });
            (x.payload.name().to_string(), v)
        })
        .collect();
    json!({
        "round_trips_per_payload": a.round_trips,
        "method": "ping-pong between two processes, one-way = round trip / 2; halves before and after the pipeline run, merged",
        "payloads": payloads,
    })
}

/// bench.json's hops and throughput sections.
fn results_json(hops: &[Hop], throughput: &[Throughput]) -> (serde_json::Value, serde_json::Value) {
    let hops = hops
        .iter()
        .map(|h| {
            json!({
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
            })
        })
        .collect::<Vec<_>>();
    let tp = throughput
        .iter()
        .map(|t| {
            let (target, met) = t.against_target(throughput);
            json!({
                "runner": t.runner,
                "simulated_s": t.simulated_s,
                "wall_s": t.wall_s,
                "loop_s": t.loop_s,
                "simulated_s_per_wall_s": t.factor(),
                "target": target,
                "within_target": met,
            })
        })
        .collect::<Vec<_>>();
    (hops.into(), tp.into())
}

/// What the bench found, put together for bench.md, bench.json and the summary.
struct Report<'a> {
    a: &'a Args,
    s: &'a Setup,
    l: &'a LatencyPart,
    m: machine::Machine,
    hops: Vec<Hop>,
    unmeasured: Vec<&'static str>,
    throughput: Vec<Throughput>,
    mode_text: String,
    command: String,
}

impl Report<'_> {
    fn json(&self, zenoh: Option<&zenoh::Study>) -> serde_json::Value {
        let (a, l) = (self.a, self.l);
        let (w, spin_us) = waiting(a.mode, a.spin_us);
        let (hops, throughput) = results_json(&self.hops, &self.throughput);
        let mut v = json!({
            "date": l.date,
            "command": self.command,
            "machine": machine_json(&self.m, &l.loads),
            "mode": match a.mode { BenchMode::Blocking => "blocking", BenchMode::Spin => "spin" },
            "waiting": w.name(),
            "spin_us": if w == Waiting::SpinThenBlock { Some(spin_us) } else { None },
            "pinned": a.pin == Pin::On && w == Waiting::Block,
            "unit": "ns",
            "scenario": self.s.scenario.display().to_string(),
            "pipeline": pipeline_json(a, &self.s.name, l),
            "baseline": baseline_json(a, &self.s.name, &l.pp),
            "hops": hops,
            "target_ratio": TARGET_RATIO,
            "exec": a.exec,
            "unmeasured_hops": self.unmeasured,
            "throughput": throughput,
            "bench_seconds": l.seconds,
        });
        if let Some(z) = zenoh {
            v["zenoh"] = z.json();
        }
        v
    }

    fn markdown(&self) -> String {
        let (a, l) = (self.a, self.l);
        markdown(&MdInput {
            date: &l.date,
            m: &self.m,
            loads: l.loads,
            command: &self.command,
            mode_text: &self.mode_text,
            scenario: &self.s.scenario,
            duration: a.duration,
            ticks: l.outcome.metrics.steps,
            pipe_wall: l.pipe_wall,
            loop_s: l.outcome.metrics.wall_clock.seconds,
            round_trips: a.round_trips,
            hops: &self.hops,
            lat: &l.outcome.latency,
            pp: &l.pp,
            cpu_tick: l.cpu_tick,
            throughput: &self.throughput,
            plot: !a.no_plots,
            bench_s: l.seconds,
            exec: &a.exec,
            unmeasured: &self.unmeasured,
        })
    }

    /// The hops and the throughput against their targets, on stderr.
    fn print_summary(&self) {
        eprint!("{}", summary(&self.hops));
        for t in &self.throughput {
            let (text, met) = t.against_target(&self.throughput);
            eprintln!(
                "  {:<15} {:>8.0} simulated s per wall s, {text}{}",
                t.runner,
                t.factor(),
                if met { "" } else { "  (target missed)" }
            );
        }
    }
}

pub fn run(a: Args) -> Result<()> {
    let t_bench = Instant::now();
    let s = prepare(&a)?;
    let l = latency_part(&a, &s)?;
    let throughput = if a.throughput { throughput(&a, &s)? } else { Vec::new() };
    let (hops, unmeasured) = hops(&a, &l.outcome.latency, &l.pp)?;
    let zstudy = match a.zenoh {
        true => Some(zenoh::study(
            a.zenoh_round_trips,
            a.tls,
            &zenoh::SplitSpec {
                scenario: &s.scenario,
                duration_s: a.zenoh_split_duration.unwrap_or(s.bundle.scenario.duration_s),
                out: &a.out.join("split"),
                name: &s.name,
            },
        )?),
        false => None,
    };
    let r = Report {
        a: &a,
        s: &s,
        l: &l,
        m: machine(),
        hops,
        unmeasured,
        throughput,
        mode_text: mode_text(&a),
        command: std::env::args().collect::<Vec<_>>().join(" "),
    };
    if !a.no_plots {
        let all: Vec<&PpAcc> = l.pp.iter().collect();
        plot(&a.out.join("latency.png"), &l.outcome.latency, &all, &r.mode_text).map_err(|e| anyhow!(e))?;
    }
    let json = serde_json::to_string_pretty(&r.json(zstudy.as_ref()))? + "\n";
    dp_sim::run::write_atomic(&a.out.join("bench.json"), &json).map_err(|e| anyhow!(e))?;
    let mut md = r.markdown();
    if a.paced {
        md = md + "\n" + &paced::study(&a, &s.scenario, &s.name)?;
    }
    if let Some(z) = &zstudy {
        md = md + "\n" + &z.markdown();
    }
    dp_sim::run::write_atomic(&a.out.join("bench.md"), &md).map_err(|e| anyhow!(e))?;
    r.print_summary();
    eprintln!(
        "dp bench: {:.1} s (the latency part {:.1} s) -> {}",
        t_bench.elapsed().as_secs_f64(),
        l.seconds,
        a.out.join("bench.md").display()
    );
    Ok(())
}
