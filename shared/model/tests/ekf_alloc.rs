//! The EKF steps are allocation-free: a counting global allocator (per thread) around 10 000
//! steps of each variant, on synthetic measurements with every term active (waves, an offset,
//! 500 t on the wire, roll and pitch). Its own test binary, so the allocator counts nothing else.

use dp_config::gains::{K5Form, ResolvedGains, Scaling, TipCorrection, injection_from_design};
use dp_model::ekf::{CraneEkf, EkfTuning, PlainEkf};
use dp_model::observer::CraneGeometry;
use dp_model::sensors::Measurement;
use dp_model::{Mat3, Vec3};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::hint::black_box;

struct Counting;

thread_local! {
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
}

fn count() {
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

fn allocations(f: impl FnOnce()) -> u64 {
    let before = ALLOCATIONS.with(Cell::get);
    f();
    ALLOCATIONS.with(Cell::get) - before
}

fn gains() -> ResolvedGains {
    let (k1, k2) = injection_from_design([0.8; 3], [0.4; 3], [0.8; 3], [1.0; 3]);
    let diag = |a: [f64; 3]| [[a[0], 0.0, 0.0], [0.0, a[1], 0.0], [0.0, 0.0, a[2]]];
    ResolvedGains {
        omega_o: [0.8; 3],
        lambda: [0.4; 3],
        k1,
        k2,
        t_b: [1000.0; 3],
        k3: diag([0.1, 0.1, 0.01]),
        k4: diag([1.0, 1.0, 0.1]),
        scaling: Scaling::MassScaled,
        k5: diag([10.0, 10.0, 1.0]),
        k5_form: K5Form::Additive,
        q: diag([1.0, 1.0, 0.0]),
        tip_correction: TipCorrection::Rotation,
        attitude_lowpass_s: 10.0,
    }
}

fn model() -> (Mat3, Mat3) {
    (
        Mat3::new(2.6415e7, 0.0, 0.0, 0.0, 3.9720e7, 1.2129e7, 0.0, 1.2129e7, 7.6400e10),
        Mat3::from_diagonal(&Vec3::new(4.759e5, 3.588e5, 3.442e9)),
    )
}

const STEPS: usize = 10_000;

fn inputs() -> Vec<(Measurement, Vec3)> {
    (0..STEPS)
        .map(|k| {
            let t = k as f64 * 0.1;
            let m = Measurement {
                north: 0.3 * (0.01 * t).sin() + 0.02 * (0.8 * t).sin(),
                east: -0.05 + 0.01 * (0.7 * t).cos(),
                heading: 0.002 * (0.02 * t).sin(),
                roll: 0.002 * (0.35 * t).sin(),
                pitch: 0.011,
                tension: 4.9e6,
            };
            (m, Vec3::new(-2.0e4, 5.0e3, -1.0e5))
        })
        .collect()
}

#[test]
fn the_counter_sees_allocations() {
    assert_eq!(allocations(|| drop(black_box(vec![1.0f64; 8]))), 1);
    assert_eq!(allocations(|| black_box(())), 0);
}

#[test]
fn ekf_steps_do_not_allocate() {
    let (m, d) = model();
    let crane = CraneGeometry {
        tip: Vec3::new(-115.0, 0.0, -79.282),
        l0: 70.0,
    };
    let sigma = [0.02, 0.02, 1e-3];
    let mut plain = PlainEkf::new(&gains(), m, d, Vec3::zeros(), None, &EkfTuning::new(sigma, false)).unwrap();
    let mut with_crane =
        CraneEkf::new(&gains(), m, d, Vec3::zeros(), Some(crane), &EkfTuning::new(sigma, true)).unwrap();
    let inputs = inputs();
    let a = allocations(|| {
        for (y, tau) in &inputs {
            black_box(plain.step(y, tau, 0.1).expect("bounded"));
        }
    });
    assert_eq!(a, 0, "{a} allocations in {STEPS} EKF steps");
    let a = allocations(|| {
        for (y, tau) in &inputs {
            black_box(with_crane.step(y, tau, 0.1).expect("bounded"));
        }
    });
    assert_eq!(a, 0, "{a} allocations in {STEPS} crane-EKF steps");
    // The crane term was active: 500 t on the wire gives a crane load of tens of kN.
    let e = with_crane.step(&inputs[0].0, &inputs[0].1, 0.1).unwrap();
    assert!(e.k0 > 6.0e4 && e.crane.norm() > 1.0e3, "{e:?}");
}
