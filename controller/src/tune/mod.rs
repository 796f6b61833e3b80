//! `qzs tune`: the sensor-feedback gains `ρ = (α, δ)` of `g = α·y + δ·ẏ` (`y = x_body −
//! x_sensor`) designed by convex–concave (Karimi–Galdos) iteration over sampled closed-loop
//! frequency responses, every step a second-order cone program solved by Clarabel.
//!
//! Stages: a [`TuneSpec`] (validated) → a sampler ([`samples`]: harmonic balance of the
//! nonlinear model, the linearised model, or black-box runs of an FMU) gives, at each sample
//! frequency, the open loop identified at the current gains → [`step`] solves the convex
//! problem in the gains → the outer loop resamples and accepts or shrinks its trust region →
//! [`verify`] proves the result on the nonlinear model and the FMU → [`view`] renders it.
//!
//! With `K(jω) = α + jωδ`, every closed-loop response is `N(ρ)/D(ρ)` with `D = 1 − K·P_yf` and
//! `N` affine in the gains (see [`samples::LoopSample`]).

pub mod samples;
pub mod step;
pub mod verify;
pub mod view;

use crate::config::Config;
use anyhow::{bail, Result};
use samples::{LoopSample, Perf, Sampler};
use serde::Serialize;

/// A feedback gain.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Gain {
    /// α [N/m] on y.
    Alpha,
    /// δ [N·s/m] on ẏ.
    Delta,
}

impl Gain {
    /// Both gains, in vector order.
    pub const ALL: [Gain; 2] = [Gain::Alpha, Gain::Delta];

    /// Short name: `alpha` or `delta`.
    pub fn name(self) -> &'static str {
        match self {
            Gain::Alpha => "alpha",
            Gain::Delta => "delta",
        }
    }

    /// The FMU parameter: `controller.alpha` or `controller.delta`.
    pub fn fmu_name(self) -> &'static str {
        match self {
            Gain::Alpha => "controller.alpha",
            Gain::Delta => "controller.delta",
        }
    }

    /// Unit.
    pub fn unit(self) -> &'static str {
        match self {
            Gain::Alpha => "N/m",
            Gain::Delta => "N.s/m",
        }
    }

    /// Parses `alpha`, `delta` or the FMU names.
    pub fn parse(s: &str) -> Option<Gain> {
        Gain::ALL
            .into_iter()
            .find(|g| g.name() == s || g.fmu_name() == s)
    }

    /// Index in a gain vector.
    pub fn index(self) -> usize {
        self as usize
    }

    /// The default search interval.
    pub fn default_bounds(self) -> (f64, f64) {
        match self {
            Gain::Alpha => (-10_000.0, 50_000.0),
            Gain::Delta => (0.0, 10_000.0),
        }
    }
}

/// Gains `[α, δ]`.
pub type Gains = [f64; 2];

/// What is minimised.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum Objective {
    /// The largest body transmissibility |X2|/z0 over the samples (H∞ on samples).
    Peak,
    /// RMS of `output` under the ISO 8608 road of class `class` (1 = A … 8 = H) at `speed`
    /// [m/s] over the band (H2 on samples).
    Rms {
        /// Output whose RMS is minimised.
        output: Perf,
        /// ISO 8608 class.
        class: i32,
        /// Vehicle speed [m/s].
        speed: f64,
    },
}

/// A limit on a closed-loop amplitude under the harmonic road of amplitude `road.z0`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Limit {
    /// Actuator force amplitude [N].
    MaxForce,
    /// Suspension travel amplitude [m].
    MaxTravel,
    /// Dynamic tyre load amplitude over the static wheel load [-].
    MaxTyreLoad,
}

impl Limit {
    /// CLI name.
    pub fn name(self) -> &'static str {
        match self {
            Limit::MaxForce => "max_force",
            Limit::MaxTravel => "max_travel",
            Limit::MaxTyreLoad => "max_tyre_load",
        }
    }

    /// Unit of the limit.
    pub fn unit(self) -> &'static str {
        match self {
            Limit::MaxForce => "N",
            Limit::MaxTravel => "m",
            Limit::MaxTyreLoad => "× static load",
        }
    }
}

/// Everything `qzs tune` needs.
#[derive(Clone, Debug, PartialEq)]
pub struct TuneSpec {
    /// Gains tuned (the others stay at their configured values).
    pub free: Vec<Gain>,
    /// Search interval per gain `[lo, hi]`.
    pub bounds: [(f64, f64); 2],
    /// Band `[ω_min, ω_max]` [rad/s].
    pub band: (f64, f64),
    /// Number of sample frequencies (log grid, refined near the peak).
    pub samples: usize,
    /// The objective.
    pub objective: Objective,
    /// The limits, each with its value.
    pub limits: Vec<(Limit, f64)>,
    /// Where the responses come from.
    pub sampler: Sampler,
    /// Number of harmonics of the harmonic-balance sampler and verification.
    pub harmonics: usize,
    /// Stop when the objective changes by less than this, relative.
    pub tolerance: f64,
    /// Largest number of outer iterations.
    pub max_iterations: usize,
}

/// Smallest number of sample frequencies.
pub const MIN_SAMPLES: usize = 200;
/// Largest number of sample frequencies.
pub const MAX_SAMPLES: usize = 5000;

impl TuneSpec {
    /// Checks the spec against the configuration; errors name the option.
    pub fn validate(&self, cfg: &Config) -> Result<()> {
        if self.free.is_empty() {
            bail!("--gains: name at least one gain (alpha, delta)");
        }
        for g in Gain::ALL {
            let (lo, hi) = self.bounds[g.index()];
            if !(lo.is_finite() && hi.is_finite() && lo < hi && lo.abs().max(hi.abs()) <= 1e9) {
                bail!(
                    "--bounds {}: need lo < hi with |lo|, |hi| ≤ 1e9, got {lo}:{hi}",
                    g.name()
                );
            }
            let start = start_gains(cfg)[g.index()];
            if self.free.contains(&g) && !(lo..=hi).contains(&start) {
                bail!("--bounds {}: the start value {start} {} (the configured {}) lies outside {lo}:{hi}", g.name(), g.unit(), g.fmu_name());
            }
        }
        let (a, b) = self.band;
        if !(a > 0.0 && b > a && b.is_finite()) {
            bail!("--band: need 0 < ω_min < ω_max, got {a}:{b} rad/s");
        }
        if !(MIN_SAMPLES..=MAX_SAMPLES).contains(&self.samples) {
            bail!(
                "--points (sample frequencies) must be in [{MIN_SAMPLES}, {MAX_SAMPLES}], got {}",
                self.samples
            );
        }
        for (l, v) in &self.limits {
            if !(v.is_finite() && *v > 0.0) {
                bail!(
                    "--{}: must be a finite number > 0 {}, got {v}",
                    l.name().replace('_', "-"),
                    l.unit()
                );
            }
        }
        if let Objective::Rms { class, speed, .. } = self.objective {
            if !(1..=8).contains(&class) {
                bail!("--road-class must be in [1, 8], got {class}");
            }
            if !(speed > 0.0 && speed <= 200.0) {
                bail!("--speed must be in (0, 200] m/s, got {speed}");
            }
        }
        if cfg.harmonic_road().z0 <= 0.0 {
            bail!("road.z0 must be > 0 m: the samples are taken under the harmonic road of that amplitude");
        }
        crate::analysis::freq::check_harmonics(self.harmonics)?;
        if !(self.tolerance > 0.0
            && self.tolerance < 0.1
            && (1..=200).contains(&self.max_iterations))
        {
            bail!("--tolerance must be in (0, 0.1) and --max-iterations in [1, 200]");
        }
        Ok(())
    }
}

/// The configured gains `[α, δ]`.
pub fn start_gains(cfg: &Config) -> Gains {
    use qzs_fmu::variables::Var;
    [cfg.values.r(Var::Alpha), cfg.values.r(Var::Delta)]
}

/// The sample frequencies: a log grid over the band with `n − n/4` points, plus `n/4` points
/// refined around `peak` (±15 %) when given.
pub fn sample_grid(band: (f64, f64), n: usize, peak: Option<f64>) -> Vec<f64> {
    let (a, b) = band;
    let refine = if peak.is_some() { n / 4 } else { 0 };
    let m = n - refine;
    let mut w: Vec<f64> = (0..m)
        .map(|i| a * (b / a).powf(i as f64 / (m - 1) as f64))
        .collect();
    if let Some(p) = peak {
        let (lo, hi) = ((0.85 * p).max(a), (1.15 * p).min(b));
        w.extend((0..refine).map(|i| lo + (hi - lo) * (i as f64 + 0.5) / refine as f64));
    }
    w.sort_by(f64::total_cmp);
    w.dedup_by(|x, y| (*x - *y).abs() <= 1e-12 * y.abs());
    w
}

/// One outer iteration.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Iteration {
    /// Iteration number (0: the start).
    pub iteration: usize,
    /// Gains tried.
    pub gains: Gains,
    /// True (resampled) objective there.
    pub objective: f64,
    /// Trust-region radius, relative to each gain's interval.
    pub trust_radius: f64,
    /// Whether the step was accepted.
    pub accepted: bool,
}

/// How a tuning ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum StopReason {
    /// The objective changed by less than the tolerance.
    Converged,
    /// The trust region shrank to nothing without a better point.
    TrustRegionCollapsed,
    /// The iteration limit.
    IterationLimit,
}

/// The result before verification.
#[derive(Clone, Debug, PartialEq)]
pub struct Tuned {
    /// Start gains.
    pub start: Gains,
    /// Final gains.
    pub gains: Gains,
    /// Samples at the start gains.
    pub before: Vec<LoopSample>,
    /// Samples at the final gains.
    pub after: Vec<LoopSample>,
    /// The history.
    pub iterations: Vec<Iteration>,
    /// Response evaluations used (one per sample frequency per sampling).
    pub evaluations: usize,
    /// Why it stopped.
    pub stop: StopReason,
}

/// The closed loop linearised at rest with gains `g`: `Ok(largest real part)` of its
/// eigenvalues (the QZS sensor's structural zero at β = 0 left out), or an error naming the
/// unstable one.
pub fn linear_stability(cfg: &Config, g: &Gains) -> Result<f64> {
    let mut sys = cfg.system()?;
    sys.params.feedback = qzs_fmu::model::sensor::Feedback {
        alpha: g[0],
        delta: g[1],
    };
    let lin = sys.linearise();
    let n = lin.stiffness.nrows();
    let mut a = nalgebra::DMatrix::zeros(2 * n, 2 * n);
    a.view_mut((0, n), (n, n)).fill_with_identity();
    a.view_mut((n, 0), (n, n)).copy_from(&(-&lin.stiffness));
    a.view_mut((n, n), (n, n)).copy_from(&(-&lin.damping));
    let eig = a.complex_eigenvalues();
    let scale = eig.iter().map(|l| l.norm()).fold(1e-12, f64::max);
    let structural = sys.params.sensor.spring.beta().abs() <= 1e-9;
    let worst = eig
        .iter()
        .filter(|l| !(structural && l.norm() <= 1e-9 * scale))
        .map(|l| l.re)
        .fold(f64::NEG_INFINITY, f64::max);
    if worst > 1e-9 * scale {
        bail!("the closed loop linearised at rest is unstable at α = {} N/m, δ = {} N·s/m (an eigenvalue with real part {worst:.4e} 1/s)", g[0], g[1]);
    }
    Ok(worst)
}

/// The objective's value at gains `g` on `samples`.
pub fn objective_value(spec: &TuneSpec, samples: &[LoopSample], g: &Gains) -> f64 {
    match spec.objective {
        Objective::Peak => step::peak(samples, g).0,
        Objective::Rms {
            output,
            class,
            speed,
        } => step::rms(samples, g, output, class, speed),
    }
}

/// Relative slack within which a resampled limit counts as met (the samplers' accuracy).
pub const LIMIT_SLACK: f64 = 1e-4;

/// Merit of a point: limits first (their largest ratio, when above 1), then the objective.
fn merit(spec: &TuneSpec, cfg: &Config, samples: &[LoopSample], g: &Gains) -> (f64, f64) {
    let (ratio, _) = step::limit_ratio(spec, cfg, samples, g);
    let stable = samples.iter().all(|s| s.den().at(g).norm().is_finite());
    let j = objective_value(spec, samples, g);
    if !stable || !j.is_finite() {
        return (f64::INFINITY, f64::INFINITY);
    }
    (
        if ratio > 1.0 + LIMIT_SLACK {
            ratio
        } else {
            0.0
        },
        j,
    )
}

/// Whether the model behind the sampler can be checked for stability by its linearisation.
fn model_based(sampler: &Sampler) -> bool {
    !matches!(sampler, Sampler::Fmu(_))
}

/// The error a finished iteration ends in, if any: limits still violated (naming the binding
/// one and the best value reached), or no convergence.
fn outcome_error(
    spec: &TuneSpec,
    cfg: &Config,
    cur: &[LoopSample],
    g: &Gains,
    m: (f64, f64),
    stop: StopReason,
) -> Result<()> {
    if m.0 > 0.0 {
        let (ratio, binding) = step::limit_ratio(spec, cfg, cur, g);
        let Some(l) = binding else {
            bail!("the objective is not finite at α = {} N/m, δ = {} N·s/m: check the road and band settings", g[0], g[1]);
        };
        let value = spec
            .limits
            .iter()
            .find(|x| x.0 == l)
            .map_or(f64::NAN, |x| x.1);
        bail!("the limits cannot be met: the binding one is --{} = {value} {}; the smallest value the iteration reached within the bounds is {:.4} {} (a local search; at α = {:.1} N/m, δ = {:.1} N·s/m)", l.name().replace('_', "-"), l.unit(), ratio * value, l.unit(), g[0], g[1]);
    }
    if stop == StopReason::IterationLimit {
        bail!("the iteration did not converge in {} iterations (last objective {:.6} at α = {:.3} N/m, δ = {:.3} N·s/m): no gain is returned; raise --max-iterations or loosen --tolerance", spec.max_iterations, m.1, g[0], g[1]);
    }
    Ok(())
}

/// A sampling at gains over frequencies.
type Take<'a> = dyn Fn(&Gains, &[f64]) -> Result<Vec<LoopSample>> + 'a;

/// The samples at the start: a coarse pass finds the peak, the fine grid is refined around it.
/// Returns them and the evaluations used.
fn initial_samples(
    spec: &TuneSpec,
    start: &Gains,
    take: &Take<'_>,
) -> Result<(Vec<LoopSample>, usize)> {
    let coarse = take(start, &sample_grid(spec.band, spec.samples / 4, None))?;
    let omegas = sample_grid(spec.band, spec.samples, Some(step::peak(&coarse, start).1));
    let before = take(start, &omegas)?;
    let evaluations = coarse.len() + before.len();
    Ok((before, evaluations))
}

/// What one outer iteration found.
enum Trial {
    /// The solver certified no step from the iterate.
    NoStep,
    /// The convex model predicts (almost) no gain: converged, without resampling.
    Converged,
    /// A candidate, its samples, its merit and the evaluations they took.
    Point(Gains, Vec<LoopSample>, (f64, f64), usize),
}

/// The convex step from `g` and, unless it stays or predicts no gain, the candidate resampled
/// on a grid refined around its (predicted) peak: the peak moves with the gains, and a grid
/// fixed around the old one would miss it. (For the RMS objective the grid stays: its integral
/// must be compared on one grid.)
fn trial(
    spec: &TuneSpec,
    cfg: &Config,
    cur: &[LoopSample],
    g: &Gains,
    m: (f64, f64),
    radius: f64,
    take: &Take<'_>,
) -> Result<Trial> {
    let cand = step::step(spec, cfg, cur, g, radius)?;
    if cand == *g {
        return Ok(Trial::NoStep);
    }
    let predicted = merit(spec, cfg, cur, &cand);
    if m.0 == 0.0 && predicted.0 == 0.0 && (m.1 - predicted.1) <= spec.tolerance * m.1 {
        return Ok(Trial::Converged);
    }
    let grid = match spec.objective {
        Objective::Peak => sample_grid(spec.band, spec.samples, Some(step::peak(cur, &cand).1)),
        Objective::Rms { .. } => cur.iter().map(|x| x.omega).collect(),
    };
    let next = take(&cand, &grid)?;
    let mn = merit(spec, cfg, &next, &cand);
    Ok(Trial::Point(cand, next, mn, grid.len()))
}

/// Tunes the gains: samples, convex steps within a trust region, resampling, acceptance.
pub fn tune(spec: &TuneSpec, cfg: &Config, progress: crate::progress::Progress) -> Result<Tuned> {
    spec.validate(cfg)?;
    let start = start_gains(cfg);
    if model_based(&spec.sampler) {
        linear_stability(cfg, &start)
            .map_err(|e| anyhow::anyhow!("the start gains must give a stable loop: {e}"))?;
    }
    let warm = samples::Warm::default();
    let take = |g: &Gains, w: &[f64]| {
        samples::sample(
            &spec.sampler,
            cfg,
            g,
            w,
            spec.harmonics,
            progress,
            Some(&warm),
        )
    };
    let (before, mut evaluations) = initial_samples(spec, &start, &take)?;
    let (mut g, mut cur, mut m) = (start, before.clone(), merit(spec, cfg, &before, &start));
    let mut radius = 0.25;
    let mut iterations = vec![Iteration {
        iteration: 0,
        gains: g,
        objective: m.1,
        trust_radius: radius,
        accepted: true,
    }];
    let mut stop = StopReason::IterationLimit;
    for k in 1..=spec.max_iterations {
        let (cand, next, mn, used) = match trial(spec, cfg, &cur, &g, m, radius, &take)? {
            Trial::NoStep => {
                // No certified step: a smaller trust region, not a claim of convergence.
                radius *= 0.5;
                if radius < 1e-4 {
                    stop = StopReason::TrustRegionCollapsed;
                    break;
                }
                continue;
            }
            Trial::Converged => {
                stop = StopReason::Converged;
                break;
            }
            Trial::Point(cand, next, mn, used) => (cand, next, mn, used),
        };
        evaluations += used;
        let stable = !model_based(&spec.sampler) || linear_stability(cfg, &cand).is_ok();
        let accepted = stable && (mn.0 < m.0 || (mn.0 == m.0 && mn.1 < m.1));
        iterations.push(Iteration {
            iteration: k,
            gains: cand,
            objective: mn.1,
            trust_radius: radius,
            accepted,
        });
        if accepted {
            let change = if m.0 > 0.0 {
                (m.0 - mn.0) / m.0
            } else {
                (m.1 - mn.1) / m.1
            };
            (g, cur, m) = (cand, next, mn);
            if change < spec.tolerance && m.0 == 0.0 {
                stop = StopReason::Converged;
                break;
            }
        } else {
            radius *= 0.5;
            if radius < 1e-4 {
                stop = StopReason::TrustRegionCollapsed;
                break;
            }
        }
    }
    outcome_error(spec, cfg, &cur, &g, m, stop)?;
    Ok(Tuned {
        start,
        gains: g,
        before,
        after: cur,
        iterations,
        evaluations,
        stop,
    })
}
