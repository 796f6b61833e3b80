//! The set of branches of a curve over a parameter range, assembled from continuation runs:
//! the branch from the start value, the one from the end value where that is another branch,
//! and a branch through any further state (a sweep's landing, a seed), each cut where it runs
//! onto a branch already known; then every point's critical Floquet multiplier.
//!
//! Which states to start from is the caller's (its plant knows how to solve at an end value,
//! and where a bistable sensor's other well lies); what is assembled from them is generic.

use super::continuation::{continue_branch, Branch, Family, StepControl, StopReason};
use super::{HarmonicBalance, HbError, HbSolution, Oscillator};
use nalgebra::Complex;
use rayon::prelude::*;

/// The numerical settings of an assembly: the range, the continuation's step control and when
/// a state counts as lying on a known branch.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Assembly {
    /// Start value of the parameter.
    pub from: f64,
    /// End value of the parameter (may be below `from`).
    pub to: f64,
    /// Step control of every continuation run.
    pub control: StepControl,
    /// A state lies on a known branch within this distance, relative to its largest
    /// coefficient (see [`on_branch`]).
    pub known_branch: f64,
}

impl Assembly {
    /// The range as `(low, high)`.
    pub fn bounds(&self) -> (f64, f64) {
        (self.from.min(self.to), self.from.max(self.to))
    }
}

/// Whether `sol` lies on `branch`: on a linked segment whose parameter values bracket its own,
/// within `tol` (relative to its largest coefficient) of the interpolated point.
pub fn on_branch(branch: &Branch, sol: &HbSolution, tol: f64) -> bool {
    (1..branch.points.len()).any(|i| branch.segment_distance(i, sol).is_some_and(|d| d < tol))
}

/// `new` up to (and including) its first point on `known`: a branch that runs onto a known
/// one is cut there (its last point is the junction). `None` when it starts on it (a
/// duplicate).
pub fn trim_known(new: Branch, known: &Branch, tol: f64) -> Option<Branch> {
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

/// The runs from the state `seed` down to the low end and up to the high end of the range,
/// in parallel (`None` where the seed sits at that end or continuation fails).
fn runs_from<F: Family>(
    hb: &HarmonicBalance,
    family: &F,
    a: &Assembly,
    seed: &HbSolution,
) -> (Option<Branch>, Option<Branch>) {
    let (lo, hi) = a.bounds();
    let run = |end: f64| {
        if (end - seed.param).abs() <= 1e-9 * (hi - lo) {
            return None;
        }
        continue_branch(hb, family, &seed.coeffs, a.control.run(seed.param, end)).ok()
    };
    rayon::join(|| run(lo), || run(hi))
}

/// The down run reversed and joined to the up run, or whichever of them there is.
fn joined(down: Option<Branch>, up: Option<Branch>) -> Option<Branch> {
    match (down, up) {
        (Some(d), Some(u)) => Some(d.reversed().extended(u)),
        (Some(b), None) | (None, Some(b)) => Some(b),
        (None, None) => None,
    }
}

/// Continues the state `seed` both ways to the ends of the range as one branch, cut where it
/// runs onto `known`. `None` where it is already known or continuation fails.
pub fn continue_seed<F: Family>(
    hb: &HarmonicBalance,
    family: &F,
    a: &Assembly,
    seed: &HbSolution,
    known: &Branch,
) -> Option<Branch> {
    let trim = |b: Option<Branch>| b.and_then(|b| trim_known(b, known, a.known_branch));
    let (down, up) = runs_from(hb, family, a, seed);
    joined(trim(down), trim(up))
}

/// The branch continued from `first` (a solution at `a.from`) to `a.to`, joined by the branch
/// continued back from `last` (a solution at `a.to`, if there is one) where `last` is not on
/// the forward branch, cut where it runs onto it. An error only when the forward run fails.
pub fn continue_both_ends<F: Family>(
    hb: &HarmonicBalance,
    family: &F,
    a: &Assembly,
    first: &HbSolution,
    last: Option<&HbSolution>,
) -> Result<Branch, HbError> {
    let forward = continue_branch(hb, family, &first.coeffs, a.control.run(a.from, a.to))?;
    let Some(last) = last.filter(|l| !on_branch(&forward, l, a.known_branch)) else {
        return Ok(forward);
    };
    let back = continue_branch(hb, family, &last.coeffs, a.control.run(a.to, a.from))
        .ok()
        .and_then(|b| trim_known(b, &forward, a.known_branch));
    Ok(Branch::join(std::iter::once(forward).chain(back).collect()))
}

/// The critical Floquet multiplier `multiplier(system, solution)` of every point of `branch`,
/// in parallel.
pub fn add_stability<F: Family>(
    branch: &mut Branch,
    family: &F,
    multiplier: impl Fn(&F::Sys, &HbSolution) -> Complex<f64> + Sync,
) {
    branch.points.par_iter_mut().for_each(|p| {
        let sys = family.system(p.solution.param);
        p.multiplier = Some(multiplier(&sys, &p.solution));
    });
}

/// Where and how hard to look for detached branches (isolas): states on none of the branches
/// continued from the range's ends, which a sweep from rest never reaches but a disturbance
/// can.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DetachedSearch {
    /// Parameter values probed (0: no search); log-spaced over a positive range wider than a
    /// factor 4, else evenly spaced.
    pub probes: usize,
    /// Factors by which the oscillating harmonics of the known state at a probe are scaled to
    /// make Newton's starting guesses (the constant terms are kept).
    pub scales: [f64; 2],
}

impl DetachedSearch {
    /// The probed parameter values over `a`'s range.
    pub fn values(&self, a: &Assembly) -> Vec<f64> {
        let (lo, hi) = a.bounds();
        let n = self.probes;
        if n == 0 || hi <= lo {
            return vec![];
        }
        let frac = |k: usize| (k as f64 + 0.5) / n as f64;
        if lo > 0.0 && hi > 4.0 * lo {
            (0..n).map(|k| lo * (hi / lo).powf(frac(k))).collect()
        } else {
            (0..n).map(|k| lo + (hi - lo) * frac(k)).collect()
        }
    }
}

/// The states off `known` that Newton reaches from amplified known states: at each probe
/// value of `search`, the point of `known` nearest in the parameter with its oscillating
/// harmonics scaled by each factor, solved at that point's parameter. In probe order; one
/// state may appear more than once.
pub fn detached_states<F: Family>(
    hb: &HarmonicBalance,
    family: &F,
    a: &Assembly,
    known: &Branch,
    search: &DetachedSearch,
) -> Vec<HbSolution> {
    let m = hb.per_dof();
    let starts: Vec<(&HbSolution, f64)> = search
        .values(a)
        .into_iter()
        .filter_map(|v| {
            known
                .points
                .iter()
                .map(|p| &p.solution)
                .min_by(|x, y| (x.param - v).abs().total_cmp(&(y.param - v).abs()))
        })
        .flat_map(|s| search.scales.iter().map(move |&k| (s, k)))
        .collect();
    let solved: Vec<Option<HbSolution>> = starts
        .par_iter()
        .map(|&(s, scale)| {
            let mut guess = s.coeffs.clone();
            for (j, c) in guess.iter_mut().enumerate() {
                if j % m != 0 {
                    *c *= scale;
                }
            }
            let sys = family.system(s.param);
            let (coeffs, _) = hb.solve(&sys, &guess).ok()?;
            let sol = HbSolution {
                omega: sys.omega(),
                param: s.param,
                coeffs,
                harmonics: hb.harmonics,
            };
            let finite = sol.coeffs.iter().all(|c| c.is_finite());
            (finite && !on_branch(known, &sol, a.known_branch)).then_some(sol)
        })
        .collect();
    solved.into_iter().flatten().collect()
}

/// A branch found by [`continue_detached`].
#[derive(Clone, Debug)]
pub struct Detached {
    /// The branch.
    pub branch: Branch,
    /// Whether it closes on itself (an isola).
    pub closed: bool,
}

/// The detached branches through `seeds` (from [`detached_states`]), each continued until it
/// closes on itself (an isola: the run the other way is dropped) or both ways to the range's ends, and
/// cut where it runs onto `known` or an earlier one. A seed on a branch already found is
/// skipped.
pub fn continue_detached<F: Family>(
    hb: &HarmonicBalance,
    family: &F,
    a: &Assembly,
    seeds: &[HbSolution],
    known: &Branch,
) -> Vec<Detached> {
    let mut found: Vec<Detached> = vec![];
    for seed in seeds {
        let known_all = |sol: &HbSolution| {
            on_branch(known, sol, a.known_branch)
                || found
                    .iter()
                    .any(|d| on_branch(&d.branch, sol, a.known_branch))
        };
        if known_all(seed) {
            continue;
        }
        let closes = |b: &Branch| {
            b.stopped
                .iter()
                .any(|s| matches!(s, StopReason::ClosedLoop { .. }))
        };
        // A down run that closes on itself is the whole isola; the up run is then dropped.
        let branch = match runs_from(hb, family, a, seed) {
            (Some(d), _) if closes(&d) => Some(d),
            (down, up) => joined(down, up),
        };
        let trimmed = branch
            .and_then(|b| trim_known(b, known, a.known_branch))
            .and_then(|b| {
                found
                    .iter()
                    .try_fold(b, |b, f| trim_known(b, &f.branch, a.known_branch))
            });
        if let Some(mut b) = trimmed {
            let closed = closes(&b);
            b.stopped
                .retain(|s| !matches!(s, StopReason::ClosedLoop { .. }));
            found.push(Detached { branch: b, closed });
        }
    }
    found
}
