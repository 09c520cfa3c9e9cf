//! Vessel hydrodynamics (Fossen 2021 ch. 5–6): inertia, damping, restoring and fluid memory of
//! the S-175 data set, and the 6-DOF acceleration, in one of two radiation models:
//!
//! - `paper_eq1`, the paper's eq. 1: (M_RB + M_A) ν̇ + C(ν_r) ν_r + D_s ν_r + g(η) = τ, with
//!   constant M_A = A(ω_i) and D_s = B(ω_i) + B_v at one frequency per DOF; the current enters
//!   through ν_r = ν − ν_c in the damping and Coriolis terms;
//! - `fluid_memory` (beyond the paper), the Cummins form
//!   (M_RB + M_A) ν̇ + C_RB(ν) ν + C_A(ν_r) ν_r + D_p ν + D_v ν + μ + g(η) = τ + τ_drag(ν_r),
//!   where D_p is potential (radiation) damping, D_v the data set's linear viscous damping and μ
//!   the fluid memory, all driven by the body's own motion ν, and τ_drag the quadratic hull drag
//!   on ν_r (ITTC-57 friction in surge, Hoerner cross-flow drag in sway and yaw;
//!   [`crate::hull_drag`]), which carries the steady current load.
//!
//! Which added mass and damping each model uses is listed in `docs/model.md` §2.

use crate::hull_drag::HullDrag;
use crate::math::{Attitude, Mat3, Mat6, Vec6, bracket, dp_block, mat6};
use dp_config::data::HydroData;
use dp_config::vessel::Hydrodynamics;

/// One fluid-memory block ẋ = A_r x + B_r ν_j, μ_i += C_r x (data set `fluid_memory_ss`).
#[derive(Debug, Clone)]
struct MemoryBlock {
    row: usize,
    col: usize,
    n: usize,
    offset: usize,
    /// A_r by columns: `ar_cols[j][i]` = A_r,ij (zero-padded to 4), so the rows of ẋ_r are
    /// summed side by side.
    ar_cols: [[f64; 4]; 4],
    br: [f64; 4],
    cr: [f64; 4],
}

/// The fluid-memory term μ = Σ K_ij * ν_j as a state-space model of all DOF pairs.
#[derive(Debug, Clone)]
pub struct FluidMemory {
    blocks: Vec<MemoryBlock>,
    n_states: usize,
    /// The CPU has AVX and FMA (`math::has_avx_fma`).
    fma: bool,
}

impl FluidMemory {
    fn new(data: &HydroData) -> Result<Self, crate::ModelError> {
        let mut blocks = Vec::new();
        let mut offset = 0;
        for b in &data.fluid_memory {
            let n = b.ar.len();
            if n > 4 {
                return Err(crate::ModelError::FluidMemoryOrder {
                    file: data.file.display().to_string(),
                    row: b.row + 1,
                    col: b.col + 1,
                    order: n,
                });
            }
            let mut ar_cols = [[0.0; 4]; 4];
            let mut br = [0.0; 4];
            let mut cr = [0.0; 4];
            for i in 0..n {
                for j in 0..n {
                    ar_cols[j][i] = b.ar[i][j];
                }
                br[i] = b.br[i];
                cr[i] = b.cr[i];
            }
            blocks.push(MemoryBlock {
                row: b.row,
                col: b.col,
                n,
                offset,
                ar_cols,
                br,
                cr,
            });
            offset += n;
        }
        Ok(Self {
            blocks,
            n_states: offset,
            fma: crate::math::has_avx_fma(),
        })
    }

    /// Number of states.
    pub fn len(&self) -> usize {
        self.n_states
    }

    pub fn is_empty(&self) -> bool {
        self.n_states == 0
    }

    /// Writes ẋ for states `x` driven by ν and returns μ (N, N m): per block
    /// ẋ_r = A_r x_r + B_r ν_j and μ_i += C_r x_r (Cummins' convolution as a state-space
    /// approximation, Fossen 2021 §5.4), each row and the output formed with fused multiply-adds:
    /// in 256-bit vectors where the CPU has AVX and FMA, else the portable build's `mul_add`
    /// (the correctly rounded libm `fma`), so the same bits either way.
    #[inline(always)]
    pub fn derivative(&self, x: &[f64], nu: &Vec6, dx: &mut [f64]) -> Vec6 {
        #[cfg(target_arch = "x86_64")]
        if self.fma {
            // SAFETY: `fma` is true only if the CPU reported AVX and FMA (`math::has_avx_fma`).
            return unsafe { memory_avx::derivative(&self.blocks, x, nu, dx) };
        }
        let mut mu = Vec6::zeros();
        for b in &self.blocks {
            // The order of every block is known at compile time inside `block::<N>` (the
            // data set's are 3 and 4), so its loops unroll.
            let out = match b.n {
                0 => 0.0,
                1 => block::<1>(b, x, nu, dx),
                2 => block::<2>(b, x, nu, dx),
                3 => block::<3>(b, x, nu, dx),
                4 => block::<4>(b, x, nu, dx),
                n => unreachable!("fluid-memory block of order {n}: FluidMemory::new allows 0 to 4"),
            };
            mu[b.row] += out;
        }
        mu
    }
}

/// One fluid-memory block of order N: writes ẋ_r = A_r x_r + B_r ν_j into `dx` and returns
/// C_r x_r: row i is s_i = B_r,i ν_j, then s_i ← A_r,ij x_j + s_i (fused) for j = 0, 1, …; the
/// output o ← C_r,i x_i + o (fused) for i = 0, 1, ….
#[inline(always)]
fn block<const N: usize>(b: &MemoryBlock, x: &[f64], nu: &Vec6, dx: &mut [f64]) -> f64 {
    let xs: &[f64; N] = x[b.offset..b.offset + N].try_into().expect("block states");
    let dxs: &mut [f64; N] = (&mut dx[b.offset..b.offset + N]).try_into().expect("block derivatives");
    let u = nu[b.col];
    let mut s = [0.0; 4];
    for i in 0..4 {
        s[i] = b.br[i] * u;
    }
    for j in 0..N {
        let (col, xj) = (&b.ar_cols[j], xs[j]);
        for i in 0..4 {
            s[i] = col[i].mul_add(xj, s[i]);
        }
    }
    dxs.copy_from_slice(&s[..N]);
    let mut out = 0.0;
    for i in 0..N {
        out = b.cr[i].mul_add(xs[i], out);
    }
    out
}

/// [`block`] with the four rows of a block in one 256-bit vector (each lane the portable
/// build's operation).
#[cfg(target_arch = "x86_64")]
mod memory_avx {
    use super::MemoryBlock;
    use crate::math::Vec6;
    use std::arch::x86_64::*;

    #[inline(always)]
    unsafe fn block<const N: usize>(b: &MemoryBlock, x: &[f64], u: f64, dx: &mut [f64]) -> f64 {
        let xs: &[f64; N] = x[b.offset..b.offset + N].try_into().expect("block states");
        let dxs: &mut [f64; N] = (&mut dx[b.offset..b.offset + N]).try_into().expect("block derivatives");
        // SAFETY: AVX and FMA are enabled in the caller; every load is of a [f64; 4] in a row,
        // every store inside the N values of `dxs` (N = 4: four, N = 3: two and one).
        unsafe {
            let mut s = _mm256_mul_pd(_mm256_loadu_pd(b.br.as_ptr()), _mm256_set1_pd(u));
            for j in 0..N {
                s = _mm256_fmadd_pd(_mm256_loadu_pd(b.ar_cols[j].as_ptr()), _mm256_set1_pd(xs[j]), s);
            }
            // The rows straight into ẋ (through a [f64; 4] the three loads would wait on the
            // 256-bit store: 6 % of the plant step for the order-3 blocks).
            let dst = dxs.as_mut_ptr();
            match N {
                4 => _mm256_storeu_pd(dst, s),
                3 => {
                    _mm_storeu_pd(dst, _mm256_castpd256_pd128(s));
                    _mm_store_sd(dst.add(2), _mm256_extractf128_pd::<1>(s));
                }
                _ => {
                    let mut rows = [0.0; 4];
                    _mm256_storeu_pd(rows.as_mut_ptr(), s);
                    dxs.copy_from_slice(&rows[..N]);
                }
            }
        }
        let mut out = 0.0;
        for i in 0..N {
            out = b.cr[i].mul_add(xs[i], out);
        }
        out
    }

    #[target_feature(enable = "avx,fma")]
    pub(super) fn derivative(blocks: &[MemoryBlock], x: &[f64], nu: &Vec6, dx: &mut [f64]) -> Vec6 {
        let mut mu = Vec6::zeros();
        for b in blocks {
            let u = nu[b.col];
            // SAFETY: AVX and FMA are enabled here.
            let out = unsafe {
                match b.n {
                    0 => 0.0,
                    1 => block::<1>(b, x, u, dx),
                    2 => block::<2>(b, x, u, dx),
                    3 => block::<3>(b, x, u, dx),
                    4 => block::<4>(b, x, u, dx),
                    n => unreachable!("fluid-memory block of order {n}: FluidMemory::new allows 0 to 4"),
                }
            };
            mu[b.row] += out;
        }
        mu
    }
}

/// The vessel's rigid-body and hydrodynamic matrices for one radiation model.
#[derive(Debug, Clone)]
pub struct VesselModel {
    pub hydrodynamics: Hydrodynamics,
    pub mass: f64,
    pub rho: f64,
    pub g: f64,
    /// Rigid-body inertia M_RB about the body origin (eq. 3).
    pub mrb: Mat6,
    /// Added mass used in M: A(∞) (fluid memory) or A(ω_i) per DOF (fixed).
    pub ma: Mat6,
    /// M = M_RB + M_A and its inverse.
    pub m: Mat6,
    pub m_inv: Mat6,
    /// Potential damping acting on ν: B(∞) (fluid memory) or B(ω_i) (fixed).
    pub d_potential: Mat6,
    /// Linear viscous damping acting on ν: B_v at the lowest frequency.
    pub d_viscous: Mat6,
    /// D_p + D_v: the linear damping the derivative applies to ν in one product.
    d_linear: Mat6,
    /// Quadratic hull drag acting on ν_r (N, N m): the fluid-memory model only; the paper's
    /// eq. 1 has none (its current enters through D_s ν_r).
    pub drag: Option<HullDrag>,
    /// Hydrostatic restoring G (N/m, N m/rad).
    pub g_restoring: Mat6,
    /// Fluid memory (fluid-memory model only).
    pub memory: Option<FluidMemory>,
    /// Frequency (rad/s) at which each DOF's added mass and damping are taken (fixed model).
    pub fixed_frequencies: [f64; 6],
    /// Low-frequency 3-DOF (surge, sway, yaw) inertia M_RB + A(ω_min) for the observer.
    pub dp_mass: Mat3,
    /// Low-frequency 3-DOF damping B(ω_min) + B_v(ω_min) for the observer.
    pub dp_damping: Mat3,
}

fn symmetrise(m: &Mat6) -> Mat6 {
    (m + m.transpose()) * 0.5
}

/// A(ω) or B(ω) entry (i, j) at frequency `w`, interpolated on the data grid (clamped).
fn entry_at(table: &[[[f64; 6]; 6]], freqs: &[f64], i: usize, j: usize, w: f64) -> f64 {
    let (k, t) = bracket(freqs, w);
    table[k][i][j] * (1.0 - t) + table[k + 1][i][j] * t
}

/// Undamped natural frequency of DOF `i` with frequency-dependent added mass, by fixed-point
/// iteration ω = √(C_ii / (M_RB,ii + A_ii(ω))).
pub fn natural_frequency(data: &HydroData, i: usize) -> f64 {
    let mut w = 0.5;
    for _ in 0..200 {
        let a = entry_at(&data.a, &data.freqs, i, i, w);
        let next = (data.c[i][i] / (data.mrb[i][i] + a)).sqrt();
        if (next - w).abs() < 1e-12 {
            return next;
        }
        w = 0.5 * (w + next);
    }
    w
}

impl VesselModel {
    pub fn new(data: &HydroData, hydrodynamics: Hydrodynamics) -> Result<Self, crate::ModelError> {
        let mrb = mat6(&data.mrb);
        let w_min = data.freqs[0];
        let last = data.freqs.len() - 1;
        let d_viscous = mat6(&data.bv[0]);
        let g_restoring = mat6(&data.c);
        let mut fixed_frequencies = [w_min; 6];
        let (ma, d_potential, memory) = match hydrodynamics {
            Hydrodynamics::FluidMemory => (
                symmetrise(&mat6(&data.ma_abc)),
                mat6(&data.b[last]),
                Some(FluidMemory::new(data)?),
            ),
            Hydrodynamics::PaperEq1 => {
                for i in [2, 3, 4] {
                    fixed_frequencies[i] = natural_frequency(data, i);
                }
                let w = |i: usize, j: usize| (fixed_frequencies[i] * fixed_frequencies[j]).sqrt();
                let a = Mat6::from_fn(|i, j| entry_at(&data.a, &data.freqs, i, j, w(i, j)));
                let b = Mat6::from_fn(|i, j| entry_at(&data.b, &data.freqs, i, j, w(i, j)));
                (symmetrise(&a), symmetrise(&b), None)
            }
        };
        let m = mrb + ma;
        let m_inv = m
            .cholesky()
            .ok_or_else(|| crate::ModelError::MassNotPositive {
                file: data.file.display().to_string(),
            })?
            .inverse();
        let dp_mass = dp_block(&(mrb + symmetrise(&mat6(&data.a[0]))));
        let dp_damping = dp_block(&(symmetrise(&mat6(&data.b[0])) + d_viscous));
        Ok(Self {
            hydrodynamics,
            mass: data.mass,
            rho: data.rho,
            g: data.g,
            mrb,
            ma,
            m,
            m_inv,
            d_potential,
            d_viscous,
            d_linear: d_potential + d_viscous,
            drag: (hydrodynamics == Hydrodynamics::FluidMemory)
                .then(|| HullDrag::new(data.rho, data.lpp, data.beam, data.draught, data.wetted_surface)),
            g_restoring,
            memory,
            fixed_frequencies,
            dp_mass,
            dp_damping,
        })
    }

    /// Replaces the observer's 3-DOF model with the vessel file's `observer_model`, if it has one.
    pub fn with_observer_model(mut self, model: Option<&dp_config::vessel::ObserverModel>) -> Self {
        if let Some(m) = model {
            self.dp_mass = Mat3::from_fn(|i, j| m.mass[i][j]);
            self.dp_damping = Mat3::from_fn(|i, j| m.damping[i][j]);
        }
        self
    }

    /// The observer's 3-DOF model as `dp observe` and `dp fmu` build it from a vessel file and
    /// the data directory: M (kg, kg m, kg m²) and D (N s/m, N s, N m s) in surge-sway-yaw, the
    /// vessel file's `observer_model` if it has one, and the crane as the observer knows it (tip
    /// r_ct in body axes, wire length l0, eq. 33).
    pub fn observer_from_files(
        vessel: &dp_config::Vessel,
        dir: &dp_config::data::DataDir,
    ) -> Result<(Mat3, Mat3, crate::observer::CraneGeometry), crate::ModelError> {
        let hydro =
            HydroData::load(&dir.file(&vessel.data.hydro)).map_err(|e| crate::ModelError::Data(e.to_string()))?;
        let model = VesselModel::new(&hydro, vessel.hydrodynamics)?.with_observer_model(vessel.observer_model.as_ref());
        let crane = crate::observer::CraneGeometry {
            tip: crate::math::Vec3::from(vessel.crane_tip_m()),
            l0: vessel.crane.wire_length_m,
        };
        Ok((model.dp_mass, model.dp_damping, crane))
    }

    /// Number of fluid-memory states.
    pub fn memory_states(&self) -> usize {
        self.memory.as_ref().map_or(0, FluidMemory::len)
    }

    /// Hydrostatic restoring force (body axes, N and N m). The linear C gives the change of
    /// buoyancy Z_h = −(C33 z + C35 θ) and the roll and pitch moments; Z_h is an earth-vertical
    /// force, so it is rotated into body axes, R_nbᵀ [0, 0, Z_h] = Z_h [−sin θ, cos θ sin φ,
    /// cos θ cos φ] (Fossen 2021, eq. 4.6 with W − B = Z_h). With a crane load the buoyancy
    /// exceeds the weight, and this tilted buoyancy balances the tilted wire force; the plain
    /// linear −Gη would drop that surge force (docs/model.md, "hydrostatics with a crane load").
    pub fn restoring_force(&self, eta: &Vec6) -> Vec6 {
        self.restoring_force_with(eta, &Attitude::of(eta))
    }

    /// [`VesselModel::restoring_force`] with the pose's sines and cosines at hand (same bits).
    #[inline]
    pub fn restoring_force_with(&self, eta: &Vec6, att: &Attitude) -> Vec6 {
        let lin = -(self.g_restoring * eta);
        let zh = lin[2];
        let (sf, cf) = att.phi;
        let (st, ct) = att.theta;
        Vec6::new(-st * zh, ct * sf * zh, ct * cf * zh, lin[3], lin[4], lin[5])
    }

    /// Hydrodynamic and hydrostatic force on the vessel (body axes, N and N m), the right-hand
    /// side of eq. 1 without external loads, with g the restoring force of
    /// [`VesselModel::restoring_force`]. `mu` is the fluid-memory output (zero for eq. 1).
    /// - `fluid_memory`: −C_RB(ν)ν − C_A(ν_r)ν_r − D_p ν − D_v ν − μ + τ_drag(ν_r) + g, τ_drag the
    ///   quadratic hull drag;
    /// - `paper_eq1` (eq. 1 as printed): −C(ν_r)ν_r − D_s ν_r + g, C = C_RB + C_A of M.
    pub fn hydro_force(&self, eta: &Vec6, nu: &Vec6, nu_r: &Vec6, mu: &Vec6) -> Vec6 {
        self.hydro_force_with(eta, nu, nu_r, mu, &Attitude::of(eta))
    }

    /// [`VesselModel::hydro_force`] with the pose's sines and cosines at hand (same bits).
    #[inline]
    pub fn hydro_force_with(&self, eta: &Vec6, nu: &Vec6, nu_r: &Vec6, mu: &Vec6, att: &Attitude) -> Vec6 {
        self.motion_force(nu, nu_r) - mu + self.restoring_force_with(eta, att)
    }

    /// The velocity-dependent part of [`VesselModel::hydro_force`]: Coriolis, linear damping
    /// and quadratic drag (N, N m).
    #[inline]
    fn motion_force(&self, nu: &Vec6, nu_r: &Vec6) -> Vec6 {
        let Some(drag) = &self.drag else {
            // Eq. 1: everything on the velocity through the water.
            return -crate::math::coriolis_force(&self.m, nu_r) - self.d_linear * nu_r;
        };
        // C(ν)ν is linear in the inertia matrix (Fossen 2021, Thm 3.2): in still water (ν_r =
        // ν) C_RB(ν)ν + C_A(ν)ν is the one product C_{RB+A}(ν)ν.
        let coriolis = if nu_r == nu {
            crate::math::coriolis_force(&self.m, nu)
        } else {
            crate::math::coriolis_force(&self.mrb, nu) + crate::math::coriolis_force(&self.ma, nu_r)
        };
        -coriolis - self.d_linear * nu + drag.force(nu_r)
    }

    /// The part of the hydrodynamic force that is due to the current (N, N m): the force at ν_r
    /// less the force the same motion would meet in still water. Fluid memory: the quadratic
    /// drag τ_drag(ν_r) − τ_drag(ν) and the Munk term C_A(ν)ν − C_A(ν_r)ν_r. Eq. 1:
    /// D_s (ν − ν_r) = D_s ν_c and C(ν)ν − C(ν_r)ν_r.
    pub fn current_force(&self, nu: &Vec6, nu_r: &Vec6) -> Vec6 {
        self.motion_force(nu, nu_r) - self.motion_force(nu, nu)
    }

    /// The linear damping matrix D_p + D_v (N s/m, N s, N m s): D_s of eq. 1 for `paper_eq1`.
    pub fn linear_damping(&self) -> &Mat6 {
        &self.d_linear
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Blocks of every order 1–4 with stable-looking but arbitrary coefficients.
    fn memory(fma: bool) -> FluidMemory {
        let mut blocks = Vec::new();
        let mut offset = 0;
        for (k, n) in [3usize, 4, 1, 2, 4, 3].into_iter().enumerate() {
            let f = |i: usize, j: usize| ((k * 7 + i * 3 + j) as f64 * 0.37).sin() * 10f64.powi(k as i32 - 2);
            let mut ar_cols = [[0.0; 4]; 4];
            let (mut br, mut cr) = ([0.0; 4], [0.0; 4]);
            for i in 0..n {
                for j in 0..n {
                    ar_cols[j][i] = f(i, j) - if i == j { 2.0 } else { 0.0 };
                }
                br[i] = f(i, 9) * 1e5;
                cr[i] = f(9, i) * 1e3;
            }
            blocks.push(MemoryBlock {
                row: k % 6,
                col: (k * 5) % 6,
                n,
                offset,
                ar_cols,
                br,
                cr,
            });
            offset += n;
        }
        FluidMemory {
            blocks,
            n_states: offset,
            fma,
        }
    }

    #[test]
    fn fluid_memory_has_the_same_bits_with_and_without_avx() {
        let (fast, portable) = (memory(crate::math::has_avx_fma()), memory(false));
        let n = portable.len();
        for step in 0..200 {
            let x: Vec<f64> = (0..n).map(|i| ((step * 31 + i) as f64 * 0.113).cos() * 1e-3).collect();
            let nu = Vec6::from_fn(|i, _| ((step + i) as f64 * 0.7).sin());
            let (mut d1, mut d2) = (vec![0.0; n], vec![0.0; n]);
            let m1 = fast.derivative(&x, &nu, &mut d1);
            let m2 = portable.derivative(&x, &nu, &mut d2);
            assert!(
                m1.iter().zip(m2.iter()).all(|(a, b)| a.to_bits() == b.to_bits()),
                "μ, step {step}"
            );
            assert!(
                d1.iter().zip(&d2).all(|(a, b)| a.to_bits() == b.to_bits()),
                "ẋ, step {step}"
            );
            // And the portable rows are A x + B u to rounding.
            let mut dx = 0.0f64;
            for b in &portable.blocks {
                for i in 0..b.n {
                    let want: f64 =
                        b.br[i] * nu[b.col] + (0..b.n).map(|j| b.ar_cols[j][i] * x[b.offset + j]).sum::<f64>();
                    dx = dx.max((d2[b.offset + i] - want).abs() / want.abs().max(1e-300));
                }
            }
            assert!(dx < 1e-12, "relative deviation {dx:e}");
        }
    }
}
