//! Pseudo-arclength continuation of harmonic-balance solutions in one parameter (ω, z0, λ0, α
//! or any other), with adaptive steps, through folds; fold points are detected and located.
//!
//! Unknowns are scaled, `Ŷ = [X/x_ref, λ/λ_ref]`, so that the arclength mixes displacement
//! coefficients and the parameter in comparable units.

use super::{HarmonicBalance, HbError, HbSolution, Oscillator};
use nalgebra::{DMatrix, DVector};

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

/// Settings of a continuation run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Settings {
    /// Start value of the parameter.
    pub start: f64,
    /// End value of the parameter (the run stops once it passes it).
    pub end: f64,
    /// Initial arclength step (scaled units).
    pub step: f64,
    /// Smallest arclength step before giving up.
    pub min_step: f64,
    /// Largest arclength step.
    pub max_step: f64,
    /// Largest number of points.
    pub max_points: usize,
    /// Convergence tolerance of the chord corrector (scaled units).
    pub corrector_tolerance: f64,
    /// Largest number of corrector iterations per step.
    pub corrector_iterations: usize,
}

impl Settings {
    /// Defaults for a run from `start` to `end`: about 200 points on a smooth curve, more
    /// where it bends.
    pub fn new(start: f64, end: f64) -> Self {
        Settings {
            start,
            end,
            step: 0.01,
            min_step: 1e-7,
            max_step: 0.05,
            max_points: 5000,
            corrector_tolerance: 1e-10,
            corrector_iterations: 12,
        }
    }
}

/// One point of a branch.
#[derive(Clone, Debug, PartialEq)]
pub struct BranchPoint {
    /// The solution.
    pub solution: HbSolution,
    /// Parameter component of the unit tangent (sign changes at folds).
    pub tangent_param: f64,
    /// Largest Floquet multiplier modulus, once stability has been computed.
    pub max_multiplier: Option<f64>,
}

impl BranchPoint {
    /// Whether the point is stable (`None` until stability has been computed).
    pub fn stable(&self) -> Option<bool> {
        self.max_multiplier
            .map(|m| m < 1.0 + super::stability::MARGIN)
    }
}

/// A fold (limit point) of a branch.
#[derive(Clone, Debug, PartialEq)]
pub struct Fold {
    /// Index of the branch point nearest to the fold.
    pub index: usize,
    /// Parameter value at the fold (quadratic interpolation over arclength).
    pub param: f64,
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
                ..f
            }));
            out.points.extend(b.points);
            out.stopped.extend(b.stopped);
        }
        out
    }
}

/// Continues the solution from `guess` (approximately a solution at `settings.start`).
pub fn continue_branch<F: Family>(
    hb: &HarmonicBalance,
    family: &F,
    guess: &DVector<f64>,
    settings: Settings,
) -> Result<Branch, HbError> {
    let start = settings.start;
    let sys0 = family.system(start);
    let (x0, _) = hb.solve(&sys0, guess)?;
    let n = x0.len();
    // The displacement scale follows the largest amplitude met so far.
    let x_ref = std::cell::Cell::new(x0.amax().max(1e-12));
    let l_ref = (settings.end - settings.start).abs().max(1e-12);
    let dir = (settings.end - settings.start).signum();
    let residual = |y: &DVector<f64>| {
        let lam = y[n] * l_ref;
        let x = y.rows(0, n) * x_ref.get();
        hb.residual(&family.system(lam), &x)
    };
    // [∂R/∂X̂, ∂R/∂λ̂]; the parameter column by central differences.
    let jac = |y: &DVector<f64>| {
        let lam = y[n] * l_ref;
        let x: DVector<f64> = y.rows(0, n) * x_ref.get();
        let mut j = DMatrix::zeros(n, n + 1);
        j.view_mut((0, 0), (n, n))
            .copy_from(&(hb.jacobian(&family.system(lam), &x) * x_ref.get()));
        let h = 1e-6 * (1.0 + y[n].abs());
        let (mut yp, mut ym) = (y.clone(), y.clone());
        yp[n] += h;
        ym[n] -= h;
        j.set_column(n, &((residual(&yp) - residual(&ym)) / (2.0 * h)));
        j
    };
    let tangent = |j: &DMatrix<f64>, prev: &DVector<f64>| -> Option<DVector<f64>> {
        let mut a = DMatrix::zeros(n + 1, n + 1);
        a.view_mut((0, 0), (n, n + 1)).copy_from(j);
        a.set_row(n, &prev.transpose());
        let mut rhs = DVector::zeros(n + 1);
        rhs[n] = 1.0;
        let t = a.lu().solve(&rhs)?;
        let t = t.normalize();
        Some(if t.dot(prev) < 0.0 { -t } else { t })
    };
    let mut y = DVector::zeros(n + 1);
    y.rows_mut(0, n).copy_from(&(&x0 / x_ref.get()));
    y[n] = start / l_ref;
    let mut prev_t = DVector::zeros(n + 1);
    prev_t[n] = dir;
    let mut t = tangent(&jac(&y), &prev_t).ok_or(HbError::Singular)?;
    let point = |y: &DVector<f64>, t: &DVector<f64>| {
        let lam = y[n] * l_ref;
        BranchPoint {
            solution: HbSolution {
                omega: family.system(lam).omega(),
                param: lam,
                coeffs: y.rows(0, n) * x_ref.get(),
                harmonics: hb.harmonics,
            },
            tangent_param: t[n] * dir,
            max_multiplier: None,
        }
    };
    let mut points = vec![point(&y, &t)];
    let mut step = settings.step;
    let mut stopped = None;
    let (lo, hi) = (
        settings.start.min(settings.end),
        settings.start.max(settings.end),
    );
    while points.len() < settings.max_points {
        let predicted = &y + &t * step;
        let t_pred = t.clone();
        let aug_res = |z: &DVector<f64>| {
            let mut r = DVector::zeros(n + 1);
            r.rows_mut(0, n).copy_from(&residual(z));
            r[n] = t_pred.dot(&(z - &predicted));
            r
        };
        let aug_jac = |z: &DVector<f64>| {
            let mut a = DMatrix::zeros(n + 1, n + 1);
            a.view_mut((0, 0), (n, n + 1)).copy_from(&jac(z));
            a.set_row(n, &t_pred.transpose());
            a
        };
        let outcome = chord(
            aug_res,
            aug_jac,
            &predicted,
            settings.corrector_tolerance,
            settings.corrector_iterations,
        )
        .and_then(|(z, iters, aug)| {
            // The tangent from the corrector's last Jacobian (close enough for a predictor).
            let tz = tangent(&aug.rows(0, n).into_owned(), &t)?;
            // Reject steps that turn the tangent too far: they may jump between branches.
            (tz.dot(&t) > 0.95).then_some((z, tz, iters))
        });
        match outcome {
            Some((z, tz, iters)) => {
                y = z;
                t = tz;
                points.push(point(&y, &t));
                let amax = y.rows(0, n).amax();
                if amax > 2.0 {
                    // Rescale: keep scaled displacements of order one.
                    x_ref.set(x_ref.get() * amax);
                    y.rows_mut(0, n).scale_mut(1.0 / amax);
                    t.rows_mut(0, n).scale_mut(1.0 / amax);
                    t.normalize_mut();
                }
                step = if iters <= 3 {
                    (step * 1.5).min(settings.max_step)
                } else if iters > 6 {
                    step * 0.7
                } else {
                    step
                };
                let lam = y[n] * l_ref;
                if lam > hi + 1e-12 * hi.abs().max(1.0) || lam < lo - 1e-12 * lo.abs().max(1.0) {
                    break;
                }
                // A closed loop (an isola, or two branches joined at pitchforks): stop when back
                // at the start.
                if points.len() > 10 {
                    let first = &points[0].solution;
                    let here = &points[points.len() - 1].solution;
                    let dx = (&here.coeffs - &first.coeffs).norm() / x_ref.get();
                    let dl = (here.param - first.param) / l_ref;
                    if (dx * dx + dl * dl).sqrt() < 0.5 * step.max(settings.step) {
                        stopped = Some(StopReason::ClosedLoop { at: here.param });
                        break;
                    }
                }
            }
            None => {
                step *= 0.5;
                if step < settings.min_step {
                    stopped = Some(StopReason::StepTooSmall {
                        min_step: settings.min_step,
                        at: y[n] * l_ref,
                    });
                    break;
                }
            }
        }
    }
    // Land the last point exactly on the end value when the final step overshot it.
    if stopped.is_none() && points.len() >= 2 {
        let k = points.len() - 1;
        let (a, b) = (&points[k - 1].solution, &points[k].solution);
        if (a.param - settings.end) * (b.param - settings.end) < 0.0 {
            let s = (settings.end - a.param) / (b.param - a.param);
            let guess = &a.coeffs + (&b.coeffs - &a.coeffs) * s;
            let sys = family.system(settings.end);
            if let Ok((c, _)) = hb.solve(&sys, &guess) {
                let tangent_param = points[k].tangent_param;
                points[k] = BranchPoint {
                    solution: HbSolution {
                        omega: sys.omega(),
                        param: settings.end,
                        coeffs: c,
                        harmonics: hb.harmonics,
                    },
                    tangent_param,
                    max_multiplier: None,
                };
            }
        }
    }
    if points.len() >= settings.max_points {
        stopped = Some(StopReason::PointLimit(settings.max_points));
    }
    let folds = find_folds(&points);
    Ok(Branch {
        points,
        folds,
        harmonics: hb.harmonics,
        stopped: stopped.into_iter().collect(),
        breaks: vec![],
    })
}

/// Folds: where the parameter component of the tangent changes sign; located by a quadratic
/// through the three points around the extremum of the parameter.
pub fn find_folds(points: &[BranchPoint]) -> Vec<Fold> {
    let mut folds = Vec::new();
    for i in 1..points.len() {
        let (a, b) = (points[i - 1].tangent_param, points[i].tangent_param);
        if a * b < 0.0 {
            // The extremum of λ is at i−1 or i; fit through the neighbours of the larger excursion.
            let p = |k: usize| points[k].solution.param;
            let k = if i + 1 < points.len() && (a > 0.0) == (p(i) > p(i - 1)) {
                i
            } else {
                i - 1
            };
            let k = k.clamp(1, points.len().saturating_sub(2).max(1));
            let param = if k + 1 < points.len() {
                quadratic_extremum(points, k).unwrap_or(p(k))
            } else {
                p(k)
            };
            folds.push(Fold { index: k, param });
        }
    }
    folds
}

/// Extremum of λ over arclength through points k−1, k, k+1 (chord lengths of the coefficients
/// and λ approximate arclength).
fn quadratic_extremum(points: &[BranchPoint], k: usize) -> Option<f64> {
    let dist = |a: &BranchPoint, b: &BranchPoint| {
        let dx =
            (&a.solution.coeffs - &b.solution.coeffs).norm() / a.solution.coeffs.amax().max(1e-12);
        let dl = a.solution.param - b.solution.param;
        (dx * dx + dl * dl).sqrt()
    };
    let (s0, s1) = (0.0, dist(&points[k - 1], &points[k]));
    let s2 = s1 + dist(&points[k], &points[k + 1]);
    let (l0, l1, l2) = (
        points[k - 1].solution.param,
        points[k].solution.param,
        points[k + 1].solution.param,
    );
    // Lagrange quadratic λ(s); vertex where dλ/ds = 0.
    let d1 = (l1 - l0) / (s1 - s0);
    let d2 = (l2 - l1) / (s2 - s1);
    let c2 = (d2 - d1) / (s2 - s0);
    if c2.abs() < 1e-300 {
        return None;
    }
    let sv = 0.5 * (s0 + s1) - d1 / (2.0 * c2);
    if !(s0..=s2).contains(&sv) {
        return None;
    }
    Some(l0 + d1 * (sv - s0) + c2 * (sv - s0) * (sv - s1))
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
