//! The acceptance criteria of a time-domain capability run and the judge that applies them to
//! the closed loop tick by tick (docs/capability.md, "Criteria").

use super::CapabilityError;
use crate::record::TickRecord;
use serde::{Deserialize, Serialize};

/// What a run must stay within, over the assessed window (after the settling time).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Criteria {
    /// Largest horizontal distance of the true position from the set-point (m).
    pub footprint_m: f64,
    /// Largest heading deviation from the set-point (deg).
    pub heading_deg: f64,
    /// Largest mean delivered thrust of any unit, as a fraction of its bollard thrust (-).
    pub utilisation_mean: f64,
    /// Largest thrust demand of any working unit at any tick, as a fraction of its bollard
    /// thrust (-): above 1 the allocation asks for more than the unit has.
    pub utilisation_peak: f64,
    /// Largest error of the observer's horizontal crane force estimate, |(F̂x, F̂y) − (Fx, Fy)|
    /// (kN): the DP acts on the estimate.
    pub crane_error_kn: f64,
}

impl Default for Criteria {
    fn default() -> Self {
        Self {
            footprint_m: 3.0,
            heading_deg: 3.0,
            utilisation_mean: 0.8,
            utilisation_peak: 1.0,
            crane_error_kn: 100.0,
        }
    }
}

/// The criteria's names as the command line spells them, in the order of [`Values`].
pub const KEYS: [&str; 5] = [
    "--footprint-m",
    "--heading-deg",
    "--utilisation-mean",
    "--utilisation-peak",
    "--crane-error-kn",
];

impl Criteria {
    /// The limits in the order of [`KEYS`].
    pub fn limits(&self) -> [f64; 5] {
        [
            self.footprint_m,
            self.heading_deg,
            self.utilisation_mean,
            self.utilisation_peak,
            self.crane_error_kn,
        ]
    }

    /// Every limit finite and > 0, else an error naming its key.
    pub fn validate(&self) -> Result<(), CapabilityError> {
        for (k, v) in KEYS.iter().zip(self.limits()) {
            if !(v.is_finite() && v > 0.0) {
                return Err(CapabilityError::Input {
                    key: (*k).into(),
                    message: format!("{v} is not a limit; valid: a finite number > 0"),
                });
            }
        }
        Ok(())
    }
}

/// What a run reached, in the order of [`KEYS`]: footprint (m), heading (deg), mean and peak
/// utilisation (-), crane force estimate error (kN).
pub type Values = [f64; 5];

/// Applies the criteria to a run's ticks.
pub struct Judge {
    criteria: Criteria,
    settle_s: f64,
    setpoint: [f64; 3],
    capacity: Vec<f64>,
    /// The unit lost and from when (s): its demand is then no load on it.
    lost: Option<(usize, f64)>,
    sums: Vec<f64>,
    ticks: u64,
    values: Values,
    /// The first criterion (index into [`KEYS`]) exceeded and when (s; none for the mean).
    pub exceeded: Option<(usize, Option<f64>)>,
}

impl Judge {
    /// `capacity`: each unit's bollard thrust (N); `lost`: the failing unit and its trip time.
    pub fn new(
        criteria: Criteria,
        settle_s: f64,
        setpoint: [f64; 3],
        capacity: Vec<f64>,
        lost: Option<(usize, f64)>,
    ) -> Self {
        let n = capacity.len();
        Self {
            criteria,
            settle_s,
            setpoint,
            capacity,
            lost,
            sums: vec![0.0; n],
            ticks: 0,
            values: [0.0; 5],
            exceeded: None,
        }
    }

    /// Takes one tick; returns false once a running criterion (all but the mean utilisation)
    /// is exceeded, when the run can stop.
    pub fn take(&mut self, r: &TickRecord) -> bool {
        let tr = &r.truth;
        if tr.t < self.settle_s - 1e-9 {
            return true;
        }
        let radius = (tr.eta[0] - self.setpoint[0]).hypot(tr.eta[1] - self.setpoint[1]);
        let heading = dp_model::math::ssa(tr.eta[5] - self.setpoint[2]).abs().to_degrees();
        let mut peak = 0.0_f64;
        for (i, cap) in self.capacity.iter().enumerate() {
            let u = &tr.units[i];
            self.sums[i] += u.thrust.abs() / cap;
            let working = self.lost.is_none_or(|(j, at)| j != i || tr.t < at);
            if working {
                peak = peak.max(tr.unit_demand[i].abs() / cap);
            }
        }
        let crane = r.est.as_ref().map_or(0.0, |e| {
            (e.crane[0] - tr.loads.crane_horizontal[0]).hypot(e.crane[1] - tr.loads.crane_horizontal[1]) / 1e3
        });
        self.ticks += 1;
        let v = &mut self.values;
        for (k, x) in [(0, radius), (1, heading), (3, peak), (4, crane)] {
            v[k] = v[k].max(x);
        }
        let limits = self.criteria.limits();
        if self.exceeded.is_none()
            && let Some(k) = [0, 1, 3, 4].into_iter().find(|&k| v[k] > limits[k])
        {
            self.exceeded = Some((k, Some(tr.t)));
        }
        self.exceeded.is_none()
    }

    /// The values reached and the first criterion exceeded (the mean utilisation checked here).
    pub fn finish(mut self) -> (Values, Option<(usize, Option<f64>)>) {
        let n = self.ticks.max(1) as f64;
        self.values[2] = self.sums.iter().map(|s| s / n).fold(0.0, f64::max);
        if self.exceeded.is_none() && self.values[2] > self.criteria.utilisation_mean {
            self.exceeded = Some((2, None));
        }
        (self.values, self.exceeded)
    }
}
