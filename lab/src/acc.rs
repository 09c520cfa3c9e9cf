//! Ping-pongs accumulated per payload and variant, and the machine a study ran on.

use crate::Transport;
use crate::pingpong::{Extra, PingPongOptions, ping_pong};
use anyhow::{Context, Result, anyhow, bail};
use dp_pipeline::bench::{Payload, Stats};
use dp_transport::latency::histogram;
use hdrhistogram::Histogram;
use serde_json::{Value, json};

/// One payload's ping-pong in one variant, over all the calls that added to it.
pub struct PpAcc {
    pub payload: Payload,
    pub extra: Extra,
    pub one_way: Histogram<u64>,
    pub delivery: Histogram<u64>,
    pub forward: Histogram<u64>,
    pub seconds: f64,
    pub cpu: Option<usize>,
}

impl PpAcc {
    pub fn new(payload: Payload, extra: Extra) -> Self {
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

    /// Every payload in this variant.
    pub fn all(extra: Extra) -> Vec<PpAcc> {
        Payload::ALL.iter().map(|&p| PpAcc::new(p, extra)).collect()
    }

    /// Run-name part: `pp` for the baseline, `dx` for a variant.
    pub fn tag(&self) -> &'static str {
        if self.extra == Extra::None { "pp" } else { "dx" }
    }

    pub fn label(&self) -> String {
        let p = format!("{} ({} B)", self.payload.name(), self.payload.bytes());
        match self.extra {
            Extra::None => format!("baseline {p}"),
            Extra::IdlePollers { n } => format!("{p} + {n} idle pollers"),
            Extra::Work { kb } => format!("{p} + {kb} KB touched by each side before its send"),
            Extra::Cold { interval_ms } => format!("{p}, {interval_ms} ms asleep before each send"),
        }
    }

    pub fn json(&self) -> Value {
        json!({
            "label": self.label(),
            "payload": self.payload.name(),
            "payload_bytes": self.payload.bytes(),
            "extra": self.extra,
            "cpu": self.cpu,
            "measured_seconds": self.seconds,
            "one_way_rtt_half": Stats::of(&self.one_way),
            "echo_delivery_stamp": Stats::of(&self.delivery),
            "forward_stamp": Stats::of(&self.forward),
        })
    }
}

/// The ping-pong of every entry of `acc`, `round_trips` each, waiting and placed as `t` says.
pub fn ping_all(t: &Transport, name: &str, round_trips: u64, acc: &mut [PpAcc]) -> Result<()> {
    let (waiting, spin_us) = t.waiting();
    let cpu = t.cpu();
    for acc in acc.iter_mut() {
        let o = PingPongOptions {
            payload: acc.payload,
            round_trips,
            warmup: (round_trips / 10).clamp(1, 1000),
            waiting,
            spin_us,
            cpu,
            name: format!("{name}-{}-{}", acc.tag(), acc.payload.name()),
            extra: acc.extra,
        };
        let r = ping_pong(&o).with_context(|| format!("the {} ping-pong", acc.label()))?;
        if !r.leftovers.is_empty() {
            bail!("the {} ping-pong left iceoryx2 files: {:?}", acc.label(), r.leftovers);
        }
        acc.one_way.add(&r.one_way).map_err(|e| anyhow!("{e:?}"))?;
        acc.delivery.add(&r.delivery).map_err(|e| anyhow!("{e:?}"))?;
        acc.forward.add(&r.forward).map_err(|e| anyhow!("{e:?}"))?;
        acc.seconds += r.seconds;
        acc.cpu = cpu;
    }
    Ok(())
}

/// The machine, for the record: CPU model, cores, allowed CPUs, kernel, load averages.
pub fn machine() -> Value {
    let info = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
    let model = info
        .lines()
        .find(|l| l.starts_with("model name"))
        .and_then(|l| l.split_once(':'))
        .map_or("unknown".to_string(), |(_, v)| v.trim().to_string());
    let read = |p: &str| {
        std::fs::read_to_string(p)
            .map(|s| s.trim().to_string())
            .unwrap_or_default()
    };
    json!({
        "cpu_model": model,
        "cores": info.lines().filter(|l| l.starts_with("processor")).count(),
        "allowed_cpus": dp_transport::sys::allowed_cpus(),
        "kernel": read("/proc/sys/kernel/osrelease"),
        "loadavg": read("/proc/loadavg"),
    })
}

/// The machine as one markdown line.
pub fn machine_line(m: &Value) -> String {
    format!(
        "Machine: `{}`, {} cores (allowed CPUs {}), Linux {}, load average {}.\n",
        m["cpu_model"].as_str().unwrap_or(""),
        m["cores"],
        m["allowed_cpus"],
        m["kernel"].as_str().unwrap_or(""),
        m["loadavg"].as_str().unwrap_or("")
    )
}
