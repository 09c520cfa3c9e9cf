//! Wind (eq. 5): Blendermann (1994) coefficients, the relative wind, and a wind field with a
//! slowly varying (first-order Gauss–Markov) speed and direction plus gusts from a Harris or
//! NORSOK spectrum (0.0001–0.1 Hz).

use crate::env::flow_velocity_ned;
use crate::math::{Mat3, Vec3, Vec6, rot_z};
use crate::oscillators::Oscillators;
use dp_config::data::WindCoefficients;
use dp_config::scenario::{GustSpectrum, Wind};
use dp_config::vessel::WindAreas;
use rand::RngExt;
use rand_distr::{Distribution, StandardNormal};
use std::f64::consts::{FRAC_PI_2, TAU};

/// Wind load model of one vessel: coefficients and areas.
#[derive(Debug, Clone, PartialEq)]
pub struct WindLoadModel {
    pub coeff: WindCoefficients,
    pub areas: WindAreas,
}

/// Non-dimensional wind coefficients at one angle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WindCoefs {
    pub cx: f64,
    pub cy: f64,
    pub ck: f64,
    pub cn: f64,
}

impl WindLoadModel {
    /// The wind load model of a vessel file, its coefficients read from the data directory.
    pub fn of_vessel(
        vessel: &dp_config::Vessel,
        dir: &dp_config::data::DataDir,
    ) -> Result<Self, dp_config::ConfigError> {
        let coeff = WindCoefficients::load(&dir.file(&vessel.data.wind_coefficients), &vessel.wind.blendermann_type)?;
        Ok(Self {
            coeff,
            areas: vessel.wind.clone(),
        })
    }

    /// Blendermann coefficients at the relative-wind angle γ (rad, Fossen sign: 0 head wind,
    /// −π/2 from starboard). The C_N form holds for γ in [0, π]; it is evaluated at |γ| and the
    /// sign of γ re-applied to C_Y, C_K, C_N (Blendermann's C_N form holds for γ in [0, π]).
    #[inline]
    pub fn coefficients(&self, gamma: f64) -> WindCoefs {
        let g = if gamma.abs() <= std::f64::consts::PI {
            gamma
        } else {
            crate::math::ssa(gamma)
        };
        let (s, c) = g.sin_cos();
        self.coefficients_sc(g, s.abs(), c)
    }

    /// [`WindLoadModel::coefficients`] at γ in [−π, π] with sin |γ| ≥ 0 and cos γ at hand
    /// (sin 2|γ| = 2 sin|γ| cos γ): the relative wind's direction cosines, so the plant's
    /// derivative takes no sine or cosine of γ (docs/model.md §2, "Numerical formulation").
    #[inline]
    pub fn coefficients_sc(&self, gamma: f64, sin_abs: f64, cos: f64) -> WindCoefs {
        let b = &self.coeff.blendermann;
        let a = &self.areas;
        let sign = if gamma < 0.0 { -1.0 } else { 1.0 };
        let g = gamma.abs();
        let cdl_af = if g <= FRAC_PI_2 { b.cd_l_af_bow } else { b.cd_l_af_stern };
        let cdl = cdl_af * a.frontal_area_m2 / a.lateral_area_m2;
        let s2 = 2.0 * sin_abs * cos;
        let den = 1.0 - 0.5 * b.delta * (1.0 - cdl / b.cd_t) * (s2 * s2);
        let cx = -cdl_af * cos / den;
        let cy = b.cd_t * sin_abs / den;
        let h_m = a.lateral_area_m2 / a.length_overall_m;
        let ck = b.kappa * (a.centroid_height_m / h_m) * cy;
        let cn = (a.centroid_x_m / a.length_overall_m - 0.18 * (g - FRAC_PI_2)) * cy;
        WindCoefs {
            cx,
            cy: sign * cy,
            ck: sign * ck,
            cn: sign * cn,
        }
    }

    /// Wind load (body axes, N and N m) for relative wind speed `v_rw` (m/s) at angle `gamma`:
    /// τ = ½ ρ_a V_rw² [C_X A_F, C_Y A_L, 0, C_K A_L H_M, 0, C_N A_L L_oa] (eq. 5). Blendermann
    /// gives no heave or pitch coefficient.
    #[inline]
    pub fn load(&self, v_rw: f64, gamma: f64) -> Vec6 {
        self.load_with(v_rw, &self.coefficients(gamma))
    }

    /// [`WindLoadModel::load`] for the relative wind (u_rw, v_rw) (m/s, body axes) of
    /// [`relative_wind_with`]: V_rw = √(u² + v²), γ = −atan2(v, u), cos γ = u / V, sin |γ| =
    /// |v| / V (eq. 5 and Fossen 2021, eq. 10.7). No load in still air.
    #[inline]
    pub fn load_relative(&self, (u_rw, v_rw): (f64, f64)) -> Vec6 {
        let v = (u_rw * u_rw + v_rw * v_rw).sqrt();
        if v == 0.0 {
            return Vec6::zeros();
        }
        let inv = 1.0 / v;
        let gamma = -v_rw.atan2(u_rw);
        self.load_with(v, &self.coefficients_sc(gamma, v_rw.abs() * inv, u_rw * inv))
    }

    #[inline]
    fn load_with(&self, v_rw: f64, c: &WindCoefs) -> Vec6 {
        let a = &self.areas;
        let q = 0.5 * self.coeff.rho_air * v_rw * v_rw;
        let h_m = a.lateral_area_m2 / a.length_overall_m;
        Vec6::new(
            q * c.cx * a.frontal_area_m2,
            q * c.cy * a.lateral_area_m2,
            0.0,
            q * c.ck * a.lateral_area_m2 * h_m,
            0.0,
            q * c.cn * a.lateral_area_m2 * a.length_overall_m,
        )
    }
}

/// Relative wind speed (m/s) and angle γ_rw = −atan2(v_rw, u_rw) (rad) for wind of `speed`
/// from compass direction `from_rad`, seen by a vessel at heading ψ moving with surge u and
/// sway v (Fossen 2021, eq. 10.7).
pub fn relative_wind(speed: f64, from_rad: f64, u: f64, v: f64, psi: f64) -> (f64, f64) {
    relative_wind_with(&flow_velocity_ned(speed, from_rad), u, v, &rot_z(psi))
}

/// [`relative_wind`] with the wind's NED velocity `wind_ned` (m/s, [`flow_velocity_ned`]) and
/// R(ψ) at hand (the same bits).
#[inline]
pub fn relative_wind_with(wind_ned: &Vec3, u: f64, v: f64, rz: &Mat3) -> (f64, f64) {
    let (u_rw, v_rw) = relative_wind_velocity(wind_ned, u, v, rz);
    ((u_rw * u_rw + v_rw * v_rw).sqrt(), -v_rw.atan2(u_rw))
}

/// The relative wind's body-axes velocity (u_rw, v_rw) = (u, v) − R(ψ)ᵀ v_w,NED (m/s) for the
/// wind's NED velocity and R(ψ) (Fossen 2021, eq. 10.7).
#[inline]
pub fn relative_wind_velocity(wind_ned: &Vec3, u: f64, v: f64, rz: &Mat3) -> (f64, f64) {
    let w = rz.transpose() * wind_ned;
    (u - w.x, v - w.y)
}

/// One first-order Gauss–Markov process ẋ = −x/T + w with stationary standard deviation σ,
/// discretised exactly for a fixed step, saturated at ±3σ.
#[derive(Debug, Clone)]
struct GaussMarkov {
    x: f64,
    decay: f64,
    noise: f64,
    limit: f64,
}

impl GaussMarkov {
    fn new(sigma: f64, time_constant: f64, dt: f64) -> Self {
        let decay = (-dt / time_constant).exp();
        Self {
            x: 0.0,
            decay,
            noise: sigma * (1.0 - decay * decay).sqrt(),
            limit: 3.0 * sigma,
        }
    }

    fn step(&mut self, rng: &mut impl rand::Rng) {
        let n: f64 = StandardNormal.sample(rng);
        self.x = (self.decay * self.x + self.noise * n).clamp(-self.limit, self.limit);
    }
}

/// Gust spectrum density S(f) (m²/s² per Hz) at frequency f (Hz) for mean speed `v10` (m/s).
/// Harris: S = 4 κ L V10 / (2 + (L f / V10)²)^(5/6), L = 1800 m, κ = 0.0026.
/// NORSOK (z = 10 m): S = 320 (V10/10)² / (1 + x^n)^(5/(3n)), x = 172 f (V10/10)^(−3/4), n = 0.468.
pub fn gust_density(spectrum: GustSpectrum, v10: f64, f: f64) -> f64 {
    if v10 <= 0.0 {
        return 0.0;
    }
    match spectrum {
        GustSpectrum::None => 0.0,
        GustSpectrum::Harris => {
            let (l, kappa) = (1800.0, 0.0026);
            let x = l * f / v10;
            4.0 * kappa * l * v10 / (2.0 + x * x).powf(5.0 / 6.0)
        }
        GustSpectrum::Norsok => {
            let n = 0.468;
            let x = 172.0 * f * (v10 / 10.0).powf(-0.75);
            320.0 * (v10 / 10.0).powi(2) / (1.0 + x.powf(n)).powf(5.0 / (3.0 * n))
        }
    }
}

/// Lowest and highest gust frequency (Hz).
pub const GUST_BAND_HZ: (f64, f64) = (1.0e-4, 0.1);

/// The wind at the vessel over time: mean + slowly varying + gusts.
#[derive(Debug, Clone)]
pub struct WindField {
    mean_speed: f64,
    mean_from: f64,
    speed_var: GaussMarkov,
    dir_var: GaussMarkov,
    gusts: Oscillators,
    gust_amp: Vec<f64>,
}

impl WindField {
    /// A wind field stepped at `dt` (s). `gust_rng` draws the gust components now; the
    /// slowly varying parts draw from the stream passed to [`WindField::step`].
    pub fn new(cfg: &Wind, dt: f64, gust_rng: &mut impl rand::Rng) -> Self {
        let mut gust_omega = Vec::new();
        let mut gust_amp = Vec::new();
        let mut gust_phase = Vec::new();
        if cfg.gusts != GustSpectrum::None && cfg.mean_speed_m_s > 0.0 {
            // Log-spaced intervals over four decades, one random frequency inside each.
            let (lo, hi) = GUST_BAND_HZ;
            let n = cfg.gust_components;
            let r = (hi / lo).ln() / n as f64;
            for k in 0..n {
                let f0 = lo * (r * k as f64).exp();
                let f1 = lo * (r * (k + 1) as f64).exp();
                let f = f0 + (f1 - f0) * gust_rng.random::<f64>();
                let s = gust_density(cfg.gusts, cfg.mean_speed_m_s, f);
                gust_omega.push(TAU * f);
                gust_amp.push((2.0 * s * (f1 - f0)).sqrt());
                gust_phase.push(TAU * gust_rng.random::<f64>());
            }
        }
        Self {
            mean_speed: cfg.mean_speed_m_s,
            mean_from: cfg.from_deg.to_radians(),
            speed_var: GaussMarkov::new(cfg.speed_sigma_m_s, cfg.speed_time_constant_s, dt),
            dir_var: GaussMarkov::new(cfg.direction_sigma_deg.to_radians(), cfg.direction_time_constant_s, dt),
            gusts: Oscillators::new(gust_omega, gust_phase, dt),
            gust_amp,
        }
    }

    /// Advances the slowly varying speed and direction and the gusts by one step.
    pub fn step(&mut self, rng: &mut impl rand::Rng) {
        self.speed_var.step(rng);
        self.dir_var.step(rng);
        self.gusts.advance();
    }

    /// Gust velocity (m/s) now.
    pub fn gust(&self) -> f64 {
        self.gusts.sum_cos(&self.gust_amp)
    }

    /// Wind speed (m/s, ≥ 0) and the direction it comes from (rad) now.
    pub fn now(&self) -> (f64, f64) {
        let v = (self.mean_speed + self.speed_var.x + self.gust()).max(0.0);
        (v, self.mean_from + self.dir_var.x)
    }

    /// The mean speed and direction, without variation or gusts.
    pub fn mean(&self) -> (f64, f64) {
        (self.mean_speed, self.mean_from)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use dp_config::data::Blendermann;

    pub(crate) fn container_ship() -> WindLoadModel {
        WindLoadModel {
            coeff: WindCoefficients {
                blendermann: Blendermann {
                    cd_t: 0.90,
                    cd_l_af_bow: 0.55,
                    cd_l_af_stern: 0.55,
                    delta: 0.40,
                    kappa: 1.4,
                },
                rho_air: 1.224,
            },
            areas: WindAreas {
                blendermann_type: "Container ship, loaded".into(),
                frontal_area_m2: 420.0,
                lateral_area_m2: 2000.0,
                centroid_height_m: 7.0,
                centroid_x_m: -5.0,
                length_overall_m: 183.0,
            },
        }
    }

    #[test]
    fn head_wind_pushes_aft_and_starboard_wind_pushes_to_port() {
        let m = container_ship();
        let (v, g) = relative_wind(10.0, 0.0, 0.0, 0.0, 0.0);
        assert!((v - 10.0).abs() < 1e-12 && g.abs() < 1e-12);
        let t = m.load(v, g);
        assert!(t[0] < 0.0 && t[1].abs() < 1e-9, "head wind: {t:?}");
        // Heading north, wind from east (starboard).
        let (v, g) = relative_wind(10.0, 90f64.to_radians(), 0.0, 0.0, 0.0);
        assert!((g + FRAC_PI_2).abs() < 1e-12);
        let t = m.load(v, g);
        assert!(t[1] < 0.0, "starboard wind: {t:?}");
    }

    #[test]
    fn the_load_from_direction_cosines_is_the_load_from_the_angle() {
        // The plant's form against the angle form, all round the compass, to
        // rounding: within 1e-12 of the largest component.
        let m = container_ship();
        for k in 0..360 {
            let a = (k as f64 + 0.37).to_radians();
            for speed in [0.3, 2.5, 17.0] {
                let (u, v) = (speed * a.cos(), speed * a.sin());
                let from_angle = m.load((u * u + v * v).sqrt(), -v.atan2(u));
                let from_cosines = m.load_relative((u, v));
                let scale = from_angle.amax();
                assert!(
                    (from_angle - from_cosines).amax() <= 1e-12 * scale,
                    "{k} deg, {speed} m/s: {from_angle:?} vs {from_cosines:?}"
                );
            }
        }
        assert_eq!(m.load_relative((0.0, 0.0)), Vec6::zeros(), "still air");
    }

    #[test]
    fn wind_210_deg_matches_the_coefficient_formula() {
        // Blendermann type 4 with the assumed areas: 2.5 m/s at 210 deg gives ≈ [0.9 kN, 4 kN, 156 kN m] in magnitude.
        let m = container_ship();
        let (v, g) = relative_wind(2.5, 210f64.to_radians(), 0.0, 0.0, 0.0);
        let t = m.load(v, g);
        // Hand evaluation of Blendermann at γ = 150°: den = 1 − 0.2·(1 − 0.1155/0.9)·0.75.
        let den = 1.0 - 0.2 * (1.0 - 0.55 * 420.0 / 2000.0 / 0.9) * 0.75;
        let q = 0.5 * 1.224 * 2.5 * 2.5;
        let gamma = 150f64.to_radians();
        let x = q * 420.0 * (-0.55 * gamma.cos() / den);
        let cy = 0.9 * gamma.sin() / den;
        let y = q * 2000.0 * cy;
        let n = q * 2000.0 * 183.0 * (-5.0 / 183.0 - 0.18 * (gamma - FRAC_PI_2)) * cy;
        for (got, want) in [(t[0], x), (t[1], y), (t[5], n)] {
            assert!((got - want).abs() <= 0.05 * want.abs(), "{got} vs {want}");
        }
        assert!((t[0].abs() - 900.0).abs() < 100.0 && (t[1].abs() - 4000.0).abs() < 200.0);
        assert!((t[5].abs() - 156e3).abs() < 8e3, "{}", t[5]);
    }

    #[test]
    fn coefficients_are_mirror_symmetric() {
        let m = container_ship();
        for deg in [10.0, 45.0, 100.0, 170.0] {
            let a = m.coefficients(f64::to_radians(deg));
            let b = m.coefficients(-f64::to_radians(deg));
            assert_eq!(a.cx, b.cx);
            assert_eq!(a.cy, -b.cy);
            assert_eq!(a.cn, -b.cn);
        }
    }

    #[test]
    fn gauss_markov_has_the_stationary_sigma() {
        let mut gm = GaussMarkov::new(0.5, 10.0, 0.1);
        let mut rng = crate::rng::stream(3, crate::rng::Stream::WindVariation);
        let (mut s, mut s2, n) = (0.0, 0.0, 400_000);
        for _ in 0..n {
            gm.step(&mut rng);
            s += gm.x;
            s2 += gm.x * gm.x;
        }
        let var = s2 / n as f64 - (s / n as f64).powi(2);
        assert!((var.sqrt() - 0.5).abs() < 0.03, "sigma {}", var.sqrt());
    }
}
