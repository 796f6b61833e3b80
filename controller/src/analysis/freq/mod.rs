//! Frequency (or other parameter) response curves by harmonic balance with continuation,
//! stability, folds and the jumps of up- and down-sweeps (the paper's Figs 6, 7, 13, 15).
//!
//! Stages, one file each: the problem, a [`FreqSpec`] validated against the plant (here) →
//! the computation (`compute.rs`: continuation from both ends, Floquet stability, sweeps,
//! branch switching; `seed.rs`: the QZS sensor's in-well states) → the result (`curve.rs`: a
//! [`Curve`] with typed [`Event`]s and its queries; `words.rs`: what each event means) → views
//! (in `crate::views::freq`).

mod compute;
mod curve;
mod seed;
mod words;

pub use compute::{
    complete_curve, compute_curve, compute_curve_from, compute_curves, linear_amplitude,
    periodic_curve,
};
pub use curve::{
    peak_value, stable_peak, stable_states_at, stable_valid_peak, sweep_at, sweep_state,
    Convergence, Curve, Event,
};
pub use words::{describe, output_name};

use crate::analysis::error::{refuse, Result};
use crate::plants::{Param, PlantSystem};
use crate::settings::NumericalSettings;
use qzs_model::variables::Var;

/// Largest number of harmonics accepted.
pub const MAX_HARMONICS: usize = 50;

/// What to compute.
#[derive(Clone, Debug, PartialEq)]
pub struct FreqSpec {
    /// Continuation parameter.
    pub param: Param,
    /// Start value.
    pub from: f64,
    /// End value.
    pub to: f64,
    /// Number of harmonics (the first tried when `auto_harmonics`).
    pub harmonics: usize,
    /// Raise H (by `numerics.convergence.extra_harmonics` up to its `max_harmonics`) until the
    /// convergence check passes and the sweeps' states are reproduced.
    pub auto_harmonics: bool,
    /// Whether to re-solve every point with more harmonics (the convergence check; without
    /// it, and without `auto_harmonics`, H is taken as given and no convergence is reported).
    pub convergence_check: bool,
    /// Outputs reported (FMU output variables); the first measures the sweeps.
    pub outputs: Vec<Var>,
    /// Whether to compute Floquet stability (and hence sweeps and branch switching).
    pub stability: bool,
    /// Numerical settings.
    pub numerics: NumericalSettings,
}

/// Checks a number of harmonics; the error names the option.
pub fn check_harmonics(h: usize) -> Result<()> {
    if !(1..=MAX_HARMONICS).contains(&h) {
        refuse!("--harmonics: must be in [1, {MAX_HARMONICS}], got {h}");
    }
    Ok(())
}

/// H where none is asked for: the first tried by the automatic choice.
pub const DEFAULT_HARMONICS: usize = 5;

/// Spec builders: the defaults of `qzs freq`, changed one setting at a time.
impl FreqSpec {
    /// `param` from `from` to `to` as `qzs freq` computes it by default: H chosen by the
    /// convergence check from [`DEFAULT_HARMONICS`] up, the outputs `body.x` and `sensor.u`,
    /// Floquet stability (and so the sweeps), the default numerical settings.
    pub fn over(param: Param, from: f64, to: f64) -> FreqSpec {
        FreqSpec {
            param,
            from,
            to,
            harmonics: DEFAULT_HARMONICS,
            auto_harmonics: true,
            convergence_check: true,
            outputs: vec![Var::BodyX, Var::SensorU],
            stability: true,
            numerics: NumericalSettings::default(),
        }
    }

    /// At `h` harmonics, still checked (`None`: chosen automatically, as by default).
    pub fn with_harmonics(self, h: Option<usize>) -> FreqSpec {
        FreqSpec {
            harmonics: h.unwrap_or(DEFAULT_HARMONICS),
            auto_harmonics: h.is_none(),
            ..self
        }
    }

    /// H chosen by the convergence check from `h` up.
    pub fn automatic_from(self, h: usize) -> FreqSpec {
        FreqSpec {
            harmonics: h,
            auto_harmonics: true,
            convergence_check: true,
            ..self
        }
    }

    /// At its H as set, without the convergence check.
    pub fn unchecked(self) -> FreqSpec {
        FreqSpec {
            auto_harmonics: false,
            convergence_check: false,
            ..self
        }
    }

    /// Reporting `outputs` (the first measures the sweeps).
    pub fn with_outputs(self, outputs: Vec<Var>) -> FreqSpec {
        FreqSpec { outputs, ..self }
    }

    /// With or without Floquet stability (and so the sweeps).
    pub fn with_stability(self, stability: bool) -> FreqSpec {
        FreqSpec { stability, ..self }
    }

    /// With the numerical settings `numerics`.
    pub fn with_numerics(self, numerics: NumericalSettings) -> FreqSpec {
        FreqSpec { numerics, ..self }
    }
}

impl FreqSpec {
    /// Checks the outputs, the harmonics and the range against the parameter's own limits on
    /// `base`; errors name the option.
    pub fn validate(&self, base: &PlantSystem) -> Result<()> {
        if self.outputs.is_empty() {
            refuse!("--outputs: name at least one output");
        }
        check_harmonics(self.harmonics)?;
        self.numerics.validate()?;
        let (name, unit) = (self.param.name(), self.param.unit());
        if !(self.from.is_finite() && self.to.is_finite()) || self.from == self.to {
            refuse!(
                "--from/--to: need two different finite values of {name}, got {} and {}",
                self.from,
                self.to
            );
        }
        let lim = self.param.limits(base);
        let range = match (lim.lo.is_finite(), lim.hi.is_finite()) {
            (true, true) => format!("{} < {name} < {} {unit}", lim.lo, lim.hi),
            (true, false) => format!("{name} > {} {unit}", lim.lo),
            (false, true) => format!("{name} < {} {unit}", lim.hi),
            (false, false) => "a finite value".to_string(),
        };
        for v in [self.from, self.to] {
            if !(v > lim.lo && v < lim.hi) {
                refuse!(
                    "--from/--to: {name} = {v} {unit} is outside the range it may take, {range}"
                );
            }
        }
        Ok(())
    }
}

/// Up- or down-sweep.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Direction {
    /// Parameter increasing.
    Up,
    /// Parameter decreasing.
    Down,
}

impl Direction {
    /// `"up-sweep"` or `"down-sweep"`.
    pub fn name(self) -> &'static str {
        match self {
            Direction::Up => "up-sweep",
            Direction::Down => "down-sweep",
        }
    }
}
