//! Views of a tuning result: the [`TuneReport`] (the documented JSON contract), the
//! before/after table with a short summary, the long notes, the SVG plot and the config file
//! with the tuned gains.

use super::error::{refuse, Result, While};
use super::evaluate::{Evaluation, Shortcut};
use super::samples::{Perf, Sampler};
use super::verify::{Check, Verification};
use super::{
    Gain, Gains, Iteration, Objective, Probe, ScanPoint, StopReason, StopTest, TuneSpec, Tuned,
};
use crate::config::Config;
use crate::plot::{plot, plot_panels, Panel, PlotSpec, Series, Style};
use crate::table::{Cell, Table};
use qzs_model::variables::Var;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::Path;

/// Relative agreement required between the tuner's objective and both verifications, and
/// the relative amount by which a verification may exceed a limit.
pub const AGREEMENT: f64 = 0.005;

/// The objective before and after.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ObjectiveReport {
    /// `peak` or `rms`.
    pub kind: ObjectiveKind,
    /// Its unit.
    pub unit: &'static str,
    /// At the start gains, verified.
    pub before: f64,
    /// At the tuned gains, verified (harmonic balance with converged H).
    pub after: f64,
    /// At the tuned gains, as the search measured it.
    pub tuned: f64,
    /// Where the body transmissibility peaks at the tuned gains [rad/s] (peak objective).
    pub peak_omega: Option<f64>,
}

/// Which objective, as the JSON and `--objective` name it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum ObjectiveKind {
    /// The largest body transmissibility under the harmonic road.
    Peak,
    /// The RMS of an output on the ISO 8608 road.
    Rms,
}

impl ObjectiveKind {
    /// Of the spec's objective.
    pub fn of(o: &Objective) -> ObjectiveKind {
        match o {
            Objective::Peak => ObjectiveKind::Peak,
            Objective::Rms { .. } => ObjectiveKind::Rms,
        }
    }

    /// The name.
    pub fn name(self) -> &'static str {
        match self {
            ObjectiveKind::Peak => "peak",
            ObjectiveKind::Rms => "rms",
        }
    }

    /// What the two verifications are (`verification.hb`, `verification.fmu`).
    pub fn checks(self) -> [&'static str; 2] {
        match self {
            ObjectiveKind::Peak => ["harmonic balance", "the FMU"],
            ObjectiveKind::Rms => ["the model on the road", "the FMU on the road"],
        }
    }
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
    /// The verified value at the tuned gains (harmonic balance over the band).
    pub value: f64,
    /// The FMU's value over the band.
    pub fmu: f64,
    /// Whether the result sits on it (within 1 %).
    pub active: bool,
}

/// What the loop does at one set of gains.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Summary {
    /// Gains by FMU parameter name.
    pub gains: BTreeMap<String, f64>,
    /// The objective.
    pub objective: f64,
    /// Peak body transmissibility |X2|/z0 and where [rad/s] (peak objective).
    pub peak: Option<(f64, f64)>,
    /// Largest actuator force amplitude [N] (RMS objective: largest |force| on the road).
    pub max_force: f64,
    /// Largest suspension travel amplitude [m] (RMS objective: on the road).
    pub max_travel: f64,
    /// Largest dynamic tyre load over the static wheel load (RMS objective: on the road).
    pub max_tyre_load: f64,
    /// Sensor estimation error |Y − X2|/|X2| at the peak (y stands for the body motion; peak
    /// objective).
    pub sensor_error_at_peak: Option<f64>,
}

/// The JSON contract of `qzs tune`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TuneReport {
    /// `linear`, `hb` or `fmu`.
    pub sampler: &'static str,
    /// The FMU parameter names of the gains `[α, δ]`.
    pub gain_names: [String; 2],
    /// Tuned gains by FMU parameter name.
    pub gains: BTreeMap<String, f64>,
    /// The objective.
    pub objective: ObjectiveReport,
    /// Every limit at the result.
    pub constraints: Vec<ConstraintReport>,
    /// Distinct gain points evaluated (each a full response over the band).
    pub evaluations: usize,
    /// Steady-state responses computed (frequencies × states).
    pub responses: usize,
    /// The global scan.
    pub scan: Vec<ScanPoint>,
    /// The local searches' steps.
    pub iterations: Vec<Iteration>,
    /// Probes around the result.
    pub optimality: Vec<Probe>,
    /// Why the search stopped: `converged` or `iteration_limit`.
    pub stop: StopReason,
    /// Which test ended the last local search.
    pub stop_test: StopTest,
    /// At the start gains.
    pub before: Summary,
    /// At the tuned gains.
    pub after: Summary,
    /// The tuned gains proved on the nonlinear model and the FMU.
    pub verification: Verification,
    /// What the user must know: gains on a bound, better probes.
    pub warnings: Vec<String>,
    /// What makes the result wrong: a limit broken in a verification, verifications that
    /// disagree, a result worse than the start on the nonlinear loop. Empty on success.
    pub errors: Vec<String>,
    /// Robust tuning: each scenario before and after (empty without scenarios).
    pub scenarios: Vec<ScenarioReport>,
}

/// One scenario of a robust tuning.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ScenarioReport {
    /// Its parameter values by FMU name.
    pub values: BTreeMap<String, f64>,
    /// The objective at the start gains.
    pub before: f64,
    /// The objective at the tuned gains.
    pub after: f64,
    /// The limit it sits on at the tuned gains (within 1 %), if any.
    pub binding: Option<&'static str>,
}

/// The scenarios' reports of a tuning.
fn scenario_reports(spec: &TuneSpec, t: &Tuned) -> Vec<ScenarioReport> {
    spec.scenarios
        .iter()
        .zip(t.start.scenarios.iter().zip(&t.best.scenarios))
        .map(|(values, (before, after))| {
            let (ratio, binding) = after.limit_ratio(spec);
            ScenarioReport {
                values: values.iter().cloned().collect(),
                before: before.objective,
                after: after.objective,
                binding: binding.filter(|_| ratio >= 0.99).map(|l| l.name()),
            }
        })
        .collect()
}

/// The name a gain has in the FMU the tuner drives.
pub fn gain_name(spec: &TuneSpec, g: Gain) -> String {
    match &spec.sampler {
        Sampler::Fmu(f) => f.names.gains[g.index()].clone(),
        _ => g.fmu_name().to_string(),
    }
}

fn named(spec: &TuneSpec, g: &Gains) -> BTreeMap<String, f64> {
    Gain::ALL
        .iter()
        .map(|x| (gain_name(spec, *x), g[x.index()]))
        .collect()
}

/// The unit of the objective.
pub fn objective_unit(spec: &TuneSpec) -> &'static str {
    match spec.objective {
        Objective::Peak => "|X2|/z0",
        Objective::Rms {
            output: Perf::Accel,
            ..
        } => "m/s2",
        Objective::Rms { .. } => "m",
    }
}

/// What the objective is, for sentences: `|X2|/z0` or `RMS [unit]`.
pub fn objective_label(spec: &TuneSpec) -> String {
    match spec.objective {
        Objective::Peak => "|X2|/z0".into(),
        Objective::Rms { .. } => format!("RMS [{}]", objective_unit(spec)),
    }
}

/// The summary of an evaluation.
pub fn summary(spec: &TuneSpec, e: &Evaluation) -> Summary {
    let g = &e.gains;
    let at = e.responses.iter().min_by(|a, b| {
        (a.omega - e.peak_omega)
            .abs()
            .total_cmp(&(b.omega - e.peak_omega).abs())
    });
    let body = Perf::Body as usize;
    let err = at.map_or(f64::NAN, |r| {
        (r.y - r.perf[body]).norm() / r.perf[body].norm()
    });
    let peak = super::samples::peak(&e.responses).0;
    let harmonic = matches!(spec.objective, Objective::Peak);
    Summary {
        gains: named(spec, g),
        objective: e.objective,
        peak: harmonic.then(|| {
            (
                peak.max(e.non_periodic.iter().map(|n| n.body).fold(0.0, f64::max)),
                e.peak_omega,
            )
        }),
        max_force: e.max_force,
        max_travel: e.max_travel,
        max_tyre_load: e.max_tyre_load,
        sensor_error_at_peak: harmonic.then_some(err),
    }
}

/// Warnings about the result: gains on their bounds, what the search found.
fn warnings(spec: &TuneSpec, t: &Tuned) -> Vec<String> {
    let mut out = t.warnings.clone();
    if let Some(r) = t.best.road.filter(|r| !r.settled()) {
        out.push(format!("the loop's slowest pole has a time constant of {:.1} s: the start transient has not decayed by e⁻⁸ within the {:.0} s of settling, and the RMS includes some of it", r.time_constant, super::road::SETTLE));
    }
    for (which, e) in [("the result", &t.best), ("the start", &t.start)] {
        if e.max_tyre_load > 1.0 {
            out.push(format!("at {which} the dynamic tyre load reaches {:.3} × the static wheel load: the wheel would lift off the road, which the linear tyre model does not represent (it pulls on the road), so those numbers hold only for a tyre that stays in contact; --max-tyre-load 1 keeps the result there", e.max_tyre_load));
        }
    }
    let g = t.gains();
    for gain in spec.free.iter() {
        let (lo, hi) = spec.bounds[gain.index()];
        let x = g[gain.index()];
        if (x - lo).abs() <= 1e-3 * (hi - lo) || (hi - x).abs() <= 1e-3 * (hi - lo) {
            out.push(format!("{} = {x:.1} {} sits on its bound [{lo}, {hi}]: the optimum may lie beyond it (widen --bounds)", gain.name(), gain.unit()));
        }
    }
    out
}

/// What makes the result wrong (see [`TuneReport::errors`]).
fn errors(
    spec: &TuneSpec,
    t: &Tuned,
    v: &Verification,
    hb_before: f64,
    linear_design: bool,
) -> Vec<String> {
    let mut out = vec![];
    let names = ObjectiveKind::of(&spec.objective).checks();
    for &(l, limit) in &spec.limits {
        for (name, check) in [(names[0], &v.hb), (names[1], &v.fmu)] {
            let value = check.limit_value(l);
            if value > limit * (1.0 + AGREEMENT) {
                out.push(format!(
                    "the verification by {name} breaks --{} = {limit} {}: {value:.4}",
                    l.name().replace('_', "-"),
                    l.unit()
                ));
            }
        }
    }
    let tuned = t.best.objective;
    let differ = |a: f64, b: f64| {
        !(a.is_finite() && b.is_finite()) || (a - b).abs() > AGREEMENT * a.abs().max(b.abs())
    };
    let verified_sampler = !matches!(spec.sampler, Sampler::Linear)
        && (matches!(spec.sampler, Sampler::Hb) || spec.iso_road().is_some());
    // Skipped: a foreign FMU's variables, which harmonic balance of this model cannot verify.
    let skipped = v.hb.points == 0 && !v.hb.objective.is_finite();
    if verified_sampler && !skipped && differ(tuned, v.hb.objective) {
        out.push(format!("the tuned objective {tuned:.4} and the verification by {} {:.4} differ by more than {:.1} %", names[0], v.hb.objective, AGREEMENT * 100.0));
    }
    if !skipped && differ(v.hb.objective, v.fmu.objective) {
        out.push(format!(
            "the verifications disagree: {} = {:.4} by {}, {:.4} by {} (more than {:.1} %)",
            objective_label(spec),
            v.hb.objective,
            names[0],
            v.fmu.objective,
            names[1],
            AGREEMENT * 100.0
        ));
    }
    if let Some(why) = v.hb.realisation.and_then(|r| r.fails(spec)) {
        out.push(why);
    }
    if !verified_sampler && v.hb.objective > hb_before && !linear_design {
        out.push(format!("on the nonlinear loop the result is worse than the start: {} = {:.4} against {hb_before:.4} at the start gains (the {} sampler's model does not describe the loop at this amplitude; --accept-model-design accepts it)", objective_label(spec), v.hb.objective, spec.sampler.name()));
    }
    out
}

/// The report of a tuning and its verification; `hb_before` is the verified objective at
/// the start gains.
pub fn report(
    spec: &TuneSpec,
    t: &Tuned,
    verification: Verification,
    hb_before: f64,
    linear_design: bool,
) -> TuneReport {
    let after = summary(spec, &t.best);
    let before = summary(spec, &t.start);
    let constraints = spec
        .limits
        .iter()
        .map(|&(l, limit)| {
            let value = verification.hb.limit_value(l);
            ConstraintReport {
                name: l.name(),
                limit,
                unit: l.unit(),
                value,
                fmu: verification.fmu.limit_value(l),
                active: value >= 0.99 * limit,
            }
        })
        .collect();
    let kind = ObjectiveKind::of(&spec.objective);
    TuneReport {
        scenarios: scenario_reports(spec, t),
        warnings: warnings(spec, t),
        errors: errors(spec, t, &verification, hb_before, linear_design),
        sampler: spec.sampler.name(),
        gain_names: Gain::ALL.map(|g| gain_name(spec, g)),
        gains: named(spec, &t.gains()),
        objective: ObjectiveReport {
            kind,
            unit: objective_unit(spec),
            before: hb_before,
            after: if matches!(spec.objective, Objective::Peak) {
                verification.hb.objective
            } else {
                after.objective
            },
            tuned: t.best.objective,
            peak_omega: after.peak.map(|p| p.1),
        },
        constraints,
        evaluations: t.evaluations,
        responses: t.responses,
        scan: t.scan.clone(),
        iterations: t.iterations.clone(),
        optimality: t.optimality.clone(),
        stop: t.stop,
        stop_test: t.stop_test,
        before,
        after,
        verification,
    }
}

/// The before/after table; the summary lines as notes.
pub fn table(r: &TuneReport) -> Table {
    let mut t = Table::new(
        format!(
            "qzs tune: {} objective, {} sampler, {} gain points evaluated ({} steady-state responses)",
            r.objective.kind.name(), r.sampler, r.evaluations, r.responses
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
    for (name, gain) in r.gain_names.iter().zip(Gain::ALL) {
        row(name, r.before.gains[name], r.after.gains[name], gain.unit());
    }
    row(
        "objective (verified)",
        r.objective.before,
        r.objective.after,
        r.objective.unit,
    );
    if let (Some(b), Some(a)) = (r.before.peak, r.after.peak) {
        row("peak |X2|/z0", b.0, a.0, "-");
        row("peak frequency", b.1, a.1, "rad/s");
    }
    let max = if r.objective.kind == ObjectiveKind::Rms {
        "3σ"
    } else {
        "max"
    };
    row(
        &format!("{max} actuator force"),
        r.before.max_force,
        r.after.max_force,
        "N",
    );
    row(
        &format!("{max} suspension travel"),
        r.before.max_travel,
        r.after.max_travel,
        "m",
    );
    row(
        &format!("{max} dynamic tyre load"),
        r.before.max_tyre_load,
        r.after.max_tyre_load,
        "× static",
    );
    if let (Some(b), Some(a)) = (r.before.sensor_error_at_peak, r.after.sensor_error_at_peak) {
        row("sensor error at the peak", b, a, "|Y−X2|/|X2|");
    }
    t.notes = summary_lines(r);
    t
}

/// The short summary: stop, optimality, limits, verification figures, warnings, errors.
pub fn summary_lines(r: &TuneReport) -> Vec<String> {
    let mut out = Vec::new();
    let feasible = r.scan.iter().filter(|s| s.feasible).count();
    out.push(format!("search: global scan of {} gain points ({feasible} feasible), {} trust-region steps ({} accepted)", r.scan.len(), r.iterations.len(), r.iterations.iter().filter(|i| i.accepted).count()));
    out.push(match r.stop {
        StopReason::Converged => format!("stopped: converged ({})", r.stop_test.describe()),
        StopReason::IterationLimit => "stopped: iteration limit before convergence (the best verified point is reported; raise --max-iterations)".to_string(),
    });
    out.push(optimality_line(r));
    for sc in &r.scenarios {
        let label: Vec<String> = sc
            .values
            .iter()
            .map(|(n, v)| format!("{n} = {v}"))
            .collect();
        out.push(format!(
            "scenario {}: objective {:.4} → {:.4}{}",
            label.join(", "),
            sc.before,
            sc.after,
            sc.binding.map_or(String::new(), |b| format!(", on {b}"))
        ));
    }
    for c in &r.constraints {
        out.push(format!(
            "limit {} = {} {}: {:.4} by {}, {:.4} by {}{}",
            c.name,
            c.limit,
            c.unit,
            c.value,
            r.objective.kind.checks()[0],
            c.fmu,
            r.objective.kind.checks()[1],
            if c.active { " (active)" } else { "" }
        ));
    }
    let [hb, fmu] = r.objective.kind.checks();
    for (name, v) in [(hb, &r.verification.hb), (fmu, &r.verification.fmu)] {
        out.push(verification_line(r, name, v));
    }
    out.extend(r.warnings.iter().map(|w| format!("warning: {w}")));
    out.extend(r.errors.iter().map(|e| format!("error: {e}")));
    out
}

fn optimality_line(r: &TuneReport) -> String {
    let n = r.optimality.len();
    let feasible: Vec<&Probe> = r.optimality.iter().filter(|p| p.feasible).collect();
    let best = feasible
        .iter()
        .min_by(|a, b| a.objective.total_cmp(&b.objective));
    let better = r.optimality.iter().filter(|p| p.better).count();
    match best {
        Some(b) => format!("optimality: {n} probes (each tuned gain ±1 % and ±10 %, or a small absolute step near 0): {} feasible, {better} better; the best feasible probe ({}) reaches {:.6} against {:.6}", feasible.len(), b.step, b.objective, r.objective.tuned),
        None => format!("optimality: {n} probes (each tuned gain ±1 % and ±10 %): none feasible"),
    }
}

fn verification_line(r: &TuneReport, name: &str, v: &Check) -> String {
    if !v.objective.is_finite() {
        return format!("verification by {name}: skipped ({})", v.notes.join("; "));
    }
    if r.objective.kind == ObjectiveKind::Rms {
        return format!("verification by {name}: RMS {:.4} {}, 3σ force {:.1} N, 3σ travel {:.4} m, 3σ tyre load {:.4} × static ({} run(s))", v.objective, r.objective.unit, v.max_force, v.max_travel, v.max_tyre_load, v.points);
    }
    format!("verification by {name}: |X2|/z0 = {:.4} at {:.3} rad/s, max force {:.1} N, max travel {:.4} m, max tyre load {:.4} ({} {})", v.objective, v.peak_omega, v.max_force, v.max_travel, v.max_tyre_load, v.points, if name == r.objective.kind.checks()[1] { "runs" } else { "stable states" })
}

/// A search value, `≥` in front where it is a lower bound (windows not measured).
fn at_least(v: f64, lower_bound: bool) -> String {
    format!("{}{v:.6}", if lower_bound { "≥ " } else { "" })
}

/// The scan's mark of an infeasible point, and why its values are lower bounds.
fn infeasibility(feasible: bool, cut: Option<Shortcut>) -> &'static str {
    match (feasible, cut) {
        (true, _) => "",
        (false, None) => " (infeasible)",
        (false, Some(Shortcut::PeriodicStates)) => " (infeasible on its periodic states alone; lower bound: windows without a periodic state not measured)",
        (false, Some(Shortcut::BranchStates)) => " (infeasible on the stable states of its continued branches alone; lower bound: sweeps and windows without a periodic state not measured)",
        (false, Some(Shortcut::FirstWindows)) => " (infeasible on its periodic states and the first windows without a periodic state; lower bound: the other windows not measured)",
    }
}

/// Every note: the scan, the iteration log, the probes, the verifications' notes.
pub fn long_notes(r: &TuneReport) -> Vec<String> {
    let mut out = vec![];
    for s in &r.scan {
        out.push(format!(
            "scan: α = {:.3} N/m, δ = {:.3} N·s/m: objective {}{}",
            s.gains[0],
            s.gains[1],
            at_least(s.objective, s.windows_skipped),
            infeasibility(s.feasible, s.cut)
        ));
    }
    for it in &r.iterations {
        let kind = if it.kind == super::StepKind::Convex {
            format!(
                "convex step, predicted {:.6}, ratio {:.3}, trust radius {:.3e}",
                it.predicted, it.ratio, it.trust_radius
            )
        } else {
            format!(
                "probes' linear model step, predicted {:.6}, box {:.3e} of each gain",
                it.predicted, it.trust_radius
            )
        };
        out.push(format!(
            "search {} step {}: α = {:.3} N/m, δ = {:.3} N·s/m, objective {:.6} ({kind}), {}",
            it.search,
            it.iteration,
            it.gains[0],
            it.gains[1],
            it.objective,
            if it.accepted { "accepted" } else { "rejected" }
        ));
    }
    for p in &r.optimality {
        out.push(format!(
            "probe {}: α = {:.3} N/m, δ = {:.3} N·s/m: objective {}, limits {}{:?}, {}{}",
            p.step,
            p.gains[0],
            p.gains[1],
            at_least(p.objective, p.windows_skipped),
            if p.windows_skipped { "≥ " } else { "" },
            p.limits,
            if p.feasible { "feasible" } else { "infeasible" },
            if p.better { ", better" } else { "" }
        ));
    }
    let [hb, fmu] = r.objective.kind.checks();
    for (name, v) in [(hb, &r.verification.hb), (fmu, &r.verification.fmu)] {
        out.extend(
            v.notes
                .iter()
                .map(|n| format!("verification by {name}: {n}")),
        );
    }
    out
}

/// The evaluations a plot draws, labelled: before and after, or each scenario of a robust
/// tuning before and after (their worst case has no curve of its own).
fn shown<'a>(
    spec: &TuneSpec,
    before: &'a Evaluation,
    after: &'a Evaluation,
) -> Vec<(String, &'a Evaluation)> {
    let mut out: Vec<(String, &Evaluation)> = vec![];
    for (label, e) in [("before", before), ("after", after)] {
        if e.scenarios.is_empty() {
            out.push((label.to_string(), e));
        }
        for (part, values) in e.scenarios.iter().zip(&spec.scenarios) {
            out.push((
                format!("{label}, {}", super::scenario_label(values)),
                &**part,
            ));
        }
    }
    out
}

/// Transmissibility before and after against ω (stable states solid, unstable dashed, on
/// every branch; the verified peak after marked), and below it each limit's use
/// (value/limit) after, against the limit at 1.
pub fn plot_result(
    path: &Path,
    spec: &TuneSpec,
    cfg: &Config,
    t: &Tuned,
    after: Option<&Evaluation>,
) -> Result<()> {
    let z0 = cfg.harmonic_road().z0;
    let after = after.unwrap_or(&t.best);
    let mut series = vec![];
    for (k, (label, e)) in shown(spec, &t.start, after).into_iter().enumerate() {
        series.extend(transmissibility_series(e, &label, k, z0));
    }
    if after.objective.is_finite() && after.peak_omega.is_finite() {
        series.push(Series {
            name: format!(
                "peak after: {:.3} at {:.2} rad/s",
                after.objective, after.peak_omega
            ),
            segments: vec![vec![(after.peak_omega, after.objective)]],
            style: Style::Dots,
            color: usize::MAX,
        });
    }
    let mut panels = vec![Panel {
        y_label: "|X2|/z0 [-]".into(),
        log_y: false,
        series,
    }];
    if !spec.limits.is_empty() {
        panels.push(limit_panel(spec, after));
    }
    Ok(plot_panels(
        path,
        "qzs tune: body transmissibility before and after, and the limits' use after",
        "ω [rad/s]",
        &panels,
    )?)
}

/// The transmissibility of `e` (its curve, or its samples where it has none) and its
/// non-periodic windows, named after `label`, in colour `k`.
fn transmissibility_series(e: &Evaluation, label: &str, k: usize, z0: f64) -> Vec<Series> {
    let mut series = vec![];
    match &e.curve {
        Some(c) => {
            let parts =
                crate::views::freq::curve_series(std::slice::from_ref(c), Var::BodyX, false, k);
            for mut s in parts {
                let unstable = if s.style == Style::Dashed {
                    " (unstable)"
                } else {
                    ""
                };
                s.name = format!("|X2|/z0 {label}{unstable}");
                for seg in &mut s.segments {
                    seg.iter_mut().for_each(|p| p.1 /= z0);
                }
                series.push(s);
            }
        }
        None => {
            let mut pts: Vec<(f64, f64)> =
                e.responses.iter().map(|r| (r.omega, r.body())).collect();
            pts.sort_by(|a, b| a.0.total_cmp(&b.0));
            series.push(Series::line(format!("|X2|/z0 {label}"), pts, k));
        }
    }
    if !e.non_periodic.is_empty() {
        series.push(Series {
            name: format!("non-periodic motion {label} (±peak/z0)"),
            segments: vec![e.non_periodic.iter().map(|n| (n.omega, n.body)).collect()],
            style: Style::Dots,
            color: k,
        });
    }
    series
}

/// Each limit's value over its limit against ω after tuning, and the limit (1) dashed.
fn limit_panel(spec: &TuneSpec, after: &Evaluation) -> Panel {
    let mut series = vec![];
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for (k, &(l, v)) in spec.limits.iter().enumerate() {
        let mut pts: Vec<(f64, f64)> = after
            .responses
            .iter()
            .map(|r| (r.omega, r.limit_value(l) / v))
            .collect();
        pts.sort_by(|a, b| a.0.total_cmp(&b.0));
        if let (Some(first), Some(last)) = (pts.first(), pts.last()) {
            (lo, hi) = (lo.min(first.0), hi.max(last.0));
        }
        series.push(Series::line(format!("{} / limit after", l.name()), pts, k));
    }
    if lo < hi {
        series.push(Series {
            name: "the limit".into(),
            segments: vec![vec![(lo, 1.0), (hi, 1.0)]],
            style: Style::Dashed,
            color: usize::MAX,
        });
    }
    Panel {
        y_label: "value / limit [-]".into(),
        log_y: false,
        series,
    }
}

/// Checks that `path` can be written (before any computation): its folder exists.
pub fn check_writable(path: &Path, option: &str) -> Result<()> {
    let dir = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    if !dir.is_dir() {
        refuse!(
            "{option} {}: the folder {} does not exist",
            path.display(),
            dir.display()
        );
    }
    if path.is_dir() {
        refuse!("{option} {}: is a folder", path.display());
    }
    Ok(())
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
    let mut numerics = toml::Table::new();
    numerics.insert(
        "numerics".into(),
        toml::Value::try_from(cfg.numerics).doing(|| "the numerical settings as TOML".into())?,
    );
    text += &format!(
        "\n{}",
        toml::to_string(&numerics).doing(|| "the numerical settings as TOML".into())?
    );
    Ok(std::fs::write(path, text).map_err(crate::file::FileError::of("writing", path))?)
}

/// One point of a trade-off front.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FrontPoint {
    /// The limit's value.
    pub limit: f64,
    /// The objective before and after (verified, harmonic balance with converged H).
    pub objective: FrontObjective,
    /// Tuned gains by FMU parameter name (empty where the limit cannot be met).
    pub gains: BTreeMap<String, f64>,
    /// The limit the result sits on (within 1 %), if any.
    pub binding: Option<&'static str>,
    /// Why there is no result at this limit, if there is none.
    pub error: Option<String>,
    /// Why the result does not hold on another realisation of the RMS objective's road (see
    /// [`super::verify::Realisation::fails`]), if it does not.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub warning: Option<String>,
}

impl FrontPoint {
    /// The point of a limit value without a result, and why.
    pub fn failed(limit: f64, why: String) -> FrontPoint {
        FrontPoint {
            limit,
            objective: FrontObjective {
                before: f64::NAN,
                after: f64::NAN,
                tuned: f64::NAN,
            },
            gains: Default::default(),
            binding: None,
            error: Some(why),
            warning: None,
        }
    }
}

/// A comparison curve beside the front: another gain set, or the linear model's prediction.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FrontCurve {
    /// The tuned gains.
    pub set: Vec<Gain>,
    /// The tuned gains' names.
    pub gains: Vec<String>,
    /// `linear` (the linear model's predicted optimum) or `nonlinear` (verified).
    pub model: &'static str,
    /// `[limit, objective]` where the limit can be met.
    pub points: Vec<[f64; 2]>,
}

impl FrontCurve {
    /// The curve of `pts`, reading each objective with `value`.
    pub fn of(
        (set, gains): (Vec<Gain>, Vec<String>),
        linear: bool,
        pts: &[FrontPoint],
        value: fn(&FrontObjective) -> f64,
    ) -> FrontCurve {
        FrontCurve {
            set,
            gains,
            model: if linear { "linear" } else { "nonlinear" },
            points: pts
                .iter()
                .filter(|p| p.error.is_none() && value(&p.objective).is_finite())
                .map(|p| [p.limit, value(&p.objective)])
                .collect(),
        }
    }
}

/// A front point's objective.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FrontObjective {
    /// At the start gains.
    pub before: f64,
    /// At the tuned gains, verified.
    pub after: f64,
    /// At the tuned gains, as the search measured it.
    pub tuned: f64,
}

/// The trade-off front (`qzs tune --sweep`), the JSON contract.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FrontReport {
    /// The limit swept.
    pub limit: &'static str,
    /// Its unit.
    pub unit: &'static str,
    /// The objective's unit.
    pub objective_unit: &'static str,
    /// The tuned gains' names.
    pub gains: Vec<String>,
    /// The tuned gains.
    pub set: Vec<Gain>,
    /// One point per limit value, in increasing order.
    pub front: Vec<FrontPoint>,
    /// Comparison curves: α alone (when α and δ are tuned) and the linear model's predicted
    /// optimum for each gain set.
    pub curves: Vec<FrontCurve>,
}

/// The front as a table.
pub fn front_table(r: &FrontReport) -> Table {
    let mut cols = vec![
        format!("{} [{}]", r.limit, r.unit),
        format!("objective before [{}]", r.objective_unit),
        format!("objective after [{}]", r.objective_unit),
    ];
    cols.extend(r.gains.iter().cloned());
    cols.push("binding".into());
    let cols: Vec<&str> = cols.iter().map(String::as_str).collect();
    let mut t = Table::new(
        format!(
            "qzs tune --sweep: the optimum against the {} limit",
            r.limit
        ),
        &cols,
    );
    for p in &r.front {
        let mut row = vec![Cell::Num(p.limit), Cell::Num(p.objective.before)];
        row.push(if p.error.is_some() {
            Cell::from("-")
        } else {
            Cell::Num(p.objective.after)
        });
        for g in &r.gains {
            row.push(p.gains.get(g).map_or(Cell::from("-"), |v| Cell::Num(*v)));
        }
        row.push(Cell::from(p.binding.unwrap_or(if p.error.is_some() {
            "cannot be met"
        } else {
            "none"
        })));
        t.push(row);
    }
    t.notes = r
        .front
        .iter()
        .filter_map(|p| {
            p.error
                .as_ref()
                .map(|e| format!("{} = {}: {e}", r.limit, p.limit))
        })
        .collect();
    t.notes.extend(r.front.iter().filter_map(|p| {
        p.warning
            .as_ref()
            .map(|w| format!("warning: {} = {}: {w}", r.limit, p.limit))
    }));
    for c in &r.curves {
        let pts: Vec<String> = c
            .points
            .iter()
            .map(|p| format!("{} → {:.4}", p[0], p[1]))
            .collect();
        let what = if c.model == "linear" {
            "the linear model's predicted optimum"
        } else {
            "nonlinear, verified"
        };
        t.notes.push(format!(
            "{}, {what}: {}",
            c.gains.join(" + "),
            pts.join(", ")
        ));
    }
    t
}

/// The front as an SVG: the optimal objective against the limit.
pub fn plot_front(path: &Path, r: &FrontReport) -> Result<()> {
    let pts: Vec<(f64, f64)> = r
        .front
        .iter()
        .filter(|p| p.error.is_none())
        .map(|p| (p.limit, p.objective.after))
        .collect();
    let before: Vec<(f64, f64)> = r
        .front
        .iter()
        .map(|p| (p.limit, p.objective.before))
        .collect();
    // One colour per gain set: the front's own set is colour 0.
    let colour = |set: &[Gain]| usize::from(set != r.set.as_slice());
    let symbols =
        |set: &[Gain]| -> String { set.iter().map(|g| g.symbol()).collect::<Vec<_>>().join("+") };
    let mut series = vec![Series::line(
        format!("{}: nonlinear, verified", symbols(&r.set)),
        pts,
        0,
    )];
    for c in &r.curves {
        let linear = c.model == "linear";
        series.push(Series {
            name: format!(
                "{}: {}",
                symbols(&c.set),
                if linear {
                    "linear model"
                } else {
                    "nonlinear, verified"
                }
            ),
            segments: vec![c.points.iter().map(|p| (p[0], p[1])).collect()],
            style: if linear { Style::Dashed } else { Style::Solid },
            color: colour(&c.set),
        });
    }
    series.push(Series {
        name: "start gains".into(),
        segments: vec![before],
        style: Style::Dots,
        color: 2,
    });
    let ps = PlotSpec::new(
        format!(
            "qzs tune: the trade-off front (optimal objective against the {} limit)",
            r.limit
        ),
        format!("{} [{}]", r.limit, r.unit),
        format!("objective [{}]", r.objective_unit),
    );
    Ok(plot(path, &ps, &series)?)
}
