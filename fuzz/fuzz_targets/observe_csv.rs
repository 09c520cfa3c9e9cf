//! Fuzzes the `dp observe` CSV reader: any bytes give rows, bad rows with their line and column,
//! or an error; it never panics, and every accepted row is finite with increasing time.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    for skip in [false, true] {
        if let Ok(input) = dp_sim::observe::read_input_from(data, "fuzz.csv", skip) {
            let mut last = f64::NEG_INFINITY;
            for r in &input.rows {
                assert!(r.t > last && r.t.is_finite());
                assert!(r.meas.north.is_finite() && r.meas.tension.is_finite() && r.ctl.iter().all(|v| v.is_finite()));
                last = r.t;
            }
            let _ = dp_sim::observe::infer_dt(&input.rows);
        }
    }
});
