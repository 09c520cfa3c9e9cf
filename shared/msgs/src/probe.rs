//! Payloads with every value zero but their tick: what a benchmark sends (the payload's size is
//! what is measured) and what a test fills in field by field.

use crate::{Ctl, Est, Meas, Tick, Truth};

/// A payload value for tick `tick` (contents other than tick and stamp do not matter: the whole
/// value is copied either way).
pub trait Probe: Sized {
    fn probe(tick: u64) -> Self;
}

impl Probe for Truth {
    fn probe(tick: u64) -> Self {
        Tick::new(tick, Default::default())
    }
}

impl Probe for Meas {
    fn probe(tick: u64) -> Self {
        Tick::new(tick, Default::default())
    }
}

impl Probe for Est {
    fn probe(tick: u64) -> Self {
        Est::absent(tick)
    }
}

impl Probe for Ctl {
    fn probe(tick: u64) -> Self {
        Tick::new(tick, Default::default())
    }
}
