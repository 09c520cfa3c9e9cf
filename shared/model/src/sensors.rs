//! Sensors with noise (eqs. 25–26): the position fix y = [N, E, ψ] of the body origin with its
//! wave-frequency motion, roll and pitch from the motion reference unit (used by the observer's
//! tip correction, eq. 41), the wire tension as a scalar, and the wind sensor that gives the
//! observer its known wind load (eq. 24). Gaussian noise on position, attitude and wind;
//! tension noise a fraction of the value (uniform in ±fraction·F, or Gaussian). One seeded
//! stream drawn in a fixed order per tick (N, E, ψ, φ, θ, tension), and one of its own for the
//! wind sensor (speed, direction), so adding the wind sensor left the others' numbers as they were.

use crate::rng::{Stream, stream};
use dp_config::scenario::{NoiseShape, Sensors as SensorsCfg};
use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

/// One sample of every sensor. `#[repr(C)]`: the body of the measurement payload
/// (`dp.v2.Measurement`), sent as it is.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
#[repr(C)]
pub struct Measurement {
    /// Position fix north, east (m) and heading (rad).
    pub north: f64,
    pub east: f64,
    pub heading: f64,
    /// Roll and pitch (rad).
    pub roll: f64,
    pub pitch: f64,
    /// Wire tension (N).
    pub tension: f64,
    /// Wind speed (m/s, ≥ 0) and the compass direction it comes from (rad), earth frame: the
    /// anemometer's relative wind turned into the true wind with the ship's heading, as a DP
    /// system does (at zero speed over ground the two have the same speed).
    pub wind_speed: f64,
    pub wind_from: f64,
}

#[derive(Debug, Clone)]
pub struct Sensors {
    sigma: [f64; 3],
    attitude_sigma: [f64; 2],
    fraction: f64,
    shape: NoiseShape,
    wind_sigma: [f64; 2],
    /// The position reference in body axes (m); `None` at the body origin.
    antenna: Option<crate::Vec3>,
    rng: ChaCha8Rng,
    wind_rng: ChaCha8Rng,
}

impl Sensors {
    pub fn new(cfg: &SensorsCfg, seed: u64) -> Self {
        Self {
            sigma: cfg.position_sigma,
            attitude_sigma: cfg.attitude_sigma_rad,
            fraction: cfg.tension_noise_fraction,
            shape: cfg.tension_noise,
            wind_sigma: cfg.wind_sigma,
            antenna: (cfg.antenna_body_m != [0.0; 3]).then(|| crate::Vec3::from(cfg.antenna_body_m)),
            rng: stream(seed, Stream::Sensors),
            wind_rng: stream(seed, Stream::WindSensor),
        }
    }

    fn normal(&mut self) -> f64 {
        StandardNormal.sample(&mut self.rng)
    }

    /// Samples the sensors for true pose (x, y, ψ, φ, θ), tension F (N) and the true wind
    /// (speed m/s, from rad).
    pub fn sample(
        &mut self,
        north: f64,
        east: f64,
        heading: f64,
        roll: f64,
        pitch: f64,
        tension: f64,
        wind: [f64; 2],
    ) -> Measurement {
        let n = self.normal();
        let e = self.normal();
        let h = self.normal();
        let r = self.normal();
        let p = self.normal();
        let noise = match self.shape {
            NoiseShape::Uniform => self.fraction * tension * (2.0 * self.rng.random::<f64>() - 1.0),
            NoiseShape::Gaussian => self.fraction * tension * self.normal(),
        };
        let ws: f64 = StandardNormal.sample(&mut self.wind_rng);
        let wd: f64 = StandardNormal.sample(&mut self.wind_rng);
        // The antenna's horizontal offset from the origin, R_nb(φ, θ, ψ) r_a (north, east).
        let (north, east) = match self.antenna {
            None => (north, east),
            Some(r) => {
                let a = crate::math::rot_nb(roll, pitch, heading) * r;
                (north + a.x, east + a.y)
            }
        };
        Measurement {
            north: north + self.sigma[0] * n,
            east: east + self.sigma[1] * e,
            heading: heading + self.sigma[2] * h,
            roll: roll + self.attitude_sigma[0] * r,
            pitch: pitch + self.attitude_sigma[1] * p,
            tension: (tension + noise).max(0.0),
            wind_speed: (wind[0] + self.wind_sigma[0] * ws).abs(),
            wind_from: crate::math::ssa(wind[1] + self.wind_sigma[1] * wd),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn noise_has_the_configured_size() {
        let cfg = SensorsCfg {
            position_sigma: [0.05, 0.02, 0.001],
            attitude_sigma_rad: [2e-4, 2e-4],
            tension_noise_fraction: 0.02,
            tension_noise: NoiseShape::Uniform,
            wind_sigma: [0.1, 0.03],
            antenna_body_m: [0.0; 3],
        };
        let mut s = Sensors::new(&cfg, 4);
        let n = 50_000;
        let (mut sx, mut sy, mut max_t) = (0.0, 0.0, 0.0f64);
        let (mut ws, mut wd) = (0.0, 0.0);
        for _ in 0..n {
            let m = s.sample(0.0, 0.0, 0.0, 0.0, 0.0, 1.0e6, [5.0, 1.0]);
            sx += m.north * m.north;
            sy += m.east * m.east;
            max_t = max_t.max((m.tension - 1.0e6).abs());
            ws += (m.wind_speed - 5.0).powi(2);
            wd += (m.wind_from - 1.0).powi(2);
        }
        // The wind sensor's own noise: 0.1 m/s and 0.03 rad, to 5 % (2.5 standard errors).
        assert!(((ws / n as f64).sqrt() / 0.1 - 1.0).abs() < 0.05);
        assert!(((wd / n as f64).sqrt() / 0.03 - 1.0).abs() < 0.05);
        assert!(((sx / n as f64).sqrt() - 0.05).abs() < 0.002);
        assert!(((sy / n as f64).sqrt() - 0.02).abs() < 0.001);
        assert!(max_t <= 0.02 * 1.0e6 && max_t > 0.019 * 1.0e6, "{max_t}");
    }

    #[test]
    fn a_raised_antenna_moves_aft_as_the_bow_rises() {
        let cfg = SensorsCfg {
            position_sigma: [0.0; 3],
            attitude_sigma_rad: [0.0; 2],
            tension_noise_fraction: 0.0,
            tension_noise: NoiseShape::Uniform,
            wind_sigma: [0.0; 2],
            antenna_body_m: [0.0, 0.0, -79.3],
        };
        let mut s = Sensors::new(&cfg, 1);
        // Bow up 0.011 rad, heading north: the antenna 79.3 m up is h sin θ aft of the origin.
        let m = s.sample(1.0, 2.0, 0.0, 0.0, 0.011, 1.0e6, [0.0; 2]);
        assert!((m.north - (1.0 - 79.3 * 0.011f64.sin())).abs() < 1e-12, "{}", m.north);
        assert!((m.east - 2.0).abs() < 1e-12);
        // Heading east: the same shift is to the west.
        let m = s.sample(0.0, 0.0, std::f64::consts::FRAC_PI_2, 0.0, 0.011, 1.0e6, [0.0; 2]);
        assert!((m.east + 79.3 * 0.011f64.sin()).abs() < 1e-9, "{}", m.east);
    }
}
