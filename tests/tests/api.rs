//! The FMI 2.0 C API of the packed FMU, called directly: state machine, argument checks, error
//! messages, logging, input and output derivatives.

use fmi::fmi2::binding::{fmi2Component, Fmi2Binding};
use fmi::fmi2::CallbackFunctions;
use fmi::traits::FmiImport;
use qzs_controller::fmu::MessageLog;
use qzs_integration_tests::{load, Raw, DISCARD, ERROR, OK, WARNING};
use std::ffi::CString;

fn last_error(name: &str) -> String {
    MessageLog::global()
        .for_instance(name)
        .into_iter()
        .filter(|m| m.level == log::Level::Error)
        .map(|m| m.text)
        .next_back()
        .unwrap_or_default()
}

/// The first message logged for instance `name` that contains `needle`.
fn logged(name: &str, needle: &str) -> Option<String> {
    MessageLog::global()
        .for_instance(name)
        .into_iter()
        .map(|m| m.text)
        .find(|t| t.contains(needle))
}

#[test]
fn calls_in_the_wrong_state_are_errors_with_a_message() {
    let fmu = load();
    let vr = fmu.vr("body.x").unwrap();
    let r = Raw::new(&fmu, "wrong-state");
    unsafe {
        // Instantiated: no stepping, no getting, no exit of initialisation, no terminate.
        assert_eq!(r.do_step(0.0, 1e-3), ERROR);
        assert!(last_error("wrong-state").contains("fmi2DoStep: not allowed in state Instantiated"));
        assert_eq!(r.get_real(vr).0, ERROR);
        assert_eq!(r.b.fmi2ExitInitializationMode(r.c), ERROR);
        assert_eq!(r.b.fmi2Terminate(r.c), ERROR);
        assert_eq!(r.init(), OK);
        // Step mode: fixed parameters and setup are refused, tunable α and inputs accepted.
        assert_eq!(r.set_real(fmu.vr("sensor.lambda0").unwrap(), 0.29), ERROR);
        assert!(
            last_error("wrong-state").contains("sensor.lambda0"),
            "{}",
            last_error("wrong-state")
        );
        assert_eq!(r.set_integer(fmu.vr("plant").unwrap(), 1), ERROR);
        assert_eq!(r.set_real(fmu.vr("controller.alpha").unwrap(), 100.0), OK);
        assert_eq!(r.set_real(fmu.vr("actuator.f_ext").unwrap(), 5.0), OK);
        assert_eq!(r.b.fmi2SetupExperiment(r.c, 0, 0.0, 0.0, 0, 0.0), ERROR);
        assert_eq!(r.b.fmi2EnterInitializationMode(r.c), ERROR);
        assert_eq!(r.set_real(fmu.vr("body.x").unwrap(), 1.0), ERROR);
        assert!(last_error("wrong-state").contains("body.x is an output"));
        // A communication point that is not the FMU's time.
        assert_eq!(r.do_step(0.5, 1e-3), ERROR);
        assert!(last_error("wrong-state").contains("does not match"));
        assert_eq!(r.do_step(0.0, 0.0), ERROR);
        assert_eq!(r.do_step(0.0, f64::NAN), ERROR);
        assert_eq!(
            r.do_step(0.0, 1e-3),
            OK,
            "the instance survives rejected calls"
        );
        assert_eq!(r.b.fmi2Terminate(r.c), OK);
        assert_eq!(r.do_step(1e-3, 1e-3), ERROR);
        assert_eq!(r.get_real(vr).0, OK, "values can be read after terminate");
        assert_eq!(r.b.fmi2Reset(r.c), OK);
        assert_eq!(
            r.get_real(vr).0,
            ERROR,
            "reset returns to the instantiated state"
        );
        assert_eq!(r.init(), OK);
        assert_eq!(r.do_step(0.0, 1e-3), OK);
    }
}

#[test]
fn wrong_state_errors_name_the_allowed_states_of_the_table() {
    let fmu = load();
    let name = "state-table";
    let r = Raw::new(&fmu, name);
    unsafe {
        assert_eq!(r.b.fmi2Terminate(r.c), ERROR);
        assert_eq!(
            last_error(name),
            "fmi2Terminate: not allowed in state Instantiated (allowed: [StepComplete, StepFailed])"
        );
        assert_eq!(r.init(), OK);
        assert_eq!(r.b.fmi2SetupExperiment(r.c, 0, 0.0, 0.0, 0, 0.0), ERROR);
        assert_eq!(
            last_error(name),
            "fmi2SetupExperiment: not allowed in state StepComplete (allowed: [Instantiated])"
        );
        assert_eq!(r.b.fmi2CancelStep(r.c), ERROR);
        assert_eq!(
            last_error(name),
            "fmi2CancelStep: not allowed in state StepComplete (allowed: [StepInProgress])"
        );
        // The state is checked before the arguments.
        assert_eq!(r.b.fmi2Reset(r.c), OK);
        let mut t = 0.0;
        assert_eq!(r.b.fmi2GetRealStatus(r.c, 2, &mut t), ERROR);
        assert!(
            last_error(name).starts_with("fmi2GetRealStatus: not allowed in state Instantiated")
        );
        assert_eq!(r.b.fmi2GetRealStatus(r.c, 2, std::ptr::null_mut()), ERROR);
        assert!(
            last_error(name).starts_with("fmi2GetRealStatus: not allowed in state Instantiated")
        );
    }
}

#[test]
fn bad_values_and_references_are_rejected_and_named() {
    let fmu = load();
    let r = Raw::new(&fmu, "bad-values");
    unsafe {
        assert_eq!(r.set_real(10_000, 1.0), ERROR);
        assert!(last_error("bad-values").contains("unknown value reference 10000"));
        assert_eq!(
            r.set_real(fmu.vr("plant").unwrap(), 1.0),
            ERROR,
            "plant is an Integer"
        );
        assert_eq!(r.set_real(fmu.vr("sensor.m").unwrap(), f64::NAN), ERROR);
        assert!(last_error("bad-values").contains("sensor.m = NaN is not a finite number"));
        assert_eq!(r.set_real(fmu.vr("body.m").unwrap(), -3.0), ERROR);
        assert!(last_error("bad-values").contains("body.m = -3 kg is out of range"));
        assert_eq!(r.set_integer(fmu.vr("road.source").unwrap(), 7), ERROR);
        assert!(last_error("bad-values").contains("road.source = 7 is out of range"));
        // A batch with one bad value changes nothing.
        let vrs = [fmu.vr("tyre.k").unwrap(), fmu.vr("tyre.c").unwrap()];
        assert_eq!(
            r.b.fmi2SetReal(r.c, vrs.as_ptr(), 2, [1.0, -1.0].as_ptr()),
            ERROR
        );
        // Null arrays.
        assert_eq!(
            r.b.fmi2SetReal(r.c, std::ptr::null(), 1, [1.0].as_ptr()),
            ERROR
        );
        assert!(last_error("bad-values").contains("null pointer"));
        assert_eq!(
            r.b.fmi2GetReal(r.c, std::ptr::null(), 0, std::ptr::null_mut()),
            ERROR,
            "not allowed before initialisation, even when empty"
        );
        // Cross-parameter conditions are checked when initialisation ends; nothing is lost.
        assert_eq!(r.set_real(fmu.vr("sensor.lambda0").unwrap(), 0.6), OK);
        assert_eq!(r.init(), ERROR);
        assert!(
            last_error("bad-values")
                .contains("sensor.lambda0 = 0.6 m must be smaller than sensor.l0 = 0.5 m"),
            "{}",
            last_error("bad-values")
        );
        assert_eq!(
            r.set_real(fmu.vr("sensor.lambda0").unwrap(), 0.3),
            OK,
            "still in initialisation mode: fix and retry"
        );
        assert_eq!(r.b.fmi2ExitInitializationMode(r.c), OK);
        let (s, tyre_k) = r.get_real(fmu.vr("tyre.k").unwrap());
        assert_eq!(
            (s, tyre_k),
            (OK, 101.1e3),
            "the rejected batch left tyre.k alone"
        );
        // Null component and foreign pointers.
        assert_eq!(r.b.fmi2DoStep(std::ptr::null_mut(), 0.0, 1e-3, 1), ERROR);
        let mut bogus = 0u64;
        assert_eq!(
            r.b.fmi2DoStep(&mut bogus as *mut u64 as *mut _, 0.0, 1e-3, 1),
            ERROR
        );
    }
}

#[test]
fn bistable_sensor_gives_a_warning() {
    let fmu = load();
    let r = Raw::new(&fmu, "bistable");
    assert_eq!(r.set_real(fmu.vr("sensor.lambda0").unwrap(), 0.32), OK);
    assert_eq!(r.init(), WARNING);
    let warn: Vec<String> = MessageLog::global()
        .for_instance("bistable")
        .into_iter()
        .filter(|m| m.level == log::Level::Warn)
        .map(|m| m.text)
        .collect();
    assert!(
        warn.iter()
            .any(|w| w.contains("bistable") && w.contains("lambda0* = 0.300000")),
        "{warn:?}"
    );
    let (_, beta) = r.get_real(fmu.vr("sensor.beta").unwrap());
    assert!((beta - (300.0 + 200.0 - 200.0 * 0.5 / 0.18)).abs() < 1e-9);
}

#[test]
fn instantiation_checks_type_guid_and_name() {
    let fmu = load();
    let (b, callbacks, guid) = library(&fmu);
    let bad = CString::new("{00000000-0000-0000-0000-000000000000}").unwrap();
    assert!(
        Raw::instantiate_with(&b, "type", 7, &guid, &callbacks).is_null(),
        "an fmuType that is neither interface is refused"
    );
    assert!(last_error("type").contains("not an FMI 2.0 interface"));
    assert!(Raw::instantiate_with(&b, "guid", 1, &bad, &callbacks).is_null());
    assert!(last_error("guid").contains("does not match"));
    assert!(Raw::instantiate_with(&b, "", 1, &guid, &callbacks).is_null());
    let ok = Raw::instantiate_with(&b, "fine", 1, &guid, &callbacks);
    assert!(!ok.is_null());
    unsafe {
        b.fmi2FreeInstance(ok);
        // After free the pointer is stale: an error, not a crash.
        assert_eq!(b.fmi2Terminate(ok), ERROR);
        assert_eq!(
            std::ffi::CStr::from_ptr(b.fmi2GetVersion())
                .to_str()
                .unwrap(),
            "2.0"
        );
        assert_eq!(
            std::ffi::CStr::from_ptr(b.fmi2GetTypesPlatform())
                .to_str()
                .unwrap(),
            "default"
        );
    }
}

#[test]
fn logging_follows_set_debug_logging_and_categories() {
    let fmu = load();
    let r = Raw::new(&fmu, "logging");
    let count = || MessageLog::global().for_instance("logging").len();
    unsafe {
        let before = count();
        assert_eq!(r.set_real(fmu.vr("sensor.m").unwrap(), -1.0), ERROR);
        assert_eq!(count(), before + 1, "errors are logged by default");
        // Without names, on or off applies to every category (FMI 2.0.5 §2.1.5).
        assert_eq!(r.b.fmi2SetDebugLogging(r.c, 0, 0, std::ptr::null()), OK);
        assert_eq!(r.set_real(fmu.vr("sensor.m").unwrap(), -1.0), ERROR);
        assert_eq!(count(), before + 1, "every category off: no error message");
        assert_eq!(r.b.fmi2SetDebugLogging(r.c, 1, 0, std::ptr::null()), OK);
        assert_eq!(r.set_real(fmu.vr("sensor.m").unwrap(), 2.0), OK);
        assert!(
            MessageLog::global()
                .for_instance("logging")
                .iter()
                .any(|m| m.text == "fmi2SetReal"),
            "every category on: the call trace too"
        );
        assert_eq!(r.set_real(fmu.vr("sensor.m").unwrap(), -1.0), ERROR);
        let all_on = count();
        assert!(
            MessageLog::global().for_instance("logging")[all_on - 1].text != "fmi2SetReal",
            "every category on: the error is logged after its trace line"
        );
        let trace = CString::new("logCalls").unwrap();
        assert_eq!(r.b.fmi2SetDebugLogging(r.c, 0, 1, &trace.as_ptr()), OK);
        let before = count();
        assert_eq!(r.set_real(fmu.vr("sensor.m").unwrap(), -1.0), ERROR);
        assert_eq!(
            count(),
            before + 1,
            "the trace off by name, the error still logged"
        );
        let err = CString::new("logStatusError").unwrap();
        assert_eq!(r.b.fmi2SetDebugLogging(r.c, 0, 1, &err.as_ptr()), OK);
        assert_eq!(r.set_real(fmu.vr("sensor.m").unwrap(), -1.0), ERROR);
        assert_eq!(count(), before + 1, "errors off by name: no message");
        let cat = CString::new("logCalls").unwrap();
        assert_eq!(r.b.fmi2SetDebugLogging(r.c, 1, 1, &cat.as_ptr()), OK);
        assert_eq!(r.set_real(fmu.vr("sensor.m").unwrap(), 2.0), OK);
        assert!(
            MessageLog::global()
                .for_instance("logging")
                .iter()
                .any(|m| m.text == "fmi2SetReal"),
            "call trace is on"
        );
        assert_eq!(r.set_real(fmu.vr("sensor.m").unwrap(), -1.0), ERROR);
        let n = count();
        assert!(
            MessageLog::global().for_instance("logging")[n - 1].text == "fmi2SetReal",
            "errors are still off"
        );
        let unknown = CString::new("logNoSuchThing").unwrap();
        assert_eq!(r.b.fmi2SetDebugLogging(r.c, 1, 1, &unknown.as_ptr()), ERROR);
    }
}

#[test]
fn unsupported_functions_return_errors_and_unavailable_statuses_discard() {
    let fmu = load();
    let r = Raw::new(&fmu, "unsupported");
    assert_eq!(r.init(), OK);
    unsafe {
        let vr = fmu.vr("body.x").unwrap();
        let mut out = 0.0;
        assert_eq!(
            r.b.fmi2GetDirectionalDerivative(r.c, &vr, 1, &vr, 1, &1.0, &mut out),
            ERROR
        );
        assert_eq!(r.b.fmi2CancelStep(r.c), ERROR);
        // FMI 2.0 §4.2.3: status information the FMU cannot give is fmi2Discard.
        let mut st = 0;
        assert_eq!(r.b.fmi2GetStatus(r.c, 0, &mut st), DISCARD);
        let mut t = -1.0;
        assert_eq!(r.do_step(0.0, 0.25), OK);
        assert_eq!(r.b.fmi2GetRealStatus(r.c, 2, &mut t), OK);
        assert_eq!(t, 0.25);
        let mut term = 7;
        assert_eq!(r.b.fmi2GetBooleanStatus(r.c, 3, &mut term), OK);
        assert_eq!(term, 0);
        assert_eq!(r.b.fmi2GetRealStatus(r.c, 0, &mut t), DISCARD);
        assert_eq!(r.b.fmi2GetBooleanStatus(r.c, 0, &mut term), DISCARD);
        let mut i = 0;
        assert_eq!(r.b.fmi2GetIntegerStatus(r.c, 0, &mut i), DISCARD);
        let mut s: *const std::os::raw::c_char = std::ptr::null();
        assert_eq!(r.b.fmi2GetStringStatus(r.c, 1, &mut s), DISCARD);
        // The instance is still usable.
        assert_eq!(r.do_step(0.25, 0.25), OK);
        assert_eq!(r.b.fmi2GetBoolean(r.c, &vr, 1, &mut i), ERROR);
        assert_eq!(r.b.fmi2GetBoolean(r.c, &vr, 0, &mut i), OK);
    }
}

#[test]
fn output_derivatives_are_the_rates_of_the_outputs() {
    let fmu = load();
    let r = Raw::new(&fmu, "out-deriv");
    assert_eq!(r.set_real(fmu.vr("controller.alpha").unwrap(), 1500.0), OK);
    assert_eq!(r.init(), OK);
    let names = ["body.x", "body.v", "sensor.u", "actuator.g", "road.z"];
    let vrs: Vec<u32> = names.iter().map(|n| fmu.vr(n).unwrap()).collect();
    let h = 1e-4;
    let mut t = 0.0;
    let mut step_to = |target: f64| {
        assert_eq!(r.do_step(t, target - t), OK);
        t = target;
    };
    step_to(0.7 - h);
    let before: Vec<f64> = vrs.iter().map(|&v| r.get_real(v).1).collect();
    step_to(0.7);
    let (mut d, orders) = (vec![0.0; vrs.len()], vec![1; vrs.len()]);
    unsafe {
        assert_eq!(
            r.b.fmi2GetRealOutputDerivatives(
                r.c,
                vrs.as_ptr(),
                vrs.len(),
                orders.as_ptr(),
                d.as_mut_ptr()
            ),
            OK
        );
        assert_eq!(
            r.b.fmi2GetRealOutputDerivatives(r.c, vrs.as_ptr(), 1, [2].as_ptr(), d.as_mut_ptr()),
            ERROR,
            "order 2 is beyond maxOutputDerivativeOrder"
        );
    }
    let now: Vec<f64> = vrs.iter().map(|&v| r.get_real(v).1).collect();
    step_to(0.7 + h);
    let after: Vec<f64> = vrs.iter().map(|&v| r.get_real(v).1).collect();
    assert_eq!(d[0], now[1], "d(body.x)/dt is body.v");
    for k in 0..names.len() {
        let fd = (after[k] - before[k]) / (2.0 * h);
        assert!(
            (d[k] - fd).abs() < 1e-5 * fd.abs().max(1e-3),
            "{}: {} vs central difference {}",
            names[k],
            d[k],
            fd
        );
    }
}

#[test]
fn input_derivatives_interpolate_the_road_within_a_step() {
    // A road fed through road.z_in once per 10 ms step, with and without its derivative,
    // against the built-in harmonic road.
    let fmu = load();
    let (z0, w, h) = (0.035, 6.0, 1e-2);
    let run = |source: i32, derivatives: bool, name: &str| {
        let r = Raw::new(&fmu, name);
        assert_eq!(r.set_integer(fmu.vr("road.source").unwrap(), source), OK);
        let (zin, body) = (fmu.vr("road.z_in").unwrap(), fmu.vr("body.x").unwrap());
        assert_eq!(r.set_real(zin, z0), OK);
        assert_eq!(r.init(), OK);
        for k in 0..300 {
            let t = k as f64 * h;
            assert_eq!(r.set_real(zin, z0 * (w * t).cos()), OK);
            if derivatives {
                let rate = -z0 * w * (w * t).sin();
                assert_eq!(
                    unsafe { r.b.fmi2SetRealInputDerivatives(r.c, &zin, 1, &1, &rate) },
                    OK
                );
            }
            assert_eq!(r.do_step(t, h), OK);
        }
        r.get_real(body).1
    };
    let exact = run(1, false, "interp-harmonic");
    let linear = run(0, true, "interp-linear");
    let held = run(0, false, "interp-held");
    let (e_lin, e_held) = ((linear - exact).abs(), (held - exact).abs());
    assert!(
        e_lin < 1e-3 * exact.abs(),
        "interpolated input: {linear} vs {exact}"
    );
    assert!(
        e_lin * 5.0 < e_held,
        "derivatives must help: {e_lin} vs held {e_held}"
    );
    let r = Raw::new(&fmu, "interp-bad");
    let zin = fmu.vr("road.z_in").unwrap();
    unsafe {
        assert_eq!(
            r.b.fmi2SetRealInputDerivatives(r.c, &zin, 1, &2, &1.0),
            ERROR
        );
        assert!(last_error("interp-bad").contains("order 2"));
        let body = fmu.vr("body.x").unwrap();
        assert_eq!(
            r.b.fmi2SetRealInputDerivatives(r.c, &body, 1, &1, &1.0),
            ERROR
        );
    }
}

#[test]
fn fmu_state_calls_check_their_pointers() {
    let fmu = load();
    let r = Raw::new(&fmu, "state-ptrs");
    let other = Raw::new(&fmu, "state-other");
    assert_eq!(r.init(), OK);
    unsafe {
        let mut s: fmi::fmi2::binding::fmi2FMUstate = std::ptr::null_mut();
        assert_eq!(r.b.fmi2GetFMUstate(r.c, &mut s), OK);
        assert!(!s.is_null());
        assert_eq!(
            other.b.fmi2SetFMUstate(other.c, s),
            ERROR,
            "a state of another instance is refused"
        );
        let mut size = 0usize;
        assert_eq!(r.b.fmi2SerializedFMUstateSize(r.c, s, &mut size), OK);
        let mut buf = vec![0 as std::os::raw::c_char; size + 3];
        assert_eq!(
            r.b.fmi2SerializeFMUstate(r.c, s, buf.as_mut_ptr(), size - 1),
            ERROR,
            "too small a buffer"
        );
        assert_eq!(
            r.b.fmi2SerializeFMUstate(r.c, s, buf.as_mut_ptr(), size),
            OK
        );
        let mut s2: fmi::fmi2::binding::fmi2FMUstate = std::ptr::null_mut();
        assert_eq!(
            other
                .b
                .fmi2DeSerializeFMUstate(other.c, buf.as_ptr(), size, &mut s2),
            OK,
            "serialised states move between instances"
        );
        assert_eq!(other.b.fmi2SetFMUstate(other.c, s2), OK);
        assert_eq!(other.do_step(0.0, 1e-3), OK);
        assert_eq!(r.b.fmi2FreeFMUstate(r.c, &mut s), OK);
        assert!(s.is_null());
        let stale = buf.as_mut_ptr() as fmi::fmi2::binding::fmi2FMUstate;
        assert_eq!(r.b.fmi2SetFMUstate(r.c, stale), ERROR);
        assert_eq!(other.b.fmi2FreeFMUstate(other.c, &mut s2), OK);
    }
}

#[test]
fn a_step_that_cannot_complete_discards_and_the_instance_goes_on() {
    // A work budget of 200 internal steps cannot integrate 100 s of the quarter car: the step
    // is refused with fmi2Discard, the FMU stays at its start, and shorter steps go on.
    let fmu = load();
    let name = "discard-budget";
    let r = Raw::new(&fmu, name);
    let max_steps = fmu.vr("solver.max_steps").unwrap();
    assert_eq!(r.set_integer(max_steps, 200), OK);
    assert_eq!(r.init(), OK);
    let body = fmu.vr("body.x").unwrap();
    assert_eq!(r.do_step(0.0, 0.1), OK);
    let before = r.get_real(body).1;
    assert_eq!(r.do_step(0.1, 100.0), DISCARD);
    assert!(
        logged(name, "work budget").is_some(),
        "the discard says what ran out"
    );
    let mut t = -1.0;
    unsafe {
        assert_eq!(r.b.fmi2GetRealStatus(r.c, 2, &mut t), OK);
    }
    assert_eq!(t, 0.1, "fmi2LastSuccessfulTime is the step's start");
    assert_eq!(r.get_real(body).1, before, "the state is the step's start");
    // Shorter steps from there: the same trajectory as an instance that never failed.
    let clean = Raw::new(&fmu, "discard-clean");
    assert_eq!(clean.set_integer(max_steps, 200), OK);
    assert_eq!(clean.init(), OK);
    assert_eq!(clean.do_step(0.0, 0.1), OK);
    for k in 1..=10 {
        let t0 = 0.1 * k as f64;
        assert_eq!(r.do_step(t0, 0.1), OK);
        assert_eq!(clean.do_step(t0, 0.1), OK);
    }
    assert_eq!(
        r.get_real(body).1,
        clean.get_real(body).1,
        "bit for bit after the refusal"
    );
}

#[test]
fn steps_below_the_resolution_of_time_are_discarded_not_fatal() {
    let fmu = load();
    let r = Raw::new(&fmu, "tiny-step");
    assert_eq!(r.init(), OK);
    assert_eq!(r.do_step(0.0, 1e-17), DISCARD);
    assert_eq!(r.do_step(0.0, 0.01), OK, "the instance goes on");
    // At t = 1e16 s a 1 s step cannot move time: refused. (The road as an input: a built-in
    // road is not evaluated that far, see a_road_is_only_evaluated_where_it_is_accurate.)
    let far = Raw::new(&fmu, "far-time");
    unsafe {
        assert_eq!(far.b.fmi2SetupExperiment(far.c, 0, 0.0, 1e16, 0, 0.0), OK);
        assert_eq!(far.b.fmi2EnterInitializationMode(far.c), OK);
        assert_eq!(far.set_integer(fmu.vr("road.source").unwrap(), 0), OK);
        assert_eq!(far.b.fmi2ExitInitializationMode(far.c), OK);
    }
    assert_eq!(far.do_step(1e16, 1.0), DISCARD);
    // A representable step there cannot be integrated either (the internal steps are below
    // the resolution of time): refused, and the instance still answers.
    assert_eq!(far.do_step(1e16, 1024.0), DISCARD);
    let mut t = 0.0;
    unsafe {
        assert_eq!(far.b.fmi2GetRealStatus(far.c, 2, &mut t), OK);
    }
    assert_eq!(t, 1e16);
    assert_eq!(far.get_real(fmu.vr("body.x").unwrap()).0, OK);
}

#[test]
fn huge_category_counts_are_refused_without_allocating() {
    let fmu = load();
    let name = "huge-n";
    let r = Raw::new(&fmu, name);
    let cat = CString::new("logAll").unwrap();
    let cats = [cat.as_ptr()];
    for n in [1usize << 40, 1usize << 61] {
        unsafe {
            assert_eq!(r.b.fmi2SetDebugLogging(r.c, 1, n, cats.as_ptr()), ERROR);
        }
        assert!(
            last_error(name).contains("names: refused"),
            "{}",
            last_error(name)
        );
    }
    // Not in the error state: the instance goes on.
    assert_eq!(r.init(), OK);
    assert_eq!(r.do_step(0.0, 0.01), OK);
}

#[test]
fn parameter_sets_whose_derived_values_overflow_are_refused_naming_a_parameter() {
    let fmu = load();
    let cases: [(&str, f64); 6] = [
        ("sensor.k3", 1.797e308),
        // Found by the fuzz: finite forces, but a Jacobian at rest of NaN (it once hung the
        // eigenvalue iteration of the unstable-loop warning).
        ("sensor.l0", 1e300),
        ("sensor.m", 1e-300),
        ("tyre.k", 1e300),
        ("road.omega", 1e300),
        ("controller.alpha", -1e300),
    ];
    for (k, (name, value)) in cases.into_iter().enumerate() {
        let inst = format!("derived-{k}");
        let r = Raw::new(&fmu, &inst);
        let set = r.set_real(fmu.vr(name).unwrap(), value);
        let init = if set == OK { r.init() } else { set };
        assert_eq!(init, ERROR, "{name} = {value} was accepted");
        let msg = last_error(&inst);
        assert!(
            msg.contains(" = "),
            "{name}: the message names a parameter: {msg}"
        );
        // Nothing NaN escaped: the instance refuses to run instead.
        assert_ne!(r.do_step(0.0, 0.01), OK);
    }
    // Tolerances that would switch error control off are refused at the set.
    let r = Raw::new(&fmu, "atol");
    assert_eq!(r.set_real(fmu.vr("solver.atol").unwrap(), 1e300), ERROR);
    assert!(last_error("atol").contains("solver.atol"));
}

#[test]
fn a_diverging_closed_loop_is_discarded_before_its_state_leaves_the_bound() {
    let fmu = load();
    let r = Raw::new(&fmu, "diverge");
    assert_eq!(r.set_real(fmu.vr("controller.alpha").unwrap(), -1e7), OK);
    assert_eq!(
        r.init(),
        WARNING,
        "the unstable linearised loop is warned of"
    );
    let warning = logged("diverge", "linearised at rest is unstable");
    assert!(warning.is_some(), "the warning names the cause");
    let body = fmu.vr("body.x").unwrap();
    let mut discarded = false;
    for k in 0..2000 {
        let s = r.do_step(0.01 * k as f64, 0.01);
        if s == DISCARD {
            discarded = true;
            break;
        }
        assert_eq!(s, OK);
        let x = r.get_real(body).1;
        assert!(
            x.is_finite() && x.abs() <= 1e6,
            "step {k}: body.x = {x} with fmi2OK"
        );
    }
    assert!(discarded, "the diverging motion is refused");
}

#[test]
fn serialised_states_are_checked_by_content_and_larger_buffers_are_fine() {
    let fmu = load();
    let r = Raw::new(&fmu, "ser");
    assert_eq!(r.init(), OK);
    assert_eq!(r.do_step(0.0, 0.01), OK);
    unsafe {
        let mut st: *mut std::ffi::c_void = std::ptr::null_mut();
        assert_eq!(r.b.fmi2GetFMUstate(r.c, &mut st), OK);
        let mut size = 0usize;
        assert_eq!(r.b.fmi2SerializedFMUstateSize(r.c, st, &mut size), OK);
        let mut big = vec![0u8; size + 100];
        assert_eq!(
            r.b.fmi2SerializeFMUstate(r.c, st, big.as_mut_ptr() as *mut _, big.len()),
            OK,
            "a buffer larger than needed is accepted"
        );
        let mut small = vec![0u8; size - 1];
        assert_eq!(
            r.b.fmi2SerializeFMUstate(r.c, st, small.as_mut_ptr() as *mut _, small.len()),
            ERROR
        );
        let good = big[..size].to_vec();
        // A state entry of 1e300 with a recomputed checksum: refused by content.
        let refused = |bytes: &[u8]| {
            let mut out: *mut std::ffi::c_void = std::ptr::null_mut();
            r.b.fmi2DeSerializeFMUstate(r.c, bytes.as_ptr() as *const _, bytes.len(), &mut out)
                == ERROR
        };
        let with_crc = |mut b: Vec<u8>| {
            let n = b.len() - 4;
            let crc = crc32(&b[..n]);
            b[n..].copy_from_slice(&crc.to_le_bytes());
            b
        };
        // The running simulation is the tail: time, 6 states, 5 inputs, h, err_prev, 2 counters.
        let tail = 4 + 8 * (1 + 6 + 5 + 2) + 16;
        let state0 = size - tail + 8;
        let mut bad = good.clone();
        bad[state0..state0 + 8].copy_from_slice(&1e300f64.to_le_bytes());
        assert!(refused(&with_crc(bad)), "a state of 1e300 m is refused");
        let h_at = size - 4 - 16 - 16;
        let mut bad = good.clone();
        bad[h_at..h_at + 8].copy_from_slice(&5e-324f64.to_le_bytes());
        assert!(
            refused(&with_crc(bad)),
            "a step size of 5e-324 s is refused"
        );
        let mut out: *mut std::ffi::c_void = std::ptr::null_mut();
        assert_eq!(
            r.b.fmi2DeSerializeFMUstate(r.c, good.as_ptr() as *const _, good.len(), &mut out),
            OK,
            "the unchanged state is taken"
        );
    }
}

/// CRC-32 (IEEE), as the FMU's serialised states use.
fn crc32(data: &[u8]) -> u32 {
    let mut crc = 0xFFFF_FFFFu32;
    for &b in data {
        crc ^= b as u32;
        for _ in 0..8 {
            crc = if crc & 1 != 0 {
                (crc >> 1) ^ 0xEDB8_8320
            } else {
                crc >> 1
            };
        }
    }
    !crc
}

#[test]
fn a_road_given_without_derivatives_can_have_its_rate_estimated() {
    // The §VI car on its own harmonic road z0·cos ωt, against the same road fed through
    // road.z_in at 1 ms steps without derivatives (as fmusim, libcosim and fmpy do by default).
    let fmu = load();
    let vr = |n: &str| fmu.vr(n).unwrap();
    let (z0, w) = (0.035, 6.0);
    let reference = Raw::new(&fmu, "zin-reference");
    assert_eq!(reference.init(), OK);
    let run = |estimate: i32| {
        let r = Raw::new(&fmu, &format!("zin-{estimate}"));
        assert_eq!(r.set_integer(vr("road.source"), 0), OK);
        assert_eq!(r.set_integer(vr("road.z_in_rate"), estimate), OK);
        assert_eq!(r.set_real(vr("road.z_in"), z0), OK);
        assert_eq!(r.init(), OK);
        r
    };
    let (off, on) = (run(0), run(1));
    let (mut err_off, mut err_on) = (0.0f64, 0.0f64);
    let h = 1e-3;
    for k in 0..3000 {
        let t = k as f64 * h;
        for r in [&off, &on] {
            assert_eq!(r.set_real(vr("road.z_in"), z0 * (w * t).cos()), OK);
            assert_eq!(r.do_step(t, h), OK);
        }
        assert_eq!(reference.do_step(t, h), OK);
        let x = reference.get_real(vr("body.x")).1;
        err_off = err_off.max((off.get_real(vr("body.x")).1 - x).abs());
        err_on = err_on.max((on.get_real(vr("body.x")).1 - x).abs());
    }
    println!("body.x error against the harmonic road: held {err_off:.3e} m, estimated rate {err_on:.3e} m");
    assert!(err_off > 1e-4, "the held road is visibly off ({err_off})");
    assert!(
        err_on < err_off / 20.0,
        "the estimate removes the error: {err_on} vs {err_off}"
    );
}

#[test]
fn a_stiff_model_is_detected_early_and_discarded_with_the_reason() {
    // The case: a 10⁹ N·s/m damper on the 1.44 kg sensor of the platform, random road.
    // The step size is held at the explicit pair's stability limit; the step is refused as
    // stiff long before the 10⁶-step budget is spent, and shorter steps go on.
    let fmu = load();
    let name = "stiff-platform";
    let r = Raw::new(&fmu, name);
    assert_eq!(r.set_integer(fmu.vr("plant").unwrap(), 1), OK);
    assert_eq!(r.set_integer(fmu.vr("road.source").unwrap(), 3), OK);
    assert_eq!(
        r.set_integer(fmu.vr("road.random.components").unwrap(), 64),
        OK
    );
    assert_eq!(r.set_real(fmu.vr("sensor.m").unwrap(), 1.44), OK);
    assert_eq!(r.set_real(fmu.vr("sensor.c_abs").unwrap(), 1e9), OK);
    assert_eq!(r.init(), OK);
    assert_eq!(r.do_step(0.0, 0.01), DISCARD);
    let why = logged(name, "stiff").expect("the discard says the model is stiff");
    assert!(
        !why.contains("ran out"),
        "stopped early, not by the budget: {why}"
    );
    // |λ| ≈ c/m = 6.9e8 1/s is what the message reports.
    let lambda: f64 = why
        .split("|λ| ≈ ")
        .nth(1)
        .and_then(|s| s.split(' ').next())
        .and_then(|s| s.parse().ok())
        .expect("the message gives |λ|");
    assert!(
        (lambda / (1e9 / 1.44) - 1.0).abs() < 0.3,
        "|λ| = {lambda:e}"
    );
    assert_eq!(
        r.do_step(0.0, 1e-5),
        OK,
        "a step within the budget completes"
    );
}

/// An empty event info.
fn event_info() -> fmi::fmi2::binding::fmi2EventInfo {
    fmi::fmi2::binding::fmi2EventInfo {
        newDiscreteStatesNeeded: 0,
        terminateSimulation: 0,
        nominalsOfContinuousStatesChanged: 0,
        valuesOfContinuousStatesChanged: 0,
        nextEventTimeDefined: 0,
        nextEventTime: 0.0,
    }
}

/// The FMU's library for raw instances: its functions, logger callbacks and GUID.
fn library(fmu: &qzs_controller::fmu::Fmu) -> (Fmi2Binding, CallbackFunctions, CString) {
    let b = fmu.import().binding("QzsSensor").unwrap();
    let guid = CString::new(fmu.import().model_description().guid.as_str()).unwrap();
    (b, CallbackFunctions::default(), guid)
}

/// A Model Exchange instance `name` through initialisation and event mode into continuous-time
/// mode (each call checked), with `state` set at t = 0.25 s.
///
/// # Safety
/// `b` is the loaded library's binding.
unsafe fn me_in_continuous_time(
    b: &Fmi2Binding,
    name: &str,
    guid: &CString,
    callbacks: &CallbackFunctions,
    state: &[f64; 6],
) -> fmi2Component {
    let me = Raw::instantiate_with(b, name, 0, guid, callbacks);
    assert!(!me.is_null(), "Model Exchange is instantiated");
    let mut info = event_info();
    // SAFETY: `me` is a live instance of `b`'s library; the pointers outlive the calls.
    unsafe {
        assert_eq!(b.fmi2SetupExperiment(me, 0, 0.0, 0.0, 0, 0.0), OK);
        assert_eq!(b.fmi2EnterInitializationMode(me), OK);
        assert_eq!(b.fmi2ExitInitializationMode(me), OK);
        assert_eq!(b.fmi2NewDiscreteStates(me, &mut info), OK);
        assert_eq!(b.fmi2EnterContinuousTimeMode(me), OK);
        assert_eq!(b.fmi2SetTime(me, 0.25), OK);
        assert_eq!(b.fmi2SetContinuousStates(me, state.as_ptr(), 6), OK);
    }
    me
}

/// In Initialization Mode, directional derivatives of the initial unknowns with respect to
/// parameters (FMI 2.0.5 §2.2.8), against the analytic ones: ∂x_body/∂body.x0 = 1 and, off
/// rest, ∂a_body/∂body.m = −a_body/m (the forces on the body do not depend on its mass).
///
/// # Safety
/// `me` is a live instance of `b`'s library in Initialization Mode.
unsafe fn initial_directional_derivatives(
    fmu: &qzs_controller::fmu::Fmu,
    b: &Fmi2Binding,
    me: fmi2Component,
) {
    // SAFETY: `me` is live (the caller's contract); the pointers outlive the calls.
    unsafe {
        let vr = |n: &str| fmu.vr(n).unwrap();
        let (x0, mass) = (vr("body.x0"), vr("body.m"));
        assert_eq!(b.fmi2SetReal(me, &x0, 1, &0.01), OK);
        let (mut d, mut a, mut m) = (0.0, 0.0, 0.0);
        let x_body = vr("state.x_body");
        assert_eq!(
            b.fmi2GetDirectionalDerivative(me, &x_body, 1, &x0, 1, &1.0, &mut d),
            OK
        );
        assert!((d - 1.0).abs() < 1e-8, "∂x_body/∂body.x0 = {d}");
        let acc = vr("der(state.v_body)");
        assert_eq!(b.fmi2GetReal(me, &acc, 1, &mut a), OK);
        assert_eq!(b.fmi2GetReal(me, &mass, 1, &mut m), OK);
        assert_eq!(
            b.fmi2GetDirectionalDerivative(me, &acc, 1, &mass, 1, &1.0, &mut d),
            OK
        );
        assert!(
            a.abs() > 0.1 && (d + a / m).abs() < 1e-8 * (a / m).abs(),
            "{d} vs {}",
            -a / m
        );
        // A state is not a known here, a parameter not an unknown.
        assert_eq!(
            b.fmi2GetDirectionalDerivative(me, &x_body, 1, &x_body, 1, &1.0, &mut d),
            ERROR
        );
        assert!(last_error("me-machine").contains("not a known in initialization mode"));
        assert_eq!(
            b.fmi2GetDirectionalDerivative(me, &mass, 1, &x0, 1, &1.0, &mut d),
            ERROR
        );
        assert!(last_error("me-machine").contains("not an initial unknown"));
        assert_eq!(b.fmi2SetReal(me, &x0, 1, &0.0), OK);
    }
}

#[test]
fn model_exchange_follows_its_state_machine_and_refuses_the_other_interface() {
    let fmu = load();
    let (b, callbacks, guid) = library(&fmu);
    let me = Raw::instantiate_with(&b, "me-machine", 0, &guid, &callbacks);
    assert!(!me.is_null(), "Model Exchange is instantiated");
    let mut x = [0.0; 6];
    let mut info = event_info();
    let (mut enter, mut terminate) = (1, 1);
    unsafe {
        // Not yet in a mode: the ME calls of the modes are refused, a CS call always is.
        assert_eq!(b.fmi2SetTime(me, 0.1), ERROR);
        assert_eq!(b.fmi2DoStep(me, 0.0, 0.01, 1), ERROR);
        assert!(last_error("me-machine").contains("Co-Simulation function"));
        assert_eq!(
            b.fmi2GetNominalsOfContinuousStates(me, x.as_mut_ptr(), 6),
            OK
        );
        assert_eq!(x, qzs_model::state::NOMINALS);
        assert_eq!(b.fmi2SetupExperiment(me, 0, 0.0, 0.0, 0, 0.0), OK);
        assert_eq!(b.fmi2EnterInitializationMode(me), OK);
        initial_directional_derivatives(&fmu, &b, me);
        assert_eq!(b.fmi2ExitInitializationMode(me), OK);
        // Event mode.
        assert_eq!(b.fmi2SetContinuousStates(me, x.as_ptr(), 6), ERROR);
        assert_eq!(b.fmi2NewDiscreteStates(me, &mut info), OK);
        assert_eq!(
            (
                info.newDiscreteStatesNeeded,
                info.terminateSimulation,
                info.nextEventTimeDefined
            ),
            (0, 0, 0)
        );
        assert_eq!(b.fmi2EnterContinuousTimeMode(me), OK);
        // Continuous-time mode: states in, derivatives out.
        assert_eq!(b.fmi2NewDiscreteStates(me, &mut info), ERROR);
        let state = [1e-3, 0.0, 2e-3, 0.0, -1e-3, 0.0];
        assert_eq!(b.fmi2SetTime(me, 0.25), OK);
        assert_eq!(b.fmi2SetContinuousStates(me, state.as_ptr(), 6), OK);
        assert_eq!(
            b.fmi2SetContinuousStates(me, state.as_ptr(), 5),
            ERROR,
            "nx must be 6"
        );
        let bad = [f64::NAN; 6];
        assert_eq!(b.fmi2SetContinuousStates(me, bad.as_ptr(), 6), ERROR);
        assert_eq!(b.fmi2GetContinuousStates(me, x.as_mut_ptr(), 6), OK);
        assert_eq!(x, state, "the states set are the states read");
        let mut dx = [0.0; 6];
        assert_eq!(b.fmi2GetDerivatives(me, dx.as_mut_ptr(), 6), OK);
        // der(x) = v for every entry.
        assert_eq!([dx[0], dx[2], dx[4]], [state[1], state[3], state[5]]);
        assert_eq!(b.fmi2GetEventIndicators(me, std::ptr::null_mut(), 0), OK);
        assert_eq!(b.fmi2GetEventIndicators(me, x.as_mut_ptr(), 1), ERROR);
        assert_eq!(
            b.fmi2CompletedIntegratorStep(me, 1, &mut enter, &mut terminate),
            OK
        );
        assert_eq!((enter, terminate), (0, 0));
        b.fmi2FreeInstance(me);
    }
}

#[test]
fn a_model_exchange_state_beyond_the_bound_is_discarded_and_its_fmu_state_stays_out_of_cs() {
    let fmu = load();
    let (b, callbacks, guid) = library(&fmu);
    let state = [1e-3, 0.0, 2e-3, 0.0, -1e-3, 0.0];
    let (mut enter, mut terminate) = (1, 1);
    unsafe {
        let me = me_in_continuous_time(&b, "me-bound", &guid, &callbacks, &state);
        let mut st: *mut std::ffi::c_void = std::ptr::null_mut();
        assert_eq!(b.fmi2GetFMUstate(me, &mut st), OK);
        // A state far beyond the bound: derivatives are discarded, termination is asked.
        let far = [0.0, 0.0, 1e7, 0.0, 0.0, 0.0];
        let mut dx = [0.0; 6];
        assert_eq!(b.fmi2SetContinuousStates(me, far.as_ptr(), 6), OK);
        assert_eq!(b.fmi2GetDerivatives(me, dx.as_mut_ptr(), 6), DISCARD);
        assert_eq!(
            b.fmi2CompletedIntegratorStep(me, 1, &mut enter, &mut terminate),
            WARNING
        );
        assert_eq!(terminate, 1);
        // A Model Exchange FMU state cannot be set into a Co-Simulation instance.
        assert_eq!(b.fmi2EnterEventMode(me), OK);
        assert_eq!(b.fmi2Terminate(me), OK);
        let mut size = 0usize;
        assert_eq!(b.fmi2SerializedFMUstateSize(me, st, &mut size), OK);
        let mut buf = vec![0 as std::os::raw::c_char; size];
        assert_eq!(b.fmi2SerializeFMUstate(me, st, buf.as_mut_ptr(), size), OK);
        let cs = Raw::new(&fmu, "cs-gets-me-state");
        let mut into_cs: *mut std::ffi::c_void = std::ptr::null_mut();
        let s = b.fmi2DeSerializeFMUstate(cs.c, buf.as_ptr(), size, &mut into_cs);
        assert_eq!(s, OK, "{}", last_error("cs-gets-me-state"));
        assert_eq!(b.fmi2SetFMUstate(cs.c, into_cs), ERROR);
        assert!(last_error("cs-gets-me-state").contains("from a Model Exchange instance"));
        // ME functions on a CS instance are refused.
        assert_eq!(b.fmi2SetTime(cs.c, 0.0), ERROR);
        assert!(last_error("cs-gets-me-state").contains("Model Exchange function"));
        b.fmi2FreeInstance(me);
    }
}

#[test]
fn a_set_relative_tolerance_wins_over_the_importers_and_says_so() {
    let fmu = load();
    let rtol = fmu.vr("solver.rtol").unwrap();
    // The importer's tolerance becomes solver.rtol by default.
    let r = Raw::new(&fmu, "tol-default");
    unsafe {
        assert_eq!(r.b.fmi2SetupExperiment(r.c, 1, 1e-6, 0.0, 0, 0.0), OK);
        assert_eq!(r.b.fmi2EnterInitializationMode(r.c), OK);
    }
    assert_eq!(r.get_real(rtol).1, 1e-6);
    // A value the user set wins, with a warning, in either order.
    let name = "tol-set";
    let u = Raw::new(&fmu, name);
    assert_eq!(u.set_real(rtol, 1e-11), OK);
    unsafe {
        assert_eq!(u.b.fmi2SetupExperiment(u.c, 1, 1e-4, 0.0, 0, 0.0), WARNING);
        assert_eq!(u.b.fmi2EnterInitializationMode(u.c), OK);
    }
    assert_eq!(u.get_real(rtol).1, 1e-11);
    let warned = logged(name, "solver.rtol = 0.00000000001 was set")
        .or_else(|| logged(name, "solver.rtol = 1e-11 was set"))
        .is_some();
    assert!(warned, "the warning names both tolerances");
    assert_eq!(u.set_real(rtol, 1e-7), OK);
    assert_eq!(
        u.get_real(rtol).1,
        1e-7,
        "set after the experiment's tolerance: still the user's"
    );
}

/// The FMU's own state at `r` serialised and read back by instance `other`: the status of
/// fmi2DeSerializeFMUstate.
fn round_trip(r: &Raw, other: &Raw) -> fmi::fmi2::binding::fmi2Status {
    // SAFETY: both instances are live (freed only when dropped), every pointer is to a local
    // that outlives its call, and the buffer is as long as the size passed.
    unsafe {
        let mut s: fmi::fmi2::binding::fmi2FMUstate = std::ptr::null_mut();
        assert_eq!(r.b.fmi2GetFMUstate(r.c, &mut s), OK);
        let mut size = 0usize;
        assert_eq!(r.b.fmi2SerializedFMUstateSize(r.c, s, &mut size), OK);
        let mut buf = vec![0 as std::os::raw::c_char; size];
        assert_eq!(
            r.b.fmi2SerializeFMUstate(r.c, s, buf.as_mut_ptr(), size),
            OK
        );
        let mut s2: fmi::fmi2::binding::fmi2FMUstate = std::ptr::null_mut();
        let status = other
            .b
            .fmi2DeSerializeFMUstate(other.c, buf.as_ptr(), size, &mut s2);
        assert_eq!(r.b.fmi2FreeFMUstate(r.c, &mut s), OK);
        if status == OK {
            assert_eq!(other.b.fmi2FreeFMUstate(other.c, &mut s2), OK);
        }
        status
    }
}

#[test]
fn initial_conditions_are_bounded_as_states_are_and_every_start_serialises() {
    // Issue 19, items 10 and 11: body.v0 = DBL_MAX passed initialisation and body.a read −inf
    // with fmi2OK; body.x0 = 1e9 initialised, then the FMU refused its own serialised state.
    let fmu = load();
    let vr = |n: &str| fmu.vr(n).unwrap();
    let before = MessageLog::global().for_instance("ic").len();
    let r = Raw::new(&fmu, "ic");
    for (name, v) in [("body.v0", f64::MAX), ("body.x0", 1e9), ("wheel.v0", -2e6)] {
        assert_eq!(r.set_real(vr(name), v), ERROR, "{name} = {v:e} is refused");
    }
    let log = MessageLog::global().for_instance("ic");
    assert!(
        log[before..]
            .iter()
            .any(|m| m.text.contains("body.x0 = 1e9 m") && m.text.contains("≤ 1e6 m")),
        "the message names the variable and its bound: {log:?}"
    );
    // At the bounds' edges the start is accepted, its outputs are finite, and the FMU reads
    // back what it serialises.
    let r = Raw::new(&fmu, "ic-edge");
    let other = Raw::new(&fmu, "ic-other");
    assert_eq!(r.set_real(vr("body.x0"), 1e6), OK);
    assert_eq!(r.set_real(vr("sensor.x0"), -1e6), OK);
    assert_eq!(r.set_real(vr("body.v0"), 1e6), OK);
    assert_eq!(r.init(), OK);
    let (s, a) = r.get_real(vr("body.a"));
    assert!(s == OK && a.is_finite(), "body.a = {a} ({s})");
    assert_eq!(other.init(), OK);
    assert_eq!(
        round_trip(&r, &other),
        OK,
        "a state the FMU started from serialises"
    );
}

#[test]
fn a_serialised_state_past_its_stop_time_is_refused() {
    // Issue 19, item 15: such a state was accepted, and then every fmi2DoStep failed.
    let fmu = load();
    let r = Raw::new(&fmu, "stop");
    // SAFETY: `r` is live; every pointer is to a local that outlives its call.
    unsafe {
        assert_eq!(r.b.fmi2SetupExperiment(r.c, 0, 0.0, 0.0, 1, 1.0), OK);
        assert_eq!(r.b.fmi2EnterInitializationMode(r.c), OK);
        assert_eq!(r.b.fmi2ExitInitializationMode(r.c), OK);
        assert_eq!(r.do_step(0.0, 0.5), OK);
        let mut st: *mut std::ffi::c_void = std::ptr::null_mut();
        assert_eq!(r.b.fmi2GetFMUstate(r.c, &mut st), OK);
        let mut size = 0usize;
        assert_eq!(r.b.fmi2SerializedFMUstateSize(r.c, st, &mut size), OK);
        let mut good = vec![0u8; size];
        assert_eq!(
            r.b.fmi2SerializeFMUstate(r.c, st, good.as_mut_ptr() as *mut _, size),
            OK
        );
        let with_stop = |stop: f64| {
            // After magic (8), version (4), GUID (38), variable count (4), phase and interface
            // codes (2) and the start time (8): the stop-time flag, then the stop time.
            let mut b = good.clone();
            assert_eq!(b[64], 1, "the stop time is defined");
            b[65..73].copy_from_slice(&stop.to_le_bytes());
            let n = b.len() - 4;
            let crc = crc32(&b[..n]);
            b[n..].copy_from_slice(&crc.to_le_bytes());
            b
        };
        let status = |bytes: &[u8]| {
            let mut out: *mut std::ffi::c_void = std::ptr::null_mut();
            let s =
                r.b.fmi2DeSerializeFMUstate(r.c, bytes.as_ptr() as *const _, bytes.len(), &mut out);
            if s == OK {
                assert_eq!(r.b.fmi2SetFMUstate(r.c, out), OK);
                assert_eq!(r.b.fmi2FreeFMUstate(r.c, &mut out), OK);
            }
            s
        };
        assert_eq!(
            status(&with_stop(1.0)),
            OK,
            "the state as it was (checksum recomputed)"
        );
        assert_eq!(status(&with_stop(0.75)), OK, "a stop time still ahead");
        assert_eq!(
            status(&with_stop(0.25)),
            ERROR,
            "time 0.5 s past the stop time"
        );
        assert_eq!(
            status(&with_stop(-1.0)),
            ERROR,
            "stop time before the start"
        );
        let log = MessageLog::global().for_instance("stop");
        assert!(
            log.iter()
                .any(|m| m.text.contains("past its stop time 0.25 s")),
            "{log:?}"
        );
        assert_eq!(
            r.do_step(0.5, 0.25),
            OK,
            "the instance goes on from the accepted state"
        );
        assert_eq!(r.b.fmi2FreeFMUstate(r.c, &mut st), OK);
    }
}

#[test]
fn inputs_are_bounded_and_no_non_finite_value_is_answered_ok() {
    // Issue 19, items 12 and 13: road.z_in = DBL_MAX and a derivative of ±DBL_MAX were
    // accepted and later outputs read ±inf with fmi2OK; in Model Exchange, fmi2GetReal of a
    // derivative at a state of DBL_MAX read ±inf with fmi2OK while fmi2GetDerivatives
    // discarded.
    let fmu = load();
    let vr = |n: &str| fmu.vr(n).unwrap();
    let r = Raw::new(&fmu, "inputs");
    assert_eq!(r.set_real(vr("road.z_in"), f64::MAX), ERROR);
    assert_eq!(r.set_real(vr("actuator.f_ext"), 2e9), ERROR);
    assert_eq!(r.set_real(vr("road.z_in"), 1e6), OK, "the range's edge");
    assert_eq!(r.set_real(vr("road.z_in"), 0.0), OK);
    // SAFETY: `r` is live; the arrays outlive the calls.
    unsafe {
        let (z, order) = ([vr("road.z_in")], [1]);
        for (v, want) in [(f64::MAX, ERROR), (-2e6, ERROR), (1e6, OK), (0.0, OK)] {
            assert_eq!(
                r.b.fmi2SetRealInputDerivatives(r.c, z.as_ptr(), 1, order.as_ptr(), [v].as_ptr()),
                want,
                "derivative {v:e} m/s"
            );
        }
    }
    let log = MessageLog::global().for_instance("inputs");
    assert!(
        log.iter()
            .any(|m| m.text.contains("must be within ±1e6 m/s")),
        "{log:?}"
    );
    let (b, callbacks, guid) = library(&fmu);
    // SAFETY: `me` is a live instance of `b`'s library; the pointers outlive the calls.
    unsafe {
        let me = me_in_continuous_time(&b, "me-inf", &guid, &callbacks, &[f64::MAX; 6]);
        let mut dx = [0.0; 6];
        assert_eq!(b.fmi2GetDerivatives(me, dx.as_mut_ptr(), 6), DISCARD);
        let (refs, mut out) = ([vr("der(state.v_body)"), vr("body.a")], [0.0; 2]);
        for k in 0..2 {
            let s = b.fmi2GetReal(me, refs[k..].as_ptr(), 1, out[k..].as_mut_ptr());
            assert!(
                s == DISCARD || (s == OK && out[k].is_finite()),
                "value reference {}: status {s}, value {}",
                refs[k],
                out[k]
            );
        }
        b.fmi2FreeInstance(me);
    }
}

#[test]
fn directional_derivatives_and_calculated_parameters_are_finite_or_discarded() {
    // Found by the fuzz once it drew DBL_MAX for its values.
    let fmu = load();
    let vr = |n: &str| fmu.vr(n).unwrap();
    // A directional derivative along a seed of DBL_MAX overflows: Discard, not OK with ±inf.
    let r = Raw::new(&fmu, "seeds");
    assert_eq!(r.init(), OK);
    let (unknown, known) = ([vr("der(state.v_body)")], [vr("state.x_body")]);
    let mut out = [0.0];
    // SAFETY: `r` is live; the arrays outlive the call.
    let s = unsafe {
        r.b.fmi2GetDirectionalDerivative(
            r.c,
            unknown.as_ptr(),
            1,
            known.as_ptr(),
            1,
            [f64::MAX].as_ptr(),
            out.as_mut_ptr(),
        )
    };
    assert!(
        s == DISCARD || (s == OK && out[0].is_finite()),
        "{} ({s})",
        out[0]
    );
    // A calculated parameter of values that overflow it (sensor.beta of k3 = DBL_MAX read NaN
    // with fmi2OK).
    let calc = Raw::new(&fmu, "calculated");
    // SAFETY: `calc` is live.
    unsafe {
        assert_eq!(calc.b.fmi2SetupExperiment(calc.c, 0, 0.0, 0.0, 0, 0.0), OK);
        assert_eq!(calc.b.fmi2EnterInitializationMode(calc.c), OK);
    }
    assert_eq!(calc.set_real(vr("sensor.k3"), f64::MAX), OK);
    assert_eq!(calc.get_real(vr("sensor.beta")).0, DISCARD);
    assert_eq!(calc.set_real(vr("sensor.k3"), 100.0), OK);
    let (s, beta) = calc.get_real(vr("sensor.beta"));
    assert!(s == OK && beta.is_finite(), "sensor.beta = {beta} ({s})");
}

#[test]
fn model_exchange_derivatives_and_nominals_answer_in_initialization_mode() {
    // Issue 19, item 1: FMI 2.0.5 §3.2.3 allows both in Initialization Mode (its table and the
    // note under the state chart); they returned fmi2Error.
    let fmu = load();
    let (b, callbacks, guid) = library(&fmu);
    let body_x0 = [fmu.vr("body.x0").unwrap()];
    // SAFETY: `me` is a live instance of `b`'s library; the arrays outlive the calls.
    unsafe {
        let me = Raw::instantiate_with(&b, "me-init", 0, &guid, &callbacks);
        assert_eq!(b.fmi2SetupExperiment(me, 0, 0.0, 0.0, 0, 0.0), OK);
        assert_eq!(b.fmi2EnterInitializationMode(me), OK);
        assert_eq!(b.fmi2SetReal(me, body_x0.as_ptr(), 1, [0.01].as_ptr()), OK);
        let (mut during, mut after, mut nominal) = ([0.0; 6], [0.0; 6], [0.0; 6]);
        assert_eq!(b.fmi2GetDerivatives(me, during.as_mut_ptr(), 6), OK);
        assert_eq!(
            b.fmi2GetNominalsOfContinuousStates(me, nominal.as_mut_ptr(), 6),
            OK
        );
        assert!(nominal.iter().all(|n| *n > 0.0), "{nominal:?}");
        assert!(
            during.iter().any(|d| *d != 0.0),
            "the displaced body accelerates: {during:?}"
        );
        assert_eq!(b.fmi2ExitInitializationMode(me), OK);
        assert_eq!(b.fmi2GetDerivatives(me, after.as_mut_ptr(), 6), OK);
        assert_eq!(
            during, after,
            "the same derivatives as after initialisation"
        );
        b.fmi2FreeInstance(me);
    }
}

#[test]
fn a_road_is_only_evaluated_where_it_is_accurate() {
    // Issue 19, item 14: road.z read 16 m at t = 5.1e14 s (ISO road) and +inf at 1e86 s with
    // fmi2OK. The harmonic road at ω = 6 rad/s is accurate for |t| ≤ 1e9 rad / ω.
    let fmu = load();
    let omega = [fmu.vr("road.omega").unwrap()];
    let limit = qzs_model::MAX_ROAD_PHASE / 6.0;
    let start = |r: &Raw, t0: f64| -> fmi::fmi2::binding::fmi2Status {
        // SAFETY: `r` is live; the arrays outlive the calls.
        unsafe {
            assert_eq!(r.b.fmi2SetupExperiment(r.c, 0, 0.0, t0, 0, 0.0), OK);
            assert_eq!(r.b.fmi2EnterInitializationMode(r.c), OK);
            assert_eq!(r.b.fmi2SetReal(r.c, omega.as_ptr(), 1, [6.0].as_ptr()), OK);
            r.b.fmi2ExitInitializationMode(r.c)
        }
    };
    let r = Raw::new(&fmu, "road-far");
    assert_eq!(start(&r, 2.0 * limit), ERROR, "a start beyond the limit");
    let log = MessageLog::global().for_instance("road-far");
    assert!(
        log.iter().any(|m| m.text.contains("loses its accuracy")),
        "{log:?}"
    );
    let r = Raw::new(&fmu, "road-edge");
    let t0 = limit - 0.5;
    assert_eq!(start(&r, t0), OK);
    assert_eq!(r.do_step(t0, 1.0), DISCARD, "a step across the limit");
    assert_eq!(r.do_step(t0, 0.25), OK, "the instance goes on below it");
    let (s, z) = r.get_real(fmu.vr("road.z").unwrap());
    assert!(s == OK && z.abs() <= 0.035 + 1e-12, "road.z = {z}");
    let (b, callbacks, guid) = library(&fmu);
    // SAFETY: `me` is a live instance of `b`'s library.
    unsafe {
        let me = me_in_continuous_time(&b, "road-me", &guid, &callbacks, &[0.0; 6]);
        let default_limit = qzs_model::MAX_ROAD_PHASE / 6.0;
        assert_eq!(b.fmi2SetTime(me, 2.0 * default_limit), ERROR);
        assert_eq!(b.fmi2SetTime(me, 0.5 * default_limit), OK);
        b.fmi2FreeInstance(me);
    }
}
