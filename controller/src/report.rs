//! The main job's report: the paper's quarter car (§VI) under a harmonic road, run through the
//! FMU at a list of frequencies, with steady-state first-harmonic amplitudes measured from the
//! time series.

use crate::fmu::{Fmu, Session};
use anyhow::Result;
use std::f64::consts::PI;
use std::fmt::Write;

/// Outputs whose first harmonic the report measures, in this order.
pub const MEASURED: [&str; 6] = [
    "body.x",
    "sensor.u",
    "sensor.error",
    "suspension.travel",
    "tyre.deflection",
    "actuator.g",
];

/// Steady-state first-harmonic amplitudes at one road frequency.
#[derive(Clone, Debug, PartialEq)]
pub struct HarmonicPoint {
    /// Road frequency ω [rad/s].
    pub omega: f64,
    /// Amplitudes of [`MEASURED`], in their units (m, N).
    pub amplitude: [f64; 6],
    /// Phase of `body.x` relative to the road `z0·cos ωt` [rad].
    pub body_phase: f64,
}

/// First harmonic `(a, b)` of `y(t) ≈ a·cos ωt + b·sin ωt` from samples covering whole periods
/// uniformly (the endpoint excluded).
pub fn first_harmonic(t: &[f64], y: &[f64], omega: f64) -> (f64, f64) {
    let n = y.len() as f64;
    let (mut a, mut b) = (0.0, 0.0);
    for (ti, yi) in t.iter().zip(y) {
        a += yi * (omega * ti).cos();
        b += yi * (omega * ti).sin();
    }
    (2.0 * a / n, 2.0 * b / n)
}

/// Runs one instance at road frequency `omega` with the settings `reals`/`integers` applied,
/// lets it settle for `settle` seconds, then measures over `periods` periods sampled at 64 points
/// per period.
pub fn harmonic_point(
    fmu: &Fmu,
    name: &str,
    reals: &[(&str, f64)],
    integers: &[(&str, i32)],
    omega: f64,
    settle: f64,
    periods: usize,
) -> Result<HarmonicPoint> {
    let mut s: Session = fmu.instantiate(name)?;
    s.set_integers(integers)?;
    s.set_reals(reals)?;
    s.set_reals(&[("road.omega", omega)])?;
    s.initialize(0.0, None)?;
    let period = 2.0 * PI / omega;
    let h = period / 64.0;
    let settle_periods = (settle / period).ceil();
    s.record(&[], settle_periods * period, h)?;
    let rows = s.record(&MEASURED, (settle_periods + periods as f64) * period, h)?;
    let rows = &rows[..rows.len() - 1];
    let t: Vec<f64> = rows.iter().map(|r| r[0]).collect();
    let mut amplitude = [0.0; 6];
    let mut body_phase = 0.0;
    for (k, amp) in amplitude.iter_mut().enumerate() {
        let y: Vec<f64> = rows.iter().map(|r| r[k + 1]).collect();
        let (a, b) = first_harmonic(&t, &y, omega);
        *amp = a.hypot(b);
        if k == 0 {
            body_phase = (-b).atan2(a);
        }
    }
    Ok(HarmonicPoint {
        omega,
        amplitude,
        body_phase,
    })
}

/// The report text for the paper's quarter car with gains `alphas` at frequencies `omegas`.
pub fn quarter_car_report(fmu: &Fmu, z0: f64, alphas: &[f64], omegas: &[f64]) -> Result<String> {
    let mut out = String::new();
    let mut probe = fmu.instantiate("report-design")?;
    probe.initialize(0.0, None)?;
    let names = [
        "sensor.beta",
        "sensor.gamma",
        "sensor.lambda0_star",
        "sensor.lambda0",
    ];
    let vrs: Vec<u32> = names.iter().map(|n| fmu.vr(n)).collect::<Result<_>>()?;
    let d = probe.get_reals(&vrs)?;
    drop(probe);
    writeln!(out, "Paper §VI quarter car (m1 = 100 kg, m2 = 1000 kg, K1 = 101.1 kN/m, K2 = 42.7 kN/m, C1 = 20, C2 = 1095 N·s/m)")?;
    writeln!(out, "QZS sensor: m3 = 1 kg, k2 = 300 N/m, k3 = 100 N/m, l0 = 0.5 m, λ0 = {} m (λ0* = {:.4} m), β = {:.3e} N/m, γ = {:.1} N/m³, C3 = 2 N·s/m", d[3], d[2], d[0], d[1])?;
    writeln!(out, "Road z = {z0}·cos(ωt) m; steady-state first harmonics through the FMU (fmi crate), 40 s settling, 8 periods measured")?;
    for &alpha in alphas {
        writeln!(out)?;
        writeln!(
            out,
            "α = {alpha} N/m   (g = α·(x2 − x3): +g on wheel, −g on body)"
        )?;
        writeln!(
            out,
            "{:>8} {:>9} {:>9} {:>10} {:>10} {:>10} {:>10} {:>10}",
            "ω rad/s", "|X2|/z0", "phase°", "|x2| mm", "|u| mm", "|err|/|x2|", "travel mm", "|g| N"
        )?;
        let mut peak = (0.0, 0.0);
        for (i, &w) in omegas.iter().enumerate() {
            let reals = [("controller.alpha", alpha), ("road.z0", z0)];
            let p = harmonic_point(fmu, &format!("report-{alpha}-{i}"), &reals, &[], w, 40.0, 8)?;
            let [x2, u, err, travel, _tyre, g] = p.amplitude;
            if x2 / z0 > peak.1 {
                peak = (w, x2 / z0);
            }
            writeln!(
                out,
                "{:>8.2} {:>9.3} {:>9.1} {:>10.3} {:>10.3} {:>10.3} {:>10.3} {:>10.1}",
                w,
                x2 / z0,
                p.body_phase.to_degrees(),
                x2 * 1e3,
                u * 1e3,
                err / x2,
                travel * 1e3,
                g
            )?;
        }
        writeln!(
            out,
            "peak body transmissibility on this grid: {:.3} at ω = {:.2} rad/s",
            peak.1, peak.0
        )?;
    }
    Ok(out)
}
