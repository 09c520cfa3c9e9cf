//! The FMI 2.0 co-simulation C interface (`fmi2Functions.h`), written by hand: the header's
//! types mirrored in Rust, every function exported unprefixed. No call unwinds into the caller:
//! each body runs under `catch_unwind`, a refused call returns its `fmi2Status` and sends the
//! reason to the logger callback, and null or dangling-size arguments are refused before use.

use crate::FmuError;
use crate::instance::{Core, Refusal, State, Status};
use crate::vars::{self, LOG_CATEGORIES};
use std::ffi::{CStr, CString, c_char, c_int, c_uint, c_void};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::PathBuf;

pub type Fmi2Component = *mut c_void;
pub type Fmi2ComponentEnvironment = *mut c_void;
pub type Fmi2FmuState = *mut c_void;
pub type Fmi2ValueReference = c_uint;
pub type Fmi2Real = f64;
pub type Fmi2Integer = c_int;
pub type Fmi2Boolean = c_int;
pub type Fmi2Char = c_char;
pub type Fmi2String = *const Fmi2Char;
pub type Fmi2Byte = c_char;
pub type Fmi2Status = c_int;
/// `fmi2Type`: 0 model exchange, 1 co-simulation.
pub type Fmi2Type = c_int;
/// `fmi2StatusKind`: 0 doStep status, 1 pending status, 2 last successful time, 3 terminated.
pub type Fmi2StatusKind = c_int;

pub const FMI2_CO_SIMULATION: Fmi2Type = 1;
pub const FMI2_LAST_SUCCESSFUL_TIME: Fmi2StatusKind = 2;
pub const FMI2_TERMINATED: Fmi2StatusKind = 3;

/// `fmi2CallbackLogger`: `(env, instanceName, status, category, message, ...)`, printf-style.
pub type Fmi2CallbackLogger =
    unsafe extern "C" fn(Fmi2ComponentEnvironment, Fmi2String, Fmi2Status, Fmi2String, Fmi2String, ...);
pub type Fmi2CallbackAllocateMemory = unsafe extern "C" fn(usize, usize) -> *mut c_void;
pub type Fmi2CallbackFreeMemory = unsafe extern "C" fn(*mut c_void);
pub type Fmi2StepFinished = unsafe extern "C" fn(Fmi2ComponentEnvironment, Fmi2Status);

/// `fmi2CallbackFunctions`.
#[repr(C)]
pub struct Fmi2CallbackFunctions {
    pub logger: Option<Fmi2CallbackLogger>,
    pub allocate_memory: Option<Fmi2CallbackAllocateMemory>,
    pub free_memory: Option<Fmi2CallbackFreeMemory>,
    pub step_finished: Option<Fmi2StepFinished>,
    pub component_environment: Fmi2ComponentEnvironment,
}

/// What an `fmi2Component` points to.
struct Instance {
    name: CString,
    logger: Fmi2CallbackLogger,
    env: Fmi2ComponentEnvironment,
    log_events: bool,
    core: Core,
}

fn cstring(s: &str) -> CString {
    CString::new(s.replace('\0', " ")).expect("NULs replaced")
}

/// Calls the master's logger with `"%s"` and the message, so a `%` in a message is printed, not
/// interpreted.
fn log_to(logger: Fmi2CallbackLogger, env: Fmi2ComponentEnvironment, name: &CStr, status: Status, msg: &str) {
    let category = match status {
        Status::Ok | Status::Pending => c"logEvents",
        Status::Warning => c"logStatusWarning",
        _ => c"logStatusError",
    };
    let msg = cstring(msg);
    // SAFETY: the logger comes from the master's fmi2CallbackFunctions and takes these
    // arguments (FMI 2.0 §2.1.5); every string is NUL-terminated and outlives the call.
    unsafe {
        logger(
            env,
            name.as_ptr(),
            status as c_int,
            category.as_ptr(),
            c"%s".as_ptr(),
            msg.as_ptr(),
        );
    }
}

impl Instance {
    fn log(&self, status: Status, msg: &str) {
        if status != Status::Ok || self.log_events {
            log_to(self.logger, self.env, &self.name, status, msg);
        }
    }
}

fn panic_text(p: &(dyn std::any::Any + Send)) -> String {
    p.downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| p.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".into())
}

/// Runs `f` on the instance behind `c`: a refusal is logged and its status returned; a panic
/// is caught, logged as fmi2Fatal and the instance put in the error state.
fn with_instance(c: Fmi2Component, f: impl FnOnce(&mut Instance) -> Result<(), Refusal>) -> Fmi2Status {
    if c.is_null() {
        return Status::Error as c_int;
    }
    let p = c.cast::<Instance>();
    // SAFETY: a non-null fmi2Component is one fmi2Instantiate returned and fmi2FreeInstance has
    // not freed (FMI 2.0 §2.1.5); FMI forbids concurrent calls on one instance.
    match catch_unwind(AssertUnwindSafe(|| f(unsafe { &mut *p }))) {
        Ok(Ok(())) => Status::Ok as c_int,
        Ok(Err(r)) => {
            let inst = unsafe { &*p };
            inst.log(r.status, &r.message);
            r.status as c_int
        }
        Err(e) => {
            let _ = catch_unwind(AssertUnwindSafe(|| {
                let inst = unsafe { &mut *p };
                inst.core.fail();
                inst.log(
                    Status::Fatal,
                    &format!(
                        "internal error (caught panic): {}; the instance is in the error state",
                        panic_text(&*e)
                    ),
                );
            }));
            Status::Fatal as c_int
        }
    }
}

fn null_refusal(what: &str) -> Refusal {
    Refusal {
        status: Status::Error,
        message: format!("{what}: a null array pointer with a non-zero count"),
    }
}

/// The `n` elements at `p` (none for `n = 0`, whatever `p` is).
///
/// # Safety
/// `p` must point to `n` valid elements when `n > 0` (the FMI caller's duty).
unsafe fn slice<'a, T>(p: *const T, n: usize, what: &str) -> Result<&'a [T], Refusal> {
    if n == 0 {
        Ok(&[])
    } else if p.is_null() {
        Err(null_refusal(what))
    } else {
        Ok(unsafe { std::slice::from_raw_parts(p, n) })
    }
}

/// # Safety
/// As [`slice`], writable.
unsafe fn slice_mut<'a, T>(p: *mut T, n: usize, what: &str) -> Result<&'a mut [T], Refusal> {
    if n == 0 {
        Ok(&mut [])
    } else if p.is_null() {
        Err(null_refusal(what))
    } else {
        Ok(unsafe { std::slice::from_raw_parts_mut(p, n) })
    }
}

/// The directory of an `fmuResourceLocation` URI (`file:///dir`, `file:/dir`,
/// `file://localhost/dir`, percent-encoded).
pub fn resource_dir(uri: &str) -> Result<PathBuf, FmuError> {
    let rest = uri
        .strip_prefix("file://localhost/")
        .map(|r| format!("/{r}"))
        .or_else(|| uri.strip_prefix("file:///").map(|r| format!("/{r}")))
        .or_else(|| uri.strip_prefix("file:/").map(|r| format!("/{r}")))
        .ok_or_else(|| FmuError(format!("fmuResourceLocation `{uri}` is not a file: URI")))?;
    let bytes = rest.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%' {
            let hex = rest
                .get(i + 1..i + 3)
                .and_then(|h| u8::from_str_radix(h, 16).ok())
                .ok_or_else(|| FmuError(format!("fmuResourceLocation `{uri}`: bad percent-encoding at byte {i}")))?;
            out.push(hex);
            i += 3;
        } else {
            out.push(bytes[i]);
            i += 1;
        }
    }
    let path = String::from_utf8(out).map_err(|_| FmuError(format!("fmuResourceLocation `{uri}` is not UTF-8")))?;
    Ok(PathBuf::from(path))
}

/// Name of the start-value file in the FMU's `resources/`.
pub const START_VALUES_FILE: &str = "start_values.txt";

fn instantiate(
    name: Fmi2String,
    fmu_type: Fmi2Type,
    guid: Fmi2String,
    resources: Fmi2String,
    logger: Fmi2CallbackLogger,
    env: Fmi2ComponentEnvironment,
    logging_on: bool,
) -> Result<Box<Instance>, FmuError> {
    let text = |p: Fmi2String, what: &str| -> Result<String, FmuError> {
        if p.is_null() {
            return Err(FmuError(format!("fmi2Instantiate: {what} is null")));
        }
        // SAFETY: a non-null fmi2String is NUL-terminated (FMI 2.0 §2.1.2).
        Ok(unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned())
    };
    let guid = text(guid, "fmuGUID")?;
    if fmu_type != FMI2_CO_SIMULATION {
        return Err(FmuError(format!(
            "fmi2Instantiate: fmuType {fmu_type} refused: this FMU implements co-simulation only (fmi2CoSimulation = 1)"
        )));
    }
    let ours = vars::guid();
    if guid != ours {
        return Err(FmuError(format!(
            "fmi2Instantiate: fmuGUID {guid} does not match this binary's {ours} (modelDescription.xml from another build)"
        )));
    }
    let dir = resource_dir(&text(resources, "fmuResourceLocation")?)?;
    let file = dir.join(START_VALUES_FILE);
    let src =
        std::fs::read_to_string(&file).map_err(|e| FmuError(format!("fmi2Instantiate: {}: {e}", file.display())))?;
    let start = vars::parse_start_values(&src, &file.display().to_string())
        .map_err(|e| FmuError(format!("fmi2Instantiate: {e}")))?;
    let name = CString::new(text(name, "instanceName")?).expect("from a C string");
    Ok(Box::new(Instance {
        name,
        logger,
        env,
        log_events: logging_on,
        core: Core::new(start),
    }))
}

/// # Safety
/// FMI 2.0: the strings are NUL-terminated or null; `functions` points to the master's
/// callbacks, valid until `fmi2FreeInstance`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2Instantiate(
    instance_name: Fmi2String,
    fmu_type: Fmi2Type,
    fmu_guid: Fmi2String,
    fmu_resource_location: Fmi2String,
    functions: *const Fmi2CallbackFunctions,
    _visible: Fmi2Boolean,
    logging_on: Fmi2Boolean,
) -> Fmi2Component {
    if functions.is_null() {
        return std::ptr::null_mut();
    }
    // SAFETY: non-null, the master's struct.
    let cb = unsafe { &*functions };
    let Some(logger) = cb.logger else {
        return std::ptr::null_mut();
    };
    let env = cb.component_environment;
    let made = catch_unwind(AssertUnwindSafe(|| {
        instantiate(
            instance_name,
            fmu_type,
            fmu_guid,
            fmu_resource_location,
            logger,
            env,
            logging_on != 0,
        )
    }));
    let name = if instance_name.is_null() {
        c"(null)".to_owned()
    } else {
        // SAFETY: NUL-terminated.
        unsafe { CStr::from_ptr(instance_name) }.to_owned()
    };
    match made {
        Ok(Ok(inst)) => {
            inst.log(
                Status::Ok,
                &format!(
                    "instantiated ({} {})",
                    vars::MODEL_IDENTIFIER,
                    env!("CARGO_PKG_VERSION")
                ),
            );
            Box::into_raw(inst).cast()
        }
        Ok(Err(msg)) => {
            log_to(logger, env, &name, Status::Error, &msg.to_string());
            std::ptr::null_mut()
        }
        Err(e) => {
            log_to(
                logger,
                env,
                &name,
                Status::Fatal,
                &format!("fmi2Instantiate: internal error: {}", panic_text(&*e)),
            );
            std::ptr::null_mut()
        }
    }
}

/// # Safety
/// `c` is null or an instance not yet freed.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2FreeInstance(c: Fmi2Component) {
    if !c.is_null() {
        // SAFETY: made by Box::into_raw in fmi2Instantiate, freed once.
        let _ = catch_unwind(AssertUnwindSafe(|| {
            drop(unsafe { Box::from_raw(c.cast::<Instance>()) })
        }));
    }
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi2GetTypesPlatform() -> *const c_char {
    c"default".as_ptr()
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi2GetVersion() -> *const c_char {
    c"2.0".as_ptr()
}

/// # Safety
/// `categories` holds `n` NUL-terminated strings.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetDebugLogging(
    c: Fmi2Component,
    logging_on: Fmi2Boolean,
    n: usize,
    categories: *const Fmi2String,
) -> Fmi2Status {
    with_instance(c, |inst| {
        let cats = unsafe { slice(categories, n, "fmi2SetDebugLogging")? };
        let mut events = cats.is_empty();
        for &p in cats {
            if p.is_null() {
                return Err(null_refusal("fmi2SetDebugLogging: a category"));
            }
            let cat = unsafe { CStr::from_ptr(p) }.to_string_lossy();
            if !LOG_CATEGORIES.iter().any(|(n, _)| *n == cat) {
                let known: Vec<&str> = LOG_CATEGORIES.iter().map(|c| c.0).collect();
                return Err(Refusal {
                    status: Status::Error,
                    message: format!(
                        "fmi2SetDebugLogging: unknown category `{cat}`; valid: {}",
                        known.join(", ")
                    ),
                });
            }
            events |= cat == "logEvents";
        }
        inst.log_events = logging_on != 0 && events;
        Ok(())
    })
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi2SetupExperiment(
    c: Fmi2Component,
    _tolerance_defined: Fmi2Boolean,
    _tolerance: Fmi2Real,
    start_time: Fmi2Real,
    _stop_time_defined: Fmi2Boolean,
    _stop_time: Fmi2Real,
) -> Fmi2Status {
    with_instance(c, |inst| inst.core.setup_experiment(start_time))
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi2EnterInitializationMode(c: Fmi2Component) -> Fmi2Status {
    with_instance(c, |inst| inst.core.enter_initialization())
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi2ExitInitializationMode(c: Fmi2Component) -> Fmi2Status {
    with_instance(c, |inst| {
        inst.core.exit_initialization()?;
        inst.log(Status::Ok, "initialised: the observer is built");
        Ok(())
    })
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi2Terminate(c: Fmi2Component) -> Fmi2Status {
    with_instance(c, |inst| inst.core.terminate())
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi2Reset(c: Fmi2Component) -> Fmi2Status {
    with_instance(c, |inst| {
        inst.core.reset();
        Ok(())
    })
}

/// # Safety
/// `vr` and `value` hold `nvr` elements.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetReal(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    nvr: usize,
    value: *mut Fmi2Real,
) -> Fmi2Status {
    with_instance(c, |inst| {
        let vr = unsafe { slice(vr, nvr, "fmi2GetReal")? };
        let out = unsafe { slice_mut(value, nvr, "fmi2GetReal")? };
        inst.core.get_real(vr, out)
    })
}

/// # Safety
/// `vr` and `value` hold `nvr` elements.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetInteger(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    nvr: usize,
    value: *mut Fmi2Integer,
) -> Fmi2Status {
    with_instance(c, |inst| {
        let vr = unsafe { slice(vr, nvr, "fmi2GetInteger")? };
        let out = unsafe { slice_mut(value, nvr, "fmi2GetInteger")? };
        inst.core.get_integer(vr, out)
    })
}

/// # Safety
/// `vr` and `value` hold `nvr` elements.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetBoolean(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    nvr: usize,
    value: *mut Fmi2Boolean,
) -> Fmi2Status {
    with_instance(c, |inst| {
        let vr = unsafe { slice(vr, nvr, "fmi2GetBoolean")? };
        let out = unsafe { slice_mut(value, nvr, "fmi2GetBoolean")? };
        let mut b = vec![false; nvr];
        inst.core.get_boolean(vr, &mut b)?;
        for (o, x) in out.iter_mut().zip(b) {
            *o = c_int::from(x);
        }
        Ok(())
    })
}

/// # Safety
/// `vr` holds `nvr` elements.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetString(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    nvr: usize,
    _value: *mut Fmi2String,
) -> Fmi2Status {
    with_instance(c, |inst| {
        let vr = unsafe { slice(vr, nvr, "fmi2GetString")? };
        inst.core.strings("fmi2GetString", vr)
    })
}

/// # Safety
/// `vr` and `value` hold `nvr` elements.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetReal(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    nvr: usize,
    value: *const Fmi2Real,
) -> Fmi2Status {
    with_instance(c, |inst| {
        let vr = unsafe { slice(vr, nvr, "fmi2SetReal")? };
        let v = unsafe { slice(value, nvr, "fmi2SetReal")? };
        inst.core.set_real(vr, v)
    })
}

/// # Safety
/// `vr` and `value` hold `nvr` elements.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetInteger(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    nvr: usize,
    value: *const Fmi2Integer,
) -> Fmi2Status {
    with_instance(c, |inst| {
        let vr = unsafe { slice(vr, nvr, "fmi2SetInteger")? };
        let v = unsafe { slice(value, nvr, "fmi2SetInteger")? };
        inst.core.set_integer(vr, v)
    })
}

/// # Safety
/// `vr` and `value` hold `nvr` elements.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetBoolean(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    nvr: usize,
    value: *const Fmi2Boolean,
) -> Fmi2Status {
    with_instance(c, |inst| {
        let vr = unsafe { slice(vr, nvr, "fmi2SetBoolean")? };
        let v = unsafe { slice(value, nvr, "fmi2SetBoolean")? };
        let b: Vec<bool> = v.iter().map(|x| *x != 0).collect();
        inst.core.set_boolean(vr, &b)
    })
}

/// # Safety
/// `vr` holds `nvr` elements.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetString(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    nvr: usize,
    _value: *const Fmi2String,
) -> Fmi2Status {
    with_instance(c, |inst| {
        let vr = unsafe { slice(vr, nvr, "fmi2SetString")? };
        inst.core.strings("fmi2SetString", vr)
    })
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi2DoStep(
    c: Fmi2Component,
    current_communication_point: Fmi2Real,
    communication_step_size: Fmi2Real,
    _no_set_fmu_state_prior_to_current_point: Fmi2Boolean,
) -> Fmi2Status {
    with_instance(c, |inst| {
        inst.core.do_step(current_communication_point, communication_step_size)
    })
}

fn unsupported(c: Fmi2Component, what: &'static str) -> Fmi2Status {
    with_instance(c, |_| {
        Err(Refusal {
            status: Status::Error,
            message: format!("{what} is not supported by this FMU (see its modelDescription.xml capability flags)"),
        })
    })
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi2CancelStep(c: Fmi2Component) -> Fmi2Status {
    unsupported(c, "fmi2CancelStep (fmi2DoStep is synchronous, nothing is pending)")
}

/// # Safety
/// `value` is null or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetStatus(c: Fmi2Component, _s: Fmi2StatusKind, _value: *mut Fmi2Status) -> Fmi2Status {
    unsupported(c, "fmi2GetStatus (fmi2DoStep never returns fmi2Pending)")
}

/// # Safety
/// `value` is null or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetRealStatus(c: Fmi2Component, s: Fmi2StatusKind, value: *mut Fmi2Real) -> Fmi2Status {
    with_instance(c, |inst| {
        if s != FMI2_LAST_SUCCESSFUL_TIME {
            return Err(Refusal {
                status: Status::Error,
                message: format!("fmi2GetRealStatus: status kind {s} refused; only fmi2LastSuccessfulTime (2)"),
            });
        }
        let out = unsafe { slice_mut(value, 1, "fmi2GetRealStatus")? };
        out[0] = inst.core.time();
        Ok(())
    })
}

/// # Safety
/// `value` is null or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetIntegerStatus(
    c: Fmi2Component,
    _s: Fmi2StatusKind,
    _value: *mut Fmi2Integer,
) -> Fmi2Status {
    unsupported(c, "fmi2GetIntegerStatus (FMI 2.0 defines no Integer status)")
}

/// # Safety
/// `value` is null or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetBooleanStatus(
    c: Fmi2Component,
    s: Fmi2StatusKind,
    value: *mut Fmi2Boolean,
) -> Fmi2Status {
    with_instance(c, |inst| {
        if s != FMI2_TERMINATED {
            return Err(Refusal {
                status: Status::Error,
                message: format!("fmi2GetBooleanStatus: status kind {s} refused; only fmi2Terminated (3)"),
            });
        }
        let out = unsafe { slice_mut(value, 1, "fmi2GetBooleanStatus")? };
        // The FMU never asks to end the simulation; a diverged observer is an error instead.
        out[0] = c_int::from(inst.core.state() == State::Terminated);
        Ok(())
    })
}

/// # Safety
/// `value` is null or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetStringStatus(
    c: Fmi2Component,
    _s: Fmi2StatusKind,
    _value: *mut Fmi2String,
) -> Fmi2Status {
    unsupported(c, "fmi2GetStringStatus (fmi2DoStep never returns fmi2Pending)")
}

/// # Safety
/// Not dereferenced.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetFMUstate(c: Fmi2Component, _state: *mut Fmi2FmuState) -> Fmi2Status {
    unsupported(c, "fmi2GetFMUstate (canGetAndSetFMUstate = false)")
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi2SetFMUstate(c: Fmi2Component, _state: Fmi2FmuState) -> Fmi2Status {
    unsupported(c, "fmi2SetFMUstate (canGetAndSetFMUstate = false)")
}

/// # Safety
/// Not dereferenced.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2FreeFMUstate(c: Fmi2Component, _state: *mut Fmi2FmuState) -> Fmi2Status {
    unsupported(c, "fmi2FreeFMUstate (canGetAndSetFMUstate = false)")
}

/// # Safety
/// Not dereferenced.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SerializedFMUstateSize(
    c: Fmi2Component,
    _state: Fmi2FmuState,
    _size: *mut usize,
) -> Fmi2Status {
    unsupported(c, "fmi2SerializedFMUstateSize (canSerializeFMUstate = false)")
}

/// # Safety
/// Not dereferenced.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SerializeFMUstate(
    c: Fmi2Component,
    _state: Fmi2FmuState,
    _bytes: *mut Fmi2Byte,
    _size: usize,
) -> Fmi2Status {
    unsupported(c, "fmi2SerializeFMUstate (canSerializeFMUstate = false)")
}

/// # Safety
/// Not dereferenced.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2DeSerializeFMUstate(
    c: Fmi2Component,
    _bytes: *const Fmi2Byte,
    _size: usize,
    _state: *mut Fmi2FmuState,
) -> Fmi2Status {
    unsupported(c, "fmi2DeSerializeFMUstate (canSerializeFMUstate = false)")
}

/// # Safety
/// Not dereferenced.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetDirectionalDerivative(
    c: Fmi2Component,
    _unknown: *const Fmi2ValueReference,
    _n_unknown: usize,
    _known: *const Fmi2ValueReference,
    _n_known: usize,
    _dv_known: *const Fmi2Real,
    _dv_unknown: *mut Fmi2Real,
) -> Fmi2Status {
    unsupported(
        c,
        "fmi2GetDirectionalDerivative (providesDirectionalDerivative = false)",
    )
}

/// # Safety
/// Not dereferenced.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetRealInputDerivatives(
    c: Fmi2Component,
    _vr: *const Fmi2ValueReference,
    _nvr: usize,
    _order: *const Fmi2Integer,
    _value: *const Fmi2Real,
) -> Fmi2Status {
    unsupported(c, "fmi2SetRealInputDerivatives (canInterpolateInputs = false)")
}

/// # Safety
/// Not dereferenced.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetRealOutputDerivatives(
    c: Fmi2Component,
    _vr: *const Fmi2ValueReference,
    _nvr: usize,
    _order: *const Fmi2Integer,
    _value: *mut Fmi2Real,
) -> Fmi2Status {
    unsupported(c, "fmi2GetRealOutputDerivatives (maxOutputDerivativeOrder = 0)")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resource_uris_decode() {
        assert_eq!(
            resource_dir("file:///tmp/a%20b/resources").unwrap(),
            PathBuf::from("/tmp/a b/resources")
        );
        assert_eq!(resource_dir("file:/tmp/x").unwrap(), PathBuf::from("/tmp/x"));
        assert_eq!(resource_dir("file://localhost/tmp/x").unwrap(), PathBuf::from("/tmp/x"));
        assert!(
            resource_dir("http://host/x")
                .unwrap_err()
                .to_string()
                .contains("not a file: URI")
        );
        assert!(
            resource_dir("file:///tmp/%zz")
                .unwrap_err()
                .to_string()
                .contains("percent-encoding")
        );
    }
}
