//! Sensor accuracy maps: amplitude error `|A_u − A_x|/A_x` and phase error of the sensor's
//! relative motion `u` against the host's absolute motion `−x` over ω × z0 × λ0, from the
//! stable steady states an up-sweep follows (harmonic balance with continuation; the paper's
//! Fig 9, extended).

use super::freq::{compute_curve, sweep_at, Curve, FreqSpec};
use crate::plants::{Param, PlantSystem};
use crate::table::{Cell, Table};
use anyhow::Result;
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use std::f64::consts::PI;

/// Grid and tolerance.
#[derive(Clone, Debug, PartialEq)]
pub struct AccuracySpec {
    /// Road frequencies [rad/s] (ascending).
    pub omegas: Vec<f64>,
    /// Road amplitudes [m].
    pub z0s: Vec<f64>,
    /// Pre-compressions [m].
    pub lambdas: Vec<f64>,
    /// Number of harmonics.
    pub harmonics: usize,
    /// Amplitude-error tolerance (fraction) for the summary.
    pub tolerance: f64,
}

/// First harmonics `(A_u, φ_u, A_x, φ_x)` at `omega` on the up- or down-sweep of `curve`.
fn on_sweep(curve: &Curve, omega: f64, up: bool) -> Option<(f64, f64, f64, f64)> {
    let (au, pu) = sweep_at(curve, "sensor.u", omega, up)?;
    let (ax, px) = sweep_at(curve, "body.x", omega, up)?;
    Some((au, pu, ax, px))
}

/// The accuracy map of `base` (its λ0 and z0 replaced by the grid's).
pub fn accuracy(base: &PlantSystem, spec: &AccuracySpec, progress: bool) -> Result<Table> {
    let combos: Vec<(f64, f64)> = spec
        .z0s
        .iter()
        .flat_map(|&z| spec.lambdas.iter().map(move |&l| (z, l)))
        .collect();
    let bar = if progress {
        ProgressBar::new(combos.len() as u64)
    } else {
        ProgressBar::hidden()
    };
    bar.set_style(
        ProgressStyle::with_template("accuracy {bar:30} {pos}/{len} (z0, λ0) pairs {elapsed}")
            .expect("valid template"),
    );
    let (lo, hi) = (spec.omegas[0], *spec.omegas.last().expect("non-empty"));
    let freq = FreqSpec {
        param: Param::Omega,
        from: lo,
        to: hi,
        harmonics: spec.harmonics,
        outputs: vec!["sensor.u".into(), "body.x".into()],
        stability: true,
    };
    let curves: Vec<Result<Curve>> = combos
        .par_iter()
        .map(|&(z0, l)| {
            let mut sys = base.clone();
            sys.z0 = z0;
            sys.params.sensor.spring.lambda0 = l;
            let c = compute_curve(format!("z0 = {z0}, λ0 = {l}"), sys, lo, &freq);
            bar.inc(1);
            c
        })
        .collect();
    bar.finish_and_clear();
    let mut t = Table::new(
        format!("Sensor accuracy on the stable states of up- and down-sweeps, H = {}: amplitude error |A_u − A_x|/A_x and phase of u against −x", spec.harmonics),
        &["z0 [m]", "lambda0 [m]", "omega [rad/s]", "sweep", "A_u [m]", "A_x [m]", "amplitude error [-]", "phase error [deg]", "exceeds tolerance"],
    );
    for (&(z0, l), curve) in combos.iter().zip(curves) {
        let curve = curve?;
        let mut bad: Vec<f64> = vec![];
        for &w in &spec.omegas {
            let mut worst: f64 = 0.0;
            for up in [true, false] {
                let sweep = if up { "up" } else { "down" };
                let Some((au, pu, ax, px)) = on_sweep(&curve, w, up) else {
                    t.push(vec![
                        Cell::Num(z0),
                        Cell::Num(l),
                        Cell::Num(w),
                        Cell::from(sweep),
                        Cell::Num(f64::NAN),
                        Cell::Num(f64::NAN),
                        Cell::Num(f64::NAN),
                        Cell::Num(f64::NAN),
                        Cell::from("no stable state"),
                    ]);
                    continue;
                };
                let err = (au - ax).abs() / ax;
                let dphi = ((pu - (px + PI)) + PI).rem_euclid(2.0 * PI) - PI;
                worst = worst.max(err);
                t.push(vec![
                    Cell::Num(z0),
                    Cell::Num(l),
                    Cell::Num(w),
                    Cell::from(sweep),
                    Cell::Num(au),
                    Cell::Num(ax),
                    Cell::Num(err),
                    Cell::Num(dphi.to_degrees()),
                    Cell::from(err > spec.tolerance),
                ]);
            }
            if worst > spec.tolerance {
                bad.push(w);
            }
        }
        t.notes.push(match (bad.first(), bad.last()) {
            (None, _) => format!("z0 = {z0} m, λ0 = {l} m: amplitude error ≤ {} on the whole grid", spec.tolerance),
            (Some(a), Some(b)) => format!("z0 = {z0} m, λ0 = {l} m: amplitude error > {} (on some stable state) at {} of {} grid frequencies, between {a} and {b} rad/s", spec.tolerance, bad.len(), spec.omegas.len()),
            _ => unreachable!(),
        });
    }
    Ok(t)
}
