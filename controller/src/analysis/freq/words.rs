//! The words of a curve's events: what each fold, jump, gap or warning means, with the
//! amplitudes of the states involved (for notes, summaries and the tuner's verification).

use super::curve::{Curve, Event};
use crate::plants::Param;
use qzs_hb::bifurcation::Kind;
use qzs_hb::continuation::Family;
use qzs_hb::HbSolution;
use qzs_model::variables::Var;

/// The FMU name of an output variable.
pub fn output_name(v: Var) -> &'static str {
    v.name()
}

/// `|o| = a` for each output at solution `sol`.
fn amplitudes(curve: &Curve, sol: &HbSolution, outputs: &[Var]) -> String {
    outputs
        .iter()
        .map(|&o| {
            format!(
                "|{}| = {:.6e}",
                output_name(o),
                curve.first_harmonic_of(sol, o).0
            )
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// `|o| a → b` for each output, from state `from` to state `to`.
fn changes(curve: &Curve, from: &HbSolution, to: &HbSolution, outputs: &[Var]) -> String {
    outputs
        .iter()
        .map(|&o| {
            let (a, b) = (
                curve.first_harmonic_of(from, o).0,
                curve.first_harmonic_of(to, o).0,
            );
            format!("|{}| {a:.6e} → {b:.6e}", output_name(o))
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// The sentence for `event` on `curve`, amplitudes of `outputs`.
pub fn describe(curve: &Curve, event: &Event, param: Param, outputs: &[Var]) -> String {
    let (label, p) = (&curve.label, param.label());
    match event {
        Event::Bifurcation(b) => {
            let mu = match b.multiplier.filter(|_| b.kind != Kind::Fold) {
                Some(m) if m.im == 0.0 => format!("; critical multiplier {:.4}", m.re),
                Some(m) => format!("; critical multiplier {:.4} ± {:.4}i", m.re, m.im.abs()),
                None => String::new(),
            };
            format!("{label}: {} at {p} = {:.6} ({}): {}{mu}", b.kind.name(), b.param, b.kind.meaning(), amplitudes(curve, &b.solution, outputs))
        }
        Event::Jump { direction, jump } => {
            let onto = if curve.branch_of(jump.to) != curve.branch_of(jump.from) {
                format!(" onto branch {}", curve.branch_of(jump.to))
            } else {
                String::new()
            };
            let land = jump.landing.param;
            let cause = match jump.cause {
                Kind::Fold => "the fold".to_string(),
                k => format!("the {}", k.name()),
            };
            format!("{label}: {} jumps at {cause} {p} = {:.6}{onto}; a time simulation started from there settles, at {p} = {land:.6}, on: {}", direction.name(), jump.param, changes(curve, &jump.departure, &jump.landing, outputs))
        }
        Event::BranchSwitched { param, sensor_offset } => format!("{label}: past {p} = {param:.6} a time simulation settles on a periodic state on none of the known branches (constant term of sensor.u = {sensor_offset:.4e} m); it was continued as a new branch"),
        Event::NotPeriodic { direction, param } => format!("{label}: warning: the {} leaves its branch at {p} = {param:.6}, and a time simulation from there does not settle on a periodic orbit of the excitation period: the steady state is not periodic (quasi-periodic, chaotic or subharmonic) from there to the end of the range", direction.name()),
        Event::NotPeriodicBetween { direction, gap } => format!("{label}: warning: on the {} the motion is not periodic at the excitation period (quasi-periodic, chaotic or subharmonic) from {p} = {:.6} to about {:.6}, where a time simulation settles again on a periodic state; harmonic balance does not describe the motion in between", direction.name(), gap.from, gap.to),
        Event::NotRepresented { direction, param } => format!("{label}: warning: the {} leaves its branch at {p} = {param:.6}, and a time simulation from there settles on a periodic state that H = {} harmonics do not reproduce; the sweep is not followed further: raise --harmonics", direction.name(), curve.branch.harmonics),
        Event::SweepEnds { direction, param } => format!("{label}: warning: the {} ends at {p} = {param:.6}, where the branch it follows ends (continuation stopped there or the landing state could not be continued)", direction.name()),
        Event::Stopped(why) => format!("{label}: warning: continuation stopped early: {why}"),
        Event::Stroke { from, to, points, problem } => format!("{label}: warning: {points} stable point(s) for {p} in [{from:.6}, {to:.6}] are beyond the sensor's validity limit (numerics.validity): at the largest stroke {problem}; these are solutions of the equations, not motions of the device"),
        Event::Bistable { beta, at, well } => {
            let wells = match well {
                Some(u) => {
                    let limit = curve.family.system(*at).params.sensor.spring.centre_length();
                    let beyond = if *u > limit { format!(" — the wells lie beyond the geometric validity limit {limit:.4} m, so every in-well state is marked (raise numerics.validity.geometry_fraction to judge the motion about a well)") } else { String::new() };
                    format!("the in-well states (from the static off-centre equilibrium u* = ±{u:.4} m; the other well mirrors them) are continued as their own branch{beyond}")
                }
                None => "no in-well periodic state was found from the static off-centre equilibrium".to_string(),
            };
            let place = if param == Param::Lambda0 { format!("at {p} = {at} ") } else { String::new() };
            format!("{label}: warning: {place}λ0 > λ0*: the linear sensor stiffness β = {beta:.4} N/m is negative, the centre is unstable and the sensor is bistable; it cannot measure absolute motion; {wells}")
        }
        Event::Detached { from, to, isola } => {
            let kind = if *isola { "an isola (a detached branch that closes on itself)" } else { "a detached branch" };
            format!("{label}: warning: {kind} from {p} = {from:.6} to {to:.6}, found by Newton from amplified states: the branches continued from the range's ends do not reach it, so no sweep from rest does, but a disturbance can put the system on it; its stable states count in the highest stable peak")
        }
        Event::Convergence(c) if c.converged => format!("{label}: H = {}{} is converged: with H = {} the first-harmonic amplitudes change by at most {:.1e} of their largest value", c.harmonics, if c.automatic { " (chosen automatically)" } else { "" }, c.check, c.change),
        Event::Convergence(c) => format!("{label}: warning: H = {} is not converged: with H = {} a first-harmonic amplitude changes by {:.2e} of its largest value (at {p} = {:.6}); raise --harmonics", c.harmonics, c.check, c.change, c.param),
    }
}
