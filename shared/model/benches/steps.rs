//! Step benchmarks: one observer step (eqs. 35–42) of the fixed-size `Observer` next to
//! the dynamically sized `BaselineObserver`, one controller tick (`Pid::step` +
//! `Allocation::allocate`) and one plant step (`Plant::step`, RK4 over 0.01 s) of the sea-state-2
//! scenario. Every part starts from the state of a closed loop run to 800 s (500 t on the wire,
//! tension ≈ 4.9 MN) and is fed, step by step, the inputs that loop produced next (noisy
//! measurements, commands, estimates, thrust demands), so the numbers are those of the running
//! simulator. Each sample starts from a fresh copy of the warm state (the copy is not timed).
//!
//! `cargo bench -p dp-model --bench steps` (docs/benchmarks.md, "Plant and observer step (issue
//! 18)"). Targets, checked by reading the figures, never asserted: `observer_step/fixed_size`
//! ≤ 45 ns median, `plant_step/rk4_0.01s_sea_state_2`
//! ≤ 1.5 µs median. `examples/step_counts.rs` gives the load-independent figure
//! (instructions per step under callgrind) and a digest of the outputs' bits.

#[path = "common/warm.rs"]
mod warm;

use criterion::{Criterion, criterion_group, criterion_main};
use dp_model::plant::MAX_UNITS;
use std::hint::black_box;
use std::sync::OnceLock;
use std::time::{Duration, Instant};
use warm::Warm;

/// Warm time (s) and recorded ticks (200 s at 10 Hz: the full load plateau).
const WARM_S: f64 = 800.0;
const TICKS: usize = 2000;

fn warm() -> &'static Warm {
    static W: OnceLock<Warm> = OnceLock::new();
    W.get_or_init(|| warm::warm(WARM_S, TICKS))
}

/// Times `iters` calls of `step(k)` on a fresh copy of `state`, k cycling over the recorded ticks.
fn replay<S: Clone, R>(state: &S, iters: u64, ticks: usize, mut step: impl FnMut(&mut S, usize) -> R) -> Duration {
    let mut s = state.clone();
    let mut k = 0;
    let start = Instant::now();
    for _ in 0..iters {
        let r = step(&mut s, k);
        black_box(&r);
        k += 1;
        if k == ticks {
            k = 0;
        }
    }
    start.elapsed()
}

/// Target: `fixed_size` ≤ 45 ns median; the dynamic baseline is the reference.
fn observer_step(c: &mut Criterion) {
    let w = warm();
    let dt = w.control_dt;
    let n = w.meas.len();
    let mut g = c.benchmark_group("observer_step");
    g.bench_function("fixed_size", |b| {
        b.iter_custom(|iters| {
            replay(&w.observer, iters, n, |o, k| {
                o.step(black_box(&w.meas[k]), black_box(&w.tau_prev[k]), dt)
            })
        })
    });
    g.bench_function("dynamic_baseline", |b| {
        b.iter_custom(|iters| {
            replay(&w.baseline, iters, n, |o, k| {
                o.step(black_box(&w.meas[k]), black_box(&w.tau_prev[k]), dt)
            })
        })
    });
    g.finish();
}

fn controller_step(c: &mut Criterion) {
    let w = warm();
    let dt = w.control_dt;
    let n = w.est.len();
    let units = w.allocation.len();
    let mut g = c.benchmark_group("controller_step");
    g.bench_function("pid_and_allocation", |b| {
        b.iter_custom(|iters| {
            replay(&w.pid, iters, n, |pid, k| {
                let e = black_box(&w.est[k]);
                let cmd = pid.step(&e.eta, &e.nu, &e.crane, dt);
                let mut demands = [0.0; MAX_UNITS];
                w.allocation.allocate(&cmd.tau, &mut demands[..units]);
                (cmd, demands)
            })
        })
    });
    g.finish();
}

/// Target: ≤ 1.5 µs median per 0.01 s step of sea state 2.
fn plant_step(c: &mut Criterion) {
    let w = warm();
    let sub = w.substeps;
    let n = w.demands.len() * sub;
    let mut g = c.benchmark_group("plant_step");
    g.bench_function("rk4_0.01s_sea_state_2", |b| {
        b.iter_custom(|iters| {
            replay(&w.plant, iters, n, |p, k| {
                p.step(black_box(&w.demands[k / sub]));
            })
        })
    });
    g.finish();
}

criterion_group! {
    name = steps;
    config = Criterion::default().warm_up_time(Duration::from_secs(2)).measurement_time(Duration::from_secs(5));
    targets = observer_step, controller_step, plant_step
}
criterion_main!(steps);
