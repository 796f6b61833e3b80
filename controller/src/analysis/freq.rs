//! Frequency (or other parameter) response curves by harmonic balance with continuation,
//! stability, folds and the jumps of up- and down-sweeps (the paper's Figs 6, 7, 13, 15).
//!
//! Stages: a [`FreqSpec`] (the problem, validated against the plant) → [`compute_curve`]
//! (continuation from both ends, Floquet stability, sweeps, branch switching) → a [`Curve`]
//! with typed [`Event`]s → views ([`curves_table`], [`curve_series`]).

use crate::plants::{Param, PlantFamily, PlantSystem};
use crate::plot::{Series, Style};
use crate::settings::NumericalSettings;
use crate::table::{Cell, Table};
use anyhow::{bail, Context, Result};
use qzs_hb::bifurcation::{classify, Bifurcation, Kind, Scope};
use qzs_hb::continuation::{continue_branch, Branch, Family, StopReason};
use qzs_hb::stability::{critical_multiplier, screened_multiplier};
use qzs_hb::sweep::{sweep, Gap, Jump, Landing, Sweep, SweepEnd, SweepSettings};
use qzs_hb::{amplitude_phase, HarmonicBalance, HbSolution, Oscillator};
use qzs_model::spring::{StrokeLimits, StrokeProblem};
use qzs_model::variables::Var;
use rayon::prelude::*;

/// Largest number of harmonics accepted.
pub const MAX_HARMONICS: usize = 50;

/// What to compute.
#[derive(Clone, Debug, PartialEq)]
pub struct FreqSpec {
    /// Continuation parameter.
    pub param: Param,
    /// Start value.
    pub from: f64,
    /// End value.
    pub to: f64,
    /// Number of harmonics (the first tried when `auto_harmonics`).
    pub harmonics: usize,
    /// Raise H (by `numerics.convergence.extra_harmonics` up to its `max_harmonics`) until the
    /// convergence check passes and the sweeps' states are reproduced.
    pub auto_harmonics: bool,
    /// Whether to re-solve every point with more harmonics (the convergence check; without
    /// it, and without `auto_harmonics`, H is taken as given and no convergence is reported).
    pub convergence_check: bool,
    /// Outputs reported (FMU output variables); the first measures the sweeps.
    pub outputs: Vec<Var>,
    /// Whether to compute Floquet stability (and hence sweeps and branch switching).
    pub stability: bool,
    /// Numerical settings.
    pub numerics: NumericalSettings,
}

/// Checks a number of harmonics; the error names the option.
pub fn check_harmonics(h: usize) -> Result<()> {
    if !(1..=MAX_HARMONICS).contains(&h) {
        bail!("--harmonics: must be in [1, {MAX_HARMONICS}], got {h}");
    }
    Ok(())
}

impl FreqSpec {
    /// Checks the outputs, the harmonics and the range against the parameter's own limits on
    /// `base`; errors name the option.
    pub fn validate(&self, base: &PlantSystem) -> Result<()> {
        if self.outputs.is_empty() {
            bail!("--outputs: name at least one output");
        }
        check_harmonics(self.harmonics)?;
        self.numerics.validate()?;
        let (name, unit) = (self.param.name(), self.param.unit());
        if !(self.from.is_finite() && self.to.is_finite()) || self.from == self.to {
            bail!(
                "--from/--to: need two different finite values of {name}, got {} and {}",
                self.from,
                self.to
            );
        }
        let lim = self.param.limits(base);
        let range = match (lim.lo.is_finite(), lim.hi.is_finite()) {
            (true, true) => format!("{} < {name} < {} {unit}", lim.lo, lim.hi),
            (true, false) => format!("{name} > {} {unit}", lim.lo),
            (false, true) => format!("{name} < {} {unit}", lim.hi),
            (false, false) => "a finite value".to_string(),
        };
        for v in [self.from, self.to] {
            if !(v > lim.lo && v < lim.hi) {
                bail!("--from/--to: {name} = {v} {unit} is outside the range it may take, {range}");
            }
        }
        Ok(())
    }
}

/// Up- or down-sweep.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Direction {
    /// Parameter increasing.
    Up,
    /// Parameter decreasing.
    Down,
}

impl Direction {
    /// `"up-sweep"` or `"down-sweep"`.
    pub fn name(self) -> &'static str {
        match self {
            Direction::Up => "up-sweep",
            Direction::Down => "down-sweep",
        }
    }
}

/// Something that happens along a curve.
#[derive(Clone, Debug, PartialEq)]
pub enum Event {
    /// A located fold or bifurcation of a branch.
    Bifurcation(Bifurcation),
    /// A sweep leaves a stable part of the branches (at a fold or a loss of stability) and
    /// lands where a time simulation from there settles.
    Jump {
        /// Which sweep.
        direction: Direction,
        /// Where from and to.
        jump: Jump,
    },
    /// A sweep's time simulation settled on a periodic state on none of the branches; it was
    /// continued as a new branch.
    BranchSwitched {
        /// Parameter value of the event the sweep left at.
        param: f64,
        /// Constant term of the sensor stroke u on the new state [m].
        sensor_offset: f64,
    },
    /// Time simulation from an event does not settle on a periodic orbit up to the end of the
    /// range.
    NotPeriodic {
        /// Which sweep.
        direction: Direction,
        /// Parameter value.
        param: f64,
    },
    /// The sweep's motion is not periodic between two parameter values; the sweep goes on
    /// where it settles again.
    NotPeriodicBetween {
        /// Which sweep.
        direction: Direction,
        /// The interval.
        gap: Gap,
    },
    /// A sweep's time simulation settles on a periodic state that H harmonics do not
    /// reproduce.
    NotRepresented {
        /// Which sweep.
        direction: Direction,
        /// Parameter value of the event.
        param: f64,
    },
    /// A sweep ends inside the range because the branch it follows ends there.
    SweepEnds {
        /// Which sweep.
        direction: Direction,
        /// Parameter value.
        param: f64,
    },
    /// Continuation ended early.
    Stopped(StopReason),
    /// Stable states beyond the sensor stroke's validity limit.
    Stroke {
        /// Parameter values of the stable points beyond the limit: lowest and highest.
        from: f64,
        /// Highest.
        to: f64,
        /// Number of such points.
        points: usize,
        /// The largest stroke's problem.
        problem: StrokeProblem,
    },
    /// λ0 > λ0*: the sensor is bistable (at least at one end of the range).
    Bistable {
        /// Linear stiffness β [N/m] (negative) there.
        beta: f64,
        /// The parameter value (range end) where it is bistable.
        at: f64,
        /// The wells' stroke u* [m], where in-well states were found from the static off-centre
        /// equilibrium.
        well: Option<f64>,
    },
    /// The convergence check in the number of harmonics.
    Convergence(Convergence),
}

/// The check of the number of harmonics: points re-solved with more harmonics.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Convergence {
    /// Harmonics used.
    pub harmonics: usize,
    /// Harmonics of the check.
    pub check: usize,
    /// Largest change of a first-harmonic amplitude, relative to the output's largest
    /// amplitude on the curve.
    pub change: f64,
    /// Where it is largest.
    pub param: f64,
    /// Whether it is within the tolerance.
    pub converged: bool,
    /// Whether H was chosen automatically.
    pub automatic: bool,
}

/// One computed curve.
#[derive(Clone, Debug)]
pub struct Curve {
    /// Legend label.
    pub label: String,
    /// The family continued.
    pub family: PlantFamily,
    /// The branches, joined.
    pub branch: Branch,
    /// Located folds and bifurcations (empty without stability).
    pub bifurcations: Vec<Bifurcation>,
    /// Up-sweep path (empty without stability).
    pub up: Sweep,
    /// Down-sweep path (empty without stability).
    pub down: Sweep,
    /// What happens along the curve.
    pub events: Vec<Event>,
    /// Whether each branch point's sensor stroke is within the validity limit.
    pub valid: Vec<bool>,
    /// Newton's settings of the solves at requested values.
    pub newton: qzs_hb::NewtonSettings,
}

impl Curve {
    /// The system at branch point `i`.
    pub fn system(&self, i: usize) -> PlantSystem {
        self.family.system(self.branch.points[i].solution.param)
    }

    /// Harmonic coefficients of `output` at branch point `i`.
    pub fn coeffs(&self, output: Var, i: usize) -> Vec<f64> {
        self.system(i)
            .output_coeffs(&self.branch.points[i].solution, output)
    }

    /// Amplitude and phase [rad] of the first harmonic of `output` at branch point `i`.
    pub fn first_harmonic(&self, output: Var, i: usize) -> (f64, f64) {
        self.first_harmonic_of(&self.branch.points[i].solution, output)
    }

    /// Amplitude and phase [rad] of the first harmonic of `output` in solution `sol` of this
    /// curve's family.
    pub fn first_harmonic_of(&self, sol: &HbSolution, output: Var) -> (f64, f64) {
        let c = self.family.system(sol.param).output_coeffs(sol, output);
        amplitude_phase(c[1], c[2])
    }

    /// Branch number (1-based) of point `i`.
    pub fn branch_of(&self, i: usize) -> usize {
        self.branch.breaks.iter().filter(|&&b| b <= i).count() + 1
    }

    /// Number of coexisting branches.
    pub fn branch_count(&self) -> usize {
        self.branch.breaks.len() + 1
    }

    /// The convergence check in H, once computed.
    pub fn convergence(&self) -> Option<Convergence> {
        self.events.iter().find_map(|e| match e {
            Event::Convergence(k) => Some(*k),
            _ => None,
        })
    }

    /// Whether branch switching found a coexisting periodic state.
    pub fn switched(&self) -> bool {
        self.events
            .iter()
            .any(|e| matches!(e, Event::BranchSwitched { .. }))
    }

    fn hb(&self) -> HarmonicBalance {
        let mut hb = HarmonicBalance::new(self.branch.harmonics);
        hb.newton = self.newton;
        hb
    }

    /// The solution at parameter value `at`, solved from branch points `i` and `j` (linked:
    /// from the interpolated guess; otherwise from `i`). `None` where Newton fails or lands
    /// off the branch.
    pub fn solve_between(&self, i: usize, j: usize, at: f64) -> Option<HbSolution> {
        let (p, q) = (
            &self.branch.points[i].solution,
            &self.branch.points[j].solution,
        );
        let guess = if self.branch.linked(i, j) && q.param != p.param {
            let s = ((at - p.param) / (q.param - p.param)).clamp(0.0, 1.0);
            &p.coeffs + (&q.coeffs - &p.coeffs) * s
        } else {
            p.coeffs.clone()
        };
        let sys = self.family.system(at);
        let (c, _) = self.hb().solve(&sys, &guess).ok()?;
        let scale = guess.amax().max(1e-12);
        ((&c - &guess).amax() < 0.2 * scale).then(|| HbSolution {
            omega: sys.omega(),
            param: at,
            coeffs: c,
            harmonics: self.branch.harmonics,
        })
    }

    /// The sweeps measured by the amplitude of `output`, landing by time simulation.
    fn sweep_pair(&self, spec: &FreqSpec) -> (Sweep, Sweep) {
        // Among coexisting states at the start, the smallest motion (all dofs' harmonics), so
        // that the sweeps do not depend on which outputs were asked for.
        let amp: Vec<f64> = self
            .branch
            .points
            .iter()
            .map(|p| p.solution.coeffs.norm())
            .collect();
        let hb = self.hb();
        let settle = spec.numerics.settle;
        let land = |start: &HbSolution, beyond: f64| {
            let sys = self.family.system(beyond);
            let (mut x0, v0) = start.initial_state(sys.dofs());
            // Nudge the sensor off a symmetric orbit, which a symmetric motion never leaves.
            x0[sys.sensor()] += 1e-3 * start.coeffs.amax().max(1e-6);
            let tol = spec.numerics.matching.known_branch;
            let run = |x0: &[f64], v0: &[f64]| {
                sys.settle(&hb, x0, v0, settle.max_periods, settle.tolerance)
            };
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
        (one(true), one(false))
    }

    /// The events derived from the branch and the sweeps (bifurcations, jumps, sweep ends,
    /// early stops).
    fn derived_events(&self) -> Vec<Event> {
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

    /// Whether the sensor stroke max |u(t)| of state `sol` exceeds `limits`.
    pub fn stroke_problem(&self, sol: &HbSolution, limits: &StrokeLimits) -> Option<StrokeProblem> {
        let sys = self.family.system(sol.param);
        let stroke = peak_value(&sys.output_coeffs(sol, Var::SensorU));
        sys.params.sensor.spring.check_stroke_within(stroke, limits)
    }

    /// Marks every point against the stroke validity limit; the event covers the stable
    /// points beyond it (all points without stability).
    fn mark_validity(&mut self, limits: &StrokeLimits) -> Option<Event> {
        let checks: Vec<Option<StrokeProblem>> = self
            .branch
            .points
            .iter()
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

/// The largest `|y(t)|` over one period of the signal with harmonic coefficients `c`
/// (`[c0, a1, b1, …]`), sampled at 32 points per highest harmonic.
pub fn peak_value(c: &[f64]) -> f64 {
    let h = c.len() / 2;
    let n = 32 * h.max(1);
    (0..n)
        .map(|j| {
            let th = 2.0 * std::f64::consts::PI * j as f64 / n as f64;
            let y: f64 = (1..=h)
                .map(|k| c[2 * k - 1] * (k as f64 * th).cos() + c[2 * k] * (k as f64 * th).sin())
                .sum();
            (c[0] + y).abs()
        })
        .fold(0.0, f64::max)
}

/// Whether `sol` lies on `branch`: on a linked segment whose parameter values bracket its own,
/// within `tol` (relative to its largest coefficient) of the interpolated point.
fn on_branch(branch: &Branch, sol: &HbSolution, tol: f64) -> bool {
    (1..branch.points.len()).any(|i| branch.segment_distance(i, sol).is_some_and(|d| d < tol))
}

/// `new` up to (and including) its first point on `known`: a branch that runs onto a known
/// one is cut there (its last point is the junction). `None` when it starts on it (a
/// duplicate).
fn trim_known(new: Branch, known: &Branch, tol: f64) -> Option<Branch> {
    let first = new
        .points
        .iter()
        .position(|p| on_branch(known, &p.solution, tol));
    match first {
        Some(0) => None,
        Some(k) => Some(new.truncated(k + 1)),
        None => Some(new),
    }
}

/// Continues the state `seed` both ways to the ends of the range as one branch, cut where it
/// runs onto `known`. `None` where it is already known or continuation fails.
fn continue_seed(
    hb: &HarmonicBalance,
    family: &PlantFamily,
    spec: &FreqSpec,
    seed: &HbSolution,
    known: &Branch,
) -> Option<Branch> {
    let tol = spec.numerics.matching.known_branch;
    let cont = &spec.numerics.continuation;
    let (lo, hi) = (spec.from.min(spec.to), spec.from.max(spec.to));
    let run = |end: f64| {
        if (end - seed.param).abs() <= 1e-9 * (hi - lo) {
            return None;
        }
        continue_branch(hb, family, &seed.coeffs, cont.run(seed.param, end))
            .ok()
            .and_then(|b| trim_known(b, known, tol))
    };
    let (down, up) = (run(lo), run(hi));
    match (down, up) {
        (Some(d), Some(u)) => Some(d.reversed().extended(u)),
        (Some(b), None) | (None, Some(b)) => Some(b),
        (None, None) => None,
    }
}

/// The curve of `base` continued from both ends (no stability yet); the branch from the end
/// is kept only where it is not the forward branch.
fn continue_both_ends(
    hb: &HarmonicBalance,
    family: &PlantFamily,
    spec: &FreqSpec,
    label: &str,
) -> Result<Branch> {
    let cont = &spec.numerics.continuation;
    let first = family.system(spec.from).solve(hb).with_context(|| {
        format!(
            "{label}: no harmonic-balance solution at the start value {}",
            spec.from
        )
    })?;
    let forward = continue_branch(hb, family, &first.coeffs, cont.run(spec.from, spec.to))
        .with_context(|| format!("{label}: continuation failed"))?;
    let Ok(last) = family.system(spec.to).solve(hb) else {
        return Ok(forward);
    };
    let tol = spec.numerics.matching.known_branch;
    if on_branch(&forward, &last, tol) {
        return Ok(forward);
    }
    let back = continue_branch(hb, family, &last.coeffs, cont.run(spec.to, spec.from))
        .ok()
        .and_then(|b| trim_known(b, &forward, tol));
    Ok(Branch::join(std::iter::once(forward).chain(back).collect()))
}

/// A bistable sensor's in-well states at the range end `at`: harmonic balance from the static
/// off-centre equilibrium (the spring's zero-force stroke u*), continued over the range (one
/// well; the other is its mirror image). Returns u* and the branch.
fn in_well_branch(
    hb: &HarmonicBalance,
    family: &PlantFamily,
    spec: &FreqSpec,
    at: f64,
    known: &Branch,
) -> Option<(f64, Branch)> {
    let sys = family.system(at);
    let spring = sys.params.sensor.spring;
    let limit = spring.l0 * 0.999;
    let grid: Vec<f64> = (1..=400).map(|k| limit * k as f64 / 400.0).collect();
    let root = grid
        .windows(2)
        .find(|w| spring.force(w[0]) * spring.force(w[1]) <= 0.0)?;
    let (mut a, mut b) = (root[0], root[1]);
    for _ in 0..60 {
        let m = 0.5 * (a + b);
        if spring.force(a) * spring.force(m) <= 0.0 {
            b = m;
        } else {
            a = m;
        }
    }
    let mut guess = sys.linear_guess(hb);
    guess[sys.sensor() * hb.per_dof()] += 0.5 * (a + b);
    let (coeffs, _) = hb.solve(&sys, &guess).ok()?;
    let seed = HbSolution {
        omega: sys.omega(),
        param: at,
        coeffs,
        harmonics: hb.harmonics,
    };
    let offset = sys.output_coeffs(&seed, Var::SensorU)[0];
    if offset.abs() < 0.25 * (a + b) {
        return None;
    }
    let well = 0.5 * (a + b);
    continue_seed(hb, family, spec, &seed, known).map(|branch| (well, branch))
}

/// The critical Floquet multiplier of every point of `branch`, in parallel, screened by
/// `screen` (see [`screened_multiplier`]).
fn add_stability(branch: &mut Branch, family: &PlantFamily, screen: f64) {
    branch.points.par_iter_mut().for_each(|p| {
        let sys = family.system(p.solution.param);
        p.multiplier = Some(screened_multiplier(&sys, &p.solution, screen));
    });
}

/// Continues one curve of `base` (its road frequency is used when the parameter is not ω);
/// with `auto_harmonics`, at the smallest H from `spec.harmonics` up that passes the
/// convergence check.
pub fn compute_curve(label: String, base: PlantSystem, spec: &FreqSpec) -> Result<Curve> {
    let mut spec = spec.clone();
    loop {
        let curve = compute_curve_at(label.clone(), base.clone(), &spec)?;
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
fn compute_curve_at(label: String, base: PlantSystem, spec: &FreqSpec) -> Result<Curve> {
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
    let mut branch = continue_both_ends(&hb, &family, spec, &label)?;
    let mut events = vec![];
    // The sensor is bistable at an end of the range (λ0 may be the parameter).
    let beta = |v: f64| family.system(v).params.sensor.spring.beta();
    if let Some(end) = [spec.from, spec.to].into_iter().find(|&v| beta(v) < -1e-9) {
        let well = in_well_branch(&hb, &family, spec, end, &branch);
        events.push(Event::Bistable {
            beta: beta(end),
            at: end,
            well: well.as_ref().map(|(u, _)| *u),
        });
        if let Some((_, w)) = well {
            branch = Branch::join(vec![branch, w]);
        }
    }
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
        curve
            .events
            .push(Event::Convergence(convergence(&curve, spec)));
    }
    curve
}

/// The located folds and bifurcations of `curve`'s branches (from `scope.from` on), the
/// multipliers screened by `screen` (see [`screened_multiplier`]; the crossings themselves,
/// at |μ| ≈ 1, always get the full computation).
fn bifurcations(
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

/// Largest number of new branches the sweeps may open.
const MAX_NEW_BRANCHES: usize = 8;

/// The sweeps; where one settles on a state on no branch, that state is continued as a new
/// branch (branch switching) and the sweeps are redone.
fn follow_sweeps(curve: &mut Curve, hb: &HarmonicBalance, spec: &FreqSpec) {
    for _ in 0..=MAX_NEW_BRANCHES {
        let (up, down) = curve.sweep_pair(spec);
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
        let Some(mut b) = continue_seed(hb, &curve.family, spec, &state, &curve.branch) else {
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
/// them), relative to its largest on the curve.
fn convergence(curve: &Curve, spec: &FreqSpec) -> Convergence {
    let c = spec.numerics.convergence;
    let outputs: Vec<Var> = crate::plants::hb_outputs().map(|v| v.id).collect();
    let (h, check) = (
        curve.branch.harmonics,
        curve.branch.harmonics + c.extra_harmonics,
    );
    let mut hb = HarmonicBalance::new(check);
    hb.newton = spec.numerics.newton;
    // The first-harmonic amplitudes at H, per output and point, and their largest.
    let coarse: Vec<Vec<f64>> = outputs
        .iter()
        .map(|&o| {
            (0..curve.branch.points.len())
                .map(|i| curve.first_harmonic(o, i).0)
                .collect()
        })
        .collect();
    let peaks: Vec<f64> = coarse
        .iter()
        .map(|a| a.iter().copied().fold(1e-300, f64::max))
        .collect();
    let changes: Vec<(f64, f64)> = (0..curve.branch.points.len())
        .into_par_iter()
        .map(|i| {
            let sol = &curve.branch.points[i].solution;
            // Where Newton with more harmonics fails (at a fold, where the Jacobian at fixed
            // parameter is singular) the point is left out.
            let Some(fine) = refine_harmonics(&hb, &curve.family, sol) else {
                return (0.0, sol.param);
            };
            let change = outputs
                .iter()
                .enumerate()
                .map(|(k, &o)| {
                    (coarse[k][i] - curve.first_harmonic_of(&fine, o).0).abs() / peaks[k]
                })
                .fold(0.0, f64::max);
            (change, sol.param)
        })
        .collect();
    let (change, param) = changes
        .into_iter()
        .fold((0.0, f64::NAN), |a, b| if b.0 > a.0 { b } else { a });
    Convergence {
        harmonics: h,
        check,
        change,
        param,
        converged: change <= c.tolerance,
        automatic: spec.auto_harmonics,
    }
}

/// `sol` re-solved with `hb`'s (more) harmonics, from its own coefficients padded with zeros.
fn refine_harmonics(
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

/// The FMU name of an output variable.
pub fn output_name(v: Var) -> &'static str {
    v.name()
}

impl Event {
    /// Whether the event is a warning about the result (validity, bistability, an early stop,
    /// a sweep that cannot be followed, H not converged).
    pub fn is_warning(&self) -> bool {
        match self {
            Event::Stroke { .. }
            | Event::Bistable { .. }
            | Event::Stopped(_)
            | Event::NotPeriodic { .. }
            | Event::NotRepresented { .. }
            | Event::NotPeriodicBetween { .. }
            | Event::SweepEnds { .. } => true,
            Event::Convergence(c) => !c.converged,
            Event::Bifurcation(_) | Event::Jump { .. } | Event::BranchSwitched { .. } => false,
        }
    }
}

/// `|o| = a` for each output at solution `sol`.
fn amplitudes(curve: &Curve, sol: &HbSolution, outputs: &[Var]) -> String {
    outputs
        .iter()
        .map(|&o| {
            format!(
                "|{}| = {:.6e}",
                output_name(o),
                curve.first_harmonic_of(sol, o).0
            )
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// `|o| a → b` for each output, from state `from` to state `to`.
fn changes(curve: &Curve, from: &HbSolution, to: &HbSolution, outputs: &[Var]) -> String {
    outputs
        .iter()
        .map(|&o| {
            let (a, b) = (
                curve.first_harmonic_of(from, o).0,
                curve.first_harmonic_of(to, o).0,
            );
            format!("|{}| {a:.6e} → {b:.6e}", output_name(o))
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// The sentence for `event` on `curve`, amplitudes of `outputs`.
pub fn describe(curve: &Curve, event: &Event, param: Param, outputs: &[Var]) -> String {
    let (label, p) = (&curve.label, param.label());
    match event {
        Event::Bifurcation(b) => {
            let mu = match b.multiplier.filter(|_| b.kind != Kind::Fold) {
                Some(m) if m.im == 0.0 => format!("; critical multiplier {:.4}", m.re),
                Some(m) => format!("; critical multiplier {:.4} ± {:.4}i", m.re, m.im.abs()),
                None => String::new(),
            };
            format!("{label}: {} at {p} = {:.6} ({}): {}{mu}", b.kind.name(), b.param, b.kind.meaning(), amplitudes(curve, &b.solution, outputs))
        }
        Event::Jump { direction, jump } => {
            let onto = if curve.branch_of(jump.to) != curve.branch_of(jump.from) {
                format!(" onto branch {}", curve.branch_of(jump.to))
            } else {
                String::new()
            };
            let land = jump.landing.param;
            let cause = match jump.cause {
                Kind::Fold => "the fold".to_string(),
                k => format!("the {}", k.name()),
            };
            format!("{label}: {} jumps at {cause} {p} = {:.6}{onto}; a time simulation started from there settles, at {p} = {land:.6}, on: {}", direction.name(), jump.param, changes(curve, &jump.departure, &jump.landing, outputs))
        }
        Event::BranchSwitched { param, sensor_offset } => format!("{label}: past {p} = {param:.6} a time simulation settles on a periodic state on none of the known branches (constant term of sensor.u = {sensor_offset:.4e} m); it was continued as a new branch"),
        Event::NotPeriodic { direction, param } => format!("{label}: warning: the {} leaves its branch at {p} = {param:.6}, and a time simulation from there does not settle on a periodic orbit of the excitation period: the steady state is not periodic (quasi-periodic, chaotic or subharmonic) from there to the end of the range", direction.name()),
        Event::NotPeriodicBetween { direction, gap } => format!("{label}: warning: on the {} the motion is not periodic at the excitation period (quasi-periodic, chaotic or subharmonic) from {p} = {:.6} to about {:.6}, where a time simulation settles again on a periodic state; harmonic balance does not describe the motion in between", direction.name(), gap.from, gap.to),
        Event::NotRepresented { direction, param } => format!("{label}: warning: the {} leaves its branch at {p} = {param:.6}, and a time simulation from there settles on a periodic state that H = {} harmonics do not reproduce; the sweep is not followed further: raise --harmonics", direction.name(), curve.branch.harmonics),
        Event::SweepEnds { direction, param } => format!("{label}: warning: the {} ends at {p} = {param:.6}, where the branch it follows ends (continuation stopped there or the landing state could not be continued)", direction.name()),
        Event::Stopped(why) => format!("{label}: warning: continuation stopped early: {why}"),
        Event::Stroke { from, to, points, problem } => format!("{label}: warning: {points} stable point(s) for {p} in [{from:.6}, {to:.6}] are beyond the sensor's validity limit (numerics.validity): at the largest stroke {problem}; these are solutions of the equations, not motions of the device"),
        Event::Bistable { beta, at, well } => {
            let wells = match well {
                Some(u) => {
                    let limit = curve.family.system(*at).params.sensor.spring.centre_length();
                    let beyond = if *u > limit { format!(" — the wells lie beyond the geometric validity limit {limit:.4} m, so every in-well state is marked (raise numerics.validity.geometry_fraction to judge the motion about a well)") } else { String::new() };
                    format!("the in-well states (from the static off-centre equilibrium u* = ±{u:.4} m; the other well mirrors them) are continued as their own branch{beyond}")
                }
                None => "no in-well periodic state was found from the static off-centre equilibrium".to_string(),
            };
            let place = if param == Param::Lambda0 { format!("at {p} = {at} ") } else { String::new() };
            format!("{label}: warning: {place}λ0 > λ0*: the linear sensor stiffness β = {beta:.4} N/m is negative, the centre is unstable and the sensor is bistable; it cannot measure absolute motion; {wells}")
        }
        Event::Convergence(c) if c.converged => format!("{label}: H = {}{} is converged: with H = {} the first-harmonic amplitudes change by at most {:.1e} of their largest value", c.harmonics, if c.automatic { " (chosen automatically)" } else { "" }, c.check, c.change),
        Event::Convergence(c) => format!("{label}: warning: H = {} is not converged: with H = {} a first-harmonic amplitude changes by {:.2e} of its largest value (at {p} = {:.6}); raise --harmonics", c.harmonics, c.check, c.change, c.param),
    }
}

/// Column headers of [`curves_table`].
fn columns(spec: &FreqSpec) -> Vec<String> {
    let mut cols: Vec<String> = vec!["curve".into(), "branch".into(), spec.param.label().into()];
    if spec.param != Param::Omega {
        cols.push("omega [rad/s]".into());
    }
    for &o in &spec.outputs {
        let (name, unit) = (output_name(o), crate::plants::unit_of(o));
        cols.push(format!("|{name}| [{unit}]"));
        cols.push(format!("phase {name} [deg]"));
    }
    if spec.param == Param::Omega {
        cols.push(format!("linear |{}|", output_name(spec.outputs[0])));
    }
    cols.push("mean sensor.u [m]".into());
    cols.push("stable".into());
    cols.push("max |multiplier|".into());
    cols.push("within validity".into());
    cols
}

/// One table row per branch point of `c`.
fn curve_rows(c: &Curve, spec: &FreqSpec) -> Vec<Vec<Cell>> {
    let linear = (spec.param == Param::Omega).then(|| c.family.base.linearise());
    (0..c.branch.points.len())
        .map(|i| {
            let p = &c.branch.points[i];
            let mut row = vec![
                Cell::from(c.label.as_str()),
                Cell::Int(c.branch_of(i) as i64),
                Cell::Num(p.solution.param),
            ];
            if spec.param != Param::Omega {
                row.push(Cell::Num(p.solution.omega));
            }
            for &o in &spec.outputs {
                let (a, ph) = c.first_harmonic(o, i);
                row.push(Cell::Num(a));
                row.push(Cell::Num(ph.to_degrees()));
            }
            if let Some(lin) = &linear {
                row.push(Cell::Num(linear_amplitude(
                    &c.system(i),
                    lin,
                    spec.outputs[0],
                )));
            }
            row.push(Cell::Num(c.coeffs(Var::SensorU, i)[0]));
            row.push(p.stable().map_or(Cell::from("?"), Cell::from));
            row.push(p.max_multiplier().map_or(Cell::Empty, Cell::Num));
            row.push(Cell::from(c.valid.get(i).copied().unwrap_or(true)));
            row
        })
        .collect()
}

/// The table of all curves: one row per branch point, the events as notes.
pub fn curves_table(curves: &[Curve], spec: &FreqSpec) -> Table {
    let cols = columns(spec);
    let refs: Vec<&str> = cols.iter().map(String::as_str).collect();
    let mut hs: Vec<usize> = curves.iter().map(|c| c.branch.harmonics).collect();
    hs.sort_unstable();
    hs.dedup();
    let hs: Vec<String> = hs.iter().map(|h| h.to_string()).collect();
    let how = if spec.auto_harmonics {
        " (chosen by the convergence check)"
    } else {
        ""
    };
    let title = format!(
        "Harmonic balance, H = {}{how}, continuation in {}",
        hs.join(", "),
        spec.param.label()
    );
    let mut t = Table::new(title, &refs);
    for c in curves {
        t.rows.extend(curve_rows(c, spec));
        for e in &c.events {
            t.notes.push(describe(c, e, spec.param, &spec.outputs));
        }
        if c.branch_count() > 1 {
            t.notes.push(format!("{}: {} coexisting branches (continued from both ends of the range and from the states found by branch switching)", c.label, c.branch_count()));
        }
    }
    t.settings = serde_json::to_value(spec.numerics).ok();
    t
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

/// Plot series: amplitude (or phase, in degrees) of `output` along each curve, stable parts
/// solid and unstable parts dashed.
pub fn curve_series(
    curves: &[Curve],
    output: Var,
    phase: bool,
    color_offset: usize,
) -> Vec<Series> {
    let mut out = vec![];
    for (ci, c) in curves.iter().enumerate() {
        let mut segs: Vec<(bool, Vec<(f64, f64)>)> = vec![];
        for (i, p) in c.branch.points.iter().enumerate() {
            let (a, ph) = c.first_harmonic(output, i);
            let xy = (p.solution.param, if phase { ph.to_degrees() } else { a });
            let stable = p.stable().unwrap_or(true);
            match segs.last_mut() {
                _ if c.branch.breaks.contains(&i) => segs.push((stable, vec![xy])),
                Some((s, pts)) if *s == stable => pts.push(xy),
                Some((_, pts)) => {
                    let last = *pts.last().expect("non-empty");
                    segs.push((stable, vec![last, xy]));
                }
                None => segs.push((stable, vec![xy])),
            }
        }
        let (stable, unstable): (Vec<_>, Vec<_>) = segs.into_iter().partition(|(s, _)| *s);
        let name = if curves.len() > 1 {
            format!("{}, {}", output_name(output), c.label)
        } else {
            output_name(output).to_string()
        };
        out.push(Series {
            name: name.clone(),
            segments: stable.into_iter().map(|(_, p)| p).collect(),
            style: Style::Solid,
            color: ci + color_offset,
        });
        if !unstable.is_empty() {
            out.push(Series {
                name: format!("{name} (unstable)"),
                segments: unstable.into_iter().map(|(_, p)| p).collect(),
                style: Style::Dashed,
                color: ci + color_offset,
            });
        }
    }
    out
}

/// The state the sweep in `direction` is in at parameter value `at`, solved there (not
/// interpolated) from the bracketing points of its path; after a jump, on the branch it
/// landed on. `None` outside the swept range or without stability.
pub fn sweep_state(curve: &Curve, at: f64, direction: Direction) -> Option<HbSolution> {
    let up = direction == Direction::Up;
    let sw = if up { &curve.up } else { &curve.down };
    let w = |i: usize| curve.branch.points[i].solution.param;
    let pair = sw.path.windows(2).find(|pair| {
        let (lo, hi) = if up {
            (w(pair[0]), w(pair[1]))
        } else {
            (w(pair[1]), w(pair[0]))
        };
        lo <= at && at <= hi
    })?;
    let (i, j) = (pair[0], pair[1]);
    let (a, b) = match sw.jumps.iter().find(|jp| jp.from == i && jp.to == j) {
        // Before the jump: on the branch it leaves; after: on the one it lands on.
        Some(jp) if (at - jp.param) * (w(i) - jp.param) >= 0.0 => (i, i),
        Some(_) => (j, j),
        None => (i, j),
    };
    curve.solve_between(a, b, at)
}

/// First harmonic `(amplitude, phase)` of `output` at parameter value `at` on the path the
/// sweep in `direction` follows (see [`sweep_state`]).
pub fn sweep_at(curve: &Curve, output: Var, at: f64, direction: Direction) -> Option<(f64, f64)> {
    sweep_state(curve, at, direction).map(|s| curve.first_harmonic_of(&s, output))
}

/// The highest first-harmonic amplitude of `output` on stable points: `(amplitude, ω)`.
pub fn stable_peak(curve: &Curve, output: Var) -> Option<(f64, f64)> {
    (0..curve.branch.points.len())
        .filter(|&i| curve.branch.points[i].stable() == Some(true))
        .map(|i| {
            (
                curve.first_harmonic(output, i).0,
                curve.branch.points[i].solution.omega,
            )
        })
        .max_by(|a, b| a.0.total_cmp(&b.0))
}

/// The highest first-harmonic amplitude of `output` on stable points within the stroke
/// validity limit: `(amplitude, ω)`.
pub fn stable_valid_peak(curve: &Curve, output: Var) -> Option<(f64, f64)> {
    (0..curve.branch.points.len())
        .filter(|&i| curve.branch.points[i].stable() == Some(true) && curve.valid[i])
        .map(|i| {
            (
                curve.first_harmonic(output, i).0,
                curve.branch.points[i].solution.omega,
            )
        })
        .max_by(|a, b| a.0.total_cmp(&b.0))
}

/// Every stable state at parameter value `at`: on each linked pair of stable branch points
/// whose values bracket it, the state solved at `at` from them (and confirmed stable there).
pub fn stable_states_at(curve: &Curve, at: f64) -> Vec<HbSolution> {
    let pts = &curve.branch.points;
    (1..pts.len())
        .filter(|&i| curve.branch.linked(i - 1, i))
        .filter(|&i| pts[i - 1].stable() == Some(true) && pts[i].stable() == Some(true))
        .filter(|&i| (pts[i - 1].solution.param - at) * (pts[i].solution.param - at) <= 0.0)
        .filter_map(|i| curve.solve_between(i - 1, i, at))
        .filter(|s| {
            let mu = critical_multiplier(&curve.family.system(at), s);
            mu.norm() < 1.0 + qzs_hb::stability::MARGIN
        })
        .collect()
}
