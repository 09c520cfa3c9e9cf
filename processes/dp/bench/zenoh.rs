//! `dp bench --zenoh [--tls]`: the bridged hops (issue 15) against a raw Zenoh ping-pong of the
//! same payloads on the same link, measured by [`dp_bridge::bench`]: two iceoryx2 domains of
//! one run on this machine joined by two `dp-bridge`s over loopback (`tcp/` with user/password,
//! or `tls/` with mutual TLS), Truth A → B and Command B → A one way, one sample in flight, and
//! the same exchange with two plain Zenoh sessions of the same config. The target is the
//! pipeline's: every hop within [`super::TARGET_RATIO`] of the baseline, p50 and p99.

use super::TARGET_RATIO;
use super::machine::loadavg;
use anyhow::Result;
use dp_bridge::bench::{BenchOptions, BenchReport};
use serde_json::json;
use std::fmt::Write as _;

/// The study's figures, its bench.md section and its bench.json object.
pub struct Study {
    pub report: BenchReport,
    pub loads: [[f64; 3]; 2],
}

pub fn study(samples: usize, tls: bool) -> Result<Study> {
    let before = loadavg();
    let opts = BenchOptions {
        samples,
        warmup: (samples / 10).max(50),
        tls,
        direct: true,
    };
    eprintln!(
        "dp bench: the Zenoh bridge, {} round trips over {} loopback",
        samples,
        if tls { "tls/" } else { "tcp/" }
    );
    let report = dp_bridge::bench::run(&opts)?;
    Ok(Study {
        report,
        loads: [before, loadavg()],
    })
}

impl Study {
    pub fn markdown(&self) -> String {
        let r = &self.report;
        let mut s = String::new();
        let _ = writeln!(s, "## Across machines: the Zenoh bridge (`--zenoh`)\n");
        let _ = writeln!(
            s,
            "Two iceoryx2 domains of one run on this machine joined by two dp-bridges over {}; Truth \
             (A → B) answered by a Command (B → A), {} round trips, one sample in flight, each hop \
             one way from the sender's CLOCK_MONOTONIC stamp to the receiver's wake-up. Baseline: the \
             same exchange between two plain Zenoh sessions of the same config and QoS. Load average \
             {:.2} before, {:.2} after.\n",
            r.link, r.samples, self.loads[0][0], self.loads[1][0]
        );
        let _ = writeln!(
            s,
            "| hop | bytes | bridged p50 (µs) | bridged p99 (µs) | raw Zenoh p50 (µs) | raw Zenoh p99 (µs) | p50 ratio | p99 ratio | target ≤ {TARGET_RATIO}× |"
        );
        let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|");
        for ((b, raw), (_, q50, q99)) in r.bridged.iter().zip(&r.raw).zip(r.ratios()) {
            let ok = if q50 <= TARGET_RATIO && q99 <= TARGET_RATIO {
                "met"
            } else {
                "**not met**"
            };
            let bytes = if b.bytes == 0 {
                "—".to_string()
            } else {
                b.bytes.to_string()
            };
            let _ = writeln!(
                s,
                "| {} | {bytes} | {:.1} | {:.1} | {:.1} | {:.1} | {q50:.2} | {q99:.2} | {ok} |",
                b.hop, b.p50_us, b.p99_us, raw.p50_us, raw.p99_us
            );
        }
        s
    }

    pub fn json(&self) -> serde_json::Value {
        let r = &self.report;
        json!({
            "link": r.link,
            "round_trips": r.samples,
            "unit": "us",
            "loadavg_before": self.loads[0],
            "loadavg_after": self.loads[1],
            "target_ratio": TARGET_RATIO,
            "hops": r.bridged.iter().zip(&r.raw).zip(r.ratios()).map(|((b, raw), (_, q50, q99))| json!({
                "hop": b.hop,
                "payload_bytes": b.bytes,
                "bridged": b,
                "raw_zenoh": raw,
                "ratio_p50": q50,
                "ratio_p99": q99,
                "within_target_p50": q50 <= TARGET_RATIO,
                "within_target_p99": q99 <= TARGET_RATIO,
            })).collect::<Vec<_>>(),
        })
    }
}
