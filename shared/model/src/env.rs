//! The one place that owns direction conventions.
//!
//! - Inputs (`from_deg` in the scenario) are compass directions the wind, waves or current come
//!   **from**, clockwise from north.
//! - Waves in the data set (MSS) use the heading of **travel** relative to the bow: β_r = 0
//!   following sea, π/2 beam sea travelling towards starboard (+y), π head sea, with
//!   β_r = β_wave − ψ where β_wave = from + π is the earth-fixed direction of travel.
//! - Wind loads use the Fossen (2021, eq. 10.7) relative-wind angle γ_rw = −atan2(v_rw, u_rw):
//!   0 = head wind, −π/2 = wind from starboard, +π/2 = wind from port.

use crate::math::{Vec3, rot_nb, ssa};

/// Compass degrees → radians.
pub fn deg(d: f64) -> f64 {
    d.to_radians()
}

/// Earth-fixed direction of travel β_wave (rad) of waves coming from `from_rad`.
pub fn wave_travel_direction(from_rad: f64) -> f64 {
    ssa(from_rad + std::f64::consts::PI)
}

/// Relative wave heading β_r = β_wave − ψ in [0, 2π) (MSS: 0 following, π head sea).
pub fn relative_wave_heading(travel_rad: f64, psi: f64) -> f64 {
    (travel_rad - psi).rem_euclid(std::f64::consts::TAU)
}

/// NED velocity (m/s) of a flow of `speed` coming from compass direction `from_rad`.
pub fn flow_velocity_ned(speed: f64, from_rad: f64) -> Vec3 {
    let (s, c) = from_rad.sin_cos();
    Vec3::new(-speed * c, -speed * s, 0.0)
}

/// The same flow in body axes for attitude (φ, θ, ψ).
pub fn flow_velocity_body(speed: f64, from_rad: f64, phi: f64, theta: f64, psi: f64) -> Vec3 {
    rot_nb(phi, theta, psi).transpose() * flow_velocity_ned(speed, from_rad)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::{FRAC_PI_2, PI};

    #[test]
    fn waves_from_ahead_are_a_head_sea() {
        // Ship heading north, waves from north: travelling south = head sea (π).
        let b = relative_wave_heading(wave_travel_direction(0.0), 0.0);
        assert!((b - PI).abs() < 1e-12);
        // Waves from the west (port side when heading north) travel east = towards starboard.
        let b = relative_wave_heading(wave_travel_direction(deg(270.0)), 0.0);
        assert!((b - FRAC_PI_2).abs() < 1e-12);
        // Turning the ship to head east makes the same waves a following sea.
        let b = relative_wave_heading(wave_travel_direction(deg(270.0)), FRAC_PI_2);
        assert!(b.abs() < 1e-12 || (b - 2.0 * PI).abs() < 1e-12);
    }

    #[test]
    fn flow_from_north_moves_south() {
        let v = flow_velocity_ned(1.0, 0.0);
        assert!((v.x + 1.0).abs() < 1e-15 && v.y.abs() < 1e-15);
        // In body axes of a ship heading east, a flow from north comes from port: +y.
        let b = flow_velocity_body(1.0, 0.0, 0.0, 0.0, FRAC_PI_2);
        assert!((b.y - 1.0).abs() < 1e-12 && b.x.abs() < 1e-12);
    }
}
