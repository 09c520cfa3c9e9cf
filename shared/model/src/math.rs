//! Small helpers used by every model: skew matrix S(a), rotations R(ψ) and R_nb(φ, θ, ψ),
//! the Euler-rate transform T(Θ), the 6-DOF kinematics J(η), the smallest signed angle, and
//! clamped linear interpolation. Conventions: Fossen (2021), NED earth frame, body x forward,
//! y starboard, z down, zyx Euler angles.

use nalgebra::{Matrix3, Matrix6, Vector3, Vector6};

pub type Vec3 = Vector3<f64>;
pub type Vec6 = Vector6<f64>;
pub type Mat3 = Matrix3<f64>;
pub type Mat6 = Matrix6<f64>;

/// Whether the CPU runs AVX and FMA: the wave sums then run in a build for it with hardware
/// fused multiply-adds (the same operations as the portable build's correctly rounded libm
/// `fma`, so the same bits; see `waves::StagePass`).
pub fn has_avx_fma() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx") && std::arch::is_x86_feature_detected!("fma")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Skew-symmetric matrix S(a) with S(a) b = a × b (Fossen 2021, eq. 2.10).
pub fn skew(a: &Vec3) -> Mat3 {
    Mat3::new(0.0, -a.z, a.y, a.z, 0.0, -a.x, -a.y, a.x, 0.0)
}

/// Rotation about z by ψ (rad): body → NED in the horizontal plane (3-DOF R(ψ), eq. 22).
pub fn rot_z(psi: f64) -> Mat3 {
    rot_z_sc(psi.sin_cos())
}

/// R(ψ) from (sin ψ, cos ψ).
#[inline]
pub fn rot_z_sc((s, c): (f64, f64)) -> Mat3 {
    Mat3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}

/// Body → NED rotation R_nb(φ, θ, ψ) = R_z(ψ) R_y(θ) R_x(φ) (Fossen 2021, eq. 2.18), angles rad.
pub fn rot_nb(phi: f64, theta: f64, psi: f64) -> Mat3 {
    Attitude::new(phi, theta, psi).rot_nb()
}

/// The sines and cosines of the Euler angles (φ, θ, ψ) of one pose, taken once and shared by
/// every rotation the plant's derivative builds from that pose: R_nb (eq. 2.18), R(ψ), T(Θ) and
/// the tilted buoyancy. Roll and pitch, small on a ship, by [`small_sin_cos`] (within an ulp of
/// libm; libm's beyond 0.1 rad), the heading by libm's `sin_cos` (docs/model.md §8).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Attitude {
    /// (sin φ, cos φ), (sin θ, cos θ), (sin ψ, cos ψ).
    pub phi: (f64, f64),
    pub theta: (f64, f64),
    pub psi: (f64, f64),
}

impl Attitude {
    /// The attitude of angles φ, θ, ψ (rad).
    #[inline]
    pub fn new(phi: f64, theta: f64, psi: f64) -> Self {
        Self {
            phi: small_sin_cos(phi),
            theta: small_sin_cos(theta),
            psi: psi.sin_cos(),
        }
    }

    /// The attitude of pose η = [x, y, z, φ, θ, ψ].
    #[inline]
    pub fn of(eta: &Vec6) -> Self {
        Self::new(eta[3], eta[4], eta[5])
    }

    /// R_nb(φ, θ, ψ) (Fossen 2021, eq. 2.18).
    #[inline]
    pub fn rot_nb(&self) -> Mat3 {
        let (sf, cf) = self.phi;
        let (st, ct) = self.theta;
        let (sp, cp) = self.psi;
        Mat3::new(
            cp * ct,
            -sp * cf + cp * st * sf,
            sp * sf + cp * cf * st,
            sp * ct,
            cp * cf + sf * st * sp,
            -cp * sf + st * sp * cf,
            -st,
            ct * sf,
            ct * cf,
        )
    }

    /// R(ψ), the rotation about z.
    #[inline]
    pub fn rot_z(&self) -> Mat3 {
        rot_z_sc(self.psi)
    }
}

/// R_nb(φ, θ, 0) = R_y(θ) R_x(φ): the attitude without yaw, with two sin/cos instead of three
/// (the same values as [`rot_nb`] at ψ = 0).
pub fn rot_yx(phi: f64, theta: f64) -> Mat3 {
    let (sf, cf) = phi.sin_cos();
    let (st, ct) = theta.sin_cos();
    Mat3::new(ct, st * sf, cf * st, 0.0, cf, -sf, -st, ct * sf, ct * cf)
}

/// Largest |x| (rad) for which [`small_sin_cos`] uses its series.
pub const SMALL_ANGLE: f64 = 0.1;

/// (sin x, cos x) for the small angles of a vessel's roll and pitch: for |x| ≤ [`SMALL_ANGLE`]
/// the Taylor series to x⁹ (sine) and x¹⁰ (cosine), whose truncation errors x¹¹/11! and
/// x¹²/12! are below 3e-19 there, far under half an ulp (1.1e-16 relative), so the result is
/// libm's to within one ulp (`small_sin_cos_is_libm_to_an_ulp` checks 2·10⁵ angles); a plain
/// `sin_cos` beyond. Inline and branch-light, unlike the libm call, which is what the observer
/// step spends a quarter of its time in.
#[inline]
pub fn small_sin_cos(x: f64) -> (f64, f64) {
    if x.abs() > SMALL_ANGLE {
        return x.sin_cos();
    }
    let z = x * x;
    let s = x + x * z * (-1.0 / 6.0 + z * (1.0 / 120.0 + z * (-1.0 / 5040.0 + z * (1.0 / 362_880.0))));
    let c = 1.0 + z * (-0.5 + z * (1.0 / 24.0 + z * (-1.0 / 720.0 + z * (1.0 / 40_320.0 + z * (-1.0 / 3_628_800.0)))));
    (s, c)
}

/// [`rot_yx`] with the sines and cosines of [`small_sin_cos`].
#[inline]
pub fn rot_yx_small(phi: f64, theta: f64) -> Mat3 {
    let (sf, cf) = small_sin_cos(phi);
    let (st, ct) = small_sin_cos(theta);
    Mat3::new(ct, st * sf, cf * st, 0.0, cf, -sf, -st, ct * sf, ct * cf)
}

/// Euler-angle rate transform T(Θ): Θ̇ = T(Θ) ω (Fossen 2021, eq. 2.29); singular at θ = ±π/2.
pub fn euler_rate(phi: f64, theta: f64) -> Mat3 {
    euler_rate_sc(small_sin_cos(phi), small_sin_cos(theta))
}

/// T(Θ) from (sin φ, cos φ) and (sin θ, cos θ): tan θ = sin θ · (1/cos θ) and the third row
/// φ̇ terms sin φ / cos θ, cos φ / cos θ with the one reciprocal (eq. 2.29; each entry within
/// two ulps of the libm tan / division form).
#[inline]
pub fn euler_rate_sc((sf, cf): (f64, f64), (st, ct): (f64, f64)) -> Mat3 {
    let ict = 1.0 / ct;
    let tt = st * ict;
    Mat3::new(1.0, sf * tt, cf * tt, 0.0, cf, -sf, 0.0, sf * ict, cf * ict)
}

/// 6-DOF kinematics η̇ = J(η) ν (eq. 2): η = [x, y, z, φ, θ, ψ] (m, rad), ν = [u, v, w, p, q, r].
pub fn eta_dot(eta: &Vec6, nu: &Vec6) -> Vec6 {
    let att = Attitude::of(eta);
    eta_dot_with(nu, &att, &att.rot_nb())
}

/// [`eta_dot`] with the pose's attitude and its R_nb already at hand (the same bits).
#[inline]
pub fn eta_dot_with(nu: &Vec6, att: &Attitude, r: &Mat3) -> Vec6 {
    let t = euler_rate_sc(att.phi, att.theta);
    let p = r * Vec3::new(nu[0], nu[1], nu[2]);
    let a = t * Vec3::new(nu[3], nu[4], nu[5]);
    Vec6::new(p.x, p.y, p.z, a.x, a.y, a.z)
}

/// Coriolis-centripetal force C(ν) ν of a symmetric inertia matrix M (Fossen 2021, Thm 3.2):
/// C(ν) = [[0, −S(M11 ν1 + M12 ν2)], [−S(M11 ν1 + M12 ν2), −S(M21 ν1 + M22 ν2)]].
#[inline]
pub fn coriolis_force(m: &Mat6, nu: &Vec6) -> Vec6 {
    let mnu = m * nu;
    let a = Vec3::new(mnu[0], mnu[1], mnu[2]);
    let b = Vec3::new(mnu[3], mnu[4], mnu[5]);
    let v1 = Vec3::new(nu[0], nu[1], nu[2]);
    let v2 = Vec3::new(nu[3], nu[4], nu[5]);
    // C(ν)ν = [−S(a) ν2; −S(a) ν1 − S(b) ν2] = [a × ν2 ... with sign]: −S(a)ν2 = −a × ν2.
    let f = -a.cross(&v2);
    let m_ = -a.cross(&v1) - b.cross(&v2);
    Vec6::new(f.x, f.y, f.z, m_.x, m_.y, m_.z)
}

/// Smallest signed angle: maps an angle (rad) to [−π, π), as (ψ + π) mod 2π − π. The common
/// case ψ + π ∈ [0, 2π) skips the remainder (it would return ψ + π unchanged): same bits.
#[inline]
pub fn ssa(angle: f64) -> f64 {
    let x = angle + std::f64::consts::PI;
    if (0.0..std::f64::consts::TAU).contains(&x) {
        x - std::f64::consts::PI
    } else {
        x.rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
    }
}

/// Index `i` and weight `w` so that a value `x` on the increasing grid lies between `grid[i]` and
/// `grid[i+1]` with weight `w` on the upper point; clamps (w = 0 or 1) outside the grid, never
/// extrapolates.
pub fn bracket(grid: &[f64], x: f64) -> (usize, f64) {
    let n = grid.len();
    debug_assert!(n >= 2);
    if x <= grid[0] {
        return (0, 0.0);
    }
    if x >= grid[n - 1] {
        return (n - 2, 1.0);
    }
    let i = grid.partition_point(|g| *g <= x) - 1;
    let i = i.min(n - 2);
    (i, (x - grid[i]) / (grid[i + 1] - grid[i]))
}

/// Clamped linear interpolation of `values` over `grid` at `x`.
pub fn interp(grid: &[f64], values: &[f64], x: f64) -> f64 {
    let (i, w) = bracket(grid, x);
    values[i] * (1.0 - w) + values[i + 1] * w
}

/// Copies a row-major 6×6 array into a matrix.
pub fn mat6(a: &[[f64; 6]; 6]) -> Mat6 {
    Mat6::from_fn(|i, j| a[i][j])
}

/// The surge, sway and yaw rows/columns (0, 1, 5) of a 6×6 matrix.
pub fn dp_block(m: &Mat6) -> Mat3 {
    const I: [usize; 3] = [0, 1, 5];
    Mat3::from_fn(|i, j| m[(I[i], I[j])])
}

/// Weight a of the first-order low-pass x += a (u − x) with time constant `tc` (s) at step `dt`
/// (s): a = dt / (tc + dt), the backward-Euler discretisation of ẋ = (u − x)/tc. Used by the
/// observers' attitude filter and the controller's feed-forward filter.
pub fn lowpass_weight(dt: f64, tc: f64) -> f64 {
    dt / (tc + dt)
}

/// The observers' initial bias estimate (earth frame, N, N, N m) from the mean environmental
/// load `tau_env` (body axes, 6-DOF, e.g. `Plant::mean_environment_load`) at heading `psi`
/// (rad): b = R(ψ) τ_env in surge, sway and yaw (the bias of eq. 39 is earth-fixed).
pub fn initial_bias(tau_env: &Vec6, psi: f64) -> Vec3 {
    rot_z(psi) * dp3(tau_env)
}

/// The horizontal (surge, sway, yaw) part of a 6-DOF vector.
pub fn dp3(v: &Vec6) -> Vec3 {
    Vec3::new(v[0], v[1], v[5])
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::{FRAC_PI_2, PI};

    #[test]
    fn rotations_are_orthonormal_and_match_rot_z() {
        let r = rot_nb(0.1, -0.2, 2.5);
        assert!((r.transpose() * r - Mat3::identity()).norm() < 1e-14);
        assert!((r.determinant() - 1.0).abs() < 1e-14);
        assert!((rot_nb(0.0, 0.0, 0.7) - rot_z(0.7)).norm() < 1e-15);
    }

    #[test]
    fn positive_pitch_raises_the_bow() {
        // A point on the bow (x > 0) moves up (z < 0 in NED) for θ > 0.
        let p = rot_nb(0.0, 0.01, 0.0) * Vec3::new(100.0, 0.0, 0.0);
        assert!(p.z < 0.0);
        // Positive roll lowers the starboard side (z > 0 for y > 0).
        let p = rot_nb(0.01, 0.0, 0.0) * Vec3::new(0.0, 10.0, 0.0);
        assert!(p.z > 0.0);
    }

    #[test]
    fn surge_at_heading_east_moves_east() {
        let d = eta_dot(
            &Vec6::new(0.0, 0.0, 0.0, 0.0, 0.0, FRAC_PI_2),
            &Vec6::new(1.0, 0.0, 0.0, 0.0, 0.0, 0.0),
        );
        assert!((d[0]).abs() < 1e-15 && (d[1] - 1.0).abs() < 1e-15);
    }

    #[test]
    fn coriolis_does_no_work() {
        let m = Mat6::from_fn(|i, j| {
            if i == j {
                10.0 + i as f64
            } else {
                0.3 * ((i + j) as f64).sin()
            }
        });
        let m = (m + m.transpose()) * 0.5;
        let nu = Vec6::new(0.3, -0.2, 0.1, 0.05, -0.02, 0.04);
        assert!(nu.dot(&coriolis_force(&m, &nu)).abs() < 1e-13);
    }

    #[test]
    fn shortcuts_give_the_same_bits() {
        for i in -400..=400 {
            let a = i as f64 * 0.0173;
            let b = (i as f64 * 0.731).sin() * 0.3;
            let (p, q) = (rot_yx(b, a), rot_nb(b, a, 0.0));
            assert!(p.iter().zip(q.iter()).all(|(x, y)| x == y), "{a} {b}: {p} vs {q}");
            for v in [a, a * 100.0] {
                let remainder = (v + PI).rem_euclid(std::f64::consts::TAU) - PI;
                assert_eq!(ssa(v).to_bits(), remainder.to_bits(), "{v}");
            }
        }
    }

    #[test]
    fn euler_rate_is_the_libm_form_to_rounding() {
        // T(Θ) with one reciprocal of cos θ against libm's tan θ and the divisions,
        // over roll and pitch to ±1.2 rad: every entry within 8e-16 of its size, four ulps at
        // most (the series' sin/cos within one, the reciprocal and the product one each,
        // against libm's tan and one division), and exactly the unit and zero entries.
        for i in -60..=60 {
            for j in -60..=60 {
                let (phi, theta) = (0.02 * i as f64, 0.02 * j as f64 + 0.001);
                let t = euler_rate(phi, theta);
                let (sf, cf) = phi.sin_cos();
                let (ct, tt) = (theta.cos(), theta.tan());
                let want = Mat3::new(1.0, sf * tt, cf * tt, 0.0, cf, -sf, 0.0, sf / ct, cf / ct);
                for k in 0..9 {
                    let (a, b) = (t[k], want[k]);
                    assert!(
                        (a - b).abs() <= 8e-16 * b.abs(),
                        "φ {phi} θ {theta} entry {k}: {a} vs {b}"
                    );
                }
            }
        }
    }

    #[test]
    fn small_sin_cos_is_libm_to_an_ulp() {
        let ulp = |v: f64| f64::from_bits(v.abs().to_bits() + 1) - v.abs();
        let n = 100_000;
        for i in -n..=n {
            let x = SMALL_ANGLE * i as f64 / n as f64;
            let (s, c) = small_sin_cos(x);
            let (s0, c0) = x.sin_cos();
            assert!((s - s0).abs() <= ulp(s0), "sin {x:e}: {s:e} vs {s0:e}");
            assert!((c - c0).abs() <= ulp(c0), "cos {x:e}: {c:e} vs {c0:e}");
        }
        // Beyond the series' range: libm itself.
        assert_eq!(small_sin_cos(0.5), 0.5f64.sin_cos());
        assert_eq!(small_sin_cos(-2.0), (-2.0f64).sin_cos());
    }

    #[test]
    fn ssa_wraps() {
        assert!((ssa(3.0 * PI) - (-PI)).abs() < 1e-12);
        assert!((ssa(-0.1) + 0.1).abs() < 1e-15);
        assert!((ssa(2.0 * PI + 0.1) - 0.1).abs() < 1e-12);
    }

    #[test]
    fn bracket_clamps_at_the_ends() {
        let g = [1.0, 2.0, 4.0];
        assert_eq!(bracket(&g, 0.0), (0, 0.0));
        assert_eq!(bracket(&g, 5.0), (1, 1.0));
        assert_eq!(bracket(&g, 3.0), (1, 0.5));
        assert_eq!(interp(&g, &[0.0, 10.0, 30.0], 3.0), 20.0);
    }
}
