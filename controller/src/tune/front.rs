//! The trade-off front (`qzs tune --sweep`): a tuning at each value of one limit, sharing every
//! evaluation, each result verified; beside it the comparison curves that show what the gains
//! and the model buy — α alone when α and δ are tuned, and the linear model's prediction for
//! each gain set (its own tuned optimum on the linearised loop).

use super::error::Result;
use super::evaluate::Evaluator;
use super::samples::Sampler;
use super::view::{gain_name, FrontCurve, FrontObjective, FrontPoint};
use super::{search, verify, Gain, Limit, TuneSpec};
use crate::config::Config;
use crate::progress::Progress;

/// `spec` with limit `limit` at `value` (any other value of it replaced).
fn with_limit(spec: &TuneSpec, limit: Limit, value: f64) -> TuneSpec {
    let mut s = spec.clone();
    s.limits.retain(|x| x.0 != limit);
    s.limits.push((limit, value));
    s
}

/// The front of `spec` over `values` of `limit`: one verified tuning per value (each seeded
/// with the earlier results), the objective before at the start gains.
pub fn front(
    spec: &TuneSpec,
    cfg: &Config,
    limit: Limit,
    values: &[f64],
    progress: Progress,
) -> Result<Vec<FrontPoint>> {
    front_of(spec, cfg, limit, values, progress, true)
}

/// [`front`], each result verified (`after`) or, for a prediction, not (`after` NaN).
fn front_of(
    spec: &TuneSpec,
    cfg: &Config,
    limit: Limit,
    values: &[f64],
    progress: Progress,
    verified: bool,
) -> Result<Vec<FrontPoint>> {
    // A point the loosest limit rules out on its periodic states is out for every value.
    let loosest = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let ev = Evaluator::new(spec, cfg, Progress::Hidden)?
        .skipping_above(with_limit(spec, limit, loosest).limits);
    let bar = progress.bar("trade-off front", values.len(), "limit values");
    let mut seeds = vec![];
    let mut out = vec![];
    for &v in values {
        let s = with_limit(spec, limit, v);
        out.push(
            match search::tune_with(&s, cfg, &ev, &seeds, Progress::Hidden) {
                Ok(t) => {
                    let (after, warning) = if verified {
                        let (check, _) = verify::hb_check(&s, cfg, &t.gains(), Some(&t.best))?;
                        let holds = check.realisation.and_then(|r| r.fails(&s));
                        (check.objective, holds)
                    } else {
                        (f64::NAN, None)
                    };
                    seeds.push(t.gains());
                    let (ratio, binding) = t.best.limit_ratio(&s);
                    FrontPoint {
                        limit: v,
                        objective: FrontObjective {
                            before: f64::NAN,
                            after,
                            tuned: t.best.objective,
                        },
                        gains: s
                            .free
                            .iter()
                            .map(|g| (gain_name(&s, *g), t.gains()[g.index()]))
                            .collect(),
                        binding: binding.filter(|_| ratio >= 0.99).map(|l| l.name()),
                        error: None,
                        warning,
                    }
                }
                Err(e) => FrontPoint::failed(v, e.chain()),
            },
        );
        bar.inc(1);
    }
    bar.finish_and_clear();
    let start = ev.evaluate(&super::start_gains(cfg))?;
    for p in &mut out {
        p.objective.before = start.objective;
    }
    Ok(out)
}

/// The comparison curves beside the front `main` of `spec`: α alone (when α and δ are
/// tuned, on the same sampler, verified) and the linear model's predicted optimum for each
/// gain set (the linear sampler's tuned objective; for a linear `spec`, `main`'s own).
pub fn comparison(
    spec: &TuneSpec,
    cfg: &Config,
    limit: Limit,
    values: &[f64],
    main: &[FrontPoint],
) -> Result<Vec<FrontCurve>> {
    let mut sets = vec![spec.free.clone()];
    if spec.free.len() == 2 {
        sets.insert(0, vec![Gain::Alpha]);
    }
    let mut out = vec![];
    for free in sets {
        let names = (
            free.clone(),
            free.iter().map(|g| gain_name(spec, *g)).collect::<Vec<_>>(),
        );
        let s = TuneSpec {
            free: free.clone(),
            ..spec.clone()
        };
        let own = if free == spec.free {
            None
        } else {
            Some(front(&s, cfg, limit, values, Progress::Hidden)?)
        };
        let nonlinear = own.as_deref().unwrap_or(main);
        if own.is_some() && !matches!(spec.sampler, Sampler::Linear) {
            out.push(FrontCurve::of(names.clone(), false, nonlinear, |o| o.after));
        }
        let linear = match spec.sampler {
            Sampler::Linear => FrontCurve::of(names, true, nonlinear, |o| o.tuned),
            _ => {
                let ls = TuneSpec {
                    sampler: Sampler::Linear,
                    ..s
                };
                let pts = front_of(&ls, cfg, limit, values, Progress::Hidden, false)?;
                FrontCurve::of(names, true, &pts, |o| o.tuned)
            }
        };
        out.push(linear);
    }
    Ok(out)
}
