//! A walk along an active limit's boundary, for two tuned gains: where the optimum lies far
//! along a limit from the point a local search stopped at, and the boundary is not smooth
//! enough for a linear model of it to hold over the distance (on the paper's car under a
//! force limit, the force jumps where windows without a periodic state open and close), the
//! ±1 % probes and the model step move by a few N/m at a time. The walk moves the gain that
//! changes the limit least (the *walk gain*) in steps relative to its interval (1 %, doubled
//! while the objective improves), predicts the other gain (the *corrector*) along the
//! boundary's tangent, and puts every step back on the boundary by a search in the corrector
//! alone ([`super::to_boundary`] between a feasible and an infeasible point), so that each
//! point stands on its own and a jump in the boundary costs a few evaluations, not the walk.

use super::{improves, probe_slopes, to_boundary, Log, Result};
use crate::tune::evaluate::{Evaluation, Evaluator};
use crate::tune::{Gains, Limit, Probe, TuneSpec};
use std::sync::Arc;

/// A limit counts as active, and the walk applies, when its ratio is at least this.
const ACTIVE: f64 = 0.99;

/// The walk's first step, relative to the walk gain's interval; later ones double it.
const FIRST_STEP: f64 = 0.01;

/// Most steps of one walk.
const WALK_STEPS: usize = 6;

/// Most moves of the corrector away from the predicted point while looking for the other
/// side of the boundary (each doubling the move).
const BRACKET_STEPS: usize = 3;

/// The boundary's local geometry at a point, from its probes.
struct Tangent {
    /// The gain walked along the boundary and the corrector (indices into a gain vector).
    walk: usize,
    corrector: usize,
    /// The binding limit that is walked along and its value.
    limit: (Limit, f64),
    /// Its slope in the corrector (limit units per gain unit).
    limit_slope: f64,
    /// The corrector's change per unit change of the walk gain along the boundary.
    dc_dw: f64,
    /// The sign of the walk gain's move that lowers the objective along the boundary.
    direction: f64,
}

/// The tangent of the binding limit's boundary at `x` from its near probes; `None` unless two
/// gains are tuned, `x` is feasible with a limit active, and the probes give finite slopes.
fn tangent(spec: &TuneSpec, x: &Evaluation, probes: &[Probe]) -> Option<Tangent> {
    if spec.free.len() != 2 || !x.feasible(spec) {
        return None;
    }
    let (ratio, Some(limit)) = x.limit_ratio(spec) else {
        return None;
    };
    let k = spec.limits.iter().position(|l| l.0 == limit)?;
    if ratio < ACTIVE {
        return None;
    }
    let slopes = probe_slopes(spec, x, probes)?;
    let span = |i: usize| spec.bounds[i].1 - spec.bounds[i].0;
    // The corrector is the gain that moves the limit most over its interval.
    let reach = |s: &(usize, f64, Vec<f64>)| (s.2[k] * span(s.0)).abs();
    let (c, w) = if reach(&slopes[0]) >= reach(&slopes[1]) {
        (&slopes[0], &slopes[1])
    } else {
        (&slopes[1], &slopes[0])
    };
    let limit_slope = c.2[k];
    if !(limit_slope.is_finite() && limit_slope != 0.0 && w.2[k].is_finite()) {
        return None;
    }
    let dc_dw = -w.2[k] / limit_slope;
    let along = w.1 + c.1 * dc_dw;
    if !along.is_finite() || along == 0.0 {
        return None;
    }
    Some(Tangent {
        walk: w.0,
        corrector: c.0,
        limit: spec.limits[k],
        limit_slope,
        dc_dw,
        direction: -along.signum(),
    })
}

/// The walk from `x` (see the module documentation): the last point that improved on the one
/// before it, or `None` when the first step does not improve on `x`.
pub(super) fn follow_boundary(
    spec: &TuneSpec,
    ev: &Evaluator<'_>,
    x: &Arc<Evaluation>,
    probes: &[Probe],
    log: &mut Log,
) -> Result<Option<Arc<Evaluation>>> {
    let Some(mut t) = tangent(spec, x, probes) else {
        return Ok(None);
    };
    let (lo, hi) = spec.bounds[t.walk];
    let mut h = FIRST_STEP * (hi - lo);
    let mut here = x.clone();
    let mut found = None;
    for _ in 0..WALK_STEPS {
        if log.budget == 0 {
            break;
        }
        let mut g = here.gains;
        let w = (g[t.walk] + t.direction * h).clamp(lo, hi);
        if w == g[t.walk] {
            break;
        }
        g[t.corrector] += t.dc_dw * (w - g[t.walk]);
        g[t.walk] = w;
        let Some(e) = on_boundary(spec, ev, g, &t, log)? else {
            break;
        };
        if !improves(spec, &here, &e) {
            break;
        }
        // The secant of the last two boundary points: the tangent where the boundary bends.
        let secant = (e.gains[t.corrector] - here.gains[t.corrector])
            / (e.gains[t.walk] - here.gains[t.walk]);
        if secant.is_finite() {
            t.dc_dw = secant;
        }
        (here, h) = (e.clone(), 2.0 * h);
        found = Some(e);
    }
    if found.is_some() {
        log.boundary_walks += 1;
    }
    Ok(found)
}

/// The feasible point next to the boundary at the walk gain of `g`: from `g`, the corrector is
/// moved toward the limit while `g` is feasible (away from it while not) until the other side
/// is found, then [`to_boundary`] between the two. `None` when no feasible point is found.
fn on_boundary(
    spec: &TuneSpec,
    ev: &Evaluator<'_>,
    mut g: Gains,
    t: &Tangent,
    log: &mut Log,
) -> Result<Option<Arc<Evaluation>>> {
    let c = t.corrector;
    let (lo, hi) = spec.bounds[c];
    g[c] = g[c].clamp(lo, hi);
    let first = ev.evaluate(&g)?;
    log.budget = log.budget.saturating_sub(1);
    // The corrector's move the walked limit's linear model asks for, at least 0.1 % of its
    // interval.
    let (limit, value) = t.limit;
    let ratio = first.limit_value(limit) / value;
    let gap = if first.stable && ratio.is_finite() {
        ((1.0 - ratio) * value / t.limit_slope).abs()
    } else {
        0.0
    };
    let toward_limit = t.limit_slope.signum();
    let feasible = first.feasible(spec);
    let sign = if feasible {
        toward_limit
    } else {
        -toward_limit
    };
    let mut step = (1.5 * gap).max(1e-3 * (hi - lo));
    let (mut inside, mut outside) = if feasible {
        (Some((0.0, first.clone())), None)
    } else {
        (None, Some((0.0, first.clone())))
    };
    let d: Gains = {
        let mut d = [0.0; 2];
        d[c] = sign;
        d
    };
    for _ in 0..BRACKET_STEPS {
        if log.budget == 0 || (inside.is_some() && outside.is_some()) {
            break;
        }
        let mut p = g;
        p[c] = (g[c] + sign * step).clamp(lo, hi);
        if p[c] == g[c] {
            break;
        }
        let e = ev.evaluate(&p)?;
        log.budget = log.budget.saturating_sub(1);
        let s = (p[c] - g[c]) * sign;
        if e.feasible(spec) {
            inside = Some((s, e));
            if !feasible {
                break;
            }
        } else {
            outside = Some((s, e));
        }
        step *= 2.0;
    }
    match (inside, outside) {
        (Some(a), Some(b)) => Ok(Some(to_boundary(spec, ev, &first, d, a, b, log)?)),
        (Some((_, a)), None) => Ok(Some(a)),
        _ => Ok(None),
    }
}
