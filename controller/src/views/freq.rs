//! Views of curves: tables, plot series and the words of each event.

use crate::analysis::freq::{describe, linear_amplitude, output_name, Curve, FreqSpec};
use crate::plants::Param;
use crate::plot::{Series, Style};
use crate::table::{Cell, Table};
use qzs_hb::amplitude_phase;
use qzs_model::variables::Var;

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
    cols.push("mean sensor.u [m]".into());
    cols.push("stable".into());
    cols.push("max |multiplier|".into());
    cols.push("within validity".into());
    cols
}

/// Below this fraction of the largest harmonic coefficient, a mean is rounding: the solver's
/// residual reaches about 1e-14 of the coefficients.
const MEAN_RESOLUTION: f64 = 1e-12;

/// The mean (constant term) of harmonic coefficients `c` (`[c₀, a₁, b₁, …]`), 0 where it lies
/// below [`MEAN_RESOLUTION`] of the largest coefficient: a symmetric state's mean is 0, and
/// its digits at 1e-17 m were rounding, which changed with the order of the arithmetic.
fn resolved_mean(c: &[f64]) -> f64 {
    let scale = c.iter().fold(0.0, |m: f64, v| m.max(v.abs()));
    if c[0].abs() <= MEAN_RESOLUTION * scale {
        0.0
    } else {
        c[0]
    }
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
            // The requested outputs and the sensor's offset from one pass over the samples.
            let mut vars = spec.outputs.clone();
            vars.push(Var::SensorU);
            let coeffs = c.system(i).output_coeffs_of(&p.solution, &vars);
            for co in &coeffs[..spec.outputs.len()] {
                let (a, ph) = amplitude_phase(co[1], co[2]);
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
            row.push(Cell::Num(resolved_mean(&coeffs[spec.outputs.len()])));
            row.push(p.stable().map_or(Cell::from("?"), Cell::from));
            row.push(p.max_multiplier().map_or(Cell::Empty, Cell::Num));
            row.push(Cell::from(c.valid.get(i).copied().unwrap_or(true)));
            row
        })
        .collect()
}

/// The table of all curves: one row per branch point, the events as notes.
pub fn curves_table(curves: &[Curve], spec: &FreqSpec) -> Table {
    let cols = columns(spec);
    let refs: Vec<&str> = cols.iter().map(String::as_str).collect();
    let mut hs: Vec<usize> = curves.iter().map(|c| c.branch.harmonics).collect();
    hs.sort_unstable();
    hs.dedup();
    let hs: Vec<String> = hs.iter().map(|h| h.to_string()).collect();
    let how = if spec.auto_harmonics {
        " (chosen by the convergence check)"
    } else {
        ""
    };
    let title = format!(
        "Harmonic balance, H = {}{how}, continuation in {}",
        hs.join(", "),
        spec.param.label()
    );
    let mut t = Table::new(title, &refs);
    for c in curves {
        t.rows.extend(curve_rows(c, spec));
        for e in &c.events {
            t.notes.push(describe(c, e, spec.param, &spec.outputs));
        }
        if c.branch_count() > 1 {
            t.notes.push(format!("{}: {} coexisting branches (continued from both ends of the range, from the states found by branch switching and from the search for detached branches)", c.label, c.branch_count()));
        }
    }
    t.settings = serde_json::to_value(spec.numerics).ok();
    t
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
