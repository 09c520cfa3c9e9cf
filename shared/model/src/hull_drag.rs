//! Quadratic hull drag on the velocity relative to the water ν_r = ν − ν_c: the steady current
//! load of a ship at low speed (Fossen 2021, §6.4; Faltinsen 1990, ch. 5), in the two forms of
//! the MSS toolbox (`forceSurgeDamping.m`, `crossFlowDrag.m`).
//!
//! - **Surge, ITTC 1957 friction line**: X = −½ ρ S (1 + k) C_f(Rn) |u_r| u_r with
//!   Rn = L |u_r| / ν_kin, C_f = 0.075 / (log10 Rn − 2)², form factor k = 0.1.
//! - **Sway and yaw, cross-flow drag by strip theory** (Hoerner 1965): the hull in `STRIPS`
//!   strips of length dx = L / STRIPS centred at x_L,
//!   Y = −Σ ½ ρ T C_d2D |v_r + x_L r| (v_r + x_L r) dx, N = −Σ ½ ρ T C_d2D x_L |…|(…) dx,
//!   with Hoerner's 2-D cross-flow drag coefficient C_d2D(B / 2T).
//!
//! The linear low-frequency damping of the data set stays in the vessel model acting on ν: it
//! describes radiation and oscillatory viscous damping about a mean position, not the steady
//! drag of a current (docs/model.md §2).

use crate::math::Vec6;

/// Kinematic viscosity of sea water (m²/s) used by the ITTC-57 line (MSS `forceSurgeDamping.m`).
pub const NU_KINEMATIC: f64 = 1.0e-6;
/// Form factor k of the ITTC-57 resistance (MSS default).
pub const FORM_FACTOR: f64 = 0.1;
/// Number of strips of the cross-flow drag sum (MSS uses L/20).
pub const STRIPS: usize = 20;
/// Lowest Reynolds number at which the ITTC-57 line is evaluated: it is a turbulent-flow
/// correlation (its C_f diverges at Rn = 100). Below 1e5 (|u_r| < 0.6 mm/s on a 175 m hull)
/// the friction force is under a millinewton and C_f is held at its Rn = 1e5 value.
pub const RN_MIN: f64 = 1.0e5;

/// Hoerner's 2-D cross-flow drag coefficient against B/(2T) (MSS `HYDRO/Hoerner.m`).
const HOERNER: [(f64, f64); 20] = [
    (0.0108623, 1.96608),
    (0.176606, 1.96573),
    (0.353025, 1.89756),
    (0.451863, 1.78718),
    (0.472838, 1.58374),
    (0.492877, 1.27862),
    (0.493252, 1.21082),
    (0.558473, 1.08356),
    (0.646401, 0.998631),
    (0.833589, 0.87959),
    (0.988002, 0.828415),
    (1.30807, 0.759941),
    (1.63918, 0.691442),
    (1.85998, 0.657076),
    (2.31288, 0.630693),
    (2.59998, 0.596186),
    (3.00877, 0.586846),
    (3.45075, 0.585909),
    (3.7379, 0.559877),
    (4.00309, 0.559315),
];

/// Hoerner's C_d2D at `b_over_2t` = B/(2T), linear between the table points, held at the end
/// values outside.
pub fn hoerner_cd2d(b_over_2t: f64) -> f64 {
    let (x0, y0) = HOERNER[0];
    if b_over_2t <= x0 {
        return y0;
    }
    for w in HOERNER.windows(2) {
        let ((xa, ya), (xb, yb)) = (w[0], w[1]);
        if b_over_2t <= xb {
            return ya + (yb - ya) * (b_over_2t - xa) / (xb - xa);
        }
    }
    HOERNER[HOERNER.len() - 1].1
}

/// ITTC 1957 friction coefficient C_f = 0.075 / (log10 Rn − 2)² (Rn held at ≥ [`RN_MIN`]).
pub fn ittc57_cf(rn: f64) -> f64 {
    let l = rn.max(RN_MIN).log10() - 2.0;
    0.075 / (l * l)
}

/// The hull's quadratic drag coefficients.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HullDrag {
    /// Water density ρ (kg/m³).
    pub rho: f64,
    /// Length between perpendiculars L (m).
    pub length: f64,
    /// Draught T (m).
    pub draught: f64,
    /// Wetted surface S (m²).
    pub wetted_surface: f64,
    /// Hoerner's C_d2D at the hull's B/(2T).
    pub cd2d: f64,
    /// The strips' centres x_L (m) and ½ ρ T C_d2D dx (kg/m), as [`HullDrag::cross_flow`]
    /// would compute them on every call.
    strip_x: [f64; STRIPS],
    strip_k: f64,
}

impl HullDrag {
    /// Drag of a hull of length `length`, beam `beam`, draught `draught` (m) and wetted surface
    /// `wetted_surface` (m²) in water of density `rho` (kg/m³).
    pub fn new(rho: f64, length: f64, beam: f64, draught: f64, wetted_surface: f64) -> Self {
        let cd2d = hoerner_cd2d(beam / (2.0 * draught));
        let dx = length / STRIPS as f64;
        Self {
            rho,
            length,
            draught,
            wetted_surface,
            cd2d,
            strip_x: std::array::from_fn(|i| -0.5 * length + (i as f64 + 0.5) * dx),
            strip_k: 0.5 * rho * draught * cd2d * dx,
        }
    }

    /// Surge friction force X (N) at relative surge speed `u_r` (m/s).
    #[inline]
    pub fn surge(&self, u_r: f64) -> f64 {
        let rn = self.length * u_r.abs() / NU_KINEMATIC;
        -0.5 * self.rho * self.wetted_surface * (1.0 + FORM_FACTOR) * ittc57_cf(rn) * u_r.abs() * u_r
    }

    /// Cross-flow sway force Y (N) and yaw moment N (N m) about the body origin at relative
    /// sway speed `v_r` (m/s) and yaw rate `r` (rad/s).
    #[inline]
    pub fn cross_flow(&self, v_r: f64, r: f64) -> (f64, f64) {
        // Strip i at x_L = −L/2 + (i + ½) dx, dx = L / STRIPS, k = ½ ρ T C_d2D dx (precomputed).
        let k = self.strip_k;
        let (mut y, mut n) = (0.0, 0.0);
        for &x in &self.strip_x {
            let v = v_r + x * r;
            let f = -k * v.abs() * v;
            y += f;
            n += x * f;
        }
        (y, n)
    }

    /// The drag load (body axes, N and N m) at the relative velocity ν_r = [u_r, v_r, w_r, p, q, r].
    #[inline]
    pub fn force(&self, nu_r: &Vec6) -> Vec6 {
        let (y, n) = self.cross_flow(nu_r[1], nu_r[5]);
        Vec6::new(self.surge(nu_r[0]), y, 0.0, 0.0, 0.0, n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The S-175 of the data set (L 175 m, B 25.4 m, T 9.5 m, S 4927.6 m²).
    fn s175() -> HullDrag {
        HullDrag::new(1025.0, 175.0, 25.4, 9.5, 4927.6)
    }

    #[test]
    fn hoerner_table_is_interpolated_and_held_at_its_ends() {
        assert_eq!(hoerner_cd2d(0.0), 1.96608);
        assert_eq!(hoerner_cd2d(10.0), 0.559315);
        assert!((hoerner_cd2d(0.988002) - 0.828415).abs() < 1e-12);
        // B/2T = 1.337 for the S-175: between 1.30807 (0.7599) and 1.63918 (0.6914).
        let c = s175().cd2d;
        assert!((c - 0.754).abs() < 0.001, "C_d2D {c}");
    }

    #[test]
    fn ittc57_line_at_the_current_speed() {
        // Rn = 175 · 0.52 / 1e-6 = 9.1e7: C_f = 0.075 / (7.959 − 2)² = 2.11e-3.
        let cf = ittc57_cf(175.0 * 0.52 / 1e-6);
        assert!((cf - 0.00211).abs() < 0.00001, "C_f {cf}");
        // Finite and bounded at rest (Rn held at its turbulent-flow floor).
        assert!(ittc57_cf(0.0).is_finite() && s175().surge(0.0) == 0.0);
    }

    #[test]
    fn drag_opposes_the_relative_velocity_and_yaw_is_odd_in_r() {
        let d = s175();
        assert!(d.surge(0.3) < 0.0 && d.surge(-0.3) > 0.0);
        assert_eq!(d.surge(0.3), -d.surge(-0.3));
        let (y, n) = d.cross_flow(0.3, 0.0);
        assert!(y < 0.0 && n.abs() < 1e-6 * y.abs(), "Y {y}, N {n}");
        // A pure yaw rate: no net sway force (symmetric strips), a moment opposing r.
        let (y, n) = d.cross_flow(0.0, 0.002);
        assert!(y.abs() < 1e-9 && n < 0.0, "Y {y}, N {n}");
        // N = −½ρTC_d ∫ x·|x r| x r dx = −½ρTC_d r|r| L⁴/32 for the continuous hull; the
        // 20-strip midpoint sum is within 1 % of it.
        let exact = -0.5 * 1025.0 * 9.5 * d.cd2d * 0.002f64.powi(2) * 175.0f64.powi(4) / 32.0;
        assert!((n / exact - 1.0).abs() < 0.01, "N {n} vs {exact}");
    }
}
