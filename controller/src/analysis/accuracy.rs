//! Sensor accuracy maps over ω × z0 × λ0, from the stable steady states that up- and
//! down-sweeps follow (harmonic balance with continuation; the paper's Fig 9, extended).
//!
//! Three measures of how well the sensor's relative motion `u` stands for the host's absolute
//! motion `−x` (first harmonics `U`, `X`):
//! - amplitude ratio error `|A_u − A_x|/A_x` (`A = |·|`), what the paper's Fig 9 plots;
//! - phase error `arg U − arg(−X)` [deg];
//! - complex error `|U + X|/|X|`, the first harmonic of `sensor.error` relative to the body
//!   motion: the measure `qzs run` reports as `|err|/|x2|`. It combines both others.

use super::freq::{compute_curve, sweep_state, Curve, Direction, FreqSpec};
use crate::analysis::error::{refuse, Result};
use crate::plants::{Param, PlantSystem};
use crate::progress::Progress;
use crate::settings::NumericalSettings;
use qzs_hb::HbSolution;
use qzs_model::spring::StrokeLimits;
use qzs_model::variables::Var;
use rayon::prelude::*;
use std::f64::consts::PI;

/// Largest number of (z0, λ0, ω) grid points accepted.
pub const MAX_GRID: usize = 20_000;

/// Grid and tolerance.
#[derive(Clone, Debug, PartialEq)]
pub struct AccuracySpec {
    /// Road frequencies [rad/s] (ascending).
    pub omegas: Vec<f64>,
    /// Road amplitudes [m].
    pub z0s: Vec<f64>,
    /// Pre-compressions [m].
    pub lambdas: Vec<f64>,
    /// Number of harmonics (the first tried when `auto_harmonics`).
    pub harmonics: usize,
    /// Raise H per (z0, λ0) until the convergence check passes.
    pub auto_harmonics: bool,
    /// Amplitude ratio error tolerance (fraction) for the summary.
    pub tolerance: f64,
    /// Numerical settings.
    pub numerics: NumericalSettings,
}

impl AccuracySpec {
    /// Checks the grid against the plant `base`; errors name the option.
    pub fn validate(&self, base: &PlantSystem) -> Result<()> {
        let l0 = base.params.sensor.spring.l0;
        if self.omegas.len() < 2 || !self.omegas.windows(2).all(|w| w[0] > 0.0 && w[1] > w[0]) {
            refuse!("--omega: need at least two increasing frequencies > 0 rad/s");
        }
        if let Some(l) = self.lambdas.iter().find(|&&l| !(l > 0.0 && l < l0)) {
            refuse!("--lambda0: every value must be in (0, sensor.l0 = {l0} m), got {l}");
        }
        if let Some(z) = self.z0s.iter().find(|&&z| !(z > 0.0 && z.is_finite())) {
            refuse!("--z0: every amplitude must be a finite number > 0 m, got {z}");
        }
        if self.z0s.is_empty() || self.lambdas.is_empty() {
            refuse!("--z0/--lambda0: name at least one value");
        }
        let size = self.omegas.len() * self.z0s.len() * self.lambdas.len();
        if size > MAX_GRID {
            refuse!("the grid has {size} points (ω × z0 × λ0); the limit is {MAX_GRID}");
        }
        if !(self.tolerance.is_finite() && self.tolerance > 0.0) {
            refuse!(
                "--tolerance must be a finite number > 0, got {}",
                self.tolerance
            );
        }
        super::freq::check_harmonics(self.harmonics)
    }
}

/// The sensor's errors at one stable state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Errors {
    /// First-harmonic amplitude of u [m].
    pub a_u: f64,
    /// First-harmonic amplitude of the body x [m].
    pub a_x: f64,
    /// `|A_u − A_x|/A_x`.
    pub amplitude_ratio: f64,
    /// `arg U − arg(−X)` [deg], in (−180, 180].
    pub phase_deg: f64,
    /// `|U + X|/|X|`.
    pub complex: f64,
}

/// The sensor's errors in state `sol` of `curve`.
pub fn errors_of(curve: &Curve, sol: &HbSolution) -> Errors {
    Errors::new(
        curve.first_harmonic_of(sol, Var::SensorU),
        curve.first_harmonic_of(sol, Var::BodyX),
    )
}

impl Errors {
    /// From first harmonics `(A_u, φ_u)` and `(A_x, φ_x)` [m, rad].
    pub fn new((a_u, p_u): (f64, f64), (a_x, p_x): (f64, f64)) -> Self {
        let dphi = ((p_u - (p_x + PI)) + PI).rem_euclid(2.0 * PI) - PI;
        let (u, x) = (
            nalgebra::Complex::from_polar(a_u, p_u),
            nalgebra::Complex::from_polar(a_x, p_x),
        );
        Errors {
            a_u,
            a_x,
            amplitude_ratio: (a_u - a_x).abs() / a_x,
            phase_deg: dphi.to_degrees(),
            complex: (u + x).norm() / a_x,
        }
    }
}

/// One grid point on one sweep.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AccuracyRow {
    /// Road amplitude [m].
    pub z0: f64,
    /// Pre-compression [m].
    pub lambda0: f64,
    /// Road frequency [rad/s].
    pub omega: f64,
    /// Which sweep's state.
    pub direction: Direction,
    /// The errors, `None` where the sweep has no stable state there.
    pub errors: Option<Errors>,
    /// Whether that state's sensor stroke is within the validity limit.
    pub valid: Option<bool>,
}

/// What one (z0, λ0) pair shows over the frequency grid.
#[derive(Clone, Debug, PartialEq)]
pub struct PairSummary {
    /// Road amplitude [m].
    pub z0: f64,
    /// Pre-compression [m].
    pub lambda0: f64,
    /// Grid frequencies with at least one stable state.
    pub evaluated: usize,
    /// Grid frequencies where some stable state exceeds the tolerance.
    pub exceeding: Vec<f64>,
    /// Warnings of the continuation (stroke, bistability, early stops), as sentences.
    pub warnings: Vec<String>,
}

/// The whole map.
#[derive(Clone, Debug, PartialEq)]
pub struct AccuracyMap {
    /// Every grid point on both sweeps.
    pub rows: Vec<AccuracyRow>,
    /// One summary per (z0, λ0).
    pub summaries: Vec<PairSummary>,
}

fn pair_rows(
    curve: &Curve,
    (z0, lambda0): (f64, f64),
    omegas: &[f64],
    limits: &StrokeLimits,
) -> Vec<AccuracyRow> {
    let mut rows = vec![];
    for &omega in omegas {
        for direction in [Direction::Up, Direction::Down] {
            let state = sweep_state(curve, omega, direction);
            let errors = state.as_ref().map(|s| errors_of(curve, s));
            let valid = state
                .as_ref()
                .map(|s| curve.stroke_problem(s, limits).is_none());
            rows.push(AccuracyRow {
                z0,
                lambda0,
                omega,
                direction,
                errors,
                valid,
            });
        }
    }
    rows
}

fn summary(curve: &Curve, rows: &[AccuracyRow], spec: &AccuracySpec) -> PairSummary {
    let mut evaluated = 0;
    let mut exceeding = vec![];
    for &w in &spec.omegas {
        let here: Vec<Errors> = rows
            .iter()
            .filter(|r| r.omega == w)
            .filter_map(|r| r.errors)
            .collect();
        if !here.is_empty() {
            evaluated += 1;
        }
        if here.iter().any(|e| e.amplitude_ratio > spec.tolerance) {
            exceeding.push(w);
        }
    }
    let warnings = curve
        .events
        .iter()
        .filter(|e| e.is_warning())
        .map(|e| super::freq::describe(curve, e, Param::Omega, &[Var::SensorU, Var::BodyX]))
        .collect();
    PairSummary {
        z0: rows[0].z0,
        lambda0: rows[0].lambda0,
        evaluated,
        exceeding,
        warnings,
    }
}

/// The accuracy map of `base` (its λ0 and z0 replaced by the grid's).
pub fn accuracy(
    base: &PlantSystem,
    spec: &AccuracySpec,
    progress: Progress,
) -> Result<AccuracyMap> {
    let combos: Vec<(f64, f64)> = spec
        .z0s
        .iter()
        .flat_map(|&z| spec.lambdas.iter().map(move |&l| (z, l)))
        .collect();
    let bar = progress.bar("accuracy", combos.len(), "(z0, λ0) pairs");
    let (lo, hi) = (spec.omegas[0], *spec.omegas.last().expect("validated"));
    let freq = FreqSpec {
        harmonics: spec.harmonics,
        auto_harmonics: spec.auto_harmonics,
        ..FreqSpec::over(Param::Omega, lo, hi)
            .with_outputs(vec![Var::SensorU, Var::BodyX])
            .with_numerics(spec.numerics)
    };
    let curves: Vec<Result<Curve>> = combos
        .par_iter()
        .map(|&(z0, l)| {
            let mut sys = base.clone();
            sys.road.z0 = z0;
            sys.params.sensor.spring.lambda0 = l;
            let c = compute_curve(format!("z0 = {z0} m, λ0 = {l} m"), sys, &freq);
            bar.inc(1);
            c
        })
        .collect();
    bar.finish_and_clear();
    let mut map = AccuracyMap {
        rows: vec![],
        summaries: vec![],
    };
    for (&(z0, l), curve) in combos.iter().zip(curves) {
        let curve = curve?;
        let limits = spec.numerics.validity.limits();
        let rows = pair_rows(&curve, (z0, l), &spec.omegas, &limits);
        map.summaries.push(summary(&curve, &rows, spec));
        map.rows.extend(rows);
    }
    Ok(map)
}
