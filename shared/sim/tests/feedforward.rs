//! Crane-force feedforward (docs/feedforward.md).

mod common;

fn run(file: &str) -> dp_sim::Metrics {
    common::run_metrics(&common::scenario(&format!("feedforward/{file}")), None)
}

#[test]
fn feedforward_halves_the_offset_during_loading() {
    let off = run("b_no_feedforward").evaluation.dp;
    let on = run("c_feedforward").evaluation.dp;
    let (x_off, x_on) = (off.max_offset_loading[0], on.max_offset_loading[0]);
    assert!(
        x_off >= 2.0 * x_on,
        "surge offset during loading {x_off:.3} m without, {x_on:.3} m with feedforward"
    );
    // Surge-only feedforward leaves sway and yaw as they were.
    assert!((on.max_offset_loading[1] - off.max_offset_loading[1]).abs() < 0.01);
    // The thrusters now hold the crane's pull: more surge thrust.
    assert!(on.mean_abs_thrust[0] > off.mean_abs_thrust[0]);
}

#[test]
fn full_feedforward_in_sway_and_yaw_destabilises_the_moored_vessel() {
    // Cancelling the wires' stiffness through a lagging filter is positive feedback.
    let all = run("e_feedforward_full_all_dofs").evaluation.dp;
    let off = run("b_no_feedforward").evaluation.dp;
    assert!(
        all.max_offset_loading[1] > 5.0 * off.max_offset_loading[1],
        "sway {:.3} m with full feedforward, {:.3} m without",
        all.max_offset_loading[1],
        off.max_offset_loading[1]
    );
}
