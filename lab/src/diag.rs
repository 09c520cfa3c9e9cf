//! `dp-lab pingpong`: the iceoryx2 ping-pong baseline of every payload beside variants that add
//! what a pipeline hop also has — idle pollers on the machine's CPUs (the pipeline's four
//! polling processes while one of them has work) and a step's memory traffic on each side.

use crate::acc::{PpAcc, machine, machine_line, ping_all};
use crate::pingpong::Extra;
use crate::{Transport, us, write_study};
use anyhow::{Result, bail};
use hdrhistogram::Histogram;
use serde_json::json;
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub transport: Transport,
    /// A variant with this many processes polling an input that stays empty (0: none).
    #[arg(long, default_value_t = 0)]
    pub idle_pollers: usize,
    /// A variant in which each side touches this many KB of its own memory before each send,
    /// as a stage's step does (0: none).
    #[arg(long, default_value_t = 0)]
    pub work_kb: usize,
    /// Output directory (created if missing).
    #[arg(long, default_value = "out/lab")]
    pub out: PathBuf,
}

pub fn run(a: &Args) -> Result<()> {
    let t = &a.transport;
    let name = t.name()?;
    let mut variants = Vec::new();
    if a.idle_pollers > 0 {
        variants.push(Extra::IdlePollers { n: a.idle_pollers });
    }
    if a.work_kb > 0 {
        variants.push(Extra::Work { kb: a.work_kb });
    }
    if variants.is_empty() {
        bail!("nothing to compare with the baseline: give --idle-pollers N or --work-kb N");
    }
    let mut base = PpAcc::all(Extra::None);
    eprintln!(
        "dp-lab: ping-pong baseline ({} round trips per payload) ...",
        t.round_trips
    );
    ping_all(t, &name, t.round_trips, &mut base)?;
    let mut dx = Vec::new();
    for v in variants {
        let mut acc = PpAcc::all(v);
        eprintln!("dp-lab: {} ...", acc[0].label());
        ping_all(t, &name, t.round_trips, &mut acc)?;
        dx.extend(acc);
    }
    let m = machine();
    let md = markdown(&base, &dx, &machine_line(&m), t.waiting().0.name());
    let json = json!({
        "machine": m,
        "waiting": t.waiting().0.name(),
        "round_trips": t.round_trips,
        "baseline": base.iter().map(|x| (x.payload.name().to_string(), x.json())).collect::<serde_json::Map<_, _>>(),
        "diagnostics": dx.iter().map(PpAcc::json).collect::<Vec<_>>(),
    });
    eprint!("{md}");
    write_study(&a.out, "pingpong", &md, &json)
}

fn pq(h: &Histogram<u64>) -> String {
    format!(
        "{:.1} / {:.1}",
        us(h.value_at_quantile(0.5)),
        us(h.value_at_quantile(0.99))
    )
}

fn markdown(base: &[PpAcc], dx: &[PpAcc], machine: &str, waiting: &str) -> String {
    let mut s = format!(
        "# Ping-pongs with what a pipeline hop also has (dp-lab pingpong, µs)\n\n{machine}Waiting: {waiting}.\n\n\
         (echo delivery: the echo's send stamp to the receive here, the pipeline's method and free of the \
         echo's own work; forward and RTT/2 include the work of a `+ … KB` variant.)\n\n\
         | variant | echo delivery p50 / p99 | forward p50 / p99 | RTT/2 p50 / p99 | plain baseline RTT/2 p50 / p99 |\n|---|---|---|---|---|\n"
    );
    for x in dx {
        let plain = base.iter().find(|p| p.payload == x.payload);
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} |\n",
            x.label(),
            pq(&x.delivery),
            pq(&x.forward),
            pq(&x.one_way),
            plain.map_or("-".into(), |p| pq(&p.one_way)),
        ));
    }
    s
}
