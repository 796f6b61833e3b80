//! The objective the user sees, at one set of gains: what the tuner minimises, scans, probes
//! and reports, measured on the same states the verification reports.
//!
//! - **Harmonic balance, peak objective** (the default): continuation over the band with
//!   Floquet stability, the up- and down-sweeps and branch switching (the `qzs freq` curve at
//!   the tuner's H, without its convergence check). At each frequency every *stable* periodic
//!   state on every branch counts, offset states included; where a sweep finds no periodic
//!   motion (quasi-periodic windows), time simulations through the window measure it (half
//!   the peak-to-peak over 100 periods after 400), and those count too. The objective is the largest |X2|/z0 of all that,
//!   every limit the largest value of its quantity. The local model for the convex step is the
//!   open loop identified at each stable branch point (a solve with a small added actuator
//!   force), so that the model at the current gains *is* that objective.
//! - **RMS objective** (harmonic-balance and FMU samplers): measured by a road run of the
//!   nonlinear loop over the ISO 8608 road ([`super::road`]), objective and limits alike; the
//!   convex model is the sampler's loop at the road's equivalent harmonic amplitude,
//!   calibrated to the run at each iterate ([`Calibration`]).
//! - **Linear** sampler, and the **FMU** sampler's peak objective: the loop sampled on a log
//!   grid refined around the highest local maxima of the response (the linearisation at rest,
//!   runs from rest for the FMU), the objective and limits from those samples.
//!
//! Every evaluation is cached by its gains, so a probe or a restart never pays twice. What
//! breaks a limit is measured only as far as that takes ([`Evaluation::cut`]): the search
//! skips the windows of a point whose periodic states break one, and the global scan also the
//! sweeps where the continued branches' stable states do, and the remaining windows once the
//! first ones do.

use super::error::{Result, While};
use super::road::{self, RoadRun};
use super::samples::{self, LoopSample, Perf, Response, Sampler};
use super::{step, Gains, Limit, Objective, TuneSpec};
use crate::analysis::freq::{complete_curve, compute_curve_from, periodic_curve, Curve, FreqSpec};
use crate::config::Config;
use crate::plants::{Param, PlantSystem};
use crate::progress::Progress;
use qzs_hb::continuation::Family;
use qzs_hb::{HarmonicBalance, Oscillator};
use qzs_model::sensor::Feedback;
use qzs_model::variables::Var;
use rayon::prelude::*;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, OnceLock};

/// Motion without a periodic state, measured by time simulation inside a sweep's window.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct NonPeriodic {
    /// Frequency [rad/s].
    pub omega: f64,
    /// Half the peak-to-peak body displacement over the road amplitude [-].
    pub body: f64,
    /// Half the peak-to-peak actuator force [N].
    pub force: f64,
    /// Half the peak-to-peak suspension travel [m].
    pub travel: f64,
    /// Where the simulation started: dof positions and velocities at t = 0.
    #[serde(skip)]
    pub start: (Vec<f64>, Vec<f64>),
}

impl NonPeriodic {
    /// Its value of limit `l` (the tyre load is not measured in a window: 0).
    pub fn limit_value(&self, l: Limit) -> f64 {
        match l {
            Limit::MaxForce => self.force,
            Limit::MaxTravel => self.travel,
            Limit::MaxTyreLoad => 0.0,
        }
    }
}

/// How much of a gain point's motion without a periodic state an evaluation measures.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum WindowPolicy {
    /// Every window (for reporting a point).
    All,
    /// None where the periodic states alone break a limit, else every window (the search).
    UnlessPeriodicBreaks,
    /// The global scan, where an infeasible point only has to be known as infeasible: no
    /// sweep where the continued branches' stable states already break a limit, and once
    /// the windows measured so far break one, no more windows. Windows are measured in
    /// batches of [`WINDOW_BATCH`] runs in a fixed order, so the measured set does not depend
    /// on the thread count.
    UntilOneBreaks,
}

/// What an evaluation measured before a limit broke and it stopped (see [`Evaluation::cut`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Shortcut {
    /// The stable periodic states: the windows without one were not measured.
    PeriodicStates,
    /// Global scan only: the stable states of the continued branches, before the sweeps
    /// (so neither the states that branch switching adds nor the windows were measured).
    BranchStates,
    /// Global scan only: every periodic state and the windows measured first.
    FirstWindows,
}

impl Shortcut {
    /// Whether only the global scan may use an evaluation cut this way (the search
    /// measures the point again when it needs it: the cut changes more than lower bounds on
    /// the motion without a periodic state).
    pub fn scan_only(self) -> bool {
        !matches!(self, Shortcut::PeriodicStates)
    }
}

/// Which H a curve-based evaluation uses.
#[derive(Clone, Copy, Debug)]
enum Harmonics<'c> {
    /// The tuner's H, without the convergence check (the search).
    Search,
    /// H raised until the convergence check passes (the verification), starting from the
    /// search's curve at the tuner's H where it is known.
    Checked(Option<&'c Curve>),
}

/// The closed loop at one set of gains, as the user sees it.
#[derive(Clone, Debug)]
pub struct Evaluation {
    /// The gains `[α, δ]`.
    pub gains: Gains,
    /// Whether the loop is acceptable at all: stable at rest with a stable periodic state.
    pub stable: bool,
    /// The objective (peak: largest |X2|/z0; RMS: in the output's unit).
    pub objective: f64,
    /// Where the body response peaks [rad/s].
    pub peak_omega: f64,
    /// Largest actuator force amplitude [N].
    pub max_force: f64,
    /// Largest suspension travel amplitude [m].
    pub max_travel: f64,
    /// Largest dynamic tyre load over the static wheel load [-] (periodic states only).
    pub max_tyre_load: f64,
    /// The closed loop at each state that counts (the objective and the limits).
    pub responses: Vec<Response>,
    /// The local model: the open loop identified at each state that counts (see
    /// [`Evaluation::samples`]).
    model: Model,
    /// Measured windows without a periodic state.
    pub non_periodic: Vec<NonPeriodic>,
    /// The harmonic-balance curve behind it (peak objective, harmonic-balance sampler).
    pub curve: Option<Arc<Curve>>,
    /// Why the loop is not acceptable, when it is not.
    pub reason: Option<String>,
    /// With several scenarios (robust tuning): each scenario's own evaluation, in the spec's
    /// order; this one is then their worst case.
    pub scenarios: Vec<Arc<Evaluation>>,
    /// RMS objective: the road run that measured the objective and the limits.
    pub road: Option<RoadRun>,
    /// RMS objective: measured over modelled value at these gains, of the objective and of
    /// each limit (the convex model's samples are taken at the road's equivalent level).
    pub calibration: Option<Calibration>,
    /// Not all of the motion was measured, because what was measured first already breaks a
    /// limit: the point is infeasible whatever the rest adds (it can only raise the objective
    /// and the limits, which are then lower bounds). `None`: everything measured.
    pub cut: Option<Shortcut>,
}

/// Measured over modelled values at one gain point: the factors that make the convex model
/// agree with the measurement there.
#[derive(Clone, Debug, PartialEq)]
pub struct Calibration {
    /// Of the objective.
    pub objective: f64,
    /// Of each limit, in the spec's order.
    pub limits: Vec<f64>,
}

impl Evaluation {
    /// The value of limit `l` here.
    pub fn limit_value(&self, l: Limit) -> f64 {
        match l {
            Limit::MaxForce => self.max_force,
            Limit::MaxTravel => self.max_travel,
            Limit::MaxTyreLoad => self.max_tyre_load,
        }
    }

    /// The largest ratio of a limit's value to the limit (≤ 1: every limit holds) and the
    /// binding limit.
    pub fn limit_ratio(&self, spec: &TuneSpec) -> (f64, Option<Limit>) {
        spec.limits
            .iter()
            .map(|&(l, v)| (self.limit_value(l) / v, Some(l)))
            .fold((0.0, None), |a, b| if b.0 > a.0 { b } else { a })
    }

    /// Merit: the limits' violation first (their largest ratio when above 1 + slack, else 0),
    /// then the objective; an unacceptable loop is infinitely bad.
    pub fn merit(&self, spec: &TuneSpec) -> (f64, f64) {
        if !self.stable || !self.objective.is_finite() {
            return (f64::INFINITY, f64::INFINITY);
        }
        let (ratio, _) = self.limit_ratio(spec);
        let violation = if ratio > 1.0 + super::LIMIT_SLACK {
            ratio
        } else {
            0.0
        };
        (violation, self.objective)
    }

    /// The problem the convex model steps on from here: `spec` with each limit divided by
    /// its calibration factor (RMS objective), so that the model meets the measured limits
    /// at these gains.
    pub fn model_spec(&self, spec: &TuneSpec) -> TuneSpec {
        let mut s = spec.clone();
        if let Some(c) = &self.calibration {
            for ((_, v), k) in s.limits.iter_mut().zip(&c.limits) {
                *v /= *k;
            }
        }
        s
    }

    /// The convex model's objective at `g` on these samples, calibrated (RMS objective).
    pub fn model_objective(&self, spec: &TuneSpec, g: &Gains) -> f64 {
        let k = self.calibration.as_ref().map_or(1.0, |c| c.objective);
        k * super::objective_value(spec, self.samples(), g)
    }

    /// The convex model's samples: the open loop identified at each state that counts
    /// (identified here on first use where the evaluation is curve-based: most points are
    /// never stepped from).
    pub fn samples(&self) -> &[LoopSample] {
        self.model.samples()
    }

    /// Whether every limit holds (within the slack) on an acceptable loop.
    pub fn feasible(&self, spec: &TuneSpec) -> bool {
        self.merit(spec).0 == 0.0
    }

    fn unacceptable(g: &Gains, reason: String) -> Evaluation {
        Evaluation {
            gains: *g,
            stable: false,
            objective: f64::INFINITY,
            peak_omega: f64::NAN,
            max_force: f64::INFINITY,
            max_travel: f64::INFINITY,
            max_tyre_load: f64::INFINITY,
            responses: vec![],
            model: Model::default(),
            non_periodic: vec![],
            curve: None,
            reason: Some(reason),
            scenarios: vec![],
            road: None,
            calibration: None,
            cut: None,
        }
    }

    /// The worst case of several scenarios' evaluations at the same gains: every objective
    /// and limit at its largest, acceptable only if each is, the samples of all.
    fn worst_case(g: &Gains, parts: Vec<Evaluation>, rms: bool) -> Evaluation {
        let top = |f: fn(&Evaluation) -> f64| parts.iter().map(f).fold(0.0, f64::max);
        let worst = parts
            .iter()
            .max_by(|a, b| a.objective.total_cmp(&b.objective))
            .expect("at least one scenario");
        Evaluation {
            gains: *g,
            stable: parts.iter().all(|p| p.stable),
            objective: worst.objective,
            peak_omega: worst.peak_omega,
            max_force: top(|p| p.max_force),
            max_travel: top(|p| p.max_travel),
            max_tyre_load: top(|p| p.max_tyre_load),
            // The RMS model is a sum over one scenario's band: the worst scenario's model.
            responses: if rms {
                worst.responses.clone()
            } else {
                parts.iter().flat_map(|p| p.responses.clone()).collect()
            },
            model: if rms {
                worst.model.clone()
            } else {
                Model::of_scenarios(parts.iter().map(|p| p.model.clone()).collect())
            },
            road: worst.road,
            calibration: worst.calibration.clone(),
            non_periodic: parts
                .iter()
                .flat_map(|p| p.non_periodic.iter().cloned())
                .collect(),
            curve: None,
            reason: parts.iter().find_map(|p| p.reason.clone()),
            cut: parts.iter().find_map(|p| p.cut),
            scenarios: parts.into_iter().map(Arc::new).collect(),
        }
    }
}

/// `a` better than `b` by merit (lexicographic: violation, then objective).
pub fn better(a: (f64, f64), b: (f64, f64)) -> bool {
    a.0 < b.0 || (a.0 == b.0 && a.1 < b.1)
}

/// Evaluates gains for one tuning problem, caching every result.
pub struct Evaluator<'a> {
    spec: &'a TuneSpec,
    /// One configuration per scenario (the base one alone without scenarios).
    cfgs: Vec<Config>,
    progress: Progress,
    cache: Mutex<Vec<Arc<Evaluation>>>,
    responses: AtomicUsize,
    warm: Vec<samples::Warm>,
    /// Above these limits a point's windows are not measured (see
    /// [`Evaluation::cut`]): the spec's own, or the loosest of a front's.
    skip_above: Vec<(Limit, f64)>,
}

impl<'a> Evaluator<'a> {
    /// An evaluator for `spec` on `cfg` (with each of the spec's scenarios applied to it).
    pub fn new(spec: &'a TuneSpec, cfg: &Config, progress: Progress) -> Result<Evaluator<'a>> {
        let cfgs = super::scenario_configs(spec, cfg)?;
        Ok(Evaluator {
            spec,
            warm: cfgs.iter().map(|_| samples::Warm::default()).collect(),
            cfgs,
            progress,
            cache: Mutex::new(vec![]),
            responses: AtomicUsize::new(0),
            skip_above: spec.limits.clone(),
        })
    }

    /// This evaluator serving specs whose limits are all at most `limits` (a trade-off
    /// front): windows are skipped only where the periodic states break one of these.
    pub fn skipping_above(mut self, limits: Vec<(Limit, f64)>) -> Self {
        self.skip_above = limits;
        self
    }

    /// Whether the periodic states of `e` alone break a limit of [`Self::skipping_above`].
    fn beyond_skip_limits(&self, e: &Evaluation) -> bool {
        self.breaks_skip_limit(|l| e.limit_value(l))
    }

    /// Whether the values `value(limit)` break a limit of [`Self::skipping_above`].
    fn breaks_skip_limit(&self, value: impl Fn(Limit) -> f64) -> bool {
        self.skip_above
            .iter()
            .any(|&(l, v)| value(l) > v * (1.0 + super::LIMIT_SLACK))
    }

    /// The scenarios' configurations.
    pub fn configs(&self) -> &[Config] {
        &self.cfgs
    }

    /// Distinct gain points evaluated so far.
    pub fn points(&self) -> usize {
        self.cache.lock().unwrap_or_else(|e| e.into_inner()).len()
    }

    /// Steady-state responses computed so far (one per frequency and state).
    pub fn responses(&self) -> usize {
        self.responses.load(Ordering::Relaxed)
    }

    /// The loop at gains `g` (cached; a point the global scan cut short is measured again).
    /// The harmonic-balance sampler starts from the last such evaluation's solutions.
    pub fn evaluate(&self, g: &Gains) -> Result<Arc<Evaluation>> {
        self.evaluate_from(g, Start::Warm)
    }

    /// [`Self::evaluate`] with the sampler's start `start`.
    fn evaluate_from(&self, g: &Gains, start: Start) -> Result<Arc<Evaluation>> {
        match self.cached(g) {
            Some(e) if !e.cut.is_some_and(Shortcut::scan_only) => Ok(e),
            _ => self.evaluate_with(g, WindowPolicy::UnlessPeriodicBreaks, start),
        }
    }

    /// A point of the global scan (cached like [`Self::evaluate`]): an infeasible point is
    /// measured only until a limit breaks (see [`WindowPolicy::UntilOneBreaks`]).
    pub fn evaluate_scanned(&self, g: &Gains) -> Result<Arc<Evaluation>> {
        match self.cached(g) {
            Some(e) => Ok(e),
            None => self.evaluate_with(g, WindowPolicy::UntilOneBreaks, Start::Frozen),
        }
    }

    fn evaluate_with(
        &self,
        g: &Gains,
        windows: WindowPolicy,
        start: Start,
    ) -> Result<Arc<Evaluation>> {
        let started = std::time::Instant::now();
        let e = Arc::new(self.compute(g, windows, start)?);
        if std::env::var_os("QZS_DEBUG_TUNE").is_some() {
            eprintln!(
                "evaluate α = {:.3}, δ = {:.3}: objective {:.6}, force {:.1}, {} windows, {:.2} s",
                g[0],
                g[1],
                e.objective,
                e.max_force,
                e.non_periodic.len(),
                started.elapsed().as_secs_f64()
            );
        }
        let mut cache = self.cache.lock().unwrap_or_else(|e| e.into_inner());
        // A point measured again replaces the scan's cut-short evaluation.
        cache.retain(|c| c.gains != *g);
        cache.push(e.clone());
        Ok(e)
    }

    /// Several points in parallel, in order (each from the same start, so that no result
    /// depends on which of them finished first).
    pub fn evaluate_all(&self, gs: &[Gains]) -> Result<Vec<Arc<Evaluation>>> {
        gs.par_iter()
            .map(|g| self.evaluate_from(g, Start::Frozen))
            .collect()
    }

    fn cached(&self, g: &Gains) -> Option<Arc<Evaluation>> {
        let c = self.cache.lock().unwrap_or_else(|e| e.into_inner());
        c.iter().find(|e| e.gains == *g).cloned()
    }

    /// The evaluation at `g` with every window measured, also where [`Self::evaluate`]
    /// skipped them (for reporting a point that breaks a limit).
    pub fn complete(&self, g: &Gains) -> Result<Arc<Evaluation>> {
        let e = self.evaluate(g)?;
        if e.cut.is_none() {
            return Ok(e);
        }
        Ok(Arc::new(self.compute(g, WindowPolicy::All, Start::Warm)?))
    }

    fn compute(&self, g: &Gains, windows: WindowPolicy, start: Start) -> Result<Evaluation> {
        self.each_scenario(g, |_, cfg, last| {
            let frozen;
            let warm = match start {
                Start::Warm => last,
                Start::Frozen => {
                    frozen = last.snapshot();
                    &frozen
                }
            };
            // This project's model is checked at rest (a foreign FMU cannot be).
            let ours = match &self.spec.sampler {
                Sampler::Fmu(f) => f.names == samples::FmuNames::default(),
                _ => true,
            };
            if ours {
                if let Err(e) = super::linear_stability(cfg, g) {
                    return Ok(Evaluation::unacceptable(g, e.to_string()));
                }
            }
            match (&self.spec.sampler, self.spec.objective) {
                (Sampler::Hb, Objective::Peak) => self.on_curve(cfg, g, Harmonics::Search, windows),
                (Sampler::Linear, _) | (_, Objective::Peak) => self.on_grid(cfg, warm, g),
                (_, Objective::Rms { output, .. }) => self.on_road(cfg, warm, g, output),
            }
        })
    }

    /// `f` for every scenario (in parallel), combined into their worst case.
    fn each_scenario(
        &self,
        g: &Gains,
        f: impl Fn(usize, &Config, &samples::Warm) -> Result<Evaluation> + Sync,
    ) -> Result<Evaluation> {
        let mut parts: Vec<Evaluation> = self
            .cfgs
            .par_iter()
            .zip(&self.warm)
            .enumerate()
            .map(|(k, (c, w))| f(k, c, w))
            .collect::<Result<_>>()?;
        if parts.len() == 1 {
            return Ok(parts.remove(0));
        }
        let rms = matches!(self.spec.objective, Objective::Rms { .. });
        Ok(Evaluation::worst_case(g, parts, rms))
    }

    /// The verification's evaluation at `g` (not cached): the curve-based one (whatever the
    /// sampler) with H raised until the convergence check passes, in every scenario; for the
    /// RMS objective the road run of the nonlinear model (whatever the sampler). `searched`,
    /// the search's own evaluation at `g` if there is one: its curves at the tuner's H are
    /// checked rather than computed again.
    pub fn verify(&self, g: &Gains, searched: Option<&Evaluation>) -> Result<Evaluation> {
        let searched =
            searched.filter(|e| e.gains == *g && !e.cut.is_some_and(Shortcut::scan_only));
        let known = |k: usize| -> Option<&Curve> {
            let e = searched?;
            let part = if e.scenarios.is_empty() {
                e
            } else {
                e.scenarios.get(k)?
            };
            part.curve.as_deref()
        };
        self.each_scenario(g, |k, cfg, warm| match self.spec.objective {
            Objective::Peak => {
                self.on_curve(cfg, g, Harmonics::Checked(known(k)), WindowPolicy::All)
            }
            Objective::Rms { output, .. } => self.on_road(cfg, warm, g, output),
        })
    }

    /// The RMS objective measured on the road (see [`super::road`]), with the sampler's
    /// model taken at the road's equivalent harmonic amplitude and calibrated to the run.
    fn on_road(
        &self,
        cfg: &Config,
        warm: &samples::Warm,
        g: &Gains,
        output: Perf,
    ) -> Result<Evaluation> {
        let spec = self.spec;
        let road = spec.iso_road_in(cfg).expect("the RMS objective has a road");
        let run = match road::road_run(&road, cfg, g, output) {
            Ok(run) => run,
            Err(e) => return Ok(Evaluation::unacceptable(g, e.chain())),
        };
        let mut level = cfg.clone();
        level.set_value(Var::RoadZ0.name(), road.equivalent_amplitude(cfg)?)?;
        // The samples are only the convex model: where the sampler fails, the measurement
        // stands without one (the search then moves on the measured objective alone).
        let mut e = match self.on_grid(&level, warm, g) {
            Ok(e) if e.stable => e,
            _ => Evaluation {
                responses: vec![],
                model: Model::default(),
                reason: None,
                stable: true,
                peak_omega: f64::NAN,
                ..Evaluation::unacceptable(g, String::new())
            },
        };
        let model = super::objective_value(spec, e.samples(), g);
        e.calibration = (!e.samples().is_empty()).then(|| Calibration {
            objective: run.rms / model,
            limits: spec
                .limits
                .iter()
                .map(|&(l, _)| run.limit_value(l) / step::limit_value(e.samples(), l, g))
                .collect(),
        });
        (e.objective, e.max_force, e.max_travel, e.max_tyre_load) =
            (run.rms, run.max_force, run.max_travel, run.max_tyre_load);
        e.road = Some(run);
        Ok(e)
    }

    /// The sampler on a log grid refined around the peak (RMS: the plain grid).
    fn on_grid(&self, cfg: &Config, warm: &samples::Warm, g: &Gains) -> Result<Evaluation> {
        let spec = self.spec;
        let take = |w: &[f64]| {
            self.responses.fetch_add(w.len(), Ordering::Relaxed);
            samples::sample(
                &spec.sampler,
                cfg,
                g,
                w,
                spec.harmonics,
                self.progress,
                Some(warm),
            )
        };
        let samples = match spec.objective {
            Objective::Peak => {
                let coarse = take(&super::sample_grid(spec.band, spec.samples / 4, None))?;
                let peaks = super::local_peaks(&coarse, g);
                let fine = take(&super::sample_grid_around(spec.band, spec.samples, &peaks))?;
                if !matches!(spec.sampler, Sampler::Linear) {
                    fine
                } else {
                    // The closed form is cheap: zoom once more (±1 %) on each local maximum,
                    // so that a minimax between two peaks is located to the grid's accuracy.
                    let zoom: Vec<f64> = super::local_peaks(&fine, g)
                        .into_iter()
                        .flat_map(|p| (0..40).map(move |i| p * (0.99 + 0.02 * i as f64 / 39.0)))
                        .filter(|w| *w >= spec.band.0 && *w <= spec.band.1)
                        .collect();
                    let mut all = fine;
                    all.extend(take(&zoom)?);
                    all.sort_by(|a, b| a.omega.total_cmp(&b.omega));
                    all
                }
            }
            Objective::Rms { .. } => take(&super::sample_grid(spec.band, spec.samples, None))?,
        };
        let responses = samples.iter().map(|s| Response::of_sample(s, g)).collect();
        Ok(self.summarise(g, responses, Model::ready(samples), vec![], None))
    }

    /// Objective and limits from `responses` (and measured non-periodic windows) at `g`, with
    /// the local model `model`.
    fn summarise(
        &self,
        g: &Gains,
        responses: Vec<Response>,
        model: Model,
        non_periodic: Vec<NonPeriodic>,
        curve: Option<Arc<Curve>>,
    ) -> Evaluation {
        let spec = self.spec;
        let finite = !responses.is_empty() && responses.iter().all(Response::is_finite);
        let (peak, peak_omega) = samples::peak(&responses);
        let np_max = |l: Limit| {
            non_periodic
                .iter()
                .map(|n| n.limit_value(l))
                .fold(0.0, f64::max)
        };
        let (peak, peak_omega) = match non_periodic.iter().max_by(|a, b| a.body.total_cmp(&b.body))
        {
            Some(n) if n.body > peak => (n.body, n.omega),
            _ => (peak, peak_omega),
        };
        let objective = match spec.objective {
            Objective::Peak => peak,
            _ => super::objective_value(spec, model.samples(), g),
        };
        let lim = |l: Limit| samples::limit_peak(&responses, l);
        Evaluation {
            gains: *g,
            stable: finite,
            objective,
            peak_omega,
            max_force: lim(Limit::MaxForce).max(np_max(Limit::MaxForce)),
            max_travel: lim(Limit::MaxTravel).max(np_max(Limit::MaxTravel)),
            max_tyre_load: lim(Limit::MaxTyreLoad),
            responses,
            model,
            non_periodic,
            curve,
            reason: (!finite).then(|| "no stable periodic state to sample on the band".into()),
            scenarios: vec![],
            road: None,
            calibration: None,
            cut: None,
        }
    }

    /// The curve-based evaluation (see the module documentation), with the windows `windows`
    /// asks for.
    fn on_curve(
        &self,
        cfg: &Config,
        g: &Gains,
        harmonics: Harmonics<'_>,
        windows: WindowPolicy,
    ) -> Result<Evaluation> {
        let spec = self.spec;
        let sys = with_gains(cfg.system()?, g);
        let fs = FreqSpec::over(Param::Omega, spec.band.0, spec.band.1)
            .with_numerics(tuner_numerics(cfg.numerics));
        let fs = match harmonics {
            Harmonics::Checked(_) => fs.automatic_from(spec.harmonics),
            Harmonics::Search => fs.with_harmonics(Some(spec.harmonics)).unchecked(),
        };
        let label = format!("α = {:.1}, δ = {:.1}", g[0], g[1]);
        let context = || {
            format!(
                "harmonic balance at α = {} N/m, δ = {} N·s/m",
                crate::format::short(g[0]),
                crate::format::short(g[1])
            )
        };
        let curve = if windows == WindowPolicy::UntilOneBreaks {
            let first = periodic_curve(label, sys, &fs).doing(context)?;
            if let Some(e) = self.breaks_on_branches(cfg, g, &first) {
                self.count_responses(&first);
                return Ok(e);
            }
            complete_curve(first, &fs)
        } else {
            let known = match harmonics {
                Harmonics::Checked(known) => known.cloned(),
                Harmonics::Search => None,
            };
            compute_curve_from(label, sys, &fs, known).doing(context)?
        };
        self.count_responses(&curve);
        let periodic = self.periodic_evaluation(cfg, g, curve);
        if !periodic.stable {
            return Ok(Evaluation::unacceptable(
                g,
                "no stable periodic state on the band (within the validity limit where asked)"
                    .into(),
            ));
        }
        // The search needs no window of a point its periodic states already rule out.
        if windows != WindowPolicy::All && self.beyond_skip_limits(&periodic) {
            return Ok(Evaluation {
                cut: Some(Shortcut::PeriodicStates),
                ..periodic
            });
        }
        let curve = periodic.curve.clone().expect("a curve-based evaluation");
        // The periodic states break no limit here, so the point breaks one once a window does.
        let breaks = |n: &NonPeriodic| self.breaks_skip_limit(|l| n.limit_value(l));
        let stop: Option<&WindowStop<'_>> =
            (windows == WindowPolicy::UntilOneBreaks).then_some(&breaks);
        let (non_periodic, cut) = measure_windows(&curve, cfg, spec.band, stop);
        Ok(Evaluation {
            cut: cut.then_some(Shortcut::FirstWindows),
            ..self.summarise(
                g,
                periodic.responses,
                periodic.model,
                non_periodic,
                Some(curve),
            )
        })
    }

    /// The evaluation on the stable states of `first` (a curve's first stage, see
    /// [`periodic_curve`]) where they already break a limit: a lower bound of the complete
    /// curve's, cut short as [`Shortcut::BranchStates`].
    fn breaks_on_branches(&self, cfg: &Config, g: &Gains, first: &Curve) -> Option<Evaluation> {
        let points = self.counted_points(first);
        let responses = curve_responses(first, &points, g);
        let e = self.summarise(g, responses, Model::default(), vec![], None);
        if !(e.stable && self.beyond_skip_limits(&e)) {
            return None;
        }
        let model = Model::identified(Arc::new(first.clone()), points, *g, cfg);
        Some(Evaluation {
            cut: Some(Shortcut::BranchStates),
            model,
            ..e
        })
    }

    /// Counts the steady-state responses of `curve` (one per point).
    fn count_responses(&self, curve: &Curve) {
        self.responses
            .fetch_add(curve.branch.points.len(), Ordering::Relaxed);
    }

    /// The points of `curve` whose states count: stable, and within the validity limit
    /// where the spec asks.
    fn counted_points(&self, curve: &Curve) -> Vec<usize> {
        (0..curve.branch.points.len())
            .filter(|&i| curve.branch.points[i].stable() == Some(true))
            .filter(|&i| !self.spec.within_validity || curve.valid.get(i).copied().unwrap_or(true))
            .collect()
    }

    /// The evaluation on the stable states of `curve` alone (no window measured).
    fn periodic_evaluation(&self, cfg: &Config, g: &Gains, curve: Curve) -> Evaluation {
        let points = self.counted_points(&curve);
        let responses = curve_responses(&curve, &points, g);
        let curve = Arc::new(curve);
        let model = Model::identified(curve.clone(), points, *g, cfg);
        self.summarise(g, responses, model, vec![], Some(curve))
    }
}

/// `sys` with the feedback gains `g`.
pub fn with_gains(mut sys: PlantSystem, g: &Gains) -> PlantSystem {
    sys.params.feedback = Feedback {
        alpha: g[0],
        delta: g[1],
    };
    sys
}

/// The closed loop at the states `points` of `curve` (at gains `g`), per unit road.
fn curve_responses(curve: &Curve, points: &[usize], g: &Gains) -> Vec<Response> {
    let scale = samples::Scale::of(&curve.family.base);
    points
        .iter()
        .map(|&i| {
            let state = &curve.branch.points[i].solution;
            samples::road_response(&curve.system(i), state, g, scale)
        })
        .collect()
}

/// An evaluation's local model (see [`Evaluation::samples`]): its samples, and where they
/// come from when they are identified on first use. Clones share the samples.
#[derive(Clone, Debug, Default)]
struct Model {
    samples: Arc<OnceLock<Vec<LoopSample>>>,
    source: Option<Arc<ModelSource>>,
}

/// Where a [`Model`]'s samples come from.
#[derive(Debug)]
enum ModelSource {
    /// Identified at the stable states `points` of `curve` at `gains` (see [`identify`]).
    States {
        curve: Arc<Curve>,
        points: Vec<usize>,
        gains: Gains,
        newton: qzs_hb::NewtonSettings,
    },
    /// Every scenario's samples, in the scenarios' order (robust tuning).
    Scenarios(Vec<Model>),
}

impl Model {
    /// Samples measured already (the grid samplers).
    fn ready(samples: Vec<LoopSample>) -> Model {
        Model {
            samples: Arc::new(OnceLock::from(samples)),
            source: None,
        }
    }

    /// Samples to identify at the states `points` of `curve` at gains `g`.
    fn identified(curve: Arc<Curve>, points: Vec<usize>, g: Gains, cfg: &Config) -> Model {
        let source = ModelSource::States {
            curve,
            points,
            gains: g,
            newton: cfg.numerics.newton,
        };
        Model {
            samples: Arc::default(),
            source: Some(Arc::new(source)),
        }
    }

    /// The samples of every scenario's model.
    fn of_scenarios(parts: Vec<Model>) -> Model {
        Model {
            samples: Arc::default(),
            source: Some(Arc::new(ModelSource::Scenarios(parts))),
        }
    }

    /// The samples, identified now if they are not yet.
    fn samples(&self) -> &[LoopSample] {
        self.samples.get_or_init(|| match self.source.as_deref() {
            None => vec![],
            Some(ModelSource::States {
                curve,
                points,
                gains,
                newton,
            }) => identify(curve, points, gains, *newton),
            Some(ModelSource::Scenarios(parts)) => {
                parts.iter().flat_map(|p| p.samples().to_vec()).collect()
            }
        })
    }
}

/// The open loop at each branch point of `points` (stable states at gains `g`): the road
/// response is the point itself, the force response one solve with the probe force from it
/// (a state Newton cannot follow under the probe, at a fold, is left out).
fn identify(
    curve: &Curve,
    points: &[usize],
    g: &Gains,
    newton: qzs_hb::NewtonSettings,
) -> Vec<LoopSample> {
    let base = &curve.family.base;
    let (f0, scale) = (samples::probe_force(base), samples::Scale::of(base));
    let mut hb = HarmonicBalance::new(curve.branch.harmonics);
    hb.newton = newton;
    points
        .par_iter()
        .filter_map(|&i| {
            let road = &curve.branch.points[i].solution;
            let sys = curve.system(i);
            let probed = PlantSystem {
                actuator: f0,
                ..sys.clone()
            };
            let (c, _) = hb.solve(&probed, &road.coeffs).ok()?;
            let both = qzs_hb::HbSolution {
                coeffs: c,
                ..road.clone()
            };
            let (t_y, t_o) = samples::responses(&sys, road, &probed, &both, f0);
            Some(LoopSample::from_closed(road.omega, g, t_y, t_o, scale))
        })
        .collect()
}

/// Frequencies measured inside each window without a periodic state.
const WINDOW_POINTS: usize = 4;

/// Periods simulated before a window's motion is measured.
pub const WINDOW_SETTLE_PERIODS: usize = 400;

/// Periods over which a window's motion is measured (its extremes over a long stretch: the
/// envelope of a quasi-periodic motion varies slowly).
pub const WINDOW_MEASURE_PERIODS: usize = 100;

/// The numerical settings of the tuner's curves: the user's, with the sweeps' landing
/// simulations cut to [`WINDOW_SETTLE_PERIODS`] periods and retried at 3 % of the band at
/// least. A slowly settling motion that this calls non-periodic is measured by time
/// simulation (see [`measure_windows`]), so it still counts; the cut bounds the cost of a
/// gain point whose motion is not periodic over much of the band. Floquet multipliers are
/// screened at [`crate::settings::TUNER_SCREEN`] unless the configuration sets a margin.
pub fn tuner_numerics(
    mut n: crate::settings::NumericalSettings,
) -> crate::settings::NumericalSettings {
    n.settle.max_periods = n.settle.max_periods.min(WINDOW_SETTLE_PERIODS);
    n.matching.retry_step = n.matching.retry_step.max(0.03);
    if n.stability.screen == 0.0 {
        n.stability.screen = crate::settings::TUNER_SCREEN;
    }
    n
}

/// The windows without a periodic state of one sweep: its gaps, and from where it ends
/// without one to the end of the band it was heading for.
fn windows(s: &qzs_hb::sweep::Sweep, up: bool, band: (f64, f64)) -> Vec<(f64, f64)> {
    use qzs_hb::sweep::SweepEnd;
    let mut out: Vec<(f64, f64)> = s.gaps.iter().map(|g| (g.from, g.to)).collect();
    if let SweepEnd::NotPeriodic { param } | SweepEnd::NotRepresented { param } = s.end {
        out.push((param, if up { band.1 } else { band.0 }));
    }
    out
}

/// Frequencies inside the window `(from, to)`: [`WINDOW_POINTS`], and more for a window
/// wider than a tenth of the band (log-spaced share), never the ends.
fn window_omegas((from, to): (f64, f64), band: (f64, f64)) -> Vec<f64> {
    let share = (to / from).ln().abs() / (band.1 / band.0).ln();
    let n = WINDOW_POINTS.max((16.0 * share).ceil() as usize);
    (1..=n)
        .map(|k| from * (to / from).powf(k as f64 / (n + 1) as f64))
        .collect()
}

/// Each sweep's windows without a periodic state, measured by time simulation at the
/// frequencies of [`window_omegas`], then once more beside the largest body motion, force and
/// travel of each window (see [`refinements`]); each run started from the state the sweep left
/// (nudged off symmetry as the sweep's own simulations are). In frequency order per window.
/// With `stop`, the runs go in batches of [`WINDOW_BATCH`] and end after the batch where
/// `stop` holds for a window (then `true` is returned beside them).
fn measure_windows(
    curve: &Curve,
    cfg: &Config,
    band: (f64, f64),
    stop: Option<&WindowStop<'_>>,
) -> (Vec<NonPeriodic>, bool) {
    // (window, the sweep point its runs start from)
    let mut found: Vec<((f64, f64), usize)> = vec![];
    for (s, up) in [(&curve.up, true), (&curve.down, false)] {
        for window in windows(s, up, band) {
            let near = |i: &usize| (curve.branch.points[*i].solution.param - window.0).abs();
            if let Some(&start) = s.path.iter().min_by(|a, b| near(a).total_cmp(&near(b))) {
                found.push((window, start));
            }
        }
    }
    let jobs: Vec<(f64, usize)> = (0..found.len())
        .flat_map(|k| {
            window_omegas(found[k].0, band)
                .into_iter()
                .map(move |w| (w, k))
        })
        .collect();
    let (mut measured, mut cut) = run_windows(curve, cfg, &found, &jobs, stop);
    if !cut {
        let extra: Vec<(f64, usize)> = (0..found.len())
            .flat_map(|k| {
                let own: Vec<&(usize, NonPeriodic)> =
                    measured.iter().filter(|(j, _)| *j == k).collect();
                refinements(found[k].0, &own.iter().map(|(_, n)| n).collect::<Vec<_>>())
                    .into_iter()
                    .map(move |w| (w, k))
            })
            .collect();
        let (more, stopped) = run_windows(curve, cfg, &found, &extra, stop);
        measured.extend(more);
        cut = stopped;
    }
    measured.sort_by(|a, b| a.0.cmp(&b.0).then(a.1.omega.total_cmp(&b.1.omega)));
    (measured.into_iter().map(|(_, n)| n).collect(), cut)
}

/// Where the harmonic-balance sampler's Newton iterations start.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Start {
    /// From the solutions of the last evaluation made one at a time (and kept for the next).
    Warm,
    /// From those same solutions, without keeping its own: for evaluations made in parallel,
    /// so that none starts from another's (the order in which they finish would then decide
    /// each one's start, and the results would differ at the solver's tolerance from run to
    /// run).
    Frozen,
}

/// Whether a measured window breaks a limit (the measurement then stops).
type WindowStop<'s> = dyn Fn(&NonPeriodic) -> bool + Sync + 's;

/// Window runs per batch where an evaluation stops measuring once a limit breaks: two rounds
/// of a 2-core machine.
const WINDOW_BATCH: usize = 4;

/// The runs of `jobs` (frequency, window index into `found`), in parallel: each measured
/// window sample with its window; with `stop`, in batches until it holds for a window of one,
/// `true` beside them when it did.
fn run_windows(
    curve: &Curve,
    cfg: &Config,
    found: &[((f64, f64), usize)],
    jobs: &[(f64, usize)],
    stop: Option<&WindowStop<'_>>,
) -> (Vec<(usize, NonPeriodic)>, bool) {
    let Some(stop) = stop else {
        return (run_window_jobs(curve, cfg, found, jobs), false);
    };
    let mut measured: Vec<(usize, NonPeriodic)> = vec![];
    for batch in jobs.chunks(WINDOW_BATCH) {
        let runs = run_window_jobs(curve, cfg, found, batch);
        let broke = runs.iter().any(|(_, n)| stop(n));
        measured.extend(runs);
        if broke {
            return (measured, true);
        }
    }
    (measured, false)
}

/// [`run_windows`] without a stop: every job, in parallel.
fn run_window_jobs(
    curve: &Curve,
    cfg: &Config,
    found: &[((f64, f64), usize)],
    jobs: &[(f64, usize)],
) -> Vec<(usize, NonPeriodic)> {
    let z0 = cfg.harmonic_road().z0;
    jobs.par_iter()
        .filter_map(|&(w, k)| {
            let sys = curve.family.system(w);
            let sol = &curve.branch.points[found[k].1].solution;
            let (mut x0, v0) = sol.initial_state(sys.dofs());
            x0[sys.sensor()] += 1e-3 * sol.coeffs.amax().max(1e-6);
            let e = sys.extremes(&x0, &v0, WINDOW_SETTLE_PERIODS, WINDOW_MEASURE_PERIODS)?;
            Some((
                k,
                NonPeriodic {
                    omega: w,
                    body: e.body / z0,
                    force: e.force,
                    travel: e.travel,
                    start: (x0, v0),
                },
            ))
        })
        .collect()
}

/// Where a window's samples are refined: for each of the body motion, the force and the
/// travel, the geometric midpoint between the sample where it is largest and the larger of
/// its neighbours (a window's end counts as a neighbour as large as the sample), where a
/// maximum between two samples lies; distinct, inside the window.
fn refinements(window: (f64, f64), samples: &[&NonPeriodic]) -> Vec<f64> {
    let (lo, hi) = (window.0.min(window.1), window.0.max(window.1));
    let mut sorted: Vec<&NonPeriodic> = samples.to_vec();
    sorted.sort_by(|a, b| a.omega.total_cmp(&b.omega));
    let mut out: Vec<f64> = vec![];
    let measures: [fn(&NonPeriodic) -> f64; 3] = [|n| n.body, |n| n.force, |n| n.travel];
    for m in measures {
        let Some(k) = (0..sorted.len()).max_by(|&a, &b| m(sorted[a]).total_cmp(&m(sorted[b])))
        else {
            continue;
        };
        let top = m(sorted[k]);
        let left = k
            .checked_sub(1)
            .map_or((lo, top), |j| (sorted[j].omega, m(sorted[j])));
        let right = sorted.get(k + 1).map_or((hi, top), |n| (n.omega, m(n)));
        let side = if left.1 > right.1 { left.0 } else { right.0 };
        let w = (sorted[k].omega * side).sqrt();
        if w > lo && w < hi && !out.iter().any(|o| (o - w).abs() <= 1e-9 * w) {
            out.push(w);
        }
    }
    out
}
