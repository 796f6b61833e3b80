//! The search over the gains, every decision taken on the verified objective
//! ([`super::evaluate`]): a global scan of the bounded box; from each of the best few
//! scanned points, with one gain, a search toward the limit beside a better scanned neighbour
//! that breaks it, then trust-region refinement by convex (SOCP) steps; then a descent on the
//! verified objective (optimality probes, line searches along a better probe, a linear
//! program on the probes' slopes that moves along an active limit, and a walk along an active
//! limit's boundary in steps relative to the interval, [`walk`]), which restarts the
//! refinement from each better point.
//!
//! Trust region (radius relative to each gain's interval): a step is accepted when its
//! verified merit is better (limits first, then the objective); the ratio of the actual to the
//! predicted decrease enlarges the radius (> 0.75 with the step on the boundary) or shrinks it
//! (< 0.25, or a rejected step), and an accepted step whose prediction held is followed by a
//! line search. A local search ends when an accepted step inside the region moves the gains and
//! the objective by less than the tolerance, when the convex model certifies no decrease at the
//! full radius, when the radius collapses, or when a step goes against its prediction (the
//! model is unreliable there); the tuning as a whole is `converged` only when no ±1 % probe
//! is feasible and better.

use super::error::{refuse, Result, TuneError};
use super::evaluate::{better, Evaluation, Evaluator};
use super::{
    start_gains, step, Gain, Gains, Iteration, Probe, ScanPoint, StepKind, StopReason, StopTest,
    TuneSpec, Tuned,
};
use crate::config::Config;
use crate::progress::Progress;
use std::sync::Arc;

mod walk;

/// Most rounds of probes that each find a better point and restart the descent.
const PROBE_ROUNDS: usize = 12;

/// Most evaluations toward a limit's boundary at the end of a line search.
const BOUNDARY_STEPS: usize = 5;

/// The search's running record.
struct Log {
    iterations: Vec<Iteration>,
    budget: usize,
    warnings: Vec<String>,
    /// Local searches whose every model step was rejected.
    model_failures: usize,
    /// Line-search moves that improved on the verified objective.
    descents: usize,
    /// Searches from a start toward the limit beside a better scanned point that improved on
    /// it ([`toward_better_neighbour`]).
    boundary_moves: usize,
    /// Walks along an active limit's boundary that improved on their start
    /// ([`walk::follow_boundary`]).
    boundary_walks: usize,
}

impl Log {
    /// An empty record with `budget` evaluations to spend.
    fn new(budget: usize) -> Log {
        Log {
            iterations: vec![],
            budget,
            warnings: vec![],
            model_failures: 0,
            descents: 0,
            boundary_moves: 0,
            boundary_walks: 0,
        }
    }
}

/// The scan's points as the result reports them.
fn scan_points(spec: &TuneSpec, scanned: &[Arc<Evaluation>]) -> Vec<ScanPoint> {
    scanned
        .iter()
        .map(|e| ScanPoint {
            gains: e.gains,
            objective: e.objective,
            feasible: e.feasible(spec),
            windows_skipped: e.cut.is_some(),
            cut: e.cut,
        })
        .collect()
}

/// Tunes the gains of `spec` on `cfg`: scan, refine, probe (see the module documentation).
pub fn tune(spec: &TuneSpec, cfg: &Config, progress: Progress) -> Result<Tuned> {
    spec.validate(cfg)?;
    let ev = Evaluator::new(spec, cfg, progress)?;
    tune_with(spec, cfg, &ev, &[], progress)
}

/// [`tune`] with the evaluations of `ev`, which may serve several specs that differ only in
/// their limits (a trade-off front): its cache is shared. Each feasible point of `seeds` is
/// refined too (a front passes the optimum of the previous, tighter limit).
pub fn tune_with(
    spec: &TuneSpec,
    cfg: &Config,
    ev: &Evaluator<'_>,
    seeds: &[Gains],
    progress: Progress,
) -> Result<Tuned> {
    spec.validate(cfg)?;
    let start = ev.evaluate(&start_gains(cfg))?;
    if !start.stable {
        refuse!(
            "the start gains must give a stable loop: {}",
            start.reason.clone().unwrap_or_default()
        );
    }
    let mut log = Log::new(spec.max_iterations);
    let scanned = scan(spec, ev, &start, progress)?;
    let mut best = start.clone();
    for e in &scanned {
        if better(e.merit(spec), best.merit(spec)) {
            best = e.clone();
        }
    }
    let mut test = StopTest::SmallStep;
    let from = refinement_starts(spec, ev, &scanned, &start, seeds, &mut log)?;
    for (k, s) in from.into_iter().enumerate() {
        let (e, t) = refine(spec, ev, s, k, &mut log)?;
        if better(e.merit(spec), best.merit(spec)) || Arc::ptr_eq(&e, &best) {
            (best, test) = (e, t);
        }
    }
    let (best, test, optimality) = descend(spec, ev, best, test, &mut log)?;
    search_warnings(spec, &best, &start, &mut log);
    let exhausted = log.budget == 0 || test == StopTest::IterationLimit;
    if !best.feasible(spec) {
        return Err(TuneError::Refused(infeasible(
            spec,
            &*ev.complete(&best.gains)?,
        )));
    }
    if optimality.iter().any(|p| p.better) && !exhausted {
        log.warnings.push(format!("after {PROBE_ROUNDS} rounds an optimality probe is still better: the result is not a local optimum at the probes' resolution"));
    }
    Ok(Tuned {
        start,
        best,
        scan: scan_points(spec, &scanned),
        iterations: log.iterations,
        optimality,
        evaluations: ev.points(),
        responses: ev.responses(),
        stop: if exhausted {
            StopReason::IterationLimit
        } else {
            StopReason::Converged
        },
        stop_test: if exhausted {
            StopTest::IterationLimit
        } else {
            test
        },
        warnings: log.warnings,
    })
}

/// The points the refinement starts from: the scan's [`starts`], each first moved toward a
/// limit beside a better scanned neighbour ([`toward_better_neighbour`]) unless `seeds` are
/// given, then every feasible seed.
fn refinement_starts(
    spec: &TuneSpec,
    ev: &Evaluator<'_>,
    scanned: &[Arc<Evaluation>],
    start: &Arc<Evaluation>,
    seeds: &[Gains],
    log: &mut Log,
) -> Result<Vec<Arc<Evaluation>>> {
    // A start the scan cut short (the least violating point where none is feasible) is
    // measured in full: the refinement's model needs all its states.
    let mut from = starts(spec, scanned, start)
        .into_iter()
        .map(|s| match s.cut {
            Some(c) if c.scan_only() => ev.evaluate(&s.gains),
            _ => Ok(s),
        })
        .collect::<Result<Vec<_>>>()?;
    // A front's seeds (the previous limit's optimum, on a limit's boundary already) make the
    // search toward a limit from the scanned starts redundant: there it only adds evaluations.
    if seeds.is_empty() {
        from = from
            .into_iter()
            .map(|s| toward_better_neighbour(spec, ev, scanned, s, log))
            .collect::<Result<Vec<_>>>()?;
    }
    for e in ev.evaluate_all(seeds)? {
        if e.feasible(spec) {
            from.push(e);
        }
    }
    Ok(from)
}

/// The moves on the verified objective that found the result, in words.
fn moves(log: &Log) -> String {
    let mut parts = vec![];
    if log.descents > 0 || log.boundary_moves + log.boundary_walks == 0 {
        parts.push(format!("{} line-search move(s)", log.descents));
    }
    if log.boundary_moves > 0 {
        parts.push(format!(
            "{} search(es) toward a limit beside a better scanned point",
            log.boundary_moves
        ));
    }
    if log.boundary_walks > 0 {
        parts.push(format!("{} walk(s) along a limit", log.boundary_walks));
    }
    parts.join(" and ")
}

/// What the user must know about how the search went: a convex model that failed, a result
/// equal to the start.
fn search_warnings(spec: &TuneSpec, best: &Evaluation, start: &Evaluation, log: &mut Log) {
    if log.model_failures > 0 && log.descents + log.boundary_moves + log.boundary_walks > 0 {
        log.warnings.push(format!("the convex model's step was rejected in {} local search(es) (it predicted a decrease the verified objective did not show: the open loop identified at the nonlinear states is a small-signal model), and {} on the verified objective found the result{}", log.model_failures, moves(log), if matches!(spec.sampler, super::samples::Sampler::Fmu(_)) { "; with --samples fmu also check the sign of --fmu-measured and the order of --fmu-gains" } else { "" }));
    }
    if best.gains == start.gains {
        log.warnings.push(format!("no improving direction was found: the result is the start gains{}", if matches!(spec.sampler, super::samples::Sampler::Fmu(_)) { " (with --samples fmu check the sign of --fmu-measured, the order of --fmu-gains and that --fmu-force-input adds to the feedback force)" } else { "" }));
    }
}

/// The error of a search that found no point meeting every limit: the binding limit and the
/// best point found.
fn infeasible(spec: &TuneSpec, best: &Evaluation) -> String {
    let (ratio, binding) = best.limit_ratio(spec);
    let Some(l) = binding else {
        return format!(
            "no acceptable loop found within the bounds: {}",
            best.reason.clone().unwrap_or_default()
        );
    };
    let value = spec
        .limits
        .iter()
        .find(|x| x.0 == l)
        .map_or(f64::NAN, |x| x.1);
    format!("the limits cannot be met within the bounds (global scan and refinement): the binding one is --{} = {value} {}; the smallest value found is {:.4} {} at α = {:.1} N/m, δ = {:.1} N·s/m (objective {:.4} there)", l.name().replace('_', "-"), l.unit(), ratio * value, l.unit(), best.gains[0], best.gains[1], best.objective)
}

/// The scan's gain points: `spec.scan` evenly spaced values per tuned gain over its bounds
/// (the others at their start values), the grid of all combinations.
pub fn scan_gains(spec: &TuneSpec, start: &Gains) -> Vec<Gains> {
    let mut out = vec![*start];
    if spec.scan == 0 {
        return out;
    }
    let n = spec.scan;
    let value = |g: super::Gain, i: usize| {
        let (lo, hi) = spec.bounds[g.index()];
        lo + (hi - lo) * i as f64 / (n - 1) as f64
    };
    let combos = n.pow(spec.free.len() as u32);
    for c in 0..combos {
        let mut g = *start;
        let mut rest = c;
        for &gain in &spec.free {
            g[gain.index()] = value(gain, rest % n);
            rest /= n;
        }
        out.push(g);
    }
    out
}

/// Evaluates the scan in parallel; the start first.
fn scan(
    spec: &TuneSpec,
    ev: &Evaluator<'_>,
    start: &Arc<Evaluation>,
    progress: Progress,
) -> Result<Vec<Arc<Evaluation>>> {
    let gains = scan_gains(spec, &start.gains);
    let bar = progress.bar("global scan", gains.len(), "gain points");
    let out: Result<Vec<_>> = {
        use rayon::prelude::*;
        gains
            .par_iter()
            .map(|g| {
                let e = ev.evaluate_scanned(g);
                bar.inc(1);
                e
            })
            .collect()
    };
    bar.finish_and_clear();
    out
}

/// Where the refinement starts: the scan's feasible local minima (better than every
/// neighbour on the grid), best first, up to two for one gain and three for two; with none
/// feasible, as many of the local minima of the limits' violation (least violating first:
/// one corner of the box can hold a minimum of the violation that is not the way to the
/// feasible region); without a scan, the start.
fn starts(
    spec: &TuneSpec,
    scanned: &[Arc<Evaluation>],
    start: &Arc<Evaluation>,
) -> Vec<Arc<Evaluation>> {
    if scanned.len() <= 1 {
        return vec![start.clone()];
    }
    let grid = &scanned[1..];
    let local_minima = |feasible: bool| -> Vec<Arc<Evaluation>> {
        let mut m: Vec<&Arc<Evaluation>> = (0..grid.len())
            .filter(|&i| grid[i].stable && grid[i].feasible(spec) == feasible)
            .filter(|&i| {
                grid_neighbours(spec, i)
                    .into_iter()
                    .all(|j| !better(grid[j].merit(spec), grid[i].merit(spec)))
            })
            .map(|i| &grid[i])
            .collect();
        m.sort_by(|a, b| {
            a.merit(spec)
                .partial_cmp(&b.merit(spec))
                .unwrap_or(std::cmp::Ordering::Equal)
        });
        let keep = if spec.free.len() == 1 { 2 } else { 3 };
        m.into_iter().take(keep).cloned().collect()
    };
    let mut out = local_minima(true);
    if out.is_empty() {
        out = local_minima(false);
    }
    if out.is_empty() {
        let least = scanned
            .iter()
            .filter(|e| e.stable)
            .min_by(|a, b| a.merit(spec).0.total_cmp(&b.merit(spec).0));
        out.push(least.unwrap_or(start).clone());
    }
    out
}

/// The indices of grid point `i`'s neighbours on the scan's grid (the scanned points after
/// the start, in [`scan_gains`] order): one step along one free gain.
fn grid_neighbours(spec: &TuneSpec, i: usize) -> Vec<usize> {
    let n = spec.scan;
    let mut out = vec![];
    let mut stride = 1;
    for _ in &spec.free {
        let pos = (i / stride) % n;
        if pos > 0 {
            out.push(i - stride);
        }
        if pos + 1 < n {
            out.push(i + stride);
        }
        stride *= n;
    }
    out
}

/// With one tuned gain, a feasible start `s` of the refinement beside a scanned neighbour with
/// a better objective that breaks a limit: the optimum lies toward that limit's boundary,
/// which [`to_boundary`] reaches between the two (regula falsi on the limit) in fewer
/// evaluations than a descent from `s` would take to get there (α at 1500 N: 21 gain points
/// instead of 26, and 7.7149 instead of 7.7176). Returns the better of `s` and the boundary
/// point.
fn toward_better_neighbour(
    spec: &TuneSpec,
    ev: &Evaluator<'_>,
    scanned: &[Arc<Evaluation>],
    s: Arc<Evaluation>,
    log: &mut Log,
) -> Result<Arc<Evaluation>> {
    // With two gains the limit beside a grid neighbour need not be where the optimum lies (on
    // α+δ at 1500 N this pass ends 0.05 % worse, with more evaluations).
    if !s.feasible(spec) || spec.free.len() != 1 {
        return Ok(s);
    }
    let grid = &scanned[1..];
    let Some(i) = grid.iter().position(|g| Arc::ptr_eq(g, &s)) else {
        return Ok(s);
    };
    let beside = grid_neighbours(spec, i)
        .into_iter()
        .map(|j| &grid[j])
        .filter(|y| y.stable && !y.feasible(spec) && y.limit_ratio(spec).0.is_finite())
        .filter(|y| y.objective < s.objective)
        .min_by(|a, b| a.objective.total_cmp(&b.objective));
    let Some(y) = beside else {
        return Ok(s);
    };
    let d: Gains = [y.gains[0] - s.gains[0], y.gains[1] - s.gains[1]];
    let e = to_boundary(spec, ev, &s, d, (0.0, s.clone()), (1.0, y.clone()), log)?;
    if e.feasible(spec) && better(e.merit(spec), s.merit(spec)) {
        log.boundary_moves += 1;
        return Ok(e);
    }
    Ok(s)
}

/// The merit the convex model predicts at `g` on `x`'s samples.
fn predicted(spec: &TuneSpec, x: &Evaluation, g: &Gains) -> (f64, f64) {
    let (ratio, _) = step::limit_ratio(&x.model_spec(spec), x.samples(), g);
    let j = x.model_objective(spec, g);
    let v = if ratio > 1.0 + super::LIMIT_SLACK {
        ratio
    } else {
        0.0
    };
    (v, j)
}

/// The scalar decrease from merit `a` to merit `b` that the ratio test compares: in the
/// violation while `a` violates a limit, else in the objective (−∞ if `b` violates one).
fn decrease(a: (f64, f64), b: (f64, f64)) -> f64 {
    if a.0 > 0.0 {
        a.0 - b.0
    } else if b.0 > 0.0 || !b.1.is_finite() {
        f64::NEG_INFINITY
    } else {
        a.1 - b.1
    }
}

/// The trust-region ratio of actual to predicted decrease from merit `mx` (predicted `pred`,
/// found `my`), and the predicted decrease. A candidate that breaks a limit counts as a ratio
/// of −1 (no finite decrease); without a predicted decrease the ratio is 0.
fn trust_ratio(mx: (f64, f64), pred: (f64, f64), my: (f64, f64)) -> (f64, f64) {
    let (actual, expect) = (decrease(mx, my), decrease(mx, pred));
    let ratio = if expect > 0.0 {
        (actual / expect).max(-1.0)
    } else {
        0.0
    };
    (ratio, expect)
}

/// The largest move of `b` from `a`, relative to each gain's interval.
fn step_length(spec: &TuneSpec, a: &Gains, b: &Gains) -> f64 {
    spec.free
        .iter()
        .map(|g| {
            let (lo, hi) = spec.bounds[g.index()];
            (a[g.index()] - b[g.index()]).abs() / (hi - lo)
        })
        .fold(0.0, f64::max)
}

/// The trust radius after an accepted step of `length` with trust-region `ratio`: doubled
/// (up to the whole interval) when the prediction held and the step reached the boundary,
/// halved when the prediction was poor.
fn next_radius(radius: f64, ratio: f64, length: f64) -> f64 {
    if ratio > 0.75 && length >= 0.99 * radius {
        (2.0 * radius).min(1.0)
    } else if ratio < 0.25 {
        0.5 * radius
    } else {
        radius
    }
}

/// Trust-region refinement from `x` (see the module documentation); search number `k`.
fn refine(
    spec: &TuneSpec,
    ev: &Evaluator<'_>,
    mut x: Arc<Evaluation>,
    k: usize,
    log: &mut Log,
) -> Result<(Arc<Evaluation>, StopTest)> {
    let mut radius: f64 = 0.1;
    let (mut rejected, mut accepted_any) = (0usize, false);
    let result = loop {
        if log.budget == 0 {
            break StopTest::IterationLimit;
        }
        if x.samples().is_empty() {
            // No convex model here (the sampler failed): the descent on the measured
            // objective takes over.
            break StopTest::ModelUnreliable;
        }
        let cand = step::step(&x.model_spec(spec), x.samples(), &x.gains, radius)?;
        if cand == x.gains {
            if radius >= 1.0 {
                break StopTest::NoDecreaseAtFullRadius;
            }
            radius = 1.0;
            continue;
        }
        log.budget -= 1;
        let (mx, pred) = (x.merit(spec), predicted(spec, &x, &cand));
        let y = ev.evaluate(&cand)?;
        let my = y.merit(spec);
        let (ratio, expect) = trust_ratio(mx, pred, my);
        let accepted = better(my, mx) && y.stable;
        let length = step_length(spec, &x.gains, &cand);
        log.iterations.push(Iteration {
            iteration: log.iterations.len() + 1,
            search: k,
            kind: StepKind::Convex,
            gains: cand,
            objective: y.objective,
            predicted: pred.1,
            ratio,
            trust_radius: radius,
            accepted,
        });
        if !accepted {
            rejected += 1;
            if ratio <= 0.0 && expect > 0.0 {
                // The model points the wrong way here: the descent on the verified objective
                // (probes and line searches) takes over.
                break StopTest::ModelUnreliable;
            }
            radius = 0.5 * radius.min(length.max(1e-6));
            if radius < 1e-4 {
                break StopTest::TrustRegionCollapsed;
            }
            continue;
        }
        accepted_any = true;
        let small = length < spec.tolerance
            && (mx.1 - my.1).abs() <= spec.tolerance * mx.1.abs()
            && mx.0 == 0.0;
        if small && length < 0.99 * radius {
            x = y;
            break StopTest::SmallStep;
        }
        // The convex bound is conservative away from the iterate, so its steps fall short
        // of what they predict well: where the prediction held, go on along the step.
        x = if ratio > 0.75 && mx.0 == 0.0 {
            line_search(spec, ev, &x, y, log)?
        } else {
            y
        };
        radius = next_radius(radius, ratio, length);
    };
    if !accepted_any && rejected >= 1 {
        log.model_failures += 1;
    }
    Ok((x, result))
}

/// Descent on the verified objective from `best`: the near probes around it; while one is
/// feasible and better, or else a step of their linear models is, a line search along its
/// direction (doubling the step while it improves, then to the boundary of a limit it runs
/// into, see [`to_boundary`]), a refinement and a new round. Only where neither is better are
/// the far probes evaluated too (the model step needs only the near ones' slopes, and a
/// better point found without them saves their evaluations); a better far probe goes on in
/// the same way. Returns the result, the test that ended the last search, and the final
/// probes (all of them).
fn descend(
    spec: &TuneSpec,
    ev: &Evaluator<'_>,
    mut best: Arc<Evaluation>,
    mut test: StopTest,
    log: &mut Log,
) -> Result<(Arc<Evaluation>, StopTest, Vec<Probe>)> {
    for _ in 0..PROBE_ROUNDS {
        if log.budget == 0 {
            test = StopTest::IterationLimit;
            break;
        }
        let near = probes(spec, ev, &best, ProbeReach::Near)?;
        let Some(moved) = next_point(spec, ev, &best, &near, log)? else {
            break;
        };
        let k = log.iterations.last().map_or(0, |i| i.search + 1);
        (best, test) = refine(spec, ev, moved, k, log)?;
    }
    // Every probe at the result (cached where the last round evaluated it).
    let optimality = probes(spec, ev, &best, ProbeReach::All)?;
    Ok((best, test, optimality))
}

/// The next point of the descent from `best` with its near probes `near`, or `None` where
/// nothing better is found: a line search through a better near probe or a step of the
/// probes' linear models; else a walk along an active limit (it moves farther than any probe
/// where the optimum lies along a boundary that jumps); else a line search through a better
/// far probe. Measured and not kept: walking first (α+δ at 1500 N then ends 0.9 % worse, on a
/// boundary in α that the walk in δ cannot follow), and walking on after every line search
/// that moved less than the walk's first step (α+δ at 1250 N in 10 s instead of 19 s, but the
/// main job's RMS front at 1000 N then ends 0.7 % above a single tuning there).
fn next_point(
    spec: &TuneSpec,
    ev: &Evaluator<'_>,
    best: &Arc<Evaluation>,
    near: &[Probe],
    log: &mut Log,
) -> Result<Option<Arc<Evaluation>>> {
    let better = match best_probe(spec, near, ev)? {
        Some(p) => Some(p),
        // No probe alone is better: a step of the linear models the probes define (it can
        // move along an active limit, which no single-gain probe does).
        None => model_step(spec, ev, best, near, log)?,
    };
    let better = match better {
        Some(p) => Some(p),
        None => {
            if let Some(w) = walk::follow_boundary(spec, ev, best, near, log)? {
                return Ok(Some(w));
            }
            best_probe(spec, &probes(spec, ev, best, ProbeReach::All)?, ev)?
        }
    };
    let Some(p) = better else {
        return Ok(None);
    };
    log.descents += 1;
    Ok(Some(line_search(spec, ev, best, p, log)?))
}

/// The model step aims this far inside each limit: the limits measured on motion without a
/// periodic state scatter by a few tenths of a percent from one gain point to the next.
const MODEL_BACK_OFF: f64 = 5e-3;

/// Shrink factors of the model step's box, tried in turn until a step is better.
const MODEL_STEP_SHRINK: [f64; 3] = [1.0, 0.25, 0.0625];

/// The linear models of the objective and of each limit's value around `x` from its ±1 %
/// probes (central differences where both lie in the bounds): per free gain, the slopes.
fn probe_slopes(
    spec: &TuneSpec,
    x: &Evaluation,
    probes: &[Probe],
) -> Option<Vec<(usize, f64, Vec<f64>)>> {
    let here: Vec<f64> = spec.limits.iter().map(|&(l, _)| x.limit_value(l)).collect();
    spec.free
        .iter()
        .map(|&gain| {
            let i = gain.index();
            let near: Vec<&Probe> = probes
                .iter()
                .filter(|p| p.gain == gain && p.near)
                .filter(|p| p.objective.is_finite() && p.limits.iter().all(|v| v.is_finite()))
                .collect();
            let slope = |a: (f64, f64), b: (f64, f64)| (b.1 - a.1) / (b.0 - a.0);
            let (obj, lims) = match near.as_slice() {
                [a, b] => (
                    slope((a.gains[i], a.objective), (b.gains[i], b.objective)),
                    (0..here.len())
                        .map(|k| slope((a.gains[i], a.limits[k]), (b.gains[i], b.limits[k])))
                        .collect(),
                ),
                [a] => (
                    slope((x.gains[i], x.objective), (a.gains[i], a.objective)),
                    (0..here.len())
                        .map(|k| slope((x.gains[i], here[k]), (a.gains[i], a.limits[k])))
                        .collect(),
                ),
                _ => return None,
            };
            Some((i, obj, lims))
        })
        .collect()
}

/// A step of the probes' linear models (a linear program, Clarabel): the objective's slope
/// minimised with every limit's linear model held (0.1 % inside), in a box of the probes'
/// ±10 % moves, shrunk in turn by [`MODEL_STEP_SHRINK`]; the first better point, if any.
fn model_step(
    spec: &TuneSpec,
    ev: &Evaluator<'_>,
    x: &Evaluation,
    probes: &[Probe],
    log: &mut Log,
) -> Result<Option<Arc<Evaluation>>> {
    let Some(slopes) = probe_slopes(spec, x, probes) else {
        return Ok(None);
    };
    let mut tried: Vec<Gains> = vec![];
    for shrink in MODEL_STEP_SHRINK {
        if log.budget == 0 {
            break;
        }
        let Some(d) = lp_step(spec, x, &slopes, shrink) else {
            continue;
        };
        let mut g = x.gains;
        for (k, (i, ..)) in slopes.iter().enumerate() {
            g[*i] = (g[*i] + d[k]).clamp(spec.bounds[*i].0, spec.bounds[*i].1);
        }
        let predicted = x.objective + slopes.iter().zip(&d).map(|(s, dk)| s.1 * dk).sum::<f64>();
        // From a feasible point only a predicted decrease is worth an evaluation; a shrunk
        // box that returns the same step has nothing new to say.
        let hopeless = x.feasible(spec) && predicted >= x.objective * (1.0 - spec.tolerance);
        if g == x.gains || hopeless || tried.iter().any(|t| step_length(spec, t, &g) < 1e-9) {
            continue;
        }
        tried.push(g);
        let e = ev.evaluate(&g)?;
        log.budget -= 1;
        let better = improves(spec, x, &e);
        log.iterations.push(Iteration {
            iteration: log.iterations.len() + 1,
            search: log.iterations.last().map_or(0, |i| i.search),
            kind: StepKind::ProbeModel,
            gains: g,
            objective: e.objective,
            predicted,
            ratio: 0.0,
            trust_radius: shrink * 0.1,
            accepted: better,
        });
        if better {
            return Ok(Some(e));
        }
    }
    Ok(None)
}

/// The linear program of [`model_step`] in the gain moves `d` (one per free gain).
fn lp_step(
    spec: &TuneSpec,
    x: &Evaluation,
    slopes: &[(usize, f64, Vec<f64>)],
    shrink: f64,
) -> Option<Vec<f64>> {
    use clarabel::algebra::CscMatrix;
    use clarabel::solver::{
        DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
    };
    let n = slopes.len();
    let mut rows: Vec<Vec<f64>> = vec![];
    let mut b: Vec<f64> = vec![];
    for (k, &(l, limit)) in spec.limits.iter().enumerate() {
        rows.push(slopes.iter().map(|s| s.2[k]).collect());
        b.push(limit * (1.0 - MODEL_BACK_OFF) - x.limit_value(l));
    }
    for (j, &(i, ..)) in slopes.iter().enumerate() {
        let (lo, hi) = spec.bounds[i];
        let span = hi - lo;
        let g = x.gains[i];
        let r = shrink
            * if g.abs() < 0.01 * span {
                0.01 * span
            } else {
                0.1 * g.abs()
            };
        let mut up = vec![0.0; n];
        up[j] = 1.0;
        rows.push(up.clone());
        b.push(r.min(hi - g));
        rows.push(up.iter().map(|v| -v).collect());
        b.push(r.min(g - lo));
    }
    // Scaled variables: d_j = scale_j·y_j with the box's size as scale.
    let scale: Vec<f64> = (0..n)
        .map(|j| {
            b[spec.limits.len() + 2 * j]
                .abs()
                .max(b[spec.limits.len() + 2 * j + 1].abs())
                .max(1e-12)
        })
        .collect();
    let a: Vec<Vec<f64>> = rows
        .iter()
        .map(|r| r.iter().zip(&scale).map(|(v, s)| v * s).collect())
        .collect();
    let q: Vec<f64> = slopes.iter().zip(&scale).map(|(s, k)| s.1 * k).collect();
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .build()
        .ok()?;
    let p = CscMatrix::zeros((n, n));
    let mut solver = DefaultSolver::new(
        &p,
        &q,
        &CscMatrix::from(&a),
        &b,
        &[SupportedConeT::NonnegativeConeT(b.len())],
        settings,
    )
    .ok()?;
    solver.solve();
    matches!(
        solver.solution.status,
        SolverStatus::Solved | SolverStatus::AlmostSolved
    )
    .then(|| {
        solver
            .solution
            .x
            .iter()
            .zip(&scale)
            .map(|(y, s)| y * s)
            .collect()
    })
}

/// From `x` through the better point `p`: doubling steps while the verified merit improves
/// within the bounds, then [`to_boundary`] between the last feasible point and an infeasible
/// one.
fn line_search(
    spec: &TuneSpec,
    ev: &Evaluator<'_>,
    x: &Evaluation,
    p: Arc<Evaluation>,
    log: &mut Log,
) -> Result<Arc<Evaluation>> {
    let d: Gains = [p.gains[0] - x.gains[0], p.gains[1] - x.gains[1]];
    let inside = |g: &Gains| {
        (0..2).all(|i| g[i] >= spec.bounds[i].0 - 1e-12 && g[i] <= spec.bounds[i].1 + 1e-12)
    };
    let clamp =
        |g: Gains| -> Gains { [0, 1].map(|i| g[i].clamp(spec.bounds[i].0, spec.bounds[i].1)) };
    // From a point that breaks a limit toward a smaller violation: on until feasible.
    let toward_feasible = !p.feasible(spec);
    let (mut best, mut t) = (p, 1.0);
    let mut infeasible: Option<(f64, Arc<Evaluation>)> = None;
    while log.budget > 0 {
        let t_next = 2.0 * t;
        let g = [x.gains[0] + t_next * d[0], x.gains[1] + t_next * d[1]];
        if !inside(&g) && best.gains == clamp(g) {
            break;
        }
        let e = ev.evaluate(&clamp(g))?;
        log.budget -= 1;
        if !e.feasible(spec) && !toward_feasible {
            infeasible = Some((t_next, e));
            break;
        }
        if !better(e.merit(spec), best.merit(spec)) {
            break;
        }
        (best, t) = (e, t_next);
        if toward_feasible && best.feasible(spec) {
            break;
        }
    }
    match infeasible {
        Some((hi, e)) => to_boundary(spec, ev, x, d, (t, best), (hi, e), log),
        None => Ok(best),
    }
}

/// A boundary search ends once the best point's binding limit is this close to its value
/// (relative): the objective then lies within about a tenth of that of the boundary's.
const BOUNDARY_CLOSE: f64 = 2e-3;

/// From `x` along `d`, between the feasible `lo` (the best point so far, at step `t_lo`) and
/// the infeasible `hi`: the step toward the boundary of the limit it runs into, by regula
/// falsi on the limits' largest ratio (Illinois variant), aimed half of [`BOUNDARY_CLOSE`]
/// inside; bisection where the ratio says nothing (an unstable or non-finite loop). At most
/// [`BOUNDARY_STEPS`] evaluations.
fn to_boundary(
    spec: &TuneSpec,
    ev: &Evaluator<'_>,
    x: &Evaluation,
    d: Gains,
    (mut t_lo, mut best): (f64, Arc<Evaluation>),
    (mut t_hi, hi): (f64, Arc<Evaluation>),
    log: &mut Log,
) -> Result<Arc<Evaluation>> {
    let ratio = |e: &Evaluation| {
        let r = e.limit_ratio(spec).0;
        (e.stable && r.is_finite()).then_some(r)
    };
    let aim = 1.0 - 0.5 * BOUNDARY_CLOSE;
    let (mut r_lo, mut r_hi) = (ratio(&best), ratio(&hi));
    let mut lo_moved_last: Option<bool> = None;
    for _ in 0..BOUNDARY_STEPS {
        if log.budget == 0 || r_lo.is_some_and(|r| r >= 1.0 - BOUNDARY_CLOSE) {
            break;
        }
        let t = match (r_lo, r_hi) {
            (Some(a), Some(b)) if b > a && a < aim => {
                let f = ((aim - a) / (b - a)).clamp(0.05, 0.95);
                t_lo + f * (t_hi - t_lo)
            }
            _ => 0.5 * (t_lo + t_hi),
        };
        let g = [0, 1].map(|i| (x.gains[i] + t * d[i]).clamp(spec.bounds[i].0, spec.bounds[i].1));
        let e = ev.evaluate(&g)?;
        log.budget -= 1;
        if e.feasible(spec) && better(e.merit(spec), best.merit(spec)) {
            // Illinois: the same end moving twice halves the other end's pull.
            if lo_moved_last == Some(true) {
                r_hi = r_hi.map(|b| aim + 0.5 * (b - aim));
            }
            (t_lo, r_lo, best, lo_moved_last) = (t, ratio(&e), e, Some(true));
        } else {
            if lo_moved_last == Some(false) {
                r_lo = r_lo.map(|a| aim - 0.5 * (aim - a));
            }
            (t_hi, r_hi, lo_moved_last) = (t, ratio(&e), Some(false));
        }
    }
    Ok(best)
}

/// Which optimality probes to evaluate.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum ProbeReach {
    /// ±1 % of each gain (±0.1 % of the interval near 0): the slopes of the model step.
    Near,
    /// Those and ±10 % (±1 % of the interval near 0).
    All,
}

/// The moves of the probes for a gain at `x` in `[lo, hi]`: ±1 % and ±10 % of it, or ±0.1 %
/// and ±1 % of the interval for a gain within 1 % of the interval from 0; with
/// [`ProbeReach::Near`] only the smaller ones.
fn probe_moves(x: f64, lo: f64, hi: f64, reach: ProbeReach) -> Vec<(f64, String, bool)> {
    let span = hi - lo;
    let near = |i: usize| i == 1 || i == 2;
    let moves: Vec<(f64, String, bool)> = if x.abs() < 0.01 * span {
        [-0.01, -0.001, 0.001, 0.01]
            .into_iter()
            .enumerate()
            .map(|(i, f)| (x + f * span, format!("{:+} of the interval", f), near(i)))
            .collect()
    } else {
        [-0.1, -0.01, 0.01, 0.1]
            .into_iter()
            .enumerate()
            .map(|(i, f)| (x * (1.0 + f), format!("{:+}%", f * 100.0), near(i)))
            .collect()
    };
    moves
        .into_iter()
        .filter(|(v, _, near)| *v >= lo && *v <= hi && (*near || reach == ProbeReach::All))
        .collect()
}

/// The optimality probes around `best` that `reach` asks for: each tuned gain moved alone
/// (see [`probe_moves`]).
fn probes(
    spec: &TuneSpec,
    ev: &Evaluator<'_>,
    best: &Evaluation,
    reach: ProbeReach,
) -> Result<Vec<Probe>> {
    let mut points: Vec<(Gains, String, Gain, bool)> = vec![];
    for &gain in &spec.free {
        let (lo, hi) = spec.bounds[gain.index()];
        for (v, what, near) in probe_moves(best.gains[gain.index()], lo, hi, reach) {
            let mut g = best.gains;
            g[gain.index()] = v;
            points.push((g, format!("{} {what}", gain.name()), gain, near));
        }
    }
    let evals = ev.evaluate_all(&points.iter().map(|p| p.0).collect::<Vec<_>>())?;
    Ok(points
        .into_iter()
        .zip(evals)
        .map(|((gains, step, gain, near), e)| Probe {
            gains,
            step,
            gain,
            near,
            objective: e.objective,
            limits: spec.limits.iter().map(|&(l, _)| e.limit_value(l)).collect(),
            feasible: e.feasible(spec),
            better: improves(spec, best, &e),
            windows_skipped: e.cut.is_some(),
        })
        .collect())
}

/// The better probe of best merit (the lowest objective among feasible ones), its
/// evaluation; `None` without a better probe.
fn best_probe(
    spec: &TuneSpec,
    probes: &[Probe],
    ev: &Evaluator<'_>,
) -> Result<Option<Arc<Evaluation>>> {
    let mut found: Option<Arc<Evaluation>> = None;
    for p in probes.iter().filter(|p| p.better) {
        let e = ev.evaluate(&p.gains)?;
        if found
            .as_ref()
            .is_none_or(|f| better(e.merit(spec), f.merit(spec)))
        {
            found = Some(e);
        }
    }
    Ok(found)
}

/// Whether `e` improves on `x` by the tuner's tolerance: from a feasible `x`, feasible with
/// a lower objective; from one that breaks a limit, feasible or with a smaller violation (the
/// limits' largest ratio), so that the descent also walks toward the feasible region.
fn improves(spec: &TuneSpec, x: &Evaluation, e: &Evaluation) -> bool {
    if x.feasible(spec) {
        return e.feasible(spec) && e.objective < x.objective * (1.0 - spec.tolerance);
    }
    e.feasible(spec) || e.merit(spec).0 < x.merit(spec).0 * (1.0 - spec.tolerance)
}
