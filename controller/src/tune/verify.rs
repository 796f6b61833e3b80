//! Verification of tuned gains, always: the tuner's own measure recomputed with H raised until
//! the convergence check passes (harmonic-balance continuation over the band, every stable
//! state on every branch, the non-periodic windows measured by time simulation), and FMU time
//! simulation across the band started from each of those stable states (so that the FMU
//! confirms both that the state is an attractor and its amplitudes), with the objective and
//! every limit recomputed from those runs.

use super::error::{refuse, Result};
use super::evaluate::{Evaluation, Evaluator};
use super::road::{self, IsoRoad, RoadRun};
use super::samples::{
    fmu_experiment, loop_outputs, run_experiments, run_failed, window_outputs, FmuNames, FmuRun,
    FmuSampler, Perf, RunHarmonics,
};
use super::{Gains, Objective, TuneSpec};
use crate::analysis::freq::{describe, stable_states_at, stable_valid_peak, Curve, Event};
use crate::config::Config;
use crate::experiments::{Experiment, Outcome, Reduce};
use crate::plants::Param;
use nalgebra::Complex;
use qzs_hb::continuation::Family;
use qzs_hb::Oscillator;
use qzs_model::variables::Var;
use serde::Serialize;

/// One verification's numbers.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Check {
    /// The objective recomputed (peak: highest |X2|/z0 of the states that count).
    pub objective: f64,
    /// Where the body response peaks [rad/s].
    pub peak_omega: f64,
    /// Largest actuator force amplitude [N].
    pub max_force: f64,
    /// Largest suspension travel amplitude [m].
    pub max_travel: f64,
    /// Largest dynamic tyre load over the static wheel load [-].
    pub max_tyre_load: f64,
    /// Frequencies run (FMU) or branch points used (harmonic balance).
    pub points: usize,
    /// The FMU run that reached the objective, and the one that reached the largest force:
    /// where they started, so that another importer can repeat them.
    pub runs: Vec<RunStart>,
    /// What the user must know (coexisting branches, jumps, strokes, instability).
    pub notes: Vec<String>,
    /// RMS objective: the gains on another realisation of the same road.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub realisation: Option<Realisation>,
}

/// The tuned gains run on another realisation of the RMS objective's road (a seed none of
/// the scenarios uses), beside the tuned road's run in the base configuration.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Realisation {
    /// Its `road.seed`.
    pub seed: i32,
    /// The run on it.
    pub other: RoadRun,
    /// The run on the tuned road.
    pub tuned: RoadRun,
}

/// How far another realisation's RMS may lie above the tuned road's before the design is said
/// not to hold on the road (one realisation of 240 s spreads by a few per cent), and a
/// limit's 3σ value above the limit.
pub const REALISATION_SPREAD: f64 = 0.25;

impl Realisation {
    /// Why the design does not hold on this realisation (`None` where it does): its RMS more
    /// than [`REALISATION_SPREAD`] above the tuned road's, or a limit of `spec` broken by more
    /// than that.
    pub fn fails(&self, spec: &TuneSpec) -> Option<String> {
        let margin = 1.0 + REALISATION_SPREAD;
        let broken: Vec<String> = spec
            .limits
            .iter()
            .filter(|&&(l, v)| self.other.limit_value(l) > margin * v)
            .map(|&(l, v)| {
                format!(
                    "3σ {} {:.4} {} against --{} {v}",
                    l.name(),
                    self.other.limit_value(l),
                    l.unit(),
                    l.name().replace('_', "-")
                )
            })
            .collect();
        if self.other.rms <= margin * self.tuned.rms && broken.is_empty() {
            return None;
        }
        let broken = if broken.is_empty() {
            String::new()
        } else {
            format!(", {}", broken.join(", "))
        };
        Some(format!(
            "the design does not hold on another realisation of the same road (road.seed = {}): RMS {:.4} against {:.4} on the tuned one ({:.1}×){broken}; tune over several realisations (--vary road.seed=1,2,3)",
            self.seed,
            self.other.rms,
            self.tuned.rms,
            self.other.rms / self.tuned.rms
        ))
    }
}

/// How an FMU run of the verification started and what it measured.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RunStart {
    /// `peak` (the objective) or `max_force`.
    pub measures: &'static str,
    /// Road frequency [rad/s].
    pub omega: f64,
    /// Start displacements of the plant's degrees of freedom, in its dof order (set as their
    /// `*.x0` parameters) [m]; empty: from rest.
    pub x0: Vec<f64>,
    /// Start velocities, in the same order [m/s].
    pub v0: Vec<f64>,
    /// Whether the value is the first-harmonic amplitude over 8 periods (`false`: half the
    /// peak-to-peak of a motion without a periodic state, over `periods` periods).
    pub first_harmonic: bool,
    /// Periods measured after settling.
    pub periods: usize,
    /// Settling time of the run [s].
    pub settle: f64,
    /// What it measured: |X2|/z0, or the force [N].
    pub value: f64,
}

/// Both verifications.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Verification {
    /// Harmonic-balance continuation of the nonlinear model over the band.
    pub hb: Check,
    /// FMU steady states over the band (the `fmi` crate).
    pub fmu: Check,
}

impl Check {
    /// The value of limit `l` in this check.
    pub fn limit_value(&self, l: super::Limit) -> f64 {
        match l {
            super::Limit::MaxForce => self.max_force,
            super::Limit::MaxTravel => self.max_travel,
            super::Limit::MaxTyreLoad => self.max_tyre_load,
        }
    }
}

/// The harmonic-balance verification at `g`: the evaluation with H chosen by the convergence
/// check, its notes, and the evaluation (whose curve the FMU check starts from). `searched`:
/// the search's evaluation at `g`, if any (its curves are checked, not computed again).
pub fn hb_check(
    spec: &TuneSpec,
    cfg: &Config,
    g: &Gains,
    searched: Option<&Evaluation>,
) -> Result<(Check, Evaluation)> {
    let ev = Evaluator::new(spec, cfg, crate::progress::Progress::Hidden)?;
    let e = ev.verify(g, searched)?;
    let mut notes = vec![];
    if let Some(curve) = &e.curve {
        notes.extend(curve_notes(curve, cfg));
    }
    for (k, (part, c)) in e.scenarios.iter().zip(ev.configs()).enumerate() {
        let label = super::scenario_label(&spec.scenarios[k]);
        if let Some(curve) = &part.curve {
            notes.extend(
                curve_notes(curve, c)
                    .into_iter()
                    .map(|n| format!("scenario {label}: {n}")),
            );
        }
    }
    for n in &e.non_periodic {
        notes.push(format!("no periodic state on a sweep at ω = {:.3} rad/s: a time simulation there moves the body by ±{:.4}·z0 and the actuator by ±{:.1} N (counted in the objective and the limits)", n.omega, n.body, n.force));
    }
    if let Some(r) = &e.reason {
        notes.push(r.clone());
    }
    let mut realisation = None;
    if let Some(road) = spec.iso_road() {
        let (more, other) = road_notes(spec, &road, cfg, &e)?;
        notes.extend(more);
        realisation = other;
    }
    let check = Check {
        objective: e.objective,
        peak_omega: e.peak_omega,
        max_force: e.max_force,
        max_travel: e.max_travel,
        max_tyre_load: e.max_tyre_load,
        points: match spec.iso_road() {
            Some(_) => ev.configs().len(),
            None => e.responses.len(),
        },
        runs: vec![],
        notes,
        realisation,
    };
    Ok((check, e))
}

/// RMS objective: the road, the run, the convex model's level, and how much the RMS changes
/// on a second realisation of the same road (`road.seed + 1`).
fn road_notes(
    spec: &TuneSpec,
    road: &IsoRoad,
    cfg: &Config,
    e: &Evaluation,
) -> Result<(Vec<String>, Option<Realisation>)> {
    let Objective::Rms { output, .. } = spec.objective else {
        return Ok((vec![], None));
    };
    let (n_min, n_max) = road.spatial_band();
    let sigma = road.road_rms(cfg)?;
    let mut notes = vec![format!(
        "the road: ISO 8608 class {} at {} m/s over {}–{} rad/s ({n_min:.4}–{n_max:.4} cycles/m), {} components from road.seed = {}: road RMS {:.2} mm; each run settles {:.0} s from rest and is measured over the next {:.0} s",
        road.class_letter(),
        road.speed,
        road.band.0,
        road.band.1,
        cfg.values.i(Var::RandomComponents),
        cfg.values.i(Var::RoadSeed),
        sigma * 1e3,
        road::SETTLE,
        road::MEASURE
    )];

    if let Some(c) = &e.calibration {
        notes.push(format!("the convex model (the loop sampled at the road's equivalent harmonic amplitude √2·σ = {:.2} mm) predicts {:.4} here, {:+.1} % from the road run", 2f64.sqrt() * sigma * 1e3, e.objective / c.objective, (1.0 / c.objective - 1.0) * 100.0));
    }
    let mut other = cfg.clone();
    other.set_value(Var::RoadSeed.name(), f64::from(unused_seed(spec, cfg)))?;
    let first = road::road_run(road, cfg, &e.gains, output)?;
    let second = road::road_run(road, &other, &e.gains, output)?;
    notes.push(format!(
        "on another realisation of the road (road.seed = {}) the RMS is {:.4} against {:.4} ({:+.1} %){}: the spread of one realisation",
        other.values.i(Var::RoadSeed),
        second.rms,
        first.rms,
        (second.rms / first.rms - 1.0) * 100.0,
        if spec.scenarios.is_empty() { "" } else { " in the base configuration" }
    ));
    let realisation = Realisation {
        seed: other.values.i(Var::RoadSeed),
        other: second,
        tuned: first,
    };
    Ok((notes, Some(realisation)))
}

/// A road seed neither the configuration nor any scenario uses: one above the largest, or
/// (at the top of the parameter's range) the smallest unused one.
fn unused_seed(spec: &TuneSpec, cfg: &Config) -> i32 {
    let name = Var::RoadSeed.name();
    let used: Vec<i32> = spec
        .scenarios
        .iter()
        .flatten()
        .filter(|(n, _)| n == name)
        .map(|(_, v)| *v as i32)
        .chain([cfg.values.i(Var::RoadSeed)])
        .collect();
    let top = used.iter().copied().max().unwrap_or(1);
    match top.checked_add(1) {
        Some(next) => next,
        None => (0..).find(|s| !used.contains(s)).unwrap_or(0),
    }
}

/// RMS objective: the FMU driven over the same road at `g`, in every scenario (their worst
/// case), measured from the same samples as the tuner's road runs.
fn fmu_road_check(f: &FmuSampler, spec: &TuneSpec, cfg: &Config, g: &Gains) -> Result<Check> {
    let Objective::Rms { output, .. } = spec.objective else {
        refuse!("the road check needs the RMS objective");
    };
    let cfgs = super::scenario_configs(spec, cfg)?;
    let (experiments, taus): (Vec<_>, Vec<_>) = cfgs
        .iter()
        .map(|c| road::fmu_road_experiment(&spec.iso_road_in(c).expect("rms"), c, g, output))
        .collect::<Result<Vec<_>>>()?
        .into_iter()
        .unzip();
    let outcomes = run_experiments(
        f,
        &experiments,
        "the FMU's road runs",
        crate::progress::Progress::Hidden,
    )?;
    let runs: Vec<RoadRun> = outcomes
        .iter()
        .zip(taus)
        .map(|(o, tau)| match o {
            Outcome::Road(stats, _) if stats.len() == 4 => Ok(RoadRun::of_statistics(stats, tau)),
            other => Err(super::error::TuneError::Refused(format!(
                "the FMU's road run at α = {}, δ = {} failed: {}",
                g[0],
                g[1],
                other.unexpected()
            ))),
        })
        .collect::<Result<_>>()?;
    let top = |k: fn(&RoadRun) -> f64| runs.iter().map(k).fold(0.0, f64::max);
    Ok(Check {
        objective: top(|r| r.rms),
        peak_omega: f64::NAN,
        max_force: top(|r| r.max_force),
        max_travel: top(|r| r.max_travel),
        max_tyre_load: top(|r| r.max_tyre_load),
        points: runs.len(),
        runs: vec![],
        notes: vec![format!(
            "{} run(s) over the same road through the FMU (road.source = 4), sampled every {:.4} s",
            runs.len(),
            spec.iso_road().expect("rms").sample_step()
        )],
        realisation: None,
    })
}

/// The curve's own warnings, jumps and branches as sentences.
fn curve_notes(curve: &Curve, cfg: &Config) -> Vec<String> {
    let mut notes = vec![];
    if curve.branch_count() > 1 {
        notes.push(format!(
            "{} coexisting branches over the band: every stable state on any of them counts",
            curve.branch_count()
        ));
    }
    for e in &curve.events {
        if e.is_warning() || matches!(e, Event::Jump { .. }) {
            notes.push(describe(
                curve,
                e,
                Param::Omega,
                &[Var::BodyX, Var::SensorU],
            ));
        }
    }
    let z0 = cfg.harmonic_road().z0;
    let all = crate::analysis::freq::stable_peak(curve, Var::BodyX);
    if let (Some((amp, _)), Some((valid, wv))) = (all, stable_valid_peak(curve, Var::BodyX)) {
        if valid < amp * (1.0 - 1e-6) {
            notes.push(format!("the highest stable state needs a sensor stroke beyond the validity limit (not a motion of the device); within the limit the highest stable state reaches |X2|/z0 = {:.4} at {wv:.3} rad/s (--within-validity tunes for that)", valid / z0));
        }
    }
    notes
}

/// Frequencies of the FMU check: a log grid over the band and, from the evaluation, where
/// the body response, the force, the travel and the tyre load peak.
fn check_omegas(spec: &TuneSpec, e: &Evaluation) -> Vec<f64> {
    let mut w = super::sample_grid(spec.band, 24, None);
    w.push(e.peak_omega);
    for l in [
        super::Limit::MaxForce,
        super::Limit::MaxTravel,
        super::Limit::MaxTyreLoad,
    ] {
        let top = e
            .responses
            .iter()
            .map(|r| (r.limit_value(l), r.omega))
            .max_by(|a, b| a.0.total_cmp(&b.0));
        w.extend(top.map(|t| t.1));
    }
    w.retain(|x| x.is_finite());
    w.sort_by(f64::total_cmp);
    w.dedup_by(|a, b| (*a - *b).abs() <= 1e-9 * b.abs());
    w
}

/// Dof positions and velocities at t = 0.
type StartState = (Vec<f64>, Vec<f64>);

/// One FMU run of the check: what it measured and how it started.
#[derive(Clone, Debug)]
struct Run {
    /// Road frequency [rad/s].
    omega: f64,
    /// Body motion over the road amplitude |X2|/z0 [-].
    body: f64,
    /// Actuator force amplitude [N].
    force: f64,
    /// Suspension travel amplitude [m].
    travel: f64,
    /// Dynamic tyre load over the static load [-] (0 where not measured).
    tyre: f64,
    /// The start state (none: from rest).
    start: Option<StartState>,
    /// Whether the values are first harmonics (else half the peak-to-peak of a motion without
    /// a periodic state).
    first_harmonic: bool,
    /// Settling time [s].
    settle: f64,
}

/// FMU steady states over the band with gains `g`: at each frequency of [`check_omegas`], one
/// run from each stable state of the harmonic-balance verification there (this project's FMU;
/// otherwise, and where there is none, from rest), each measured after settling.
pub fn fmu_check(
    f: &FmuSampler,
    spec: &TuneSpec,
    cfg: &Config,
    g: &Gains,
    hb: Option<&Evaluation>,
) -> Result<Check> {
    if spec.iso_road().is_some() {
        return fmu_road_check(f, spec, cfg, g);
    }
    let parts = hb.map_or(vec![], |e| e.scenarios.clone());
    if parts.is_empty() {
        return fmu_check_one(f, spec, cfg, g, hb);
    }
    // Robust tuning: each scenario on its own configuration, the worst case of all.
    let cfgs = super::scenario_configs(spec, cfg)?;
    let mut all: Option<Check> = None;
    for (k, (part, c)) in parts.iter().zip(&cfgs).enumerate() {
        let mut one = fmu_check_one(f, spec, c, g, Some(part))?;
        let label = super::scenario_label(&spec.scenarios[k]);
        one.notes = one
            .notes
            .into_iter()
            .map(|n| format!("scenario {label}: {n}"))
            .collect();
        all = Some(match all {
            None => one,
            Some(a) => merge(a, one),
        });
    }
    Ok(all.expect("at least one scenario"))
}

/// The worst case of two checks.
fn merge(a: Check, b: Check) -> Check {
    let (peak, omega) = if b.objective > a.objective {
        (b.objective, b.peak_omega)
    } else {
        (a.objective, a.peak_omega)
    };
    Check {
        objective: peak,
        peak_omega: omega,
        max_force: a.max_force.max(b.max_force),
        max_travel: a.max_travel.max(b.max_travel),
        max_tyre_load: a.max_tyre_load.max(b.max_tyre_load),
        points: a.points + b.points,
        runs: a.runs.into_iter().chain(b.runs).collect(),
        notes: a.notes.into_iter().chain(b.notes).collect(),
        realisation: a.realisation.or(b.realisation),
    }
}

/// [`fmu_check`] of one operating point.
fn fmu_check_one(
    f: &FmuSampler,
    spec: &TuneSpec,
    cfg: &Config,
    g: &Gains,
    hb: Option<&Evaluation>,
) -> Result<Check> {
    let ours = f.names == FmuNames::default();
    let omegas = match hb {
        Some(e) => check_omegas(spec, e),
        None => super::sample_grid(spec.band, 24, None),
    };
    let curve = hb.and_then(|e| e.curve.clone()).filter(|_| ours);
    let jobs = run_starts(curve.as_deref(), &omegas);
    // The windows without a periodic state, from the same starts as the tuner's simulations.
    let windows: Vec<&super::evaluate::NonPeriodic> = match (hb, ours) {
        (Some(e), true) => e.non_periodic.iter().collect(),
        _ => vec![],
    };
    // The first-harmonic runs and the window runs are independent: one batch, so that the
    // cores (or the cluster's workers) stay busy.
    let mut experiments = first_harmonic_experiments(f, cfg, g, &jobs)?;
    experiments.extend(window_experiments(f, cfg, g, &windows)?);
    let what = "the verification through the FMU";
    let outcomes = run_experiments(f, &experiments, what, crate::progress::Progress::Hidden)?;
    let (first, rest) = outcomes.split_at(jobs.len());
    let mut runs = first_harmonic_runs(f, cfg, g, &jobs, first)?;
    runs.extend(window_runs(cfg, &windows, rest)?);
    let notes = vec![if ours && curve.is_some() {
        format!("{} runs at {} frequencies, each started on a stable harmonic-balance state there (from rest where there is none), {:.0} s settling; {} runs in windows without a periodic state (half the peak-to-peak over 100 periods after 400, at rtol 1e-5 as the harmonic-balance side's)", runs.len(), omegas.len(), f.settle, windows.len())
    } else {
        format!(
            "{} runs from rest at {} frequencies, {:.0} s settling",
            runs.len(),
            omegas.len(),
            f.settle
        )
    }];
    Ok(check_of_runs(&runs, notes))
}

/// One FMU run per job `(ω, start)`: the first harmonics after settling.
fn first_harmonic_experiments(
    f: &FmuSampler,
    cfg: &Config,
    g: &Gains,
    jobs: &[(f64, Option<StartState>)],
) -> Result<Vec<Experiment>> {
    jobs.iter()
        .map(|(w, init)| {
            let run = FmuRun {
                w: *w,
                f0: 0.0,
                settle: f.settle,
                periods: 8,
                initial: init.as_ref(),
                tolerances: None,
            };
            fmu_experiment(
                f,
                cfg,
                g,
                &run,
                loop_outputs(&f.names),
                Reduce::FirstHarmonic,
            )
        })
        .collect()
}

/// The runs of [`first_harmonic_experiments`] from their outcomes.
fn first_harmonic_runs(
    f: &FmuSampler,
    cfg: &Config,
    g: &Gains,
    jobs: &[(f64, Option<StartState>)],
    outcomes: &[Outcome],
) -> Result<Vec<Run>> {
    let scale = super::samples::Scale::of_config(cfg)?;
    jobs.iter()
        .zip(outcomes)
        .map(|((w, init), o)| {
            let Outcome::Harmonics(h, _) = o else {
                return Err(run_failed("the verification through the FMU", *w, o));
            };
            let h = RunHarmonics::of(h);
            let force = (Complex::new(g[0], w * g[1]) * h.measured).norm();
            let tyre = scale.tyre_load(*w, h.perf(Perf::Tyre));
            Ok(Run {
                omega: *w,
                body: h.perf(Perf::Body).norm() / scale.z0,
                force,
                travel: h.perf(Perf::Travel).norm(),
                tyre,
                start: init.clone(),
                first_harmonic: true,
                settle: f.settle,
            })
        })
        .collect()
}

/// The settling of a window run: that of the harmonic-balance side's simulation [s].
fn window_settle(n: &super::evaluate::NonPeriodic) -> f64 {
    super::evaluate::WINDOW_SETTLE_PERIODS as f64 * 2.0 * std::f64::consts::PI / n.omega
}

/// FMU runs inside the windows without a periodic state: half the peak-to-peak after the
/// same settling, and at the same tolerances, as the harmonic-balance side's simulations.
fn window_experiments(
    f: &FmuSampler,
    cfg: &Config,
    g: &Gains,
    windows: &[&super::evaluate::NonPeriodic],
) -> Result<Vec<Experiment>> {
    windows
        .iter()
        .map(|n| {
            let run = FmuRun {
                w: n.omega,
                f0: 0.0,
                settle: window_settle(n),
                periods: super::evaluate::WINDOW_MEASURE_PERIODS,
                initial: Some(&n.start),
                tolerances: Some(crate::plants::WINDOW_TOLERANCES),
            };
            fmu_experiment(f, cfg, g, &run, window_outputs(), Reduce::HalfRange)
        })
        .collect()
}

/// The runs of [`window_experiments`] from their outcomes.
fn window_runs(
    cfg: &Config,
    windows: &[&super::evaluate::NonPeriodic],
    outcomes: &[Outcome],
) -> Result<Vec<Run>> {
    let z0 = cfg.harmonic_road().z0;
    windows
        .iter()
        .zip(outcomes)
        .map(|(n, o)| {
            let Outcome::HalfRanges(e, _) = o else {
                return Err(run_failed("the verification through the FMU", n.omega, o));
            };
            Ok(Run {
                omega: n.omega,
                body: e[0] / z0,
                force: e[1],
                travel: e[2],
                tyre: 0.0,
                start: Some(n.start.clone()),
                first_harmonic: false,
                settle: window_settle(n),
            })
        })
        .collect()
}

/// The runs at `omegas`: one from each stable state of `curve` there, or one from rest.
fn run_starts(curve: Option<&Curve>, omegas: &[f64]) -> Vec<(f64, Option<StartState>)> {
    omegas
        .iter()
        .flat_map(|&w| {
            let states = curve.map_or(vec![], |c| stable_states_at(c, w));
            let dofs = curve.map_or(0, |c| c.family.system(w).dofs());
            if states.is_empty() {
                vec![(w, None)]
            } else {
                states
                    .into_iter()
                    .map(|s| (w, Some(s.initial_state(dofs))))
                    .collect()
            }
        })
        .collect()
}

/// The check that FMU runs make: the largest of each quantity, and the start states of the
/// runs that measured the peak and the largest force.
fn check_of_runs(runs: &[Run], notes: Vec<String>) -> Check {
    let top = |k: fn(&Run) -> f64| runs.iter().map(k).fold(0.0, f64::max);
    let peak = runs
        .iter()
        .max_by(|a, b| a.body.total_cmp(&b.body))
        .map_or((f64::NAN, f64::NAN), |r| (r.body, r.omega));
    let start = |measures: &'static str, k: fn(&Run) -> f64| {
        runs.iter().max_by(|a, b| k(a).total_cmp(&k(b))).map(|r| {
            let (x0, v0) = r.start.clone().unwrap_or_default();
            RunStart {
                measures,
                omega: r.omega,
                x0,
                v0,
                first_harmonic: r.first_harmonic,
                periods: if r.first_harmonic {
                    8
                } else {
                    super::evaluate::WINDOW_MEASURE_PERIODS
                },
                settle: r.settle,
                value: k(r),
            }
        })
    };
    let starts = [start("peak", |r| r.body), start("max_force", |r| r.force)];
    Check {
        objective: peak.0,
        peak_omega: peak.1,
        max_force: top(|r| r.force),
        max_travel: top(|r| r.travel),
        max_tyre_load: top(|r| r.tyre),
        points: runs.len(),
        runs: starts.into_iter().flatten().collect(),
        notes,
        realisation: None,
    }
}
