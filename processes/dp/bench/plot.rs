//! latency.png: the distribution of every hop beside its baseline.

use super::HOPS;
use super::pingpong::PpAcc;
use anyhow::Result;
use dp_msgs::LatencySource;
use dp_transport::latency::source_key;
use hdrhistogram::Histogram;
use std::path::Path;

/// Share of samples per logarithmic bin (20 per decade) against the bin's centre (µs).
pub(super) fn log_bins(h: &Histogram<u64>) -> Vec<(f64, f64)> {
    const PER_DECADE: f64 = 20.0;
    let n = h.len().max(1) as f64;
    let mut bins: std::collections::BTreeMap<i64, u64> = std::collections::BTreeMap::new();
    for v in h.iter_recorded() {
        let x = (v.value_iterated_to() as f64 / 1e3).max(1e-3);
        *bins.entry((x.log10() * PER_DECADE).floor() as i64).or_default() += v.count_at_value();
    }
    let (Some(&lo), Some(&hi)) = (bins.keys().next(), bins.keys().next_back()) else {
        return Vec::new();
    };
    (lo - 1..=hi + 1)
        .map(|b| {
            let c = bins.get(&b).copied().unwrap_or(0);
            (10f64.powf((b as f64 + 0.5) / PER_DECADE), 100.0 * c as f64 / n)
        })
        .collect()
}

pub(super) fn plot(
    path: &Path,
    lat: &dp_transport::latency::LatencyTotals,
    pp: &[&PpAcc],
    mode: &str,
) -> Result<(), String> {
    use plotters::prelude::*;
    dp_sim::plots::register_font().map_err(|e| e.to_string())?;
    let colors = dp_sim::plots::SERIES_COLOURS;
    let (top, bottom) = curves(lat, pp);
    let (xr, yr) = ranges(&top, &bottom);
    let err = |e: DrawingAreaErrorKind<_>| format!("{}: {e}", path.display());
    let root = BitMapBackend::new(path, (1400, 1100)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let (a, b) = root.split_vertically(550);
    for (area, lines, title) in [
        (&a, &top, format!("Pipeline latency distributions — {mode}")),
        (
            &b,
            &bottom,
            "Raw iceoryx2 ping-pong baseline, same waiting mode".to_string(),
        ),
    ] {
        let mut chart = ChartBuilder::on(area)
            .caption(title, ("sans-serif", 22))
            .margin(12)
            .x_label_area_size(45)
            .y_label_area_size(70)
            .build_cartesian_2d(xr.clone().log_scale(), yr.clone())
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("latency (µs, log scale)")
            .y_desc("samples per bin (%, 20 bins per decade)")
            .label_style(("sans-serif", 15))
            .axis_desc_style(("sans-serif", 16))
            .draw()
            .map_err(err)?;
        for (k, (label, pts)) in lines.iter().enumerate() {
            let c = colors[k % colors.len()];
            chart
                .draw_series(LineSeries::new(pts.iter().copied(), c.stroke_width(2)))
                .map_err(err)?
                .label(label.clone())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 15))
            .draw()
            .map_err(err)?;
    }
    root.present().map_err(err)?;
    Ok(())
}

/// A labelled curve: (latency µs, % of samples) per log bin.
type Curve = (String, Vec<(f64, f64)>);

/// The pipeline's curves (its hops, the end-to-end tick, the observer step) and the raw
/// ping-pong baselines' one-way curves.
fn curves(lat: &dp_transport::latency::LatencyTotals, pp: &[&PpAcc]) -> (Vec<Curve>, Vec<Curve>) {
    let mut top: Vec<Curve> = Vec::new();
    for (s, _) in HOPS {
        if let Some(h) = lat.histogram(s) {
            top.push((format!("{} (pipeline)", source_key(s)), log_bins(h)));
        }
    }
    for s in [LatencySource::EndToEnd, LatencySource::ObserverStep] {
        if let Some(h) = lat.histogram(s) {
            top.push((source_key(s).to_string(), log_bins(h)));
        }
    }
    let bottom: Vec<Curve> = pp
        .iter()
        .map(|x| (format!("{} (RTT/2)", x.label()), log_bins(&x.one_way)))
        .collect();
    (top, bottom)
}

/// Both panels' axis ranges: latency (log, with a margin) and the largest share.
fn ranges(top: &[Curve], bottom: &[Curve]) -> (std::ops::Range<f64>, std::ops::Range<f64>) {
    let all = top.iter().chain(bottom).flat_map(|(_, p)| p.iter());
    let (mut xmin, mut xmax, mut ymax) = (f64::MAX, f64::MIN, 0.0f64);
    for &(x, y) in all {
        if y > 0.0 {
            xmin = xmin.min(x);
            xmax = xmax.max(x);
        }
        ymax = ymax.max(y);
    }
    if xmin >= xmax {
        xmin = 0.1;
        xmax = 1e4;
    }
    ((xmin / 1.5)..(xmax * 1.5), 0.0..(ymax * 1.1).max(1.0))
}
