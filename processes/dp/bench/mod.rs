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

mod floor;
mod machine;
mod markdown;
mod paced;
mod pingpong;
mod plot;
mod steps;
mod zenoh;

use anyhow::{Context, Result, anyhow, bail};
use dp_config::ScenarioBundle;
use dp_config::data::DataDir;
use dp_model::plant::VesselData;
use dp_msgs::LatencySource;
use dp_pipeline::bench::{Extra, Payload, Stats};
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
    /// Experiment: run the launcher (the recorder) at this much higher nice value than the
    /// processes while it supervises (0: as `dp run`).
    #[arg(long, default_value_t = 0, allow_negative_numbers = true)]
    pub(super) recorder_nice: i32,
    /// Experiment: also a ping-pong of every payload in which each side touches this many KB
    /// of its own memory before each send, as a stage's step does (0: none). Its one-way
    /// figures go beside the baseline in "Diagnostic ping-pongs".
    #[arg(long, default_value_t = 0)]
    pub(super) pingpong_work_kb: usize,
    /// Also the plant step and the observer step of the scenario, warm, against their
    /// targets (a section of bench.md, `steps` in bench.json).
    #[arg(long)]
    pub(super) steps: bool,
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
    /// Also the Zenoh bridge (issue 15): each bridged hop against a raw Zenoh ping-pong of the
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
        waiting: w,
        spin_us,
        fail: None,
        bin_dir: None,
        pin: a.pin == Pin::On,
        recorder_nice: a.recorder_nice,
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

/// Targets of issue 18 for the whole scenario: `dp simulate` at least this many simulated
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
    let t_bench = Instant::now();
    // The step study first, in this process alone, before any other process of the bench runs.
    let step_study = match a.steps {
        true => {
            eprintln!("dp bench: the plant step and the observer step, warm ...");
            Some(steps::study(&bundle, &data)?)
        }
        false => None,
    };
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
    // And, asked for: the ping-pong with a step's worth of memory traffic on each side.
    if a.pingpong_work_kb > 0 {
        let kb = a.pingpong_work_kb;
        let mut wx: Vec<PpAcc> = Payload::ALL
            .iter()
            .map(|&p| PpAcc::new(p, Extra::Work { kb }))
            .collect();
        eprintln!("dp bench: ping-pongs with {kb} KB touched per turn ({first} round trips each) ...");
        ping_all(&a, &name, first, &mut wx)?;
        dx.extend(wx);
    }
    let load_after = loadavg();
    let bench_s = t_start.elapsed().as_secs_f64();

    let mut throughput = Vec::new();
    let mut run_floor = None;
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
        let base: Vec<u64> = pp.iter().map(|x| Stats::of(&x.one_way).p50_ns).collect();
        run_floor = Some(floor::RunFloor::measure(
            &a,
            &base,
            &throughput[0],
            bundle.scenario.rates.control_hz,
        )?);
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
        run_floor: run_floor.as_ref(),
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
    let zstudy = if a.zenoh {
        dp_sim::run::check_duration("--zenoh-split-duration", a.zenoh_split_duration).map_err(|e| anyhow!(e))?;
        let split_s = a.zenoh_split_duration.unwrap_or(bundle.scenario.duration_s);
        Some(zenoh::study(
            a.zenoh_round_trips,
            a.tls,
            &zenoh::SplitSpec {
                scenario: &scenario,
                duration_s: split_s,
                out: &a.out.join("split"),
                name: &name,
            },
        )?)
    } else {
        None
    };
    let mut v = json!({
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
            "target": t.against_target(&throughput).0,
            "within_target": t.against_target(&throughput).1,
        })).collect::<Vec<_>>(),
        "run_floor": run_floor.as_ref().map(floor::RunFloor::json),
        "bench_seconds": bench_s,
    });
    if let Some(z) = &zstudy {
        v["zenoh"] = z.json();
    }
    if let Some(st) = &step_study {
        v["steps"] = st.json();
    }
    if !a.no_plots {
        let all: Vec<&PpAcc> = pp.iter().chain(&dx).collect();
        plot(&a.out.join("latency.png"), lat, &all, &mode_text).map_err(|e| anyhow!(e))?;
    }
    dp_sim::run::write_atomic(&a.out.join("bench.json"), &(serde_json::to_string_pretty(&v)? + "\n"))
        .map_err(|e| anyhow!(e))?;
    let md = if a.paced {
        let study = paced::study(&a, &scenario, &name)?;
        md + "\n" + &study
    } else {
        md
    };
    let md = match &zstudy {
        Some(z) => md + "\n" + &z.markdown(),
        None => md,
    };
    let md = match &step_study {
        Some(st) => md + &st.markdown(),
        None => md,
    };
    dp_sim::run::write_atomic(&a.out.join("bench.md"), &md).map_err(|e| anyhow!(e))?;
    eprint!("{}", summary(&hops));
    if let Some(st) = &step_study {
        eprint!("{}", st.summary());
    }
    for t in &throughput {
        let (text, met) = t.against_target(&throughput);
        eprintln!(
            "  {:<15} {:>8.0} simulated s per wall s, {text}{}",
            t.runner,
            t.factor(),
            if met { "" } else { "  (target missed)" }
        );
    }
    if let Some(f) = &run_floor {
        eprint!("{}", f.summary());
    }
    eprintln!(
        "dp bench: {:.1} s (the latency part {bench_s:.1} s) -> {}",
        t_bench.elapsed().as_secs_f64(),
        a.out.join("bench.md").display()
    );
    Ok(())
}
