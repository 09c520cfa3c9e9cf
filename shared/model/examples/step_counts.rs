//! Instruction counts of one plant step and one observer step, load-independent:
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
//! Without valgrind it prints the final states; `step_counts digest N` prints a digest of the
//! bits of every plant output (at each control tick) and observer estimate over N steps, so two
//! builds can be compared bit for bit.

#[path = "../benches/common/warm.rs"]
mod warm;

use dp_model::observer::Observer;
use dp_model::plant::Plant;

/// The library's replays (`dp_model::warm::Warm::replay_*`, `#[inline(never)]`), under names
/// callgrind can be told to count alone.
#[inline(never)]
fn replay_plant(plant: &mut Plant, w: &warm::Warm, steps: usize) {
    w.replay_plant(plant, steps);
}

#[inline(never)]
fn replay_observer(obs: &mut Observer, w: &warm::Warm, steps: usize) -> f64 {
    w.replay_observer(obs, steps).expect("bounded")
}

/// FNV-1a over the bits of a sequence of numbers: equal digests, equal bits.
fn digest<'a>(values: impl IntoIterator<Item = &'a f64>, mut h: u64) -> u64 {
    for v in values {
        for b in v.to_bits().to_le_bytes() {
            h = (h ^ b as u64).wrapping_mul(0x0100_0000_01b3);
        }
    }
    h
}

/// Digests of every output of `steps` plant steps (the truth at each control tick) and of
/// every estimate of `steps` observer steps, from the warm state.
fn digests(w: &warm::Warm, steps: usize) -> (u64, u64) {
    let mut p = w.plant.clone();
    let mut hp = 0xcbf2_9ce4_8422_2325;
    let n = w.demands.len() * w.substeps;
    for i in 0..steps {
        if i % w.substeps == 0 {
            let o = p.output();
            let l = &o.loads;
            let vs = [
                &o.eta, &o.nu, &l.wind, &l.wave1, &l.wave2, &l.crane, &l.thrust, &l.ballast,
            ];
            hp = digest(vs.iter().flat_map(|v| v.iter()), hp);
            hp = digest(&[o.tension, o.wire_length, o.wire_unstretched], hp);
            hp = digest(
                o.units
                    .iter()
                    .flat_map(|u| [u.speed, u.thrust, u.engine_torque, u.fuel_index])
                    .collect::<Vec<_>>()
                    .iter(),
                hp,
            );
        }
        p.step(&w.demands[(i % n) / w.substeps]);
    }
    let mut o = w.observer.clone();
    let mut ho = 0xcbf2_9ce4_8422_2325;
    for i in 0..steps {
        let k = i % w.meas.len();
        let e = o.step(&w.meas[k], &w.tau_prev[k], w.control_dt).expect("bounded");
        let vs = [&e.eta, &e.nu, &e.bias, &e.crane, &e.crane_at_setpoint, &e.innovation];
        ho = digest(vs.iter().flat_map(|v| v.iter()), ho);
        ho = digest(&[e.k0], ho);
    }
    (hp, ho)
}

fn main() {
    let mut args = std::env::args().skip(1);
    let what = args.next().unwrap_or_else(|| "both".into());
    let steps: usize = args
        .next()
        .map_or(20_000, |s| s.parse().expect("steps: a whole number"));
    let w = warm::warm(800.0, 2000);
    if what == "digest" {
        let (hp, ho) = digests(&w, steps);
        println!("digest of {steps} steps: plant {hp:016x}, observer {ho:016x}");
        return;
    }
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
