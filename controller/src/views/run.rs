//! The `run` command's table: the FMU's steady states per gain and frequency, the sensor's
//! errors, and the notes (the peak per gain, runs that did not settle, stroke warnings).

use crate::analysis::run::{HarmonicPoint, Measured, Outcome, RunSpec};
use crate::config::Config;
use crate::config::ConfigError;
use crate::format::short;
use crate::table::{Cell, Table};
use qzs_model::spring::{QzsSpring, StrokeLimits};

/// One row of the run table: the amplitudes and errors of a periodic motion, blanks otherwise.
fn run_row(q: &HarmonicPoint, z0: f64) -> Vec<Cell> {
    let motion = match &q.outcome {
        Outcome::Measured(m) if m.periodic() => "periodic",
        Outcome::Measured(_) => "not settled",
        Outcome::Stopped(_) => "stopped by the FMU",
    };
    let head = [
        Cell::Num(q.alpha),
        Cell::Num(q.omega),
        Cell::Text(motion.into()),
    ];
    let values = q.steady().map(|m| {
        let e = m.errors();
        [
            m.body.amplitude / z0,
            m.body.phase.to_degrees(),
            m.body.amplitude,
            m.sensor.amplitude,
            e.amplitude_ratio,
            e.phase_deg,
            e.complex,
            m.travel.amplitude,
            m.tyre.amplitude,
            m.force.amplitude,
        ]
    });
    head.into_iter().chain(cells_or_blanks(values)).collect()
}

/// The values as cells, or as many blank cells where there are none.
fn cells_or_blanks<const N: usize>(values: Option<[f64; N]>) -> [Cell; N] {
    match values {
        Some(v) => v.map(Cell::Num),
        None => std::array::from_fn(|_| Cell::Empty),
    }
}

/// Why a run gave no steady state, for the notes (`None` for a periodic one).
fn unsettled_note(q: &HarmonicPoint, settle: f64) -> Option<String> {
    let at = format!("α = {} N/m, ω = {} rad/s", short(q.alpha), short(q.omega));
    match &q.outcome {
        Outcome::Measured(m) if m.periodic() => None,
        Outcome::Measured(m) => Some(format!(
            "{at}: not settled: after {settle} s of settling the first harmonic of an output still changes by {:.2} % between the period before the measurement and the last period measured (a growing, decaying or modulated oscillation), so no amplitude is reported; raise --settle, or see `qzs freq` for the periodic states there",
            100.0 * m.change
        )),
        Outcome::Stopped(f) => Some(format!("{at}: no amplitude: {f}")),
    }
}

/// The peak on the grid and the stroke warning of gain `alpha`, from its periodic runs only.
fn alpha_notes(
    t: &mut Table,
    points: &[HarmonicPoint],
    alpha: f64,
    spring: &QzsSpring,
    limits: &StrokeLimits,
    z0: f64,
) {
    let mine: Vec<(f64, &Measured)> = points
        .iter()
        .filter(|q| q.alpha == alpha)
        .filter_map(|q| q.steady().map(|m| (q.omega, m)))
        .collect();
    let Some((peak_omega, peak)) = mine
        .iter()
        .max_by(|a, b| a.1.body.amplitude.total_cmp(&b.1.body.amplitude))
    else {
        t.notes.push(format!(
            "α = {alpha} N/m: no run settled to a periodic state, so there is no peak on this grid"
        ));
        return;
    };
    t.notes.push(format!(
        "α = {alpha} N/m: peak body transmissibility on this grid {:.3} at ω = {:.2} rad/s",
        peak.body.amplitude / z0,
        peak_omega
    ));
    let big = mine.iter().max_by(|a, b| a.1.stroke.total_cmp(&b.1.stroke));
    if let Some((big_omega, big)) = big {
        if let Some(problem) = spring.check_stroke_within(big.stroke, limits) {
            t.notes.push(format!(
                "α = {alpha} N/m: warning: at ω = {big_omega:.2} rad/s {problem}"
            ));
        }
    }
}

/// The points as a table: body transmissibility, amplitudes, the sensor's errors, travel and
/// force; the peak per gain and stroke warnings as notes.
pub fn run_table(
    points: &[HarmonicPoint],
    cfg: &Config,
    spec: &RunSpec,
) -> Result<Table, ConfigError> {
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
            "motion",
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
        t.push(run_row(q, spec.z0));
    }
    t.notes
        .extend(points.iter().filter_map(|q| unsettled_note(q, spec.settle)));
    let limits = cfg.numerics.validity.limits();
    for &alpha in &spec.alphas {
        alpha_notes(&mut t, points, alpha, &s, &limits, spec.z0);
    }
    t.notes.push("amplitude ratio error = |A_u − A_x|/A_x (as in `qzs accuracy`), complex error = |U + X|/|X| = first harmonic of sensor.error over that of body.x".into());
    Ok(t)
}
