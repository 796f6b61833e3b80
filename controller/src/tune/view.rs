//! Views of a tuning result: the [`TuneReport`] (the documented JSON contract), the
//! before/after table, the SVG plot and the config file with the tuned gains.

use super::samples::{LoopSample, Perf};
use super::step::{limit_value, peak};
use super::verify::Verification;
use super::{Gain, Gains, Iteration, Limit, Objective, StopReason, TuneSpec, Tuned};
use crate::config::Config;
use crate::plot::{plot, PlotSpec, Series, Style};
use crate::table::{Cell, Table};
use anyhow::{Context, Result};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::Path;

/// The objective before and after.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ObjectiveReport {
    /// `peak` or `rms`.
    pub kind: &'static str,
    /// At the start gains (on the final sample grid).
    pub before: f64,
    /// At the tuned gains.
    pub after: f64,
    /// Where the body transmissibility peaks at the tuned gains [rad/s].
    pub peak_omega: f64,
}

/// One limit at the result.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ConstraintReport {
    /// `max_force`, `max_travel` or `max_tyre_load`.
    pub name: &'static str,
    /// The limit.
    pub limit: f64,
    /// Its unit.
    pub unit: &'static str,
    /// The value at the tuned gains (largest over the samples).
    pub value: f64,
    /// Whether the result sits on it (within 1 %).
    pub active: bool,
}

/// What the loop does at one set of gains, from the samples.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Summary {
    /// Gains by FMU parameter name.
    pub gains: BTreeMap<&'static str, f64>,
    /// The objective.
    pub objective: f64,
    /// Peak body transmissibility |X2|/z0 and where [rad/s].
    pub peak: (f64, f64),
    /// Largest actuator force amplitude [N].
    pub max_force: f64,
    /// Largest suspension travel amplitude [m].
    pub max_travel: f64,
    /// Largest dynamic tyre load over the static wheel load.
    pub max_tyre_load: f64,
    /// Sensor estimation error |Y − X2|/|X2| at the peak (y stands for the body motion).
    pub sensor_error_at_peak: f64,
}

/// The JSON contract of `qzs tune`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TuneReport {
    /// `linear`, `hb` or `fmu`.
    pub sampler: &'static str,
    /// Tuned gains by FMU parameter name.
    pub gains: BTreeMap<&'static str, f64>,
    /// The objective.
    pub objective: ObjectiveReport,
    /// Every limit at the result.
    pub constraints: Vec<ConstraintReport>,
    /// Response evaluations used.
    pub evaluations: usize,
    /// The iteration history.
    pub iterations: Vec<Iteration>,
    /// Why the iteration stopped.
    pub stop: StopReason,
    /// At the start gains.
    pub before: Summary,
    /// At the tuned gains.
    pub after: Summary,
    /// The tuned gains proved on the nonlinear model and the FMU.
    pub verification: Verification,
    /// What the user must know: gains on a bound, verifications that disagree with each other
    /// or break a limit.
    pub warnings: Vec<String>,
}

/// Warnings about the result: gains on their bounds, limits broken in a verification, and
/// verifications that disagree by more than 5 %.
fn warnings(
    spec: &TuneSpec,
    g: &Gains,
    constraints: &[ConstraintReport],
    v: &Verification,
) -> Vec<String> {
    let mut out = vec![];
    for gain in spec.free.iter() {
        let (lo, hi) = spec.bounds[gain.index()];
        let x = g[gain.index()];
        if (x - lo).abs() <= 1e-3 * (hi - lo) || (hi - x).abs() <= 1e-3 * (hi - lo) {
            out.push(format!("{} = {x:.1} {} sits on its bound [{lo}, {hi}]: the optimum may lie beyond it (widen --bounds)", gain.name(), gain.unit()));
        }
    }
    for c in constraints
        .iter()
        .filter(|c| c.name == Limit::MaxForce.name() || c.name == Limit::MaxTravel.name())
    {
        for (name, check) in [("harmonic balance", &v.hb), ("FMU", &v.fmu)] {
            let value = if c.name == Limit::MaxForce.name() {
                check.max_force
            } else {
                check.max_travel
            };
            if value > c.limit * 1.001 {
                out.push(format!(
                    "the {name} verification exceeds {} = {} {}: {value:.4}",
                    c.name, c.limit, c.unit
                ));
            }
        }
    }
    let differ = |a: f64, b: f64| {
        a.is_finite() && b.is_finite() && (a - b).abs() > 0.05 * a.abs().max(b.abs())
    };
    if differ(v.hb.objective, v.fmu.objective) || differ(v.hb.max_force, v.fmu.max_force) {
        out.push(format!("the verifications disagree (|X2|/z0 {:.4} by harmonic balance vs {:.4} by the FMU, force {:.1} vs {:.1} N): the FMU runs may not have settled (--settle) or sit on another state", v.hb.objective, v.fmu.objective, v.hb.max_force, v.fmu.max_force));
    }
    out
}

fn named(g: &Gains) -> BTreeMap<&'static str, f64> {
    Gain::ALL
        .iter()
        .map(|x| (x.fmu_name(), g[x.index()]))
        .collect()
}

/// The summary of `samples` at gains `g`.
pub fn summary(spec: &TuneSpec, cfg: &Config, samples: &[LoopSample], g: &Gains) -> Summary {
    let z0 = cfg.harmonic_road().z0;
    let (p, w) = peak(samples, g);
    let at = samples.iter().find(|s| s.omega == w);
    let err = at.map_or(f64::NAN, |s| {
        (s.y_num().at(g) / s.den().at(g) - s.closed(Perf::Body, g)).norm()
            / s.closed(Perf::Body, g).norm()
    });
    Summary {
        gains: named(g),
        objective: super::objective_value(spec, samples, g),
        peak: (p, w),
        max_force: limit_value(samples, Limit::MaxForce, z0, cfg, g),
        max_travel: limit_value(samples, Limit::MaxTravel, z0, cfg, g),
        max_tyre_load: limit_value(samples, Limit::MaxTyreLoad, z0, cfg, g),
        sensor_error_at_peak: err,
    }
}

/// The report of a tuning and its verification.
pub fn report(spec: &TuneSpec, cfg: &Config, t: &Tuned, verification: Verification) -> TuneReport {
    let after = summary(spec, cfg, &t.after, &t.gains);
    let before = summary(spec, cfg, &t.before, &t.start);
    let constraints: Vec<ConstraintReport> = spec
        .limits
        .iter()
        .map(|&(l, limit)| {
            let value = match l {
                Limit::MaxForce => after.max_force,
                Limit::MaxTravel => after.max_travel,
                Limit::MaxTyreLoad => after.max_tyre_load,
            };
            ConstraintReport {
                name: l.name(),
                limit,
                unit: l.unit(),
                value,
                active: value >= 0.99 * limit,
            }
        })
        .collect();
    let kind = match spec.objective {
        Objective::Peak => "peak",
        Objective::Rms { .. } => "rms",
    };
    let warnings = warnings(spec, &t.gains, &constraints, &verification);
    TuneReport {
        warnings,
        sampler: spec.sampler.name(),
        gains: named(&t.gains),
        objective: ObjectiveReport {
            kind,
            before: before.objective,
            after: after.objective,
            peak_omega: after.peak.1,
        },
        constraints,
        evaluations: t.evaluations,
        iterations: t.iterations.clone(),
        stop: t.stop,
        before,
        after,
        verification,
    }
}

/// The before/after table; the iteration log, limits and verification as notes.
pub fn table(r: &TuneReport) -> Table {
    let mut t = Table::new(
        format!(
            "qzs tune: {} objective, {} sampler, {} response evaluations",
            r.objective.kind, r.sampler, r.evaluations
        ),
        &["quantity", "before", "after", "unit"],
    );
    let mut row = |q: &str, b: f64, a: f64, u: &str| {
        t.push(vec![
            Cell::from(q),
            Cell::Num(b),
            Cell::Num(a),
            Cell::from(u),
        ])
    };
    for g in Gain::ALL {
        row(
            g.fmu_name(),
            r.before.gains[g.fmu_name()],
            r.after.gains[g.fmu_name()],
            g.unit(),
        );
    }
    row(
        "objective",
        r.before.objective,
        r.after.objective,
        if r.objective.kind == "peak" {
            "|X2|/z0"
        } else {
            "rms"
        },
    );
    row("peak |X2|/z0", r.before.peak.0, r.after.peak.0, "-");
    row("peak frequency", r.before.peak.1, r.after.peak.1, "rad/s");
    row(
        "max actuator force",
        r.before.max_force,
        r.after.max_force,
        "N",
    );
    row(
        "max suspension travel",
        r.before.max_travel,
        r.after.max_travel,
        "m",
    );
    row(
        "max dynamic tyre load",
        r.before.max_tyre_load,
        r.after.max_tyre_load,
        "× static",
    );
    row(
        "sensor error at the peak",
        r.before.sensor_error_at_peak,
        r.after.sensor_error_at_peak,
        "|Y−X2|/|X2|",
    );
    t.notes = notes(r);
    t
}

/// The iteration log, the limits and the verification as sentences.
fn notes(r: &TuneReport) -> Vec<String> {
    let mut out = Vec::new();
    for it in &r.iterations {
        out.push(format!("iteration {}: α = {:.3} N/m, δ = {:.3} N·s/m, objective {:.6}, trust radius {:.3e}, {}", it.iteration, it.gains[0], it.gains[1], it.objective, it.trust_radius, if it.accepted { "accepted" } else { "rejected" }));
    }
    out.push(format!(
        "stopped: {}",
        match r.stop {
            StopReason::Converged => "converged (the objective changes by less than the tolerance)",
            StopReason::TrustRegionCollapsed =>
                "no better point near the result (the trust region shrank to nothing)",
            StopReason::IterationLimit => "iteration limit",
        }
    ));
    out.extend(r.warnings.iter().map(|w| format!("warning: {w}")));
    for c in &r.constraints {
        out.push(format!(
            "limit {} = {} {}: {:.4} at the result{}",
            c.name,
            c.limit,
            c.unit,
            c.value,
            if c.active { " (active)" } else { "" }
        ));
    }
    for (name, v) in [
        ("harmonic balance", &r.verification.hb),
        ("FMU", &r.verification.fmu),
    ] {
        out.push(format!("verification by {name}: highest stable |X2|/z0 = {:.4} at {:.3} rad/s, max force {:.1} N, max travel {:.4} m", v.objective, v.peak_omega, v.max_force, v.max_travel));
        out.extend(
            v.notes
                .iter()
                .map(|n| format!("verification by {name}: {n}")),
        );
    }
    out
}

/// Transmissibility before and after against ω, with each limit's use (value/limit) dashed.
pub fn plot_result(path: &Path, spec: &TuneSpec, cfg: &Config, t: &Tuned) -> Result<()> {
    let curve = |s: &[LoopSample], g: &Gains| {
        s.iter()
            .map(|x| (x.omega, x.closed(Perf::Body, g).norm()))
            .collect::<Vec<_>>()
    };
    let mut series = vec![
        Series::line("|X2|/z0 before", curve(&t.before, &t.start), 0),
        Series::line("|X2|/z0 after", curve(&t.after, &t.gains), 1),
    ];
    let z0 = cfg.harmonic_road().z0;
    for (k, &(l, v)) in spec.limits.iter().enumerate() {
        let pts = t
            .after
            .iter()
            .map(|s| {
                (
                    s.omega,
                    limit_value(std::slice::from_ref(s), l, z0, cfg, &t.gains) / v,
                )
            })
            .collect();
        series.push(Series {
            name: format!("{} / limit after", l.name()),
            segments: vec![pts],
            style: Style::Dashed,
            color: 2 + k,
        });
    }
    let ps = PlotSpec::new(
        "qzs tune: body transmissibility before and after (dashed: limits used, 1 = at the limit)",
        "ω [rad/s]",
        "|X2|/z0 [-], value/limit [-]",
    )
    .log_y_if_wide(&series);
    plot(path, &ps, &series)
}

/// A TOML key for an FMU name: dotted, with segments quoted where they need it.
fn toml_key(name: &str) -> String {
    name.split('.')
        .map(|p| {
            if p.chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
            {
                p.to_string()
            } else {
                format!("\"{p}\"")
            }
        })
        .collect::<Vec<_>>()
        .join(".")
}

/// Writes the configuration with the tuned gains, usable by every other command.
pub fn write_config(path: &Path, cfg: &Config, g: &Gains) -> Result<()> {
    let mut text = String::from(
        "# Written by `qzs tune`: the configuration it ran on, with the tuned gains.\n",
    );
    let (reals, ints) = cfg.assignments();
    for (name, v) in ints {
        text += &format!("{} = {v}\n", toml_key(name));
    }
    for (name, v) in reals.into_iter().filter(|(n, _)| Gain::parse(n).is_none()) {
        text += &format!("{} = {v:?}\n", toml_key(name));
    }
    for x in Gain::ALL {
        text += &format!("{} = {:?}\n", toml_key(x.fmu_name()), g[x.index()]);
    }
    std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))
}
