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
//! The same numbers come from the FMU ([`fmu_road_experiment`], on either back-end of the
//! experiment runner) and from the model in process ([`road_run`]), reduced by the same
//! [`statistics`].

use super::error::{Result, TuneError, While};
use super::samples::{Perf, Scale};
use super::{Gains, Limit};
use crate::config::Config;
use crate::experiments::{road_statistic, Experiment, Measurement, RoadOutput};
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

/// The FMU parameters of the road that `--road-class`, `--speed` and `--band` set (a
/// configuration must not set them itself under the RMS objective).
pub const SET_BY_OPTIONS: [Var; 5] = [
    Var::RoadSourceCode,
    Var::IsoClass,
    Var::IsoSpeed,
    Var::IsoNMin,
    Var::IsoNMax,
];

/// The first of [`SET_BY_OPTIONS`] that `cfg` sets, if any.
pub fn set_by_options(cfg: &Config) -> Option<&str> {
    cfg.set
        .iter()
        .map(String::as_str)
        .find(|n| SET_BY_OPTIONS.iter().any(|v| v.name() == *n))
}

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
    /// The class's letter, A … H (`?` outside 1 … 8).
    pub fn class_letter(&self) -> char {
        match self.class {
            1..=8 => (b'A' + (self.class - 1) as u8) as char,
            _ => '?',
        }
    }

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
        let stats: Vec<f64> = statistics(output, scale)
            .iter()
            .map(|(column, stat)| {
                let y: Vec<f64> = rows.iter().map(|r| r[*column]).collect();
                road_statistic(&y, h, stat)
            })
            .collect();
        RoadRun::of_statistics(&stats, time_constant)
    }

    /// The run from its [`statistics`]' values, in their order.
    pub fn of_statistics(stats: &[f64], time_constant: f64) -> RoadRun {
        RoadRun {
            rms: stats[0],
            max_force: SIGMAS * stats[1],
            max_travel: SIGMAS * stats[2],
            max_tyre_load: SIGMAS * stats[3],
            time_constant,
        }
    }

    /// Whether the start transient has decayed by e⁻⁸ before the measurement.
    pub fn settled(&self) -> bool {
        8.0 * self.time_constant <= SETTLE
    }
}

/// The statistics of a road run, each with the [`RECORDED`] column it reduces: the RMS of the
/// objective's output about its mean (body.a or body.x), the RMS of actuator.g about zero, the
/// standard deviations of suspension.travel and of the dynamic tyre load `K1·d + C1·ḋ` over
/// the static wheel load.
pub fn statistics(output: Perf, scale: &Scale) -> [(usize, RoadOutput); 4] {
    let objective = if output == Perf::Accel { 1 } else { 0 };
    [
        (
            objective,
            RoadOutput::plain(RECORDED[objective].name(), true),
        ),
        (2, RoadOutput::plain(RECORDED[2].name(), false)),
        (3, RoadOutput::plain(RECORDED[3].name(), true)),
        (
            4,
            RoadOutput {
                name: RECORDED[4].name().to_string(),
                weight: scale.tyre.0,
                rate_weight: scale.tyre.1,
                scale: scale.wheel_load,
                about_mean: true,
            },
        ),
    ]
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
pub fn sampling(road: &IsoRoad) -> (f64, usize) {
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

/// The same run as an FMU experiment for the experiment runner (this project's FMU: the
/// road's parameters and the gains set, stepped at the sampling interval, reduced by
/// [`statistics`]), with the loop's time constant [s] for [`RoadRun::of_statistics`].
pub fn fmu_road_experiment(
    road: &IsoRoad,
    cfg: &Config,
    g: &Gains,
    output: Perf,
) -> Result<(Experiment, f64)> {
    let tau = time_constant(super::linear_stability(cfg, g)?);
    let rc = road.config(cfg)?;
    let (mut reals, integers) = Experiment::assignments_of(&rc);
    reals.push((Var::Alpha.name().to_string(), g[0]));
    reals.push((Var::Delta.name().to_string(), g[1]));
    let (h, n) = sampling(road);
    let outputs = statistics(output, &Scale::of_config(cfg)?)
        .into_iter()
        .map(|(_, o)| o)
        .collect();
    let experiment = Experiment {
        reals,
        integers,
        omega: 0.0,
        settle: SETTLE,
        periods: 0,
        measurement: Measurement::Road {
            outputs,
            step: h,
            measure: (n - 1) as f64 * h,
        },
    };
    Ok((experiment, tau))
}
