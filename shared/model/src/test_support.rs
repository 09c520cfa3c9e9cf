//! Fixtures shared by the unit tests of the estimators (observer, its DMatrix baseline, EKF).

use crate::math::{Mat3, Vec3};
use crate::observer::CraneGeometry;
use crate::sensors::Measurement;
use dp_config::gains::{K5Form, ObserverGains, Scaling, TipCorrection, injection_from_design};

/// The paper's gains (eqs. 57–64: ω_o 0.8, λ 0.4, ζ_n 0.8, ω_c 1 rad/s, T_b 1000 s, K3, K4, K5)
/// with q = diag(1, 1, 0) and the given scaling and crane-term readings.
pub fn paper_gains(scaling: Scaling, k5_form: K5Form, tip_correction: TipCorrection) -> ObserverGains {
    let (k1, k2) = injection_from_design([0.8; 3], [0.4; 3], [0.8; 3], [1.0; 3]);
    let diag = |a: [f64; 3]| [[a[0], 0.0, 0.0], [0.0, a[1], 0.0], [0.0, 0.0, a[2]]];
    ObserverGains {
        omega_o: [0.8; 3],
        lambda: [0.4; 3],
        k1,
        k2,
        t_b: [1000.0; 3],
        k3: diag([0.1, 0.1, 0.01]),
        k4: diag([1.0, 1.0, 0.1]),
        scaling: scaling.into(),
        k5: diag([10.0, 10.0, 1.0]),
        k5_form: k5_form.into(),
        q: diag([1.0, 1.0, 0.0]),
        tip_correction: tip_correction.into(),
        attitude_lowpass_s: 10.0,
    }
}

/// The S-175's low-frequency 3-DOF model (M in kg, kg m²; D in N s/m, N m s): M_RB + A(ω_min) and the low-frequency damping of the MSS S-175 data (data/s175/, docs/model.md).
pub fn s175_model() -> (Mat3, Mat3) {
    (
        Mat3::new(2.6415e7, 0.0, 0.0, 0.0, 3.9720e7, 1.2129e7, 0.0, 1.2129e7, 7.6400e10),
        Mat3::from_diagonal(&Vec3::new(4.759e5, 3.588e5, 3.442e9)),
    )
}

/// The paper's crane: tip at (−115, 0, −79.282) m in body axes, 70 m of wire.
pub fn paper_crane() -> CraneGeometry {
    CraneGeometry {
        tip: Vec3::new(-115.0, 0.0, -79.282),
        l0: 70.0,
    }
}

/// A measurement (m, rad, N).
pub fn meas(north: f64, east: f64, heading: f64, roll: f64, pitch: f64, tension: f64) -> Measurement {
    Measurement {
        north,
        east,
        heading,
        roll,
        pitch,
        tension,
        ..Measurement::default()
    }
}
