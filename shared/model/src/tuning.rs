//! What a tuning engineer judges a gain set by: the observer's frequency response for
//! given gains, windowed quality figures of an estimate (against the truth when there is one,
//! and the innovation's statistics, which a real vessel has too), and the sea's peak frequency
//! ω̂_p from the measured position, on which the wave filter's ω_o should sit.
//!
//! The frequency response is that of the observer (eqs. 35–39) linearised about rest: heading
//! ψ = 0 (R(y_ψ) = I), ν̂ = 0, b̂ = 0, the vessel at the set-point, τ_ctl = 0. The crane term
//! τ̂_crane = k̂ Δ (eqs. 40–42) then reduces to the spring k′ η̂ (eq. 34 with k0 = F_meas / l0;
//! the K5 correction multiplies ỹ by the offset and drops out at first order, the tip shift c is
//! an input of its own). With the state x = [ξ̂ (6), η̂ (3), b̂ (3), ν̂ (3)] and ỹ = y − η̂ − C_w ξ̂:
//!
//! ```text
//! ξ̂' = A_w ξ̂ + K1 ỹ            η̂' = ν̂ + K2 ỹ
//! b̂' = −T_b⁻¹ b̂ + K3 ỹ         ν̂' = M⁻¹(−D ν̂ + b̂ + K4 ỹ − k′ η̂)
//! ```
//!
//! so x' = A x + G y with A = A0 − G C, G = [K1; K2; K3; M⁻¹ K4], and at s = jω
//! η̂(s) = C_η (sI − A)⁻¹ G y(s) (the low-frequency estimate, with the notch at ω_o) and
//! ŷ_w(s) = C_w (sI − A)⁻¹ G y(s) (the wave filter: the wave-frequency part of the measurement
//! the observer takes out). [`frequency_response`] gives the diagonal of both 3×3 transfer
//! matrices — the response of a DOF's estimate to that DOF's measurement. With the velocity loop
//! left out (K3 = K4 = 0, no crane) and K1, K2 on the gain rule, y → η̂ is the closed form
//! ω_c (s² + 2λω_o s + ω_o²) / ((s + ω_c)(s² + 2ζ_n ω_o s + ω_o²)) (Fossen & Strand 1999), with
//! |H(jω_o)| = (λ/ζ_n) ω_c / |jω_o + ω_c|, and y → ŷ_w is 2(ζ_n − λ)ω_o s / (s² + 2ζ_n ω_o s + ω_o²),
//! 1 − λ/ζ_n at ω_o.

use crate::analysis::{self, Whiteness};
use crate::math::{Mat3, ssa};
use crate::observer::ObserverSpec;
use nalgebra::{Complex, SMatrix};
use std::collections::VecDeque;

type C64 = Complex<f64>;
const N: usize = 15;

/// The response at one frequency, per DOF (surge, sway, yaw).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Response {
    /// ω (rad/s).
    pub omega: f64,
    /// |η̂_i / y_i| (-): the low-frequency estimate.
    pub position: [f64; 3],
    /// |ŷ_w,i / y_i| (-): the wave filter.
    pub wave: [f64; 3],
}

/// The frequencies the tuning chart shows: `n` points, logarithmically spaced from `from` to
/// `to` (rad/s, 0.01–3 in the TUI).
pub fn log_grid(from: f64, to: f64, n: usize) -> Vec<f64> {
    let (a, b) = (from.ln(), to.ln());
    (0..n)
        .map(|i| (a + (b - a) * i as f64 / (n.max(2) - 1) as f64).exp())
        .collect()
}

/// The linearised observer's system matrix A and input matrix G (see the module text) for the
/// resolved set-up `spec` and the mooring stiffness k0 (N/m; 0 or no crane in `spec`: no spring).
fn linear_system(spec: &ObserverSpec, k0: f64) -> Result<(SMatrix<f64, N, N>, SMatrix<f64, N, 3>), crate::ModelError> {
    let m3 = |a: &[[f64; 3]; 3]| Mat3::from_fn(|i, j| a[i][j]);
    let m_inv = m3(&spec.m)
        .try_inverse()
        .ok_or(crate::ModelError::SingularMass { of: "observer" })?;
    let d = m3(&spec.d);
    let spring = match spec.crane {
        Some((tip, _)) if k0 != 0.0 => {
            let rc = (tip[0] * tip[0] + tip[1] * tip[1]).sqrt();
            Mat3::new(k0, 0.0, 0.0, 0.0, k0, -rc * k0, 0.0, -rc * k0, rc * rc * k0)
        }
        _ => Mat3::zeros(),
    };
    let mut a0 = SMatrix::<f64, N, N>::zeros();
    for i in 0..3 {
        // A_w (eq. 58): ξ₁' = ξ₂, ξ₂' = −ω_o² ξ₁ − 2λω_o ξ₂.
        a0[(i, 3 + i)] = 1.0;
        a0[(3 + i, i)] = -spec.omega_o[i] * spec.omega_o[i];
        a0[(3 + i, 3 + i)] = -2.0 * spec.lambda[i] * spec.omega_o[i];
        // η̂' = ν̂; b̂' = −b̂/T_b.
        a0[(6 + i, 12 + i)] = 1.0;
        a0[(9 + i, 9 + i)] = -1.0 / spec.t_b[i];
    }
    // ν̂' = M⁻¹(−D ν̂ + b̂ − k′ η̂).
    let (mdv, mb, mk) = (-(m_inv * d), m_inv, -(m_inv * spring));
    for i in 0..3 {
        for j in 0..3 {
            a0[(12 + i, 12 + j)] = mdv[(i, j)];
            a0[(12 + i, 9 + j)] = mb[(i, j)];
            a0[(12 + i, 6 + j)] = mk[(i, j)];
        }
    }
    let mut g = SMatrix::<f64, N, 3>::zeros();
    let k4 = m_inv * m3(&spec.k4);
    for j in 0..3 {
        for i in 0..6 {
            g[(i, j)] = spec.k1[i][j];
        }
        for i in 0..3 {
            g[(6 + i, j)] = spec.k2[i][j];
            g[(9 + i, j)] = spec.k3[i][j];
            g[(12 + i, j)] = k4[(i, j)];
        }
    }
    // ỹ = y − C x with C picking η̂ and ξ̂₂ (ŷ = η̂ + C_w ξ̂, eq. 36).
    let mut c = SMatrix::<f64, 3, N>::zeros();
    for i in 0..3 {
        c[(i, 3 + i)] = 1.0;
        c[(i, 6 + i)] = 1.0;
    }
    Ok((a0 - g * c, g))
}

/// The response of the linearised observer (module text) at each of `omegas` (rad/s).
pub fn frequency_response(spec: &ObserverSpec, k0: f64, omegas: &[f64]) -> Result<Vec<Response>, crate::ModelError> {
    let (a, g) = linear_system(spec, k0)?;
    let ac = a.map(|v| C64::new(v, 0.0));
    let gc = g.map(|v| C64::new(v, 0.0));
    omegas
        .iter()
        .map(|&w| {
            let mut m = -ac;
            for i in 0..N {
                m[(i, i)] += C64::new(0.0, w);
            }
            let x = m
                .lu()
                .solve(&gc)
                .ok_or(crate::ModelError::SingularResponse { omega: w })?;
            Ok(Response {
                omega: w,
                position: std::array::from_fn(|i| x[(6 + i, i)].norm()),
                wave: std::array::from_fn(|i| x[(3 + i, i)].norm()),
            })
        })
        .collect()
}

/// The quality windows the TUI offers (s of simulated time).
pub const WINDOWS_S: [f64; 3] = [30.0, 60.0, 300.0];

/// The lags (samples) of the innovation's whiteness figures: 1, 2, 5, 10 and 20 steps (0.1 to
/// 2 s at 10 Hz, the wave periods' range).
pub const LAGS: [usize; 5] = [1, 2, 5, 10, 20];

/// One step of an estimator as the quality figures see it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Estimate − truth of N, E (m), ψ (rad, wrapped), when the run has a truth.
    pub error: Option<[f64; 3]>,
    /// Innovation ỹ = y − ŷ (m, m, rad).
    pub innovation: [f64; 3],
}

impl Sample {
    /// From the estimate η̂, the truth's [N, E, ψ] (if any) and the innovation.
    pub fn new(eta: [f64; 3], truth: Option<[f64; 3]>, innovation: [f64; 3]) -> Self {
        Self {
            error: truth.map(|t| [eta[0] - t[0], eta[1] - t[1], ssa(eta[2] - t[2])]),
            innovation,
        }
    }
}

/// The figures of one DOF over a window.
#[derive(Debug, Clone, PartialEq)]
pub struct DofFigures {
    /// Signed mean of estimate − truth (m or rad), `None` without a truth.
    pub mean_error: Option<f64>,
    /// Root mean square of estimate − truth (m or rad).
    pub rmse: Option<f64>,
    /// Innovation mean, std and normalised autocorrelation at [`LAGS`] (`None`: too few samples
    /// or a constant innovation).
    pub innovation: Option<Whiteness>,
}

/// The figures of an estimator over a window.
#[derive(Debug, Clone, PartialEq)]
pub struct Figures {
    /// Samples used and the span they cover (s).
    pub n: usize,
    pub span_s: f64,
    /// Whether the window is full (otherwise the figures cover what has been seen).
    pub full: bool,
    pub dof: [DofFigures; 3],
}

/// The last steps of an estimator, enough for the longest window, and their figures over any
/// window up to it.
#[derive(Debug, Clone, PartialEq)]
pub struct QualityWindow {
    dt: f64,
    cap: usize,
    buf: VecDeque<Sample>,
}

impl QualityWindow {
    /// A window of at most `longest_s` s of steps of `dt` s.
    pub fn new(dt: f64, longest_s: f64) -> Self {
        let cap = samples_in(longest_s, dt);
        Self {
            dt,
            cap,
            buf: VecDeque::with_capacity(cap + 1),
        }
    }

    pub fn push(&mut self, s: Sample) {
        if self.buf.len() == self.cap {
            self.buf.pop_front();
        }
        self.buf.push_back(s);
    }

    pub fn clear(&mut self) {
        self.buf.clear();
    }

    pub fn len(&self) -> usize {
        self.buf.len()
    }

    pub fn is_empty(&self) -> bool {
        self.buf.is_empty()
    }

    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// The figures over the last `window_s` s (all samples if fewer): per DOF the signed mean
    /// and RMSE of the error, computed directly over the samples that have an error, and the
    /// innovation statistics of [`analysis::whiteness`] at [`LAGS`]. `None` when empty.
    pub fn figures(&self, window_s: f64) -> Option<Figures> {
        let want = samples_in(window_s, self.dt);
        let n = want.min(self.buf.len());
        if n == 0 {
            return None;
        }
        let tail = self.buf.range(self.buf.len() - n..);
        let mut innov: [Vec<f64>; 3] = Default::default();
        let (mut sum, mut sq, mut with_truth) = ([0.0; 3], [0.0; 3], 0usize);
        for s in tail {
            for i in 0..3 {
                innov[i].push(s.innovation[i]);
            }
            if let Some(e) = s.error {
                with_truth += 1;
                for i in 0..3 {
                    sum[i] += e[i];
                    sq[i] += e[i] * e[i];
                }
            }
        }
        let m = with_truth as f64;
        let dof = std::array::from_fn(|i| DofFigures {
            mean_error: (with_truth > 0).then(|| sum[i] / m),
            rmse: (with_truth > 0).then(|| (sq[i] / m).sqrt()),
            innovation: analysis::whiteness(&innov[i], &LAGS),
        });
        Some(Figures {
            n,
            span_s: n as f64 * self.dt,
            full: n == want,
            dof,
        })
    }
}

/// Steps of `dt` in `span_s` (at least 1).
fn samples_in(span_s: f64, dt: f64) -> usize {
    ((span_s / dt).round() as usize).max(1)
}

/// Running sums of an estimator's steps, for the figures over a whole period (a gain version
/// while it was in force): mean and RMSE of the error, innovation mean and std.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Running {
    pub n: u64,
    pub with_truth: u64,
    sum_e: [f64; 3],
    sum_e2: [f64; 3],
    sum_i: [f64; 3],
    sum_i2: [f64; 3],
}

impl Running {
    pub fn push(&mut self, s: &Sample) {
        self.n += 1;
        for i in 0..3 {
            self.sum_i[i] += s.innovation[i];
            self.sum_i2[i] += s.innovation[i] * s.innovation[i];
        }
        if let Some(e) = s.error {
            self.with_truth += 1;
            for i in 0..3 {
                self.sum_e[i] += e[i];
                self.sum_e2[i] += e[i] * e[i];
            }
        }
    }

    /// Signed mean error per DOF.
    pub fn mean_error(&self) -> Option<[f64; 3]> {
        let m = self.with_truth as f64;
        (self.with_truth > 0).then(|| std::array::from_fn(|i| self.sum_e[i] / m))
    }

    /// RMSE per DOF.
    pub fn rmse(&self) -> Option<[f64; 3]> {
        let m = self.with_truth as f64;
        (self.with_truth > 0).then(|| std::array::from_fn(|i| (self.sum_e2[i] / m).sqrt()))
    }

    pub fn innovation_mean(&self) -> Option<[f64; 3]> {
        let n = self.n as f64;
        (self.n > 0).then(|| std::array::from_fn(|i| self.sum_i[i] / n))
    }

    /// Sample standard deviation (n − 1) per DOF.
    pub fn innovation_std(&self) -> Option<[f64; 3]> {
        let n = self.n as f64;
        (self.n > 1).then(|| {
            std::array::from_fn(|i| {
                let mean = self.sum_i[i] / n;
                ((self.sum_i2[i] - n * mean * mean).max(0.0) / (n - 1.0)).sqrt()
            })
        })
    }
}

/// The sea's peak frequency as the measured position shows it.
#[derive(Debug, Clone, PartialEq)]
pub struct SeaPeak {
    /// ω̂_p (rad/s): the Welch spectrum's peak above the low-frequency band, parabola-refined.
    pub omega: f64,
    /// Half-width of its uncertainty (rad/s): half the frequency resolution.
    pub half_width: f64,
    /// Segments averaged (≈ 1.9 degrees of freedom each with Hann windows and 50 % overlap).
    pub segments: usize,
    /// Peak density over the median density of the band searched (-).
    pub prominence: f64,
    /// Whether the peak stands out of the estimate's own scatter: the prominence exceeds the
    /// ratio of the 97.5 % and 2.5 % quantiles of χ²(ν)/ν, ν = 1.9 × segments — the 95 %
    /// intervals of the peak and of the median density do not overlap.
    pub significant: bool,
    /// The spectrum itself (rad/s, units² s/rad), for the plot.
    pub spectrum: analysis::Spectrum,
}

/// Lowest frequency searched for the sea's peak (rad/s): below it lies the vessel's
/// low-frequency motion (DP periods of minutes).
pub const SEA_BAND_FROM: f64 = 0.2;
/// Highest frequency searched (rad/s): the top of the tuning chart.
pub const SEA_BAND_TO: f64 = 3.0;

/// Quantile of χ²(ν) by Wilson–Hilferty for the standard normal quantile `z`.
fn chi2_quantile(nu: f64, z: f64) -> f64 {
    let a = 2.0 / (9.0 * nu);
    nu * (1.0 - a + z * a.sqrt()).powi(3).max(0.0)
}

/// ω̂_p of a measured record `x` (m or rad) sampled every `dt` s: Welch's spectrum with segments
/// of `segment_s` s (rounded to whole samples), its peak between [`SEA_BAND_FROM`] and
/// [`SEA_BAND_TO`], and how far it stands out. `None` if the record is shorter than a segment.
pub fn sea_peak(x: &[f64], dt: f64, segment_s: f64) -> Option<SeaPeak> {
    let seg = samples_in(segment_s, dt);
    let s = analysis::welch(x, dt, seg)?;
    let (omega, half_width) = analysis::peak(&s, SEA_BAND_FROM)?;
    let mut band: Vec<f64> = s
        .omega
        .iter()
        .zip(&s.density)
        .filter(|(w, _)| **w > SEA_BAND_FROM && **w <= SEA_BAND_TO)
        .map(|(_, d)| *d)
        .collect();
    if band.is_empty() {
        return None;
    }
    band.sort_by(f64::total_cmp);
    let median = band[band.len() / 2];
    let top = band[band.len() - 1];
    let prominence = if median > 0.0 { top / median } else { f64::INFINITY };
    let nu = 1.9 * s.segments as f64;
    let spread = chi2_quantile(nu, 1.96) / chi2_quantile(nu, -1.96).max(1e-12);
    Some(SeaPeak {
        omega,
        half_width,
        segments: s.segments,
        prominence,
        significant: prominence > spread,
        spectrum: s,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::Vec3;
    use crate::observer::Observer;
    use crate::test_support::{meas, paper_gains, s175_model};
    use crate::waves::{Jonswap, WaveComponents};
    use dp_config::gains::{K5Form, Scaling, TipCorrection};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, StandardNormal};

    fn spec(scaling: Scaling, zero_velocity_loop: bool) -> ObserverSpec {
        let mut g = paper_gains(scaling, K5Form::Additive, TipCorrection::Rotation);
        if zero_velocity_loop {
            g.k3 = [[0.0; 3]; 3];
            g.k4 = [[0.0; 3]; 3];
        }
        let (m, d) = s175_model();
        Observer::new(&g, m, d, Vec3::zeros(), None).unwrap().spec()
    }

    /// The Fossen & Strand closed forms at s = jω: (y → η̂, y → ŷ_w).
    fn closed_form(w: f64, wo: f64, lambda: f64, zeta: f64, wc: f64) -> (f64, f64) {
        let s = C64::new(0.0, w);
        let p = s * s + 2.0 * lambda * wo * s + wo * wo;
        let q = s * s + 2.0 * zeta * wo * s + wo * wo;
        (
            (wc * p / ((s + wc) * q)).norm(),
            (2.0 * (zeta - lambda) * wo * s / q).norm(),
        )
    }

    #[test]
    fn without_the_velocity_loop_the_response_is_the_closed_form_notch() {
        let grid = log_grid(0.01, 3.0, 60);
        let r = frequency_response(&spec(Scaling::Literal, true), 0.0, &grid).unwrap();
        for x in &r {
            let (pos, wave) = closed_form(x.omega, 0.8, 0.4, 0.8, 1.0);
            for i in 0..3 {
                assert!(
                    (x.position[i] - pos).abs() < 1e-9,
                    "ω {}: {} vs {pos}",
                    x.omega,
                    x.position[i]
                );
                assert!(
                    (x.wave[i] - wave).abs() < 1e-9,
                    "ω {}: {} vs {wave}",
                    x.omega,
                    x.wave[i]
                );
            }
        }
        // At ω_o: |H| = (λ/ζ_n) ω_c/|jω_o + ω_c| = 0.5/1.2806 and the wave filter 1 − λ/ζ_n.
        let at = frequency_response(&spec(Scaling::Literal, true), 0.0, &[0.8]).unwrap()[0];
        assert!((at.position[0] - 0.5 / (0.64f64 + 1.0).sqrt()).abs() < 1e-12, "{at:?}");
        assert!((at.wave[2] - 0.5).abs() < 1e-12, "{at:?}");
        // A notch: above and below ω_o the estimate passes more.
        let near = frequency_response(&spec(Scaling::Literal, true), 0.0, &[0.6, 1.05]).unwrap();
        assert!(near.iter().all(|x| x.position[0] > at.position[0]));
        // The grid: ends and log spacing.
        assert!((grid[0] - 0.01).abs() < 1e-15 && (grid[59] - 3.0).abs() < 1e-12);
        assert!(((grid[1] / grid[0]) - (grid[59] / grid[58])).abs() < 1e-9);
    }

    /// The linearisation is the observer: a sine of the north measurement through
    /// `Observer::step` (forward Euler at 5 ms) has the amplitude the response predicts, with
    /// the mass-scaled K3, K4 whose velocity loop does change it at low frequency.
    #[test]
    fn the_response_matches_the_stepped_observer() {
        let g = paper_gains(Scaling::MassScaled, K5Form::Additive, TipCorrection::Rotation);
        let (m, d) = s175_model();
        for w in [0.1, 0.8] {
            let mut o = Observer::new(&g, m, d, Vec3::zeros(), None).unwrap();
            let pred = frequency_response(&o.spec(), 0.0, &[w]).unwrap()[0];
            let dt = 0.005;
            let settle = 300.0 + 20.0 * std::f64::consts::TAU / w;
            let span = 5.0 * std::f64::consts::TAU / w;
            let (mut t, mut peak) = (0.0, 0.0f64);
            while t < settle + span {
                let e = o
                    .step(&meas((w * t).sin(), 0.0, 0.0, 0.0, 0.0, 0.0), &Vec3::zeros(), dt)
                    .unwrap();
                if t > settle {
                    peak = peak.max(e.eta[0].abs());
                }
                t += dt;
            }
            // Forward Euler at ω dt ≤ 0.004 and the sampled peak: within 1 %.
            assert!(
                (peak - pred.position[0]).abs() < 0.01 * pred.position[0],
                "ω {w}: stepped {peak}, linear {}",
                pred.position[0]
            );
        }
        // The mass-scaled velocity loop is visible at 0.1 rad/s (it is not the closed form).
        let full = frequency_response(&spec(Scaling::MassScaled, false), 0.0, &[0.1]).unwrap()[0];
        let (cf, _) = closed_form(0.1, 0.8, 0.4, 0.8, 1.0);
        assert!((full.position[0] - cf).abs() > 0.01, "{} vs {cf}", full.position[0]);
    }

    #[test]
    fn the_window_figures_are_the_direct_ones() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut q = QualityWindow::new(0.1, 60.0);
        let mut all = Vec::new();
        for k in 0..1000 {
            let n: f64 = StandardNormal.sample(&mut rng);
            let truth = (k % 7 != 0).then_some([0.0, 1.0, 3.1]);
            // Heading estimate across ±π from the truth: the error wraps to −0.2 + …
            let s = Sample::new([0.3 + 0.1 * n, 1.0 - 0.2 * n, -3.1], truth, [n, 2.0 * n, 0.5 + n]);
            q.push(s);
            all.push(s);
        }
        assert_eq!(q.len(), 600);
        let f = q.figures(30.0).unwrap();
        assert_eq!((f.n, f.full), (300, true));
        let tail = &all[700..];
        let errs: Vec<[f64; 3]> = tail.iter().filter_map(|s| s.error).collect();
        for i in 0..3 {
            let mean = errs.iter().map(|e| e[i]).sum::<f64>() / errs.len() as f64;
            let rmse = (errs.iter().map(|e| e[i] * e[i]).sum::<f64>() / errs.len() as f64).sqrt();
            assert!((f.dof[i].mean_error.unwrap() - mean).abs() < 1e-12);
            assert!((f.dof[i].rmse.unwrap() - rmse).abs() < 1e-12);
            let inn: Vec<f64> = tail.iter().map(|s| s.innovation[i]).collect();
            assert_eq!(f.dof[i].innovation, analysis::whiteness(&inn, &LAGS));
        }
        // The heading error wrapped: −3.1 − 3.1 + 2π ≈ 0.083.
        assert!((f.dof[2].mean_error.unwrap() - (2.0 * std::f64::consts::PI - 6.2)).abs() < 1e-12);
        // A window longer than what is kept uses all of it, and says it is not full.
        let f = q.figures(300.0).unwrap();
        assert_eq!((f.n, f.full), (600, false));
        // Running sums over everything equal the direct figures over everything.
        let mut r = Running::default();
        all.iter().for_each(|s| r.push(s));
        let errs: Vec<[f64; 3]> = all.iter().filter_map(|s| s.error).collect();
        let rm = (errs.iter().map(|e| e[1] * e[1]).sum::<f64>() / errs.len() as f64).sqrt();
        assert!((r.rmse().unwrap()[1] - rm).abs() < 1e-12);
        let inn: Vec<f64> = all.iter().map(|s| s.innovation[2]).collect();
        let w = analysis::whiteness(&inn, &LAGS).unwrap();
        assert!((r.innovation_mean().unwrap()[2] - w.mean).abs() < 1e-12);
        assert!((r.innovation_std().unwrap()[2] - w.std).abs() < 1e-9);
        // No truth: no error figures, the innovation's still there.
        let mut q = QualityWindow::new(0.1, 30.0);
        for k in 0..50 {
            q.push(Sample::new([0.0; 3], None, [k as f64, 0.0, 0.0]));
        }
        let f = q.figures(30.0).unwrap();
        assert!(f.dof[0].rmse.is_none() && f.dof[0].innovation.is_some() && f.dof[1].innovation.is_none());
    }

    /// Ten minutes of a measured north at 10 Hz in sea state 2: a slow DP motion of 0.3 m,
    /// the wave-frequency motion (a JONSWAP record, ω_p 0.8 rad/s) and white position noise.
    /// ω̂_p lies within 5 % of ω_p and is significant; noise alone gives no significant peak.
    #[test]
    fn the_sea_peak_of_a_measured_position_is_omega_p() {
        let spec = Jonswap {
            hs: 0.5,
            omega_p: 0.8,
            gamma: 3.3,
        };
        let mut rng = ChaCha8Rng::seed_from_u64(21);
        let waves = WaveComponents::realise(&spec, 400, 0.2, 3.0, &mut rng);
        let dt = 0.1;
        let x: Vec<f64> = (0..6000)
            .map(|i| {
                let t = i as f64 * dt;
                let n: f64 = StandardNormal.sample(&mut rng);
                0.3 * (0.02 * t).sin() + 0.2 * waves.elevation(t) + 0.02 * n
            })
            .collect();
        let p = sea_peak(&x, dt, 102.4).unwrap();
        assert!((p.omega - 0.8).abs() <= 0.05 * 0.8, "ω̂_p {} rad/s", p.omega);
        assert!(p.significant && p.prominence > 10.0, "{} {}", p.prominence, p.segments);
        assert!((p.half_width - std::f64::consts::PI / 1024.0 / dt).abs() < 1e-12);
        let noise: Vec<f64> = (0..6000).map(|_| StandardNormal.sample(&mut rng)).collect();
        let p = sea_peak(&noise, dt, 102.4).unwrap();
        assert!(
            !p.significant,
            "noise: prominence {} with {} segments",
            p.prominence, p.segments
        );
        assert!(sea_peak(&noise[..500], dt, 102.4).is_none());
    }
}
