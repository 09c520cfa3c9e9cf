//! Latency monitoring: every process records its step time and the delivery latency of its
//! inputs into hdrhistograms (ns, identical bounds everywhere), sends them about once a second
//! as V2-serialised interval histograms on [`Channel::Latency`](dp_msgs::Channel) and resets
//! them; the launcher adds them up per source and writes `latency.json`.

use crate::ports::Out;
use anyhow::{Result, anyhow};
use dp_msgs::{HISTOGRAM_BYTES, Latency, LatencySource};
use hdrhistogram::Histogram;
use hdrhistogram::serialization::{Deserializer, Serializer, V2DeflateSerializer, V2Serializer};
use serde::Serialize;
use std::collections::BTreeMap;

/// Lowest and highest trackable value (ns) and significant digits of every histogram.
pub const LOW_NS: u64 = 1;
pub const HIGH_NS: u64 = 60_000_000_000;
pub const SIGFIG: u8 = 3;

/// A histogram with the pipeline's bounds.
pub fn histogram() -> Histogram<u64> {
    Histogram::<u64>::new_with_bounds(LOW_NS, HIGH_NS, SIGFIG).expect("valid histogram bounds")
}

pub const ALL_SOURCES: [LatencySource; 7] = [
    LatencySource::PlantTick,
    LatencySource::ObserverStep,
    LatencySource::TruthChannel,
    LatencySource::MeasChannel,
    LatencySource::EstChannel,
    LatencySource::CtlChannel,
    LatencySource::EndToEnd,
];

/// The key of a source in `latency.json`.
pub fn source_key(s: LatencySource) -> &'static str {
    match s {
        LatencySource::ObserverStep => "observer_step",
        LatencySource::PlantTick => "plant_tick",
        LatencySource::TruthChannel => "truth_channel",
        LatencySource::MeasChannel => "meas_channel",
        LatencySource::EstChannel => "est_channel",
        LatencySource::CtlChannel => "ctl_channel",
        LatencySource::EndToEnd => "end_to_end",
    }
}

/// What a source measures (for the summary and the docs).
pub fn source_meaning(s: LatencySource) -> &'static str {
    match s {
        LatencySource::ObserverStep => "observer step (dp-observer)",
        LatencySource::PlantTick => "plant sub-steps of one tick (dp-plant)",
        LatencySource::TruthChannel => "Truth delivery plant -> sensors",
        LatencySource::MeasChannel => "Meas delivery sensors -> observer",
        LatencySource::EstChannel => "Est delivery observer -> controller",
        LatencySource::CtlChannel => "Ctl delivery controller -> plant",
        LatencySource::EndToEnd => "Truth_k published -> Ctl_k received (dp-plant)",
    }
}

fn clamp(ns: u64) -> u64 {
    ns.clamp(LOW_NS, HIGH_NS)
}

/// One process's interval histograms.
pub struct LatencySet {
    hists: Vec<(LatencySource, Histogram<u64>)>,
    ser: V2Serializer,
    deflate: V2DeflateSerializer,
    buf: Vec<u8>,
}

impl LatencySet {
    pub fn new(sources: &[LatencySource]) -> Self {
        Self {
            hists: sources.iter().map(|s| (*s, histogram())).collect(),
            ser: V2Serializer::new(),
            deflate: V2DeflateSerializer::new(),
            buf: Vec::with_capacity(HISTOGRAM_BYTES),
        }
    }

    fn get(&mut self, s: LatencySource) -> Option<&mut Histogram<u64>> {
        self.hists.iter_mut().find(|(k, _)| *k == s).map(|(_, h)| h)
    }

    /// Records one value (ns), clamped to the bounds.
    pub fn record(&mut self, s: LatencySource, ns: u64) {
        if let Some(h) = self.get(s) {
            h.saturating_record(clamp(ns));
        }
    }

    /// Records one value with coordinated-omission correction for samples expected every
    /// `interval_ns` (paced mode).
    pub fn record_correct(&mut self, s: LatencySource, ns: u64, interval_ns: u64) {
        if let Some(h) = self.get(s) {
            let v = clamp(ns);
            if h.record_correct(v, interval_ns.max(1)).is_err() {
                h.saturating_record(v);
            }
        }
    }

    /// Sends every non-empty histogram as a [`Latency`] message covering up to `tick`, then
    /// resets them.
    pub fn flush(&mut self, out: &Out<Latency>, tick: u64) -> Result<()> {
        for i in 0..self.hists.len() {
            if self.hists[i].1.is_empty() {
                continue;
            }
            let msg = self.encode(i, tick)?;
            self.hists[i].1.reset();
            if let Some(m) = msg {
                out.send(m)?;
            }
        }
        Ok(())
    }

    fn encode(&mut self, i: usize, tick: u64) -> Result<Option<Latency>> {
        let (source, h) = &self.hists[i];
        self.buf.clear();
        self.ser
            .serialize(h, &mut self.buf)
            .map_err(|e| anyhow!("serialising the {} histogram: {e:?}", source_key(*source)))?;
        if self.buf.len() > HISTOGRAM_BYTES {
            self.buf.clear();
            self.deflate
                .serialize(h, &mut self.buf)
                .map_err(|e| anyhow!("serialising the {} histogram: {e:?}", source_key(*source)))?;
        }
        if self.buf.len() > HISTOGRAM_BYTES {
            return Ok(None);
        }
        let mut bytes = [0u8; HISTOGRAM_BYTES];
        bytes[..self.buf.len()].copy_from_slice(&self.buf);
        Ok(Some(Latency {
            source: *source,
            tick,
            len: self.buf.len() as u32,
            bytes,
        }))
    }
}

/// The histogram a [`Latency`] message carries.
pub fn decode(msg: &Latency) -> Result<Histogram<u64>> {
    let n = (msg.len as usize).min(HISTOGRAM_BYTES);
    let mut slice = &msg.bytes[..n];
    Deserializer::new()
        .deserialize(&mut slice)
        .map_err(|e| anyhow!("a {} latency message does not decode: {e:?}", source_key(msg.source)))
}

/// The percentiles of a latency histogram (ns), as `latency.json` and `dp bench` report them.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Stats {
    pub count: u64,
    pub p50_ns: u64,
    pub p90_ns: u64,
    pub p99_ns: u64,
    pub p99_9_ns: u64,
    pub max_ns: u64,
    pub mean_ns: f64,
}

impl Stats {
    pub fn of(h: &Histogram<u64>) -> Self {
        Self {
            count: h.len(),
            p50_ns: h.value_at_quantile(0.5),
            p90_ns: h.value_at_quantile(0.9),
            p99_ns: h.value_at_quantile(0.99),
            p99_9_ns: h.value_at_quantile(0.999),
            max_ns: h.max(),
            mean_ns: h.mean(),
        }
    }
}

/// Percentiles of one source, as `latency.json` stores them (ns), with what the source is.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Percentiles {
    #[serde(flatten)]
    pub stats: Stats,
    pub meaning: &'static str,
}

impl Percentiles {
    pub fn of(h: &Histogram<u64>, s: LatencySource) -> Self {
        Self {
            stats: Stats::of(h),
            meaning: source_meaning(s),
        }
    }
}

/// The launcher's sums per source.
pub struct LatencyTotals {
    totals: BTreeMap<u32, (LatencySource, Histogram<u64>)>,
    pub messages: u64,
    pub bad_messages: u64,
}

impl Default for LatencyTotals {
    fn default() -> Self {
        Self::new()
    }
}

impl LatencyTotals {
    pub fn new() -> Self {
        Self {
            totals: BTreeMap::new(),
            messages: 0,
            bad_messages: 0,
        }
    }

    /// Adds one interval histogram.
    pub fn add(&mut self, msg: &Latency) {
        self.messages += 1;
        let h = match decode(msg) {
            Ok(h) => h,
            Err(_) => {
                self.bad_messages += 1;
                return;
            }
        };
        let entry = self
            .totals
            .entry(msg.source as u32)
            .or_insert_with(|| (msg.source, histogram()));
        if entry.1.add(&h).is_err() {
            self.bad_messages += 1;
        }
    }

    /// The summed histogram of a source (None if no message of it arrived).
    pub fn histogram(&self, s: LatencySource) -> Option<&Histogram<u64>> {
        self.totals.get(&(s as u32)).map(|(_, h)| h)
    }

    pub fn percentiles(&self) -> BTreeMap<&'static str, Percentiles> {
        self.totals
            .values()
            .map(|(s, h)| (source_key(*s), Percentiles::of(h, *s)))
            .collect()
    }

    /// `latency.json`: per source count, p50/p90/p99/p99.9/max in ns.
    pub fn to_json(&self, mode: &str, waiting: &str) -> String {
        let v = serde_json::json!({
            "unit": "ns",
            "mode": mode,
            "waiting": waiting,
            "histogram": { "low_ns": LOW_NS, "high_ns": HIGH_NS, "significant_digits": SIGFIG },
            "messages": self.messages,
            "undecodable_messages": self.bad_messages,
            "sources": self.percentiles(),
        });
        serde_json::to_string_pretty(&v).unwrap_or_default() + "\n"
    }

    /// A few lines for stderr (µs).
    pub fn summary(&self) -> String {
        let mut s = String::from("latency (us)            count      p50      p99    p99.9      max\n");
        for (k, p) in self.percentiles() {
            let p = p.stats;
            s.push_str(&format!(
                "  {k:<18} {:>9} {:>8.1} {:>8.1} {:>8.1} {:>8.1}\n",
                p.count,
                p.p50_ns as f64 / 1e3,
                p.p99_ns as f64 / 1e3,
                p.p99_9_ns as f64 / 1e3,
                p.max_ns as f64 / 1e3
            ));
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interval_histograms_round_trip_through_a_message() {
        let mut set = LatencySet::new(&[LatencySource::PlantTick]);
        for v in [1_000u64, 20_000, 35_000, 1_000_000, 90_000_000_000] {
            set.record(LatencySource::PlantTick, v);
        }
        let msg = set.encode(0, 7).unwrap().unwrap();
        let h = decode(&msg).unwrap();
        assert_eq!(h.len(), 5);
        assert_eq!(msg.tick, 7);
        assert!(h.max() >= HIGH_NS / 2, "clamped to the upper bound");
        let mut t = LatencyTotals::new();
        t.add(&msg);
        t.add(&msg);
        assert_eq!(t.percentiles()["plant_tick"].stats.count, 10);
    }
}
