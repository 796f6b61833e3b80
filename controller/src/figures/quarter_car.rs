//! Fig 15: the paper's §VI quarter car under sensor feedback, by the same computation as
//! `qzs freq --alpha 0,2000,5000,10000` on the default configuration.

use super::error::Result;
use super::{method, omega_spec, warnings, write_csv, Context, Figure};
use crate::analysis::freq::{
    compute_curves, stable_peak, stable_states_at, stable_valid_peak, Curve,
};
use crate::config::Config;
use crate::plot::{plot, PlotSpec};
use crate::views::freq::{curve_series, curves_table};
use qzs_model::host::Host;
use qzs_model::variables::Var;

/// The gains of Fig 15 [N/m].
pub const ALPHAS: [f64; 4] = [0.0, 2000.0, 5000.0, 10000.0];

/// One curve's numbers.
#[derive(Clone, Copy, Debug)]
struct Numbers {
    /// Gain α [N/m].
    alpha: f64,
    /// Highest stable |x2|/z0.
    peak: f64,
    /// Its frequency [rad/s].
    at: f64,
    /// Highest stable |x2|/z0 within the stroke validity limit, and its frequency.
    valid: (f64, f64),
    /// |x2|/z0 at 35 rad/s (the smallest stable state, solved there).
    high: f64,
    /// |x2|/z0 at 12 rad/s (likewise).
    mid: f64,
}

/// |x2|/z0 of the smallest stable state at `w`, solved there.
fn smallest_at(c: &Curve, w: f64, z0: f64) -> f64 {
    stable_states_at(c, w)
        .iter()
        .map(|s| c.first_harmonic_of(s, Var::BodyX).0 / z0)
        .fold(f64::NAN, f64::min)
}

fn numbers(c: &Curve, alpha: f64, z0: f64) -> Numbers {
    let (amp, w) = stable_peak(c, Var::BodyX).unwrap_or((f64::NAN, f64::NAN));
    Numbers {
        alpha,
        peak: amp / z0,
        at: w,
        valid: stable_valid_peak(c, Var::BodyX).map_or((f64::NAN, f64::NAN), |(a, w)| (a / z0, w)),
        high: smallest_at(c, 35.0, z0),
        mid: smallest_at(c, 12.0, z0),
    }
}

/// The trend from `a` to `b` in words, with the relative change.
fn trend(a: f64, b: f64) -> String {
    let r = (b - a) / a.abs().max(1e-300);
    let word = if r.abs() < 0.01 {
        "barely changes"
    } else if r < 0.0 {
        "falls"
    } else {
        "rises"
    };
    format!("{word} ({r:+.1e} relative, {a:.5} → {b:.5})")
}

/// The Fig 15 curves (also used by the tests to compare with `freq`).
pub fn fig15_curves(ctx: &Context) -> Result<Vec<Curve>> {
    Ok(compute_curves(
        &Config::default().system()?,
        &ALPHAS,
        &omega_spec(ctx, 1.0, 40.0),
    )?)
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
    let n: Vec<Numbers> = curves
        .iter()
        .zip(ALPHAS)
        .map(|(c, a)| numbers(c, a, z0))
        .collect();
    let mut notes = vec![method(&curves)];
    notes.extend(n.iter().map(|k| {
        let valid = if k.valid.0 < k.peak {
            format!(" (beyond the stroke validity limit; within it {:.3} at ω = {:.2} rad/s)", k.valid.0, k.valid.1)
        } else {
            String::new()
        };
        format!("α = {} N/m: highest stable |x2|/z0 = {:.3} at ω = {:.2} rad/s{valid}; |x2|/z0 = {:.5} at 12 rad/s and {:.5} at 35 rad/s", k.alpha, k.peak, k.at, k.mid, k.high)
    }));
    let switched = curves.iter().filter(|c| c.switched()).count();
    if switched > 0 {
        notes.push(format!("On {switched} of {} curves the symmetric periodic state loses stability near the peak (a pitchfork); the sweeps land, as a time simulation does, on a state with an offset sensor motion, which is what the curves show there.", curves.len()));
    }
    let (first, last) = (n[0], n[n.len() - 1]);
    let Host::QuarterCar(car) = curves[0].family.base.params.host() else {
        return Err(super::error::FigureError::Refused(
            "Fig 15 needs the quarter car (plant = 2)".into(),
        ));
    };
    let m2 = car.body_mass;
    notes.push(format!(
        "From α = 0 to {} N/m the resonant frequency {}, the highest stable peak {}, the amplitude at 12 rad/s {} and at 35 rad/s {}.",
        last.alpha, trend(first.at, last.at), trend(first.peak, last.peak), trend(first.mid, last.mid), trend(first.high, last.high)
    ));
    if ((last.high - first.high) / first.high).abs() < 0.01 {
        notes.push(format!("At 35 rad/s α ≤ {} N/m is small against m2·ω² = {:.3e} N/m, so the feedback barely changes the high-frequency amplitude, whatever the amplitude: the paper's “reduced at high frequency” is not borne out.", last.alpha, m2 * 35.0 * 35.0));
    }
    notes.extend(warnings(&curves));
    Ok(vec![Figure {
        number: "15",
        title: "Frequency–amplitude curves of the vehicle body under feedback g = α(x2 − x3)".into(),
        paper: "The resonant frequency, the resonant peak and the amplitude at high frequency can all be reduced by the feedback.",
        findings: notes,
        files: vec![csv, "fig15.svg".into()],
    }])
}
