//! `dp bench --zenoh [--tls]`: the bridged hops against a raw Zenoh ping-pong of the
//! same payloads on the same link, measured by [`dp_bridge::bench`]: two iceoryx2 domains of
//! one run on this machine joined by two `dp-bridge`s over loopback (`tcp/` with user/password,
//! or `quic/` with mutual TLS), Truth A → B and Command B → A one way, one sample in flight, and
//! the same exchange with two plain Zenoh sessions of the same config. The target is the
//! pipeline's: every hop within [`super::TARGET_RATIO`] of the baseline, p50 and p99.

//!
//! Then the split run's whole-scenario time against the one-host run: `dp run` lockstep of the
//! scenario on one domain, and the same run split — plant and sensors | observer and
//! controller — over two domains of this machine, each side its own `dp run` with its
//! in-process bridge, over the same kind of link (certificates from `dp_bridge::certs`).

use super::TARGET_RATIO;
use super::machine::loadavg;
use anyhow::{Context, Result, bail};
use dp_bridge::bench::{BenchOptions, BenchReport};
use serde_json::json;
use std::fmt::Write as _;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Instant;

/// The study's figures, its bench.md section and its bench.json object.
pub struct Study {
    pub report: BenchReport,
    pub loads: [[f64; 3]; 2],
    pub split: SplitTiming,
}

/// What the split-run timing runs.
pub struct SplitSpec<'a> {
    pub scenario: &'a Path,
    pub duration_s: f64,
    /// Where the three runs write (`one_host/`, `host_a/`, `host_b/`).
    pub out: &'a Path,
    /// The bench's run name (the runs' names are derived from it).
    pub name: &'a str,
}

/// The split run against the one-host run, lockstep, whole process wall clock.
pub struct SplitTiming {
    pub simulated_s: f64,
    pub one_host_s: f64,
    /// From the start of host A's `dp run` to the end of both sides.
    pub split_s: f64,
    /// Host A's timeseries.csv equals the one-host run's, byte for byte.
    pub identical: bool,
}

impl SplitTiming {
    pub fn ratio(&self) -> f64 {
        self.split_s / self.one_host_s
    }
}

fn dp_run(args: &[String]) -> Result<std::process::Child> {
    let exe = std::env::current_exe().context("the dp executable")?;
    Command::new(exe)
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .context("starting dp run")
}

fn wait_ok(c: std::process::Child, what: &str) -> Result<()> {
    let o = c.wait_with_output()?;
    if !o.status.success() {
        bail!("{what} failed ({}):\n{}", o.status, String::from_utf8_lossy(&o.stderr));
    }
    Ok(())
}

fn split_timing(spec: &SplitSpec, tls: bool) -> Result<SplitTiming> {
    let proto = if tls { "quic" } else { "tcp" };
    let port = dp_bridge::bench::free_port()?;
    let endpoint = format!("{proto}/127.0.0.1:{port}");
    let certs_dir = spec.out.join("certs");
    let set = dp_bridge::certs::write(&certs_dir, &dp_bridge::certs::default_names(), &endpoint)?;
    let (listen, connect) = if tls {
        (&set.listen, &set.connect)
    } else {
        (&set.listen_tcp, &set.connect_tcp)
    };
    let duration = spec.duration_s.to_string();
    let scenario = spec.scenario.display().to_string();
    let run = |out: &str, name: String| -> Vec<String> {
        let out = spec.out.join(out).display().to_string();
        [
            "run",
            &scenario,
            "--out",
            &out,
            "--no-plots",
            "--duration",
            &duration,
            "--name",
            &name,
        ]
        .iter()
        .map(|s| s.to_string())
        .collect()
    };
    eprintln!(
        "dp bench: the split run against the one-host run, {} s simulated over {proto}/ loopback",
        spec.duration_s
    );
    let t0 = Instant::now();
    wait_ok(
        dp_run(&run("one_host", format!("{}-1h", spec.name)))?,
        "the one-host dp run",
    )?;
    let one_host_s = t0.elapsed().as_secs_f64();
    let link = format!("{}-split", spec.name);
    let side = |a: bool| -> Vec<String> {
        let (out, roles, flag, config) = if a {
            ("host_a", "plant,sensors", "--zenoh-listen", listen)
        } else {
            ("host_b", "observer,controller", "--zenoh-connect", connect)
        };
        let mut v = run(out, format!("{}-{}", spec.name, if a { "a" } else { "b" }));
        for x in [
            "--zenoh-run",
            &link,
            "--roles",
            roles,
            flag,
            &endpoint,
            "--zenoh-config",
            &config.display().to_string(),
        ] {
            v.push(x.to_string());
        }
        v
    };
    let t0 = Instant::now();
    let a = dp_run(&side(true))?;
    let b = dp_run(&side(false))?;
    let (ra, rb) = (wait_ok(a, "host A's dp run"), wait_ok(b, "host B's dp run"));
    let split_s = t0.elapsed().as_secs_f64();
    ra?;
    rb?;
    let csv = |d: &str| std::fs::read(spec.out.join(d).join("timeseries.csv"));
    let identical = csv("one_host")? == csv("host_a")?;
    Ok(SplitTiming {
        simulated_s: spec.duration_s,
        one_host_s,
        split_s,
        identical,
    })
}

pub fn study(samples: usize, tls: bool, split: &SplitSpec) -> Result<Study> {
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
        if tls { "quic/" } else { "tcp/" }
    );
    let report = dp_bridge::bench::run(&opts)?;
    let after = loadavg();
    let split = split_timing(split, tls)?;
    Ok(Study {
        report,
        loads: [before, after],
        split,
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
        let t = &self.split;
        let _ = writeln!(
            s,
            "\nThe split run (plant, sensors | observer, controller; two domains of this machine, \
             each side its own `dp run` with its bridge) against the one-host `dp run`, lockstep, \
             {} s simulated, whole process:\n",
            t.simulated_s
        );
        let _ = writeln!(s, "| run | wall (s) | × real time |\n|---|---|---|");
        for (what, w) in [("one host", t.one_host_s), ("split over Zenoh", t.split_s)] {
            let _ = writeln!(s, "| {what} | {w:.3} | {:.0} |", t.simulated_s / w);
        }
        let _ = writeln!(
            s,
            "\nSplit / one host: {:.2}×; host A's timeseries.csv {} the one-host run's.",
            t.ratio(),
            if t.identical {
                "byte-identical to"
            } else {
                "**differs from**"
            }
        );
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
            "split_run": {
                "simulated_s": self.split.simulated_s,
                "one_host_wall_s": self.split.one_host_s,
                "split_wall_s": self.split.split_s,
                "ratio": self.split.ratio(),
                "byte_identical": self.split.identical,
            },
        })
    }
}
