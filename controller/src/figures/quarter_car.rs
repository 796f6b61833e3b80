//! Fig 15: the paper's §VI quarter car under sensor feedback, by the same computation as
//! `qzs freq --alpha 0,2000,5000,10000` on the default configuration.

use super::{omega_spec, warnings, write_csv, Context, Figure};
use crate::analysis::freq::{
    compute_curves, curve_series, curves_table, stable_peak, sweep_at, Curve, Direction,
};
use crate::config::Config;
use crate::plot::{plot, PlotSpec};
use anyhow::Result;
use qzs_fmu::variables::Var;

/// The gains of Fig 15 [N/m].
pub const ALPHAS: [f64; 4] = [0.0, 2000.0, 5000.0, 10000.0];

/// One curve's numbers: α, highest stable |x2|/z0 and its ω, |x2|/z0 at 35 rad/s.
fn peak_numbers(c: &Curve, alpha: f64, z0: f64) -> (f64, f64, f64, f64) {
    let (amp, w) = stable_peak(c, Var::BodyX).unwrap_or((f64::NAN, f64::NAN));
    let high = sweep_at(c, Var::BodyX, 35.0, Direction::Up).map_or(f64::NAN, |v| v.0);
    (alpha, amp / z0, w, high / z0)
}

/// The Fig 15 curves (also used by the tests to compare with `freq`).
pub fn fig15_curves(ctx: &Context) -> Result<Vec<Curve>> {
    compute_curves(
        &Config::default().system()?,
        &ALPHAS,
        &omega_spec(ctx, 1.0, 40.0),
    )
}

/// Fig 15: body amplitude of the quarter car for four gains.
pub fn fig15(ctx: &Context) -> Result<Vec<Figure>> {
    let curves = fig15_curves(ctx)?;
    let z0 = curves[0].family.base.road.z0;
    let csv = write_csv(
        ctx,
        "fig15.csv",
        &curves_table(&curves, &omega_spec(ctx, 1.0, 40.0)),
    )?;
    let series = curve_series(&curves, Var::BodyX, false, 0);
    let spec = PlotSpec::new(
        format!(
            "Fig 15: body amplitude of the quarter car under feedback, z0 = {} mm",
            z0 * 1e3
        ),
        "ω [rad/s]",
        "|x2| [m]",
    );
    plot(&ctx.out.join("fig15.svg"), &spec, &series)?;
    let peaks: Vec<_> = curves
        .iter()
        .zip(ALPHAS)
        .map(|(c, a)| peak_numbers(c, a, z0))
        .collect();
    let mut notes: Vec<String> = peaks.iter().map(|(a, p, w, hi)| format!("α = {a} N/m: highest stable |x2|/z0 = {p:.3} at ω = {w:.2} rad/s; |x2|/z0 = {hi:.4} at 35 rad/s")).collect();
    let switched = curves.iter().filter(|c| c.switched()).count();
    if switched > 0 {
        notes.push(format!("On {switched} of {} curves the symmetric periodic state loses stability near the peak (a pitchfork); branch switching finds the stable state with an offset sensor motion, which is what the curves show there.", curves.len()));
    }
    let (first, last) = (peaks[0], peaks[peaks.len() - 1]);
    let trend = |a: f64, b: f64| match (b - a) / a.abs().max(1e-300) {
        r if r.abs() < 0.01 => "barely changes",
        r if r < 0.0 => "falls",
        _ => "rises",
    };
    notes.push(format!(
        "From α = 0 to {} N/m the resonant frequency {} ({:.2} → {:.2} rad/s), the peak {} ({:.3} → {:.3}) and the 35 rad/s amplitude {} ({:.4} → {:.4}).",
        last.0, trend(first.2, last.2), first.2, last.2, trend(first.1, last.1), first.1, last.1, trend(first.3, last.3), first.3, last.3
    ));
    notes.extend(warnings(&curves));
    Ok(vec![Figure {
        number: "15",
        title: "Frequency–amplitude curves of the vehicle body under feedback g = α(x2 − x3)".into(),
        paper: "The resonant frequency, the resonant peak and the amplitude at high frequency can all be reduced by the feedback.",
        findings: notes,
        files: vec![csv, "fig15.svg".into()],
    }])
}
