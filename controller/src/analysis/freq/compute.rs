//! The computation of a [`Curve`]: continuation from both ends and from the in-well seeds,
//! Floquet stability, bifurcations, the up- and down-sweeps with branch switching, the
//! convergence check in the number of harmonics.

use super::curve::{Convergence, Curve, Event};
use super::seed::in_well_seed;
use super::{Direction, FreqSpec};
use crate::analysis::error::{AnalysisError, Result};
use crate::plants::{Param, PlantFamily, PlantSystem};
use qzs_hb::bifurcation::{classify, Bifurcation, Scope};
use qzs_hb::branches::{self, continue_seed, Assembly};
use qzs_hb::continuation::{Branch, Family};
use qzs_hb::stability::screened_multiplier;
use qzs_hb::sweep::{sweep, Landing, Sweep, SweepEnd, SweepSettings};
use qzs_hb::{HarmonicBalance, HbSolution, Oscillator};
use qzs_model::spring::{StrokeLimits, StrokeProblem};
use qzs_model::variables::Var;
use rayon::prelude::*;

/// The numerical settings of the branch assembly of `spec` (see [`qzs_hb::branches`]).
pub(super) fn assembly(spec: &FreqSpec) -> Assembly {
    Assembly {
        from: spec.from,
        to: spec.to,
        control: spec.numerics.continuation,
        known_branch: spec.numerics.matching.known_branch,
    }
}

/// The curve of `base` continued from both ends (no stability yet); the branch from the end
/// is kept only where it is not the forward branch.
pub(super) fn continue_both_ends(
    hb: &HarmonicBalance,
    family: &PlantFamily,
    a: &Assembly,
    label: &str,
) -> Result<Branch> {
    let failed = |what: String| {
        move |source| AnalysisError::Hb {
            curve: label.to_string(),
            what,
            source,
        }
    };
    let first = family.system(a.from).solve(hb).map_err(failed(format!(
        "no harmonic-balance solution at the start value {}",
        a.from
    )))?;
    let last = family.system(a.to).solve(hb).ok();
    branches::continue_both_ends(hb, family, a, &first, last.as_ref())
        .map_err(failed("continuation failed".into()))
}

/// The critical Floquet multiplier of every point of `branch`, in parallel, screened by
/// `screen` (see [`screened_multiplier`]).
pub(super) fn add_stability(branch: &mut Branch, family: &PlantFamily, screen: f64) {
    branches::add_stability(branch, family, |sys, sol| {
        screened_multiplier(sys, sol, screen)
    });
}

/// Continues one curve of `base` (its road frequency is used when the parameter is not ω);
/// with `auto_harmonics`, at the smallest H from `spec.harmonics` up that passes the
/// convergence check.
pub fn compute_curve(label: String, base: PlantSystem, spec: &FreqSpec) -> Result<Curve> {
    compute_curve_from(label, base, spec, None)
}

/// [`compute_curve`], where `known` (if any) is the curve at `spec.harmonics` already
/// computed with the same settings but without the convergence check: it is checked and,
/// where it passes, returned instead of computed again.
pub fn compute_curve_from(
    label: String,
    base: PlantSystem,
    spec: &FreqSpec,
    known: Option<Curve>,
) -> Result<Curve> {
    let mut spec = spec.clone();
    let mut known = known.filter(|k| k.branch.harmonics == spec.harmonics);
    loop {
        let curve = match known.take() {
            // The known curve is this one up to the check: only the check is left to do.
            Some(k) if spec.convergence_check || spec.auto_harmonics => with_convergence(k, &spec),
            _ => compute_curve_at(label.clone(), base.clone(), &spec)?,
        };
        let c = spec.numerics.convergence;
        let next = spec.harmonics + c.extra_harmonics;
        let unrepresented = curve
            .events
            .iter()
            .any(|e| matches!(e, Event::NotRepresented { .. }));
        let converged = curve.convergence().is_none_or(|k| k.converged);
        if !spec.auto_harmonics || (converged && !unrepresented) || next > c.max_harmonics {
            return Ok(curve);
        }
        spec.harmonics = next;
    }
}

/// [`compute_curve`] at `spec.harmonics`: [`periodic_curve`], then [`complete_curve`].
pub(super) fn compute_curve_at(label: String, base: PlantSystem, spec: &FreqSpec) -> Result<Curve> {
    Ok(complete_curve(periodic_curve(label, base, spec)?, spec))
}

/// A curve's first stage at `spec.harmonics`: its branches (with the in-well branch of a
/// sensor bistable at an end of the range), each point's critical Floquet multiplier where
/// `spec.stability` asks, and the validity marks; no bifurcation, sweep or check yet. The
/// stable states it holds are a subset of the complete curve's (branch switching may add
/// more), so a maximum over them is a lower bound of the complete curve's.
pub fn periodic_curve(label: String, base: PlantSystem, spec: &FreqSpec) -> Result<Curve> {
    let mut hb = HarmonicBalance::new(spec.harmonics);
    hb.newton = spec.numerics.newton;
    let family = PlantFamily {
        base,
        param: spec.param,
    };
    let a = assembly(spec);
    let mut branch = continue_both_ends(&hb, &family, &a, &label)?;
    let mut events = vec![];
    // The sensor is bistable at an end of the range (λ0 may be the parameter).
    let beta = |v: f64| family.system(v).params.sensor.spring.beta();
    if let Some(end) = [spec.from, spec.to].into_iter().find(|&v| beta(v) < -1e-9) {
        let well = in_well_seed(&hb, &family, end).and_then(|(well, seed)| {
            continue_seed(&hb, &family, &a, &seed, &branch).map(|b| (well, b))
        });
        events.push(Event::Bistable {
            beta: beta(end),
            at: end,
            well: well.as_ref().map(|(u, _)| *u),
        });
        if let Some((_, w)) = well {
            branch = Branch::join(vec![branch, w]);
        }
    }
    let (detached, found) = detached_branches(&hb, &family, &a, branch, spec);
    branch = detached;
    events.extend(found);
    let mut curve = Curve {
        label,
        family,
        branch,
        bifurcations: vec![],
        up: Sweep::empty(),
        down: Sweep::empty(),
        events,
        valid: vec![],
        newton: spec.numerics.newton,
    };
    if spec.stability {
        add_stability(
            &mut curve.branch,
            &curve.family,
            spec.numerics.stability.screen,
        );
    }
    curve.mark_validity(&spec.numerics.validity.limits());
    Ok(curve)
}

/// `branch` joined by the detached branches the search of `spec.numerics.detached` finds
/// from it, with an event for each.
fn detached_branches(
    hb: &HarmonicBalance,
    family: &PlantFamily,
    a: &Assembly,
    branch: Branch,
    spec: &FreqSpec,
) -> (Branch, Vec<Event>) {
    let search = spec.numerics.detached.search();
    let seeds = branches::detached_states(hb, family, a, &branch, &search);
    let found = branches::continue_detached(hb, family, a, &seeds, &branch);
    if found.is_empty() {
        return (branch, vec![]);
    }
    let events = found
        .iter()
        .map(|d| {
            let params = d.branch.points.iter().map(|p| p.solution.param);
            Event::Detached {
                from: params.clone().fold(f64::INFINITY, f64::min),
                to: params.fold(f64::NEG_INFINITY, f64::max),
                isola: d.closed,
            }
        })
        .collect();
    let all = std::iter::once(branch).chain(found.into_iter().map(|d| d.branch));
    (Branch::join(all.collect()), events)
}

/// A curve's second stage (on a [`periodic_curve`] of the same `spec`): with stability, the
/// located folds and bifurcations and the sweeps (with branch switching); the derived events,
/// the validity marks and, where asked, the convergence check in H.
pub fn complete_curve(mut curve: Curve, spec: &FreqSpec) -> Curve {
    let hb = curve.hb();
    if spec.stability {
        let scope = Scope {
            from: 0,
            join_tolerance: spec.numerics.matching.known_branch,
        };
        curve.bifurcations = bifurcations(&hb, &curve, scope, spec.numerics.stability.screen);
        follow_sweeps(&mut curve, &hb, spec);
    }
    let derived = curve.derived_events();
    curve.events.splice(0..0, derived);
    let limits = spec.numerics.validity.limits();
    let stroke = curve.mark_validity(&limits);
    curve.events.extend(stroke);
    if spec.convergence_check || spec.auto_harmonics {
        curve = with_convergence(curve, spec);
    }
    curve
}

/// `curve` with the convergence check in H as its last event (see [`convergence`]).
fn with_convergence(mut curve: Curve, spec: &FreqSpec) -> Curve {
    let check = convergence(&curve, spec);
    curve.events.push(Event::Convergence(check));
    curve
}

/// The located folds and bifurcations of `curve`'s branches (from `scope.from` on), the
/// multipliers screened by `screen` (see [`screened_multiplier`]; the crossings themselves,
/// at |μ| ≈ 1, always get the full computation).
pub(super) fn bifurcations(
    hb: &HarmonicBalance,
    curve: &Curve,
    scope: Scope,
    screen: f64,
) -> Vec<Bifurcation> {
    classify(
        hb,
        &curve.family,
        &curve.branch,
        |sol| screened_multiplier(&curve.family.system(sol.param), sol, screen),
        scope,
    )
}

/// The landings a curve's sweeps have found, by where they started: a landing is a pure
/// function of its start state and parameter value (on one curve), so a sweep redone after a
/// branch switch reuses them instead of simulating again.
#[derive(Default)]
pub(super) struct Landings(std::sync::Mutex<std::collections::HashMap<LandingKey, Landing>>);

/// A landing's start: the parameter value beyond the event and the start state's coefficients
/// (bit patterns).
#[derive(Clone, PartialEq, Eq, Hash)]
struct LandingKey {
    beyond: u64,
    coeffs: Vec<u64>,
}

impl Landings {
    /// The landing from `start` at `beyond`, found by `land` unless known.
    fn get_or(&self, start: &HbSolution, beyond: f64, land: impl FnOnce() -> Landing) -> Landing {
        let key = LandingKey {
            beyond: beyond.to_bits(),
            coeffs: start.coeffs.iter().map(|c| c.to_bits()).collect(),
        };
        let known = self
            .0
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .get(&key)
            .cloned();
        known.unwrap_or_else(|| {
            let found = land();
            self.0
                .lock()
                .unwrap_or_else(|e| e.into_inner())
                .insert(key, found.clone());
            found
        })
    }
}

/// Largest number of new branches the sweeps may open.
pub(super) const MAX_NEW_BRANCHES: usize = 8;

/// The sweeps; where one settles on a state on no branch, that state is continued as a new
/// branch (branch switching) and the sweeps are redone.
pub(super) fn follow_sweeps(curve: &mut Curve, hb: &HarmonicBalance, spec: &FreqSpec) {
    // The sweeps redone after a branch switch ask again for the landings they asked before.
    let landings = Landings::default();
    for _ in 0..=MAX_NEW_BRANCHES {
        let (up, down) = curve.sweep_pair(spec, &landings);
        (curve.up, curve.down) = (up, down);
        let new = [&curve.up.end, &curve.down.end]
            .into_iter()
            .find_map(|e| match e {
                SweepEnd::NewState { state, after } => Some((state.clone(), *after)),
                _ => None,
            });
        let Some((state, after)) = new else {
            return;
        };
        let a = assembly(spec);
        let Some(mut b) = continue_seed(hb, &curve.family, &a, &state, &curve.branch) else {
            return;
        };
        add_stability(&mut b, &curve.family, spec.numerics.stability.screen);
        let sensor_offset = curve
            .family
            .system(state.param)
            .output_coeffs(&state, Var::SensorU)[0];
        curve.events.push(Event::BranchSwitched {
            param: after,
            sensor_offset,
        });
        let main = std::mem::replace(&mut curve.branch, Branch::join(vec![]));
        let from = main.points.len();
        curve.branch = Branch::join(vec![main, b]);
        // Only the new branch needs classifying: the known ones keep their events.
        let scope = Scope {
            from,
            join_tolerance: spec.numerics.matching.known_branch,
        };
        let new_events = bifurcations(hb, curve, scope, spec.numerics.stability.screen);
        curve.bifurcations.extend(new_events);
    }
}

/// Re-solves every point with more harmonics and compares the first-harmonic amplitude of
/// every output the model has (not only the requested ones, so that H does not depend on
/// them), relative to its largest on the curve. Where H is chosen automatically and a failed
/// check moves on to more harmonics (the curve is then discarded), the check stops once a
/// point beyond the tolerance is found (whichever the parallel workers reach first): its
/// `change` and `param` are that point's, not the largest.
pub(super) fn convergence(curve: &Curve, spec: &FreqSpec) -> Convergence {
    let c = spec.numerics.convergence;
    let (h, check) = (
        curve.branch.harmonics,
        curve.branch.harmonics + c.extra_harmonics,
    );
    let mut hb = HarmonicBalance::new(check);
    hb.newton = spec.numerics.newton;
    let changes = AmplitudeChanges::of(curve);
    let stop_at_failure = spec.auto_harmonics && check <= c.max_harmonics;
    let failed = std::sync::Mutex::new(None);
    let all: Option<Vec<(f64, f64)>> = (0..curve.branch.points.len())
        .into_par_iter()
        .map(|i| {
            let r = changes.at(&hb, curve, i);
            if stop_at_failure && r.0 > c.tolerance {
                *failed.lock().unwrap_or_else(|e| e.into_inner()) = Some(r);
                return None;
            }
            Some(r)
        })
        .collect();
    let (change, param) = match all {
        Some(all) => all
            .into_iter()
            .fold((0.0, f64::NAN), |a, b| if b.0 > a.0 { b } else { a }),
        None => failed
            .into_inner()
            .unwrap_or_else(|e| e.into_inner())
            .expect("a failing point was recorded"),
    };
    Convergence {
        harmonics: h,
        check,
        change,
        param,
        converged: change <= c.tolerance,
        automatic: spec.auto_harmonics,
    }
}

/// A curve's first-harmonic amplitudes at its H, per output and point, and each output's
/// largest: what [`convergence`] compares the re-solved points with.
struct AmplitudeChanges {
    outputs: Vec<Var>,
    coarse: Vec<Vec<f64>>,
    peaks: Vec<f64>,
}

impl AmplitudeChanges {
    fn of(curve: &Curve) -> AmplitudeChanges {
        let outputs: Vec<Var> = crate::plants::hb_outputs().map(|v| v.id).collect();
        let by_point: Vec<Vec<f64>> = (0..curve.branch.points.len())
            .into_par_iter()
            .map(|i| amplitudes(curve, &curve.branch.points[i].solution, &outputs))
            .collect();
        let coarse: Vec<Vec<f64>> = (0..outputs.len())
            .map(|k| by_point.iter().map(|a| a[k]).collect())
            .collect();
        let peaks = coarse
            .iter()
            .map(|a| a.iter().copied().fold(1e-300, f64::max))
            .collect();
        AmplitudeChanges {
            outputs,
            coarse,
            peaks,
        }
    }

    /// Point `i` re-solved with `hb`'s harmonics: its largest relative change and its
    /// parameter value. Where Newton with more harmonics fails (at a fold, where the Jacobian
    /// at fixed parameter is singular) the point is left out (change 0).
    fn at(&self, hb: &HarmonicBalance, curve: &Curve, i: usize) -> (f64, f64) {
        let sol = &curve.branch.points[i].solution;
        let Some(fine) = refine_harmonics(hb, &curve.family, sol) else {
            return (0.0, sol.param);
        };
        let change = amplitudes(curve, &fine, &self.outputs)
            .into_iter()
            .enumerate()
            .map(|(k, a)| (self.coarse[k][i] - a).abs() / self.peaks[k])
            .fold(0.0, f64::max);
        (change, sol.param)
    }
}

/// The first-harmonic amplitude of each of `outputs` in `sol` (a solution of `curve`'s family).
fn amplitudes(curve: &Curve, sol: &HbSolution, outputs: &[Var]) -> Vec<f64> {
    curve
        .family
        .system(sol.param)
        .output_coeffs_of(sol, outputs)
        .iter()
        .map(|c| qzs_hb::amplitude_phase(c[1], c[2]).0)
        .collect()
}

/// `sol` re-solved with `hb`'s (more) harmonics, from its own coefficients padded with zeros.
pub(super) fn refine_harmonics(
    hb: &HarmonicBalance,
    family: &PlantFamily,
    sol: &HbSolution,
) -> Option<HbSolution> {
    let sys = family.system(sol.param);
    let (from, to) = (2 * sol.harmonics + 1, hb.per_dof());
    let mut guess = nalgebra::DVector::zeros(sys.dofs() * to);
    for d in 0..sys.dofs() {
        for k in 0..from.min(to) {
            guess[d * to + k] = sol.coeffs[d * from + k];
        }
    }
    let (coeffs, _) = hb.solve(&sys, &guess).ok()?;
    Some(HbSolution {
        omega: sol.omega,
        param: sol.param,
        coeffs,
        harmonics: hb.harmonics,
    })
}

/// Curves for several values of α (or just the configured one), computed in parallel.
pub fn compute_curves(base: &PlantSystem, alphas: &[f64], spec: &FreqSpec) -> Result<Vec<Curve>> {
    let jobs: Vec<(String, PlantSystem)> = if alphas.is_empty() {
        let label = if spec.param == Param::Alpha {
            "curve".to_string()
        } else {
            format!("α = {}", base.params.feedback.alpha)
        };
        vec![(label, base.clone())]
    } else {
        alphas
            .iter()
            .map(|&a| {
                let mut s = base.clone();
                s.params.feedback.alpha = a;
                (format!("α = {a}"), s)
            })
            .collect()
    };
    jobs.into_par_iter()
        .map(|(label, sys)| compute_curve(label, sys, spec))
        .collect()
}

/// First-harmonic amplitude of `output` from the closed-form response of the linearised model
/// `lin` of `sys` (at `sys`'s road).
pub fn linear_amplitude(sys: &PlantSystem, lin: &crate::plants::LinearModel, output: Var) -> f64 {
    let Some(x) = lin.response(sys.road.omega, sys.road.z0, 0.0) else {
        return f64::NAN;
    };
    let mut coeffs = nalgebra::DVector::zeros(3 * x.len());
    for d in 0..x.len() {
        coeffs[3 * d + 1] = x[d].re;
        coeffs[3 * d + 2] = -x[d].im;
    }
    let sol = HbSolution {
        omega: sys.road.omega,
        param: sys.road.omega,
        coeffs,
        harmonics: 1,
    };
    // The linearised outputs: the output function is affine in the state for every output
    // but body.a, whose first harmonic is −ω² times body.x's in the linear steady state.
    let c = if output == Var::BodyA {
        sys.output_coeffs(&sol, Var::BodyX)
            .iter()
            .map(|v| -v * sys.road.omega.powi(2))
            .collect()
    } else {
        sys.output_coeffs(&sol, output)
    };
    c[1].hypot(c[2])
}

/// The parts of a curve's computation that read the curve itself.
impl Curve {
    /// The sweeps measured by the amplitude of `output`, landing by time simulation.
    pub(super) fn sweep_pair(&self, spec: &FreqSpec, landings: &Landings) -> (Sweep, Sweep) {
        // Among coexisting states at the start, the smallest motion (all dofs' harmonics), so
        // that the sweeps do not depend on which outputs were asked for.
        let amp: Vec<f64> = self
            .branch
            .points
            .iter()
            .map(|p| p.solution.coeffs.norm())
            .collect();
        let hb = self.hb();
        let land = |start: &HbSolution, beyond: f64| {
            landings.get_or(start, beyond, || self.land(spec, &hb, start, beyond))
        };
        let one = |up: bool| {
            let settings = SweepSettings {
                up,
                match_tolerance: spec.numerics.matching.known_branch,
                beyond: spec.numerics.matching.landing_offset,
                retry: spec.numerics.matching.retry_step,
                range: (spec.from.min(spec.to), spec.from.max(spec.to)),
                // The parameter's reference span (its default range), or the range swept where
                // that is narrower: a wider range does not move the landings.
                scale: {
                    let (lo, hi) = spec.param.default_range(&self.family.base);
                    (hi - lo).min((spec.to - spec.from).abs())
                },
            };
            sweep(
                &self.branch,
                &self.bifurcations,
                &settings,
                |i| amp[i],
                land,
            )
        };
        // The two sweeps are independent (each lands by its own simulations).
        rayon::join(|| one(true), || one(false))
    }

    /// Where the motion goes from `start` at `beyond` (a sweep's landing): a time simulation
    /// from the state, nudged off a symmetric orbit, polished by Newton where it settles.
    fn land(
        &self,
        spec: &FreqSpec,
        hb: &HarmonicBalance,
        start: &HbSolution,
        beyond: f64,
    ) -> Landing {
        let settle = spec.numerics.settle;
        let sys = self.family.system(beyond);
        let (mut x0, v0) = start.initial_state(sys.dofs());
        // Nudge the sensor off a symmetric orbit, which a symmetric motion never leaves.
        x0[sys.sensor()] += 1e-3 * start.coeffs.amax().max(1e-6);
        let tol = spec.numerics.matching.known_branch;
        let run =
            |x0: &[f64], v0: &[f64]| sys.settle(hb, x0, v0, settle.max_periods, settle.tolerance);
        let landed = match run(&x0, &v0) {
            // Newton moved the sampled period far: either the motion was still drifting
            // (slowly, near a bifurcation) or H harmonics cannot hold it. Simulate again
            // from the harmonic-balance state: a periodic orbit that is really there holds.
            Some((sol, moved)) if moved > tol => {
                let (x1, v1) = sol.initial_state(sys.dofs());
                run(&x1, &v1).map(|(s, m)| (s, m > tol))
            }
            other => other.map(|(s, _)| (s, false)),
        };
        match landed {
            None => Landing::NotPeriodic,
            Some((_, true)) => Landing::NotRepresented,
            Some((mut sol, false)) => {
                sol.param = beyond;
                Landing::Settled(sol)
            }
        }
    }

    /// The events derived from the branch and the sweeps (bifurcations, jumps, sweep ends,
    /// early stops).
    pub(super) fn derived_events(&self) -> Vec<Event> {
        let mut events: Vec<Event> = self
            .bifurcations
            .iter()
            .cloned()
            .map(Event::Bifurcation)
            .collect();
        for (direction, s) in [(Direction::Up, &self.up), (Direction::Down, &self.down)] {
            events.extend(s.jumps.iter().map(|j| Event::Jump {
                direction,
                jump: j.clone(),
            }));
            events.extend(
                s.gaps
                    .iter()
                    .map(|&gap| Event::NotPeriodicBetween { direction, gap }),
            );
            match s.end {
                SweepEnd::NotPeriodic { param } => {
                    events.push(Event::NotPeriodic { direction, param })
                }
                SweepEnd::BranchEnds { param } | SweepEnd::NewState { after: param, .. } => {
                    events.push(Event::SweepEnds { direction, param })
                }
                SweepEnd::NotRepresented { param } => {
                    events.push(Event::NotRepresented { direction, param })
                }
                SweepEnd::Range => {}
            }
        }
        events.extend(self.branch.stopped.iter().map(|s| Event::Stopped(*s)));
        events
    }

    /// Marks every point against the stroke validity limit; the event covers the stable
    /// points beyond it (all points without stability).
    pub(super) fn mark_validity(&mut self, limits: &StrokeLimits) -> Option<Event> {
        let checks: Vec<Option<StrokeProblem>> = self
            .branch
            .points
            .par_iter()
            .map(|p| self.stroke_problem(&p.solution, limits))
            .collect();
        self.valid = checks.iter().map(Option::is_none).collect();
        let flagged: Vec<usize> = (0..checks.len())
            .filter(|&i| checks[i].is_some() && self.branch.points[i].stable() != Some(false))
            .collect();
        let p = |i: usize| self.branch.points[i].solution.param;
        let worst = flagged.iter().copied().max_by(|&a, &b| {
            let stroke = |i: usize| match checks[i] {
                Some(StrokeProblem::BeyondGeometry { stroke, .. })
                | Some(StrokeProblem::BeyondTaylor { stroke, .. }) => stroke,
                None => 0.0,
            };
            stroke(a).total_cmp(&stroke(b))
        })?;
        Some(Event::Stroke {
            from: flagged.iter().map(|&i| p(i)).fold(f64::INFINITY, f64::min),
            to: flagged
                .iter()
                .map(|&i| p(i))
                .fold(f64::NEG_INFINITY, f64::max),
            points: flagged.len(),
            problem: checks[worst].expect("flagged"),
        })
    }
}
