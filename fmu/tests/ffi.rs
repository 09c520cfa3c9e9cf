//! The FMU's C interface called as a master would: bad use is refused through fmi2Status and the
//! logger, and a good run gives the observer's own numbers.
//!
//! The logger here is a plain `extern "C"` function with the five fixed arguments and one
//! `const char*` for the FMU's `"%s"` argument, passed where FMI's variadic logger type is
//! expected: on the x86-64 System V and AArch64 Linux ABIs a variadic call passes those six
//! pointer/int arguments in the same registers as a non-variadic one. (Stable Rust cannot define
//! a variadic function.)
#![cfg(all(target_os = "linux", any(target_arch = "x86_64", target_arch = "aarch64")))]

use dp_fmu::ffi::*;
use dp_fmu::vars::*;
use dp_model::Vec3;
use dp_model::observer::Observer;
use dp_model::sensors::Measurement;
use std::ffi::{CStr, CString, c_char, c_int, c_void};
use std::sync::Mutex;

const OK: c_int = 0;
const ERROR: c_int = 3;

#[derive(Debug, Clone)]
struct Log {
    status: c_int,
    category: String,
    message: String,
}

type Logs = Mutex<Vec<Log>>;

unsafe extern "C" fn logger(
    env: *mut c_void,
    _name: *const c_char,
    status: c_int,
    category: *const c_char,
    format: *const c_char,
    arg: *const c_char,
) {
    let logs = unsafe { &*(env as *const Logs) };
    let format = unsafe { CStr::from_ptr(format) }.to_string_lossy();
    assert_eq!(
        format, "%s",
        "the FMU passes its text as an argument, never as the format"
    );
    logs.lock().unwrap().push(Log {
        status,
        category: unsafe { CStr::from_ptr(category) }.to_string_lossy().into(),
        message: unsafe { CStr::from_ptr(arg) }.to_string_lossy().into(),
    });
}

/// An instance of the FMU over a temporary resources folder with the default start values.
struct Fmu {
    c: Fmi2Component,
    logs: &'static Logs,
    _callbacks: Box<Fmi2CallbackFunctions>,
    _dir: tempfile::TempDir,
}

fn callbacks(logs: &'static Logs) -> Box<Fmi2CallbackFunctions> {
    type Plain = unsafe extern "C" fn(*mut c_void, *const c_char, c_int, *const c_char, *const c_char, *const c_char);
    // SAFETY: see the module comment (same registers for these arguments on this ABI).
    let logger: Fmi2CallbackLogger = unsafe { std::mem::transmute::<Plain, Fmi2CallbackLogger>(logger) };
    Box::new(Fmi2CallbackFunctions {
        logger: Some(logger),
        allocate_memory: None,
        free_memory: None,
        step_finished: None,
        component_environment: logs as *const Logs as *mut c_void,
    })
}

fn resources(values: &[f64]) -> (tempfile::TempDir, CString) {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join(START_VALUES_FILE), start_values_text(values, "test")).unwrap();
    let uri = CString::new(format!("file://{}", dir.path().display())).unwrap();
    (dir, uri)
}

fn instantiate_with(values: &[f64], fmu_type: c_int, guid: &str) -> (Option<Fmu>, &'static Logs) {
    let logs: &'static Logs = Box::leak(Box::new(Mutex::new(Vec::new())));
    let cb = callbacks(logs);
    let (dir, uri) = resources(values);
    let guid = CString::new(guid).unwrap();
    let c = unsafe { fmi2Instantiate(c"obs".as_ptr(), fmu_type, guid.as_ptr(), uri.as_ptr(), &*cb, 0, 0) };
    let fmu = (!c.is_null()).then(|| Fmu {
        c,
        logs,
        _callbacks: cb,
        _dir: dir,
    });
    (fmu, logs)
}

impl Fmu {
    fn new() -> Fmu {
        instantiate_with(&dp_fmu::test_setup().to_values(), FMI2_CO_SIMULATION, &guid())
            .0
            .expect("instantiated")
    }
    fn ready() -> Fmu {
        let f = Fmu::new();
        assert_eq!(fmi2SetupExperiment(f.c, 0, 0.0, 0.0, 0, 0.0), OK);
        assert_eq!(fmi2EnterInitializationMode(f.c), OK);
        assert_eq!(fmi2ExitInitializationMode(f.c), OK);
        f
    }
    fn set(&self, vr: &[u32], v: &[f64]) -> c_int {
        assert_eq!(vr.len(), v.len());
        unsafe { fmi2SetReal(self.c, vr.as_ptr(), vr.len(), v.as_ptr()) }
    }
    fn get(&self, vr: &[u32]) -> (c_int, Vec<f64>) {
        let mut v = vec![f64::NAN; vr.len()];
        let s = unsafe { fmi2GetReal(self.c, vr.as_ptr(), vr.len(), v.as_mut_ptr()) };
        (s, v)
    }
    /// The last logged message; asserts it was an error.
    fn last_error(&self) -> String {
        let l = self.logs.lock().unwrap().last().cloned().expect("a logged reason");
        assert_eq!((l.status, l.category.as_str()), (ERROR, "logStatusError"), "{l:?}");
        l.message
    }
    fn count(&self) -> usize {
        self.logs.lock().unwrap().len()
    }
}

impl Drop for Fmu {
    fn drop(&mut self) {
        unsafe { fmi2FreeInstance(self.c) };
    }
}

fn vrs(range: std::ops::Range<usize>) -> Vec<u32> {
    range.map(|v| v as u32).collect()
}

#[test]
fn wrong_value_references_are_refused_with_a_reason() {
    let f = Fmu::ready();
    assert_eq!(f.get(&[0, 999]).0, ERROR);
    assert!(f.last_error().contains("value reference 999 does not exist"));
    assert_eq!(f.set(&[u32::MAX], &[1.0]), ERROR);
    assert!(f.last_error().contains("does not exist"));
    // A Boolean through the Real interface, a Real through the Integer one.
    assert_eq!(f.get(&[V_CRANE_ON as u32]).0, ERROR);
    assert!(f.last_error().contains("`crane.enabled`) is not a Real variable"));
    let mut i = [0];
    assert_eq!(
        unsafe { fmi2GetInteger(f.c, [V_MEAS as u32].as_ptr(), 1, i.as_mut_ptr()) },
        ERROR
    );
    assert!(f.last_error().contains("is not an Integer variable"));
    // Strings: there are none.
    let mut s = [std::ptr::null::<c_char>()];
    assert_eq!(unsafe { fmi2GetString(f.c, [0u32].as_ptr(), 1, s.as_mut_ptr()) }, ERROR);
    assert!(f.last_error().contains("not a String variable"));
    // Null arrays with a count.
    assert_eq!(
        unsafe { fmi2GetReal(f.c, std::ptr::null(), 2, std::ptr::null_mut()) },
        ERROR
    );
    assert!(f.last_error().contains("null array pointer"));
    // A null instance: refused without a crash (nothing to log with).
    assert_eq!(fmi2DoStep(std::ptr::null_mut(), 0.0, 0.1, 0), ERROR);
    // Still usable.
    assert_eq!(fmi2DoStep(f.c, 0.0, 0.1, 0), OK);
}

#[test]
fn non_finite_inputs_are_refused_and_the_old_value_kept() {
    let f = Fmu::ready();
    let north = [V_MEAS as u32];
    assert_eq!(f.set(&north, &[12.5]), OK);
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        assert_eq!(f.set(&north, &[bad]), ERROR);
        let m = f.last_error();
        assert!(m.contains("`meas.north`") && m.contains("not a finite number"), "{m}");
    }
    assert_eq!(f.get(&north), (OK, vec![12.5]));
    assert_eq!(fmi2DoStep(f.c, 0.0, 0.1, 0), OK);
    // The first step starts the pose at the measurement: η̂ = y + dt (R ν̂ + K2 ỹ) with ν̂ = ỹ = 0.
    assert_eq!(f.get(&[V_ETA as u32]), (OK, vec![12.5]));
}

#[test]
fn calls_in_the_wrong_state_are_refused() {
    let f = Fmu::new();
    assert_eq!(fmi2DoStep(f.c, 0.0, 0.1, 0), ERROR);
    assert!(f.last_error().contains("fmi2DoStep: the instance is instantiated"));
    assert_eq!(f.get(&[V_ETA as u32]).0, ERROR);
    assert!(f.last_error().contains("call fmi2EnterInitializationMode first"));
    assert_eq!(fmi2ExitInitializationMode(f.c), ERROR);
    assert!(f.last_error().contains("not in initialization mode"));
    assert_eq!(fmi2Terminate(f.c), ERROR);
    // Parameters may be set before exit, outputs and constants never.
    assert_eq!(f.set(&[V_STEP as u32], &[0.1]), OK);
    assert_eq!(f.set(&[V_K0 as u32], &[1.0]), ERROR);
    assert!(f.last_error().contains("it is an output"));
    let mut v = [1];
    assert_eq!(
        unsafe { fmi2SetInteger(f.c, [V_SCALING as u32].as_ptr(), 1, v.as_mut_ptr()) },
        ERROR
    );
    assert!(
        f.last_error()
            .contains("it is a constant fixed when the FMU was packed")
    );
    // An enumeration outside its items.
    v[0] = 7;
    assert_eq!(
        unsafe { fmi2SetInteger(f.c, [V_TIP_CORR as u32].as_ptr(), 1, v.as_mut_ptr()) },
        ERROR
    );
    assert!(f.last_error().contains("valid: 1 = rotation, 2 = printed, 3 = none"));
    assert_eq!(fmi2EnterInitializationMode(f.c), OK);
    assert_eq!(fmi2SetupExperiment(f.c, 0, 0.0, 0.0, 0, 0.0), ERROR);
    assert!(f.last_error().contains("only before fmi2EnterInitializationMode"));
    assert_eq!(fmi2ExitInitializationMode(f.c), OK);
    assert_eq!(f.set(&[V_L0 as u32], &[50.0]), ERROR);
    assert!(
        f.last_error()
            .contains("fixed parameter, settable only before fmi2ExitInitializationMode")
    );
    assert_eq!(f.set(&[V_TAU as u32], &[1.0e5]), OK, "inputs are settable in step mode");
    assert_eq!(fmi2Terminate(f.c), OK);
    assert_eq!(fmi2DoStep(f.c, 0.0, 0.1, 0), ERROR);
    assert!(f.last_error().contains("terminated"));
    assert_eq!(f.set(&[V_TAU as u32], &[1.0e5]), ERROR);
    // Unsupported capabilities are refused, not crashed on.
    let mut st: Fmi2FmuState = std::ptr::null_mut();
    assert_eq!(unsafe { fmi2GetFMUstate(f.c, &mut st) }, ERROR);
    assert!(f.last_error().contains("canGetAndSetFMUstate = false"));
    // Reset gives the instantiated state and the packed values back.
    assert_eq!(fmi2Reset(f.c), OK);
    assert_eq!(fmi2EnterInitializationMode(f.c), OK);
    assert_eq!(f.get(&[V_L0 as u32]), (OK, vec![70.0]));
}

#[test]
fn another_step_size_or_time_is_refused_and_changes_nothing() {
    let f = Fmu::ready();
    assert_eq!(f.set(&vrs(V_MEAS..V_MEAS + 6), &[1.0, 2.0, 0.1, 0.01, 0.02, 4.0e6]), OK);
    assert_eq!(fmi2DoStep(f.c, 0.0, 0.1, 0), OK);
    let before = f.get(&vrs(V_ETA..V_K0 + 1)).1;
    for h in [0.05, 0.2, 0.1 * (1.0 + 1e-6), -0.1, f64::NAN] {
        assert_eq!(fmi2DoStep(f.c, 0.1, h, 0), ERROR, "h = {h}");
        let m = f.last_error();
        assert!(
            m.contains("communication step size") && m.contains("fixed observer step 0.1 s"),
            "{m}"
        );
    }
    // A skipped or repeated communication point.
    assert_eq!(fmi2DoStep(f.c, 0.3, 0.1, 0), ERROR);
    assert!(f.last_error().contains("the FMU is at 0.1 s"));
    assert_eq!(f.get(&vrs(V_ETA..V_K0 + 1)).1, before);
    // t_(n+1) − t_n of a master computing t_n = n h is accepted (rounding only).
    assert_eq!(fmi2DoStep(f.c, 0.1, 0.2 - 0.1, 0), OK);
    let mut t = [0.0];
    assert_eq!(
        unsafe { fmi2GetRealStatus(f.c, FMI2_LAST_SUCCESSFUL_TIME, t.as_mut_ptr()) },
        OK
    );
    assert_eq!(t[0], 0.2);
}

#[test]
fn instantiate_refuses_bad_requests_with_a_reason() {
    let values = dp_fmu::test_setup().to_values();
    let (f, logs) = instantiate_with(&values, 0, &guid());
    assert!(f.is_none());
    assert!(logs.lock().unwrap()[0].message.contains("co-simulation only"));
    let (f, logs) = instantiate_with(&values, FMI2_CO_SIMULATION, "{0000}");
    assert!(f.is_none());
    assert!(logs.lock().unwrap()[0].message.contains("does not match this binary's"));
    // A start-value file that says an unknown name.
    let logs: &'static Logs = Box::leak(Box::new(Mutex::new(Vec::new())));
    let cb = callbacks(logs);
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join(START_VALUES_FILE), "gains.K9[1,1] = 3\n").unwrap();
    let uri = CString::new(format!("file://{}", dir.path().display())).unwrap();
    let g = CString::new(guid()).unwrap();
    let c = unsafe { fmi2Instantiate(c"obs".as_ptr(), 1, g.as_ptr(), uri.as_ptr(), &*cb, 0, 0) };
    assert!(c.is_null());
    let m = logs.lock().unwrap()[0].message.clone();
    assert!(
        m.contains("start_values.txt:1: `gains.K9[1,1]` is not a parameter"),
        "{m}"
    );
    // No resources at all.
    let c = unsafe { fmi2Instantiate(c"obs".as_ptr(), 1, g.as_ptr(), std::ptr::null(), &*cb, 0, 0) };
    assert!(c.is_null());
    assert!(logs.lock().unwrap()[1].message.contains("fmuResourceLocation is null"));
}

/// A measurement series with motion in every input (m, rad, N).
fn meas(k: usize) -> (Measurement, Vec3) {
    let t = k as f64 * 0.1;
    (
        Measurement {
            north: 0.8 * (0.05 * t).sin() + 0.3 * (0.9 * t).sin(),
            east: -0.5 * (0.03 * t).cos() + 0.2 * (1.1 * t).cos(),
            heading: 0.01 * (0.02 * t).sin(),
            roll: 0.02 * (0.7 * t).sin(),
            pitch: 0.01 * (0.6 * t).cos(),
            tension: 4.9e6 + 1.0e5 * (0.1 * t).sin(),
            wind_speed: 2.5 + 0.3 * (0.01 * t).sin(),
            wind_from: 3.665 + 0.05 * (0.003 * t).cos(),
        },
        Vec3::new(2.0e5 * (0.01 * t).sin(), -1.0e5, 3.0e6 * (0.02 * t).cos()),
    )
}

#[test]
fn a_run_through_the_c_interface_is_the_observer_bit_for_bit() {
    let setup = dp_fmu::test_setup();
    let mut obs = Observer::new(&setup.gains, setup.m, setup.d, setup.eta_ref, Some(setup.crane))
        .unwrap()
        .with_wind_model(setup.wind.clone());
    assert!(setup.wind.is_some(), "the wind term is on by default");
    let f = Fmu::ready();
    let inputs = vrs(V_MEAS..V_TAU + 3);
    let wind_inputs = vrs(V_WIND..V_WIND + 2);
    let outputs = vrs(V_ETA..V_K0 + 1);
    for k in 0..3000 {
        let (y, tau) = meas(k);
        let e = obs.step(&y, &tau, 0.1).unwrap();
        let v = [
            y.north, y.east, y.heading, y.roll, y.pitch, y.tension, tau.x, tau.y, tau.z,
        ];
        assert_eq!(f.set(&inputs, &v), OK);
        assert_eq!(f.set(&wind_inputs, &[y.wind_speed, y.wind_from]), OK);
        assert_eq!(fmi2DoStep(f.c, k as f64 * 0.1, 0.1, 0), OK);
        let want: Vec<f64> = [e.eta, e.nu, e.bias, e.crane]
            .iter()
            .flat_map(|x| x.iter().copied())
            .chain([e.k0])
            .collect();
        assert_eq!(f.get(&outputs), (OK, want), "step {k}");
    }
    // The crane term was active: k0 = F / l0.
    assert_eq!(f.get(&[V_K0 as u32]).1[0], meas(2999).0.tension / 70.0);
    assert_eq!(f.count(), 0, "nothing logged with debug logging off and no refusal");
}

#[test]
fn a_divergence_stops_the_instance_until_reset() {
    let f = Fmu::ready();
    let north = [V_MEAS as u32];
    assert_eq!(fmi2DoStep(f.c, 0.0, 0.1, 0), OK);
    // A 500 m jump of the position fix: innovation beyond 100 m.
    assert_eq!(f.set(&north, &[500.0]), OK);
    assert_eq!(fmi2DoStep(f.c, 0.1, 0.1, 0), ERROR);
    let m = f.last_error();
    assert!(
        m.contains("the observer diverged: north innovation beyond 100 m (500)"),
        "{m}"
    );
    assert_eq!(fmi2DoStep(f.c, 0.2, 0.1, 0), ERROR);
    assert!(f.last_error().contains("error (a step failed"));
    assert_eq!(f.get(&[V_ETA as u32]), (OK, vec![0.0]), "the last good estimate");
    assert_eq!(fmi2Reset(f.c), OK);
    assert_eq!(fmi2EnterInitializationMode(f.c), OK);
    assert_eq!(fmi2ExitInitializationMode(f.c), OK);
    assert_eq!(fmi2DoStep(f.c, 0.0, 0.1, 0), OK);
}

#[test]
fn debug_logging_reports_events_and_checks_categories() {
    let f = Fmu::new();
    let cats = [c"logEvents".as_ptr()];
    assert_eq!(unsafe { fmi2SetDebugLogging(f.c, 1, 1, cats.as_ptr()) }, OK);
    assert_eq!(fmi2EnterInitializationMode(f.c), OK);
    assert_eq!(fmi2ExitInitializationMode(f.c), OK);
    let l = f.logs.lock().unwrap().last().cloned().unwrap();
    assert_eq!((l.status, l.category.as_str()), (OK, "logEvents"));
    assert!(l.message.contains("the observer is built"));
    let bad = [c"logEverything".as_ptr()];
    assert_eq!(unsafe { fmi2SetDebugLogging(f.c, 1, 1, bad.as_ptr()) }, ERROR);
    assert!(f.last_error().contains("unknown category `logEverything`"));
}
