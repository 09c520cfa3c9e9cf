//! The steps are allocation-free: a counting global allocator wraps the system one and
//! counts, per thread, every allocation (alloc, alloc_zeroed, realloc). Each test takes the parts
//! from a warm closed loop of the sea-state-2 scenario (benches/common/warm.rs: 800 s, 500 t on
//! the wire), then counts the allocations of 10 000 steps fed with the inputs that loop recorded.

#[path = "../benches/common/warm.rs"]
mod warm;

use dp_model::plant::MAX_UNITS;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::hint::black_box;
use std::sync::OnceLock;
use warm::Warm;

struct Counting;

thread_local! {
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
}

fn count() {
    // `try_with`: the slot may be gone while the thread shuts down.
    let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Allocations made on this thread by `f`.
fn allocations(f: impl FnOnce()) -> u64 {
    let before = ALLOCATIONS.with(Cell::get);
    f();
    ALLOCATIONS.with(Cell::get) - before
}

const STEPS: usize = 10_000;

/// 800 s of closed loop, then 1000 recorded ticks (10 000 plant steps).
fn warm() -> &'static Warm {
    static W: OnceLock<Warm> = OnceLock::new();
    W.get_or_init(|| warm::warm(800.0, 1000))
}

#[test]
fn the_counter_sees_allocations() {
    assert_eq!(allocations(|| drop(black_box(vec![1.0f64; 8]))), 1);
    assert_eq!(allocations(|| drop(black_box(Box::new(3u64)))), 1);
    assert_eq!(allocations(|| black_box(())), 0);
}

#[test]
fn observer_step_does_not_allocate() {
    let w = warm();
    let mut o = w.observer.clone();
    let n = w.meas.len();
    let a = allocations(|| {
        for i in 0..STEPS {
            let k = i % n;
            black_box(o.step(&w.meas[k], &w.tau_prev[k], w.control_dt).expect("bounded"));
        }
    });
    assert_eq!(a, 0, "{a} allocations in {STEPS} observer steps");
}

#[test]
fn the_dynamic_baseline_allocates_every_step() {
    // The benchmark's baseline, to show what the counter catches and what the fixed-size
    // design saves.
    let w = warm();
    let mut o = w.baseline.clone();
    let a = allocations(|| {
        for k in 0..100 {
            black_box(o.step(&w.meas[k], &w.tau_prev[k], w.control_dt).expect("bounded"));
        }
    });
    assert!(a >= 100 * 20, "{a} allocations in 100 baseline steps");
    println!("dynamic baseline: {} allocations per step", a as f64 / 100.0);
}

#[test]
fn controller_step_does_not_allocate() {
    let w = warm();
    let mut pid = w.pid.clone();
    let units = w.allocation.len();
    let n = w.est.len();
    let a = allocations(|| {
        for i in 0..STEPS {
            let e = &w.est[i % n];
            let cmd = pid.step(&e.eta, &e.nu, &e.crane, w.control_dt);
            let mut demands = [0.0; MAX_UNITS];
            w.allocation.allocate(&cmd.tau, &mut demands[..units]);
            black_box((cmd, demands));
        }
    });
    assert_eq!(a, 0, "{a} allocations in {STEPS} controller steps");
}

#[test]
fn plant_step_does_not_allocate() {
    let w = warm();
    let mut plant = w.plant.clone();
    assert!(w.demands.len() * w.substeps >= STEPS);
    let a = allocations(|| {
        for i in 0..STEPS {
            plant.step(&w.demands[i / w.substeps]);
        }
    });
    assert_eq!(a, 0, "{a} allocations in {STEPS} plant steps");
    // The runner also reads the truth every tick: that is allocation-free as well.
    let mut t = 0.0;
    let a = allocations(|| t = black_box(plant.output()).tension);
    assert_eq!(a, 0, "{a} allocations in Plant::output");
    // The plant really ran loaded: the wire carries the 500 t.
    assert!(t > 4.0e6, "tension {t} N");
}

#[test]
fn ekf_steps_do_not_allocate() {
    use dp_model::Vec3;
    use dp_model::ekf::{CraneEkf, EkfTuning, PlainEkf};
    let w = warm();
    let v = w.plant.vessel();
    let crane = w.plant.crane_geometry().expect("the warm loop has the crane");
    let g = *w.observer.gains();
    let sigma = [0.02, 0.02, 1e-3];
    let mut plain = PlainEkf::new(
        &g,
        v.dp_mass,
        v.dp_damping,
        Vec3::zeros(),
        None,
        &EkfTuning::new(sigma, false),
    )
    .unwrap();
    let mut with_crane = CraneEkf::new(
        &g,
        v.dp_mass,
        v.dp_damping,
        Vec3::zeros(),
        Some(crane),
        &EkfTuning::new(sigma, true),
    )
    .unwrap();
    let n = w.meas.len();
    for k in 0..n {
        plain.step(&w.meas[k], &w.tau_prev[k], w.control_dt).expect("bounded");
        with_crane
            .step(&w.meas[k], &w.tau_prev[k], w.control_dt)
            .expect("bounded");
    }
    let a = allocations(|| {
        for i in 0..STEPS {
            let k = i % n;
            black_box(plain.step(&w.meas[k], &w.tau_prev[k], w.control_dt).expect("bounded"));
        }
    });
    assert_eq!(a, 0, "{a} allocations in {STEPS} EKF steps");
    let a = allocations(|| {
        for i in 0..STEPS {
            let k = i % n;
            black_box(
                with_crane
                    .step(&w.meas[k], &w.tau_prev[k], w.control_dt)
                    .expect("bounded"),
            );
        }
    });
    assert_eq!(a, 0, "{a} allocations in {STEPS} crane-EKF steps");
    // The crane term was active: 500 t on the wire.
    let e = with_crane.step(&w.meas[0], &w.tau_prev[0], w.control_dt).unwrap();
    assert!(e.k0 > 6.0e4, "{e:?}");
}
