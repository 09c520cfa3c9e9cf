//! bench.md: the figures against their targets, the machine and the commands.

use super::machine::Machine;
use super::pingpong::PpAcc;
use super::{Hop, TARGET_RATIO, Throughput, us};
use dp_msgs::LatencySource;
use dp_pipeline::bench::Stats;
use dp_transport::latency::{ALL_SOURCES, source_key, source_meaning};
use std::path::Path;

pub(super) fn summary(hops: &[Hop]) -> String {
    let mut s = String::from("hop (us)          pipeline p50/p99   baseline p50/p99   ratio p50/p99\n");
    for h in hops {
        s.push_str(&format!(
            "  {:<15} {:>8.1} {:>8.1}  {:>8.1} {:>8.1}    {:>5.2} {:>5.2}{}\n",
            source_key(h.source),
            us(h.pipe.p50_ns),
            us(h.pipe.p99_ns),
            us(h.base.p50_ns),
            us(h.base.p99_ns),
            h.r50(),
            h.r99(),
            if h.r50() <= TARGET_RATIO && h.r99() <= TARGET_RATIO {
                ""
            } else {
                "  (over 1.5x)"
            }
        ));
    }
    s
}

pub(super) struct MdInput<'a> {
    pub(super) date: &'a str,
    pub(super) m: &'a Machine,
    pub(super) loads: [[f64; 3]; 3],
    pub(super) command: &'a str,
    pub(super) mode_text: &'a str,
    pub(super) scenario: &'a Path,
    pub(super) duration: f64,
    pub(super) ticks: u64,
    pub(super) pipe_wall: f64,
    pub(super) loop_s: f64,
    pub(super) round_trips: u64,
    pub(super) hops: &'a [Hop],
    pub(super) lat: &'a dp_transport::latency::LatencyTotals,
    pub(super) pp: &'a [PpAcc],
    /// CPU per tick (ns): the launcher, the four processes.
    pub(super) cpu_tick: (u64, u64),
    pub(super) throughput: &'a [Throughput],
    pub(super) plot: bool,
    pub(super) bench_s: f64,
    /// `--exec` roles, and the hops nobody measured (received by an outside stage).
    pub(super) exec: &'a [String],
    pub(super) unmeasured: &'a [&'static str],
}

pub(super) fn row(name: &str, s: &Stats) -> String {
    format!(
        "| {name} | {} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} |\n",
        s.count,
        us(s.p50_ns),
        us(s.p90_ns),
        us(s.p99_ns),
        us(s.p99_9_ns),
        us(s.max_ns)
    )
}

pub(super) fn markdown(i: &MdInput) -> String {
    let mut s = String::from("# Pipeline latency (dp bench)\n\n");
    s.push_str(&header(i));
    s.push_str(&hop_table(i));
    s.push_str(&distributions(i));
    if !i.throughput.is_empty() {
        s.push_str(&throughput(i.throughput));
    }
    if i.plot {
        s.push_str("\n![latency distributions](latency.png)\n");
    }
    s
}

/// The date, machine, load, command and what was run.
fn header(i: &MdInput) -> String {
    let l = |x: &[f64; 3]| format!("{:.2} / {:.2} / {:.2}", x[0], x[1], x[2]);
    format!(
        "- Date: {}\n- Machine: `{}`{}, {} cores (allowed CPUs {:?}), Linux {}\n\
         - Load average (1/5/15 min): {} before, {} before the pipeline run, {} after\n\
         - Command: `{}`\n- Waiting: {}\n\
         - Pipeline: lockstep, {} ({} s simulated, {} ticks) in {:.2} s ({:.2} s barrier to last row); \
         CPU per tick {:.1} µs in the launcher (with its set-up and the evaluation at the end), \
         {:.1} µs in the four processes together\n\
         - Baseline: raw iceoryx2 ping-pong between two processes per payload, same QoS helper, \
         ports, waiting and pinning, own run prefix; {} round trips per payload (half before, half \
         after the pipeline run); one-way = round trip / 2\n- Latency part of the benchmark (ping-pongs and pipeline run): {:.1} s\n\n",
        i.date,
        i.m.cpu_model,
        i.m.mhz.map_or(String::new(), |f| format!(" ({f:.0} MHz)")),
        i.m.cores,
        i.m.allowed_cpus,
        i.m.kernel,
        l(&i.loads[0]),
        l(&i.loads[1]),
        l(&i.loads[2]),
        i.command,
        i.mode_text,
        i.scenario.display(),
        i.duration,
        i.ticks,
        i.pipe_wall,
        i.loop_s,
        us(i.cpu_tick.0),
        us(i.cpu_tick.1),
        i.round_trips,
        i.bench_s,
    )
}

/// Each hop against its baseline, the outside stages and the end-to-end tick.
fn hop_table(i: &MdInput) -> String {
    let mut s = format!(
        "## Each hop against the ping-pong baseline (µs; target: within {TARGET_RATIO}×)\n\n\
         | hop | payload | pipeline p50 | baseline p50 | ratio p50 | pipeline p99 | baseline p99 | ratio p99 | within {TARGET_RATIO}× |\n\
         |---|---|---|---|---|---|---|---|---|\n"
    );
    for h in i.hops {
        let ok = |r: f64| if r <= TARGET_RATIO { "yes" } else { "no" };
        s.push_str(&format!(
            "| {} | {} ({} B) | {:.1} | {:.1} | {:.2} | {:.1} | {:.1} | {:.2} | p50 {}, p99 {} |\n",
            source_key(h.source),
            h.payload.name(),
            h.payload.bytes(),
            us(h.pipe.p50_ns),
            us(h.base.p50_ns),
            h.r50(),
            us(h.pipe.p99_ns),
            us(h.base.p99_ns),
            h.r99(),
            ok(h.r50()),
            ok(h.r99()),
        ));
    }
    if !i.exec.is_empty() {
        s.push_str(&format!(
            "\nOutside stages (`--exec`): {}. Hops they receive on are timed only if they publish \
             latency histograms; not measured here: {}.\n",
            i.exec.iter().map(|e| format!("`{e}`")).collect::<Vec<_>>().join(", "),
            if i.unmeasured.is_empty() {
                "none".to_string()
            } else {
                i.unmeasured.join(", ")
            }
        ));
    }
    let base_sum: u64 = i.hops.iter().map(|h| h.base.p50_ns).sum();
    if let Some(e2e) = i.lat.histogram(LatencySource::EndToEnd) {
        s.push_str(&format!(
            "\nEnd-to-end (Truth_k published → Ctl_k received by the plant) p50 {:.1} µs: four hand-overs \
             (the four baseline p50s add up to {:.1} µs) plus the sensors, observer and controller steps.\n",
            us(e2e.value_at_quantile(0.5)),
            us(base_sum)
        ));
    }
    s
}

/// Every pipeline source and every ping-pong distribution.
fn distributions(i: &MdInput) -> String {
    let mut s = String::new();
    s.push_str("\n## Every distribution (µs)\n\n| source | count | p50 | p90 | p99 | p99.9 | max |\n|---|---|---|---|---|---|---|\n");
    for src in ALL_SOURCES {
        if let Some(h) = i.lat.histogram(src) {
            s.push_str(&row(
                &format!("{} — {}", source_key(src), source_meaning(src)),
                &Stats::of(h),
            ));
        }
    }
    for x in i.pp {
        s.push_str(&row(&format!("{} — round trip / 2", x.label()), &Stats::of(&x.one_way)));
        s.push_str(&row(
            &format!("{} — forward, send stamp to the echo's send stamp", x.label()),
            &Stats::of(&x.forward),
        ));
        s.push_str(&row(
            &format!("{} — echo delivery, stamp to receive", x.label()),
            &Stats::of(&x.delivery),
        ));
    }
    s
}

/// The whole-scenario runs against their targets.
fn throughput(tp: &[Throughput]) -> String {
    let mut s = String::from(
        "\n## Whole-scenario throughput\n\n| runner | simulated | wall (whole call) | loop | simulated s per wall-clock s | target | met? |\n|---|---|---|---|---|---|---|\n",
    );
    for t in tp {
        let (target, met) = t.against_target(tp);
        s.push_str(&format!(
            "| {} | {:.0} s | {:.2} s | {:.2} s | {:.0} | {target} | {} |\n",
            t.runner,
            t.simulated_s,
            t.wall_s,
            t.loop_s,
            t.factor(),
            if met { "yes" } else { "no" }
        ));
    }
    s.push_str(
        "\nBoth runs wrote the same timeseries.csv (compared byte for byte). \
         `dp-lab floor` gives the floor under dp run / dp simulate on this machine.\n",
    );
    s
}
