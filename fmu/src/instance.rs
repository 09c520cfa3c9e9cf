//! One FMU instance in safe Rust: the FMI 2.0 co-simulation state machine around the observer.
//! Every refused call returns a [`Refusal`] (status and reason) and changes nothing; the C layer
//! (`ffi`) turns it into an `fmi2Status` and a logger message.

use crate::vars::{Causality, N_VARS, Setup, Type, Var, *};
use dp_config::load::Issues;
use dp_model::Vec3;
use dp_model::observer::Observer;
use dp_model::sensors::Measurement;

/// `fmi2Status`.
#[repr(i32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    Ok = 0,
    Warning = 1,
    Discard = 2,
    Error = 3,
    Fatal = 4,
    Pending = 5,
}

/// A refused or failed call: the status to return and the reason to log.
#[derive(Debug, Clone, PartialEq)]
pub struct Refusal {
    pub status: Status,
    pub message: String,
}

fn refuse<T>(message: impl Into<String>) -> Result<T, Refusal> {
    Err(Refusal {
        status: Status::Error,
        message: message.into(),
    })
}

/// The FMI 2.0 co-simulation states this FMU goes through.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum State {
    /// After `fmi2Instantiate` or `fmi2Reset`.
    Instantiated,
    /// Between `fmi2EnterInitializationMode` and `fmi2ExitInitializationMode`.
    Initialization,
    /// Ready for `fmi2DoStep` (FMI's slaveInitialized / stepComplete).
    StepComplete,
    /// After `fmi2Terminate`.
    Terminated,
    /// After a failed step (the observer diverged): only get, reset and free.
    Error,
}

impl State {
    fn call_it(self) -> &'static str {
        match self {
            State::Instantiated => "instantiated (before fmi2EnterInitializationMode)",
            State::Initialization => "initialization mode",
            State::StepComplete => "step mode (after fmi2ExitInitializationMode)",
            State::Terminated => "terminated",
            State::Error => "error (a step failed; only get, fmi2Reset and fmi2FreeInstance)",
        }
    }
}

/// Relative tolerance on the communication step size against `observer_step`. Masters compute
/// t_n = t_0 + n h, so h_n = t_(n+1) − t_n differs from h by rounding only (≲ 1e-15 h here).
pub const STEP_TOLERANCE: f64 = 1e-9;
/// Tolerance on the communication point against the FMU's time, in steps: a master summing
/// t += h drifts by rounding only, a skipped or repeated step is a whole step off.
pub const TIME_TOLERANCE: f64 = 1e-3;

pub struct Core {
    start: Vec<f64>,
    values: Vec<f64>,
    state: State,
    observer: Option<Observer>,
    t_start: f64,
    steps: u64,
    step: f64,
}

impl Core {
    /// An instance in the instantiated state with the packed start values.
    pub fn new(start: Vec<f64>) -> Self {
        assert_eq!(start.len(), N_VARS);
        Self {
            values: start.clone(),
            start,
            state: State::Instantiated,
            observer: None,
            t_start: 0.0,
            steps: 0,
            step: 0.0,
        }
    }

    pub fn state(&self) -> State {
        self.state
    }

    /// The FMU's time: the start time plus the steps taken (s).
    pub fn time(&self) -> f64 {
        self.t_start + self.steps as f64 * self.step
    }

    fn table(&self) -> &'static [Var] {
        table_for(&self.values)
    }

    fn var(&self, vr: u32, want: &str) -> Result<&'static Var, Refusal> {
        let Some(v) = self.table().get(vr as usize) else {
            return refuse(format!(
                "value reference {vr} does not exist (this FMU has 0..{})",
                N_VARS - 1
            ));
        };
        let ok = matches!(
            (want, v.ty),
            ("Real", Type::Real) | ("Integer", Type::Enumeration(_)) | ("Boolean", Type::Boolean)
        );
        if !ok {
            let is = match v.ty {
                Type::Real => "Real (fmi2GetReal/fmi2SetReal)",
                Type::Enumeration(_) => "Enumeration (fmi2GetInteger/fmi2SetInteger)",
                Type::Boolean => "Boolean (fmi2GetBoolean/fmi2SetBoolean)",
            };
            let a = if want.starts_with('I') { "an" } else { "a" };
            return refuse(format!(
                "value reference {vr} (`{}`) is not {a} {want} variable: it is {is}",
                v.name
            ));
        }
        Ok(v)
    }

    fn check_gettable(&self, what: &str) -> Result<(), Refusal> {
        if self.state == State::Instantiated {
            return refuse(format!(
                "{what} is not allowed while {}: call fmi2EnterInitializationMode first",
                self.state.call_it()
            ));
        }
        Ok(())
    }

    fn check_settable(&self, v: &Var, what: &str) -> Result<(), Refusal> {
        let why = match (v.causality, self.state) {
            (Causality::Output, _) => Some("it is an output".to_string()),
            (Causality::Constant, _) => Some(
                "it is a constant fixed when the FMU was packed (`dp fmu --gains FILE` with another scaling or k5_form)"
                    .to_string(),
            ),
            (_, State::Terminated | State::Error) => Some(format!("the instance is {}", self.state.call_it())),
            (Causality::Parameter, State::StepComplete) => Some(
                "it is a fixed parameter, settable only before fmi2ExitInitializationMode".to_string(),
            ),
            _ => None,
        };
        match why {
            Some(w) => refuse(format!(
                "{what}: cannot set `{}` (value reference {}): {w}",
                v.name, v.vr
            )),
            None => Ok(()),
        }
    }

    pub fn get_real(&self, vrs: &[u32], out: &mut [f64]) -> Result<(), Refusal> {
        self.check_gettable("fmi2GetReal")?;
        for (vr, o) in vrs.iter().zip(out.iter_mut()) {
            self.var(*vr, "Real")?;
            *o = self.values[*vr as usize];
        }
        Ok(())
    }

    pub fn get_integer(&self, vrs: &[u32], out: &mut [i32]) -> Result<(), Refusal> {
        self.check_gettable("fmi2GetInteger")?;
        for (vr, o) in vrs.iter().zip(out.iter_mut()) {
            self.var(*vr, "Integer")?;
            *o = self.values[*vr as usize] as i32;
        }
        Ok(())
    }

    pub fn get_boolean(&self, vrs: &[u32], out: &mut [bool]) -> Result<(), Refusal> {
        self.check_gettable("fmi2GetBoolean")?;
        for (vr, o) in vrs.iter().zip(out.iter_mut()) {
            self.var(*vr, "Boolean")?;
            *o = self.values[*vr as usize] != 0.0;
        }
        Ok(())
    }

    /// Sets Reals: all or none (a refused entry leaves every value as it was).
    pub fn set_real(&mut self, vrs: &[u32], vals: &[f64]) -> Result<(), Refusal> {
        for (vr, x) in vrs.iter().zip(vals) {
            let v = self.var(*vr, "Real")?;
            self.check_settable(v, "fmi2SetReal")?;
            if !x.is_finite() {
                return refuse(format!(
                    "fmi2SetReal: `{}` (value reference {vr}) = {x} refused: not a finite number; the previous value {} is kept",
                    v.name, self.values[*vr as usize]
                ));
            }
        }
        for (vr, x) in vrs.iter().zip(vals) {
            self.values[*vr as usize] = *x;
        }
        Ok(())
    }

    pub fn set_integer(&mut self, vrs: &[u32], vals: &[i32]) -> Result<(), Refusal> {
        for (vr, x) in vrs.iter().zip(vals) {
            let v = self.var(*vr, "Integer")?;
            self.check_settable(v, "fmi2SetInteger")?;
            if let Type::Enumeration(e) = v.ty
                && e.item(*x).is_none()
            {
                let items: Vec<String> = e.items.iter().map(|i| format!("{} = {}", i.1, i.0)).collect();
                return refuse(format!(
                    "fmi2SetInteger: `{}` (value reference {vr}) = {x} is not an item of {}; valid: {}",
                    v.name,
                    e.name,
                    items.join(", ")
                ));
            }
        }
        for (vr, x) in vrs.iter().zip(vals) {
            self.values[*vr as usize] = f64::from(*x);
        }
        Ok(())
    }

    pub fn set_boolean(&mut self, vrs: &[u32], vals: &[bool]) -> Result<(), Refusal> {
        for vr in vrs {
            let v = self.var(*vr, "Boolean")?;
            self.check_settable(v, "fmi2SetBoolean")?;
        }
        for (vr, x) in vrs.iter().zip(vals) {
            self.values[*vr as usize] = f64::from(u8::from(*x));
        }
        Ok(())
    }

    /// This FMU has no String variables: any value reference is refused.
    pub fn strings(&self, what: &str, vrs: &[u32]) -> Result<(), Refusal> {
        match vrs.first() {
            None => Ok(()),
            Some(vr) => match self.table().get(*vr as usize) {
                Some(v) => refuse(format!(
                    "{what}: `{}` (value reference {vr}) is not a String variable",
                    v.name
                )),
                None => refuse(format!(
                    "{what}: value reference {vr} does not exist (this FMU has no String variables)"
                )),
            },
        }
    }

    pub fn setup_experiment(&mut self, start: f64) -> Result<(), Refusal> {
        if self.state != State::Instantiated {
            return refuse(format!(
                "fmi2SetupExperiment is allowed only before fmi2EnterInitializationMode (the instance is {})",
                self.state.call_it()
            ));
        }
        if !start.is_finite() {
            return refuse(format!("fmi2SetupExperiment: start time {start} is not finite"));
        }
        self.t_start = start;
        Ok(())
    }

    pub fn enter_initialization(&mut self) -> Result<(), Refusal> {
        if self.state != State::Instantiated {
            return refuse(format!(
                "fmi2EnterInitializationMode: the instance is {}, not instantiated",
                self.state.call_it()
            ));
        }
        self.state = State::Initialization;
        Ok(())
    }

    /// Checks the parameters as the gain-file and vessel-file loaders do, then builds the
    /// observer exactly as `dp observe` does.
    pub fn exit_initialization(&mut self) -> Result<(), Refusal> {
        if self.state != State::Initialization {
            return refuse(format!(
                "fmi2ExitInitializationMode: the instance is {}, not in initialization mode",
                self.state.call_it()
            ));
        }
        let s = Setup::from_values(&self.values);
        let mut is = Issues::default();
        s.gains.validate_values(&mut is);
        let rows = |m: &dp_model::Mat3| [0, 1, 2].map(|i| [m[(i, 0)], m[(i, 1)], m[(i, 2)]]);
        dp_config::vessel::check_model_matrix(&mut is, "model.M", &rows(&s.m), true);
        dp_config::vessel::check_model_matrix(&mut is, "model.D", &rows(&s.d), false);
        is.positive("observer_step", s.step, "a step > 0 s");
        if s.crane_enabled {
            is.positive("crane.l0", s.crane.l0, "a wire length > 0 m");
        }
        if !is.is_empty() {
            let list: Vec<String> = is
                .list
                .iter()
                .map(|i| format!("{}: {}", fmi_name(&i.key), i.message))
                .collect();
            return refuse(format!(
                "fmi2ExitInitializationMode: bad parameters: {}",
                list.join("; ")
            ));
        }
        let mut obs = Observer::new(&s.gains, s.m, s.d, s.eta_ref, s.crane_enabled.then_some(s.crane))
            .or_else(|e| refuse(format!("fmi2ExitInitializationMode: {e}")))?
            .with_wind_model(s.wind.clone());
        obs.set_bias(s.bias0);
        self.observer = Some(obs);
        self.step = s.step;
        self.steps = 0;
        self.values[V_BIAS..V_BIAS + 3].copy_from_slice(s.bias0.as_slice());
        self.state = State::StepComplete;
        Ok(())
    }

    /// One communication step: exactly one observer step of `observer_step` with the inputs
    /// as set. `h` must equal `observer_step` and `t` the FMU's time.
    pub fn do_step(&mut self, t: f64, h: f64) -> Result<(), Refusal> {
        if self.state != State::StepComplete {
            return refuse(format!("fmi2DoStep: the instance is {}", self.state.call_it()));
        }
        let dt = self.step;
        if !(h.is_finite() && (h - dt).abs() <= STEP_TOLERANCE * dt) {
            return refuse(format!(
                "fmi2DoStep: communication step size {h} s refused: this FMU steps only with its fixed observer step {dt} s (parameter `observer_step`; canHandleVariableCommunicationStepSize = false)"
            ));
        }
        let now = self.time();
        if !(t.is_finite() && (t - now).abs() <= TIME_TOLERANCE * dt) {
            return refuse(format!(
                "fmi2DoStep: communication point {t} s refused: the FMU is at {now} s (it cannot go back or skip: canGetAndSetFMUstate = false)"
            ));
        }
        let v = &self.values;
        let y = Measurement {
            north: v[V_MEAS],
            east: v[V_MEAS + 1],
            heading: v[V_MEAS + 2],
            roll: v[V_MEAS + 3],
            pitch: v[V_MEAS + 4],
            tension: v[V_MEAS + 5],
            wind_speed: v[V_WIND],
            wind_from: v[V_WIND + 1],
        };
        let tau = Vec3::new(v[V_TAU], v[V_TAU + 1], v[V_TAU + 2]);
        let obs = self.observer.as_mut().expect("built in fmi2ExitInitializationMode");
        match obs.step(&y, &tau, dt) {
            Ok(e) => {
                let v = &mut self.values;
                v[V_ETA..V_ETA + 3].copy_from_slice(e.eta.as_slice());
                v[V_NU..V_NU + 3].copy_from_slice(e.nu.as_slice());
                v[V_BIAS..V_BIAS + 3].copy_from_slice(e.bias.as_slice());
                v[V_CRANE..V_CRANE + 3].copy_from_slice(e.crane.as_slice());
                v[V_K0] = e.k0;
                self.steps += 1;
                Ok(())
            }
            Err(d) => {
                self.state = State::Error;
                refuse(format!(
                    "fmi2DoStep at t = {t} s: the observer diverged: {d}; the outputs keep the last good estimate (t = {now} s); fmi2Reset to start again"
                ))
            }
        }
    }

    pub fn terminate(&mut self) -> Result<(), Refusal> {
        if self.state != State::StepComplete {
            return refuse(format!(
                "fmi2Terminate: the instance is {}, not in step mode",
                self.state.call_it()
            ));
        }
        self.state = State::Terminated;
        Ok(())
    }

    /// Puts the instance in the error state (after an internal failure).
    pub fn fail(&mut self) {
        self.state = State::Error;
    }

    /// Back to the instantiated state with the packed start values.
    pub fn reset(&mut self) {
        *self = Core::new(self.start.clone());
    }
}

/// The FMI name for a gain-file or vessel-file key in a validation message.
fn fmi_name(key: &str) -> String {
    let map = [
        ("wave_filter.omega_o_rad_s", "gains.omega_o"),
        ("wave_filter.lambda", "gains.lambda"),
        ("injection.k1", "gains.K1"),
        ("injection.k2", "gains.K2"),
        ("bias.time_constants_s", "gains.T_b"),
        ("bias.k3", "gains.K3"),
        ("bias.k4", "gains.K4"),
        ("crane.k5", "gains.K5"),
        ("crane.q", "gains.q"),
        ("crane.attitude_lowpass_s", "gains.attitude_lowpass"),
        ("model.M", "model.M"),
        ("model.D", "model.D"),
    ];
    for (from, to) in map {
        if let Some(rest) = key.strip_prefix(from) {
            // `[i][j]` (0-based, the file's) → `[i+1,j+1]` (the FMU's names).
            let idx: Option<Vec<usize>> = rest
                .split(['[', ']'])
                .filter(|p| !p.is_empty())
                .map(|p| p.parse::<usize>().ok().map(|i| i + 1))
                .collect();
            return match idx {
                Some(i) if !i.is_empty() => {
                    let i: Vec<String> = i.iter().map(usize::to_string).collect();
                    format!("`{to}[{}]`", i.join(","))
                }
                _ => format!("`{to}`{rest}"),
            };
        }
    }
    format!("`{key}`")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ready() -> Core {
        let mut c = Core::new(crate::test_setup().to_values());
        c.setup_experiment(0.0).unwrap();
        c.enter_initialization().unwrap();
        c.exit_initialization().unwrap();
        c
    }

    #[test]
    fn a_bad_parameter_is_refused_at_exit_with_its_name() {
        let mut c = Core::new(crate::test_setup().to_values());
        c.enter_initialization().unwrap();
        c.set_real(&[V_TB as u32], &[-5.0]).unwrap();
        let e = c.exit_initialization().unwrap_err();
        assert!(e.message.contains("`gains.T_b[1]`: -5 must be > 0"), "{}", e.message);
        assert_eq!(c.state(), State::Initialization);
        c.set_real(&[V_TB as u32], &[1000.0]).unwrap();
        c.exit_initialization().unwrap();
        assert_eq!(c.state(), State::StepComplete);
    }

    #[test]
    fn an_unsymmetric_mass_is_refused() {
        let mut c = Core::new(crate::test_setup().to_values());
        c.enter_initialization().unwrap();
        c.set_real(&[(V_M + 1) as u32], &[1.0e6]).unwrap();
        let e = c.exit_initialization().unwrap_err();
        assert!(
            e.message.contains("`model.M`") && e.message.contains("not symmetric"),
            "{}",
            e.message
        );
    }

    #[test]
    fn a_refused_set_changes_nothing() {
        let mut c = ready();
        let vrs = [V_MEAS as u32, V_MEAS as u32 + 1];
        c.set_real(&vrs, &[3.0, 4.0]).unwrap();
        assert!(c.set_real(&vrs, &[5.0, f64::NAN]).is_err());
        let mut out = [0.0; 2];
        c.get_real(&vrs, &mut out).unwrap();
        assert_eq!(out, [3.0, 4.0]);
    }

    #[test]
    fn time_advances_by_the_fixed_step() {
        let mut c = ready();
        for n in 0..10 {
            c.do_step(n as f64 * 0.1, 0.1).unwrap();
        }
        assert_eq!(c.time(), 10.0 * 0.1);
        let e = c.do_step(0.5, 0.1).unwrap_err();
        assert!(e.message.contains("the FMU is at 1 s"), "{}", e.message);
    }
}
