//! Pseudo-arclength continuation of harmonic-balance solutions in one parameter (ω, z0, λ0, α
//! or any other), with adaptive steps, through folds; fold points are detected and located.
//!
//! Unknowns are scaled, `Ŷ = [X/x_ref, λ/λ_ref]`, so that the arclength mixes displacement
//! coefficients and the parameter in comparable units.

use super::{HarmonicBalance, HbError, HbSolution, Oscillator, Range, SettingError};
use nalgebra::{Complex, DMatrix, DVector};

/// A one-parameter family of systems (the system carries its excitation frequency).
pub trait Family: Sync {
    /// System type.
    type Sys: Oscillator;
    /// The system at parameter value `param`.
    fn system(&self, param: f64) -> Self::Sys;
}

/// Why a continuation run ended before the end value.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum StopReason {
    /// The arclength step fell below `min_step` at this parameter value.
    StepTooSmall {
        /// Smallest step allowed.
        min_step: f64,
        /// Parameter value reached.
        at: f64,
    },
    /// The point limit was reached.
    PointLimit(usize),
    /// The branch came back to its start (an isola, or branches joined at pitchforks).
    ClosedLoop {
        /// Parameter value where it closed.
        at: f64,
    },
}

impl std::fmt::Display for StopReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            StopReason::StepTooSmall { min_step, at } => {
                write!(f, "step size fell below {min_step} at parameter {at}")
            }
            StopReason::PointLimit(n) => write!(f, "reached the limit of {n} points"),
            StopReason::ClosedLoop { at } => {
                write!(f, "the branch closes on itself at parameter {at}")
            }
        }
    }
}

/// Step control of pseudo-arclength continuation (scaled units), with defaults.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StepControl {
    /// Initial arclength step.
    pub step: f64,
    /// Smallest step before giving up.
    pub min_step: f64,
    /// Largest step.
    pub max_step: f64,
    /// Largest number of points per run.
    pub max_points: usize,
    /// Convergence tolerance of the chord corrector.
    pub corrector_tolerance: f64,
    /// Largest number of corrector iterations per step.
    pub corrector_iterations: usize,
}

impl Default for StepControl {
    /// About 200 points on a smooth curve, more where it bends.
    fn default() -> Self {
        StepControl {
            step: 0.01,
            min_step: 1e-7,
            max_step: 0.05,
            max_points: 4000,
            corrector_tolerance: 1e-10,
            corrector_iterations: 12,
        }
    }
}

impl StepControl {
    /// Checks every field; the error names it and its range.
    pub fn validate(&self) -> Result<(), SettingError> {
        let checks = [
            ("max_step", self.max_step, Range::Open(0.0, 1.0)),
            ("min_step", self.min_step, Range::Open(0.0, self.max_step)),
            (
                "step",
                self.step,
                Range::Closed(self.min_step, self.max_step),
            ),
            (
                "max_points",
                self.max_points as f64,
                Range::whole(10, 100_000),
            ),
            (
                "corrector_tolerance",
                self.corrector_tolerance,
                Range::Open(0.0, 1e-3),
            ),
            (
                "corrector_iterations",
                self.corrector_iterations as f64,
                Range::whole(2, 100),
            ),
        ];
        for (field, v, range) in checks {
            SettingError::check(field, v, range).map_err(|e| e.within("continuation"))?;
        }
        Ok(())
    }

    /// The settings of one run from `start` to `end`.
    pub fn run(&self, start: f64, end: f64) -> Settings {
        Settings {
            start,
            end,
            control: *self,
        }
    }
}

/// Settings of a continuation run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Settings {
    /// Start value of the parameter.
    pub start: f64,
    /// End value of the parameter (the run stops once it passes it).
    pub end: f64,
    /// Step control.
    pub control: StepControl,
}

impl Settings {
    /// Default step control for a run from `start` to `end`.
    pub fn new(start: f64, end: f64) -> Self {
        StepControl::default().run(start, end)
    }
}

/// One point of a branch.
#[derive(Clone, Debug, PartialEq)]
pub struct BranchPoint {
    /// The solution.
    pub solution: HbSolution,
    /// Parameter component of the unit tangent (sign changes at folds).
    pub tangent_param: f64,
    /// The Floquet multiplier of largest modulus, once stability has been computed.
    pub multiplier: Option<Complex<f64>>,
}

impl BranchPoint {
    /// Largest Floquet multiplier modulus (`None` until stability has been computed).
    pub fn max_multiplier(&self) -> Option<f64> {
        self.multiplier.map(|m| m.norm())
    }

    /// Whether the point is stable (`None` until stability has been computed).
    pub fn stable(&self) -> Option<bool> {
        self.max_multiplier()
            .map(|m| m < 1.0 + super::stability::MARGIN)
    }
}

/// A fold (limit point) of a branch.
#[derive(Clone, Debug, PartialEq)]
pub struct Fold {
    /// Index of the branch point nearest to the fold.
    pub index: usize,
    /// Parameter value at the fold, located on the branch (where the parameter component of
    /// the tangent vanishes).
    pub param: f64,
    /// The solution at the fold.
    pub solution: HbSolution,
    /// The fold lies between points `after − 1` and `after`.
    pub after: usize,
}

/// A continued branch.
#[derive(Clone, Debug, PartialEq)]
pub struct Branch {
    /// Points in arclength order.
    pub points: Vec<BranchPoint>,
    /// Folds found.
    pub folds: Vec<Fold>,
    /// Number of harmonics.
    pub harmonics: usize,
    /// Why the run (or, after [`Branch::join`], each joined run) ended early; the points up to
    /// there are valid.
    pub stopped: Vec<StopReason>,
    /// Indices where a separate (coexisting) branch starts: points `i − 1` and `i` are not
    /// connected there.
    pub breaks: Vec<usize>,
}

impl Branch {
    /// Whether points `a` and `b` are neighbours on the same branch.
    pub fn linked(&self, a: usize, b: usize) -> bool {
        a.abs_diff(b) == 1 && !self.breaks.contains(&a.max(b))
    }

    /// How far `sol` is from the linked segment of points `i − 1` and `i` (the segment's
    /// point interpolated at `sol`'s parameter, largest coefficient difference relative to
    /// `sol`'s largest coefficient); `None` when they are not linked or do not bracket it.
    pub fn segment_distance(&self, i: usize, sol: &HbSolution) -> Option<f64> {
        if i == 0 || !self.linked(i - 1, i) {
            return None;
        }
        let (p, q) = (&self.points[i - 1].solution, &self.points[i].solution);
        if (p.param - sol.param) * (q.param - sol.param) > 0.0 {
            return None;
        }
        let s = if q.param != p.param {
            (sol.param - p.param) / (q.param - p.param)
        } else {
            0.0
        };
        let mid = &p.coeffs + (&q.coeffs - &p.coeffs) * s;
        Some((&mid - &sol.coeffs).amax() / sol.coeffs.amax().max(1e-12))
    }

    /// The same branch traversed the other way (tangents and fold indices follow).
    pub fn reversed(mut self) -> Branch {
        let n = self.points.len();
        self.points.reverse();
        for p in &mut self.points {
            p.tangent_param = -p.tangent_param;
        }
        for f in &mut self.folds {
            f.index = n - 1 - f.index;
            f.after = n - f.after;
        }
        self.folds.reverse();
        self.breaks = self.breaks.iter().map(|&b| n - b).rev().collect();
        self
    }

    /// The first `len` points (folds beyond them dropped).
    pub fn truncated(mut self, len: usize) -> Branch {
        self.points.truncate(len);
        self.folds.retain(|f| f.after < len);
        self.breaks.retain(|&b| b < len);
        self
    }

    /// This branch followed by `next`, which starts at this branch's last point (that point
    /// is kept once).
    pub fn extended(mut self, next: Branch) -> Branch {
        if self.points.is_empty() {
            return next;
        }
        let offset = self.points.len().saturating_sub(1);
        self.folds.extend(next.folds.into_iter().map(|f| Fold {
            index: f.index + offset,
            after: f.after + offset,
            ..f
        }));
        self.breaks.extend(next.breaks.iter().map(|b| b + offset));
        self.points.extend(next.points.into_iter().skip(1));
        self.stopped.extend(next.stopped);
        self
    }

    /// Joins branches into one list of points with breaks between them.
    pub fn join(branches: Vec<Branch>) -> Branch {
        let mut out = Branch {
            points: vec![],
            folds: vec![],
            harmonics: branches.first().map_or(1, |b| b.harmonics),
            stopped: vec![],
            breaks: vec![],
        };
        for b in branches {
            let offset = out.points.len();
            if offset > 0 {
                out.breaks.push(offset);
            }
            out.breaks.extend(b.breaks.iter().map(|i| i + offset));
            out.folds.extend(b.folds.into_iter().map(|f| Fold {
                index: f.index + offset,
                after: f.after + offset,
                ..f
            }));
            out.points.extend(b.points);
            out.stopped.extend(b.stopped);
        }
        out
    }
}

/// The continuation problem in scaled unknowns `ŷ = [X/x_ref, λ/l_ref]`.
struct Scaled<'a, F: Family> {
    hb: &'a HarmonicBalance,
    family: &'a F,
    /// Number of coefficients.
    n: usize,
    /// Displacement scale; follows the largest amplitude met so far.
    x_ref: f64,
    /// Parameter scale: the length of the range.
    l_ref: f64,
    /// +1 when the run goes up in λ, −1 down.
    dir: f64,
}

impl<F: Family> Scaled<'_, F> {
    fn param(&self, y: &DVector<f64>) -> f64 {
        y[self.n] * self.l_ref
    }

    fn coeffs(&self, y: &DVector<f64>) -> DVector<f64> {
        y.rows(0, self.n) * self.x_ref
    }

    fn residual(&self, y: &DVector<f64>) -> DVector<f64> {
        self.hb
            .residual(&self.family.system(self.param(y)), &self.coeffs(y))
    }

    /// `[∂R/∂X̂, ∂R/∂λ̂]`; the parameter column by central differences.
    fn jacobian(&self, y: &DVector<f64>) -> DMatrix<f64> {
        let n = self.n;
        let mut j = DMatrix::zeros(n, n + 1);
        let jx = self
            .hb
            .jacobian(&self.family.system(self.param(y)), &self.coeffs(y));
        j.view_mut((0, 0), (n, n)).copy_from(&(jx * self.x_ref));
        let h = 1e-6 * (1.0 + y[n].abs());
        let (mut yp, mut ym) = (y.clone(), y.clone());
        yp[n] += h;
        ym[n] -= h;
        j.set_column(n, &((self.residual(&yp) - self.residual(&ym)) / (2.0 * h)));
        j
    }

    /// The unit tangent of `[∂R/∂X̂, ∂R/∂λ̂]` oriented along `prev`.
    fn tangent(&self, j: &DMatrix<f64>, prev: &DVector<f64>) -> Option<DVector<f64>> {
        let n = self.n;
        let mut a = DMatrix::zeros(n + 1, n + 1);
        a.view_mut((0, 0), (n, n + 1)).copy_from(j);
        a.set_row(n, &prev.transpose());
        let mut rhs = DVector::zeros(n + 1);
        rhs[n] = 1.0;
        let t = a.lu().solve(&rhs)?.normalize();
        Some(if t.dot(prev) < 0.0 { -t } else { t })
    }

    fn point(&self, y: &DVector<f64>, t: &DVector<f64>) -> BranchPoint {
        let lam = self.param(y);
        BranchPoint {
            solution: HbSolution {
                omega: self.family.system(lam).omega(),
                param: lam,
                coeffs: self.coeffs(y),
                harmonics: self.hb.harmonics,
            },
            tangent_param: t[self.n] * self.dir,
            multiplier: None,
        }
    }

    /// Predictor step `step` along `t` from `y`, corrected on the plane normal to `t`:
    /// the new point, its tangent and the corrector's iterations. `None` where the corrector
    /// fails or the tangent turns too far (the step may have jumped between branches).
    fn correct(
        &self,
        y: &DVector<f64>,
        t: &DVector<f64>,
        step: f64,
        c: &StepControl,
    ) -> Option<(DVector<f64>, DVector<f64>, usize)> {
        let n = self.n;
        let predicted = y + t * step;
        let aug_res = |z: &DVector<f64>| {
            let mut r = DVector::zeros(n + 1);
            r.rows_mut(0, n).copy_from(&self.residual(z));
            r[n] = t.dot(&(z - &predicted));
            r
        };
        let aug_jac = |z: &DVector<f64>| {
            let mut a = DMatrix::zeros(n + 1, n + 1);
            a.view_mut((0, 0), (n, n + 1)).copy_from(&self.jacobian(z));
            a.set_row(n, &t.transpose());
            a
        };
        let (z, iters, aug) = chord(
            aug_res,
            aug_jac,
            &predicted,
            c.corrector_tolerance,
            c.corrector_iterations,
        )?;
        // The tangent from the corrector's last Jacobian (close enough for a predictor).
        let tz = self.tangent(&aug.rows(0, n).into_owned(), t)?;
        (tz.dot(t) > 0.95).then_some((z, tz, iters))
    }

    /// Keeps scaled displacements of order one: rescales `y` and `t` when they grow past 2.
    fn rescale(&mut self, y: &mut DVector<f64>, t: &mut DVector<f64>) {
        let amax = y.rows(0, self.n).amax();
        if amax > 2.0 {
            self.x_ref *= amax;
            y.rows_mut(0, self.n).scale_mut(1.0 / amax);
            t.rows_mut(0, self.n).scale_mut(1.0 / amax);
            t.normalize_mut();
        }
    }

    /// Whether the branch has come back to its first point (a closed loop: an isola, or two
    /// branches joined at pitchforks).
    fn closed(&self, points: &[BranchPoint], radius: f64) -> bool {
        let (first, here) = (&points[0].solution, &points[points.len() - 1].solution);
        let dx = (&here.coeffs - &first.coeffs).norm() / self.x_ref;
        let dl = (here.param - first.param) / self.l_ref;
        points.len() > 10 && (dx * dx + dl * dl).sqrt() < radius
    }
}

/// The next step length after a corrector that took `iters` iterations.
fn adapt(step: f64, iters: usize, max_step: f64) -> f64 {
    match iters {
        0..=3 => (step * 1.5).min(max_step),
        4..=6 => step,
        _ => step * 0.7,
    }
}

/// Continues the solution from `guess` (approximately a solution at `settings.start`).
pub fn continue_branch<F: Family>(
    hb: &HarmonicBalance,
    family: &F,
    guess: &DVector<f64>,
    settings: Settings,
) -> Result<Branch, HbError> {
    let (start, end, c) = (settings.start, settings.end, settings.control);
    let (x0, _) = hb.solve(&family.system(start), guess)?;
    let n = x0.len();
    let mut p = Scaled {
        hb,
        family,
        n,
        x_ref: x0.amax().max(1e-12),
        l_ref: (end - start).abs().max(1e-12),
        dir: (end - start).signum(),
    };
    let mut y = DVector::zeros(n + 1);
    y.rows_mut(0, n).copy_from(&(&x0 / p.x_ref));
    y[n] = start / p.l_ref;
    let mut prev_t = DVector::zeros(n + 1);
    prev_t[n] = p.dir;
    let mut t = p
        .tangent(&p.jacobian(&y), &prev_t)
        .ok_or(HbError::Singular)?;
    let mut points = vec![p.point(&y, &t)];
    let (mut step, mut stopped) = (c.step, None);
    let (lo, hi) = (start.min(end), start.max(end));
    let outside =
        |lam: f64| lam > hi + 1e-12 * hi.abs().max(1.0) || lam < lo - 1e-12 * lo.abs().max(1.0);
    // Whether `t` is the exact tangent at `y` (not the corrector's approximation).
    let mut exact = true;
    while points.len() < c.max_points {
        let Some((z, tz, iters)) = p.correct(&y, &t, step, &c) else {
            if !exact {
                // The predictor's tangent came from the last corrector's Jacobian; refresh it
                // at the point before shrinking the step.
                t = p.tangent(&p.jacobian(&y), &t).ok_or(HbError::Singular)?;
                exact = true;
                continue;
            }
            step *= 0.5;
            if step < c.min_step {
                stopped = Some(StopReason::StepTooSmall {
                    min_step: c.min_step,
                    at: p.param(&y),
                });
                break;
            }
            continue;
        };
        (y, t, exact) = (z, tz, false);
        points.push(p.point(&y, &t));
        p.rescale(&mut y, &mut t);
        step = adapt(step, iters, c.max_step);
        if outside(p.param(&y)) {
            break;
        }
        if p.closed(&points, 0.5 * step.max(c.step)) {
            stopped = Some(StopReason::ClosedLoop { at: p.param(&y) });
            break;
        }
    }
    if stopped.is_none() {
        land_on_boundary(hb, family, &mut points, (start, end));
    }
    if points.len() >= c.max_points {
        stopped = Some(StopReason::PointLimit(c.max_points));
    }
    let folds = locate_folds(hb, family, &points);
    Ok(Branch {
        points,
        folds,
        harmonics: hb.harmonics,
        stopped: stopped.into_iter().collect(),
        breaks: vec![],
    })
}

/// Moves the last point exactly onto the range boundary its final step crossed: the end, or
/// the start when the branch turned back at a fold.
fn land_on_boundary<F: Family>(
    hb: &HarmonicBalance,
    family: &F,
    points: &mut [BranchPoint],
    (start, end): (f64, f64),
) {
    let k = points.len().saturating_sub(1);
    if k == 0 {
        return;
    }
    let last = points[k].solution.param;
    let end = if (last - start).abs() < (last - end).abs() {
        start
    } else {
        end
    };
    let (a, b) = (&points[k - 1].solution, &points[k].solution);
    if (a.param - end) * (b.param - end) >= 0.0 {
        return;
    }
    let s = (end - a.param) / (b.param - a.param);
    let guess = &a.coeffs + (&b.coeffs - &a.coeffs) * s;
    let sys = family.system(end);
    if let Ok((c, _)) = hb.solve(&sys, &guess) {
        points[k].solution = HbSolution {
            omega: sys.omega(),
            param: end,
            coeffs: c,
            harmonics: hb.harmonics,
        };
        points[k].multiplier = None;
    }
}

/// Folds: where the parameter component of the tangent changes sign between neighbouring
/// points; each located on the branch (see [`locate_between`]). The stored tangents are the
/// corrector's approximations, so the segments either side are tried too (with exact
/// tangents).
fn locate_folds<F: Family>(hb: &HarmonicBalance, family: &F, points: &[BranchPoint]) -> Vec<Fold> {
    let mut folds: Vec<Fold> = vec![];
    for i in 1..points.len() {
        if points[i - 1].tangent_param * points[i].tangent_param >= 0.0 {
            continue;
        }
        let located = [i, i - 1, i + 1]
            .into_iter()
            .filter(|&j| j >= 1 && j < points.len() && folds.last().is_none_or(|f| f.after != j))
            .find_map(|j| {
                let (a, b) = (&points[j - 1].solution, &points[j].solution);
                locate_between(hb, family, (a, b), |_, tangent| tangent, 1e-10).map(|s| (j, s))
            });
        let (after, solution) = located.unwrap_or_else(|| (i, points[i].solution.clone()));
        let (a, b) = (&points[after - 1].solution, &points[after].solution);
        let index = if (solution.param - a.param).abs() < (solution.param - b.param).abs() {
            after - 1
        } else {
            after
        };
        folds.push(Fold {
            index,
            param: solution.param,
            solution,
            after,
        });
    }
    folds
}

/// The point of the branch between neighbouring solutions `a` and `b` where the test value
/// `value(solution, tangent)` changes sign (the side of a point is `value > 0`; NaN counts as
/// not positive), along their chord: each trial point is the solution on the plane normal to
/// the chord (scaled unknowns). `value` gets the parameter component of the unit tangent
/// oriented from `a` to `b`. The bracket is narrowed by regula falsi (Illinois variant: an end
/// kept twice has its value halved), each trial kept a quarter of the resolution inside the
/// bracket so that a trial beside the root closes it, and by bisection where the values say
/// nothing (not finite) or the bracket did not halve in three trials; until the bracket is
/// below `resolution` (scaled arclength, about relative). Returns the point just on `b`'s side;
/// `None` where a corrector fails or the side does not change between `a` and `b`.
pub fn locate_between<F: Family>(
    hb: &HarmonicBalance,
    family: &F,
    (a, b): (&HbSolution, &HbSolution),
    value: impl Fn(&HbSolution, f64) -> f64,
    resolution: f64,
) -> Option<HbSolution> {
    let chord = ChordPoints::new(hb, family, a, b);
    let (sa, ta) = chord.at(0.0)?;
    let (sb, tb) = chord.at(1.0)?;
    let (va, vb) = (value(&sa, ta), value(&sb, tb));
    let side_a = va > 0.0;
    if (vb > 0.0) == side_a {
        return None;
    }
    let tol = resolution / chord.length;
    let mut lo = End {
        s: 0.0,
        value: va,
        kept: 0,
    };
    let mut hi = End {
        s: 1.0,
        value: vb,
        kept: 0,
    };
    let mut best = sb;
    let mut width_before = [f64::INFINITY; 3];
    while hi.s - lo.s > tol {
        let width = hi.s - lo.s;
        let stalled = width > 0.5 * width_before[0];
        width_before = [width_before[1], width_before[2], width];
        let s = match (lo.value.is_finite() && hi.value.is_finite(), stalled) {
            (true, false) => {
                let f = lo.value / (lo.value - hi.value);
                (lo.s + f * width).clamp(lo.s + 0.25 * tol, hi.s - 0.25 * tol)
            }
            _ => 0.5 * (lo.s + hi.s),
        };
        let (sm, tm) = chord.at(s)?;
        let v = value(&sm, tm);
        if (v > 0.0) == side_a {
            lo.moved_to(s, v, &mut hi);
        } else {
            hi.moved_to(s, v, &mut lo);
            best = sm;
        }
    }
    Some(best)
}

/// One end of [`locate_between`]'s bracket: its chord position, test value and how many trials
/// in a row it has been kept.
struct End {
    s: f64,
    value: f64,
    kept: usize,
}

impl End {
    /// This end moves to `s` with value `v`; the other is kept (Illinois: halved from its
    /// second time kept on).
    fn moved_to(&mut self, s: f64, v: f64, other: &mut End) {
        (self.s, self.value, self.kept) = (s, v, 0);
        other.kept += 1;
        if other.kept >= 2 {
            other.value *= 0.5;
        }
    }
}

/// The solutions on the planes normal to the chord from `a` to `b` (scaled unknowns), for
/// [`locate_between`].
struct ChordPoints<'a, F: Family> {
    p: Scaled<'a, F>,
    ya: DVector<f64>,
    yb: DVector<f64>,
    dir: DVector<f64>,
    /// The chord's length (scaled).
    length: f64,
}

impl<'a, F: Family> ChordPoints<'a, F> {
    fn new(hb: &'a HarmonicBalance, family: &'a F, a: &HbSolution, b: &HbSolution) -> Self {
        let n = a.coeffs.len();
        let p = Scaled {
            hb,
            family,
            n,
            x_ref: a.coeffs.amax().max(b.coeffs.amax()).max(1e-12),
            l_ref: a.param.abs().max(b.param.abs()).max(1e-12),
            dir: 1.0,
        };
        let scaled = |s: &HbSolution| {
            let mut y = DVector::zeros(n + 1);
            y.rows_mut(0, n).copy_from(&(&s.coeffs / p.x_ref));
            y[n] = s.param / p.l_ref;
            y
        };
        let (ya, yb) = (scaled(a), scaled(b));
        let length = (&yb - &ya).norm();
        let dir = (&yb - &ya) / length;
        ChordPoints {
            p,
            ya,
            yb,
            dir,
            length,
        }
    }

    /// The solution on the plane through the chord's point at `s` (0 at `a`, 1 at `b`) and the
    /// parameter component of its unit tangent oriented from `a` to `b`.
    fn at(&self, s: f64) -> Option<(HbSolution, f64)> {
        let (n, p, dir) = (self.p.n, &self.p, &self.dir);
        let predicted = &self.ya + (&self.yb - &self.ya) * s;
        let c = StepControl::default();
        let (z, _, _) = chord(
            |z: &DVector<f64>| {
                let mut r = DVector::zeros(n + 1);
                r.rows_mut(0, n).copy_from(&p.residual(z));
                r[n] = dir.dot(&(z - &predicted));
                r
            },
            |z: &DVector<f64>| {
                let mut m = DMatrix::zeros(n + 1, n + 1);
                m.view_mut((0, 0), (n, n + 1)).copy_from(&p.jacobian(z));
                m.set_row(n, &dir.transpose());
                m
            },
            &predicted,
            c.corrector_tolerance,
            4 * c.corrector_iterations,
        )?;
        // The exact tangent at the corrected point (the chord's Jacobian may be older).
        let t = p.tangent(&p.jacobian(&z), dir)?;
        Some((p.point(&z, &t).solution, t[n]))
    }
}

/// Chord-Newton corrector: the Jacobian is refreshed only when convergence slows (a step not
/// at least halving). Returns the solution, the iterations and the last Jacobian.
fn chord<R, J>(
    residual: R,
    jacobian: J,
    guess: &DVector<f64>,
    tol: f64,
    max_iter: usize,
) -> Option<(DVector<f64>, usize, DMatrix<f64>)>
where
    R: Fn(&DVector<f64>) -> DVector<f64>,
    J: Fn(&DVector<f64>) -> DMatrix<f64>,
{
    let mut x = guess.clone();
    let mut jac = jacobian(&x);
    let mut lu = jac.clone().lu();
    let mut prev = f64::INFINITY;
    for it in 1..=max_iter {
        let dx = lu.solve(&(-residual(&x)))?;
        let norm = dx.norm();
        if !norm.is_finite() {
            return None;
        }
        x += &dx;
        if norm <= tol * (1.0 + x.norm()) {
            return Some((x, it, jac));
        }
        if norm > 0.5 * prev {
            jac = jacobian(&x);
            lu = jac.clone().lu();
        }
        prev = norm;
    }
    None
}
