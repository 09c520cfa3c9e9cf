//! The floor under `dp run`'s throughput target: how close to `dp simulate` a lockstep `dp run`
//! could come if its four hops a tick cost no more than a bare hand-over. Two floors:
//!
//! - the transport's: the iceoryx2 ping-pong baseline of each hop's payload (p50, one way), the
//!   same ports, QoS and waiting mode as the pipeline;
//! - the kernel's: a ring of four processes that pass a token round and nothing else
//!   ([`dp_pipeline::ring`]), waiting as the pipeline does: blocking, a futex on the
//!   run's one CPU (the least any blocking transport does per hop); polling, `sched_yield`
//!   pollers on the CPUs the scheduler gives them. Not measured for blocking without `--pin`:
//!   where the scheduler puts four sleeping processes differs between the ring and the run, so
//!   the ring would bound nothing.
//!
//! floor = (dp simulate's wall time + ticks × one round) / dp simulate's wall time. It leaves
//! out everything else `dp run` does (start-up of five processes, the recorder, the stages' own
//! cache traffic and work), so it is a lower bound: a target below it cannot be met by a
//! pipeline of four processes that hand over like this on this machine.

use super::{Args, BenchMode, Pin, TARGET_RUN_RATIO, Throughput, us};
use anyhow::{Context, Result};
use dp_pipeline::bench::Stats;
use dp_pipeline::ring::RingWait;
use dp_pipeline::ring::{RingOptions, run_ring};
use serde_json::json;

/// Hops of a lockstep tick: truth, meas, est, ctl.
const HOPS_PER_TICK: f64 = 4.0;

pub(super) struct RunFloor {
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
    pub(super) fn measure(a: &Args, baseline_p50_ns: &[u64], sim: &Throughput, control_hz: f64) -> Result<RunFloor> {
        let ring = match (a.mode, a.pin) {
            (BenchMode::Blocking, Pin::Off) => None,
            (mode, _) => {
                let (wait, cpu) = match mode {
                    BenchMode::Blocking => (RingWait::Futex, dp_transport::sys::allowed_cpus().last().copied()),
                    BenchMode::Spin => (RingWait::Yield, None),
                };
                eprintln!(
                    "dp bench: the kernel's floor, a ring of {} processes ({}) ...",
                    HOPS_PER_TICK,
                    wait.name()
                );
                let r = run_ring(&RingOptions {
                    ring: HOPS_PER_TICK as usize,
                    wait,
                    rounds: a.round_trips,
                    warmup: (a.round_trips / 10).clamp(1, 1000),
                    cpu,
                    bin_dir: None,
                })
                .context("the kernel's floor (the ring)")?;
                Some((Stats::of(&r.hop), wait, cpu))
            }
        };
        Ok(RunFloor {
            ticks: sim.simulated_s * control_hz,
            sim_wall_s: sim.wall_s,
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

    pub(super) fn markdown(&self) -> String {
        let mut s = format!(
            "\n### The floor under dp run / dp simulate\n\n\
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

    pub(super) fn summary(&self) -> String {
        self.rows()
            .iter()
            .map(|(what, _, r)| format!("  floor of dp run: {r:.2}× dp simulate ({what})\n"))
            .collect()
    }

    pub(super) fn json(&self) -> serde_json::Value {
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
