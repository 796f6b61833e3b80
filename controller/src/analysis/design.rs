//! Static design of the QZS sensor: λ0*, β, γ, stability of the centre, static assembly (x0, λ1),
//! and the undamped coupled resonances of both plants.

use crate::config::Config;
use crate::table::{Cell, Table};
use anyhow::Result;
use nalgebra::DMatrix;
use qzs_fmu::model::spring::{ForceLaw, QzsSpring};

/// Standard gravity [m/s²].
pub const G: f64 = 9.80665;

/// Static deflection of the vertical spring that carries the sensor's weight when the
/// horizontal springs are horizontal, `x0 = m·g/k2` [m], and the horizontal springs'
/// resulting compression `λ1 = l0 − √(l0² − x0²)` [m] (eq 8). `None` if `x0 ≥ l0`.
///
/// The paper's eq 7 differs: its gravity term has the wrong sign (the derivative it sets to
/// zero has no positive root) and it involves k3, although horizontal springs carry no vertical
/// load in the horizontal position. This is the physical relation.
pub fn static_assembly(mass: f64, k2: f64, l0: f64) -> Option<(f64, f64)> {
    let x0 = mass * G / k2;
    (x0 < l0).then(|| (x0, l0 - (l0 * l0 - x0 * x0).sqrt()))
}

/// The derivative in the paper's eq 7 as printed, `M2·g + k2·x0 + 2k3·x0·(l0 − √(l0² − x0²))/√(l0² − x0²)`,
/// at `x0` [N]: positive for every 0 < x0 < l0, so eq 7 has no positive root.
pub fn eq7_as_printed(mass: f64, k2: f64, k3: f64, l0: f64, x0: f64) -> f64 {
    let r = (l0 * l0 - x0 * x0).sqrt();
    mass * G + k2 * x0 + 2.0 * k3 * x0 * (l0 - r) / r
}

/// Equilibria of the exact spring law: `u = 0`, and for β < 0 the two off-centre ones
/// `±√(s*² − a²)`, `s* = 2k3·l0/(k2 + 2k3)`.
pub fn off_centre_equilibrium(s: &QzsSpring) -> Option<f64> {
    let star = 2.0 * s.k3 * s.l0 / (s.k2 + 2.0 * s.k3);
    let a = s.l0 - s.lambda0;
    (star > a).then(|| (star * star - a * a).sqrt())
}

/// Undamped natural frequencies [rad/s] of `M·ẍ + K·x = 0` (K may be unsymmetric with
/// feedback): square roots of the eigenvalues of `M⁻¹K`, ascending; a negative eigenvalue
/// (unstable) is reported as NaN.
pub fn natural_frequencies(m: &DMatrix<f64>, k: &DMatrix<f64>) -> Vec<f64> {
    let a = m.clone().try_inverse().expect("positive masses") * k;
    let mut w: Vec<f64> = a
        .complex_eigenvalues()
        .iter()
        .map(|l| {
            if l.re >= -1e-9 {
                l.re.max(0.0).sqrt()
            } else {
                f64::NAN
            }
        })
        .collect();
    w.sort_by(f64::total_cmp);
    w
}

/// The `design` report.
pub fn design(cfg: &Config) -> Result<Table> {
    let p = cfg.parameters()?;
    let s = p.sensor.spring;
    let mut t = Table::new("QZS sensor design", &["quantity", "value", "unit", "note"]);
    let mut row = |q: &str, v: f64, u: &str, n: &str| {
        t.push(vec![
            Cell::from(q),
            Cell::Num(v),
            Cell::from(u),
            Cell::from(n),
        ])
    };
    let beta = s.beta();
    row(
        "lambda0",
        s.lambda0,
        "m",
        "pre-compression of the horizontal springs",
    );
    row(
        "lambda0*",
        s.lambda0_star(),
        "m",
        "k2·l0/(k2 + 2k3): zero linear stiffness",
    );
    row(
        "beta",
        beta,
        "N/m",
        "k2 + 2k3 − 2k3·l0/(l0 − λ0), linear stiffness at u = 0",
    );
    row(
        "gamma",
        s.gamma(),
        "N/m3",
        "k3·l0/(l0 − λ0)³, cubic stiffness",
    );
    let stability = if beta > 1e-9 {
        "β > 0: the centre is stable; the sensor has a linear stiffness and a resonance".to_string()
    } else if beta.abs() <= 1e-9 {
        "β = 0 (QZS): only the cubic term restores; the linear model has a zero eigenvalue"
            .to_string()
    } else {
        let u = off_centre_equilibrium(&QzsSpring {
            law: ForceLaw::Exact,
            ..s
        })
        .unwrap_or(f64::NAN);
        format!("β < 0: the centre is unstable, the sensor is bistable with equilibria at u = ±{u:.4} m; it cannot measure")
    };
    row("centre stability", beta, "N/m", &stability);
    let fs = (beta.max(0.0) / p.sensor.mass).sqrt();
    row(
        "sensor linear frequency",
        fs,
        "rad/s",
        "√(β/m_s) on a fixed frame",
    );
    let z0 = cfg.real("road.z0");
    let df = ((beta + 0.75 * s.gamma() * z0 * z0).max(0.0) / p.sensor.mass).sqrt();
    row(
        "sensor frequency at stroke z0",
        df,
        "rad/s",
        "describing function √((β + ¾γ·z0²)/m_s), stroke = road.z0",
    );
    match static_assembly(p.sensor.mass, s.k2, s.l0) {
        Some((x0, l1)) => {
            row(
                "static deflection x0",
                x0,
                "m",
                "m_s·g/k2: the vertical spring carries the weight (physical relation)",
            );
            row(
                "lambda1",
                l1,
                "m",
                "l0 − √(l0² − x0²) (eq 8): compression of the horizontal springs by the weight",
            );
        }
        None => row(
            "static deflection x0",
            p.sensor.mass * G / s.k2,
            "m",
            "≥ l0: the sensor cannot be assembled horizontally",
        ),
    }
    let x = 0.5 * s.l0;
    row("eq 7 as printed, d/dx0 at x0 = l0/2", eq7_as_printed(p.sensor.mass, s.k2, s.k3, s.l0, x), "N", "positive for all 0 < x0 < l0: the printed eq 7 has no positive root (wrong sign of gravity)");
    // Platform: corrected eq 15.
    let [o1, o2] = p.platform.coupled_resonances(p.sensor.mass, beta.max(0.0));
    row(
        "platform Ω1",
        o1,
        "rad/s",
        "corrected eq 15: M1·M2·Ω⁴ − (k1l·M2 + β(M1+M2))·Ω² + k1l·β = 0",
    );
    row("platform Ω2", o2, "rad/s", "");
    row(
        "platform alone",
        (p.platform.k_lin / p.platform.mass).sqrt(),
        "rad/s",
        "√(k1l/M1)",
    );
    // Quarter car with sensor and feedback (undamped, linearised).
    let q = &p.quarter_car;
    let a = p.alpha;
    let m = DMatrix::from_row_slice(
        3,
        3,
        &[
            q.wheel_mass,
            0.0,
            0.0,
            0.0,
            q.body_mass,
            0.0,
            0.0,
            0.0,
            p.sensor.mass,
        ],
    );
    let k = DMatrix::from_row_slice(
        3,
        3,
        &[
            q.tyre_k + q.suspension_k,
            -q.suspension_k - a,
            a,
            -q.suspension_k,
            q.suspension_k + beta + a,
            -beta - a,
            0.0,
            -beta,
            beta,
        ],
    );
    let w = natural_frequencies(&m, &k);
    for (i, wi) in w.iter().enumerate() {
        row(
            &format!("quarter car Ω{}", i + 1),
            *wi,
            "rad/s",
            if i == 0 {
                "undamped, linearised, with sensor (β) and feedback α; NaN = unstable"
            } else {
                ""
            },
        );
    }
    let [b, h] = q.natural_frequencies();
    row(
        "quarter car body mode (no sensor)",
        b,
        "rad/s",
        "passive 2-DOF",
    );
    row("quarter car wheel hop (no sensor)", h, "rad/s", "");
    Ok(t)
}
