//! Fuzzes the config loader: any text is either a valid scenario / vessel / gain file or errors
//! that each carry a line and column; it never panics.
#![no_main]

use dp_config::load::{Validate, parse_validated};
use dp_config::{Gains, Scenario, Vessel};
use libfuzzer_sys::fuzz_target;
use std::path::Path;

fn check<T: serde::de::DeserializeOwned + Validate>(text: &str) {
    if let Err(errs) = parse_validated::<T>(Path::new("fuzz.toml"), text) {
        for e in &errs.0 {
            assert!(e.position.is_some(), "error without a location: {e}");
        }
    }
}

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        check::<Scenario>(text);
        check::<Vessel>(text);
        check::<Gains>(text);
    }
});
