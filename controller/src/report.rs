//! `qzs run`: the configured plant under a harmonic road, run through the FMU at a list of
//! frequencies and gains, with steady-state first harmonics measured from the time series.

use crate::analysis::accuracy::Errors;
use crate::config::Config;
use crate::fmu::{Fmu, Session};
use crate::progress::Progress;
use crate::table::{Cell, Table};
use anyhow::{bail, Result};
use rayon::prelude::*;
use std::f64::consts::PI;

/// Outputs whose first harmonic the report measures, in this order.
pub const MEASURED: [&str; 6] = [
    "body.x",
    "sensor.u",
    "sensor.error",
    "suspension.travel",
    "tyre.deflection",
    "actuator.g",
];

/// Highest road frequency `run` accepts [rad/s].
pub const MAX_OMEGA: f64 = 1000.0;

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
}

impl RunSpec {
    /// Checks the gains, frequencies and amplitude; errors name the option.
    pub fn validate(&self) -> Result<()> {
        if let Some(w) = self
            .omegas
            .iter()
            .find(|w| !(w.is_finite() && **w > 0.0 && **w <= MAX_OMEGA))
        {
            bail!("--omega: every frequency must be in (0, {MAX_OMEGA}] rad/s, got {w}");
        }
        if !(self.z0.is_finite() && self.z0 > 0.0) {
            bail!(
                "--z0: the road amplitude must be a finite number > 0 m, got {}",
                self.z0
            );
        }
        if let Some(a) = self.alphas.iter().find(|a| !a.is_finite()) {
            bail!("--alpha: every gain must be a finite number, got {a}");
        }
        if self.omegas.is_empty() || self.alphas.is_empty() {
            bail!("--omega/--alpha: name at least one value");
        }
        if !(self.settle >= 1.0 && self.settle <= 3600.0) {
            bail!("--settle: must be in [1, 3600] s (the runs must settle before they are measured), got {}", self.settle);
        }
        if !(1..=1000).contains(&self.periods) {
            bail!("--periods: must be in [1, 1000], got {}", self.periods);
        }
        let runs = self.omegas.len() * self.alphas.len();
        if runs > MAX_RUNS {
            bail!("--omega × --alpha: {runs} runs requested; the limit is {MAX_RUNS}");
        }
        Ok(())
    }
}

/// Steady-state first harmonics at one road frequency and gain.
#[derive(Clone, Debug, PartialEq)]
pub struct HarmonicPoint {
    /// Feedback gain α [N/m].
    pub alpha: f64,
    /// Road frequency ω [rad/s].
    pub omega: f64,
    /// Amplitudes of [`MEASURED`], in their units (m, N).
    pub amplitude: [f64; 6],
    /// Phases of [`MEASURED`] relative to the road `z0·cos ωt` [rad].
    pub phase: [f64; 6],
    /// Largest sensor stroke max |u(t)| over the measured periods [m].
    pub stroke: f64,
}

impl HarmonicPoint {
    /// The sensor's errors (amplitude ratio, phase, complex) from the first harmonics of
    /// `sensor.u` and `body.x`.
    pub fn errors(&self) -> Errors {
        Errors::new(
            (self.amplitude[1], self.phase[1]),
            (self.amplitude[0], self.phase[0]),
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

/// Runs one instance at road frequency `omega` with the settings `reals`/`integers` applied,
/// lets it settle for `settle` seconds, then measures over `periods` periods sampled at 64 points
/// per period. Returns amplitudes and phases of [`MEASURED`] and the largest |sensor.u|.
pub fn harmonic_point(
    fmu: &Fmu,
    name: &str,
    reals: &[(&str, f64)],
    integers: &[(&str, i32)],
    omega: f64,
    settle: f64,
    periods: usize,
) -> Result<([f64; 6], [f64; 6], f64)> {
    let mut s: Session = fmu.instantiate(name)?;
    s.set_integers(integers)?;
    s.set_reals(reals)?;
    s.set_reals(&[("road.omega", omega)])?;
    s.initialize(0.0, None)?;
    let period = 2.0 * PI / omega;
    let h = period / 64.0;
    let settle_periods = (settle / period).ceil();
    s.record(&[], settle_periods * period, h)?;
    let rows = s.record(&MEASURED, (settle_periods + periods as f64) * period, h)?;
    let rows = &rows[..rows.len() - 1];
    let t: Vec<f64> = rows.iter().map(|r| r[0]).collect();
    let (mut amplitude, mut phase) = ([0.0; 6], [0.0; 6]);
    for k in 0..MEASURED.len() {
        let y: Vec<f64> = rows.iter().map(|r| r[k + 1]).collect();
        let (a, b) = first_harmonic(&t, &y, omega);
        amplitude[k] = a.hypot(b);
        phase[k] = (-b).atan2(a);
    }
    let stroke = rows.iter().map(|r| r[2].abs()).fold(0.0, f64::max);
    Ok((amplitude, phase, stroke))
}

/// Runs every (α, ω) of `spec` on the configuration `cfg` through `fmu`, in parallel.
pub fn run(
    fmu: &Fmu,
    cfg: &Config,
    spec: &RunSpec,
    progress: Progress,
) -> Result<Vec<HarmonicPoint>> {
    spec.validate()?;
    cfg.parameters()?;
    let (cfg_reals, ints) = cfg.assignments();
    let jobs: Vec<(f64, f64)> = spec
        .alphas
        .iter()
        .flat_map(|&a| spec.omegas.iter().map(move |&w| (a, w)))
        .collect();
    let bar = progress.bar("run", jobs.len(), "FMU runs");
    let points = jobs
        .par_iter()
        .enumerate()
        .map(|(i, &(alpha, omega))| {
            let mut reals = cfg_reals.clone();
            reals.extend([("controller.alpha", alpha), ("road.z0", spec.z0)]);
            let (amplitude, phase, stroke) = harmonic_point(
                fmu,
                &format!("run-{i}"),
                &reals,
                &ints,
                omega,
                spec.settle,
                spec.periods,
            )?;
            bar.inc(1);
            Ok(HarmonicPoint {
                alpha,
                omega,
                amplitude,
                phase,
                stroke,
            })
        })
        .collect();
    bar.finish_and_clear();
    points
}

/// The points as a table: body transmissibility, amplitudes, the sensor's errors, travel and
/// force; the peak per gain and stroke warnings as notes.
pub fn run_table(points: &[HarmonicPoint], cfg: &Config, spec: &RunSpec) -> Result<Table> {
    let p = cfg.parameters()?;
    let s = p.sensor.spring;
    let title = format!(
        "FMU steady states, road z = {}·cos(ωt) m ({} s settling, {} periods measured); λ0 = {} m (λ0* = {:.4} m), β = {:.3e} N/m; g = α·(x_body − x_sensor), +g on wheel, −g on body",
        spec.z0, spec.settle, spec.periods, s.lambda0, s.lambda0_star(), s.beta()
    );
    let mut t = Table::new(
        title,
        &[
            "alpha [N/m]",
            "omega [rad/s]",
            "|X2|/z0",
            "phase body.x [deg]",
            "|body.x| [m]",
            "|sensor.u| [m]",
            "amplitude ratio error",
            "phase error [deg]",
            "complex error |U+X|/|X|",
            "|suspension.travel| [m]",
            "|tyre.deflection| [m]",
            "|actuator.g| [N]",
        ],
    );
    for q in points {
        let e = q.errors();
        let a = q.amplitude;
        t.push(vec![
            Cell::Num(q.alpha),
            Cell::Num(q.omega),
            Cell::Num(a[0] / spec.z0),
            Cell::Num(q.phase[0].to_degrees()),
            Cell::Num(a[0]),
            Cell::Num(a[1]),
            Cell::Num(e.amplitude_ratio),
            Cell::Num(e.phase_deg),
            Cell::Num(e.complex),
            Cell::Num(a[3]),
            Cell::Num(a[4]),
            Cell::Num(a[5]),
        ]);
    }
    for &alpha in &spec.alphas {
        let mine: Vec<&HarmonicPoint> = points.iter().filter(|q| q.alpha == alpha).collect();
        if let Some(peak) = mine
            .iter()
            .max_by(|a, b| a.amplitude[0].total_cmp(&b.amplitude[0]))
        {
            t.notes.push(format!(
                "α = {alpha} N/m: peak body transmissibility on this grid {:.3} at ω = {:.2} rad/s",
                peak.amplitude[0] / spec.z0,
                peak.omega
            ));
        }
        if let Some(big) = mine.iter().max_by(|a, b| a.stroke.total_cmp(&b.stroke)) {
            if let Some(problem) =
                s.check_stroke_within(big.stroke, &cfg.numerics.validity.limits())
            {
                t.notes.push(format!(
                    "α = {alpha} N/m: warning: at ω = {:.2} rad/s {problem}",
                    big.omega
                ));
            }
        }
    }
    t.notes.push("amplitude ratio error = |A_u − A_x|/A_x (as in `qzs accuracy`), complex error = |U + X|/|X| = first harmonic of sensor.error over that of body.x".into());
    Ok(t)
}
