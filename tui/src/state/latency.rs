//! Latency panes: the interval histograms the processes publish (hdrhistogram V2, ns) are
//! deserialised and added into a cumulative histogram and a sliding-window one. All three have
//! the same bounds, so `add` and `subtract` never fail on range. Quantiles and bars are computed
//! when a histogram changes, never per frame: a histogram of these bounds holds ≈ 27 000 counters.

use dp_msgs::LatencySource;
use hdrhistogram::Histogram;
use hdrhistogram::serialization::Deserializer;
use std::collections::VecDeque;

/// A latency message whose histogram cannot be used (hdrhistogram's message).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum HistogramError {
    #[error("{0}")]
    Decode(String),
    #[error("{0}")]
    Add(String),
}

/// Lowest and highest trackable latency (ns) and significant figures, the same in every process.
pub const LOW_NS: u64 = 1;
pub const HIGH_NS: u64 = 60_000_000_000;
pub const SIGFIG: u8 = 3;

/// Most bars a pane shows (powers of two of ns).
pub const MAX_BARS: usize = 20;

/// The panes in display order.
pub const SOURCES: [LatencySource; 7] = [
    LatencySource::ObserverStep,
    LatencySource::EndToEnd,
    LatencySource::PlantTick,
    LatencySource::TruthChannel,
    LatencySource::MeasChannel,
    LatencySource::EstChannel,
    LatencySource::CtlChannel,
];

pub fn source_name(s: LatencySource) -> &'static str {
    match s {
        LatencySource::ObserverStep => "observer step",
        LatencySource::PlantTick => "plant tick (sub-steps)",
        LatencySource::TruthChannel => "truth: plant → sensors",
        LatencySource::MeasChannel => "meas: sensors → observer",
        LatencySource::EstChannel => "est: observer → controller",
        LatencySource::CtlChannel => "cmd: controller → plant",
        LatencySource::EndToEnd => "end-to-end tick",
    }
}

pub fn new_histogram() -> Histogram<u64> {
    Histogram::new_with_bounds(LOW_NS, HIGH_NS, SIGFIG).expect("constant bounds are valid")
}

/// Quantiles of one histogram (ns).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Stats {
    pub count: u64,
    pub p50: u64,
    pub p90: u64,
    pub p99: u64,
    pub p999: u64,
    pub max: u64,
}

impl Stats {
    fn of(h: &Histogram<u64>) -> Stats {
        if h.is_empty() {
            return Stats::default();
        }
        Stats {
            count: h.len(),
            p50: h.value_at_quantile(0.50),
            p90: h.value_at_quantile(0.90),
            p99: h.value_at_quantile(0.99),
            p999: h.value_at_quantile(0.999),
            max: h.max(),
        }
    }
}

/// One bar: the count of samples in [lower_ns, 2·lower_ns).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Bucket {
    pub lower_ns: u64,
    pub count: u64,
}

fn buckets(h: &Histogram<u64>) -> Vec<Bucket> {
    if h.is_empty() {
        return Vec::new();
    }
    let lo = h.min_nz().max(1).ilog2();
    let hi = h.max().max(1).ilog2();
    let lo = lo.max(hi.saturating_sub(MAX_BARS as u32 - 1));
    (lo..=hi)
        .map(|k| {
            let lower = 1u64 << k;
            // Everything below the first bar goes into it, so the bars add up to the count.
            let from = if k == lo { 0 } else { lower };
            Bucket {
                lower_ns: lower,
                count: h.count_between(from, (lower << 1) - 1),
            }
        })
        .collect()
}

/// Quantiles and bars of one histogram, recomputed when it changes.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Summary {
    pub stats: Stats,
    pub bars: Vec<Bucket>,
}

impl Summary {
    fn of(h: &Histogram<u64>) -> Summary {
        Summary {
            stats: Stats::of(h),
            bars: buckets(h),
        }
    }
}

/// One latency source: cumulative since the TUI started, and over the last `window_ms`.
#[derive(Debug, Clone)]
pub struct LatencyPane {
    pub source: LatencySource,
    cumulative: Histogram<u64>,
    window: Histogram<u64>,
    /// The intervals inside the window: (receive time ms, serialised histogram).
    intervals: VecDeque<(u64, Vec<u8>)>,
    pub cum: Summary,
    pub win: Summary,
    /// Last tick the newest interval covered.
    pub last_tick: Option<u64>,
    /// Messages that could not be decoded.
    pub bad_messages: u64,
}

impl LatencyPane {
    fn new(source: LatencySource) -> Self {
        Self {
            source,
            cumulative: new_histogram(),
            window: new_histogram(),
            intervals: VecDeque::new(),
            cum: Summary::default(),
            win: Summary::default(),
            last_tick: None,
            bad_messages: 0,
        }
    }

    fn decode(bytes: &[u8]) -> Result<Histogram<u64>, HistogramError> {
        Deserializer::new()
            .deserialize::<u64, _>(&mut &bytes[..])
            .map_err(|e| HistogramError::Decode(format!("{e:?}")))
    }

    fn add(&mut self, at_ms: u64, tick: u64, bytes: &[u8]) -> Result<(), HistogramError> {
        let h = Self::decode(bytes)?;
        self.cumulative
            .add(&h)
            .map_err(|e| HistogramError::Add(format!("{e:?}")))?;
        self.window.add(&h).map_err(|e| HistogramError::Add(format!("{e:?}")))?;
        self.intervals.push_back((at_ms, bytes.to_vec()));
        self.last_tick = Some(tick);
        self.cum = Summary::of(&self.cumulative);
        self.win = Summary::of(&self.window);
        Ok(())
    }

    /// Drops the intervals received before `now_ms − window_ms`.
    fn expire(&mut self, now_ms: u64, window_ms: u64) {
        let mut changed = false;
        while let Some((at, bytes)) = self.intervals.front() {
            if at + window_ms > now_ms {
                break;
            }
            let ok = Self::decode(bytes).is_ok_and(|h| self.window.subtract(&h).is_ok());
            self.intervals.pop_front();
            if !ok {
                self.rebuild_window();
            }
            changed = true;
        }
        if changed {
            self.win = Summary::of(&self.window);
        }
    }

    fn rebuild_window(&mut self) {
        self.window.reset();
        for (_, bytes) in &self.intervals {
            if let Ok(h) = Self::decode(bytes) {
                let _ = self.window.add(&h);
            }
        }
    }
}

/// All latency panes.
#[derive(Debug, Clone)]
pub struct LatencyPanes {
    pub panes: Vec<LatencyPane>,
    /// Length of the sliding window (ms of wall-clock time).
    pub window_ms: u64,
}

impl LatencyPanes {
    pub fn new(window_ms: u64) -> Self {
        Self {
            panes: SOURCES.iter().map(|&s| LatencyPane::new(s)).collect(),
            window_ms,
        }
    }

    pub fn pane(&self, source: LatencySource) -> &LatencyPane {
        self.panes
            .iter()
            .find(|p| p.source == source)
            .expect("every source has a pane")
    }

    /// Adds an interval histogram received at `at_ms`.
    pub fn add(&mut self, at_ms: u64, source: LatencySource, tick: u64, bytes: &[u8]) -> Result<(), HistogramError> {
        let window_ms = self.window_ms;
        let pane = self
            .panes
            .iter_mut()
            .find(|p| p.source == source)
            .expect("every source has a pane");
        pane.expire(at_ms, window_ms);
        let r = pane.add(at_ms, tick, bytes);
        if r.is_err() {
            pane.bad_messages += 1;
        }
        r
    }

    /// Time has passed: intervals that left the window are taken out of it.
    pub fn expire(&mut self, now_ms: u64) {
        let window_ms = self.window_ms;
        for p in &mut self.panes {
            p.expire(now_ms, window_ms);
        }
    }
}

/// Serialises a histogram as the processes do (V2, uncompressed): for tests and fake data.
pub fn serialize(h: &Histogram<u64>) -> Vec<u8> {
    use hdrhistogram::serialization::{Serializer, V2Serializer};
    let mut out = Vec::new();
    V2Serializer::new()
        .serialize(h, &mut out)
        .expect("serialising into a Vec cannot fail");
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn interval(values: &[u64]) -> Vec<u8> {
        let mut h = new_histogram();
        for &v in values {
            h.record(v).unwrap();
        }
        serialize(&h)
    }

    #[test]
    fn intervals_add_into_cumulative_and_window() {
        let mut l = LatencyPanes::new(10_000);
        l.add(0, LatencySource::ObserverStep, 10, &interval(&[1000; 99]))
            .unwrap();
        l.add(1000, LatencySource::ObserverStep, 20, &interval(&[50_000]))
            .unwrap();
        let p = l.pane(LatencySource::ObserverStep);
        assert_eq!(p.cum.stats.count, 100);
        assert_eq!(p.win.stats.count, 100);
        assert_eq!(p.cum.stats.p50, 1000);
        assert_eq!(p.cum.stats.p99, 1000);
        assert!(p.cum.stats.max >= 50_000 && p.cum.stats.max < 50_100);
        assert_eq!(p.last_tick, Some(20));
        let total: u64 = p.cum.bars.iter().map(|b| b.count).sum();
        assert_eq!(total, 100);
        assert_eq!(p.cum.bars.first().map(|b| b.lower_ns), Some(512));
    }

    #[test]
    fn the_window_forgets_old_intervals_and_the_cumulative_does_not() {
        let mut l = LatencyPanes::new(10_000);
        l.add(0, LatencySource::EndToEnd, 1, &interval(&[2_000_000; 10]))
            .unwrap();
        l.add(6_000, LatencySource::EndToEnd, 2, &interval(&[3000; 10]))
            .unwrap();
        l.expire(10_000);
        let p = l.pane(LatencySource::EndToEnd);
        assert_eq!(p.win.stats.count, 10);
        assert!(p.win.stats.max < 3010);
        assert_eq!(p.cum.stats.count, 20);
        l.expire(16_000);
        let p = l.pane(LatencySource::EndToEnd);
        assert_eq!(p.win.stats, Stats::default());
        assert!(p.win.bars.is_empty());
        assert_eq!(p.cum.stats.count, 20);
    }

    #[test]
    fn garbage_is_counted_not_fatal() {
        let mut l = LatencyPanes::new(10_000);
        assert!(l.add(0, LatencySource::MeasChannel, 1, b"not a histogram").is_err());
        assert_eq!(l.pane(LatencySource::MeasChannel).bad_messages, 1);
        assert_eq!(l.pane(LatencySource::MeasChannel).cum.stats.count, 0);
    }

    #[test]
    fn a_histogram_with_other_bounds_still_adds_when_in_range() {
        let mut h = Histogram::<u64>::new_with_bounds(1, 1_000_000_000, 2).unwrap();
        h.record(5000).unwrap();
        let mut l = LatencyPanes::new(10_000);
        l.add(0, LatencySource::PlantTick, 1, &serialize(&h)).unwrap();
        assert_eq!(l.pane(LatencySource::PlantTick).cum.stats.count, 1);
    }
}
