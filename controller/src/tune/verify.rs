//! Verification of tuned gains, always: harmonic-balance continuation of the nonlinear model
//! over the whole band (coexisting branches, jumps and Floquet stability included) and FMU time
//! simulation at the peak frequencies, with the objective and the limits recomputed from those
//! runs.

use super::samples::{fmu_run, FmuNames, FmuSampler};
use super::{Gains, TuneSpec};
use crate::analysis::freq::{
    compute_curve, stable_peak, stable_valid_peak, Curve, Event, FreqSpec,
};
use crate::config::Config;
use crate::fmu::Fmu;
use crate::plants::Param;
use anyhow::Result;
use qzs_fmu::model::sensor::Feedback;
use qzs_fmu::variables::Var;
use serde::Serialize;

/// One verification's numbers.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Check {
    /// The objective recomputed (peak: highest stable |X2|/z0).
    pub objective: f64,
    /// Where the body response peaks [rad/s].
    pub peak_omega: f64,
    /// Largest actuator force amplitude [N].
    pub max_force: f64,
    /// Largest suspension travel amplitude [m].
    pub max_travel: f64,
    /// What the user must know (coexisting branches, jumps, strokes, instability).
    pub notes: Vec<String>,
}

/// Both verifications.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Verification {
    /// Harmonic-balance continuation of the nonlinear model over the band.
    pub hb: Check,
    /// FMU steady states at the peak frequencies (the `fmi` crate).
    pub fmu: Check,
}

/// The highest first-harmonic amplitude of `output` over the stable points of `curve`.
fn stable_max(curve: &Curve, output: Var) -> f64 {
    (0..curve.branch.points.len())
        .filter(|&i| curve.branch.points[i].stable() == Some(true))
        .map(|i| curve.first_harmonic(output, i).0)
        .fold(0.0, f64::max)
}

/// Harmonic-balance continuation over the band at gains `g`, compared with the objective on
/// the tuner's samples.
pub fn hb_check(
    spec: &TuneSpec,
    cfg: &Config,
    g: &Gains,
    tuned_samples: &[super::samples::LoopSample],
) -> Result<(Check, Curve)> {
    let mut sys = cfg.system()?;
    sys.params.feedback = Feedback {
        alpha: g[0],
        delta: g[1],
    };
    let z0 = sys.road.z0;
    let fs = FreqSpec {
        param: Param::Omega,
        from: spec.band.0,
        to: spec.band.1,
        harmonics: spec.harmonics,
        auto_harmonics: true,
        outputs: vec![Var::BodyX, Var::SensorU],
        stability: true,
        numerics: cfg.numerics,
    };
    let curve = compute_curve(format!("α = {:.1}, δ = {:.1}", g[0], g[1]), sys, &fs)?;
    let (amp, w) = stable_peak(&curve, Var::BodyX).unwrap_or((f64::NAN, f64::NAN));
    let mut notes = vec![];
    if curve.branch_count() > 1 {
        notes.push(format!("{} coexisting branches over the band: the peak is the highest stable state on any of them", curve.branch_count()));
    }
    for e in &curve.events {
        if e.is_warning() || matches!(e, Event::Jump { .. }) {
            notes.push(crate::analysis::freq::describe(
                &curve,
                e,
                Param::Omega,
                &[Var::BodyX, Var::SensorU],
            ));
        }
    }
    let sampled = super::step::peak(tuned_samples, g).0;
    if amp / z0 > sampled * (1.0 + 1e-3) {
        notes.push(format!("a stable state on the band reaches |X2|/z0 = {:.4} at {w:.3} rad/s, above the tuned objective {sampled:.4} (the sampler followed another state there)", amp / z0));
    } else if amp / z0 < sampled * (1.0 - 1e-3) {
        notes.push(format!("the sampled peak {sampled:.4} lies on a state that is not the stable one: the highest stable state reaches {:.4}", amp / z0));
    }
    if let Some((valid, wv)) = stable_valid_peak(&curve, Var::BodyX) {
        if valid < amp * (1.0 - 1e-6) {
            notes.push(format!("the highest stable state needs a sensor stroke beyond the validity limit (not a motion of the device); within the limit the highest stable state reaches |X2|/z0 = {:.4} at {wv:.3} rad/s", valid / z0));
        }
    }
    if !curve.branch.points.iter().any(|p| p.stable() == Some(true)) {
        notes.push("no stable periodic state on the band".into());
    }
    let check = Check {
        objective: amp / z0,
        peak_omega: w,
        max_force: stable_max(&curve, Var::ActuatorG),
        max_travel: stable_max(&curve, Var::SuspensionTravel),
        notes,
    };
    Ok((check, curve))
}

/// FMU steady states at `omegas` with gains `g` (the FMU and its variable names as the FMU
/// sampler drives it): the largest transmissibility, actuator force `|K(jω)·Y|` and travel.
pub fn fmu_check(f: &FmuSampler, cfg: &Config, g: &Gains, omegas: &[f64]) -> Result<Check> {
    let fmu = Fmu::load(&f.path)?;
    let z0 = cfg.harmonic_road().z0;
    let ours = f.names == FmuNames::default();
    let mut best = Check {
        objective: 0.0,
        peak_omega: f64::NAN,
        max_force: 0.0,
        max_travel: 0.0,
        notes: vec![],
    };
    for (i, &w) in omegas.iter().enumerate() {
        // [y, body, accel, travel, tyre] first harmonics.
        let ph = fmu_run(&fmu, f, cfg, g, (w, 0.0), &format!("verify-{i}"))?;
        let t = ph[1].norm() / z0;
        if t > best.objective {
            best.objective = t;
            best.peak_omega = w;
        }
        best.max_travel = best.max_travel.max(ph[3].norm());
        best.max_force = best
            .max_force
            .max((nalgebra::Complex::new(g[0], w * g[1]) * ph[0]).norm());
        if ours {
            let spring = cfg.parameters()?.sensor.spring;
            if let Some(p) =
                spring.check_stroke_within(ph[0].norm(), &cfg.numerics.validity.limits())
            {
                best.notes.push(format!("at ω = {w:.3} rad/s {p}"));
            }
        }
    }
    Ok(best)
}
