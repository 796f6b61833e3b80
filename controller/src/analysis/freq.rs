//! Frequency (or other parameter) response curves by harmonic balance with continuation,
//! stability, folds and the jumps of up- and down-sweeps (the paper's Figs 6, 7, 13, 15).

use crate::hb::continuation::{continue_branch, Branch, Settings};
use crate::hb::stability::max_multiplier;
use crate::hb::sweep::{sweep, Sweep};
use crate::hb::{amplitude_phase, HarmonicBalance, Oscillator};
use crate::plants::{output_coeffs, Param, PlantFamily, PlantSystem, HB_OUTPUTS};
use crate::plot::{Series, Style};
use crate::table::{Cell, Table};
use anyhow::{bail, Context, Result};
use rayon::prelude::*;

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
    /// Outputs reported (FMU names).
    pub outputs: Vec<String>,
    /// Whether to compute Floquet stability (and hence sweeps).
    pub stability: bool,
}

impl FreqSpec {
    /// Checks the outputs and the range; errors name the option.
    pub fn validate(&self) -> Result<()> {
        for o in &self.outputs {
            if !HB_OUTPUTS.contains(&o.as_str()) {
                bail!(
                    "--outputs: {o:?} is not available from harmonic balance (choose from {})",
                    HB_OUTPUTS.join(", ")
                );
            }
        }
        if self.outputs.is_empty() {
            bail!("--outputs: name at least one output");
        }
        if !(self.from.is_finite() && self.to.is_finite()) || self.from == self.to {
            bail!(
                "--from/--to: need two different finite values, got {} and {}",
                self.from,
                self.to
            );
        }
        if self.param == Param::Omega && self.from.min(self.to) <= 0.0 {
            bail!("--from/--to: frequencies must be > 0 rad/s");
        }
        if !(1..=50).contains(&self.harmonics) {
            bail!("--harmonics: must be in [1, 50], got {}", self.harmonics);
        }
        Ok(())
    }
}

/// One computed curve.
#[derive(Clone, Debug)]
pub struct Curve {
    /// Legend label.
    pub label: String,
    /// The family continued.
    pub family: PlantFamily,
    /// The branch.
    pub branch: Branch,
    /// Up-sweep path (empty without stability).
    pub up: Sweep,
    /// Down-sweep path (empty without stability).
    pub down: Sweep,
    /// What branch switching found (or did not find) at secondary bifurcations.
    pub notes: Vec<String>,
}

impl Curve {
    /// Amplitude and phase [rad] of the first harmonic of `output` at branch point `i`.
    pub fn first_harmonic(&self, output: &str, i: usize) -> (f64, f64) {
        let p = &self.branch.points[i];
        let sys = crate::hb::continuation::Family::system(&self.family, p.solution.param);
        let c = output_coeffs(&sys, &p.solution, output).expect("validated output");
        amplitude_phase(c[1], c[2])
    }
}

/// Continues one curve of `base` (road frequency `omega` when the parameter is not ω).
pub fn compute_curve(
    label: String,
    base: PlantSystem,
    omega: f64,
    spec: &FreqSpec,
) -> Result<Curve> {
    let hb = HarmonicBalance::new(spec.harmonics);
    let family = PlantFamily {
        base,
        omega,
        param: spec.param,
    };
    let start = crate::hb::continuation::Family::system(&family, spec.from);
    let w0 = crate::hb::continuation::Family::omega(&family, spec.from);
    let first = start.solve(&hb, w0).with_context(|| {
        format!(
            "{label}: no harmonic-balance solution at the start value {}",
            spec.from
        )
    })?;
    let mut settings = Settings::new(spec.from, spec.to);
    settings.max_points = 4000;
    let forward = continue_branch(&hb, &family, &first.coeffs, settings)
        .with_context(|| format!("{label}: continuation failed"))?;
    // Continue back from the end too: where the forward branch does not come down to the
    // solution found at the end, the two are coexisting branches and both are kept.
    let mut branches = vec![forward];
    let end_sys = crate::hb::continuation::Family::system(&family, spec.to);
    let w_end = crate::hb::continuation::Family::omega(&family, spec.to);
    if let Ok(last) = end_sys.solve(&hb, w_end) {
        let scale = last.coeffs.amax().max(1e-12);
        // The forward branch's own solution at the end value, polished from its last point.
        let forward_end = branches[0]
            .points
            .last()
            .and_then(|p| hb.solve(&end_sys, &p.solution.coeffs, w_end).ok());
        let same = forward_end.is_some_and(|(c, _)| (&c - &last.coeffs).amax() < 1e-6 * scale);
        if !same {
            let mut back = Settings::new(spec.to, spec.from);
            back.max_points = 4000;
            if let Ok(b) = continue_branch(&hb, &family, &last.coeffs, back) {
                branches.push(b);
            }
        }
    }
    let mut branch = Branch::join(branches);
    if spec.stability {
        branch.points.par_iter_mut().for_each(|p| {
            let sys = crate::hb::continuation::Family::system(&family, p.solution.param);
            p.max_multiplier = Some(max_multiplier(&sys, &p.solution));
        });
    }
    let mut curve = Curve {
        label,
        family,
        branch,
        up: Sweep {
            path: vec![],
            jumps: vec![],
        },
        down: Sweep {
            path: vec![],
            jumps: vec![],
        },
        notes: vec![],
    };
    if spec.stability {
        curve.sweeps(&spec.outputs[0]);
        switch_branches(&mut curve, &hb, spec);
    }
    Ok(curve)
}

/// At every loss of stability without a fold, look for the stable periodic state nearby by
/// time simulation from the unstable point (slightly perturbed); if the motion settles on a
/// periodic orbit off this branch, continue that branch both ways and add it as a coexisting
/// branch; if it does not settle, say that the steady state there is not periodic.
fn switch_branches(curve: &mut Curve, hb: &HarmonicBalance, spec: &FreqSpec) {
    let mut candidates: Vec<usize> = vec![];
    for s in [&curve.up, &curve.down] {
        for j in s.jumps.iter().filter(|j| !j.at_fold) {
            // The first unstable neighbour beyond the point the sweep leaves.
            let i = j.from;
            let n = curve.branch.points.len();
            if let Some(k) = [i.wrapping_sub(1), i + 1].into_iter().find(|&k| {
                k < n && curve.branch.linked(i, k) && curve.branch.points[k].stable() == Some(false)
            }) {
                candidates.push(k);
            }
        }
    }
    let mut found = vec![];
    for k in candidates {
        let p = &curve.branch.points[k];
        let param = p.solution.param;
        let sys = crate::hb::continuation::Family::system(&curve.family, param);
        let omega = crate::hb::continuation::Family::omega(&curve.family, param);
        let (mut x0, v0) = p.solution.initial_state(sys.dofs());
        // Nudge the sensor off the symmetric orbit.
        x0[sys.sensor()] += 1e-3 * p.solution.coeffs.amax().max(1e-6);
        match sys.settle(hb, omega, &x0, &v0, 2000) {
            None => curve.notes.push(format!("{}: at {} = {param:.6} time simulation from the unstable state does not settle on a periodic orbit of the excitation period: the steady state there is not periodic (quasi-periodic, chaotic or subharmonic)", curve.label, spec.param.label())),
            Some(sol) => {
                let scale = sol.coeffs.amax().max(1e-12);
                let known = curve.branch.points.iter().chain(found.iter().flat_map(|b: &Branch| b.points.iter())).any(|q| (q.solution.param - param).abs() <= 1e-9 * param.abs().max(1.0) + (spec.to - spec.from).abs() * 0.01 && (&q.solution.coeffs - &sol.coeffs).amax() < 2e-2 * scale);
                if known {
                    continue;
                }
                for end in [spec.from, spec.to] {
                    let mut s = Settings::new(param, end);
                    s.max_points = 2000;
                    if let Ok(b) = continue_branch(hb, &curve.family, &sol.coeffs, s) {
                        found.push(b);
                    }
                }
                curve.notes.push(format!("{}: at {} = {param:.6} the symmetric branch is unstable; time simulation settles on a coexisting periodic state (constant term of u = {:.4e} m), continued as a new branch", curve.label, spec.param.label(), {
                    let c = output_coeffs(&sys, &sol, "sensor.u").expect("known output");
                    c[0]
                }));
            }
        }
    }
    if found.is_empty() {
        return;
    }
    let mut all = vec![std::mem::replace(&mut curve.branch, Branch::join(vec![]))];
    for mut b in found {
        b.points.par_iter_mut().for_each(|p| {
            let sys = crate::hb::continuation::Family::system(&curve.family, p.solution.param);
            p.max_multiplier = Some(max_multiplier(&sys, &p.solution));
        });
        all.push(b);
    }
    curve.branch = Branch::join(all);
    curve.sweeps(&spec.outputs[0]);
}

impl Curve {
    /// Recomputes the up- and down-sweeps, measured by the amplitude of `output`.
    fn sweeps(&mut self, output: &str) {
        let amp: Vec<f64> = (0..self.branch.points.len())
            .map(|i| self.first_harmonic(output, i).0)
            .collect();
        self.up = sweep(&self.branch, true, |i| amp[i]);
        self.down = sweep(&self.branch, false, |i| amp[i]);
    }
}

/// Curves for several values of α (or just the configured one), computed in parallel.
pub fn compute_curves(
    base: &PlantSystem,
    omega: f64,
    alphas: &[f64],
    spec: &FreqSpec,
) -> Result<Vec<Curve>> {
    let jobs: Vec<(String, PlantSystem)> = if alphas.is_empty() {
        vec![(
            if spec.param == Param::Alpha {
                "curve".to_string()
            } else {
                format!("α = {}", base.params.alpha)
            },
            base.clone(),
        )]
    } else {
        alphas
            .iter()
            .map(|&a| {
                let mut s = base.clone();
                s.params.alpha = a;
                (format!("α = {a}"), s)
            })
            .collect()
    };
    jobs.into_par_iter()
        .map(|(label, sys)| compute_curve(label, sys, omega, spec))
        .collect()
}

/// The table of all curves: one row per branch point.
pub fn curves_table(curves: &[Curve], spec: &FreqSpec) -> Table {
    let mut cols: Vec<String> = vec!["curve".into(), "branch".into(), spec.param.label().into()];
    if spec.param != Param::Omega {
        cols.push("omega [rad/s]".into());
    }
    for o in &spec.outputs {
        cols.push(format!("|{o}|"));
        cols.push(format!("phase {o} [deg]"));
    }
    let linear = spec.param == Param::Omega;
    if linear {
        cols.push(format!("linear |{}|", spec.outputs[0]));
    }
    cols.push("stable".into());
    cols.push("max |multiplier|".into());
    let refs: Vec<&str> = cols.iter().map(String::as_str).collect();
    let mut t = Table::new(
        format!(
            "Harmonic balance, H = {}, continuation in {}",
            spec.harmonics,
            spec.param.label()
        ),
        &refs,
    );
    for c in curves {
        for (i, p) in c.branch.points.iter().enumerate() {
            let branch_no = c.branch.breaks.iter().filter(|&&b| b <= i).count() + 1;
            let mut row = vec![
                Cell::from(c.label.as_str()),
                Cell::Num(branch_no as f64),
                Cell::Num(p.solution.param),
            ];
            if spec.param != Param::Omega {
                row.push(Cell::Num(p.solution.omega));
            }
            for o in &spec.outputs {
                let (a, ph) = c.first_harmonic(o, i);
                row.push(Cell::Num(a));
                row.push(Cell::Num(ph.to_degrees()));
            }
            if linear {
                row.push(Cell::Num(linear_amplitude(
                    &c.family.base,
                    &spec.outputs[0],
                    p.solution.omega,
                )));
            }
            row.push(match p.stable() {
                Some(s) => Cell::from(s),
                None => Cell::from("?"),
            });
            row.push(Cell::Num(p.max_multiplier.unwrap_or(f64::NAN)));
            t.push(row);
        }
        let out = &spec.outputs[0];
        let mut seen: Vec<f64> = vec![];
        for f in &c.branch.folds {
            if seen
                .iter()
                .any(|&q| (q - f.param).abs() <= 1e-6 * q.abs().max(1.0))
            {
                continue;
            }
            seen.push(f.param);
            t.notes.push(format!(
                "{}: fold at {} = {:.6}, |{out}| = {:.6e}",
                c.label,
                spec.param.label(),
                f.param,
                c.first_harmonic(out, f.index).0
            ));
        }
        for (name, s) in [("up-sweep", &c.up), ("down-sweep", &c.down)] {
            for j in &s.jumps {
                let (from, to) = (
                    c.first_harmonic(out, j.from).0,
                    c.first_harmonic(out, j.to).0,
                );
                let land = c.branch.points[j.to].solution.param;
                let branch_of = |i: usize| c.branch.breaks.iter().filter(|&&b| b <= i).count() + 1;
                let onto = if branch_of(j.to) != branch_of(j.from) {
                    format!(" onto branch {}", branch_of(j.to))
                } else {
                    String::new()
                };
                t.notes.push(if j.at_fold {
                    format!("{}: {name} jumps at the fold {} = {:.6} from |{out}| = {from:.6e} to {to:.6e}{onto}", c.label, spec.param.label(), j.param)
                } else if onto.is_empty() {
                    format!("{}: {name} loses stability at {} = {:.6} without a fold (secondary bifurcation, |{out}| = {from:.6e}); no stable periodic state was found on a continued branch until {land:.6}", c.label, spec.param.label(), j.param)
                } else {
                    format!("{}: {name} loses stability at {} = {:.6} without a fold (secondary bifurcation) and continues{onto} at {land:.6}, |{out}| = {to:.6e}", c.label, spec.param.label(), j.param)
                });
            }
        }
        t.notes.extend(c.notes.iter().cloned());
        if !c.branch.breaks.is_empty() {
            t.notes.push(format!("{}: {} coexisting branches (continued from both ends of the range and from the states found by branch switching)", c.label, c.branch.breaks.len() + 1));
        }
        if let Some(why) = &c.branch.stopped {
            t.notes
                .push(format!("{}: continuation stopped early: {why}", c.label));
        }
    }
    t
}

/// First-harmonic amplitude of `output` from the closed-form response of the linearised model.
pub fn linear_amplitude(sys: &PlantSystem, output: &str, omega: f64) -> f64 {
    let x = sys.linear_response(omega);
    let hb = HarmonicBalance::new(1);
    let mut coeffs = nalgebra::DVector::zeros(3 * x.len());
    for d in 0..x.len() {
        coeffs[3 * d + 1] = x[d].re;
        coeffs[3 * d + 2] = -x[d].im;
    }
    let sol = crate::hb::HbSolution {
        omega,
        param: omega,
        coeffs,
        harmonics: hb.harmonics,
    };
    let c = output_coeffs(sys, &sol, output).expect("known output");
    c[1].hypot(c[2])
}

/// Plot series: amplitude (or phase, in degrees) of `output` along each curve, stable parts
/// solid and unstable parts dashed.
pub fn curve_series(
    curves: &[Curve],
    output: &str,
    phase: bool,
    color_offset: usize,
) -> Vec<Series> {
    let mut out = vec![];
    for (ci, c) in curves.iter().enumerate() {
        let mut segs: Vec<(bool, Vec<(f64, f64)>)> = vec![];
        for (i, p) in c.branch.points.iter().enumerate() {
            let (a, ph) = c.first_harmonic(output, i);
            let y = if phase { ph.to_degrees() } else { a };
            let stable = p.stable().unwrap_or(true);
            if c.branch.breaks.contains(&i) {
                segs.push((stable, vec![(p.solution.param, y)]));
                continue;
            }
            match segs.last_mut() {
                Some((s, pts)) if *s == stable => pts.push((p.solution.param, y)),
                Some((_, pts)) => {
                    let last = *pts.last().expect("non-empty");
                    segs.push((stable, vec![last, (p.solution.param, y)]));
                }
                None => segs.push((stable, vec![(p.solution.param, y)])),
            }
        }
        let (stable, unstable): (Vec<_>, Vec<_>) = segs.into_iter().partition(|(s, _)| *s);
        let name = if curves.len() > 1 {
            format!("{output}, {}", c.label)
        } else {
            output.to_string()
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

/// First harmonic `(amplitude, phase)` of `output` at parameter value `at` on the path an
/// up-sweep (`up`) or down-sweep follows (linear interpolation between branch points; after a
/// jump, the landing point). `None` outside the swept range or without stability.
pub fn sweep_at(curve: &Curve, output: &str, at: f64, up: bool) -> Option<(f64, f64)> {
    let sw = if up { &curve.up } else { &curve.down };
    let w = |i: usize| curve.branch.points[i].solution.param;
    for k in 0..sw.path.len().saturating_sub(1) {
        let (i, j) = (sw.path[k], sw.path[k + 1]);
        let (lo, hi) = if up { (w(i), w(j)) } else { (w(j), w(i)) };
        if lo <= at && at <= hi {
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
            let dphi = (b.1 - a.1 + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI)
                - std::f64::consts::PI;
            return Some((a.0 + s * (b.0 - a.0), a.1 + s * dphi));
        }
    }
    None
}

/// [`sweep_at`] on the up-sweep.
pub fn up_sweep_at(curve: &Curve, output: &str, at: f64) -> Option<(f64, f64)> {
    sweep_at(curve, output, at, true)
}
