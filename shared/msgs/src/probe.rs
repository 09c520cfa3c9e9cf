//! Payloads with every value zero but their tick: what a benchmark sends (the payload's size is
//! what is measured) and what a test fills in field by field.

use crate::{Ctl, Est, Meas, Truth};
use dp_model::control::Actuation;
use dp_model::plant::MAX_UNITS;

/// A payload value for tick `tick` (contents other than tick and stamp do not matter: the whole
/// value is copied either way).
pub trait Probe: Sized {
    fn probe(tick: u64) -> Self;
}

impl Probe for Truth {
    fn probe(tick: u64) -> Self {
        Truth {
            tick,
            stamp_ns: 0,
            t: 0.0,
            eta: [0.0; 6],
            nu: [0.0; 6],
            loads: [[0.0; 6]; 8],
            crane_horizontal: [0.0; 3],
            tension: 0.0,
            wire_length: 0.0,
            wire_unstretched: 0.0,
            tension_demand: 0.0,
            unit_demand: [0.0; MAX_UNITS],
            units: [[0.0; 4]; MAX_UNITS],
            n_units: 0,
            ballast: [0.0; 6],
            wind: [0.0; 2],
            step_ns: 0,
        }
    }
}

impl Probe for Meas {
    fn probe(tick: u64) -> Self {
        Meas {
            tick,
            stamp_ns: 0,
            values: [0.0; 8],
        }
    }
}

impl Probe for Est {
    fn probe(tick: u64) -> Self {
        Est::absent(tick)
    }
}

impl Probe for Ctl {
    fn probe(tick: u64) -> Self {
        Ctl::from_actuation(tick, &Actuation::default())
    }
}
