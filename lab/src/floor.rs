//! `dp-lab floor`: the floor under `dp run`'s throughput target: how close to `dp simulate` a lockstep `dp run`
//! could come if its four hops a tick cost no more than a bare hand-over. Two floors:
//!
//! - the transport's: the iceoryx2 ping-pong baseline of each hop's payload (p50, one way), the
//!   same ports, QoS and waiting mode as the pipeline;
//! - the kernel's: a ring of four processes that pass a token round and nothing else
//!   ([`crate::ring`]), waiting as the pipeline does: blocking, a futex on the
//!   run's one CPU (the least any blocking transport does per hop); polling, `sched_yield`
//!   pollers on the CPUs the scheduler gives them. Not measured for blocking without `--pin`:
//!   where the scheduler puts four sleeping processes differs between the ring and the run, so
//!   the ring would bound nothing.
//!
//! floor = (dp simulate's wall time + ticks × one round) / dp simulate's wall time. It leaves
//! out everything else `dp run` does (start-up of five processes, the recorder, the stages' own
//! cache traffic and work), so it is a lower bound: a target below it cannot be met by a
//! pipeline of four processes that hand over like this on this machine.

use crate::acc::{PpAcc, machine, machine_line, ping_all};
use crate::pingpong::Extra;
use crate::ring::{RingOptions, RingWait, run_ring};
use crate::{BenchMode, Pin, Transport, scenario, us, write_study};
use anyhow::{Context, Result, anyhow};
use dp_config::ScenarioBundle;
use dp_config::data::DataDir;
use dp_model::plant::VesselData;
use dp_pipeline::bench::Stats;
use serde_json::json;
use std::path::PathBuf;
use std::time::Instant;

/// `dp run` (lockstep) within this factor of `dp simulate`'s wall time: the target the floor
/// is set against.
pub const TARGET_RUN_RATIO: f64 = 1.3;

#[derive(clap::Args)]
pub struct Args {
    /// Scenario file (TOML); relative paths also resolve from the repository root.
    #[arg(default_value = "sea_state_2")]
    pub scenario: PathBuf,
    #[command(flatten)]
    pub transport: Transport,
    /// Simulated seconds of the dp simulate run (default: the scenario's).
    #[arg(long)]
    pub duration: Option<f64>,
    /// S-175 data directory to use instead of the built-in data (default: $DP_DATA_DIR, else built in).
    #[arg(long)]
    pub data_dir: Option<PathBuf>,
    /// Output directory (created if missing).
    #[arg(long, default_value = "out/lab")]
    pub out: PathBuf,
}

pub fn run(a: &Args) -> Result<()> {
    let t = &a.transport;
    let name = t.name()?;
    let path = scenario(&a.scenario)?;
    let bundle = ScenarioBundle::load(&path).map_err(|e| anyhow!("{e}"))?;
    dp_sim::run::check_duration("--duration", a.duration).map_err(|e| anyhow!(e))?;
    let dir = DataDir::resolve(a.data_dir.as_deref()).map_err(|e| anyhow!("{e}"))?;
    let data = VesselData::load(&dir, &bundle.vessel).map_err(|e| anyhow!("{e}"))?;
    let td = a.duration.unwrap_or(bundle.scenario.duration_s);
    eprintln!("dp-lab: dp simulate, {td} s simulated ...");
    let t0 = Instant::now();
    let metrics = dp_sim::run::simulate(
        &bundle,
        &data,
        &dp_sim::run::RunOptions {
            out: a.out.join("floor-simulate"),
            seed: None,
            duration: Some(td),
            plots: false,
            output: Default::default(),
        },
        &mut |_, _| {},
    )
    .map_err(|e| anyhow!("dp simulate: {e}"))?;
    let sim_wall_s = t0.elapsed().as_secs_f64();
    eprintln!(
        "dp-lab: ping-pong baseline ({} round trips per payload) ...",
        t.round_trips
    );
    let mut base = PpAcc::all(Extra::None);
    ping_all(t, &name, t.round_trips, &mut base)?;
    let p50: Vec<u64> = base.iter().map(|x| Stats::of(&x.one_way).p50_ns).collect();
    let f = RunFloor::measure(t, &p50, metrics.steps as f64, sim_wall_s)?;
    let m = machine();
    let md = format!(
        "# The floor under dp run (dp-lab floor)

{}{}",
        machine_line(&m),
        f.markdown()
    );
    let mut json = f.json();
    json["machine"] = m;
    json["waiting"] = json!(t.waiting().0.name());
    json["baseline"] = base
        .iter()
        .map(|x| (x.payload.name().to_string(), x.json()))
        .collect::<serde_json::Map<_, _>>()
        .into();
    eprint!("{}", f.summary());
    write_study(&a.out, "floor", &md, &json)
}

/// Hops of a lockstep tick: truth, meas, est, ctl.
const HOPS_PER_TICK: f64 = 4.0;

pub struct RunFloor {
    ticks: f64,
    sim_wall_s: f64,
    /// Σ over the four payloads of the baseline's one-way p50 (ns).
    transport_hops_ns: f64,
    /// One hop of the ring of four, how it waited and where.
    ring: Option<(Stats, RingWait, Option<usize>)>,
}

impl RunFloor {
    /// Measures the ring (waiting and placed like the pipeline) and takes the
    /// transport's from the baseline.
    pub fn measure(t: &Transport, baseline_p50_ns: &[u64], ticks: f64, sim_wall_s: f64) -> Result<RunFloor> {
        let ring = match (t.mode, t.pin) {
            (BenchMode::Blocking, Pin::Off) => None,
            (mode, _) => {
                let (wait, cpu) = match mode {
                    BenchMode::Blocking => (RingWait::Futex, dp_transport::sys::allowed_cpus().last().copied()),
                    BenchMode::Spin => (RingWait::Yield, None),
                };
                eprintln!(
                    "dp-lab: the kernel's floor, a ring of {} processes ({}) ...",
                    HOPS_PER_TICK,
                    wait.name()
                );
                let r = run_ring(&RingOptions {
                    ring: HOPS_PER_TICK as usize,
                    wait,
                    rounds: t.round_trips,
                    warmup: (t.round_trips / 10).clamp(1, 1000),
                    cpu,
                })
                .context("the kernel's floor (the ring)")?;
                Some((Stats::of(&r.hop), wait, cpu))
            }
        };
        Ok(RunFloor {
            ticks,
            sim_wall_s,
            transport_hops_ns: baseline_p50_ns.iter().map(|&n| n as f64).sum(),
            ring,
        })
    }

    /// The ratio floor with `hops_ns` a tick.
    fn ratio(&self, hops_ns: f64) -> f64 {
        (self.sim_wall_s + self.ticks * hops_ns * 1e-9) / self.sim_wall_s
    }

    fn rows(&self) -> Vec<(String, f64, f64)> {
        let mut v = vec![(
            "iceoryx2 ping-pong baseline (the four payloads' p50)".to_string(),
            self.transport_hops_ns,
            self.ratio(self.transport_hops_ns),
        )];
        if let Some((f, wait, cpu)) = &self.ring {
            let hops = HOPS_PER_TICK * f.p50_ns as f64;
            let how = match (wait, cpu) {
                (RingWait::Futex, Some(c)) => format!("futex, all on CPU {c}"),
                (RingWait::Futex, None) => "futex, unpinned".to_string(),
                (RingWait::Yield, _) => "polling with sched_yield, unpinned".to_string(),
            };
            v.push((
                format!(
                    "a ring of {HOPS_PER_TICK} processes passing a token, {how} (4 × p50 {:.2} µs)",
                    us(f.p50_ns)
                ),
                hops,
                self.ratio(hops),
            ));
        }
        v
    }

    pub fn markdown(&self) -> String {
        let mut s = format!(
            "\n## The floor under dp run / dp simulate\n\n\
             {:.0} ticks in {:.3} s of dp simulate: {:.2} µs a tick. With four hops a tick that cost only a bare hand-over and nothing else of dp run (no start-up, no recorder, no cache traffic), dp run would take at least:\n\n\
             | hand-over | four hops a tick | floor of dp run / dp simulate | target {TARGET_RUN_RATIO}× reachable? |\n|---|---|---|---|\n",
            self.ticks,
            self.sim_wall_s,
            self.sim_wall_s / self.ticks * 1e6
        );
        for (what, ns, r) in self.rows() {
            s.push_str(&format!(
                "| {what} | {:.2} µs | {r:.2}× | {} |\n",
                ns / 1e3,
                if r <= TARGET_RUN_RATIO { "yes" } else { "no" }
            ));
        }
        if let Some((f, _, _)) = &self.ring {
            s.push_str(&format!(
                "\nThe ring, one hop (a round / 4): p50 {:.2} µs, p99 {:.2} µs, max {:.1} µs ({} rounds).\n",
                us(f.p50_ns),
                us(f.p99_ns),
                us(f.max_ns),
                f.count
            ));
        }
        s
    }

    pub fn summary(&self) -> String {
        self.rows()
            .iter()
            .map(|(what, _, r)| format!("  floor of dp run: {r:.2}× dp simulate ({what})\n"))
            .collect()
    }

    pub fn json(&self) -> serde_json::Value {
        json!({
            "ticks": self.ticks,
            "simulate_wall_s": self.sim_wall_s,
            "hops_per_tick": HOPS_PER_TICK,
            "transport_hops_ns": self.transport_hops_ns,
            "transport_ratio_floor": self.ratio(self.transport_hops_ns),
            "ring": self.ring.as_ref().map(|(f, wait, cpu)| json!({
                "processes": HOPS_PER_TICK,
                "wait": wait.name(),
                "cpu": cpu,
                "hop_p50_ns": f.p50_ns,
                "hop_p99_ns": f.p99_ns,
                "hop_max_ns": f.max_ns,
                "rounds": f.count,
                "ratio_floor": self.ratio(HOPS_PER_TICK * f.p50_ns as f64),
            })),
            "target_ratio": TARGET_RUN_RATIO,
        })
    }
}
