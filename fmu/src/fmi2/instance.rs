//! One FMU instance: its state transitions (which calls are allowed when is checked against
//! [`super::states::TABLE`]), value get/set through the variable table, stepping, FMU states
//! and logging. Safe Rust apart from calling the importer's logger; the `extern "C"` entry
//! points in [`super::api`] convert pointers and check the state before calling in.

use super::snapshot::Snapshot;
use super::states::{Fmi2Function, Interface, Phase};
use super::types::*;
use qzs_model::initial::Computed;
use qzs_model::integrator::IntegrationError;
use qzs_model::variables::{
    self, Causality, Kind, Local, ParamError, Values, Var, Variability, Variable, LOG_CATEGORIES,
};
use qzs_model::{Inputs, Simulation, MAX_ROAD_PHASE, MAX_STATE};
use std::ffi::CString;
use std::fmt;
use Fmi2Function as F;
use Phase::*;

/// Outcome of an instance call, mapped to `fmi2Status` by the API layer.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Status {
    /// `fmi2OK`.
    Ok,
    /// `fmi2Warning`.
    Warning,
    /// `fmi2Discard`: the call could not be done now; the instance stays usable.
    Discard,
    /// `fmi2Error`.
    Error,
}

impl Status {
    /// The C status code.
    pub fn code(self) -> fmi2Status {
        match self {
            Status::Ok => FMI2_OK,
            Status::Warning => FMI2_WARNING,
            Status::Discard => FMI2_DISCARD,
            Status::Error => FMI2_ERROR,
        }
    }
}

/// Categories on at instantiation (whatever `loggingOn` says): status messages yes, the call
/// trace no (`fmi2SetDebugLogging` switches it on, by name or with every category).
const DEFAULT_CATEGORIES: [bool; 4] = [true, true, true, false];

const CAT_WARNING: usize = 0;
const CAT_ERROR: usize = 1;
const CAT_FATAL: usize = 2;
const CAT_CALLS: usize = 3;

/// Sends messages to the importer's logger, filtered by category.
pub struct Logger {
    callback: fmi2CallbackLogger,
    environment: fmi2ComponentEnvironment,
    instance_name: CString,
    enabled: [bool; LOG_CATEGORIES.len()],
}

impl Logger {
    /// A logger for `instance_name`: warnings, errors and fatal messages are on whatever
    /// `loggingOn` says; the call trace (`logCalls`) is off until it is switched on by name, so
    /// an importer that instantiates with `loggingOn = true` pays nothing for it.
    pub fn new(
        callback: fmi2CallbackLogger,
        environment: fmi2ComponentEnvironment,
        instance_name: &str,
    ) -> Self {
        let instance_name = CString::new(instance_name.replace('\0', "")).unwrap_or_default();
        Logger {
            callback,
            environment,
            instance_name,
            enabled: DEFAULT_CATEGORIES,
        }
    }

    fn log(&self, category: usize, status: fmi2Status, message: &str) {
        if !self.enabled[category] {
            return;
        }
        let Some(cb) = self.callback else { return };
        let cat = CString::new(LOG_CATEGORIES[category].0).unwrap_or_default();
        // The message is the format string itself with every '%' doubled, as the Reference
        // FMUs pass it: an importer that formats it (printf) and one that shows it as it is
        // (fmpy's ctypes logger cannot read variadic arguments) both get the text.
        let msg = CString::new(message.replace('\0', " ").replace('%', "%%")).unwrap_or_default();
        // SAFETY: the importer gave us this callback for this purpose; every string is a valid
        // NUL-terminated buffer that outlives the call, and the format has no conversion
        // (every '%' is doubled), so no variadic argument is read.
        unsafe {
            cb(
                self.environment,
                self.instance_name.as_ptr(),
                status,
                cat.as_ptr(),
                msg.as_ptr(),
            )
        };
    }
}

/// One instance of the FMU.
pub struct Instance {
    /// Logger.
    pub logger: Logger,
    /// Current FMI state.
    pub phase: Phase,
    /// Stored parameter and input values.
    pub values: Values,
    /// Start time from `fmi2SetupExperiment` [s].
    pub start_time: f64,
    /// Stop time from `fmi2SetupExperiment`, if defined [s].
    pub stop_time: Option<f64>,
    /// The running simulation (from `fmi2ExitInitializationMode` on).
    pub sim: Option<Simulation>,
    /// First derivatives of `road.z_in` [m/s] and `actuator.f_ext` [N/s] set before the
    /// simulation runs; from `fmi2ExitInitializationMode` on they live in the simulation's inputs.
    pub input_rates: [f64; 2],
    /// FMU states handed out and not yet freed (addresses of boxed [`Snapshot`]s).
    pub live_states: Vec<usize>,
    /// `road.z_in` at the start of the last completed step and that time, for estimating its
    /// rate (`road.z_in_rate = 1`).
    pub z_history: Option<(f64, f64)>,
    /// Whether the importer gave the derivative of `road.z_in` for the coming step.
    pub z_rate_set: bool,
    /// The interface the instance was created for.
    pub interface: Interface,
}

impl Instance {
    /// A freshly instantiated FMU for `interface`.
    pub fn new(logger: Logger, interface: Interface) -> Self {
        Instance {
            interface,
            logger,
            phase: Instantiated,
            values: Values::default(),
            start_time: 0.0,
            stop_time: None,
            sim: None,
            input_rates: [0.0; 2],
            live_states: Vec::new(),
            z_history: None,
            z_rate_set: false,
        }
    }

    /// Logs an error of `func` ("`fmi2Xxx: message`") and returns `Status::Error`.
    pub fn fail(&self, func: Fmi2Function, message: impl fmt::Display) -> Status {
        self.logger
            .log(CAT_ERROR, FMI2_ERROR, &format!("{func}: {message}"));
        Status::Error
    }

    /// Logs why `func` cannot do what was asked now, and returns `Status::Discard`: the instance
    /// stays usable.
    pub fn discard(&self, func: Fmi2Function, message: impl fmt::Display) -> Status {
        self.logger
            .log(CAT_WARNING, FMI2_DISCARD, &format!("{func}: {message}"));
        Status::Discard
    }

    /// Logs a warning and returns `Status::Warning`.
    pub fn warning(&self, message: impl AsRef<str>) -> Status {
        self.logger.log(CAT_WARNING, FMI2_WARNING, message.as_ref());
        Status::Warning
    }

    /// Logs an internal error (a caught panic) and puts the instance in the error state.
    pub fn internal_error(&mut self, message: &str) {
        self.logger
            .log(CAT_FATAL, FMI2_ERROR, &format!("internal error: {message}"));
        self.phase = Error;
    }

    /// Logs the call trace line of `func` (category `logCalls`).
    pub fn trace(&self, func: Fmi2Function) {
        self.logger.log(CAT_CALLS, FMI2_OK, func.name());
    }

    /// `Ok` if `func` may be called in the current phase (see [`super::states::TABLE`]), else
    /// an error naming the call, the phase and the allowed phases.
    pub fn require(&self, func: Fmi2Function) -> Result<(), Status> {
        let allowed = func.allowed();
        if let Some(only) = func.interface().filter(|&i| i != self.interface) {
            return Err(self.fail(
                func,
                format_args!(
                    "is a {} function; this instance was instantiated for {}",
                    only.name(),
                    self.interface.name()
                ),
            ));
        }
        if allowed.contains(self.phase) {
            return Ok(());
        }
        // The allowed states of this instance's interface.
        let mine: Vec<Phase> = allowed
            .iter()
            .filter(|p| p.interface().is_none_or(|i| i == self.interface))
            .collect();
        Err(self.fail(
            func,
            format_args!("not allowed in state {:?} (allowed: {mine:?})", self.phase),
        ))
    }

    /// Current time [s].
    pub fn time(&self) -> f64 {
        self.sim.as_ref().map_or(self.start_time, |s| s.time)
    }

    /// `fmi2SetDebugLogging`.
    pub fn set_debug_logging(&mut self, on: bool, categories: &[String]) -> Status {
        if categories.is_empty() {
            // Without names, `on` applies to every category (FMI 2.0.5 §2.1.5), the call trace
            // included; names switch only those.
            self.logger.enabled = [on; LOG_CATEGORIES.len()];
            return Status::Ok;
        }
        let mut idx = Vec::new();
        for c in categories {
            match LOG_CATEGORIES.iter().position(|(n, _)| n == c) {
                Some(i) => idx.push(i),
                None => {
                    let known: Vec<_> = LOG_CATEGORIES.iter().map(|(n, _)| *n).collect();
                    return self.fail(
                        F::SetDebugLogging,
                        format_args!("unknown log category \"{c}\" (known: {})", known.join(", ")),
                    );
                }
            }
        }
        for i in idx {
            self.logger.enabled[i] = on;
        }
        Status::Ok
    }

    /// `fmi2SetupExperiment`.
    pub fn setup_experiment(
        &mut self,
        tolerance: Option<f64>,
        start: f64,
        stop: Option<f64>,
    ) -> Status {
        let func = F::SetupExperiment;
        if !start.is_finite() {
            return self.fail(func, format_args!("startTime = {start} is not finite"));
        }
        if let Some(stop) = stop {
            if !(stop.is_finite() && stop >= start) {
                return self.fail(
                    func,
                    format_args!("stopTime = {stop} must be finite and ≥ startTime = {start}"),
                );
            }
        }
        let mut status = Status::Ok;
        // In Model Exchange the importer's solver integrates: its tolerance is its own.
        let tolerance = tolerance.filter(|_| self.interface == Interface::CoSimulation);
        if let Some(tol) = tolerance {
            // The importer's tolerance becomes the integrator's relative tolerance, unless the
            // user has set solver.rtol (to a value other than its default): that one wins, in
            // either order of the calls.
            let var = &variables::VARIABLES[Var::SolverRtol as usize];
            if let Err(e) = var.check_real(tol) {
                return self.fail(func, format_args!("tolerance: {e}"));
            }
            let current = self.values.r(Var::SolverRtol);
            if Some(current) == var.start_real() {
                self.values.real[Var::SolverRtol as usize] = tol;
            } else if current != tol {
                status = self.warning(format!("{func}: the importer's tolerance {tol} is not used: solver.rtol = {current} was set and takes precedence"));
            }
        }
        self.start_time = start;
        self.stop_time = stop;
        status
    }

    /// `fmi2EnterInitializationMode`.
    pub fn enter_initialization_mode(&mut self) -> Status {
        self.phase = InitializationMode;
        Status::Ok
    }

    /// A simulation at the start time built from the stored values, and the warnings about
    /// its parameters.
    pub(super) fn build_simulation(&self) -> Result<(Simulation, Vec<String>), ParamError> {
        let sim = qzs_model::initial::simulation(&self.values, self.start_time)?;
        let warnings = sim.params.warnings().into_iter().map(|w| w.0).collect();
        Ok((sim, warnings))
    }

    /// `fmi2ExitInitializationMode`: validates the parameters and starts the simulation.
    pub fn exit_initialization_mode(&mut self) -> Status {
        match self.build_simulation() {
            Err(e) => self.fail(
                F::ExitInitializationMode,
                format_args!("invalid parameters: {e}"),
            ),
            Ok((sim, _)) if self.start_time.abs() > sim.params.road.accurate_until() => {
                let limit = sim.params.road.accurate_until();
                self.fail(
                    F::ExitInitializationMode,
                    road_time_message(self.start_time, limit),
                )
            }
            Ok((mut sim, warnings)) => {
                // Input derivatives set before the start carry over.
                [sim.inputs.z_in_rate, sim.inputs.f_ext_rate] =
                    std::mem::take(&mut self.input_rates);
                self.sim = Some(sim);
                self.phase = match self.interface {
                    Interface::CoSimulation => StepComplete,
                    Interface::ModelExchange => EventMode,
                };
                let mut status = Status::Ok;
                for w in warnings {
                    status = self.warning(w);
                }
                status
            }
        }
    }

    /// `fmi2Terminate`.
    pub fn terminate(&mut self) -> Status {
        self.phase = Terminated;
        Status::Ok
    }

    /// `fmi2Reset`: back to the instantiated state with start values; FMU states stay valid.
    pub fn reset(&mut self) -> Status {
        self.phase = Instantiated;
        self.values = Values::default();
        self.start_time = 0.0;
        self.stop_time = None;
        self.sim = None;
        self.input_rates = [0.0; 2];
        self.z_history = None;
        self.z_rate_set = false;
        Status::Ok
    }

    /// The variable with value reference `vr`; an error of `func` if there is none.
    pub(super) fn lookup(&self, func: Fmi2Function, vr: u32) -> Result<&'static Variable, Status> {
        variables::lookup(vr)
            .ok_or_else(|| self.fail(func, format_args!("unknown value reference {vr}")))
    }

    /// The running simulation or, during initialisation, one built from the current values and
    /// kept in `pending` for the rest of the call; an error of `func` (its message starting with
    /// `what`) if the values are invalid.
    pub(super) fn running<'a>(
        &'a self,
        func: Fmi2Function,
        what: &str,
        pending: &'a mut Option<Simulation>,
    ) -> Result<&'a Simulation, Status> {
        match (&self.sim, pending) {
            (Some(s), _) => Ok(s),
            (None, Some(s)) => Ok(&*s),
            (None, slot) => match self.build_simulation() {
                Ok((s, _)) => Ok(&*slot.insert(s)),
                Err(e) => Err(self.fail(func, format_args!("{what}invalid parameters: {e}"))),
            },
        }
    }

    /// The value of output or local variable `var`, from the running simulation or, during
    /// initialisation, from one built from the current values (kept in `pending` for the rest
    /// of the call); `computed` keeps the model's evaluation for the call's other variables.
    fn computed(
        &self,
        var: &Variable,
        pending: &mut Option<Simulation>,
        computed: &mut Computed,
    ) -> Result<f64, Status> {
        let sim = match &self.sim {
            Some(s) => s,
            None => {
                let what = format!("cannot compute {}: ", var.name);
                self.running(F::GetReal, &what, pending)?
            }
        };
        Ok(computed.value(sim, &self.values, var).unwrap_or(f64::NAN))
    }

    /// The `fmi2Discard` of `func` for a value `v` of `name` that is not finite: never such a
    /// value with fmi2OK (the parameters, state, inputs or seeds are beyond what the model
    /// represents; in Model Exchange the state is the importer's).
    pub(super) fn not_finite(&self, func: Fmi2Function, name: &str, v: f64) -> Status {
        self.discard(
            func,
            format_args!(
                "{name} = {v} at t = {} s is not finite: the parameters, the state, the inputs or the seeds are beyond what the model represents",
                self.time()
            ),
        )
    }

    /// `fmi2GetReal`.
    pub fn get_real(&self, vrs: &[u32], out: &mut [f64]) -> Status {
        let func = F::GetReal;
        let mut pending: Option<Simulation> = None;
        let mut computed = Computed::default();
        for (k, &vr) in vrs.iter().enumerate() {
            let var = match self.lookup(func, vr) {
                Ok(v) => v,
                Err(s) => return s,
            };
            if !matches!(var.kind, Kind::Real { .. }) {
                return self.fail(
                    func,
                    format_args!("{} (value reference {vr}) is not a Real", var.name),
                );
            }
            out[k] = match var.causality {
                Causality::Parameter | Causality::Input => self.values.real[vr as usize],
                Causality::CalculatedParameter => {
                    self.values.calculated(var.id).unwrap_or(f64::NAN)
                }
                Causality::Independent => self.time(),
                Causality::Output | Causality::Local(_) => {
                    match self.computed(var, &mut pending, &mut computed) {
                        Ok(v) => v,
                        Err(s) => return s,
                    }
                }
            };
            if !out[k].is_finite() {
                return self.not_finite(func, var.name, out[k]);
            }
        }
        Status::Ok
    }

    /// `fmi2GetInteger`.
    pub fn get_integer(&self, vrs: &[u32], out: &mut [i32]) -> Status {
        let func = F::GetInteger;
        for (k, &vr) in vrs.iter().enumerate() {
            let var = match self.lookup(func, vr) {
                Ok(v) => v,
                Err(s) => return s,
            };
            if !matches!(var.kind, Kind::Integer { .. }) {
                return self.fail(
                    func,
                    format_args!("{} (value reference {vr}) is not an Integer", var.name),
                );
            }
            out[k] = self.values.int[vr as usize];
        }
        Status::Ok
    }

    /// Whether `var` may be set now; the error says why not.
    fn settable(&self, var: &Variable) -> Result<(), NotSettable> {
        let ok = match (var.causality, var.variability) {
            (Causality::Parameter, Variability::Tunable) => matches!(
                self.phase,
                Instantiated | InitializationMode | StepComplete | EventMode
            ),
            (Causality::Input, _) => matches!(
                self.phase,
                Instantiated | InitializationMode | StepComplete | EventMode | ContinuousTimeMode
            ),
            (Causality::Parameter, _) => matches!(self.phase, Instantiated | InitializationMode),
            (c, _) => {
                let what = match c {
                    Causality::Output => "an output",
                    Causality::CalculatedParameter => "a calculated parameter",
                    Causality::Local(Local::State(_)) => {
                        "a continuous state (set it with fmi2SetContinuousStates)"
                    }
                    Causality::Local(Local::Derivative(_)) => "a state derivative",
                    _ => "the independent variable",
                };
                return Err(NotSettable::Never {
                    name: var.name,
                    what,
                });
            }
        };
        if ok {
            Ok(())
        } else {
            Err(NotSettable::NotNow {
                name: var.name,
                variability: var.variability.as_str(),
                causality: var.causality.as_str(),
                phase: self.phase,
            })
        }
    }

    /// Checks a set call before anything is applied: value references, type (`check`
    /// returns `None` for a variable of another type), settability and range.
    fn validate_set<T: Copy>(
        &self,
        func: Fmi2Function,
        vrs: &[u32],
        vals: &[T],
        type_name: &str,
        check: impl Fn(&Variable, T) -> Option<Result<(), ParamError>>,
    ) -> Result<(), Status> {
        for (&vr, &v) in vrs.iter().zip(vals) {
            let var = self.lookup(func, vr)?;
            let Some(range) = check(var, v) else {
                return Err(self.fail(
                    func,
                    format_args!("{} (value reference {vr}) is not {type_name}", var.name),
                ));
            };
            if let Err(e) = self.settable(var) {
                return Err(self.fail(func, e));
            }
            if let Err(e) = range {
                return Err(self.fail(func, e));
            }
        }
        Ok(())
    }

    /// `fmi2SetReal`: all values are checked before any is applied.
    pub fn set_real(&mut self, vrs: &[u32], vals: &[f64]) -> Status {
        if let Err(s) = self.validate_set(F::SetReal, vrs, vals, "a Real", |var, v| {
            matches!(var.kind, Kind::Real { .. }).then(|| var.check_real(v))
        }) {
            return s;
        }
        let now = self.time();
        for (&vr, &v) in vrs.iter().zip(vals) {
            self.values.real[vr as usize] = v;
            if let Some(sim) = &mut self.sim {
                let inputs = &mut sim.inputs;
                match variables::VARIABLES[vr as usize].id {
                    Var::Alpha => sim.params.feedback.alpha = v,
                    Var::Delta => sim.params.feedback.delta = v,
                    Var::RoadZIn => {
                        inputs.z_in = v;
                        inputs.t_ref = now;
                    }
                    Var::ActuatorFExt => {
                        inputs.f_ext = v;
                        inputs.t_ref = now;
                    }
                    _ => {}
                }
            }
        }
        Status::Ok
    }

    /// `fmi2SetInteger`: all values are checked before any is applied.
    pub fn set_integer(&mut self, vrs: &[u32], vals: &[i32]) -> Status {
        if let Err(s) = self.validate_set(F::SetInteger, vrs, vals, "an Integer", |var, v| {
            matches!(var.kind, Kind::Integer { .. }).then(|| var.check_integer(v))
        }) {
            return s;
        }
        for (&vr, &v) in vrs.iter().zip(vals) {
            self.values.int[vr as usize] = v;
        }
        Status::Ok
    }

    /// `fmi2GetBoolean`, `fmi2SetBoolean`, `fmi2GetString`, `fmi2SetString`: the model has no
    /// such variables, so any value reference is unknown.
    pub fn no_variables_of_type(&self, func: Fmi2Function, vrs: &[u32]) -> Status {
        match vrs.first() {
            None => Status::Ok,
            Some(&vr) => self.fail(
                func,
                format_args!(
                    "unknown value reference {vr} (the model has no variables of this type)"
                ),
            ),
        }
    }

    /// `fmi2SetRealInputDerivatives`: first derivatives of inputs, applied over the next step.
    pub fn set_input_derivatives(&mut self, vrs: &[u32], orders: &[i32], vals: &[f64]) -> Status {
        let func = F::SetRealInputDerivatives;
        for ((&vr, &order), &v) in vrs.iter().zip(orders).zip(vals) {
            let var = match self.lookup(func, vr) {
                Ok(v) => v,
                Err(s) => return s,
            };
            let name = var.name;
            if var.causality != Causality::Input {
                return self.fail(func, format_args!("{name} is not an input"));
            }
            if order != 1 {
                return self.fail(
                    func,
                    format_args!(
                        "derivative order {order} of {name} is not supported (only order 1)"
                    ),
                );
            }
            if !v.is_finite() {
                return self.fail(
                    func,
                    format_args!("derivative of {name} = {v} is not finite"),
                );
            }
            // The input's own range, per second.
            if let Kind::Real { max, unit, .. } = var.kind {
                if v.abs() > max {
                    let unit = unit.unwrap_or("");
                    return self.fail(
                        func,
                        format_args!("derivative of {name} = {v:e} {unit}/s is out of range: it must be within ±{max:e} {unit}/s"),
                    );
                }
            }
        }
        for (&vr, &v) in vrs.iter().zip(vals) {
            let z_in = variables::VARIABLES[vr as usize].id == Var::RoadZIn;
            self.z_rate_set |= z_in;
            let slot = match &mut self.sim {
                Some(sim) if z_in => &mut sim.inputs.z_in_rate,
                Some(sim) => &mut sim.inputs.f_ext_rate,
                None => &mut self.input_rates[usize::from(!z_in)],
            };
            *slot = v;
        }
        Status::Ok
    }

    /// `fmi2DoStep`: integrates from `t` to `t + h` with error control.
    pub fn do_step(&mut self, t: f64, h: f64) -> Status {
        let func = F::DoStep;
        let t_end = match self.step_end(t, h) {
            Ok(t_end) => t_end,
            Err(s) => return s,
        };
        let sim = self
            .sim
            .as_mut()
            .expect("a simulation exists in StepComplete");
        sim.time = t;
        let z_now = sim.inputs.z_in + sim.inputs.z_in_rate * (t - sim.inputs.t_ref);
        let estimate = !self.z_rate_set && self.values.i(Var::RoadZInRate) == 1;
        if let Some((t0, z0)) = self.z_history.filter(|&(t0, _)| estimate && t > t0) {
            // No derivative given for road.z_in this step: from the last two values.
            sim.inputs.z_in = z_now;
            sim.inputs.t_ref = t;
            sim.inputs.z_in_rate = (z_now - z0) / (t - t0);
        }
        let start = sim.checkpoint();
        match advance_within_bound(sim, t_end) {
            Ok(()) => {
                let inp = end_of_step_inputs(&mut sim.inputs, t_end);
                self.values.real[Var::RoadZIn as usize] = inp.z_in;
                self.values.real[Var::ActuatorFExt as usize] = inp.f_ext;
                self.z_history = Some((t, z_now));
                self.z_rate_set = false;
                Status::Ok
            }
            Err(e) => {
                // Back to the step's start: the importer may retry with a shorter step or
                // restore a saved FMU state.
                sim.restore(start);
                self.discard(
                    func,
                    format_args!("the step from {t} s to {t_end} s cannot be completed: {e}; the FMU stays at {t} s"),
                )
            }
        }
    }

    /// The end `t + h` of the step `fmi2DoStep(t, h)` asks for, or why it is refused: `h` not
    /// finite and positive or `t` not the FMU's time (fmi2Error), `h` below the resolution of
    /// time at `t` (fmi2Discard), the end past the stop time (fmi2Error) or beyond where the
    /// road is accurate (fmi2Discard).
    fn step_end(&self, t: f64, h: f64) -> Result<f64, Status> {
        let func = F::DoStep;
        if !(h.is_finite() && h > 0.0) {
            return Err(self.fail(
                func,
                format_args!("communicationStepSize = {h} must be finite and > 0"),
            ));
        }
        let now = self.time();
        if !t.is_finite() || (t - now).abs() > 1e-9 * now.abs().max(1.0) {
            return Err(self.fail(
                func,
                format_args!(
                    "currentCommunicationPoint = {t} s does not match the FMU's time {now} s"
                ),
            ));
        }
        let t_end = t + h;
        if t_end - t < 0.5 * h || h < 4.0 * f64::EPSILON * t.abs().max(1.0) {
            return Err(self.discard(
                func,
                format_args!(
                    "communicationStepSize = {h} s is below the resolution of time at t = {t} s (t + h = {t_end} s): the step is refused, the FMU stays at {t} s"
                ),
            ));
        }
        if let Some(stop) = self.stop_time.filter(|&stop| past_stop(t_end, stop)) {
            return Err(self.fail(
                func,
                format_args!(
                    "the step to {t_end} s goes past the stop time {stop} s set in {}",
                    F::SetupExperiment
                ),
            ));
        }
        let limit = self
            .sim
            .as_ref()
            .expect("a simulation exists in StepComplete")
            .params
            .road
            .accurate_until();
        if t_end.abs() > limit {
            return Err(self.discard(
                func,
                format_args!(
                    "the step to {t_end} s is refused, the FMU stays at {t} s: {}",
                    road_time_message(t_end, limit)
                ),
            ));
        }
        Ok(t_end)
    }

    /// `fmi2GetRealOutputDerivatives` (order 1 only, `maxOutputDerivativeOrder = 1`).
    pub fn get_output_derivatives(&self, vrs: &[u32], orders: &[i32], out: &mut [f64]) -> Status {
        let func = F::GetRealOutputDerivatives;
        let Some(sim) = &self.sim else {
            return self.fail(func, "no simulation is running");
        };
        let rates = sim.output_rates();
        for (k, (&vr, &order)) in vrs.iter().zip(orders).enumerate() {
            let var = match self.lookup(func, vr) {
                Ok(v) => v,
                Err(s) => return s,
            };
            if var.causality != Causality::Output {
                return self.fail(func, format_args!("{} is not an output", var.name));
            }
            if order != 1 {
                return self.fail(func, format_args!("derivative order {order} of {} is not supported (maxOutputDerivativeOrder = 1)", var.name));
            }
            out[k] = variables::output_value(&rates, var.id).unwrap_or(f64::NAN);
        }
        Status::Ok
    }

    /// `fmi2GetRealStatus`: only `fmi2LastSuccessfulTime` is available.
    pub fn get_real_status(&self, kind: fmi2StatusKind) -> Result<f64, Status> {
        if kind == FMI2_LAST_SUCCESSFUL_TIME {
            Ok(self.time())
        } else {
            Err(self.discard(
                F::GetRealStatus,
                format_args!("status kind {kind} is not available (only fmi2LastSuccessfulTime)"),
            ))
        }
    }

    /// `fmi2GetBooleanStatus`: only `fmi2Terminated` is available (always false: the model
    /// never asks to stop).
    pub fn get_boolean_status(&self, kind: fmi2StatusKind) -> Result<bool, Status> {
        if kind == FMI2_TERMINATED {
            Ok(false)
        } else {
            Err(self.discard(
                F::GetBooleanStatus,
                format_args!("status kind {kind} is not available (only fmi2Terminated)"),
            ))
        }
    }

    /// A copy of everything that defines this instance's future.
    pub fn snapshot(&self) -> Snapshot {
        Snapshot {
            phase: self.phase,
            interface: self.interface,
            values: self.values.clone(),
            start_time: self.start_time,
            stop_time: self.stop_time,
            input_rates: self.input_rates,
            z_history: self.z_history,
            z_rate_set: self.z_rate_set,
            sim: self.sim.clone(),
        }
    }

    /// Restores a snapshot taken by [`Instance::snapshot`].
    pub fn restore(&mut self, s: &Snapshot) {
        self.phase = s.phase;
        self.values = s.values.clone();
        self.start_time = s.start_time;
        self.stop_time = s.stop_time;
        self.input_rates = s.input_rates;
        self.z_history = s.z_history;
        self.z_rate_set = s.z_rate_set;
        self.sim = s.sim.clone();
    }
}

/// Why a variable cannot be set (the message the FMU logs with its `fmi2Error`).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
enum NotSettable {
    /// Its causality never allows it.
    #[error("{name} is {what} and cannot be set")]
    Never {
        /// The variable.
        name: &'static str,
        /// What it is, e.g. "an output".
        what: &'static str,
    },
    /// Not in the instance's current state.
    #[error("{name} ({variability} {causality}) cannot be set in state {phase:?}")]
    NotNow {
        /// The variable.
        name: &'static str,
        /// Its variability.
        variability: &'static str,
        /// Its causality.
        causality: &'static str,
        /// The instance's state.
        phase: Phase,
    },
}

/// Why a step cannot be completed (the message the FMU logs with its `fmi2Discard`).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
enum StepFailure {
    /// The integrator stopped.
    #[error("{0}")]
    Integration(IntegrationError),
    /// State entry `entry` reached `value` at `t_end` [s], beyond [`MAX_STATE`].
    #[error("the state left its bound |x| ≤ {MAX_STATE:e} (entry {entry} = {value:e} at {t_end} s): the motion diverges (is the closed loop unstable, e.g. a destabilising controller.alpha?)")]
    Diverged {
        /// Which state entry.
        entry: usize,
        /// Its value.
        value: f64,
        /// The step's end [s].
        t_end: f64,
    },
}

/// Why time `t` [s] is refused: beyond `limit` [s], where the road stops being accurate.
pub(super) fn road_time_message(t: f64, limit: f64) -> String {
    format!("t = {t} s is beyond {limit:e} s, where the road's fastest component reaches a phase of {MAX_ROAD_PHASE:e} rad and cos(ω·t) loses its accuracy (start nearer 0, or use road.source = 0 and give the road as an input)")
}

/// Whether time `t` [s] lies past the stop time `stop` [s], beyond the rounding of a step that
/// ends there.
pub(super) fn past_stop(t: f64, stop: f64) -> bool {
    t > stop + 1e-9 * stop.abs().max(1.0)
}

/// Integrates `sim` to `t_end`; an error where the integrator fails or the state leaves its
/// bound [`MAX_STATE`].
fn advance_within_bound(sim: &mut Simulation, t_end: f64) -> Result<(), StepFailure> {
    sim.advance_to(t_end).map_err(StepFailure::Integration)?;
    match sim.state.iter().position(|x| x.abs() > MAX_STATE) {
        Some(entry) => Err(StepFailure::Diverged {
            entry,
            value: sim.state[entry],
            t_end,
        }),
        None => Ok(()),
    }
}

/// The interpolated inputs at the end of a step: their end-of-step values held, the rates
/// (which apply to one step) cleared.
fn end_of_step_inputs(inp: &mut Inputs, t_end: f64) -> Inputs {
    inp.z_in += inp.z_in_rate * (t_end - inp.t_ref);
    inp.f_ext += inp.f_ext_rate * (t_end - inp.t_ref);
    inp.z_in_rate = 0.0;
    inp.f_ext_rate = 0.0;
    inp.t_ref = t_end;
    *inp
}
