//! A bank of harmonic oscillators cos(ω_k t + ε_k), sin(ω_k t + ε_k) advanced by a fixed step
//! through the rotation e^{iω_k dt} (one complex multiply instead of a sin/cos), re-evaluated
//! exactly every `RESYNC` steps so rounding cannot accumulate. Used for the wave components and
//! the wind gusts; deterministic because every runner steps it the same way.

/// Steps between exact re-evaluations (1 s at the default 100 Hz plant rate).
pub const RESYNC: u64 = 100;

/// (sin, cos) of one angle.
pub type SinCos = (f64, f64);

#[derive(Debug, Clone)]
pub struct Oscillators {
    omega: Vec<f64>,
    phase: Vec<f64>,
    rot_half: Vec<(f64, f64)>,
    rot_full: Vec<(f64, f64)>,
    /// sin and cos of the whole-step rotation as two arrays, for `advance`'s loop.
    full_sin: Vec<f64>,
    full_cos: Vec<f64>,
    /// cos and sin at the current time.
    pub cos: Vec<f64>,
    pub sin: Vec<f64>,
    dt: f64,
    step: u64,
}

impl Oscillators {
    pub fn new(omega: Vec<f64>, phase: Vec<f64>, dt: f64) -> Self {
        let n = omega.len();
        let mut s = Self {
            rot_half: omega.iter().map(|w| (w * 0.5 * dt).sin_cos()).collect(),
            rot_full: omega.iter().map(|w| (w * dt).sin_cos()).collect(),
            full_sin: Vec::new(),
            full_cos: Vec::new(),
            omega,
            phase,
            cos: vec![0.0; n],
            sin: vec![0.0; n],
            dt,
            step: 0,
        };
        // The same rotation as two arrays for `advance` (copied, not recomputed).
        (s.full_sin, s.full_cos) = s.rot_full.iter().copied().unzip();
        s.resync();
        s
    }

    pub fn len(&self) -> usize {
        self.omega.len()
    }

    pub fn is_empty(&self) -> bool {
        self.omega.is_empty()
    }

    fn resync(&mut self) {
        let t = self.step as f64 * self.dt;
        for k in 0..self.omega.len() {
            let (s, c) = (self.omega[k] * t + self.phase[k]).sin_cos();
            self.cos[k] = c;
            self.sin[k] = s;
        }
    }

    /// Writes the phasors `fraction` (0.5 or 1.0) of a step ahead into `cos`, `sin`.
    pub fn ahead(&self, fraction: f64, cos: &mut [f64], sin: &mut [f64]) {
        let rot = if fraction == 0.5 {
            &self.rot_half
        } else {
            &self.rot_full
        };
        debug_assert!(fraction == 0.5 || fraction == 1.0);
        for k in 0..self.omega.len() {
            let (s, c) = rot[k];
            cos[k] = self.cos[k] * c - self.sin[k] * s;
            sin[k] = self.sin[k] * c + self.cos[k] * s;
        }
    }

    /// Rotations e^{iω_k dt/2} and e^{iω_k dt} as (sin, cos) per component.
    pub fn rotations(&self) -> (&[SinCos], &[SinCos]) {
        (&self.rot_half, &self.rot_full)
    }

    /// Steps taken since t = 0.
    pub fn steps(&self) -> u64 {
        self.step
    }

    /// Advances the bank by one step, taking `cos`, `sin` as the phasors one step ahead: the
    /// caller computed them as [`Oscillators::ahead`]`(1.0)` does (the same products, so the
    /// same bits as [`Oscillators::advance`]). The buffers are swapped in, the old phasors
    /// handed back; on a re-evaluation step the exact values replace them as in `advance`.
    pub fn advance_to(&mut self, cos: &mut Vec<f64>, sin: &mut Vec<f64>) {
        debug_assert!(cos.len() == self.omega.len() && sin.len() == self.omega.len());
        self.step += 1;
        if self.step.is_multiple_of(RESYNC) {
            self.resync();
            return;
        }
        std::mem::swap(&mut self.cos, cos);
        std::mem::swap(&mut self.sin, sin);
    }

    /// Advances the bank by one step.
    pub fn advance(&mut self) {
        self.step += 1;
        if self.step.is_multiple_of(RESYNC) {
            self.resync();
            return;
        }
        // Zipped slices of one length: no bounds checks, so the loop runs in SIMD lanes (the
        // same products per component).
        let rot = self.full_sin.iter().zip(&self.full_cos);
        for ((ck, sk), (&s, &c)) in self.cos.iter_mut().zip(self.sin.iter_mut()).zip(rot) {
            let (c0, s0) = (*ck, *sk);
            *ck = c0 * c - s0 * s;
            *sk = s0 * c + c0 * s;
        }
    }

    /// Σ_k a_k cos(ω_k t + ε_k) at the current time.
    pub fn sum_cos(&self, amplitude: &[f64]) -> f64 {
        amplitude.iter().zip(&self.cos).map(|(a, c)| a * c).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn advancing_to_the_phasors_ahead_is_advancing() {
        let omega = vec![0.3, 1.1, 2.9, 0.71];
        let phase = vec![0.1, 2.0, 4.0, 5.5];
        let mut a = Oscillators::new(omega.clone(), phase.clone(), 0.01);
        let mut b = a.clone();
        let (mut c, mut s) = (vec![0.0; 4], vec![0.0; 4]);
        for _ in 0..3 * RESYNC + 7 {
            b.ahead(1.0, &mut c, &mut s);
            a.advance();
            b.advance_to(&mut c, &mut s);
            assert_eq!(a.steps(), b.steps());
            for k in 0..4 {
                assert_eq!(a.cos[k].to_bits(), b.cos[k].to_bits());
                assert_eq!(a.sin[k].to_bits(), b.sin[k].to_bits());
            }
        }
    }

    #[test]
    fn recurrence_stays_on_the_exact_solution() {
        let omega = vec![0.3, 1.1, 2.9];
        let phase = vec![0.1, 2.0, 4.0];
        let dt = 0.01;
        let mut o = Oscillators::new(omega.clone(), phase.clone(), dt);
        for step in 1..=1234u64 {
            o.advance();
            let t = step as f64 * dt;
            for k in 0..3 {
                assert!((o.cos[k] - (omega[k] * t + phase[k]).cos()).abs() < 1e-12);
                assert!((o.sin[k] - (omega[k] * t + phase[k]).sin()).abs() < 1e-12);
            }
        }
    }
}
