//! The raw iceoryx2 ping-pong baseline of every hop, accumulated over the two halves of a bench.

use super::{Args, Pin, waiting};

use anyhow::{Context, Result, anyhow, bail};
use dp_pipeline::Waiting;
use dp_pipeline::bench::{Payload, PingPongOptions, ping_pong};
use dp_transport::latency::histogram;
use hdrhistogram::Histogram;

/// The ping-pong of every entry of `acc`, `round_trips` each; adds to the entries.
pub(super) fn ping_all(a: &Args, name: &str, round_trips: u64, acc: &mut [PpAcc]) -> Result<()> {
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
            name: format!("{name}-pp-{}", acc.payload.name()),
            bin_dir: None,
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

/// A payload's ping-pong (over both halves).
pub(super) struct PpAcc {
    pub(super) payload: Payload,
    pub(super) one_way: Histogram<u64>,
    pub(super) delivery: Histogram<u64>,
    pub(super) forward: Histogram<u64>,
    pub(super) seconds: f64,
    pub(super) cpu: Option<usize>,
}

impl PpAcc {
    pub(super) fn new(payload: Payload) -> Self {
        Self {
            payload,
            one_way: histogram(),
            delivery: histogram(),
            forward: histogram(),
            seconds: 0.0,
            cpu: None,
        }
    }

    pub(super) fn label(&self) -> String {
        format!("baseline {} ({} B)", self.payload.name(), self.payload.bytes())
    }
}
