//! Irregular long-crested waves: the JONSWAP spectrum, its seeded harmonic realisation, and the
//! first-order (force RAO) and second-order mean-drift loads on the vessel (eq. 6).
//!
//! Realisation (random-frequency superposition, Fossen 2021 §10.2): ζ(t) = Σ A_k cos(ω_k t + ε_k), A_k = √(2 S(ω_k) Δω), with one
//! uniformly random frequency inside each of N equal intervals (no repetition period) and
//! uniformly random phases. First-order load τ_i = Σ Re{F_i(ω_k, β_r) A_k e^{i(ω_k t + ε_k)}};
//! mean drift τ_i = Σ D_i(ω_k, β_r) A_k² (surge, sway, yaw; no slowly varying part).
//! RAOs are interpolated in their real and imaginary parts (the phases are unwrapped along
//! frequency), clamped at the ends of the frequency grid, and periodic in heading.

use crate::math::{Vec6, bracket};
use crate::oscillators::{Oscillators, RESYNC};
use dp_config::data::RaoTable;
use rand::RngExt;
use std::f64::consts::TAU;

/// JONSWAP spectrum, DNV form (DNV-RP-C205 §3.5.5):
/// S(ω) = (1 − 0.287 ln γ)(5/16) Hs² ω_p⁴ ω⁻⁵ exp(−1.25 (ω_p/ω)⁴) γ^r,
/// r = exp(−(ω − ω_p)² / (2 σ² ω_p²)), σ = 0.07 (ω ≤ ω_p) or 0.09.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Jonswap {
    /// Significant wave height (m).
    pub hs: f64,
    /// Peak frequency (rad/s).
    pub omega_p: f64,
    /// Peak enhancement (-).
    pub gamma: f64,
}

impl Jonswap {
    /// Spectral density S(ω) (m² s/rad).
    pub fn density(&self, w: f64) -> f64 {
        if w <= 0.0 || self.hs <= 0.0 {
            return 0.0;
        }
        let wp = self.omega_p;
        let sigma = if w <= wp { 0.07 } else { 0.09 };
        let r = (-(w - wp).powi(2) / (2.0 * sigma * sigma * wp * wp)).exp();
        (1.0 - 0.287 * self.gamma.ln())
            * (5.0 / 16.0)
            * self.hs.powi(2)
            * wp.powi(4)
            * w.powi(-5)
            * (-1.25 * (wp / w).powi(4)).exp()
            * self.gamma.powf(r)
    }
}

/// A seeded harmonic realisation of a wave spectrum.
#[derive(Debug, Clone, PartialEq)]
pub struct WaveComponents {
    /// Component frequencies ω_k (rad/s).
    pub omega: Vec<f64>,
    /// Amplitudes A_k (m).
    pub amplitude: Vec<f64>,
    /// Phases ε_k (rad).
    pub phase: Vec<f64>,
    /// Interval width Δω (rad/s).
    pub d_omega: f64,
}

impl WaveComponents {
    /// `n` components over `[lo, hi]` rad/s, one random frequency inside each interval.
    pub fn realise(spec: &Jonswap, n: usize, lo: f64, hi: f64, rng: &mut impl rand::Rng) -> Self {
        let d_omega = (hi - lo) / n as f64;
        let mut omega = Vec::with_capacity(n);
        let mut amplitude = Vec::with_capacity(n);
        let mut phase = Vec::with_capacity(n);
        for k in 0..n {
            let w = lo + (k as f64 + rng.random::<f64>()) * d_omega;
            omega.push(w);
            amplitude.push((2.0 * spec.density(w) * d_omega).sqrt());
            phase.push(TAU * rng.random::<f64>());
        }
        Self {
            omega,
            amplitude,
            phase,
            d_omega,
        }
    }

    pub fn len(&self) -> usize {
        self.omega.len()
    }

    pub fn is_empty(&self) -> bool {
        self.omega.is_empty()
    }

    /// Zeroth spectral moment of the realisation, m0 = Σ A_k²/2 (m²).
    pub fn m0(&self) -> f64 {
        self.amplitude.iter().map(|a| 0.5 * a * a).sum()
    }

    /// Significant wave height of the realisation, 4 √m0 (m).
    pub fn hs(&self) -> f64 {
        4.0 * self.m0().sqrt()
    }

    /// Elevation at the body origin ζ(t) (m).
    pub fn elevation(&self, t: f64) -> f64 {
        self.omega
            .iter()
            .zip(&self.amplitude)
            .zip(&self.phase)
            .map(|((w, a), e)| a * (w * t + e).cos())
            .sum()
    }
}

/// Wave loads of one realisation on the vessel, tabulated per data-set heading so that a step
/// only interpolates in heading.
#[derive(Debug, Clone)]
pub struct WaveLoads {
    n: usize,
    /// Phasors of the components, stepped with the plant, padded to whole blocks of [`LANES`].
    osc: Oscillators,
    /// Quantised relative heading the coefficients were last interpolated at.
    beta_set: i64,
    /// Heading grid step (rad); headings are 0, Δ, …, 2π − Δ.
    d_heading: f64,
    n_heading: usize,
    /// Re/Im of A_k F_i(ω_k, β_h), index [(h * 6 + dof) * n + k].
    c_re: Vec<f64>,
    c_im: Vec<f64>,
    /// Σ_k D_i(ω_k, β_h) A_k² per heading for surge, sway, yaw (N, N, N m).
    drift: Vec<[f64; 3]>,
    first_order: bool,
    drift_on: bool,
    /// Coefficients interpolated at the current relative heading, one block per [`LANES`]
    /// components k = LANES j .. LANES j + LANES − 1: rows 0..6 Re(c_k,dof), rows 6..12
    /// −Im(c_k,dof), the components side by side in the lanes (zeros past the last component).
    cur: Vec<Block>,
    /// The rotations e^{iω_k dt/2} and e^{iω_k dt} in the same blocks: sin, cos of the half
    /// step, sin, cos of the whole step (the bits of `Oscillators::rotations`; pads 0, 1).
    rot: Vec<[Lanes; 4]>,
    cur_drift: [f64; 3],
    /// The phasors one step ahead, computed with the stage loads (as `Oscillators::ahead(1.0)`
    /// does) and swapped in by [`WaveLoads::advance`]; valid for the oscillator step in
    /// `next_for`.
    next_cos: Vec<f64>,
    next_sin: Vec<f64>,
    next_for: Option<u64>,
    /// Stage loads last computed: (oscillator step, quantised heading, loads).
    stages: Option<(u64, i64, [Vec6; 3])>,
    /// The CPU has AVX and FMA: the sums run with 256-bit fused multiply-adds (the same bits
    /// as the portable build, whose `mul_add` is the correctly rounded libm `fma`).
    fma: bool,
}

/// Components summed side by side: component k adds to lane k mod `LANES` of each sum.
const LANES: usize = 4;
type Lanes = [f64; LANES];
/// Re of the six DOF, then −Im of the six DOF, of `LANES` components.
type Block = [Lanes; 12];

/// The inputs of one pass over the wave components for the stage loads at t + dt/2 and t + dt.
struct StagePass<'a> {
    cur: &'a [Block],
    rot: &'a [[Lanes; 4]],
    cos: &'a [f64],
    sin: &'a [f64],
}

/// Adds the share Re(c_k,dof) cos θ_k − Im(c_k,dof) sin θ_k of one block of components to the
/// lanes of the six sums (eq. 6, first order): the term as one product and one fused
/// multiply-add, Re·cos + (−Im·sin), then added to its lane. Two roundings at the term's
/// magnitude and one at the sum's, where the plain form `acc + (Re·cos − Im·sin)` has three
/// at the term's and one at the sum's.
#[inline(always)]
fn add_block(acc: &mut [Lanes; 6], b: &Block, c: &Lanes, s: &Lanes) {
    for d in 0..6 {
        for l in 0..LANES {
            acc[d][l] += b[d][l].mul_add(c[l], b[6 + d][l] * s[l]);
        }
    }
}

/// The six loads from their lane sums, always in the order (l0 + l1) + (l2 + l3).
#[inline(always)]
fn reduce(acc: &[Lanes; 6]) -> [f64; 6] {
    let mut out = [0.0; 6];
    for d in 0..6 {
        out[d] = (acc[d][0] + acc[d][1]) + (acc[d][2] + acc[d][3]);
    }
    out
}

/// The phasors p e^{iα} lane by lane from (cos, sin) of p and (sin, cos) of α: the products of
/// `Oscillators::ahead` (multiplies and an add, never fused), so the same bits.
#[inline(always)]
fn rotate(c: &Lanes, s: &Lanes, sa: &Lanes, ca: &Lanes) -> (Lanes, Lanes) {
    let (mut rc, mut rs) = ([0.0; LANES], [0.0; LANES]);
    for l in 0..LANES {
        rc[l] = c[l] * ca[l] - s[l] * sa[l];
        rs[l] = s[l] * ca[l] + c[l] * sa[l];
    }
    (rc, rs)
}

/// Block `j` of a phasor array (its length is a whole number of blocks).
#[inline(always)]
fn lanes(v: &[f64], j: usize) -> Lanes {
    v[j * LANES..(j + 1) * LANES].try_into().expect("whole blocks")
}

/// Σ_k over the components of one set of phasors (`first_order`'s sum), portable build.
fn sum_portable(cur: &[Block], cos: &[f64], sin: &[f64]) -> [f64; 6] {
    let mut acc = [[0.0; LANES]; 6];
    for (j, b) in cur.iter().enumerate() {
        add_block(&mut acc, b, &lanes(cos, j), &lanes(sin, j));
    }
    reduce(&acc)
}

/// The same sums with AVX and FMA: each lane of each 256-bit operation is the portable build's
/// scalar operation (`mul_add` is the correctly rounded fused multiply-add in both).
#[cfg(target_arch = "x86_64")]
mod avx {
    use super::{Block, LANES, Lanes, reduce};
    use std::arch::x86_64::*;

    #[inline(always)]
    unsafe fn load(v: &Lanes) -> __m256d {
        // SAFETY: a `Lanes` is four f64 in a row.
        unsafe { _mm256_loadu_pd(v.as_ptr()) }
    }

    #[inline(always)]
    unsafe fn at(v: &[f64], j: usize) -> __m256d {
        assert!((j + 1) * LANES <= v.len());
        // SAFETY: the four values j·LANES.. are inside `v` (asserted).
        unsafe { _mm256_loadu_pd(v.as_ptr().add(j * LANES)) }
    }

    #[inline(always)]
    unsafe fn add_block(acc: &mut [__m256d; 6], b: &Block, c: __m256d, s: __m256d) {
        for d in 0..6 {
            // SAFETY: AVX and FMA are enabled in every caller.
            unsafe {
                let t = _mm256_fmadd_pd(load(&b[d]), c, _mm256_mul_pd(load(&b[6 + d]), s));
                acc[d] = _mm256_add_pd(acc[d], t);
            }
        }
    }

    #[inline(always)]
    unsafe fn rotate(c: __m256d, s: __m256d, sa: &Lanes, ca: &Lanes) -> (__m256d, __m256d) {
        // SAFETY: AVX is enabled in every caller.
        unsafe {
            let (sa, ca) = (load(sa), load(ca));
            (
                _mm256_sub_pd(_mm256_mul_pd(c, ca), _mm256_mul_pd(s, sa)),
                _mm256_add_pd(_mm256_mul_pd(s, ca), _mm256_mul_pd(c, sa)),
            )
        }
    }

    #[inline(always)]
    fn lanes_of(acc: &[__m256d; 6]) -> [Lanes; 6] {
        let mut out = [[0.0; LANES]; 6];
        for d in 0..6 {
            // SAFETY: `out[d]` is four f64 in a row; AVX is enabled in every caller.
            unsafe { _mm256_storeu_pd(out[d].as_mut_ptr(), acc[d]) };
        }
        out
    }

    #[target_feature(enable = "avx,fma")]
    pub(super) fn sum(cur: &[Block], cos: &[f64], sin: &[f64]) -> [f64; 6] {
        let mut acc = [_mm256_setzero_pd(); 6];
        for (j, b) in cur.iter().enumerate() {
            // SAFETY: AVX and FMA are enabled here; `at` checks its bounds.
            unsafe { add_block(&mut acc, b, at(cos, j), at(sin, j)) };
        }
        reduce(&lanes_of(&acc))
    }

    #[target_feature(enable = "avx,fma")]
    pub(super) fn pass(
        cur: &[Block],
        rot: &[[Lanes; 4]],
        cos: &[f64],
        sin: &[f64],
        next_cos: &mut [f64],
        next_sin: &mut [f64],
    ) -> ([f64; 6], [f64; 6]) {
        let mut half = [_mm256_setzero_pd(); 6];
        for (j, (b, r)) in cur.iter().zip(rot).enumerate() {
            // SAFETY: AVX and FMA are enabled here; `at` checks its bounds.
            unsafe {
                let (hc, hs) = rotate(at(cos, j), at(sin, j), &r[0], &r[1]);
                add_block(&mut half, b, hc, hs);
            }
        }
        let mut full = [_mm256_setzero_pd(); 6];
        for (j, (b, r)) in cur.iter().zip(rot).enumerate() {
            let (nc, ns) = (
                &mut next_cos[j * LANES..(j + 1) * LANES],
                &mut next_sin[j * LANES..(j + 1) * LANES],
            );
            // SAFETY: AVX and FMA are enabled here; `at` checks its bounds, the stores go to
            // the four-value slices just taken.
            unsafe {
                let (fc, fs) = rotate(at(cos, j), at(sin, j), &r[2], &r[3]);
                _mm256_storeu_pd(nc.as_mut_ptr(), fc);
                _mm256_storeu_pd(ns.as_mut_ptr(), fs);
                add_block(&mut full, b, fc, fs);
            }
        }
        (reduce(&lanes_of(&half)), reduce(&lanes_of(&full)))
    }
}

/// [`sum_portable`] with AVX and FMA where the CPU has them (the same bits either way).
fn sum(cur: &[Block], cos: &[f64], sin: &[f64], fma: bool) -> [f64; 6] {
    #[cfg(target_arch = "x86_64")]
    if fma {
        // SAFETY: `fma` is true only if the CPU reported AVX and FMA (`math::has_avx_fma`).
        return unsafe { avx::sum(cur, cos, sin) };
    }
    let _ = fma;
    sum_portable(cur, cos, sin)
}

impl StagePass<'_> {
    /// Runs the pass with 256-bit fused multiply-adds where the CPU has AVX and FMA, else with
    /// the portable build's `mul_add` (libm's correctly rounded `fma`): the same operations in
    /// the same order, so the same bits.
    fn run(&self, next_cos: &mut [f64], next_sin: &mut [f64], fma: bool) -> ([f64; 6], [f64; 6]) {
        #[cfg(target_arch = "x86_64")]
        if fma {
            // SAFETY: `fma` is true only if the CPU reported AVX and FMA (`math::has_avx_fma`).
            return unsafe { avx::pass(self.cur, self.rot, self.cos, self.sin, next_cos, next_sin) };
        }
        let _ = fma;
        self.run_portable(next_cos, next_sin)
    }

    /// For each block of components: the phasors a half and a whole step ahead (the products
    /// of `Oscillators::ahead`, lane by lane, so the same bits), the latter written to
    /// `next_cos`, `next_sin`; and their shares added to the lane sums of both stages.
    fn run_portable(&self, next_cos: &mut [f64], next_sin: &mut [f64]) -> ([f64; 6], [f64; 6]) {
        let mut half = [[0.0; LANES]; 6];
        for (j, (b, r)) in self.cur.iter().zip(self.rot).enumerate() {
            let (hc, hs) = rotate(&lanes(self.cos, j), &lanes(self.sin, j), &r[0], &r[1]);
            add_block(&mut half, b, &hc, &hs);
        }
        let mut full = [[0.0; LANES]; 6];
        for (j, (b, r)) in self.cur.iter().zip(self.rot).enumerate() {
            let (fc, fs) = rotate(&lanes(self.cos, j), &lanes(self.sin, j), &r[2], &r[3]);
            next_cos[j * LANES..(j + 1) * LANES].copy_from_slice(&fc);
            next_sin[j * LANES..(j + 1) * LANES].copy_from_slice(&fs);
            add_block(&mut full, b, &fc, &fs);
        }
        (reduce(&half), reduce(&full))
    }
}

/// The relative heading is quantised to this step (rad) before interpolating the coefficients:
/// far below the 10° grid of the data, it spares the work on most steps, and the loads depend
/// only on the current heading, never on which headings were set before.
const HEADING_QUANTUM: f64 = 1.0e-4;

/// Mean-drift table with the yaw sign of headings 190–350° rebuilt from 0–180°
/// (port–starboard symmetry of the hull): X(360−β) = X(β), Y(360−β) = −Y(β), N(360−β) = −N(β).
pub fn repaired_drift(table: &RaoTable) -> Vec<Vec<Vec<f64>>> {
    let mut amp = table.amp.clone();
    let nh = table.headings.len();
    for (h, beta) in table.headings.iter().enumerate() {
        let deg = beta.to_degrees();
        if deg > 180.0 + 1e-6 {
            let mirror = (360.0 - deg) / 360.0 * nh as f64;
            let m = mirror.round() as usize % nh;
            for f in 0..table.freqs.len() {
                amp[0][f][h] = table.amp[0][f][m];
                amp[1][f][h] = -table.amp[1][f][m];
                amp[2][f][h] = -table.amp[2][f][m];
            }
        }
    }
    amp
}

fn check_uniform_headings(t: &RaoTable) -> Result<f64, crate::ModelError> {
    let n = t.headings.len();
    let step = TAU / n as f64;
    for (h, b) in t.headings.iter().enumerate() {
        if (b - h as f64 * step).abs() > 1e-6 {
            return Err(crate::ModelError::HeadingGrid {
                file: t.file.display().to_string(),
                n,
                index: h,
                value: *b,
            });
        }
    }
    Ok(step)
}

impl WaveLoads {
    /// Loads of `comps` for a plant stepped at `dt` (s).
    pub fn new(
        comps: &WaveComponents,
        dt: f64,
        force_rao: &RaoTable,
        drift_table: &RaoTable,
        first_order: bool,
        drift_on: bool,
    ) -> Result<Self, crate::ModelError> {
        let d_heading = check_uniform_headings(force_rao)?;
        let d_heading_drift = check_uniform_headings(drift_table)?;
        if force_rao.headings.len() != drift_table.headings.len() || (d_heading - d_heading_drift).abs() > 1e-9 {
            return Err(crate::ModelError::HeadingGridsDiffer {
                first: force_rao.file.display().to_string(),
                second: drift_table.file.display().to_string(),
            });
        }
        let n = comps.len();
        let nh = force_rao.headings.len();
        let phase_tab = force_rao.phase.as_ref().ok_or_else(|| crate::ModelError::NoPhase {
            file: force_rao.file.display().to_string(),
        })?;
        let mut c_re = vec![0.0; nh * 6 * n];
        let mut c_im = vec![0.0; nh * 6 * n];
        for (k, (&w, &a)) in comps.omega.iter().zip(&comps.amplitude).enumerate() {
            let (f, t) = bracket(&force_rao.freqs, w);
            for h in 0..nh {
                for dof in 0..6 {
                    let z = |fi: usize| {
                        let amp = force_rao.amp[dof][fi][h];
                        let ph = phase_tab[dof][fi][h];
                        (amp * ph.cos(), amp * ph.sin())
                    };
                    let (r0, i0) = z(f);
                    let (r1, i1) = z(f + 1);
                    let idx = (h * 6 + dof) * n + k;
                    c_re[idx] = a * (r0 * (1.0 - t) + r1 * t);
                    c_im[idx] = a * (i0 * (1.0 - t) + i1 * t);
                }
            }
        }
        let drift_amp = repaired_drift(drift_table);
        let mut drift = vec![[0.0; 3]; nh];
        for (h, d) in drift.iter_mut().enumerate() {
            for (&w, &a) in comps.omega.iter().zip(&comps.amplitude) {
                let (f, t) = bracket(&drift_table.freqs, w);
                for dof in 0..3 {
                    let v = drift_amp[dof][f][h] * (1.0 - t) + drift_amp[dof][f + 1][h] * t;
                    d[dof] += v * a * a;
                }
            }
        }
        // The bank is padded to whole blocks with components of frequency and phase zero
        // (cos 1, sin 0 for ever), whose coefficients stay zero.
        let np = n.div_ceil(LANES) * LANES;
        let pad = |v: &[f64]| {
            v.iter()
                .copied()
                .chain(std::iter::repeat(0.0))
                .take(np)
                .collect::<Vec<_>>()
        };
        let osc = Oscillators::new(pad(&comps.omega), pad(&comps.phase), dt);
        let mut rot = vec![[[0.0; LANES]; 4]; np / LANES];
        let (rot_half, rot_full) = osc.rotations();
        for (k, (&(sh, ch), &(sf, cf))) in rot_half.iter().zip(rot_full).enumerate() {
            let r = &mut rot[k / LANES];
            let l = k % LANES;
            (r[0][l], r[1][l], r[2][l], r[3][l]) = (sh, ch, sf, cf);
        }
        let mut s = Self {
            n,
            osc,
            beta_set: i64::MIN,
            d_heading,
            n_heading: nh,
            c_re,
            c_im,
            drift,
            first_order,
            drift_on,
            cur: vec![[[0.0; LANES]; 12]; np / LANES],
            rot,
            cur_drift: [0.0; 3],
            next_cos: vec![0.0; np],
            next_sin: vec![0.0; np],
            next_for: None,
            stages: None,
            fma: crate::math::has_avx_fma(),
        };
        s.set_heading(0.0);
        Ok(s)
    }

    /// Number of wave components.
    pub fn components(&self) -> usize {
        self.n
    }

    /// Interpolates the load coefficients at relative heading β_r (rad, MSS convention),
    /// quantised to [`HEADING_QUANTUM`].
    pub fn set_heading(&mut self, beta_r: f64) {
        let q = (beta_r.rem_euclid(TAU) / HEADING_QUANTUM).round() as i64;
        if q == self.beta_set {
            return;
        }
        self.beta_set = q;
        let x = (q as f64 * HEADING_QUANTUM).rem_euclid(TAU) / self.d_heading;
        let h0 = (x.floor() as usize) % self.n_heading;
        let h1 = (h0 + 1) % self.n_heading;
        let w = x - x.floor();
        let n = self.n;
        for dof in 0..6 {
            let a = (h0 * 6 + dof) * n;
            let b = (h1 * 6 + dof) * n;
            for k in 0..n {
                let blk = &mut self.cur[k / LANES];
                let l = k % LANES;
                blk[dof][l] = self.c_re[a + k] * (1.0 - w) + self.c_re[b + k] * w;
                blk[6 + dof][l] = -(self.c_im[a + k] * (1.0 - w) + self.c_im[b + k] * w);
            }
        }
        for i in 0..3 {
            self.cur_drift[i] = self.drift[h0][i] * (1.0 - w) + self.drift[h1][i] * w;
        }
    }

    /// First-order loads at the three RK4 stage times t, t + dt/2, t + dt of the coming step.
    ///
    /// One pass over the components rotates each phasor half a step and a whole step ahead
    /// (the products of `Oscillators::ahead`) and adds its share to the six loads of both
    /// stages; the whole-step phasors are kept for [`WaveLoads::advance`], and the load at
    /// t + dt is kept as the next step's load at t when the heading stays and the next step is
    /// not an exact re-evaluation of the phasors (where the recurrence's rounding is dropped).
    /// A second call at the same step and heading (the plant's output, then its step) returns
    /// the loads already computed. Every load is formed exactly as [`WaveLoads::load_now`] forms
    /// it (component k into lane k mod 4 in the order of k, fused multiply-adds, the lanes summed
    /// as (l0 + l1) + (l2 + l3)), so the result has the same bits as evaluating each stage on
    /// its own.
    pub fn stage_loads(&mut self) -> [Vec6; 3] {
        let step = self.osc.steps();
        let q = self.beta_set;
        if !self.first_order {
            return [Vec6::zeros(); 3];
        }
        let now = match self.stages {
            Some((s, h, loads)) if s == step && h == q => return loads,
            Some((s, h, loads)) if s + 1 == step && h == q && !step.is_multiple_of(RESYNC) => loads[2],
            _ => self.load_now(),
        };
        let pass = StagePass {
            cur: &self.cur,
            rot: &self.rot,
            cos: &self.osc.cos,
            sin: &self.osc.sin,
        };
        let (half, full) = pass.run(&mut self.next_cos, &mut self.next_sin, self.fma);
        self.next_for = Some(step);
        let loads = [now, Vec6::from(half), Vec6::from(full)];
        self.stages = Some((step, q, loads));
        loads
    }

    /// First-order load at the current time.
    pub fn load_now(&self) -> Vec6 {
        self.first_order(&self.osc.cos, &self.osc.sin)
    }

    /// Advances the component phasors by one plant step (with the whole-step phasors of the
    /// last [`WaveLoads::stage_loads`] if it was called at this step: the same bits).
    pub fn advance(&mut self) {
        if self.next_for == Some(self.osc.steps()) {
            self.next_for = None;
            self.osc.advance_to(&mut self.next_cos, &mut self.next_sin);
        } else {
            self.osc.advance();
        }
    }

    /// First-order wave load (body axes, N and N m) for the given phasors, at the heading last
    /// set: τ_i = Σ_k Re(c_ik) cos θ_k − Im(c_ik) sin θ_k.
    fn first_order(&self, cos: &[f64], sin: &[f64]) -> Vec6 {
        if !self.first_order {
            return Vec6::zeros();
        }
        Vec6::from(sum(&self.cur, cos, sin, self.fma))
    }

    /// Mean drift load (body axes: surge N, sway N, yaw N m) at the heading last set.
    pub fn drift(&self) -> Vec6 {
        if !self.drift_on {
            return Vec6::zeros();
        }
        Vec6::new(self.cur_drift[0], self.cur_drift[1], 0.0, 0.0, 0.0, self.cur_drift[2])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::{Stream, stream};

    /// A synthetic table of `dofs` DOF on 16 frequencies and a 10° heading grid, with smooth
    /// amplitudes and phases (the loader's layout: [dof][frequency][heading]).
    fn table(dofs: usize, with_phase: bool) -> RaoTable {
        let freqs: Vec<f64> = (0..16).map(|f| 0.2 + 0.2 * f as f64).collect();
        let headings: Vec<f64> = (0..36).map(|h| h as f64 * TAU / 36.0).collect();
        let grid = |g: fn(usize, usize, usize) -> f64| -> Vec<Vec<Vec<f64>>> {
            (0..dofs)
                .map(|d| (0..16).map(|f| (0..36).map(|h| g(d, f, h)).collect()).collect())
                .collect()
        };
        RaoTable {
            file: "synthetic.json".into(),
            freqs,
            headings,
            amp: grid(|d, f, h| 1.0e5 * (1.0 + d as f64) * (1.3 + (0.7 * f as f64 + 0.17 * h as f64).sin())),
            phase: with_phase.then(|| grid(|d, f, h| 0.3 * d as f64 + 0.4 * f as f64 - 0.05 * h as f64)),
        }
    }

    /// Re and Im of coefficient (component k, DOF d) at the heading last set.
    fn coef(w: &WaveLoads, k: usize, d: usize) -> (f64, f64) {
        let b = &w.cur[k / LANES];
        (b[d][k % LANES], -b[6 + d][k % LANES])
    }

    /// The loads at t, t + dt/2 and t + dt the straightforward way: each stage's phasors by
    /// `Oscillators::ahead`, each DOF's sum written out component by component (component k
    /// into lane k mod 4, in the order of k, with `mul_add`), one stage at a time.
    fn plain(w: &WaveLoads) -> [Vec6; 3] {
        let sum = |cos: &[f64], sin: &[f64]| {
            Vec6::from_fn(|d, _| {
                let mut lane = [0.0; 4];
                for k in 0..w.n {
                    let (re, im) = coef(w, k, d);
                    lane[k % 4] += re.mul_add(cos[k], -im * sin[k]);
                }
                (lane[0] + lane[1]) + (lane[2] + lane[3])
            })
        };
        let np = w.osc.len();
        let (mut c, mut s) = (vec![0.0; np], vec![0.0; np]);
        let now = sum(&w.osc.cos, &w.osc.sin);
        w.osc.ahead(0.5, &mut c, &mut s);
        let half = sum(&c, &s);
        w.osc.ahead(1.0, &mut c, &mut s);
        [now, half, sum(&c, &s)]
    }

    fn bits(v: &[Vec6; 3]) -> Vec<u64> {
        v.iter().flat_map(|x| x.iter().map(|e| e.to_bits())).collect()
    }

    #[test]
    fn stage_loads_and_advance_give_the_bits_of_the_plain_evaluation() {
        // 120 components (whole lanes) and 118 (the bank padded with two).
        for n in [120, 118] {
            stage_loads_match_the_plain_evaluation(n);
        }
    }

    fn stage_loads_match_the_plain_evaluation(n: usize) {
        let spec = Jonswap {
            hs: 2.0,
            omega_p: 0.7,
            gamma: 3.3,
        };
        let comps = WaveComponents::realise(&spec, n, 0.25, 3.0, &mut stream(7, Stream::Waves));
        let mut fast = WaveLoads::new(&comps, 0.01, &table(6, true), &table(3, false), true, true).unwrap();
        let mut baseline_isa = fast.clone();
        baseline_isa.fma = false;
        let mut reference = fast.clone();
        let mut reused = 0;
        // Across three re-evaluations of the phasors, with the heading held for 37 steps at a
        // time (the end-of-step load is reused) and then moved by more than the quantum.
        for step in 0..3 * RESYNC + 17 {
            let beta = 2.0 + 1.0e-3 * (step / 37) as f64;
            for w in [&mut fast, &mut baseline_isa, &mut reference] {
                w.set_heading(beta);
            }
            // The condition under which `stage_loads` takes its load at t from the last step.
            if let Some((s, h, _)) = fast.stages
                && s + 1 == step
                && h == fast.beta_set
                && !step.is_multiple_of(RESYNC)
            {
                reused += 1;
            }
            let got = fast.stage_loads();
            assert_eq!(bits(&got), bits(&plain(&reference)), "step {step}");
            assert_eq!(
                bits(&got),
                bits(&fast.stage_loads()),
                "step {step}: a second call differs"
            );
            assert_eq!(
                bits(&got),
                bits(&baseline_isa.stage_loads()),
                "step {step}: AVX and baseline differ"
            );
            fast.advance();
            baseline_isa.advance();
            reference.osc.advance();
            for (a, b) in [(&fast.osc.cos, &reference.osc.cos), (&fast.osc.sin, &reference.osc.sin)] {
                assert!(
                    a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits()),
                    "step {step}: phasors"
                );
            }
        }
        assert!(reused > 250, "the end-of-step load was reused {reused} times");
    }

    /// The sum of exactly representable pieces to within an ulp (Neumaier's compensated sum).
    fn exact_sum(terms: impl Iterator<Item = f64>) -> f64 {
        let (mut s, mut comp) = (0.0f64, 0.0f64);
        let mut add = |x: f64| {
            let t = s + x;
            comp += if s.abs() >= x.abs() { (s - t) + x } else { (x - t) + s };
            s = t;
        };
        terms.for_each(&mut add);
        s + comp
    }

    #[test]
    fn fused_lane_sums_are_closer_to_the_exact_load_than_the_sequential_sum() {
        // The pass of before the lane-sum rewrite summed τ_d = Σ_k Re c_kd cos θ_k − Im c_kd
        // sin θ_k in one sequential chain, the term with three roundings; the fused lane sums
        // round the term twice and spread the chain over four lanes. Against the sum formed
        // to within an ulp, over 1000 steps at three headings of a 120-component sea, both
        // errors are rounding noise (below 1e-15 of the loads) and the fused one is the smaller
        // (measured: fused/sequential 0.89, 0.85, 0.66, 0.71 for seeds 11–14; over 300 steps
        // at one heading the two are within 5 % either way: the terms are of the size of the
        // sum, so one rounding per term at the sum's magnitude dominates both).
        let spec = Jonswap {
            hs: 2.0,
            omega_p: 0.7,
            gamma: 3.3,
        };
        let comps = WaveComponents::realise(&spec, 120, 0.25, 3.0, &mut stream(11, Stream::Waves));
        let mut w = WaveLoads::new(&comps, 0.01, &table(6, true), &table(3, false), true, true).unwrap();
        let (mut err_fused, mut err_seq, mut scale) = (0.0, 0.0, 0.0);
        for step in 0..3000 {
            w.set_heading([0.4, 2.3, 4.0][step / 1000]);
            let fused = w.load_now();
            for d in 0..6 {
                let terms = || (0..w.n).map(|k| (coef(&w, k, d), w.osc.cos[k], w.osc.sin[k]));
                let mut seq = 0.0;
                for ((re, im), c, s) in terms() {
                    seq += re * c - im * s;
                }
                // Each term split into exactly representable pieces: re·c = p1 + e1 exactly.
                let pieces = terms().flat_map(|((re, im), c, s)| {
                    let p1 = re * c;
                    let e1 = re.mul_add(c, -p1);
                    let p2 = -(im * s);
                    let e2 = (-im).mul_add(s, -p2);
                    [p1, e1, p2, e2]
                });
                let exact = exact_sum(pieces);
                err_fused += (fused[d] - exact).abs();
                err_seq += (seq - exact).abs();
                scale += exact.abs();
            }
            w.osc.advance();
        }
        assert!(
            err_fused <= err_seq,
            "fused {err_fused:e} against sequential {err_seq:e}"
        );
        assert!(
            err_fused < 1e-15 * scale,
            "fused error {err_fused:e} of loads summing to {scale:e}"
        );
    }
}
