//! Helpers for the integration tests: the packed FMU (built once per test process) and a raw
//! instance for calls the `fmi` crate does not wrap (the closed-form linear references are the
//! `qzs-reference` crate's).

use fmi::fmi2::binding::{fmi2Component, fmi2Status, Fmi2Binding};
use fmi::fmi2::CallbackFunctions;
use fmi::traits::FmiImport;
use qzs_controller::fmu::Fmu;
use std::ffi::CString;
use std::path::PathBuf;
use std::sync::OnceLock;

/// Path of the packed FMU, built (release) and packed on first use in this process.
pub fn fmu_path() -> PathBuf {
    static PATH: OnceLock<PathBuf> = OnceLock::new();
    PATH.get_or_init(|| qzs_model_description::build_fmu().expect("building and packing the FMU"))
        .clone()
}

/// The FMU, loaded through the `fmi` crate.
pub fn load() -> Fmu {
    Fmu::load(&fmu_path()).expect("loading the FMU")
}

/// `fmi2OK`.
pub const OK: fmi2Status = 0;
/// `fmi2Warning`.
pub const WARNING: fmi2Status = 1;
/// `fmi2Discard`.
pub const DISCARD: fmi2Status = 2;
/// `fmi2Error`.
pub const ERROR: fmi2Status = 3;

/// An instance driven through the raw C API of the loaded library.
pub struct Raw {
    /// The library's functions.
    pub b: Fmi2Binding,
    /// The component.
    pub c: fmi2Component,
    _callbacks: Box<CallbackFunctions>,
}

impl Raw {
    /// Instantiates a Co-Simulation instance called `name` with the `fmi` crate's logger
    /// callbacks (messages go to `log`, collected by `MessageLog`).
    pub fn new(fmu: &Fmu, name: &str) -> Raw {
        let b = fmu
            .import()
            .binding("QzsSensor")
            .expect("loading the shared library");
        let callbacks = Box::<CallbackFunctions>::default();
        let guid = CString::new(fmu.import().model_description().guid.as_str()).unwrap();
        let c = Self::instantiate_with(&b, name, 1, &guid, &callbacks);
        assert!(!c.is_null(), "fmi2Instantiate returned null");
        Raw {
            b,
            c,
            _callbacks: callbacks,
        }
    }

    /// Calls fmi2Instantiate with the given type and GUID (may return null).
    pub fn instantiate_with(
        b: &Fmi2Binding,
        name: &str,
        fmu_type: i32,
        guid: &CString,
        callbacks: &CallbackFunctions,
    ) -> fmi2Component {
        let name = CString::new(name).unwrap();
        let res = CString::new("file:///tmp").unwrap();
        // SAFETY: every pointer is to a live CString or to `callbacks`, which outlive the call;
        // the binding was loaded from the FMU's own library.
        unsafe {
            b.fmi2Instantiate(
                name.as_ptr(),
                fmu_type as _,
                guid.as_ptr(),
                res.as_ptr(),
                callbacks as *const CallbackFunctions as *const _,
                0,
                0,
            )
        }
    }

    /// fmi2SetupExperiment(no tolerance, start 0, no stop), enter and exit initialisation.
    pub fn init(&self) -> fmi2Status {
        // SAFETY: `self.c` is a live instance of this binding (freed only in Drop).
        unsafe {
            let s = self.b.fmi2SetupExperiment(self.c, 0, 0.0, 0.0, 0, 0.0);
            if s != OK {
                return s;
            }
            let s = self.b.fmi2EnterInitializationMode(self.c);
            if s != OK {
                return s;
            }
            self.b.fmi2ExitInitializationMode(self.c)
        }
    }

    /// fmi2SetReal of one value.
    pub fn set_real(&self, vr: u32, v: f64) -> fmi2Status {
        // SAFETY: a live instance; `vr` and `v` are one-element arrays on the stack.
        unsafe { self.b.fmi2SetReal(self.c, &vr, 1, &v) }
    }

    /// fmi2SetInteger of one value.
    pub fn set_integer(&self, vr: u32, v: i32) -> fmi2Status {
        // SAFETY: a live instance; `vr` and `v` are one-element arrays on the stack.
        unsafe { self.b.fmi2SetInteger(self.c, &vr, 1, &v) }
    }

    /// fmi2GetReal of one value.
    pub fn get_real(&self, vr: u32) -> (fmi2Status, f64) {
        let mut v = f64::NAN;
        // SAFETY: a live instance; `vr` and `v` are one-element arrays on the stack.
        let s = unsafe { self.b.fmi2GetReal(self.c, &vr, 1, &mut v) };
        (s, v)
    }

    /// fmi2DoStep.
    pub fn do_step(&self, t: f64, h: f64) -> fmi2Status {
        // SAFETY: `self.c` is a live instance of this binding.
        unsafe { self.b.fmi2DoStep(self.c, t, h, 1) }
    }
}

impl Drop for Raw {
    fn drop(&mut self) {
        // SAFETY: `self.c` is live and freed only here, once.
        unsafe { self.b.fmi2FreeInstance(self.c) }
    }
}

/// Sets the FMU's initial positions and velocities (`<dof>.x0`, `<dof>.v0`) of a plant with
/// `x0.len()` degrees of freedom (3: wheel, body, sensor; 2: body, sensor).
pub fn set_initial_state(s: &mut qzs_controller::fmu::Session<'_>, x0: &[f64], v0: &[f64]) {
    let names: &[&str] = if x0.len() == 3 {
        &["wheel", "body", "sensor"]
    } else {
        &["body", "sensor"]
    };
    for (d, n) in names.iter().enumerate() {
        s.set_reals(&[(&format!("{n}.x0"), x0[d]), (&format!("{n}.v0"), v0[d])])
            .unwrap();
    }
}
