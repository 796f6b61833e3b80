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

pub mod error;
pub mod evaluate;
pub mod front;
pub mod road;
pub mod samples;
pub mod search;
pub mod step;
pub mod verify;
pub mod view;

use crate::config::Config;
use error::{refuse, Result, While};
pub use evaluate::Evaluation;
use qzs_model::variables::Var;
use samples::{LoopSample, Perf, Sampler};
pub use search::tune;
use serde::Serialize;
use std::sync::Arc;

/// A feedback gain (`--gains` takes the short names or the FMU names).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Gain {
    /// α [N/m] on y.
    Alpha,
    /// δ [N·s/m] on ẏ.
    Delta,
}

/// `--gains`: the short names, with the FMU names as aliases.
impl clap::ValueEnum for Gain {
    fn value_variants<'a>() -> &'a [Self] {
        &Gain::ALL
    }

    fn to_possible_value(&self) -> Option<clap::builder::PossibleValue> {
        let help = match self {
            Gain::Alpha => "α [N/m] on y",
            Gain::Delta => "δ [N·s/m] on ẏ",
        };
        Some(
            clap::builder::PossibleValue::new(self.name())
                .alias(self.fmu_name())
                .help(help),
        )
    }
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

    /// The FMU parameter.
    pub fn var(self) -> Var {
        match self {
            Gain::Alpha => Var::Alpha,
            Gain::Delta => Var::Delta,
        }
    }

    /// The FMU parameter's name: `controller.alpha` or `controller.delta`.
    pub fn fmu_name(self) -> &'static str {
        self.var().name()
    }

    /// Symbol: `α` or `δ`.
    pub fn symbol(self) -> &'static str {
        match self {
            Gain::Alpha => "α",
            Gain::Delta => "δ",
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
            Gain::Delta => (-10_000.0, 10_000.0),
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
    /// Largest number of local (trust-region) steps over the whole tuning.
    pub max_iterations: usize,
    /// Points per tuned gain of the global scan (0: none, start from the configured gains).
    pub scan: usize,
    /// Optimise over states within the sensor's validity limit only (`numerics.validity`).
    pub within_validity: bool,
    /// Operating points of a robust tuning, each a list of FMU parameter values set on top of
    /// the configuration (empty: the configuration alone); the worst case is minimised and
    /// every limit held in each.
    pub scenarios: Vec<Vec<(String, f64)>>,
}

/// The band of `qzs tune` by default [rad/s].
pub const DEFAULT_BAND: (f64, f64) = (1.0, 40.0);

/// The relative tolerance of `qzs tune` by default.
pub const DEFAULT_TOLERANCE: f64 = 1e-4;

/// The iteration limit of `qzs tune` by default.
pub const DEFAULT_MAX_ITERATIONS: usize = 100;

/// Spec builders: the defaults of `qzs tune`, changed one setting at a time.
impl TuneSpec {
    /// Tuning `free` as `qzs tune` does by default: each gain over its default bounds, the
    /// peak objective over [`DEFAULT_BAND`] from [`MIN_SAMPLES`] frequencies, no limit, the
    /// harmonic-balance sampler at [`crate::analysis::freq::DEFAULT_HARMONICS`], the default
    /// scan for that many gains, [`DEFAULT_TOLERANCE`], [`DEFAULT_MAX_ITERATIONS`], every
    /// state counted, no scenarios.
    pub fn new(free: Vec<Gain>) -> TuneSpec {
        let scan = DEFAULT_SCAN[(free.len().max(1) - 1).min(1)];
        TuneSpec {
            free,
            bounds: [Gain::Alpha.default_bounds(), Gain::Delta.default_bounds()],
            band: DEFAULT_BAND,
            samples: MIN_SAMPLES,
            objective: Objective::Peak,
            limits: vec![],
            sampler: Sampler::Hb,
            harmonics: crate::analysis::freq::DEFAULT_HARMONICS,
            tolerance: DEFAULT_TOLERANCE,
            max_iterations: DEFAULT_MAX_ITERATIONS,
            scan,
            within_validity: false,
            scenarios: vec![],
        }
    }

    /// With the limit `limit` at `value` too.
    pub fn with_limit(mut self, limit: Limit, value: f64) -> TuneSpec {
        self.limits.push((limit, value));
        self
    }
}

impl TuneSpec {
    /// The ISO 8608 road of the RMS objective over the band (`None`: the peak objective).
    pub fn iso_road(&self) -> Option<road::IsoRoad> {
        match self.objective {
            Objective::Peak => None,
            Objective::Rms { class, speed, .. } => Some(road::IsoRoad {
                class,
                speed,
                band: self.band,
            }),
        }
    }

    /// The road of the RMS objective in scenario configuration `cfg`: a scenario that sets
    /// `road.iso.class` or `road.iso.speed` drives over its own class or at its own speed.
    pub fn iso_road_in(&self, cfg: &Config) -> Option<road::IsoRoad> {
        use qzs_model::variables::Var;
        let mut r = self.iso_road()?;
        let set = |v: Var| cfg.set.iter().any(|n| n == v.name());
        if set(Var::IsoClass) {
            r.class = cfg.values.i(Var::IsoClass);
        }
        if set(Var::IsoSpeed) {
            r.speed = cfg.values.r(Var::IsoSpeed);
        }
        Some(r)
    }

    /// The RMS objective's road options against the configuration and the scenarios: the
    /// road is set by `--road-class`, `--speed` and `--band`, and a scenario may vary only
    /// its class and speed.
    fn validate_road(&self, cfg: &Config) -> Result<()> {
        use qzs_model::variables::Var;
        let road_vars = road::SET_BY_OPTIONS;
        if let Some(n) = road::set_by_options(cfg) {
            refuse!("--objective rms: {n} is set by --road-class, --speed and --band (the road over the tuner's band); set those instead");
        }
        let varied = |n: &str| n == Var::IsoClass.name() || n == Var::IsoSpeed.name();
        for sc in &self.scenarios {
            for (n, _) in sc {
                if road_vars.iter().any(|v| v.name() == n) && !varied(n) {
                    refuse!("--objective rms: a scenario may vary road.iso.class and road.iso.speed, not {n} (the road covers the tuner's band)");
                }
                if varied(n) && matches!(self.sampler, Sampler::Linear) {
                    refuse!("--objective rms with --samples linear: the linear design weighs the --road-class and --speed road; a scenario cannot vary {n} (use --samples hb)");
                }
            }
        }
        Ok(())
    }
}

/// Most scenarios of a robust tuning.
pub const MAX_SCENARIOS: usize = 27;

/// The configuration of each scenario of `spec` (just `cfg` without scenarios); errors name
/// the scenario and the parameter.
pub fn scenario_configs(spec: &TuneSpec, cfg: &Config) -> Result<Vec<Config>> {
    if spec.scenarios.is_empty() {
        return Ok(vec![cfg.clone()]);
    }
    spec.scenarios
        .iter()
        .enumerate()
        .map(|(k, values)| {
            let mut c = cfg.clone();
            for (name, v) in values {
                if Gain::parse(name).is_some() {
                    refuse!(
                        "scenario {}: {name} is a tuned gain, not an operating point",
                        k + 1
                    );
                }
                c.set_value(name, *v)
                    .doing(|| format!("scenario {}", k + 1))?;
            }
            Ok(c)
        })
        .collect()
}

/// A scenario's parameter values as `name = value, …`.
pub fn scenario_label(values: &[(String, f64)]) -> String {
    values
        .iter()
        .map(|(n, v)| format!("{n} = {v}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Default points per gain of the global scan: one gain, two gains.
pub const DEFAULT_SCAN: [usize; 2] = [11, 7];

/// Smallest number of sample frequencies.
pub const MIN_SAMPLES: usize = 200;
/// Largest number of sample frequencies.
pub const MAX_SAMPLES: usize = 5000;

impl TuneSpec {
    /// Checks the spec against the configuration; errors name the option.
    pub fn validate(&self, cfg: &Config) -> Result<()> {
        if self.free.is_empty() {
            refuse!("--gains: name at least one gain (alpha, delta)");
        }
        for g in Gain::ALL {
            let (lo, hi) = self.bounds[g.index()];
            if !(lo.is_finite() && hi.is_finite() && lo < hi && lo.abs().max(hi.abs()) <= 1e9) {
                refuse!(
                    "--bounds {}: need lo < hi with |lo|, |hi| ≤ 1e9, got {lo}:{hi}",
                    g.name()
                );
            }
            let start = start_gains(cfg)[g.index()];
            if self.free.contains(&g) && !(lo..=hi).contains(&start) {
                refuse!("--bounds {}: the start value {start} {} (the configured {}) lies outside {lo}:{hi}", g.name(), g.unit(), g.fmu_name());
            }
        }
        let (a, b) = self.band;
        if !(a > 0.0 && b > a && b.is_finite()) {
            refuse!("--band: need 0 < ω_min < ω_max, got {a}:{b} rad/s");
        }
        if !(MIN_SAMPLES..=MAX_SAMPLES).contains(&self.samples) {
            refuse!(
                "--points (sample frequencies) must be in [{MIN_SAMPLES}, {MAX_SAMPLES}], got {}",
                self.samples
            );
        }
        for (l, v) in &self.limits {
            if !(v.is_finite() && *v > 0.0) {
                refuse!(
                    "--{}: must be a finite number > 0 {}, got {v}",
                    l.name().replace('_', "-"),
                    l.unit()
                );
            }
        }
        if let Objective::Rms { class, speed, .. } = self.objective {
            if !(1..=8).contains(&class) {
                refuse!("--road-class must be in [1, 8], got {class}");
            }
            if !(speed > 0.0 && speed <= 200.0) {
                refuse!("--speed must be in (0, 200] m/s, got {speed}");
            }
            if let Sampler::Fmu(f) = &self.sampler {
                if f.names != samples::FmuNames::default() {
                    refuse!("--objective rms runs the ISO 8608 road of this project's FMU (road.source = 4); an FMU driven by other variable names has no such road: use --objective peak");
                }
            }
            self.validate_road(cfg)?;
            for c in scenario_configs(self, cfg)? {
                self.iso_road_in(&c)
                    .expect("rms")
                    .config(&c)
                    .doing(|| "--objective rms".into())?;
            }
        }
        if let Sampler::Fmu(f) = &self.sampler {
            if !(f.settle >= 1.0 && f.settle <= 3600.0) {
                refuse!("--settle: must be in [1, 3600] s (the runs must settle before they are measured), got {}", f.settle);
            }
        }
        cfg.system()?;
        crate::analysis::freq::check_harmonics(self.harmonics)?;
        self.validate_search(cfg)
    }

    /// The search's own settings: scan, scenarios, tolerance and iterations.
    fn validate_search(&self, cfg: &Config) -> Result<()> {
        if self.scan != 0 && !(3..=41).contains(&self.scan) {
            refuse!(
                "--scan: points per gain must be 0 (no scan) or in [3, 41], got {}",
                self.scan
            );
        }
        if self.scenarios.len() > MAX_SCENARIOS {
            refuse!("--vary/--scenarios: {} scenarios; at most {MAX_SCENARIOS} (each costs a full evaluation at every gain point)", self.scenarios.len());
        }
        for c in scenario_configs(self, cfg)? {
            c.system().doing(|| "in a scenario".into())?;
        }
        if self.scan.pow(self.free.len() as u32) > 400 {
            refuse!(
                "--scan: {} points per gain over {} gains is {} verified evaluations; at most 400",
                self.scan,
                self.free.len(),
                self.scan.pow(self.free.len() as u32)
            );
        }
        if !(self.tolerance > 0.0 && self.tolerance < 0.1) {
            refuse!("--tolerance: must be in (0, 0.1), got {}", self.tolerance);
        }
        if !(1..=200).contains(&self.max_iterations) {
            refuse!(
                "--max-iterations: must be in [1, 200], got {}",
                self.max_iterations
            );
        }
        Ok(())
    }
}

/// The configured gains `[α, δ]`.
pub fn start_gains(cfg: &Config) -> Gains {
    use qzs_model::variables::Var;
    [cfg.values.r(Var::Alpha), cfg.values.r(Var::Delta)]
}

/// The sample frequencies: a log grid over the band with `n − n/4` points, plus `n/4` points
/// refined around `peak` (±15 %) when given.
pub fn sample_grid(band: (f64, f64), n: usize, peak: Option<f64>) -> Vec<f64> {
    sample_grid_around(band, n, peak.as_slice())
}

/// The log grid of [`sample_grid`] refined around each of `peaks` (±15 %, `n/4` points each).
pub fn sample_grid_around(band: (f64, f64), n: usize, peaks: &[f64]) -> Vec<f64> {
    let (a, b) = band;
    let refine = if peaks.is_empty() { 0 } else { n / 4 };
    let m = n - refine;
    let mut w: Vec<f64> = (0..m)
        .map(|i| a * (b / a).powf(i as f64 / (m - 1) as f64))
        .collect();
    for &p in peaks {
        let (lo, hi) = ((0.85 * p).max(a), (1.15 * p).min(b));
        w.extend((0..refine).map(|i| lo + (hi - lo) * (i as f64 + 0.5) / refine as f64));
    }
    w.sort_by(f64::total_cmp);
    w.dedup_by(|x, y| (*x - *y).abs() <= 1e-12 * y.abs());
    w
}

/// The frequencies of the (up to three) highest local maxima of the body response on
/// `samples` (sorted by frequency) at gains `g`.
pub fn local_peaks(samples: &[LoopSample], g: &Gains) -> Vec<f64> {
    let v: Vec<f64> = samples
        .iter()
        .map(|s| s.closed(Perf::Body, g).norm())
        .collect();
    let mut peaks: Vec<(f64, f64)> = (0..v.len())
        .filter(|&i| (i == 0 || v[i] >= v[i - 1]) && (i + 1 == v.len() || v[i] >= v[i + 1]))
        .map(|i| (v[i], samples[i].omega))
        .collect();
    peaks.sort_by(|a, b| b.0.total_cmp(&a.0));
    peaks.into_iter().take(3).map(|p| p.1).collect()
}

/// The closed loop linearised at rest with gains `g`: `Ok(largest real part)` of its
/// eigenvalues (the QZS sensor's structural zero at β = 0 left out), or an error naming the
/// unstable one.
pub fn linear_stability(cfg: &Config, g: &Gains) -> Result<f64> {
    let mut sys = cfg.system()?;
    sys.params.feedback = qzs_model::sensor::Feedback {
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
        refuse!("the closed loop linearised at rest is unstable at α = {} N/m, δ = {} N·s/m (an eigenvalue with real part {worst:.4e} 1/s)", crate::format::short(g[0]), crate::format::short(g[1]));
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

/// Relative slack within which a verified limit counts as met (the samplers' accuracy).
pub const LIMIT_SLACK: f64 = 1e-4;

/// One step of the local (trust-region) phase.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Iteration {
    /// Step number over the whole tuning (0: the start gains).
    pub iteration: usize,
    /// Which local search (0: from the best scanned point, then the next starts, then the
    /// restarts from better probes).
    pub search: usize,
    /// Which model proposed the step.
    pub kind: StepKind,
    /// Gains tried.
    pub gains: Gains,
    /// Verified objective there.
    pub objective: f64,
    /// What the convex model predicted there (on the iterate's samples).
    pub predicted: f64,
    /// Actual over predicted decrease of the merit (the trust-region ratio).
    pub ratio: f64,
    /// Trust-region radius of the step, relative to each gain's interval.
    pub trust_radius: f64,
    /// Whether the step was accepted.
    pub accepted: bool,
}

/// The model behind a step.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum StepKind {
    /// The convex (SOCP) step on the open loop identified at the iterate's states.
    Convex,
    /// The linear program on the slopes of the optimality probes.
    ProbeModel,
}

/// How a tuning ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum StopReason {
    /// The verified objective stopped improving and no optimality probe is better.
    Converged,
    /// The iteration limit, before convergence: the best verified point is reported.
    IterationLimit,
}

/// Which test ended the last local search.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum StopTest {
    /// An accepted step inside the trust region changed the gains and the objective by less
    /// than the tolerance.
    SmallStep,
    /// The convex model certified no decrease at the full trust radius.
    NoDecreaseAtFullRadius,
    /// Every step was rejected until the trust region shrank below 1e-4 of the intervals.
    TrustRegionCollapsed,
    /// A model step was rejected with the verified objective moving against the prediction:
    /// the descent on the verified objective took over from there.
    ModelUnreliable,
    /// The iteration limit.
    IterationLimit,
}

impl StopTest {
    /// In words.
    pub fn describe(self) -> &'static str {
        match self {
            StopTest::SmallStep => "an accepted step inside the trust region changed the gains and the verified objective by less than the tolerance",
            StopTest::NoDecreaseAtFullRadius => "the convex model certifies no decrease at the full trust radius",
            StopTest::TrustRegionCollapsed => "every step was rejected until the trust region shrank to 1e-4 of the intervals",
            StopTest::ModelUnreliable => "the convex model's step went against the verified objective; the line searches on the verified objective then found no better probe",
            StopTest::IterationLimit => "the iteration limit",
        }
    }
}

/// A point of the global scan.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ScanPoint {
    /// Gains.
    pub gains: Gains,
    /// Verified objective (infinite where the loop is not acceptable).
    pub objective: f64,
    /// Whether every limit holds there.
    pub feasible: bool,
    /// Not all of the motion was measured (a limit broke first): objective and limits are
    /// lower bounds.
    pub windows_skipped: bool,
    /// What was measured before the limit broke (`periodic_states`, `branch_states`: the
    /// continued branches before the sweeps, `first_windows`), null where everything was.
    pub cut: Option<evaluate::Shortcut>,
}

/// An optimality probe: the result with one gain moved.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Probe {
    /// Gains probed.
    pub gains: Gains,
    /// The move, relative to the gain (`0.01`, `-0.1`, …) or absolute for a gain near 0.
    pub step: String,
    /// The gain moved.
    pub gain: Gain,
    /// A near probe: ±1 % of the gain (±0.1 % of its interval near 0), whose slopes the
    /// probes' model step uses and which decides `converged`; else a far one (±10 %, ±1 %).
    pub near: bool,
    /// Verified objective there.
    pub objective: f64,
    /// Each limit's verified value there, in the spec's order.
    pub limits: Vec<f64>,
    /// Whether every limit holds there.
    pub feasible: bool,
    /// Whether it is feasible and better than the result.
    pub better: bool,
    /// The periodic states alone break a limit, so the motion without a periodic state was
    /// not measured: objective and limits are lower bounds.
    pub windows_skipped: bool,
}

/// The result before the final verification.
#[derive(Clone, Debug)]
pub struct Tuned {
    /// At the start gains.
    pub start: Arc<Evaluation>,
    /// At the tuned gains.
    pub best: Arc<Evaluation>,
    /// The global scan.
    pub scan: Vec<ScanPoint>,
    /// The local searches' steps.
    pub iterations: Vec<Iteration>,
    /// The optimality probes around the result.
    pub optimality: Vec<Probe>,
    /// Distinct gain points evaluated (each a full verified response over the band).
    pub evaluations: usize,
    /// Steady-state responses computed (frequencies × states).
    pub responses: usize,
    /// Why it stopped.
    pub stop: StopReason,
    /// Which test ended the last local search.
    pub stop_test: StopTest,
    /// What the user must know about the search (better probes, a wrong local model).
    pub warnings: Vec<String>,
}

impl Tuned {
    /// The tuned gains.
    pub fn gains(&self) -> Gains {
        self.best.gains
    }
}
