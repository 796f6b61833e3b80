//! Bulk FMU experiments through one interface, on two back-ends: in-process instances through
//! the `fmi` crate on all cores (threads, the default), or a Dask cluster through the
//! `qzs_dask` client (see [`dask`] and docs/dask.md).
//!
//! An [`Experiment`] is the steady-state measurement of `qzs run`
//! ([`crate::analysis::run::harmonic_point`]): parameter assignments, a road frequency, a
//! settling time and the periods measured; its result is the [`Measured`] first harmonics or
//! the FMU's refusal with its message. Results arrive in any order, each exactly once, tagged
//! by the experiment's index.

pub mod dask;

use crate::analysis::run::{harmonic_point, Measured};
use crate::config::Config;
use crate::fmu::{Fmu, FmuError, MessageLog, StepFailure};
use rayon::prelude::*;
use std::path::{Path, PathBuf};

/// One steady-state FMU run.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Experiment {
    /// Real parameters and inputs set before initialisation (FMU names).
    pub reals: Vec<(String, f64)>,
    /// Integer parameters set before initialisation.
    pub integers: Vec<(String, i32)>,
    /// Road frequency ω [rad/s].
    pub omega: f64,
    /// Settling time before measuring [s] (rounded up to whole periods).
    pub settle: f64,
    /// Periods measured.
    pub periods: usize,
}

/// Owned parameter assignments of an experiment: (reals, integers).
pub type Assignments = (Vec<(String, f64)>, Vec<(String, i32)>);

impl Experiment {
    /// The explicitly set values of `cfg` as an experiment's owned (reals, integers), to be
    /// extended per experiment.
    pub fn assignments_of(cfg: &Config) -> Assignments {
        let (reals, ints) = cfg.assignments();
        (
            reals.iter().map(|(n, v)| (n.to_string(), *v)).collect(),
            ints.iter().map(|(n, v)| (n.to_string(), *v)).collect(),
        )
    }
}

/// What one experiment gave.
#[derive(Clone, Debug, PartialEq)]
pub enum Outcome {
    /// The steady-state measurement, and the warnings the FMU logged in the run.
    Measured(Measured, Vec<String>),
    /// The FMU did not complete a step (a motion that grew to a bound, a budget, stiffness).
    Stopped(StepFailure),
    /// The FMU refused the experiment (its message), or the back-end could not run it.
    Failed(String),
}

impl Outcome {
    /// Why the experiment gave no measurement, in one line (`None` for a measurement).
    pub fn failure(&self) -> Option<String> {
        match self {
            Outcome::Measured(..) => None,
            Outcome::Stopped(f) => Some(f.to_string()),
            Outcome::Failed(why) => Some(why.clone()),
        }
    }
}

/// Where experiments run.
#[derive(Clone, Debug, PartialEq)]
pub enum Backend {
    /// In-process FMU instances on all cores.
    Threads,
    /// A Dask cluster through the `qzs_dask` client.
    Dask(dask::DaskTarget),
}

impl Backend {
    /// The back-end of a `--dask` option: absent, threads; without a value, `$QZS_DASK`, else
    /// a LocalCluster; else the value (see [`dask::DaskTarget::parse`]).
    pub fn from_option(dask: Option<&str>) -> Result<Backend, String> {
        match dask {
            None => Ok(Backend::Threads),
            Some("") => match std::env::var(dask::DASK_ENV) {
                Ok(env) => dask::DaskTarget::parse(&env)
                    .map(Backend::Dask)
                    .map_err(|e| format!("${}: {e}", dask::DASK_ENV)),
                Err(_) => Ok(Backend::Dask(dask::DaskTarget::Local(None))),
            },
            Some(v) => dask::DaskTarget::parse(v).map(Backend::Dask),
        }
    }

    /// Its name in reports: `threads`, `dask-local` or `dask tcp://…`.
    pub fn name(&self) -> String {
        match self {
            Backend::Threads => "threads".into(),
            Backend::Dask(t) => t.name(),
        }
    }
}

/// Why a batch of experiments could not run (a single experiment's failure is an
/// [`Outcome::Failed`], not this).
#[derive(Debug, thiserror::Error)]
pub enum ExperimentError {
    /// The FMU could not be loaded.
    #[error(transparent)]
    Fmu(#[from] FmuError),
    /// The Dask back-end failed (client, scheduler, protocol).
    #[error("Dask back-end: {0}")]
    Dask(String),
}

/// Runs `experiments` on `fmu` through `backend`, calling `on_result(index, outcome)` on this
/// thread as each result arrives (any order, each index exactly once).
pub fn run_all(
    fmu: &Path,
    experiments: &[Experiment],
    backend: &Backend,
    mut on_result: impl FnMut(usize, Outcome),
) -> Result<(), ExperimentError> {
    match backend {
        Backend::Threads => run_threads(fmu, experiments, &mut on_result),
        Backend::Dask(target) => dask::run(fmu, experiments, target, &mut on_result),
    }
}

/// The threads back-end: one loaded FMU, an instance per experiment, in parallel; results
/// pass to the caller's thread through a channel.
fn run_threads(
    fmu: &Path,
    experiments: &[Experiment],
    on_result: &mut dyn FnMut(usize, Outcome),
) -> Result<(), ExperimentError> {
    let fmu = Fmu::load(fmu)?;
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::scope(|scope| {
        let fmu = &fmu;
        scope.spawn(move || {
            experiments
                .par_iter()
                .enumerate()
                .for_each_with(tx, |tx, (i, e)| {
                    let _ = tx.send((i, run_one(fmu, i, e)));
                });
        });
        for (i, outcome) in rx {
            on_result(i, outcome);
        }
    });
    Ok(())
}

/// One experiment on an in-process instance.
pub fn run_one(fmu: &Fmu, index: usize, e: &Experiment) -> Outcome {
    let reals: Vec<(&str, f64)> = e.reals.iter().map(|(n, v)| (n.as_str(), *v)).collect();
    let ints: Vec<(&str, i32)> = e.integers.iter().map(|(n, v)| (n.as_str(), *v)).collect();
    let name = format!("experiment-{index}");
    let result = harmonic_point(fmu, &name, &reals, &ints, e.omega, e.settle, e.periods);
    let logged = MessageLog::global().take_instance(&name);
    match result {
        Ok(m) => {
            let warnings = logged
                .into_iter()
                .filter(|m| m.level == log::Level::Warn)
                .map(|m| m.text)
                .collect();
            Outcome::Measured(m, warnings)
        }
        Err(FmuError::Step(f)) => Outcome::Stopped(f),
        Err(err) => {
            let mut text = error_text(&err);
            // A refused call's reason is what the FMU logged (a failed step carries it already).
            if let FmuError::Call { .. } = err {
                let errors: Vec<String> = logged
                    .into_iter()
                    .filter(|m| m.level <= log::Level::Warn)
                    .map(|m| m.text)
                    .collect();
                if !errors.is_empty() {
                    text = format!("{text}: {}", errors.join("; "));
                }
            }
            Outcome::Failed(text)
        }
    }
}

/// An FMU error with its causes, in one line.
fn error_text(err: &FmuError) -> String {
    let mut text = err.to_string();
    let mut source = std::error::Error::source(err);
    while let Some(s) = source {
        text.push_str(&format!(": {s}"));
        source = s.source();
    }
    text
}

/// The Python interpreter that runs the Dask client: `$QZS_PYTHON`, else the project's
/// `.venv` in a folder above the executable or the current folder, else `python3`.
pub fn python() -> PathBuf {
    if let Some(p) = std::env::var_os("QZS_PYTHON") {
        return PathBuf::from(p);
    }
    let roots = [std::env::current_exe().ok(), std::env::current_dir().ok()];
    roots
        .iter()
        .flatten()
        .flat_map(|r| r.ancestors())
        .map(|a| a.join(".venv/bin/python"))
        .find(|p| p.exists())
        .unwrap_or_else(|| PathBuf::from("python3"))
}
