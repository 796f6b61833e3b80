//! The exported FMI 2.0 Co-Simulation functions. Each one checks its pointers, looks the
//! instance up in the registry of live instances, catches panics and hands over to
//! [`Instance`]. No physics here.

use super::instance::{Instance, Logger, Phase, Status};
use super::snapshot::Snapshot;
use super::types::*;
use crate::variables;
use std::ffi::CStr;
use std::os::raw::c_char;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::Mutex;

/// Addresses of the instances that exist, so that a stale or foreign pointer is an error rather
/// than a crash.
static LIVE_INSTANCES: Mutex<Vec<usize>> = Mutex::new(Vec::new());

fn is_live(c: fmi2Component) -> bool {
    let live = LIVE_INSTANCES.lock().unwrap_or_else(|e| e.into_inner());
    live.contains(&(c as usize))
}

fn panic_message(p: Box<dyn std::any::Any + Send>) -> String {
    p.downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| p.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".into())
}

/// Runs `f` on the instance behind `c`, catching panics.
fn with_instance(
    c: fmi2Component,
    func: &str,
    f: impl FnOnce(&mut Instance) -> Status,
) -> fmi2Status {
    if c.is_null() || !is_live(c) {
        return FMI2_ERROR;
    }
    // SAFETY: `c` is the address of a live boxed Instance created by fmi2Instantiate; FMI
    // forbids concurrent calls on one instance.
    let inst = unsafe { &mut *(c as *mut Instance) };
    match catch_unwind(AssertUnwindSafe(|| {
        inst.trace(func);
        f(inst)
    })) {
        Ok(s) => s.code(),
        Err(p) => {
            let msg = format!("{func}: {}", panic_message(p));
            let _ = catch_unwind(AssertUnwindSafe(|| inst.internal_error(&msg)));
            FMI2_ERROR
        }
    }
}

/// A slice from an FMI array argument; an error if the pointer is null while `n > 0`.
///
/// # Safety
/// `ptr` must point to `n` valid elements when not null.
unsafe fn slice<'a, T>(
    inst: &Instance,
    func: &str,
    what: &str,
    ptr: *const T,
    n: usize,
) -> Result<&'a [T], Status> {
    if n == 0 {
        Ok(&[])
    } else if ptr.is_null() {
        Err(inst.error(format!("{func}: argument {what} is a null pointer")))
    } else {
        Ok(std::slice::from_raw_parts(ptr, n))
    }
}

/// A mutable slice from an FMI array argument.
///
/// # Safety
/// `ptr` must point to `n` valid elements when not null.
unsafe fn slice_mut<'a, T>(
    inst: &Instance,
    func: &str,
    what: &str,
    ptr: *mut T,
    n: usize,
) -> Result<&'a mut [T], Status> {
    if n == 0 {
        Ok(&mut [])
    } else if ptr.is_null() {
        Err(inst.error(format!("{func}: argument {what} is a null pointer")))
    } else {
        Ok(std::slice::from_raw_parts_mut(ptr, n))
    }
}

macro_rules! tri {
    ($e:expr) => {
        match $e {
            Ok(v) => v,
            Err(s) => return s,
        }
    };
}

#[no_mangle]
pub extern "C" fn fmi2GetTypesPlatform() -> *const c_char {
    c"default".as_ptr()
}

#[no_mangle]
pub extern "C" fn fmi2GetVersion() -> *const c_char {
    c"2.0".as_ptr()
}

/// # Safety
/// Pointer arguments must be null or valid as the FMI 2.0 standard describes.
#[no_mangle]
pub unsafe extern "C" fn fmi2Instantiate(
    instance_name: fmi2String,
    fmu_type: fmi2Type,
    guid: fmi2String,
    _resource_location: fmi2String,
    functions: *const fmi2CallbackFunctions,
    _visible: fmi2Boolean,
    logging_on: fmi2Boolean,
) -> fmi2Component {
    let result = catch_unwind(AssertUnwindSafe(|| {
        if functions.is_null() {
            return std::ptr::null_mut();
        }
        let cb = *functions;
        let name = if instance_name.is_null() {
            String::new()
        } else {
            CStr::from_ptr(instance_name).to_string_lossy().into_owned()
        };
        let logger = Logger::new(cb.logger, cb.component_environment, &name, logging_on != 0);
        let probe = Instance::new(logger);
        if instance_name.is_null() || name.is_empty() {
            probe.error("fmi2Instantiate: instanceName must be a non-empty string");
            return std::ptr::null_mut();
        }
        if fmu_type != FMI2_COSIMULATION {
            probe.error(format!("fmi2Instantiate: fmuType {fmu_type} is not supported: this FMU is Co-Simulation only (fmi2CoSimulation = 1)"));
            return std::ptr::null_mut();
        }
        let expected = variables::guid();
        let given = if guid.is_null() {
            String::new()
        } else {
            CStr::from_ptr(guid).to_string_lossy().into_owned()
        };
        if given != expected {
            probe.error(format!("fmi2Instantiate: GUID \"{given}\" does not match this binary's \"{expected}\" (modelDescription.xml and binary are from different builds)"));
            return std::ptr::null_mut();
        }
        let ptr = Box::into_raw(Box::new(probe));
        LIVE_INSTANCES
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .push(ptr as usize);
        (*ptr).trace("fmi2Instantiate");
        ptr as fmi2Component
    }));
    result.unwrap_or(std::ptr::null_mut())
}

/// # Safety
/// `c` must be null or a component returned by `fmi2Instantiate`.
#[no_mangle]
pub unsafe extern "C" fn fmi2FreeInstance(c: fmi2Component) {
    let _ = catch_unwind(AssertUnwindSafe(|| {
        let mut live = LIVE_INSTANCES.lock().unwrap_or_else(|e| e.into_inner());
        let Some(pos) = live.iter().position(|&p| p == c as usize) else {
            return;
        };
        live.swap_remove(pos);
        drop(live);
        let inst = Box::from_raw(c as *mut Instance);
        for &s in &inst.live_states {
            drop(Box::from_raw(s as *mut Snapshot));
        }
    }));
}

/// # Safety
/// Pointer arguments must be null or valid as the FMI 2.0 standard describes.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetDebugLogging(
    c: fmi2Component,
    logging_on: fmi2Boolean,
    n: usize,
    categories: *const fmi2String,
) -> fmi2Status {
    with_instance(c, "fmi2SetDebugLogging", |inst| {
        let cats = tri!(slice(
            inst,
            "fmi2SetDebugLogging",
            "categories",
            categories,
            n
        ));
        let mut names = Vec::with_capacity(n);
        for &p in cats {
            if p.is_null() {
                return inst.error("fmi2SetDebugLogging: a category name is a null pointer");
            }
            names.push(CStr::from_ptr(p).to_string_lossy().into_owned());
        }
        inst.set_debug_logging(logging_on != 0, &names)
    })
}

/// # Safety
/// `c` must be null or a component returned by `fmi2Instantiate`.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetupExperiment(
    c: fmi2Component,
    tolerance_defined: fmi2Boolean,
    tolerance: fmi2Real,
    start: fmi2Real,
    stop_defined: fmi2Boolean,
    stop: fmi2Real,
) -> fmi2Status {
    with_instance(c, "fmi2SetupExperiment", |inst| {
        inst.setup_experiment(
            (tolerance_defined != 0).then_some(tolerance),
            start,
            (stop_defined != 0).then_some(stop),
        )
    })
}

/// # Safety
/// `c` must be null or a component returned by `fmi2Instantiate`.
#[no_mangle]
pub unsafe extern "C" fn fmi2EnterInitializationMode(c: fmi2Component) -> fmi2Status {
    with_instance(c, "fmi2EnterInitializationMode", |inst| {
        inst.enter_initialization_mode()
    })
}

/// # Safety
/// `c` must be null or a component returned by `fmi2Instantiate`.
#[no_mangle]
pub unsafe extern "C" fn fmi2ExitInitializationMode(c: fmi2Component) -> fmi2Status {
    with_instance(c, "fmi2ExitInitializationMode", |inst| {
        inst.exit_initialization_mode()
    })
}

/// # Safety
/// `c` must be null or a component returned by `fmi2Instantiate`.
#[no_mangle]
pub unsafe extern "C" fn fmi2Terminate(c: fmi2Component) -> fmi2Status {
    with_instance(c, "fmi2Terminate", |inst| inst.terminate())
}

/// # Safety
/// `c` must be null or a component returned by `fmi2Instantiate`.
#[no_mangle]
pub unsafe extern "C" fn fmi2Reset(c: fmi2Component) -> fmi2Status {
    with_instance(c, "fmi2Reset", |inst| inst.reset())
}

/// # Safety
/// Arrays must hold `nvr` elements.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetReal(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Real,
) -> fmi2Status {
    with_instance(c, "fmi2GetReal", |inst| {
        let vrs = tri!(slice(inst, "fmi2GetReal", "vr", vr, nvr));
        let out = tri!(slice_mut(inst, "fmi2GetReal", "value", value, nvr));
        inst.get_real(vrs, out)
    })
}

/// # Safety
/// Arrays must hold `nvr` elements.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetInteger(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Integer,
) -> fmi2Status {
    with_instance(c, "fmi2GetInteger", |inst| {
        let vrs = tri!(slice(inst, "fmi2GetInteger", "vr", vr, nvr));
        let out = tri!(slice_mut(inst, "fmi2GetInteger", "value", value, nvr));
        inst.get_integer(vrs, out)
    })
}

const GET_PHASES: [Phase; 6] = [
    Phase::InitializationMode,
    Phase::StepComplete,
    Phase::StepFailed,
    Phase::StepCanceled,
    Phase::Terminated,
    Phase::Error,
];
const SET_PHASES: [Phase; 3] = [
    Phase::Instantiated,
    Phase::InitializationMode,
    Phase::StepComplete,
];

/// # Safety
/// Arrays must hold `nvr` elements.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetBoolean(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    _value: *mut fmi2Boolean,
) -> fmi2Status {
    with_instance(c, "fmi2GetBoolean", |inst| {
        let vrs = tri!(slice(inst, "fmi2GetBoolean", "vr", vr, nvr));
        inst.no_variables_of_type("fmi2GetBoolean", vrs, &GET_PHASES)
    })
}

/// # Safety
/// Arrays must hold `nvr` elements.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetString(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    _value: *mut fmi2String,
) -> fmi2Status {
    with_instance(c, "fmi2GetString", |inst| {
        let vrs = tri!(slice(inst, "fmi2GetString", "vr", vr, nvr));
        inst.no_variables_of_type("fmi2GetString", vrs, &GET_PHASES)
    })
}

/// # Safety
/// Arrays must hold `nvr` elements.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetReal(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Real,
) -> fmi2Status {
    with_instance(c, "fmi2SetReal", |inst| {
        let vrs = tri!(slice(inst, "fmi2SetReal", "vr", vr, nvr));
        let vals = tri!(slice(inst, "fmi2SetReal", "value", value, nvr));
        inst.set_real(vrs, vals)
    })
}

/// # Safety
/// Arrays must hold `nvr` elements.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetInteger(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Integer,
) -> fmi2Status {
    with_instance(c, "fmi2SetInteger", |inst| {
        let vrs = tri!(slice(inst, "fmi2SetInteger", "vr", vr, nvr));
        let vals = tri!(slice(inst, "fmi2SetInteger", "value", value, nvr));
        inst.set_integer(vrs, vals)
    })
}

/// # Safety
/// Arrays must hold `nvr` elements.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetBoolean(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    _value: *const fmi2Boolean,
) -> fmi2Status {
    with_instance(c, "fmi2SetBoolean", |inst| {
        let vrs = tri!(slice(inst, "fmi2SetBoolean", "vr", vr, nvr));
        inst.no_variables_of_type("fmi2SetBoolean", vrs, &SET_PHASES)
    })
}

/// # Safety
/// Arrays must hold `nvr` elements.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetString(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    _value: *const fmi2String,
) -> fmi2Status {
    with_instance(c, "fmi2SetString", |inst| {
        let vrs = tri!(slice(inst, "fmi2SetString", "vr", vr, nvr));
        inst.no_variables_of_type("fmi2SetString", vrs, &SET_PHASES)
    })
}

/// Whether `s` is an FMU state this instance handed out and has not freed.
fn owns(inst: &Instance, s: fmi2FMUstate) -> bool {
    !s.is_null() && inst.live_states.contains(&(s as usize))
}

/// Stores `snap` in `*state`: overwrites the instance's own state there, or allocates one.
///
/// # Safety
/// `state` must be valid for writes.
unsafe fn store_state(
    inst: &mut Instance,
    func: &str,
    state: *mut fmi2FMUstate,
    snap: Snapshot,
) -> Status {
    let current = *state;
    if current.is_null() {
        let p = Box::into_raw(Box::new(snap));
        inst.live_states.push(p as usize);
        *state = p as fmi2FMUstate;
        Status::Ok
    } else if owns(inst, current) {
        *(current as *mut Snapshot) = snap;
        Status::Ok
    } else {
        inst.error(format!(
            "{func}: *FMUstate is neither null nor a state of this instance"
        ))
    }
}

const STATE_PHASES: [Phase; 7] = Phase::ALL;

/// # Safety
/// `state` must be null or valid for reads and writes.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetFMUstate(c: fmi2Component, state: *mut fmi2FMUstate) -> fmi2Status {
    with_instance(c, "fmi2GetFMUstate", |inst| {
        tri!(inst.require("fmi2GetFMUstate", &STATE_PHASES));
        if state.is_null() {
            return inst.error("fmi2GetFMUstate: argument FMUstate is a null pointer");
        }
        let snap = inst.snapshot();
        store_state(inst, "fmi2GetFMUstate", state, snap)
    })
}

/// # Safety
/// `state` must be a state returned for this instance.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetFMUstate(c: fmi2Component, state: fmi2FMUstate) -> fmi2Status {
    with_instance(c, "fmi2SetFMUstate", |inst| {
        tri!(inst.require("fmi2SetFMUstate", &STATE_PHASES));
        if !owns(inst, state) {
            return inst.error("fmi2SetFMUstate: FMUstate is not a state of this instance (null, freed or foreign)");
        }
        let snap = (*(state as *const Snapshot)).clone();
        inst.restore(&snap);
        Status::Ok
    })
}

/// # Safety
/// `state` must be null or valid for reads and writes.
#[no_mangle]
pub unsafe extern "C" fn fmi2FreeFMUstate(
    c: fmi2Component,
    state: *mut fmi2FMUstate,
) -> fmi2Status {
    with_instance(c, "fmi2FreeFMUstate", |inst| {
        if state.is_null() || (*state).is_null() {
            return Status::Ok;
        }
        let s = *state;
        let Some(pos) = inst.live_states.iter().position(|&p| p == s as usize) else {
            return inst.error("fmi2FreeFMUstate: FMUstate is not a state of this instance (already freed or foreign)");
        };
        inst.live_states.swap_remove(pos);
        drop(Box::from_raw(s as *mut Snapshot));
        *state = std::ptr::null_mut();
        Status::Ok
    })
}

/// # Safety
/// `size` must be valid for writes.
#[no_mangle]
pub unsafe extern "C" fn fmi2SerializedFMUstateSize(
    c: fmi2Component,
    state: fmi2FMUstate,
    size: *mut usize,
) -> fmi2Status {
    with_instance(c, "fmi2SerializedFMUstateSize", |inst| {
        if !owns(inst, state) {
            return inst
                .error("fmi2SerializedFMUstateSize: FMUstate is not a state of this instance");
        }
        if size.is_null() {
            return inst.error("fmi2SerializedFMUstateSize: argument size is a null pointer");
        }
        *size = (*(state as *const Snapshot)).serialize().len();
        Status::Ok
    })
}

/// # Safety
/// `bytes` must hold `size` writable bytes.
#[no_mangle]
pub unsafe extern "C" fn fmi2SerializeFMUstate(
    c: fmi2Component,
    state: fmi2FMUstate,
    bytes: *mut fmi2Byte,
    size: usize,
) -> fmi2Status {
    with_instance(c, "fmi2SerializeFMUstate", |inst| {
        if !owns(inst, state) {
            return inst.error("fmi2SerializeFMUstate: FMUstate is not a state of this instance");
        }
        let data = (*(state as *const Snapshot)).serialize();
        if size != data.len() {
            return inst.error(format!("fmi2SerializeFMUstate: buffer of {size} bytes given, the state needs exactly {} (fmi2SerializedFMUstateSize)", data.len()));
        }
        let out = tri!(slice_mut(
            inst,
            "fmi2SerializeFMUstate",
            "serializedState",
            bytes as *mut u8,
            size
        ));
        out.copy_from_slice(&data);
        Status::Ok
    })
}

/// # Safety
/// `bytes` must hold `size` readable bytes; `state` must be valid for reads and writes.
#[no_mangle]
pub unsafe extern "C" fn fmi2DeSerializeFMUstate(
    c: fmi2Component,
    bytes: *const fmi2Byte,
    size: usize,
    state: *mut fmi2FMUstate,
) -> fmi2Status {
    with_instance(c, "fmi2DeSerializeFMUstate", |inst| {
        if state.is_null() {
            return inst.error("fmi2DeSerializeFMUstate: argument FMUstate is a null pointer");
        }
        let data = tri!(slice(
            inst,
            "fmi2DeSerializeFMUstate",
            "serializedState",
            bytes as *const u8,
            size
        ));
        match Snapshot::deserialize(data) {
            Ok(snap) => store_state(inst, "fmi2DeSerializeFMUstate", state, snap),
            Err(e) => inst.error(format!("fmi2DeSerializeFMUstate: {e}")),
        }
    })
}

/// # Safety
/// `c` must be null or a component returned by `fmi2Instantiate`.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetDirectionalDerivative(
    c: fmi2Component,
    _unknown: *const fmi2ValueReference,
    _n_unknown: usize,
    _known: *const fmi2ValueReference,
    _n_known: usize,
    _dv_known: *const fmi2Real,
    _dv_unknown: *mut fmi2Real,
) -> fmi2Status {
    with_instance(c, "fmi2GetDirectionalDerivative", |inst| {
        inst.error(
            "fmi2GetDirectionalDerivative: not supported (providesDirectionalDerivative = false)",
        )
    })
}

/// # Safety
/// Arrays must hold `nvr` elements.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetRealInputDerivatives(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    order: *const fmi2Integer,
    value: *const fmi2Real,
) -> fmi2Status {
    let func = "fmi2SetRealInputDerivatives";
    with_instance(c, func, |inst| {
        let vrs = tri!(slice(inst, func, "vr", vr, nvr));
        let orders = tri!(slice(inst, func, "order", order, nvr));
        let vals = tri!(slice(inst, func, "value", value, nvr));
        inst.set_input_derivatives(vrs, orders, vals)
    })
}

/// # Safety
/// Arrays must hold `nvr` elements.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetRealOutputDerivatives(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    order: *const fmi2Integer,
    value: *mut fmi2Real,
) -> fmi2Status {
    let func = "fmi2GetRealOutputDerivatives";
    with_instance(c, func, |inst| {
        let vrs = tri!(slice(inst, func, "vr", vr, nvr));
        let orders = tri!(slice(inst, func, "order", order, nvr));
        let out = tri!(slice_mut(inst, func, "value", value, nvr));
        inst.get_output_derivatives(vrs, orders, out)
    })
}

/// # Safety
/// `c` must be null or a component returned by `fmi2Instantiate`.
#[no_mangle]
pub unsafe extern "C" fn fmi2DoStep(
    c: fmi2Component,
    t: fmi2Real,
    h: fmi2Real,
    _no_set_fmu_state_prior: fmi2Boolean,
) -> fmi2Status {
    with_instance(c, "fmi2DoStep", |inst| inst.do_step(t, h))
}

/// # Safety
/// `c` must be null or a component returned by `fmi2Instantiate`.
#[no_mangle]
pub unsafe extern "C" fn fmi2CancelStep(c: fmi2Component) -> fmi2Status {
    with_instance(c, "fmi2CancelStep", |inst| {
        inst.error(
            "fmi2CancelStep: not allowed: fmi2DoStep is synchronous and never returns fmi2Pending",
        )
    })
}

/// # Safety
/// `value` must be valid for writes.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetStatus(
    c: fmi2Component,
    kind: fmi2StatusKind,
    _value: *mut fmi2Status,
) -> fmi2Status {
    with_instance(c, "fmi2GetStatus", |inst| {
        inst.error(format!("fmi2GetStatus: status kind {kind} is not available: fmi2DoStep is synchronous and never returns fmi2Pending"))
    })
}

/// # Safety
/// `value` must be valid for writes.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetRealStatus(
    c: fmi2Component,
    kind: fmi2StatusKind,
    value: *mut fmi2Real,
) -> fmi2Status {
    with_instance(c, "fmi2GetRealStatus", |inst| {
        if value.is_null() {
            return inst.error("fmi2GetRealStatus: argument value is a null pointer");
        }
        let v = tri!(inst.get_real_status(kind));
        *value = v;
        Status::Ok
    })
}

/// # Safety
/// `value` must be valid for writes.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetIntegerStatus(
    c: fmi2Component,
    kind: fmi2StatusKind,
    _value: *mut fmi2Integer,
) -> fmi2Status {
    with_instance(c, "fmi2GetIntegerStatus", |inst| {
        inst.error(format!("fmi2GetIntegerStatus: status kind {kind} is not available (FMI 2.0 defines no integer status)"))
    })
}

/// # Safety
/// `value` must be valid for writes.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetBooleanStatus(
    c: fmi2Component,
    kind: fmi2StatusKind,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    with_instance(c, "fmi2GetBooleanStatus", |inst| {
        if value.is_null() {
            return inst.error("fmi2GetBooleanStatus: argument value is a null pointer");
        }
        let v = tri!(inst.get_boolean_status(kind));
        *value = if v { FMI2_TRUE } else { FMI2_FALSE };
        Status::Ok
    })
}

/// # Safety
/// `value` must be valid for writes.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetStringStatus(
    c: fmi2Component,
    kind: fmi2StatusKind,
    _value: *mut fmi2String,
) -> fmi2Status {
    with_instance(c, "fmi2GetStringStatus", |inst| {
        let what = if kind == FMI2_PENDING_STATUS {
            "fmi2PendingStatus: no step is ever pending"
        } else {
            "only fmi2PendingStatus is defined"
        };
        inst.error(format!(
            "fmi2GetStringStatus: status kind {kind} is not available ({what})"
        ))
    })
}
