//! `qzs montecarlo`'s result as a summary table (percentiles of each quantity for the design
//! and passive, the probability that each limit is broken) and as the JSON contract.

use crate::analysis::montecarlo::{MonteCarlo, MonteCarloSpec, Quantities};
use crate::plot::Series;
use crate::table::{Cell, Table};
use serde_json::{json, Map, Value};

/// The summary table.
pub fn summary_table(mc: &MonteCarlo, spec: &MonteCarloSpec) -> Table {
    let runs = match &spec.road {
        Some(r) => format!(
            "ISO 8608 class {} road at {} m/s (a realisation per draw)",
            r.class_letter(),
            r.speed
        ),
        None => format!("{} band frequencies", spec.omegas.len()),
    };
    let mut t = Table::new(
        format!(
            "qzs montecarlo: {} draw{} ({} failed, {} from the draws file), {runs}, back-end {}",
            mc.draws.len(),
            if mc.draws.len() == 1 { "" } else { "s" },
            mc.failed(),
            mc.resumed,
            mc.backend
        ),
        &[
            "quantity", "unit", "variant", "P5", "P50", "P95", "P99", "mean",
        ],
    );
    for (design, variant) in [(true, "design"), (false, "passive")] {
        let Some(stats) = mc.stats(design) else {
            continue;
        };
        for ((name, unit, _), s) in spec.quantities().iter().zip(stats) {
            t.push(vec![
                Cell::Text(name.to_string()),
                Cell::Text(unit.to_string()),
                Cell::Text(variant.into()),
                Cell::Num(s.p5),
                Cell::Num(s.p50),
                Cell::Num(s.p95),
                Cell::Num(s.p99),
                Cell::Num(s.mean),
            ]);
        }
    }
    t.notes = summary_notes(mc, spec);
    t
}

/// The summary's notes: each limit's probability of being broken, the warnings (wheel
/// lift-off, FMU warnings, nothing to summarise) and the first failed draws.
fn summary_notes(mc: &MonteCarlo, spec: &MonteCarloSpec) -> Vec<String> {
    let ok = mc.successful().len();
    let mut notes = vec![];
    for &(l, limit) in &spec.limits {
        if let Some((d, p)) = mc.broken(l, limit) {
            let failed = match mc.failed() {
                0 => String::new(),
                n => format!(" ({n} failed draws are not counted)"),
            };
            notes.push(format!(
                "{} = {limit} {}{}: broken in {:.2} % of the {ok} successful draws with the design, {:.2} % passive{failed}",
                l.name(),
                l.unit(),
                if spec.road.is_some() { " (3σ on the road)" } else { "" },
                100.0 * d,
                100.0 * p
            ));
        }
    }
    let (design, passive) = mc.lifting_off();
    if design + passive > 0 {
        notes.push(format!(
            "warning: the dynamic tyre load exceeds the static wheel load in {design} of the {ok} successful draws with the design and {passive} passive: the wheel would lift off the road, which the linear tyre model does not represent (it pulls on the road), so those draws hold only for a tyre that stays in contact"
        ));
    }
    if let (n, Some(d)) = mc.warned() {
        notes.push(format!(
            "warning: in {n} of {} draws the FMU logged a warning (the results stand; check whether the draws describe the device); the first, in draw {}: {}",
            mc.draws.len(),
            d.index,
            d.warning.as_deref().unwrap_or_default()
        ));
    }
    if ok == 0 {
        notes.push("warning: no draw succeeded, so there is nothing to summarise".into());
    }
    for d in mc.draws.iter().filter(|d| d.outcome.is_err()).take(5) {
        if let Err(why) = &d.outcome {
            notes.push(format!("draw {} failed: {why}", d.index));
        }
    }
    notes
}

/// The JSON contract: `draws`, `failed`, `summary` (design and passive: quantity → p5, p50,
/// p95, p99, mean), `limits` (limit → design and passive probability broken), `backend`.
pub fn summary_json(mc: &MonteCarlo, spec: &MonteCarloSpec) -> Value {
    let mut summary = Map::new();
    for (design, variant) in [(true, "design"), (false, "passive")] {
        let mut q = Map::new();
        if let Some(stats) = mc.stats(design) {
            for ((name, _, _), s) in spec.quantities().iter().zip(stats) {
                q.insert(name.to_string(), json!(s));
            }
        }
        summary.insert(variant.into(), Value::Object(q));
    }
    let mut limits = Map::new();
    for &(l, limit) in &spec.limits {
        if let Some((d, p)) = mc.broken(l, limit) {
            limits.insert(
                l.name().into(),
                json!({"limit": limit, "design": d, "passive": p}),
            );
        }
    }
    json!({
        "draws": mc.draws.len(),
        "failed": mc.failed(),
        "warned": mc.warned().0,
        "lifting_off": {"design": mc.lifting_off().0, "passive": mc.lifting_off().1},
        "resumed": mc.resumed,
        "summary": summary,
        "limits": limits,
        "backend": mc.backend,
        "objective": if spec.road.is_some() { "rms" } else { "peak" },
        "omegas": spec.omegas,
        "road": spec.road,
    })
}

/// The empirical distribution functions of each variant's objective (peak |X2|/z0, or the RMS
/// body acceleration on the ISO road: the fraction of the successful draws at or below a
/// value), design and passive.
pub fn objective_ecdf(mc: &MonteCarlo) -> Vec<Series> {
    let ok = mc.successful();
    let ecdf = |pick: fn(&(Quantities, Quantities)) -> f64| {
        let mut v: Vec<f64> = ok.iter().map(pick).collect();
        v.sort_by(f64::total_cmp);
        let n = v.len() as f64;
        v.iter()
            .enumerate()
            .map(|(k, &x)| (x, (k + 1) as f64 / n))
            .collect::<Vec<_>>()
    };
    vec![
        Series::line("design", ecdf(|q| q.0.objective), 0),
        Series::line("passive (α = δ = 0)", ecdf(|q| q.1.objective), 1),
    ]
}
