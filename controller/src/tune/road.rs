//! The RMS objective measured on the road itself: the nonlinear closed loop driven over an
//! ISO 8608 road realisation, in time, exactly as the FMU runs it (`road.source = 4`).
//!
//! The road is ISO 8608 class `class` at `speed` [m/s], limited to the spatial frequencies
//! `n = ω/(2π·speed)` of the tuner's band `[ω_min, ω_max]` [rad/s], drawn as the FMU draws it
//! from `road.seed` and `road.random.components`. A run starts at rest, settles for
//! [`SETTLE`] s and is measured for [`MEASURE`] s, sampled 16 times per period of `ω_max`:
//! the same window of the same road at every gain point, so that the objective is a smooth
//! function of the gains. A loop whose slowest pole (linearised at rest) has not decayed by
//! e⁻⁸ within the settling is flagged ([`RoadRun::settled`]). Measured: the RMS of the output about its mean (body acceleration [m/s²] or
//! displacement [m]), and for the limits the largest |actuator force| [N], |suspension
//! travel| [m] and |dynamic tyre load| `|K1·d + C1·ḋ|` over the static wheel load [-] (ḋ by
//! fourth-order central differences of the samples) — peak values of that run, not
//! amplitudes of a harmonic.
//!
//! The same numbers come from the FMU ([`fmu_road_run`]) and from the model in process
//! ([`road_run`]), from the same samples through [`RoadRun::of_samples`].

use super::error::{Result, TuneError, While};
use super::samples::{Perf, Scale};
use super::{Gains, Limit};
use crate::config::Config;
use crate::fmu::Fmu;
use qzs_model::variables::Var;
use qzs_model::Simulation;
use serde::Serialize;
use std::f64::consts::PI;

/// Settling before a road run is measured [s].
pub const SETTLE: f64 = 60.0;

/// Measured duration of a road run [s].
pub const MEASURE: f64 = 240.0;

/// Samples per period of the band's highest frequency.
const SAMPLES_PER_PERIOD: f64 = 16.0;

/// The ISO 8608 road of the RMS objective.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct IsoRoad {
    /// ISO 8608 class, 1 = A … 8 = H.
    pub class: i32,
    /// Vehicle speed [m/s].
    pub speed: f64,
    /// The band of angular frequencies it covers [rad/s].
    pub band: (f64, f64),
}

impl IsoRoad {
    /// Spatial-frequency limits `[n_min, n_max]` [cycles/m] of the band at the speed.
    pub fn spatial_band(&self) -> (f64, f64) {
        let k = 1.0 / (2.0 * PI * self.speed);
        (self.band.0 * k, self.band.1 * k)
    }

    /// `cfg` with this road as its excitation (the FMU's parameters `road.source = 4`,
    /// `road.iso.*`).
    pub fn config(&self, cfg: &Config) -> Result<Config> {
        let mut c = cfg.clone();
        let (n_min, n_max) = self.spatial_band();
        c.set_value(Var::RoadSourceCode.name(), 4.0)?;
        c.set_value(Var::IsoClass.name(), self.class as f64)?;
        c.set_value(Var::IsoSpeed.name(), self.speed)?;
        c.set_value(Var::IsoNMin.name(), n_min)?;
        c.set_value(Var::IsoNMax.name(), n_max)?;
        c.parameters()
            .doing(|| "the ISO 8608 road of the RMS objective".into())?;
        Ok(c)
    }

    /// RMS displacement of the road realisation of `cfg` over the band [m].
    pub fn road_rms(&self, cfg: &Config) -> Result<f64> {
        let p = self.config(cfg)?.parameters()?;
        let sum = p
            .road
            .cosines()
            .ok_or_else(|| TuneError::Refused("the ISO road has no cosine sum".into()))?;
        Ok(sum.mean_square().sqrt())
    }

    /// The amplitude of the harmonic with the road's RMS, `√2·σ_z` [m]: the level at which
    /// the harmonic-balance samples of the convex model are taken.
    pub fn equivalent_amplitude(&self, cfg: &Config) -> Result<f64> {
        Ok(2f64.sqrt() * self.road_rms(cfg)?)
    }

    /// The sampling interval of a run [s].
    pub fn sample_step(&self) -> f64 {
        2.0 * PI / (SAMPLES_PER_PERIOD * self.band.1)
    }
}

/// What one road run measured.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct RoadRun {
    /// RMS of the objective's output about its mean [m/s² or m].
    pub rms: f64,
    /// 3σ of actuator.g [N].
    pub max_force: f64,
    /// 3σ of suspension.travel [m].
    pub max_travel: f64,
    /// 3σ of the dynamic tyre load over the static wheel load [-].
    pub max_tyre_load: f64,
    /// Time constant of the slowest pole of the loop linearised at rest [s].
    pub time_constant: f64,
}

/// Standard deviations in a limit's value on the road: a Gaussian response exceeds 3σ
/// 0.27 % of the time.
pub const SIGMAS: f64 = 3.0;

/// Standard deviation about the mean.
fn std_dev(x: &[f64]) -> f64 {
    let n = x.len().max(1) as f64;
    let mean = x.iter().sum::<f64>() / n;
    (x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n).sqrt()
}

/// Root mean square (about zero).
fn rms_value(x: &[f64]) -> f64 {
    (x.iter().map(|v| v * v).sum::<f64>() / x.len().max(1) as f64).sqrt()
}

/// The outputs a road run records, in this order.
pub const RECORDED: [Var; 5] = [
    Var::BodyX,
    Var::BodyA,
    Var::ActuatorG,
    Var::SuspensionTravel,
    Var::TyreDeflection,
];

impl RoadRun {
    /// The value of limit `l` in this run.
    pub fn limit_value(&self, l: Limit) -> f64 {
        match l {
            Limit::MaxForce => self.max_force,
            Limit::MaxTravel => self.max_travel,
            Limit::MaxTyreLoad => self.max_tyre_load,
        }
    }

    /// The run's numbers from samples `rows[k] = RECORDED` values at equal steps `h` [s].
    pub fn of_samples(
        rows: &[[f64; 5]],
        h: f64,
        output: Perf,
        scale: &Scale,
        time_constant: f64,
    ) -> RoadRun {
        let column = |k: usize| -> Vec<f64> { rows.iter().map(|r| r[k]).collect() };
        let d = column(4);
        let tyre: Vec<f64> = (2..d.len().saturating_sub(2))
            .map(|i| {
                let rate = (d[i - 2] - 8.0 * d[i - 1] + 8.0 * d[i + 1] - d[i + 2]) / (12.0 * h);
                (scale.tyre.0 * d[i] + scale.tyre.1 * rate) / scale.wheel_load
            })
            .collect();
        RoadRun {
            rms: std_dev(&column(if output == Perf::Accel { 1 } else { 0 })),
            max_force: SIGMAS * rms_value(&column(2)),
            max_travel: SIGMAS * std_dev(&column(3)),
            max_tyre_load: SIGMAS * std_dev(&tyre),
            time_constant,
        }
    }

    /// Whether the start transient has decayed by e⁻⁸ before the measurement.
    pub fn settled(&self) -> bool {
        8.0 * self.time_constant <= SETTLE
    }
}

/// The time constant [s] of a pole with real part `worst` [1/s] (∞ if it does not decay).
fn time_constant(worst: f64) -> f64 {
    if worst < 0.0 {
        -1.0 / worst
    } else {
        f64::INFINITY
    }
}

/// The sampling of a run after settling: `(h, number of samples)`.
fn sampling(road: &IsoRoad) -> (f64, usize) {
    let h = road.sample_step();
    (h, (MEASURE / h).round() as usize + 1)
}

/// One road run of the model in process at gains `g` on `cfg` (the road's own config).
pub fn road_run(road: &IsoRoad, cfg: &Config, g: &Gains, output: Perf) -> Result<RoadRun> {
    let tau = time_constant(super::linear_stability(cfg, g)?);
    let rc = road.config(cfg)?;
    let mut p = rc.parameters()?;
    let scale = Scale::of_parameters(&p, rc.harmonic_road().z0);
    p.feedback = qzs_model::sensor::Feedback {
        alpha: g[0],
        delta: g[1],
    };
    let mut sim = Simulation::new(p, 0.0);
    let (h, n) = sampling(road);
    let mut rows = Vec::with_capacity(n);
    for k in 0..n {
        sim.advance_to(SETTLE + k as f64 * h).map_err(|e| {
            TuneError::Refused(format!(
                "the road run at α = {}, δ = {} failed at t = {:.3} s: {e}",
                g[0], g[1], sim.time
            ))
        })?;
        let o = sim.outputs();
        rows.push([
            o.body_x,
            o.body_a,
            o.actuator_g,
            o.suspension_travel,
            o.tyre_deflection,
        ]);
    }
    Ok(RoadRun::of_samples(&rows, h, output, &scale, tau))
}

/// The same run through the FMU `fmu` (instance `name`): the road's parameters and the gains
/// set, stepped at the sampling interval.
pub fn fmu_road_run(
    fmu: &Fmu,
    road: &IsoRoad,
    cfg: &Config,
    g: &Gains,
    output: Perf,
    name: &str,
) -> Result<RoadRun> {
    let tau = time_constant(super::linear_stability(cfg, g)?);
    let rc = road.config(cfg)?;
    let mut s = fmu.instantiate(name)?;
    let (reals, ints) = rc.assignments();
    let mut reals: Vec<(&str, f64)> = reals;
    reals.push((Var::Alpha.name(), g[0]));
    reals.push((Var::Delta.name(), g[1]));
    s.set_reals(&reals)?;
    s.set_integers(&ints)?;
    let (h, n) = sampling(road);
    let stop = SETTLE + (n - 1) as f64 * h;
    s.initialize(0.0, Some(stop + 1.0))?;
    s.record(&[], SETTLE, h)
        .doing(|| "the FMU's road run, settling".into())?;
    let names: Vec<&str> = RECORDED.iter().map(|v| v.name()).collect();
    let rows = s
        .record(&names, stop, h)
        .doing(|| "the FMU's road run, measuring".into())?;
    let rows: Vec<[f64; 5]> = rows
        .iter()
        .map(|r| std::array::from_fn(|k| r[k + 1]))
        .collect();
    Ok(RoadRun::of_samples(
        &rows,
        h,
        output,
        &Scale::of_config(cfg)?,
        tau,
    ))
}
