//! Statistics for judging an estimate where no truth exists: the innovation's mean,
//! standard deviation and whiteness, and the spectrum of a measured record (Welch) with its peak
//! frequency — the sea's ω_p, on which the wave filter's ω_o should sit.

use std::f64::consts::{PI, TAU};

/// Mean, standard deviation and normalised autocorrelation of a series.
#[derive(Debug, Clone, PartialEq)]
pub struct Whiteness {
    pub n: usize,
    pub mean: f64,
    /// Sample standard deviation (n − 1).
    pub std: f64,
    /// The lags asked for (samples) and the normalised autocorrelation r_k at each.
    pub lags: Vec<usize>,
    pub acf: Vec<f64>,
    /// The 95 % band of a white series' r_k: ±1.96/√n (Box, Jenkins & Reinsel).
    pub band: f64,
}

impl Whiteness {
    /// Ljung–Box portmanteau statistic Q = n(n+2) Σ r_k² / (n − k) over the lags; for a white
    /// series it follows χ² with as many degrees of freedom as lags (Ljung & Box 1978).
    pub fn ljung_box(&self) -> f64 {
        let n = self.n as f64;
        n * (n + 2.0)
            * self
                .lags
                .iter()
                .zip(&self.acf)
                .map(|(&k, r)| r * r / (n - k as f64))
                .sum::<f64>()
    }

    /// White at the 5 % level: Q below the 95 % quantile of χ²(h), h the number of lags
    /// (Wilson–Hilferty: h (1 − 2/(9h) + 1.645 √(2/(9h)))³, within 1 % of the exact quantile
    /// for h ≥ 3).
    pub fn is_white(&self) -> bool {
        let h = self.lags.len() as f64;
        let q95 = h * (1.0 - 2.0 / (9.0 * h) + 1.645 * (2.0 / (9.0 * h)).sqrt()).powi(3);
        self.ljung_box() <= q95
    }

    /// The lags whose r_k lies outside the ±1.96/√n band (what a plot with the band shows).
    pub fn outside_band(&self) -> Vec<usize> {
        self.lags
            .iter()
            .zip(&self.acf)
            .filter(|(_, r)| r.abs() > self.band)
            .map(|(&k, _)| k)
            .collect()
    }
}

/// The innovation statistics of `x` at `lags` (samples): mean, std and
/// r_k = Σ (x_t − x̄)(x_{t+k} − x̄) / Σ (x_t − x̄)². `None` for fewer than 3 samples, a lag not
/// below n, a non-finite sample or a constant series.
pub fn whiteness(x: &[f64], lags: &[usize]) -> Option<Whiteness> {
    let n = x.len();
    if n < 3 || lags.iter().any(|&k| k >= n) || x.iter().any(|v| !v.is_finite()) {
        return None;
    }
    let mean = x.iter().sum::<f64>() / n as f64;
    let ss: f64 = x.iter().map(|v| (v - mean).powi(2)).sum();
    if ss <= 0.0 {
        return None;
    }
    let acf = lags
        .iter()
        .map(|&k| (0..n - k).map(|t| (x[t] - mean) * (x[t + k] - mean)).sum::<f64>() / ss)
        .collect();
    Some(Whiteness {
        n,
        mean,
        std: (ss / (n - 1) as f64).sqrt(),
        lags: lags.to_vec(),
        acf,
        band: 1.96 / (n as f64).sqrt(),
    })
}

/// A one-sided power spectral density estimate.
#[derive(Debug, Clone, PartialEq)]
pub struct Spectrum {
    /// Frequencies (rad/s), 0 to the Nyquist frequency.
    pub omega: Vec<f64>,
    /// Density (units² s/rad), so that Σ S Δω is the variance.
    pub density: Vec<f64>,
    /// Segments averaged (each gives ≈ 2 degrees of freedom; Hann with 50 % overlap ≈ 1.9 K).
    pub segments: usize,
    /// Frequency resolution Δω (rad/s).
    pub resolution: f64,
}

/// Welch's estimate of the one-sided spectrum of `x` sampled every `dt` s: Hann-windowed
/// segments of `segment` samples with 50 % overlap, each detrended by its mean, periodograms
/// averaged (Welch 1967). `None` if the record is shorter than one segment or `segment < 8`.
pub fn welch(x: &[f64], dt: f64, segment: usize) -> Option<Spectrum> {
    if segment < 8 || x.len() < segment || !dt.is_finite() || dt <= 0.0 {
        return None;
    }
    let window: Vec<f64> = (0..segment)
        .map(|i| 0.5 - 0.5 * (TAU * i as f64 / segment as f64).cos())
        .collect();
    let u: f64 = window.iter().map(|w| w * w).sum::<f64>();
    let bins = segment / 2 + 1;
    let mut density = vec![0.0; bins];
    let step = segment / 2;
    let mut segments = 0;
    let mut start = 0;
    // The DFT of each bin by a rotating phasor (direct, O(L²) per segment: a few ms here).
    let mut buf = vec![0.0; segment];
    while start + segment <= x.len() {
        let seg = &x[start..start + segment];
        let m = seg.iter().sum::<f64>() / segment as f64;
        for (b, (v, w)) in buf.iter_mut().zip(seg.iter().zip(&window)) {
            *b = (v - m) * w;
        }
        for (k, d) in density.iter_mut().enumerate() {
            let (s, c) = (-TAU * k as f64 / segment as f64).sin_cos();
            let (mut re, mut im) = (0.0, 0.0);
            let (mut pr, mut pi) = (1.0, 0.0);
            for v in &buf {
                re += v * pr;
                im += v * pi;
                let npr = pr * c - pi * s;
                pi = pr * s + pi * c;
                pr = npr;
            }
            *d += re * re + im * im;
        }
        segments += 1;
        start += step;
    }
    // Periodogram → one-sided density per rad/s: |X|² dt / (U · 2π), doubled off DC and Nyquist.
    let scale = dt / (u * TAU * segments as f64);
    for (k, d) in density.iter_mut().enumerate() {
        *d *= scale
            * if k == 0 || (segment.is_multiple_of(2) && k == bins - 1) {
                1.0
            } else {
                2.0
            };
    }
    let resolution = TAU / (segment as f64 * dt);
    Some(Spectrum {
        omega: (0..bins).map(|k| k as f64 * resolution).collect(),
        density,
        segments,
        resolution,
    })
}

/// The peak of a spectrum above `min_omega` (rad/s, e.g. to leave out the low-frequency motion):
/// the largest bin refined by a parabola through it and its neighbours, with the half-width of
/// its uncertainty (half the resolution). `None` if no bin lies above `min_omega`.
pub fn peak(s: &Spectrum, min_omega: f64) -> Option<(f64, f64)> {
    let (k, _) = s
        .density
        .iter()
        .enumerate()
        .filter(|(k, _)| s.omega[*k] > min_omega)
        .max_by(|a, b| a.1.total_cmp(b.1))?;
    let w = s.omega[k];
    if k == 0 || k + 1 >= s.density.len() {
        return Some((w, s.resolution / 2.0));
    }
    let (a, b, c) = (s.density[k - 1], s.density[k], s.density[k + 1]);
    let den = a - 2.0 * b + c;
    let shift = if den.abs() > 0.0 { 0.5 * (a - c) / den } else { 0.0 };
    Some((w + shift.clamp(-0.5, 0.5) * s.resolution, s.resolution / 2.0))
}

/// The Nyquist frequency of a sample interval (rad/s).
pub fn nyquist(dt: f64) -> f64 {
    PI / dt
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::waves::{Jonswap, WaveComponents};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, StandardNormal};

    fn white(n: usize, seed: u64) -> Vec<f64> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..n).map(|_| StandardNormal.sample(&mut rng)).collect()
    }

    #[test]
    fn white_noise_is_white_and_coloured_noise_is_not() {
        let lags: Vec<usize> = (1..=10).collect();
        // A 5 % test: of 20 white records, at most 3 may be called coloured (P(> 3) ≈ 1.6 %).
        let coloured = (0..20)
            .filter(|&seed| !whiteness(&white(4000, seed), &lags).unwrap().is_white())
            .count();
        assert!(coloured <= 3, "{coloured} of 20 white records called coloured");
        let w = whiteness(&white(4000, 3), &lags).unwrap();
        // Mean and std of N(0, 1) within 3 standard errors.
        assert!(
            w.mean.abs() < 3.0 / (4000f64).sqrt() && (w.std - 1.0).abs() < 0.04,
            "{w:?}"
        );
        // AR(1) with a = 0.8: r_k = 0.8^k, far outside the band.
        let e = white(4000, 4);
        let mut x = vec![0.0; e.len()];
        for t in 1..e.len() {
            x[t] = 0.8 * x[t - 1] + e[t];
        }
        let c = whiteness(&x, &lags).unwrap();
        assert!(!c.is_white());
        assert_eq!(
            c.outside_band(),
            lags,
            "every lag of an AR(1) with a = 0.8 lies outside the band"
        );
        for (k, r) in lags.iter().zip(&c.acf) {
            // r_k = 0.8^k; its standard error at n = 4000 is below 0.05 for these lags.
            assert!((r - 0.8f64.powi(*k as i32)).abs() < 0.06, "lag {k}: {r}");
        }
        assert!(whiteness(&[1.0, 1.0, 1.0], &[1]).is_none());
        assert!(whiteness(&[1.0, f64::NAN, 2.0], &[1]).is_none());
    }

    #[test]
    fn welch_keeps_the_variance_and_finds_a_sine() {
        let dt = 0.1;
        let x: Vec<f64> = (0..6000).map(|i| 2.0 * (0.9 * i as f64 * dt).sin()).collect();
        let s = welch(&x, dt, 512).unwrap();
        let var: f64 = s.density.iter().sum::<f64>() * s.resolution;
        assert!((var - 2.0).abs() < 0.05 * 2.0, "variance {var}, expected 2");
        let (w, half) = peak(&s, 0.05).unwrap();
        assert!((w - 0.9).abs() <= half, "peak {w} ± {half}");
    }

    /// A long JONSWAP record of sea state 2 (Hs 0.5 m, ω_p 0.8 rad/s, γ 3.3), 1 h at 10 Hz:
    /// the Welch peak lies within 5 % of ω_p.
    #[test]
    fn the_peak_of_a_jonswap_record_is_its_omega_p() {
        let spec = Jonswap {
            hs: 0.5,
            omega_p: 0.8,
            gamma: 3.3,
        };
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let waves = WaveComponents::realise(&spec, 400, 0.2, 3.0, &mut rng);
        let dt = 0.1;
        let x: Vec<f64> = (0..36_000).map(|i| waves.elevation(i as f64 * dt)).collect();
        let s = welch(&x, dt, 1024).unwrap();
        let (w, _) = peak(&s, 0.1).unwrap();
        assert!((w - 0.8).abs() <= 0.05 * 0.8, "peak {w} rad/s");
        // The estimate's variance is the record's: Hs = 4 √m0 within 5 %.
        let m0: f64 = s.density.iter().sum::<f64>() * s.resolution;
        assert!(
            (4.0 * m0.sqrt() - waves.hs()).abs() < 0.05 * waves.hs(),
            "Hs {}",
            4.0 * m0.sqrt()
        );
        assert!(s.segments >= 60);
        assert!((nyquist(dt) - 31.4159).abs() < 1e-3);
    }
}
