//! A session with the QZS sensor FMU through the `fmi` crate (libloading): load the archive,
//! set parameters by name, step, read outputs. Messages the FMU logs arrive through the `log`
//! crate; [`MessageLog`] collects them.

use fmi::fmi2::import::Fmi2Import;
use fmi::fmi2::instance::{CoSimulation, Common, InstanceCS};
use fmi::traits::FmiImport;
use std::path::Path;
use std::sync::{Mutex, OnceLock};

/// Why a call of an FMU session failed.
#[derive(Debug, thiserror::Error)]
pub enum FmuError {
    /// The archive could not be loaded.
    #[error("loading FMU {path}")]
    Load {
        /// The archive.
        path: String,
        /// Why.
        #[source]
        source: fmi::Error,
    },
    /// No variable of that name.
    #[error("the FMU has no variable named {0:?}")]
    NoVariable(String),
    /// A variable an importer may not set.
    #[error("{name} is {what} of the FMU, not an input or a parameter: it cannot be set")]
    NotSettable {
        /// The variable.
        name: String,
        /// What it is (`an output`, …).
        what: &'static str,
    },
    /// An FMI call returned an error status.
    #[error("{call} failed: {reason}")]
    Call {
        /// The call, with its arguments where they help.
        call: String,
        /// The status or the FMU's messages.
        reason: String,
    },
    /// A step the FMU did not complete.
    #[error(transparent)]
    Step(#[from] StepFailure),
    /// No FMU where the commands look for it.
    #[error("{0}")]
    NotFound(String),
}

/// Result of an FMU session call.
pub type Result<T, E = FmuError> = std::result::Result<T, E>;

/// One message the FMU sent to the importer's logger.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Message {
    /// Instance name.
    pub instance: String,
    /// `log` level the status maps to (Error, Warn, Info, Trace).
    pub level: log::Level,
    /// The text.
    pub text: String,
}

/// A `log` sink that keeps the FMU's messages and echoes warnings and errors to stderr when
/// asked to.
pub struct MessageLog {
    messages: Mutex<Vec<Message>>,
    echo: std::sync::atomic::AtomicBool,
}

static MESSAGE_LOG: OnceLock<&'static MessageLog> = OnceLock::new();

impl MessageLog {
    /// The process-wide message log, installed as the `log` logger on first use.
    pub fn global() -> &'static MessageLog {
        MESSAGE_LOG.get_or_init(|| {
            let l: &'static MessageLog = Box::leak(Box::new(MessageLog {
                messages: Mutex::new(Vec::new()),
                echo: false.into(),
            }));
            if log::set_logger(l).is_ok() {
                log::set_max_level(log::LevelFilter::Trace);
            }
            l
        })
    }

    /// Echo warnings and errors to stderr from now on (or stop).
    pub fn set_echo(&self, on: bool) {
        self.echo.store(on, std::sync::atomic::Ordering::Relaxed);
    }

    /// Messages logged so far by instance `instance`.
    pub fn for_instance(&self, instance: &str) -> Vec<Message> {
        self.messages
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .iter()
            .filter(|m| m.instance == instance)
            .cloned()
            .collect()
    }
}

impl MessageLog {
    /// Removes and returns the messages of instance `instance` (bulk runs drain each
    /// instance's messages so that the log does not grow with the number of runs).
    pub fn take_instance(&self, instance: &str) -> Vec<Message> {
        let mut all = self.messages.lock().unwrap_or_else(|e| e.into_inner());
        let (mine, rest): (Vec<Message>, Vec<Message>) =
            all.drain(..).partition(|m| m.instance == instance);
        *all = rest;
        mine
    }
}

impl log::Log for MessageLog {
    fn enabled(&self, _: &log::Metadata) -> bool {
        true
    }
    fn log(&self, record: &log::Record) {
        // Only the FMI logger callback (module "logger") carries FMU messages.
        if record.module_path() != Some("logger") {
            return;
        }
        let m = Message {
            instance: record.target().to_string(),
            level: record.level(),
            text: record.args().to_string(),
        };
        if self.echo.load(std::sync::atomic::Ordering::Relaxed) && m.level <= log::Level::Warn {
            crate::progress::warn(&format!("[{}] {}: {}", m.level, m.instance, m.text));
        }
        self.messages
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .push(m);
    }
    fn flush(&self) {}
}

/// An `fmi2DoStep` the FMU did not complete: where, with which status, and why (the last
/// warning or error the instance logged).
#[derive(Clone, Debug, PartialEq)]
pub struct StepFailure {
    /// Communication time at the start of the step [s].
    pub time: f64,
    /// Step size [s].
    pub h: f64,
    /// The status (`Discard`, `Error`, …).
    pub status: String,
    /// The FMU's message, if it logged one.
    pub reason: Option<String>,
}

impl std::fmt::Display for StepFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let (t, h) = (
            crate::format::short(self.time),
            crate::format::short(self.h),
        );
        write!(
            f,
            "the FMU did not complete the step from t = {t} s (h = {h} s, status {}): ",
            self.status
        )?;
        match &self.reason {
            Some(r) => write!(f, "{r}"),
            None => write!(f, "it logged no reason"),
        }
    }
}

impl std::error::Error for StepFailure {}

/// A variable of a loaded FMU, resolved once by name: the calls in a loop take it instead of
/// looking the name up in the model description each time.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Handle {
    /// The variable's name (for messages).
    pub name: String,
    /// Its value reference.
    pub vr: u32,
}

/// A loaded FMU archive (extracted to a temporary folder, library loaded on instantiation).
pub struct Fmu {
    import: Fmi2Import,
}

impl Fmu {
    /// Loads the `.fmu` at `path`.
    pub fn load(path: &Path) -> Result<Fmu> {
        MessageLog::global();
        let import: Fmi2Import = fmi::import::from_path(path).map_err(|source| FmuError::Load {
            path: path.display().to_string(),
            source,
        })?;
        Ok(Fmu { import })
    }

    /// Value reference of the variable `name`.
    pub fn vr(&self, name: &str) -> Result<u32> {
        Ok(self
            .import
            .model_description()
            .model_variable_by_name(name)
            .map_err(|_| FmuError::NoVariable(name.into()))?
            .value_reference)
    }

    /// The variable `name` if an importer may set it (a parameter or an input), resolved.
    pub fn input(&self, name: &str) -> Result<Handle> {
        Ok(Handle {
            name: name.into(),
            vr: self.settable_vr(name)?,
        })
    }

    /// The value reference of `name` if it is a variable an importer may set (a parameter or
    /// an input); otherwise an error saying what it is.
    pub fn settable_vr(&self, name: &str) -> Result<u32> {
        use fmi::schema::fmi2::Causality;
        let var = self
            .import
            .model_description()
            .model_variable_by_name(name)
            .map_err(|_| FmuError::NoVariable(name.into()))?;
        let what = match var.causality {
            Causality::Parameter | Causality::Input => return Ok(var.value_reference),
            Causality::Output => "an output",
            Causality::CalculatedParameter => "a calculated parameter",
            Causality::Local => "a local variable",
            Causality::Independent => "the independent variable (time)",
        };
        Err(FmuError::NotSettable {
            name: name.into(),
            what,
        })
    }

    /// A new Co-Simulation instance named `name`.
    pub fn instantiate(&self, name: &str) -> Result<Session<'_>> {
        let instance = self
            .import
            .instantiate_cs(name, false, false)
            .map_err(|e| FmuError::Call {
                call: format!("fmi2Instantiate of {name:?}"),
                reason: e.to_string(),
            })?;
        Ok(Session {
            fmu: self,
            instance,
            name: name.to_string(),
            time: 0.0,
        })
    }

    /// The raw import (for tests that exercise the C API directly).
    pub fn import(&self) -> &Fmi2Import {
        &self.import
    }
}

/// One FMU instance being driven.
pub struct Session<'a> {
    fmu: &'a Fmu,
    /// The `fmi` crate's instance.
    pub instance: InstanceCS,
    name: String,
    /// Current communication time [s].
    pub time: f64,
}

fn status<T>(what: &str, r: std::result::Result<T, fmi::fmi2::Fmi2Error>) -> Result<T> {
    r.map_err(|e| FmuError::Call {
        call: what.into(),
        reason: e.to_string(),
    })
}

impl<'a> Session<'a> {
    /// The FMU this instance belongs to.
    pub fn fmu(&self) -> &'a Fmu {
        self.fmu
    }

    /// Instance name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Messages this instance has logged.
    pub fn messages(&self) -> Vec<Message> {
        MessageLog::global().for_instance(&self.name)
    }

    /// Sets the Real variable `h` (resolved with [`Fmu::input`]).
    pub fn set_real(&mut self, h: &Handle, v: f64) -> Result<()> {
        status(
            &format!("fmi2SetReal({} = {v})", h.name),
            self.instance.set_real(&[h.vr], &[v]),
        )
        .map(|_| ())
    }

    /// Sets Real variables by name (each looked up once, for assignments from a config).
    pub fn set_reals(&mut self, values: &[(&str, f64)]) -> Result<()> {
        for (name, v) in values {
            let h = self.fmu.input(name)?;
            self.set_real(&h, *v)?;
        }
        Ok(())
    }

    /// Sets Integer variables by name.
    pub fn set_integers(&mut self, values: &[(&str, i32)]) -> Result<()> {
        for (name, v) in values {
            let vr = self.fmu.settable_vr(name)?;
            status(
                &format!("fmi2SetInteger({name} = {v})"),
                self.instance.set_integer(&[vr], &[*v]),
            )?;
        }
        Ok(())
    }

    /// `fmi2SetupExperiment` (no tolerance: the FMU's own `solver.rtol` applies), enter and
    /// exit initialisation mode. Warnings from the FMU are kept in [`Session::messages`].
    pub fn initialize(&mut self, start_time: f64, stop_time: Option<f64>) -> Result<()> {
        status(
            "fmi2SetupExperiment",
            Common::setup_experiment(&mut self.instance, None, start_time, stop_time),
        )?;
        status(
            "fmi2EnterInitializationMode",
            Common::enter_initialization_mode(&mut self.instance),
        )?;
        let r = Common::exit_initialization_mode(&mut self.instance);
        if r.is_err() {
            let why: Vec<String> = self
                .messages()
                .into_iter()
                .filter(|m| m.level == log::Level::Error)
                .map(|m| m.text)
                .collect();
            return Err(FmuError::Call {
                call: "fmi2ExitInitializationMode".into(),
                reason: why.join("; "),
            });
        }
        self.time = start_time;
        Ok(())
    }

    /// One `fmi2DoStep` of `h` seconds; a step the FMU does not complete is a [`StepFailure`]
    /// carrying the FMU's own message.
    pub fn step(&mut self, h: f64) -> Result<()> {
        self.step_to(self.time + h)
    }

    /// One `fmi2DoStep` from the current time to exactly `target` [s] (see [`Session::step`]).
    fn step_to(&mut self, target: f64) -> Result<()> {
        let h = target - self.time;
        if let Err(e) = self.instance.do_step(self.time, h, true) {
            let reason = self
                .messages()
                .into_iter()
                .rev()
                // The `fmi` crate logs fmi2OK as Info and fmi2Discard as Trace.
                .find(|m| m.level != log::Level::Info)
                .map(|m| m.text);
            return Err(StepFailure {
                time: self.time,
                h,
                status: e.to_string(),
                reason,
            }
            .into());
        }
        self.time = target;
        Ok(())
    }

    /// Reads Real variables by value reference.
    pub fn get_reals(&mut self, vrs: &[u32]) -> Result<Vec<f64>> {
        let mut out = vec![0.0; vrs.len()];
        status("fmi2GetReal", self.instance.get_real(vrs, &mut out))?;
        Ok(out)
    }

    /// Steps from the current time to `t_end` at a communication step `h` (the last step
    /// shortened to end exactly at `t_end`), recording the variables `names` after every step
    /// (and once at the start). Returns rows `[time, values…]`.
    pub fn record(&mut self, names: &[&str], t_end: f64, h: f64) -> Result<Vec<Vec<f64>>> {
        self.record_with(names, t_end, h, |_, _| Ok(()))
    }

    /// [`Session::record`], calling `before_step(session, step_end)` before every step (to set
    /// inputs).
    pub fn record_with(
        &mut self,
        names: &[&str],
        t_end: f64,
        h: f64,
        mut before_step: impl FnMut(&mut Self, f64) -> Result<()>,
    ) -> Result<Vec<Vec<f64>>> {
        let vrs: Vec<u32> = names
            .iter()
            .map(|n| self.fmu.vr(n))
            .collect::<Result<_>>()?;
        let t0 = self.time;
        // Whole steps, plus a shorter last one where h does not divide the span (a remainder
        // below 1e-9 steps is round-off, not a step).
        let n = ((t_end - t0) / h - 1e-9).ceil().max(0.0) as usize;
        let mut rows = Vec::with_capacity(n + 1);
        let mut row = |s: &mut Self| -> Result<()> {
            let mut r = vec![s.time];
            r.extend(s.get_reals(&vrs)?);
            rows.push(r);
            Ok(())
        };
        row(self)?;
        for k in 1..=n {
            // Communication points from the start time, not accumulated, to avoid drift.
            let target = (t0 + k as f64 * h).min(t_end);
            before_step(self, target)?;
            self.step_to(target)?;
            row(self)?;
        }
        Ok(rows)
    }
}

/// Environment variable naming the `.fmu` the `qzs` commands load.
pub const FMU_ENV: &str = "QZS_FMU";

/// Where the commands find the FMU: `explicit` (`--fmu`), else `$QZS_FMU`, else
/// `QzsSensor.fmu` beside the `qzs` executable, else `target/fmu/QzsSensor.fmu` of a build
/// tree the executable is in (or of the current folder). Never builds anything.
pub fn locate(explicit: Option<&Path>) -> Result<std::path::PathBuf> {
    if let Some(p) = explicit {
        return existing(p.to_path_buf(), "--fmu");
    }
    if let Some(p) = std::env::var_os(FMU_ENV) {
        return existing(p.into(), FMU_ENV);
    }
    let file = format!("{}.fmu", qzs_model::MODEL_IDENTIFIER);
    let mut candidates = vec![];
    if let Ok(exe) = std::env::current_exe() {
        if let Some(dir) = exe.parent() {
            candidates.push(dir.join(&file));
            // target/release/qzs → target/fmu/QzsSensor.fmu
            candidates.push(dir.join("..").join("fmu").join(&file));
        }
    }
    candidates.push(Path::new("target").join("fmu").join(&file));
    let found = candidates.iter().find(|c| c.is_file());
    found.map(|c| std::fs::canonicalize(c).unwrap_or_else(|_| c.clone())).ok_or_else(|| {
        FmuError::NotFound(format!("no {file} found (looked in {}); build it with `cargo run --release -p qzs-model-description`, or give it with --fmu PATH or {FMU_ENV}=PATH", candidates.iter().map(|c| c.display().to_string()).collect::<Vec<_>>().join(", ")))
    })
}

fn existing(p: std::path::PathBuf, from: &str) -> Result<std::path::PathBuf> {
    if p.is_file() {
        Ok(std::fs::canonicalize(&p).unwrap_or(p))
    } else {
        Err(FmuError::NotFound(format!(
            "{from}: no file at {}",
            p.display()
        )))
    }
}
