//! The CSV's numbers are `Display`'s text of each f64 (the row formatter writes them
//! without `core::fmt`): over the first 200 s of sea state 2 (2000 rows of 100+ cells: poses,
//! loads of 1e-9 to 1e7, tensions, thrusts, estimates), every cell parses to a number whose
//! `format!("{}")` is the cell itself, and the row is a row of the header's width.

use dp_sim::ClosedLoop;
use dp_sim::record::RowFormat;

mod common;

use common::{data, scenario};

#[test]
fn every_cell_of_a_run_is_display_text_of_its_number() {
    let b = scenario("sea_state_2");
    let d = data(&b);
    let mut lp = ClosedLoop::new(&b, &d, b.scenario.seed).unwrap();
    let fmt = RowFormat::new(5); // the S-175's five thrusters
    let width = fmt.header().len();
    let mut line = String::new();
    let (mut cells, mut exponents) = (0usize, std::collections::BTreeSet::new());
    for _ in 0..2000 {
        let r = lp.tick().expect("no divergence");
        line.clear();
        fmt.write(&r, &mut line);
        let row: Vec<&str> = line.split(',').collect();
        assert_eq!(row.len(), width, "row {}: {line}", r.tick);
        for c in row.iter().filter(|c| !c.is_empty()) {
            let x: f64 = c.parse().unwrap_or_else(|e| panic!("row {}: cell {c:?}: {e}", r.tick));
            assert_eq!(*c, format!("{x}"), "row {}", r.tick);
            if x != 0.0 {
                exponents.insert(x.abs().log10().floor() as i32);
            }
            cells += 1;
        }
    }
    // The run covers the magnitudes it is meant to check (not only a few round numbers).
    assert!(cells > 2000 * 100, "{cells} cells");
    assert!(exponents.len() >= 15, "decades seen: {exponents:?}");
}
