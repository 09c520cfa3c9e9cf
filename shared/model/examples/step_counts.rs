//! Instruction counts of one plant step and one observer step (issue 18), load-independent:
//! the warm closed loop of the step benchmarks (benches/common/warm.rs, 800 s of sea state 2)
//! and then `N` replayed steps of each part inside two `#[inline(never)]` functions that
//! callgrind counts on their own:
//!
//! ```sh
//! cargo build --release -p dp-model --example step_counts
//! valgrind --tool=callgrind --toggle-collect='step_counts::replay_plant' \
//!     target/release/examples/step_counts plant 20000     # Ir / 20000 = per plant step
//! valgrind --tool=callgrind --toggle-collect='step_counts::replay_observer' \
//!     target/release/examples/step_counts observer 20000  # Ir / 20000 = per observer step
//! ```
//!
//! Without valgrind it prints a digest of the final states, so two builds can be compared.

#[path = "../benches/common/warm.rs"]
mod warm;

use dp_model::observer::Observer;
use dp_model::plant::Plant;
use std::hint::black_box;

#[inline(never)]
fn replay_plant(plant: &mut Plant, w: &warm::Warm, steps: usize) {
    let n = w.demands.len() * w.substeps;
    for i in 0..steps {
        let k = i % n;
        plant.step(black_box(&w.demands[k / w.substeps]));
    }
}

#[inline(never)]
fn replay_observer(obs: &mut Observer, w: &warm::Warm, steps: usize) -> f64 {
    let mut acc = 0.0;
    for i in 0..steps {
        let k = i % w.meas.len();
        let e = obs
            .step(black_box(&w.meas[k]), black_box(&w.tau_prev[k]), w.control_dt)
            .expect("bounded");
        acc += e.eta[0];
    }
    acc
}

fn main() {
    let mut args = std::env::args().skip(1);
    let what = args.next().unwrap_or_else(|| "both".into());
    let steps: usize = args
        .next()
        .map_or(20_000, |s| s.parse().expect("steps: a whole number"));
    let w = warm::warm(800.0, 2000);
    if what == "plant" || what == "both" {
        let mut p = w.plant.clone();
        replay_plant(&mut p, &w, steps);
        println!(
            "plant {steps} steps: eta {:?} nu {:?}",
            p.eta().as_slice(),
            p.nu().as_slice()
        );
    }
    if what == "observer" || what == "both" {
        let mut o = w.observer.clone();
        let acc = replay_observer(&mut o, &w, steps);
        println!("observer {steps} steps: sum of north estimates {acc:e}");
    }
}
