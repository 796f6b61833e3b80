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
use nalgebra::Complex;
use rayon::prelude::*;
use std::path::{Path, PathBuf};

/// One FMU run.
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
    /// What is measured.
    pub measurement: Measurement,
}

/// What an experiment measures.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub enum Measurement {
    /// The steady state of `qzs run` ([`harmonic_point`]; this project's FMU: `road.omega` is
    /// set to the experiment's ω).
    Steady,
    /// The tuner's loop-identification run on any FMU ([`loop_record`]): the first
    /// harmonics of `outputs`, with the added force `amplitude·cos ωt` on `input`. The road
    /// frequency is one of the reals.
    Harmonics {
        /// The force input's name.
        input: String,
        /// Its amplitude [N] (0: no added force).
        amplitude: f64,
        /// The outputs measured.
        outputs: Vec<String>,
        /// How each output's record is reduced.
        reduce: Reduce,
    },
    /// A run on the road the reals set (a random or ISO 8608 road: `road.source`, its
    /// parameters and `road.seed`), from rest: settling for the experiment's `settle` s, then
    /// each of `outputs` reduced over `measure` s sampled every `step` s ([`road_statistic`]).
    /// `omega` and `periods` are not used.
    Road {
        /// The statistics, one per entry.
        outputs: Vec<RoadOutput>,
        /// Communication step, and the sampling interval of the record [s].
        step: f64,
        /// Measured duration after settling [s].
        measure: f64,
    },
}

/// One statistic of a [`Measurement::Road`] run: the RMS of `(weight·y + rate_weight·ẏ) /
/// scale` of output `name` (`ẏ` by fourth-order central differences of the samples, over the
/// samples where it is defined when `rate_weight ≠ 0`), about its mean or about zero.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct RoadOutput {
    /// The FMU output.
    pub name: String,
    /// Weight of the value.
    pub weight: f64,
    /// Weight of its rate [s].
    pub rate_weight: f64,
    /// The unit the statistic is given in (e.g. the static wheel load for a tyre load).
    pub scale: f64,
    /// Whether the RMS is taken about the mean (a standard deviation) rather than about zero.
    pub about_mean: bool,
}

impl RoadOutput {
    /// The RMS of output `name` itself, about its mean (`about_mean`) or about zero.
    pub fn plain(name: &str, about_mean: bool) -> RoadOutput {
        RoadOutput {
            name: name.to_string(),
            weight: 1.0,
            rate_weight: 0.0,
            scale: 1.0,
            about_mean,
        }
    }
}

/// The statistic `out` of samples `y` taken every `h` s (see [`RoadOutput`]): sums in sample
/// order, the mean first where it is taken about the mean (the Dask worker sums the same way).
pub fn road_statistic(y: &[f64], h: f64, out: &RoadOutput) -> f64 {
    let v: Vec<f64> = if out.rate_weight == 0.0 {
        y.iter().map(|v| out.weight * v / out.scale).collect()
    } else {
        (2..y.len().saturating_sub(2))
            .map(|i| {
                let rate = (y[i - 2] - 8.0 * y[i - 1] + 8.0 * y[i + 1] - y[i + 2]) / (12.0 * h);
                (out.weight * y[i] + out.rate_weight * rate) / out.scale
            })
            .collect()
    };
    let n = v.len().max(1) as f64;
    let mean = if out.about_mean {
        v.iter().sum::<f64>() / n
    } else {
        0.0
    };
    (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n).sqrt()
}

/// How a [`Measurement::Harmonics`] run reduces each output's record.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Reduce {
    /// The first harmonic ([`Outcome::Harmonics`]).
    FirstHarmonic,
    /// Half the peak-to-peak, for motion that need not be periodic ([`Outcome::HalfRanges`]).
    HalfRange,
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
    /// The first harmonics `a − i·b` of `y ≈ a cos ωt + b sin ωt` of each output of a
    /// [`Measurement::Harmonics`] run, and the warnings the FMU logged.
    Harmonics(Vec<Complex<f64>>, Vec<String>),
    /// Half the peak-to-peak of each output of a [`Reduce::HalfRange`] run, and the warnings.
    HalfRanges(Vec<f64>, Vec<String>),
    /// The statistics of a [`Measurement::Road`] run, one per [`RoadOutput`], and the
    /// warnings.
    Road(Vec<f64>, Vec<String>),
    /// The FMU did not complete a step (a motion that grew to a bound, a budget, stiffness).
    Stopped(StepFailure),
    /// The FMU refused the experiment (its message), or the back-end could not run it.
    Failed(String),
}

impl Outcome {
    /// Why the experiment gave no measurement, in one line (`None` for a measurement).
    pub fn failure(&self) -> Option<String> {
        match self {
            Outcome::Measured(..)
            | Outcome::Harmonics(..)
            | Outcome::HalfRanges(..)
            | Outcome::Road(..) => None,
            Outcome::Stopped(f) => Some(f.to_string()),
            Outcome::Failed(why) => Some(why.clone()),
        }
    }

    /// Why this is not the result its experiment's kind asks for, in one line: its
    /// [`Outcome::failure`], or that it is a result of another kind (for the caller who got a
    /// result other than the one it expected).
    pub fn unexpected(&self) -> String {
        self.failure().unwrap_or_else(|| {
            "the back-end answered with a result of another kind than the experiment's".into()
        })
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

/// A back-end that keeps its Dask client up across several batches (the tuner's evaluations,
/// each a batch): one cluster and one transfer of the FMU for the whole tuning. Clones share
/// the client.
#[derive(Clone)]
pub struct Runner {
    /// Where the experiments run.
    pub backend: Backend,
    session: std::sync::Arc<std::sync::Mutex<Option<(PathBuf, dask::Session)>>>,
}

impl std::fmt::Debug for Runner {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Runner({})", self.backend.name())
    }
}

impl PartialEq for Runner {
    fn eq(&self, other: &Self) -> bool {
        self.backend == other.backend
    }
}

impl Runner {
    /// A runner on `backend` (the client starts with the first Dask batch).
    pub fn new(backend: Backend) -> Runner {
        Runner {
            backend,
            session: Default::default(),
        }
    }

    /// [`run_all`] on this runner's back-end; a failed Dask batch closes the client (the next
    /// batch starts a new one).
    pub fn run(
        &self,
        fmu: &Path,
        experiments: &[Experiment],
        mut on_result: impl FnMut(usize, Outcome),
    ) -> Result<(), ExperimentError> {
        let Backend::Dask(target) = &self.backend else {
            return run_threads(fmu, experiments, &mut on_result);
        };
        let mut held = self.session.lock().unwrap_or_else(|e| e.into_inner());
        if held.as_ref().is_none_or(|(p, _)| p != fmu) {
            *held = Some((fmu.to_path_buf(), dask::Session::start(fmu, target)?));
        }
        let (_, session) = held.as_mut().expect("started above");
        let result = session.run(experiments, &mut on_result);
        if result.is_err() {
            *held = None;
        }
        result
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
    if rayon::current_thread_index().is_some() {
        // On a pool thread (the tuner's parallel evaluations) a wait on the channel would hold
        // a thread the experiments need: run them as nested parallel work, then report.
        let outcomes: Vec<Outcome> = experiments
            .par_iter()
            .enumerate()
            .map(|(i, e)| run_one(&fmu, i, e))
            .collect();
        for (i, o) in outcomes.into_iter().enumerate() {
            on_result(i, o);
        }
        return Ok(());
    }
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
    let result = match &e.measurement {
        Measurement::Steady => {
            harmonic_point(fmu, &name, &reals, &ints, e.omega, e.settle, e.periods)
                .map(Record::Steady)
        }
        Measurement::Harmonics {
            input,
            amplitude,
            outputs,
            reduce,
        } => fmu.instantiate(&name).and_then(|mut s| {
            s.set_integers(&ints)?;
            s.set_reals(&reals)?;
            s.initialize(0.0, None)?;
            loop_record(&mut s, e, (input, *amplitude), outputs, *reduce)
        }),
        Measurement::Road {
            outputs,
            step,
            measure,
        } => fmu.instantiate(&name).and_then(|mut s| {
            s.set_integers(&ints)?;
            s.set_reals(&reals)?;
            road_record(&mut s, e.settle, (*step, *measure), outputs)
        }),
    };
    let logged = MessageLog::global().take_instance(&name);
    match result {
        Ok(m) => {
            let warnings = logged
                .into_iter()
                .filter(|m| m.level == log::Level::Warn)
                .map(|m| m.text)
                .collect();
            match m {
                Record::Steady(m) => Outcome::Measured(m, warnings),
                Record::Harmonics(h) => Outcome::Harmonics(h, warnings),
                Record::HalfRanges(h) => Outcome::HalfRanges(h, warnings),
                Record::Road(r) => Outcome::Road(r, warnings),
            }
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

/// A run's measurement, before its warnings are attached.
enum Record {
    Steady(Measured),
    Harmonics(Vec<Complex<f64>>),
    HalfRanges(Vec<f64>),
    Road(Vec<f64>),
}

/// Half the peak-to-peak of a record.
fn half_range(y: &[f64]) -> f64 {
    let (lo, hi) = y
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    0.5 * (hi - lo)
}

/// Communication steps per period of a [`Measurement::Harmonics`] run.
const LOOP_PER_PERIOD: f64 = 256.0;

/// A [`Measurement::Harmonics`] run of `e` on an initialised instance: the added force
/// `f0·cos ωt` on `input` (held over each of [`LOOP_PER_PERIOD`] steps a period at its
/// mid-step value, scaled by the hold's first harmonic so that the applied force's first
/// harmonic is the amplitude); settling for `e.settle` s (whole periods; on steps of an eighth
/// of a period, the FMU's integrator controlling its own, without an added force); then the
/// outputs over `e.periods` periods, each reduced to its first harmonic `a − i·b` (phase
/// relative to `cos ωt`) or to half its peak-to-peak.
fn loop_record(
    s: &mut crate::fmu::Session<'_>,
    e: &Experiment,
    (input, f0): (&str, f64),
    outputs: &[String],
    reduce: Reduce,
) -> Result<Record, FmuError> {
    let w = e.omega;
    let period = 2.0 * std::f64::consts::PI / w;
    let h = period / LOOP_PER_PERIOD;
    let hold = (w * h / 2.0).sin() / (w * h / 2.0);
    let input = s.fmu().input(input)?;
    let mut force = |sess: &mut crate::fmu::Session<'_>, end: f64| {
        if f0 == 0.0 {
            return Ok(());
        }
        sess.set_real(&input, f0 / hold * (w * 0.5 * (sess.time + end)).cos())
    };
    let settle_h = if f0 == 0.0 {
        s.set_real(&input, 0.0)?;
        period / 8.0
    } else {
        h
    };
    let periods = (e.settle / period).ceil();
    s.record_with(&[], periods * period, settle_h, &mut force)?;
    let names: Vec<&str> = outputs.iter().map(String::as_str).collect();
    let end = (periods + e.periods as f64) * period;
    let rows = s.record_with(&names, end, h, &mut force)?;
    let rows = &rows[..rows.len() - 1];
    let t: Vec<f64> = rows.iter().map(|r| r[0]).collect();
    let columns = (0..names.len()).map(|k| rows.iter().map(|r| r[k + 1]).collect::<Vec<f64>>());
    Ok(match reduce {
        Reduce::FirstHarmonic => Record::Harmonics(
            columns
                .map(|y| {
                    let (a, b) = crate::analysis::run::first_harmonic(&t, &y, w);
                    Complex::new(a, -b)
                })
                .collect(),
        ),
        Reduce::HalfRange => Record::HalfRanges(columns.map(|y| half_range(&y)).collect()),
    })
}

/// A [`Measurement::Road`] run on an instance with its parameters set: initialised from
/// rest, stepped at `step` without recording for `settle` s, then recorded at `step` for
/// `measure` s (the samples at both ends included) and reduced.
fn road_record(
    s: &mut crate::fmu::Session<'_>,
    settle: f64,
    (step, measure): (f64, f64),
    outputs: &[RoadOutput],
) -> Result<Record, FmuError> {
    let stop = settle + measure;
    s.initialize(0.0, Some(stop + 1.0))?;
    s.record(&[], settle, step)?;
    let names: Vec<&str> = outputs.iter().map(|o| o.name.as_str()).collect();
    let rows = s.record(&names, stop, step)?;
    Ok(Record::Road(
        outputs
            .iter()
            .enumerate()
            .map(|(k, o)| {
                let y: Vec<f64> = rows.iter().map(|r| r[k + 1]).collect();
                road_statistic(&y, step, o)
            })
            .collect(),
    ))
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
