//! What a slow up-sweep and down-sweep of the parameter would follow on a branch with folds,
//! and where they jump.

use super::continuation::Branch;

/// A jump of a sweep from one stable part of the branch to another.
#[derive(Clone, Debug, PartialEq)]
pub struct Jump {
    /// Parameter value where the jump happens (the fold).
    pub param: f64,
    /// Branch index the sweep leaves.
    pub from: usize,
    /// Branch index the sweep lands on.
    pub to: usize,
    /// Whether the branch folds back here (a saddle-node); otherwise it continues but loses
    /// stability (a secondary bifurcation: the sweep leaves for a branch not continued here).
    pub at_fold: bool,
}

/// The path of one sweep: branch indices in the order visited, and its jumps.
#[derive(Clone, Debug, PartialEq)]
pub struct Sweep {
    /// Branch point indices, in sweep order.
    pub path: Vec<usize>,
    /// Jumps.
    pub jumps: Vec<Jump>,
}

/// The sweep's view of a branch: parameter values, stability, direction and the response
/// measure.
struct Sweeper<'a, M: Fn(usize) -> f64> {
    branch: &'a Branch,
    up: bool,
    measure: M,
}

impl<M: Fn(usize) -> f64> Sweeper<'_, M> {
    fn p(&self, i: usize) -> f64 {
        self.branch.points[i].solution.param
    }

    fn stable(&self, i: usize) -> bool {
        self.branch.points[i].stable().unwrap_or(true)
    }

    fn forward(&self, a: f64, b: f64) -> bool {
        if self.up {
            b > a
        } else {
            b < a
        }
    }

    /// Points in sweep order of their parameter.
    fn order(&self) -> Vec<usize> {
        let mut order: Vec<usize> = (0..self.branch.points.len()).collect();
        order.sort_by(|&a, &b| self.p(a).total_cmp(&self.p(b)));
        if !self.up {
            order.reverse();
        }
        order
    }

    /// The first stable point; where several branches start at the same parameter value, the
    /// one of smallest response (the state reached from rest).
    fn start(&self, order: &[usize], span: f64) -> Option<usize> {
        let lead = *order.iter().find(|&&i| self.stable(i))?;
        order
            .iter()
            .copied()
            .filter(|&i| self.stable(i) && (self.p(i) - self.p(lead)).abs() <= 1e-9 * span)
            .min_by(|&a, &b| (self.measure)(a).total_cmp(&(self.measure)(b)))
    }

    /// The linked neighbour of `cur` that moves the parameter forward on a stable point.
    fn next_on_branch(&self, cur: usize) -> Option<usize> {
        let n = self.branch.points.len();
        [cur.wrapping_sub(1), cur + 1]
            .into_iter()
            .filter(|&j| {
                j < n
                    && self.branch.linked(cur, j)
                    && self.forward(self.p(cur), self.p(j))
                    && self.stable(j)
            })
            .min_by(|&a, &b| {
                (self.p(a) - self.p(cur))
                    .abs()
                    .total_cmp(&(self.p(b) - self.p(cur)).abs())
            })
    }

    /// Response distance from `cur`.
    fn gap(&self, cur: usize, j: usize) -> f64 {
        ((self.measure)(j) - (self.measure)(cur)).abs()
    }

    /// Where the sweep lands after leaving `cur`: the stable point just beyond at the nearest
    /// parameter value; among those within one step of it, the closest in response.
    fn landing(&self, cur: usize, path: &[usize]) -> Option<usize> {
        let here = self.p(cur);
        let ahead =
            |j: &usize| self.stable(*j) && self.forward(here, self.p(*j)) && !path.contains(j);
        let n = self.branch.points.len();
        let nearest = (0..n).filter(ahead).min_by(|&a, &b| {
            let (da, db) = ((self.p(a) - here).abs(), (self.p(b) - here).abs());
            da.total_cmp(&db)
                .then(self.gap(cur, a).total_cmp(&self.gap(cur, b)))
        })?;
        let tol = (self.p(nearest) - here).abs() * 1.5 + 1e-12;
        (0..n)
            .filter(ahead)
            .filter(|&j| (self.p(j) - here).abs() <= tol)
            .min_by(|&a, &b| self.gap(cur, a).total_cmp(&self.gap(cur, b)))
            .or(Some(nearest))
    }

    /// Whether the branch goes on, unstable, past `cur` (a secondary bifurcation, not a fold).
    fn continues_unstable(&self, cur: usize, path: &[usize]) -> bool {
        let n = self.branch.points.len();
        [cur.wrapping_sub(1), cur + 1].into_iter().any(|j| {
            j < n
                && self.branch.linked(cur, j)
                && self.forward(self.p(cur), self.p(j))
                && !self.stable(j)
                && !path.contains(&j)
        })
    }
}

/// Sweeps the parameter up (`up = true`) or down along stable points. Where the branch folds
/// back (or turns unstable) the sweep jumps to the stable point at the nearest parameter
/// value beyond the fold, on the part of the branch the sweep has not yet passed, choosing the
/// response closest to the one it leaves (by `measure`). Stability must have been computed.
pub fn sweep(branch: &Branch, up: bool, measure: impl Fn(usize) -> f64) -> Sweep {
    let sw = Sweeper {
        branch,
        up,
        measure,
    };
    let order = sw.order();
    let empty = Sweep {
        path: vec![],
        jumps: vec![],
    };
    let Some((&lo, &hi)) = order.first().zip(order.last()) else {
        return empty;
    };
    let range = (sw.p(lo) - sw.p(hi)).abs();
    let Some(first) = sw.start(&order, range.max(1e-300)) else {
        return empty;
    };
    let (mut path, mut jumps, mut cur) = (vec![first], vec![], first);
    loop {
        if let Some(j) = sw.next_on_branch(cur) {
            if path.contains(&j) {
                break;
            }
            path.push(j);
            cur = j;
            continue;
        }
        // Fold or loss of stability: land on the closest-in-response stable point just beyond.
        let Some(landing) = sw.landing(cur, &path) else {
            break;
        };
        let (here, unstable_on) = (sw.p(cur), sw.continues_unstable(cur, &path));
        // A loss of stability over less than 0.1 % of the range and back onto the same branch
        // (multipliers within round-off of 1 next to a bifurcation) is passed over, not reported.
        let branch_of = |i: usize| branch.breaks.iter().filter(|&&b| b <= i).count();
        let blip = unstable_on
            && branch_of(landing) == branch_of(cur)
            && (sw.p(landing) - here).abs() < 1e-3 * range;
        if !blip {
            jumps.push(Jump {
                param: here,
                from: cur,
                to: landing,
                at_fold: !unstable_on,
            });
        }
        path.push(landing);
        cur = landing;
    }
    Sweep { path, jumps }
}
