//! `dp-lab cold`: the floor under a paced tick. At 10 Hz every hop of a paced run at 1x wakes
//! a process that slept a tick on a CPU that may have gone idle, with cold caches. The floor is
//! a raw iceoryx2 ping-pong that sleeps a tick before each send: blocking unpinned (as `dp run
//! --mode paced` runs), blocking with both sides on one CPU (the hand-over then is a context
//! switch, not a wake-up of an idle CPU), and unpinned with both sides polling with
//! `sched_yield` (the echo then polls the whole tick: the most anticipation can give, the
//! sender still coming out of a tick's sleep).

use crate::acc::{machine, machine_line};
use crate::pingpong::{Extra, PingPongOptions, ping_pong};
use crate::{us, write_study};
use anyhow::{Context, Result, bail};
use dp_pipeline::Waiting;
use dp_pipeline::bench::{Payload, Stats};
use serde_json::json;
use std::fmt::Write as _;
use std::path::PathBuf;

/// The tick between the sends (ms): the shipped scenarios' 10 Hz.
const INTERVAL_MS: u64 = 100;

#[derive(clap::Args)]
pub struct Args {
    /// Wall-clock seconds of each placement's ping-pong (one round trip per tick).
    #[arg(long, default_value_t = 30.0)]
    pub duration: f64,
    /// Run name (iceoryx2 prefix dp_<NAME>-cold.); default lab<PID>.
    #[arg(long)]
    pub name: Option<String>,
    /// Output directory (created if missing).
    #[arg(long, default_value = "out/lab")]
    pub out: PathBuf,
}

struct Floor {
    label: &'static str,
    cpu: Option<usize>,
    /// Ping's send stamp to the echo's send stamp: the cold hop and the echo's turn.
    forward: Stats,
    /// The echo's send stamp to the ping's receive: the ping side blocked a few µs before.
    back: Stats,
}

pub fn run(a: &Args) -> Result<()> {
    if !(a.duration.is_finite() && a.duration > 0.0) {
        bail!("--duration must be a positive number of seconds (got {})", a.duration);
    }
    let name = a.name.clone().unwrap_or_else(|| format!("lab{}", std::process::id()));
    let round_trips = ((a.duration * 1000.0 / INTERVAL_MS as f64) as u64).max(10);
    let last = dp_transport::sys::allowed_cpus().last().copied();
    let mut floors = Vec::new();
    for (label, cpu, waiting) in [
        ("unpinned", None, Waiting::Block),
        ("one CPU", last, Waiting::Block),
        ("unpinned, polling", None, Waiting::Spin),
    ] {
        eprintln!("dp-lab: cold ping-pong, {label} ({round_trips} round trips, {INTERVAL_MS} ms apart)");
        let o = PingPongOptions {
            payload: Payload::Meas,
            round_trips,
            warmup: 2,
            waiting,
            spin_us: 0,
            cpu,
            name: format!("{name}-cold"),
            extra: Extra::Cold {
                interval_ms: INTERVAL_MS,
            },
        };
        let r = ping_pong(&o).with_context(|| format!("the cold ping-pong ({label})"))?;
        floors.push(Floor {
            label,
            cpu,
            forward: Stats::of(&r.forward),
            back: Stats::of(&r.delivery),
        });
    }
    let m = machine();
    let md = format!(
        "# The floor under a paced tick (dp-lab cold)\n\n{}{}",
        machine_line(&m),
        markdown(&floors)
    );
    let json = json!({
        "machine": m,
        "payload": Payload::Meas.name(),
        "interval_ms": INTERVAL_MS,
        "placements": floors.iter().map(|f| json!({
            "placement": f.label,
            "cpu": f.cpu,
            "round_trips": f.forward.count,
            "forward_us": p50_p99_max_us(&f.forward),
            "back_us": p50_p99_max_us(&f.back),
            "four_hops_p50_us": 4.0 * us(f.forward.p50_ns),
        })).collect::<Vec<_>>(),
    });
    eprint!("{md}");
    write_study(&a.out, "cold", &md, &json)
}

/// A latency's p50, p99 and max in µs.
fn p50_p99_max_us(s: &Stats) -> serde_json::Value {
    json!({"p50": us(s.p50_ns), "p99": us(s.p99_ns), "max": us(s.max_ns)})
}

fn markdown(floors: &[Floor]) -> String {
    let mut s = format!(
        "\nA raw iceoryx2 ping-pong ({}; blocking, or both sides polling with `sched_yield`) that sleeps {INTERVAL_MS} ms before each send, so that each hop finds its receiver asleep for a tick, as in a paced run at 1x. Forward: the ping's send stamp to the echo's (the cold hop and the echo's turn); back: the echo's stamp to the ping's receive (the ping blocked microseconds before). A tick's end to end is four hops and three steps.\n\n\
         | placement | forward p50 / p99 / max (µs) | back p50 / p99 (µs) | 4 × forward p50 (µs) |\n|---|---|---|---|\n",
        Payload::Meas.name()
    );
    for f in floors {
        let _ = writeln!(
            s,
            "| {} | {:.1} / {:.1} / {:.1} | {:.1} / {:.1} | {:.1} |",
            match f.cpu {
                Some(c) => format!("{} ({c})", f.label),
                None => f.label.to_string(),
            },
            us(f.forward.p50_ns),
            us(f.forward.p99_ns),
            us(f.forward.max_ns),
            us(f.back.p50_ns),
            us(f.back.p99_ns),
            4.0 * us(f.forward.p50_ns),
        );
    }
    s
}
