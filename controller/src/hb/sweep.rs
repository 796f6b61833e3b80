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

/// Sweeps the parameter up (`up = true`) or down along stable points. Where the branch folds
/// back (or turns unstable) the sweep jumps to the stable point at the nearest parameter
/// value beyond the fold, on the part of the branch the sweep has not yet passed, choosing the
/// response closest to the one it leaves (by `measure`). Stability must have been computed.
pub fn sweep(branch: &Branch, up: bool, measure: impl Fn(usize) -> f64) -> Sweep {
    let pts = &branch.points;
    let p = |i: usize| pts[i].solution.param;
    let stable = |i: usize| pts[i].stable().unwrap_or(true);
    let forward = |a: f64, b: f64| if up { b > a } else { b < a };
    let n = pts.len();
    let linked = |a: usize, b: usize| branch.linked(a, b);
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| p(a).total_cmp(&p(b)));
    if !up {
        order.reverse();
    }
    // Start at the first stable point; where several branches start at the same parameter
    // value, on the smallest response (the state reached from rest).
    let Some(&lead) = order.iter().find(|&&i| stable(i)) else {
        return Sweep {
            path: vec![],
            jumps: vec![],
        };
    };
    let span = (p(order[0]) - p(order[n - 1])).abs().max(1e-300);
    let first = order
        .iter()
        .copied()
        .filter(|&i| stable(i) && (p(i) - p(lead)).abs() <= 1e-9 * span)
        .min_by(|&a, &b| measure(a).total_cmp(&measure(b)))
        .unwrap_or(lead);
    let mut path = vec![first];
    let mut jumps = vec![];
    let mut cur = first;
    loop {
        // Continue along the branch in whichever arclength direction moves the parameter forward.
        let next = [cur.wrapping_sub(1), cur + 1]
            .into_iter()
            .filter(|&j| j < n && linked(cur, j) && forward(p(cur), p(j)) && stable(j))
            .min_by(|&a, &b| (p(a) - p(cur)).abs().total_cmp(&(p(b) - p(cur)).abs()));
        if let Some(j) = next {
            if path.contains(&j) {
                break;
            }
            path.push(j);
            cur = j;
            continue;
        }
        // Fold or loss of stability: land on the closest-in-response stable point just beyond.
        let here = p(cur);
        let continues_unstable = [cur.wrapping_sub(1), cur + 1].into_iter().any(|j| {
            j < n && linked(cur, j) && forward(here, p(j)) && !stable(j) && !path.contains(&j)
        });
        let target = (0..n)
            .filter(|&j| stable(j) && forward(here, p(j)) && !path.contains(&j))
            .min_by(|&a, &b| {
                let da = (p(a) - here).abs();
                let db = (p(b) - here).abs();
                da.total_cmp(&db).then(
                    (measure(a) - measure(cur))
                        .abs()
                        .total_cmp(&(measure(b) - measure(cur)).abs()),
                )
            });
        let Some(first_beyond) = target else { break };
        // Among stable points within one step of the nearest, prefer the closest response.
        let tol = (p(first_beyond) - here).abs() * 1.5 + 1e-12;
        let landing = (0..n)
            .filter(|&j| {
                stable(j) && forward(here, p(j)) && (p(j) - here).abs() <= tol && !path.contains(&j)
            })
            .min_by(|&a, &b| {
                (measure(a) - measure(cur))
                    .abs()
                    .total_cmp(&(measure(b) - measure(cur)).abs())
            })
            .unwrap_or(first_beyond);
        // A loss of stability over less than 0.1 % of the range and back onto the same branch
        // (multipliers within round-off of 1 next to a bifurcation) is passed over, not reported.
        let range = (p(order[0]) - p(order[n - 1])).abs();
        let branch_of = |i: usize| branch.breaks.iter().filter(|&&b| b <= i).count();
        if !(continues_unstable
            && branch_of(landing) == branch_of(cur)
            && (p(landing) - here).abs() < 1e-3 * range)
        {
            jumps.push(Jump {
                param: here,
                from: cur,
                to: landing,
                at_fold: !continues_unstable,
            });
        }
        path.push(landing);
        cur = landing;
    }
    Sweep { path, jumps }
}
