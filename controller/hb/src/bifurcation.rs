//! What happens along a branch once its stability is known: folds told apart from
//! bifurcations by the Floquet multiplier that leaves the unit circle and by the parameter's
//! tangent component, each event located on the branch (regula falsi, see
//! [`locate_between`]).
//!
//! - The tangent's parameter component changes sign: a **fold** (saddle-node; a real
//!   multiplier passes through +1 there). A stability change within two points of a fold, by a
//!   real multiplier near +1, is that fold seen one continuation step early or late.
//! - Stability changes without a fold: a real multiplier through +1 is a **branch point**
//!   (in these symmetric plants a symmetry-breaking pitchfork), through −1 a **period
//!   doubling**, a complex pair a **Neimark–Sacker** (torus) bifurcation.

use super::continuation::{locate_between, Branch, Family};
use super::stability::MARGIN;
use super::{HarmonicBalance, HbSolution};
use nalgebra::Complex;
use rayon::prelude::*;

/// The kind of an event on a branch.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Kind {
    /// Fold (saddle-node, limit point): the branch turns back in the parameter.
    Fold,
    /// A real multiplier through +1 without a fold: a branch point (symmetry-breaking
    /// pitchfork), where another branch of periodic states crosses.
    BranchPoint,
    /// A real multiplier through −1: period doubling (a subharmonic state is born).
    PeriodDoubling,
    /// A complex pair of multipliers through the unit circle: Neimark–Sacker (the motion
    /// becomes quasi-periodic).
    NeimarkSacker,
}

impl Kind {
    /// A short name for notes.
    pub fn name(self) -> &'static str {
        match self {
            Kind::Fold => "fold",
            Kind::BranchPoint => "branch point",
            Kind::PeriodDoubling => "period doubling",
            Kind::NeimarkSacker => "Neimark–Sacker bifurcation",
        }
    }

    /// What it means, for the note that reports the event.
    pub fn meaning(self) -> &'static str {
        match self {
            Kind::Fold => "saddle-node: the branch turns back",
            Kind::BranchPoint => {
                "a real multiplier through +1 without a fold: a symmetry-breaking pitchfork"
            }
            Kind::PeriodDoubling => "a multiplier through −1",
            Kind::NeimarkSacker => "a complex pair of multipliers through the unit circle",
        }
    }

    /// The kind of crossing of multiplier `mu` (on the unstable side), not at a fold.
    pub fn of_crossing(mu: Complex<f64>) -> Kind {
        if mu.im.abs() > 1e-6 * mu.norm() {
            Kind::NeimarkSacker
        } else if mu.re < 0.0 {
            Kind::PeriodDoubling
        } else {
            Kind::BranchPoint
        }
    }
}

/// One located event of a branch.
#[derive(Clone, Debug, PartialEq)]
pub struct Bifurcation {
    /// What it is.
    pub kind: Kind,
    /// Parameter value (located on the branch, see [`locate_between`]).
    pub param: f64,
    /// The linked branch points on either side, in branch order.
    pub between: (usize, usize),
    /// The solution at the event.
    pub solution: HbSolution,
    /// The critical multiplier on the unstable side (for folds: of the nearer unstable point,
    /// if one is).
    pub multiplier: Option<Complex<f64>>,
}

/// Whether multiplier `mu` is real and positive (a crossing through +1).
fn through_plus_one(mu: Complex<f64>) -> bool {
    mu.re > 0.0 && mu.im.abs() <= 1e-6 * mu.norm()
}

/// Which part of a branch [`classify`] looks at, and when an event is a junction.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Scope {
    /// Points before this index were classified already (branches joined earlier).
    pub from: usize,
    /// An event of a later branch (of those joined in the branch) that lies on an earlier one
    /// within this distance (relative) is where the two meet — the earlier branch's branch
    /// point, seen from the branch that leaves it — and is left out.
    pub join_tolerance: f64,
}

/// The located events of `branch` (stability computed) from `scope.from` on, in branch order.
/// `multiplier` gives the critical Floquet multiplier of a solution.
pub fn classify<F: Family>(
    hb: &HarmonicBalance,
    family: &F,
    branch: &Branch,
    multiplier: impl Fn(&HbSolution) -> Complex<f64> + Sync,
    scope: Scope,
) -> Vec<Bifurcation> {
    let mut events = fold_events(branch, scope.from);
    events.extend(stability_events(hb, family, branch, multiplier, scope.from));
    let pts = &branch.points;
    let branch_of = |i: usize| branch.breaks.iter().filter(|&&b| b <= i).count();
    events.retain(|e| {
        let own = branch_of(e.between.0);
        !(1..pts.len()).any(|k| {
            branch_of(k) < own
                && branch
                    .segment_distance(k, &e.solution)
                    .is_some_and(|d| d < scope.join_tolerance)
        })
    });
    events.sort_by_key(|e| e.between.0);
    events
}

/// The branch's located folds from point `from` on, as events.
fn fold_events(branch: &Branch, from: usize) -> Vec<Bifurcation> {
    let pts = &branch.points;
    branch
        .folds
        .iter()
        .filter(|f| f.after > from)
        .map(|f| {
            let i = f.after;
            let unstable = [i - 1, i]
                .into_iter()
                .find(|&k| pts[k].stable() == Some(false));
            Bifurcation {
                kind: Kind::Fold,
                param: f.param,
                between: (i - 1, i),
                solution: f.solution.clone(),
                multiplier: unstable.and_then(|k| pts[k].multiplier),
            }
        })
        .collect()
}

/// Changes of stability from point `from` on that are not a fold seen a step early or late,
/// each located on the branch (in parallel) and named by the multiplier at the crossing.
fn stability_events<F: Family>(
    hb: &HarmonicBalance,
    family: &F,
    branch: &Branch,
    multiplier: impl Fn(&HbSolution) -> Complex<f64> + Sync,
    from: usize,
) -> Vec<Bifurcation> {
    let pts = &branch.points;
    let linked = |i: usize| i >= 1 && branch.linked(i - 1, i);
    // Whether segment `i` is within two points of a fold on the same branch.
    let near_fold = |i: usize| {
        branch.folds.iter().any(|f| {
            let (lo, hi) = (f.after.min(i), f.after.max(i));
            hi - lo <= 2 && (lo + 1..=hi).all(linked)
        })
    };
    // The segments where stability changes, with the multiplier of their unstable end.
    let changes: Vec<(usize, Complex<f64>)> = (from.max(1)..pts.len())
        .filter(|&i| linked(i))
        .filter_map(|i| {
            let (sa, sb) = (pts[i - 1].stable()?, pts[i].stable()?);
            if sa == sb {
                return None;
            }
            let unstable = if sa { &pts[i] } else { &pts[i - 1] };
            let mu = unstable.multiplier.expect("stability was computed");
            (!(through_plus_one(mu) && near_fold(i))).then_some((i, mu))
        })
        .collect();
    changes
        .into_par_iter()
        .map(|(i, mu)| {
            let (a, b) = (&pts[i - 1].solution, &pts[i].solution);
            // Positive where stable (a NaN multiplier counts as unstable).
            let margin = |s: &HbSolution, _: f64| 1.0 + MARGIN - multiplier(s).norm();
            let located = locate_between(hb, family, (a, b), margin, 1e-8);
            // The multiplier at the located crossing (|μ| ≈ 1) names it; the neighbour's
            // otherwise.
            let (solution, mu) = match located {
                Some(s) => {
                    let m = multiplier(&s);
                    (s, if m.norm().is_finite() { m } else { mu })
                }
                None => (b.clone(), mu),
            };
            Bifurcation {
                kind: Kind::of_crossing(mu),
                param: solution.param,
                between: (i - 1, i),
                solution,
                multiplier: Some(mu),
            }
        })
        .collect()
}
