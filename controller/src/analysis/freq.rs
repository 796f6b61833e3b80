//! Frequency (or other parameter) response curves by harmonic balance with continuation,
//! stability, folds and the jumps of up- and down-sweeps (the paper's Figs 6, 7, 13, 15).
//!
//! Stages: a [`FreqSpec`] (the problem, validated against the plant) → [`compute_curve`]
//! (continuation from both ends, Floquet stability, sweeps, branch switching) → a [`Curve`]
//! with typed [`Event`]s → views ([`curves_table`], [`curve_series`]).

use crate::hb::continuation::{continue_branch, Branch, Family, StopReason};
use crate::hb::stability::max_multiplier;
use crate::hb::sweep::{sweep, Jump, Sweep};
use crate::hb::{amplitude_phase, HarmonicBalance, HbSolution, Oscillator};
use crate::plants::{Param, PlantFamily, PlantSystem};
use crate::plot::{Series, Style};
use crate::settings::NumericalSettings;
use crate::table::{Cell, Table};
use anyhow::{bail, Context, Result};
use qzs_fmu::model::spring::StrokeProblem;
use qzs_fmu::variables::{lookup, Var};
use rayon::prelude::*;

/// Largest number of harmonics accepted.
pub const MAX_HARMONICS: usize = 50;

/// What to compute.
#[derive(Clone, Debug, PartialEq)]
pub struct FreqSpec {
    /// Continuation parameter.
    pub param: Param,
    /// Start value.
    pub from: f64,
    /// End value.
    pub to: f64,
    /// Number of harmonics.
    pub harmonics: usize,
    /// Outputs reported (FMU output variables); the first measures the sweeps.
    pub outputs: Vec<Var>,
    /// Whether to compute Floquet stability (and hence sweeps and branch switching).
    pub stability: bool,
    /// Numerical settings.
    pub numerics: NumericalSettings,
}

/// Checks a number of harmonics; the error names the option.
pub fn check_harmonics(h: usize) -> Result<()> {
    if !(1..=MAX_HARMONICS).contains(&h) {
        bail!("--harmonics: must be in [1, {MAX_HARMONICS}], got {h}");
    }
    Ok(())
}

impl FreqSpec {
    /// Checks the outputs, the harmonics and the range against the parameter's own limits on
    /// `base`; errors name the option.
    pub fn validate(&self, base: &PlantSystem) -> Result<()> {
        if self.outputs.is_empty() {
            bail!("--outputs: name at least one output");
        }
        check_harmonics(self.harmonics)?;
        self.numerics.validate().map_err(anyhow::Error::msg)?;
        let (name, unit) = (self.param.name(), self.param.unit());
        if !(self.from.is_finite() && self.to.is_finite()) || self.from == self.to {
            bail!(
                "--from/--to: need two different finite values of {name}, got {} and {}",
                self.from,
                self.to
            );
        }
        let lim = self.param.limits(base);
        let range = match (lim.lo.is_finite(), lim.hi.is_finite()) {
            (true, true) => format!("{} < {name} < {} {unit}", lim.lo, lim.hi),
            (true, false) => format!("{name} > {} {unit}", lim.lo),
            (false, true) => format!("{name} < {} {unit}", lim.hi),
            (false, false) => "a finite value".to_string(),
        };
        for v in [self.from, self.to] {
            if !(v > lim.lo && v < lim.hi) {
                bail!("--from/--to: {name} = {v} {unit} is outside the range it may take, {range}");
            }
        }
        Ok(())
    }
}

/// Up- or down-sweep.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Direction {
    /// Parameter increasing.
    Up,
    /// Parameter decreasing.
    Down,
}

impl Direction {
    /// `"up-sweep"` or `"down-sweep"`.
    pub fn name(self) -> &'static str {
        match self {
            Direction::Up => "up-sweep",
            Direction::Down => "down-sweep",
        }
    }
}

/// Something that happens along a curve.
#[derive(Clone, Debug, PartialEq)]
pub enum Event {
    /// A fold (limit point) at branch point `index`, located at `param`.
    Fold {
        /// Parameter value.
        param: f64,
        /// Nearest branch point.
        index: usize,
    },
    /// A sweep leaves a stable part of the branch (at a fold or a secondary bifurcation).
    Jump {
        /// Which sweep.
        direction: Direction,
        /// Where from and to.
        jump: Jump,
    },
    /// Branch switching found a coexisting periodic state and continued it.
    BranchSwitched {
        /// Parameter value where the symmetric branch is unstable.
        param: f64,
        /// Constant term of the sensor stroke u on the new state [m].
        sensor_offset: f64,
    },
    /// Time simulation from an unstable state does not settle on a periodic orbit.
    NotPeriodic {
        /// Parameter value.
        param: f64,
    },
    /// Continuation ended early.
    Stopped(StopReason),
    /// The largest sensor stroke on a stable state is physically questionable.
    Stroke {
        /// Parameter value where the stroke is largest.
        param: f64,
        /// Why.
        problem: StrokeProblem,
    },
    /// λ0 > λ0*: the sensor is bistable.
    Bistable {
        /// Linear stiffness β [N/m] (negative).
        beta: f64,
    },
}

/// One computed curve.
#[derive(Clone, Debug)]
pub struct Curve {
    /// Legend label.
    pub label: String,
    /// The family continued.
    pub family: PlantFamily,
    /// The branches, joined.
    pub branch: Branch,
    /// Up-sweep path (empty without stability).
    pub up: Sweep,
    /// Down-sweep path (empty without stability).
    pub down: Sweep,
    /// What happens along the curve.
    pub events: Vec<Event>,
}

fn empty_sweep() -> Sweep {
    Sweep {
        path: vec![],
        jumps: vec![],
    }
}

impl Curve {
    /// The system at branch point `i`.
    pub fn system(&self, i: usize) -> PlantSystem {
        self.family.system(self.branch.points[i].solution.param)
    }

    /// Harmonic coefficients of `output` at branch point `i`.
    pub fn coeffs(&self, output: Var, i: usize) -> Vec<f64> {
        self.system(i)
            .output_coeffs(&self.branch.points[i].solution, output)
    }

    /// Amplitude and phase [rad] of the first harmonic of `output` at branch point `i`.
    pub fn first_harmonic(&self, output: Var, i: usize) -> (f64, f64) {
        let c = self.coeffs(output, i);
        amplitude_phase(c[1], c[2])
    }

    /// Branch number (1-based) of point `i`.
    pub fn branch_of(&self, i: usize) -> usize {
        self.branch.breaks.iter().filter(|&&b| b <= i).count() + 1
    }

    /// Number of coexisting branches.
    pub fn branch_count(&self) -> usize {
        self.branch.breaks.len() + 1
    }

    /// Whether branch switching found a coexisting periodic state.
    pub fn switched(&self) -> bool {
        self.events
            .iter()
            .any(|e| matches!(e, Event::BranchSwitched { .. }))
    }

    /// Recomputes the up- and down-sweeps, measured by the amplitude of `output`.
    fn sweeps(&mut self, output: Var) {
        let amp: Vec<f64> = (0..self.branch.points.len())
            .map(|i| self.first_harmonic(output, i).0)
            .collect();
        self.up = sweep(&self.branch, true, |i| amp[i]);
        self.down = sweep(&self.branch, false, |i| amp[i]);
    }

    /// The events derived from the branch and the sweeps (folds, jumps, early stops).
    fn derived_events(&self) -> Vec<Event> {
        let mut events = vec![];
        let mut seen: Vec<f64> = vec![];
        for f in &self.branch.folds {
            if !seen
                .iter()
                .any(|&q| (q - f.param).abs() <= 1e-6 * q.abs().max(1.0))
            {
                seen.push(f.param);
                events.push(Event::Fold {
                    param: f.param,
                    index: f.index,
                });
            }
        }
        for (direction, s) in [(Direction::Up, &self.up), (Direction::Down, &self.down)] {
            events.extend(s.jumps.iter().map(|j| Event::Jump {
                direction,
                jump: j.clone(),
            }));
        }
        events.extend(self.branch.stopped.iter().map(|s| Event::Stopped(*s)));
        events
    }

    /// The largest sensor stroke max |u(t)| over the stable points (all points without
    /// stability), if it is physically questionable.
    fn stroke_event(&self) -> Option<Event> {
        let (param, stroke) = (0..self.branch.points.len())
            .filter(|&i| self.branch.points[i].stable() != Some(false))
            .map(|i| {
                let peak = peak_value(&self.coeffs(Var::SensorU, i));
                (self.branch.points[i].solution.param, peak)
            })
            .fold((0.0, 0.0), |a, b| if b.1 > a.1 { b } else { a });
        let spring = self.family.system(param).params.sensor.spring;
        spring
            .check_stroke(stroke)
            .map(|problem| Event::Stroke { param, problem })
    }
}

/// The largest `|y(t)|` over one period of the signal with harmonic coefficients `c`
/// (`[c0, a1, b1, …]`), sampled at 32 points per highest harmonic.
pub fn peak_value(c: &[f64]) -> f64 {
    let h = c.len() / 2;
    let n = 32 * h.max(1);
    (0..n)
        .map(|j| {
            let th = 2.0 * std::f64::consts::PI * j as f64 / n as f64;
            let y: f64 = (1..=h)
                .map(|k| c[2 * k - 1] * (k as f64 * th).cos() + c[2 * k] * (k as f64 * th).sin())
                .sum();
            (c[0] + y).abs()
        })
        .fold(0.0, f64::max)
}

/// The curve of `base` continued from both ends (no stability yet).
fn continue_both_ends(
    hb: &HarmonicBalance,
    family: &PlantFamily,
    spec: &FreqSpec,
    label: &str,
) -> Result<Branch> {
    let cont = &spec.numerics.continuation;
    let first = family.system(spec.from).solve(hb).with_context(|| {
        format!(
            "{label}: no harmonic-balance solution at the start value {}",
            spec.from
        )
    })?;
    let forward = continue_branch(hb, family, &first.coeffs, cont.run(spec.from, spec.to))
        .with_context(|| format!("{label}: continuation failed"))?;
    // Continue back from the end too: where the forward branch does not come down to the
    // solution found at the end, the two are coexisting branches and both are kept.
    let mut branches = vec![];
    let end_sys = family.system(spec.to);
    if let Ok(last) = end_sys.solve(hb) {
        let scale = last.coeffs.amax().max(1e-12);
        let forward_end = forward
            .points
            .last()
            .and_then(|p| hb.solve(&end_sys, &p.solution.coeffs).ok());
        let same = forward_end.is_some_and(|(c, _)| {
            (&c - &last.coeffs).amax() < spec.numerics.matching.same_end * scale
        });
        if !same {
            if let Ok(b) = continue_branch(hb, family, &last.coeffs, cont.run(spec.to, spec.from)) {
                branches.push(b);
            }
        }
    }
    branches.insert(0, forward);
    Ok(Branch::join(branches))
}

/// Floquet stability of every point of `branch`, in parallel.
fn add_stability(branch: &mut Branch, family: &PlantFamily) {
    branch.points.par_iter_mut().for_each(|p| {
        let sys = family.system(p.solution.param);
        p.max_multiplier = Some(max_multiplier(&sys, &p.solution));
    });
}

/// Continues one curve of `base` (its road frequency is used when the parameter is not ω).
pub fn compute_curve(label: String, base: PlantSystem, spec: &FreqSpec) -> Result<Curve> {
    let mut hb = HarmonicBalance::new(spec.harmonics);
    hb.newton = spec.numerics.newton;
    let family = PlantFamily {
        base,
        param: spec.param,
    };
    let mut branch = continue_both_ends(&hb, &family, spec, &label)?;
    if spec.stability {
        add_stability(&mut branch, &family);
    }
    let mut curve = Curve {
        label,
        family,
        branch,
        up: empty_sweep(),
        down: empty_sweep(),
        events: vec![],
    };
    let beta = curve.family.base.params.sensor.spring.beta();
    if beta < -1e-9 {
        curve.events.push(Event::Bistable { beta });
    }
    if spec.stability {
        curve.sweeps(spec.outputs[0]);
        switch_branches(&mut curve, &hb, spec);
    }
    let derived = curve.derived_events();
    curve.events.splice(0..0, derived);
    curve.events.extend(curve.stroke_event());
    Ok(curve)
}

/// Branch points just past each loss of stability without a fold: where to look for a
/// coexisting state.
fn switching_candidates(curve: &Curve) -> Vec<usize> {
    let n = curve.branch.points.len();
    [&curve.up, &curve.down]
        .into_iter()
        .flat_map(|s| s.jumps.iter().filter(|j| !j.at_fold))
        .filter_map(|j| {
            let i = j.from;
            [i.wrapping_sub(1), i + 1].into_iter().find(|&k| {
                k < n && curve.branch.linked(i, k) && curve.branch.points[k].stable() == Some(false)
            })
        })
        .collect()
}

/// Whether `sol` lies on a known branch: on a segment of `branch` (or of `found`) whose
/// parameter values bracket its own, within the matching tolerance of the interpolated point.
fn on_known_branch(branch: &Branch, found: &[Branch], sol: &HbSolution, tol: f64) -> bool {
    let scale = sol.coeffs.amax().max(1e-12);
    std::iter::once(branch).chain(found).any(|b| {
        (1..b.points.len()).any(|i| {
            let (p, q) = (&b.points[i - 1].solution, &b.points[i].solution);
            if !b.linked(i - 1, i) || (p.param - sol.param) * (q.param - sol.param) > 0.0 {
                return false;
            }
            let s = if q.param != p.param {
                (sol.param - p.param) / (q.param - p.param)
            } else {
                0.0
            };
            let mid = &p.coeffs + (&q.coeffs - &p.coeffs) * s;
            (&mid - &sol.coeffs).amax() < tol * scale
        })
    })
}

/// At every loss of stability without a fold, look for the stable periodic state nearby by
/// time simulation from the unstable point (slightly perturbed); if the motion settles on a
/// periodic orbit off the known branches, continue it both ways as a coexisting branch; if it
/// does not settle, record that the steady state there is not periodic.
fn switch_branches(curve: &mut Curve, hb: &HarmonicBalance, spec: &FreqSpec) {
    let mut found: Vec<Branch> = vec![];
    for k in switching_candidates(curve) {
        let p = &curve.branch.points[k];
        let param = p.solution.param;
        let sys = curve.family.system(param);
        let (mut x0, v0) = p.solution.initial_state(sys.dofs());
        // Nudge the sensor off the symmetric orbit.
        x0[sys.sensor()] += 1e-3 * p.solution.coeffs.amax().max(1e-6);
        let settle = spec.numerics.settle;
        let Some(mut sol) = sys.settle(hb, &x0, &v0, settle.max_periods, settle.tolerance) else {
            curve.events.push(Event::NotPeriodic { param });
            continue;
        };
        sol.param = param;
        if on_known_branch(
            &curve.branch,
            &found,
            &sol,
            spec.numerics.matching.known_branch,
        ) {
            continue;
        }
        for end in [spec.from, spec.to] {
            let run = spec.numerics.continuation.run(param, end);
            if let Ok(b) = continue_branch(hb, &curve.family, &sol.coeffs, run) {
                found.push(b);
            }
        }
        let sensor_offset = sys.output_coeffs(&sol, Var::SensorU)[0];
        curve.events.push(Event::BranchSwitched {
            param,
            sensor_offset,
        });
    }
    if found.is_empty() {
        return;
    }
    for b in found.iter_mut() {
        add_stability(b, &curve.family);
    }
    let main = std::mem::replace(&mut curve.branch, Branch::join(vec![]));
    curve.branch = Branch::join(std::iter::once(main).chain(found).collect());
    curve.sweeps(spec.outputs[0]);
}

/// Curves for several values of α (or just the configured one), computed in parallel.
pub fn compute_curves(base: &PlantSystem, alphas: &[f64], spec: &FreqSpec) -> Result<Vec<Curve>> {
    let jobs: Vec<(String, PlantSystem)> = if alphas.is_empty() {
        let label = if spec.param == Param::Alpha {
            "curve".to_string()
        } else {
            format!("α = {}", base.params.feedback.alpha)
        };
        vec![(label, base.clone())]
    } else {
        alphas
            .iter()
            .map(|&a| {
                let mut s = base.clone();
                s.params.feedback.alpha = a;
                (format!("α = {a}"), s)
            })
            .collect()
    };
    jobs.into_par_iter()
        .map(|(label, sys)| compute_curve(label, sys, spec))
        .collect()
}

/// The FMU name of an output variable.
pub fn output_name(v: Var) -> &'static str {
    lookup(v as u32).expect("a table variable").name
}

/// The sentence for `event` on `curve`, amplitudes measured by `out`.
pub fn describe(curve: &Curve, event: &Event, param: Param, out: Var) -> String {
    let (label, p, o) = (&curve.label, param.label(), output_name(out));
    let amp = |i: usize| curve.first_harmonic(out, i).0;
    match event {
        Event::Fold { param, index } => format!("{label}: fold at {p} = {param:.6}, |{o}| = {:.6e}", amp(*index)),
        Event::Jump { direction, jump } => {
            let (name, from, to) = (direction.name(), amp(jump.from), amp(jump.to));
            let onto = if curve.branch_of(jump.to) != curve.branch_of(jump.from) {
                format!(" onto branch {}", curve.branch_of(jump.to))
            } else {
                String::new()
            };
            let land = curve.branch.points[jump.to].solution.param;
            if jump.at_fold {
                format!("{label}: {name} jumps at the fold {p} = {:.6} from |{o}| = {from:.6e} to {to:.6e}{onto}", jump.param)
            } else if onto.is_empty() {
                format!("{label}: {name} loses stability at {p} = {:.6} without a fold (secondary bifurcation, |{o}| = {from:.6e}); no stable periodic state was found on a continued branch until {land:.6}", jump.param)
            } else {
                format!("{label}: {name} loses stability at {p} = {:.6} without a fold (secondary bifurcation) and continues{onto} at {land:.6}, |{o}| = {to:.6e}", jump.param)
            }
        }
        Event::BranchSwitched { param, sensor_offset } => format!("{label}: at {p} = {param:.6} the symmetric branch is unstable; time simulation settles on a coexisting periodic state (constant term of sensor.u = {sensor_offset:.4e} m), continued as a new branch"),
        Event::NotPeriodic { param } => format!("{label}: at {p} = {param:.6} time simulation from the unstable state does not settle on a periodic orbit of the excitation period: the steady state there is not periodic (quasi-periodic, chaotic or subharmonic)"),
        Event::Stopped(why) => format!("{label}: continuation stopped early: {why}"),
        Event::Stroke { param, problem } => format!("{label}: warning: at {p} = {param:.6} {problem}"),
        Event::Bistable { beta } => format!("{label}: warning: λ0 > λ0*: the linear sensor stiffness β = {beta:.4} N/m is negative, the centre is unstable and the sensor is bistable; it cannot measure absolute motion"),
    }
}

/// Column headers of [`curves_table`].
fn columns(spec: &FreqSpec) -> Vec<String> {
    let mut cols: Vec<String> = vec!["curve".into(), "branch".into(), spec.param.label().into()];
    if spec.param != Param::Omega {
        cols.push("omega [rad/s]".into());
    }
    for &o in &spec.outputs {
        let (name, unit) = (output_name(o), crate::plants::unit_of(o));
        cols.push(format!("|{name}| [{unit}]"));
        cols.push(format!("phase {name} [deg]"));
    }
    if spec.param == Param::Omega {
        cols.push(format!("linear |{}|", output_name(spec.outputs[0])));
    }
    cols.push("stable".into());
    cols.push("max |multiplier|".into());
    cols
}

/// One table row per branch point of `c`.
fn curve_rows(c: &Curve, spec: &FreqSpec) -> Vec<Vec<Cell>> {
    let linear = (spec.param == Param::Omega).then(|| c.family.base.linearise());
    (0..c.branch.points.len())
        .map(|i| {
            let p = &c.branch.points[i];
            let mut row = vec![
                Cell::from(c.label.as_str()),
                Cell::Int(c.branch_of(i) as i64),
                Cell::Num(p.solution.param),
            ];
            if spec.param != Param::Omega {
                row.push(Cell::Num(p.solution.omega));
            }
            for &o in &spec.outputs {
                let (a, ph) = c.first_harmonic(o, i);
                row.push(Cell::Num(a));
                row.push(Cell::Num(ph.to_degrees()));
            }
            if let Some(lin) = &linear {
                row.push(Cell::Num(linear_amplitude(
                    &c.system(i),
                    lin,
                    spec.outputs[0],
                )));
            }
            row.push(p.stable().map_or(Cell::from("?"), Cell::from));
            row.push(p.max_multiplier.map_or(Cell::Empty, Cell::Num));
            row
        })
        .collect()
}

/// The table of all curves: one row per branch point, the events as notes.
pub fn curves_table(curves: &[Curve], spec: &FreqSpec) -> Table {
    let cols = columns(spec);
    let refs: Vec<&str> = cols.iter().map(String::as_str).collect();
    let title = format!(
        "Harmonic balance, H = {}, continuation in {}",
        spec.harmonics,
        spec.param.label()
    );
    let mut t = Table::new(title, &refs);
    for c in curves {
        t.rows.extend(curve_rows(c, spec));
        for e in &c.events {
            t.notes.push(describe(c, e, spec.param, spec.outputs[0]));
        }
        if c.branch_count() > 1 {
            t.notes.push(format!("{}: {} coexisting branches (continued from both ends of the range and from the states found by branch switching)", c.label, c.branch_count()));
        }
    }
    t.settings = serde_json::to_value(spec.numerics).ok();
    t
}

/// First-harmonic amplitude of `output` from the closed-form response of the linearised model
/// `lin` of `sys` (at `sys`'s road).
pub fn linear_amplitude(sys: &PlantSystem, lin: &crate::plants::LinearModel, output: Var) -> f64 {
    let Some(x) = lin.response(sys.road.omega, sys.road.z0, 0.0) else {
        return f64::NAN;
    };
    let mut coeffs = nalgebra::DVector::zeros(3 * x.len());
    for d in 0..x.len() {
        coeffs[3 * d + 1] = x[d].re;
        coeffs[3 * d + 2] = -x[d].im;
    }
    let sol = HbSolution {
        omega: sys.road.omega,
        param: sys.road.omega,
        coeffs,
        harmonics: 1,
    };
    // The linearised outputs: the output function is affine in the state for every output
    // but body.a, whose first harmonic is −ω² times body.x's in the linear steady state.
    let c = if output == Var::BodyA {
        sys.output_coeffs(&sol, Var::BodyX)
            .iter()
            .map(|v| -v * sys.road.omega.powi(2))
            .collect()
    } else {
        sys.output_coeffs(&sol, output)
    };
    c[1].hypot(c[2])
}

/// Plot series: amplitude (or phase, in degrees) of `output` along each curve, stable parts
/// solid and unstable parts dashed.
pub fn curve_series(
    curves: &[Curve],
    output: Var,
    phase: bool,
    color_offset: usize,
) -> Vec<Series> {
    let mut out = vec![];
    for (ci, c) in curves.iter().enumerate() {
        let mut segs: Vec<(bool, Vec<(f64, f64)>)> = vec![];
        for (i, p) in c.branch.points.iter().enumerate() {
            let (a, ph) = c.first_harmonic(output, i);
            let xy = (p.solution.param, if phase { ph.to_degrees() } else { a });
            let stable = p.stable().unwrap_or(true);
            match segs.last_mut() {
                _ if c.branch.breaks.contains(&i) => segs.push((stable, vec![xy])),
                Some((s, pts)) if *s == stable => pts.push(xy),
                Some((_, pts)) => {
                    let last = *pts.last().expect("non-empty");
                    segs.push((stable, vec![last, xy]));
                }
                None => segs.push((stable, vec![xy])),
            }
        }
        let (stable, unstable): (Vec<_>, Vec<_>) = segs.into_iter().partition(|(s, _)| *s);
        let name = if curves.len() > 1 {
            format!("{}, {}", output_name(output), c.label)
        } else {
            output_name(output).to_string()
        };
        out.push(Series {
            name: name.clone(),
            segments: stable.into_iter().map(|(_, p)| p).collect(),
            style: Style::Solid,
            color: ci + color_offset,
        });
        if !unstable.is_empty() {
            out.push(Series {
                name: format!("{name} (unstable)"),
                segments: unstable.into_iter().map(|(_, p)| p).collect(),
                style: Style::Dashed,
                color: ci + color_offset,
            });
        }
    }
    out
}

/// First harmonic `(amplitude, phase)` of `output` at parameter value `at` on the path the
/// sweep in `direction` follows (linear interpolation between branch points; after a jump, the
/// landing point). `None` outside the swept range or without stability.
pub fn sweep_at(curve: &Curve, output: Var, at: f64, direction: Direction) -> Option<(f64, f64)> {
    let up = direction == Direction::Up;
    let sw = if up { &curve.up } else { &curve.down };
    let w = |i: usize| curve.branch.points[i].solution.param;
    sw.path.windows(2).find_map(|pair| {
        let (i, j) = (pair[0], pair[1]);
        let (lo, hi) = if up { (w(i), w(j)) } else { (w(j), w(i)) };
        if !(lo <= at && at <= hi) {
            return None;
        }
        if sw.jumps.iter().any(|jp| jp.from == i && jp.to == j) {
            return Some(curve.first_harmonic(output, j));
        }
        let s = if w(j) != w(i) {
            (at - w(i)) / (w(j) - w(i))
        } else {
            0.0
        };
        let (a, b) = (
            curve.first_harmonic(output, i),
            curve.first_harmonic(output, j),
        );
        let pi = std::f64::consts::PI;
        let dphi = (b.1 - a.1 + pi).rem_euclid(2.0 * pi) - pi;
        Some((a.0 + s * (b.0 - a.0), a.1 + s * dphi))
    })
}

/// The highest first-harmonic amplitude of `output` on stable points: `(amplitude, ω)`.
pub fn stable_peak(curve: &Curve, output: Var) -> Option<(f64, f64)> {
    (0..curve.branch.points.len())
        .filter(|&i| curve.branch.points[i].stable() == Some(true))
        .map(|i| {
            (
                curve.first_harmonic(output, i).0,
                curve.branch.points[i].solution.omega,
            )
        })
        .max_by(|a, b| a.0.total_cmp(&b.0))
}

/// Every stable state at parameter value `at`: on each linked pair of stable branch points
/// whose values bracket it, the first harmonics `(amplitude, phase)` of `outputs`, linearly
/// interpolated.
pub fn stable_states_at(curve: &Curve, outputs: &[Var], at: f64) -> Vec<Vec<(f64, f64)>> {
    let pts = &curve.branch.points;
    (1..pts.len())
        .filter(|&i| curve.branch.linked(i - 1, i))
        .filter(|&i| pts[i - 1].stable() == Some(true) && pts[i].stable() == Some(true))
        .filter(|&i| (pts[i - 1].solution.param - at) * (pts[i].solution.param - at) <= 0.0)
        .map(|i| {
            let (p, q) = (pts[i - 1].solution.param, pts[i].solution.param);
            let s = if q != p { (at - p) / (q - p) } else { 0.0 };
            outputs
                .iter()
                .map(|&o| {
                    let (a, b) = (curve.first_harmonic(o, i - 1), curve.first_harmonic(o, i));
                    let pi = std::f64::consts::PI;
                    let dphi = (b.1 - a.1 + pi).rem_euclid(2.0 * pi) - pi;
                    (a.0 + s * (b.0 - a.0), a.1 + s * dphi)
                })
                .collect()
        })
        .collect()
}
