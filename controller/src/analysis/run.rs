//! `qzs run`: the configured plant under a harmonic road, run through the FMU at a list of
//! frequencies and gains, with steady-state first harmonics measured from the time series.

use crate::analysis::accuracy::Errors;
use crate::analysis::error::{refuse, Result};
use crate::config::Config;
use crate::experiments::{self, run_all, Backend, Experiment};
use crate::fmu::{Fmu, FmuError, Session, StepFailure};
use crate::progress::Progress;
use qzs_model::linear::growth_text;
use qzs_model::variables::Var;
use std::f64::consts::PI;
use std::path::Path;

/// Outputs whose first harmonic a run measures, in the order of [`Measured`]'s fields.
pub const MEASURED: [Var; 6] = [
    Var::BodyX,
    Var::SensorU,
    Var::SensorError,
    Var::SuspensionTravel,
    Var::TyreDeflection,
    Var::ActuatorG,
];

pub use crate::plants::MAX_OMEGA;

/// Largest number of (α, ω) runs accepted.
pub const MAX_RUNS: usize = 2000;

/// What to run.
#[derive(Clone, Debug, PartialEq)]
pub struct RunSpec {
    /// Feedback gains α [N/m].
    pub alphas: Vec<f64>,
    /// Road frequencies ω [rad/s].
    pub omegas: Vec<f64>,
    /// Road amplitude z0 [m].
    pub z0: f64,
    /// Settling time before measuring [s].
    pub settle: f64,
    /// Periods measured.
    pub periods: usize,
    /// Run configurations whose loop is unstable at rest too (their transient is measured and
    /// reported as not settled unless it settles); without it they are refused.
    pub transient: bool,
}

/// A run counts as periodic when no measured output's first harmonic (amplitude and phase, as
/// one complex number) changes, from the period before the measurement to the last measured
/// period, by more than this share of its size.
pub const PERIODIC_TOLERANCE: f64 = 1e-3;

impl RunSpec {
    /// Checks the gains, frequencies and amplitude; errors name the option.
    pub fn validate(&self) -> Result<()> {
        if let Some(w) = self
            .omegas
            .iter()
            .find(|w| !(w.is_finite() && **w > 0.0 && **w <= MAX_OMEGA))
        {
            refuse!("--omega: every frequency must be in (0, {MAX_OMEGA}] rad/s, got {w}");
        }
        if !(self.z0.is_finite() && self.z0 > 0.0) {
            refuse!(
                "--z0: the road amplitude must be a finite number > 0 m, got {}",
                self.z0
            );
        }
        if let Some(a) = self.alphas.iter().find(|a| !a.is_finite()) {
            refuse!("--alpha: every gain must be a finite number, got {a}");
        }
        if self.omegas.is_empty() || self.alphas.is_empty() {
            refuse!("--omega/--alpha: name at least one value");
        }
        if !(self.settle >= 1.0 && self.settle <= 3600.0) {
            refuse!("--settle: must be in [1, 3600] s (the runs must settle before they are measured), got {}", self.settle);
        }
        if let Some(w) = self.omegas.iter().find(|w| 2.0 * PI / **w > self.settle) {
            refuse!(
                "--omega {w} rad/s: one period ({:.4e} s) is longer than the settling time --settle {} s, so the run could not settle before it is measured; the lowest frequency at this settling time is {:.4} rad/s (2π/settle)",
                2.0 * PI / w,
                self.settle,
                2.0 * PI / self.settle
            );
        }
        if !(1..=1000).contains(&self.periods) {
            refuse!("--periods: must be in [1, 1000], got {}", self.periods);
        }
        let runs = self.omegas.len() * self.alphas.len();
        if runs > MAX_RUNS {
            refuse!("--omega × --alpha: {runs} runs requested; the limit is {MAX_RUNS}");
        }
        Ok(())
    }
}

/// One run at a road frequency and gain: its measurement, or where the FMU stopped it.
#[derive(Clone, Debug, PartialEq)]
pub struct HarmonicPoint {
    /// Feedback gain α [N/m].
    pub alpha: f64,
    /// Road frequency ω [rad/s].
    pub omega: f64,
    /// What the run gave.
    pub outcome: Outcome,
}

/// What one run gave.
#[derive(Clone, Debug, PartialEq)]
pub enum Outcome {
    /// It ran to the end and was measured (periodic or not: [`Measured::periodic`]).
    Measured(Measured),
    /// The FMU did not complete a step (a motion that grew to a bound, a budget, stiffness).
    Stopped(StepFailure),
}

impl HarmonicPoint {
    /// The measurement of a motion that settled to a periodic state, if it did.
    pub fn steady(&self) -> Option<&Measured> {
        match &self.outcome {
            Outcome::Measured(m) if m.periodic() => Some(m),
            _ => None,
        }
    }
}

impl Measured {
    /// Whether the motion had settled to a periodic state (see [`PERIODIC_TOLERANCE`]).
    pub fn periodic(&self) -> bool {
        self.change <= PERIODIC_TOLERANCE
    }

    /// The sensor's errors (amplitude ratio, phase, complex) from the first harmonics of
    /// `sensor.u` and `body.x`.
    pub fn errors(&self) -> Errors {
        Errors::new(
            (self.sensor.amplitude, self.sensor.phase),
            (self.body.amplitude, self.body.phase),
        )
    }
}

/// First harmonic `(a, b)` of `y(t) ≈ a·cos ωt + b·sin ωt` from samples covering whole periods
/// uniformly (the endpoint excluded).
pub fn first_harmonic(t: &[f64], y: &[f64], omega: f64) -> (f64, f64) {
    let n = y.len() as f64;
    let (mut a, mut b) = (0.0, 0.0);
    for (ti, yi) in t.iter().zip(y) {
        a += yi * (omega * ti).cos();
        b += yi * (omega * ti).sin();
    }
    (2.0 * a / n, 2.0 * b / n)
}

/// The first harmonic of an output: amplitude (in its unit) and phase relative to the road
/// `z0·cos ωt` [rad].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Harmonic {
    /// Amplitude, in the output's unit.
    pub amplitude: f64,
    /// Phase relative to the road [rad].
    pub phase: f64,
}

/// The steady-state measurement of one run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Measured {
    /// `body.x` [m].
    pub body: Harmonic,
    /// `sensor.u` [m].
    pub sensor: Harmonic,
    /// `sensor.error` [m].
    pub sensor_error: Harmonic,
    /// `suspension.travel` [m].
    pub travel: Harmonic,
    /// `tyre.deflection` [m].
    pub tyre: Harmonic,
    /// `actuator.g` [N].
    pub force: Harmonic,
    /// Largest |sensor.u| over the measured periods [m].
    pub stroke: f64,
    /// Largest relative change of a measured output's first harmonic from the period before
    /// the measurement to the last measured period (0: exactly periodic).
    pub change: f64,
}

/// Largest change of the first harmonic of any column of `rows` (time first) at `omega`
/// between the first and the last `per_period` samples (one period each), relative to the
/// larger of the two (0 where both vanish): a slowly drifting mean does not count, a growing,
/// decaying or modulated oscillation does.
fn period_change(rows: &[Vec<f64>], per_period: usize, omega: f64) -> f64 {
    let (first, last) = (&rows[..per_period], &rows[rows.len() - per_period..]);
    let harmonic = |part: &[Vec<f64>], k: usize| {
        let t: Vec<f64> = part.iter().map(|r| r[0]).collect();
        let y: Vec<f64> = part.iter().map(|r| r[k]).collect();
        first_harmonic(&t, &y, omega)
    };
    (1..rows[0].len())
        .map(|k| {
            let ((a0, b0), (a1, b1)) = (harmonic(first, k), harmonic(last, k));
            let size = a0.hypot(b0).max(a1.hypot(b1));
            if size == 0.0 {
                0.0
            } else {
                (a0 - a1).hypot(b0 - b1) / size
            }
        })
        .fold(0.0, f64::max)
}

/// Runs one instance at road frequency `omega` with the settings `reals`/`integers` applied,
/// lets it settle for `settle` seconds (rounded up to whole periods), then measures over
/// `periods` periods sampled at 64 points per period, and the period before them for
/// [`Measured::change`].
pub fn harmonic_point(
    fmu: &Fmu,
    name: &str,
    reals: &[(&str, f64)],
    integers: &[(&str, i32)],
    omega: f64,
    settle: f64,
    periods: usize,
) -> Result<Measured, FmuError> {
    const PER_PERIOD: usize = 64;
    let mut s: Session = fmu.instantiate(name)?;
    s.set_integers(integers)?;
    s.set_reals(reals)?;
    s.set_reals(&[(Var::RoadOmega.name(), omega)])?;
    s.initialize(0.0, None)?;
    let period = 2.0 * PI / omega;
    let h = period / PER_PERIOD as f64;
    let settle_periods = (settle / period).ceil().max(1.0);
    s.record(&[], (settle_periods - 1.0) * period, h)?;
    let names = MEASURED.map(|v| v.name());
    let rows = s.record(&names, (settle_periods + periods as f64) * period, h)?;
    let rows = &rows[..rows.len() - 1];
    let change = period_change(rows, PER_PERIOD, omega);
    let rows = &rows[PER_PERIOD..];
    let t: Vec<f64> = rows.iter().map(|r| r[0]).collect();
    let [body, sensor, sensor_error, travel, tyre, force] = std::array::from_fn(|k| {
        let y: Vec<f64> = rows.iter().map(|r| r[k + 1]).collect();
        let (a, b) = first_harmonic(&t, &y, omega);
        Harmonic {
            amplitude: a.hypot(b),
            phase: (-b).atan2(a),
        }
    });
    // sensor.u is the second column recorded.
    let stroke = rows.iter().map(|r| r[2].abs()).fold(0.0, f64::max);
    Ok(Measured {
        body,
        sensor,
        sensor_error,
        travel,
        tyre,
        force,
        stroke,
        change,
    })
}

/// Refuses a gain whose closed loop, linearised at rest, is unstable (no steady state near rest
/// to measure), unless `spec.transient` asks for the motion anyway.
fn refuse_unstable(cfg: &Config, spec: &RunSpec) -> Result<()> {
    let mut p = cfg.parameters()?;
    for &alpha in &spec.alphas {
        p.feedback.alpha = alpha;
        if let (Some(l), false) = (p.growing_mode(), spec.transient) {
            refuse!(
                "--alpha {alpha}: the closed loop linearised at rest is unstable ({}), so there is no steady state near rest to measure; check the sign and size of the gain (g = α·y + δ·ẏ, y = x_body − x_sensor, controller.delta = {} N·s/m), or pass --transient to run and report the motion anyway",
                growth_text(l),
                p.feedback.delta
            );
        }
    }
    Ok(())
}

/// Runs every (α, ω) of `spec` on the configuration `cfg` through the FMU at `fmu`, on
/// `backend` (threads: in parallel in this process; Dask: on the cluster), in (α, ω) order.
pub fn run(
    fmu: &Path,
    cfg: &Config,
    spec: &RunSpec,
    backend: &Backend,
    progress: Progress,
) -> Result<Vec<HarmonicPoint>> {
    spec.validate()?;
    refuse_unstable(cfg, spec)?;
    let (cfg_reals, integers) = Experiment::assignments_of(cfg);
    let jobs: Vec<(f64, f64)> = spec
        .alphas
        .iter()
        .flat_map(|&a| spec.omegas.iter().map(move |&w| (a, w)))
        .collect();
    let experiments: Vec<Experiment> = jobs
        .iter()
        .map(|&(alpha, omega)| {
            let mut reals = cfg_reals.clone();
            reals.push((Var::Alpha.name().into(), alpha));
            reals.push((Var::RoadZ0.name().into(), spec.z0));
            Experiment {
                reals,
                integers: integers.clone(),
                omega,
                settle: spec.settle,
                periods: spec.periods,
                measurement: experiments::Measurement::Steady,
            }
        })
        .collect();
    let bar = progress.bar("run", jobs.len(), "FMU runs");
    let mut outcomes = vec![None; jobs.len()];
    run_all(fmu, &experiments, backend, |i, o| {
        outcomes[i] = Some(o);
        bar.inc(1);
    })?;
    bar.finish_and_clear();
    jobs.iter()
        .zip(outcomes)
        .map(|(&(alpha, omega), o)| {
            let outcome = match o.expect("run_all gives every result") {
                experiments::Outcome::Measured(m, _) => Outcome::Measured(m),
                experiments::Outcome::Stopped(f) => Outcome::Stopped(f),
                other => refuse!("α = {alpha} N/m, ω = {omega} rad/s: {}", other.unexpected()),
            };
            Ok(HarmonicPoint {
                alpha,
                omega,
                outcome,
            })
        })
        .collect()
}
