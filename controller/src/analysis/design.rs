//! Static design of the QZS sensor: λ0*, β, γ, stability of the centre, static assembly (x0, λ1),
//! and the undamped coupled resonances of both plants.

use crate::plants::PlantSystem;
use nalgebra::DMatrix;
use qzs_model::plant::Plant;
use qzs_model::spring::{ForceLaw, QzsSpring};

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
    let x0 = mass * (G / k2);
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

/// Undamped natural frequencies [rad/s] of `ẍ = −S·x` (S = M⁻¹K, unsymmetric with feedback):
/// square roots of the eigenvalues of S, ascending. `None` for a mode that is unstable (an
/// eigenvalue with negative real part).
pub fn natural_frequencies(stiffness: &DMatrix<f64>) -> Vec<Option<f64>> {
    let mut w: Vec<Option<f64>> = stiffness
        .complex_eigenvalues()
        .iter()
        .map(|l| (l.re >= -1e-9).then(|| l.re.max(0.0).sqrt()))
        .collect();
    w.sort_by(|a, b| a.unwrap_or(-1.0).total_cmp(&b.unwrap_or(-1.0)));
    w
}

/// A value of the design report.
#[derive(Clone, Debug, PartialEq)]
pub enum DesignValue {
    /// A number in the row's unit.
    Num(f64),
    /// An unstable mode (no real frequency).
    Unstable,
    /// A value beyond the largest floating-point number (absurd parameters, e.g. a sensor mass
    /// whose weight overflows).
    Overflow,
}

/// One row of the design report.
#[derive(Clone, Debug, PartialEq)]
pub struct DesignRow {
    /// What it is.
    pub quantity: String,
    /// Its value.
    pub value: DesignValue,
    /// Unit.
    pub unit: &'static str,
    /// How it is computed or what it means.
    pub note: String,
}

fn row(quantity: &str, value: f64, unit: &'static str, note: &str) -> DesignRow {
    DesignRow {
        quantity: quantity.into(),
        value: if value.is_finite() {
            DesignValue::Num(value)
        } else {
            DesignValue::Overflow
        },
        unit,
        note: note.into(),
    }
}

fn centre_stability(s: &QzsSpring) -> String {
    let beta = s.beta();
    if beta > 1e-9 {
        "β > 0: the centre is stable; the sensor has a linear stiffness and a resonance".into()
    } else if beta.abs() <= 1e-9 {
        "β = 0 (QZS): only the cubic term restores; the linear model has a zero eigenvalue".into()
    } else {
        let exact = QzsSpring {
            law: ForceLaw::Exact,
            ..*s
        };
        let u = off_centre_equilibrium(&exact).unwrap_or(f64::NAN);
        format!("β < 0: the centre is unstable, the sensor is bistable with equilibria at u = ±{u:.4} m; it cannot measure")
    }
}

/// The sensor's own rows: λ0, λ0*, β, γ, stability, frequencies, static assembly, eq 7.
fn sensor_rows(sys: &PlantSystem) -> Vec<DesignRow> {
    let p = &sys.params;
    let s = p.sensor.spring;
    let beta = s.beta();
    let z0 = sys.road.z0;
    let df = ((beta + 0.75 * s.gamma() * z0 * z0).max(0.0) / p.sensor.mass).sqrt();
    let mut rows = vec![
        row(
            "lambda0",
            s.lambda0,
            "m",
            "pre-compression of the horizontal springs",
        ),
        row(
            "lambda0*",
            s.lambda0_star(),
            "m",
            "k2·l0/(k2 + 2k3): zero linear stiffness",
        ),
        row(
            "beta",
            beta,
            "N/m",
            "k2 + 2k3 − 2k3·l0/(l0 − λ0), linear stiffness at u = 0",
        ),
        row(
            "gamma",
            s.gamma(),
            "N/m3",
            "k3·l0/(l0 − λ0)³, cubic stiffness",
        ),
        row("centre stability", beta, "N/m", &centre_stability(&s)),
        row(
            "sensor linear frequency",
            (beta.max(0.0) / p.sensor.mass).sqrt(),
            "rad/s",
            "√(max(β, 0)/m_s) on a fixed frame",
        ),
        row(
            "sensor frequency at stroke z0",
            df,
            "rad/s",
            "describing function √((β + ¾γ·z0²)/m_s), stroke = road.z0",
        ),
    ];
    match static_assembly(p.sensor.mass, s.k2, s.l0) {
        Some((x0, l1)) => {
            rows.push(row(
                "static deflection x0",
                x0,
                "m",
                "m_s·g/k2: the vertical spring carries the weight (physical relation)",
            ));
            rows.push(row(
                "lambda1",
                l1,
                "m",
                "l0 − √(l0² − x0²) (eq 8): compression of the horizontal springs by the weight",
            ));
        }
        None => rows.push(row(
            "static deflection x0",
            p.sensor.mass * (G / s.k2),
            "m",
            "≥ l0: the sensor cannot be assembled horizontally",
        )),
    }
    let x = 0.5 * s.l0;
    rows.push(row("eq 7 as printed, d/dx0 at x0 = l0/2", eq7_as_printed(p.sensor.mass, s.k2, s.k3, s.l0, x), "N", "positive for all 0 < x0 < l0: the printed eq 7 has no positive root (wrong sign of gravity)"));
    rows
}

/// The configured plant's rows: its linearised natural frequencies (from the model's own
/// derivatives), and the paper's closed forms for comparison.
fn plant_rows(sys: &PlantSystem) -> Vec<DesignRow> {
    let p = &sys.params;
    let host = p.host();
    let names: Vec<&str> = host.dofs().iter().map(|d| d.name).collect();
    let mut rows = vec![];
    for (i, w) in natural_frequencies(&sys.linearise().stiffness)
        .into_iter()
        .enumerate()
    {
        let note = if i == 0 {
            format!(
                "undamped, linearised at rest ({}), with sensor (β) and feedback α",
                names.join(", ")
            )
        } else {
            String::new()
        };
        rows.push(DesignRow {
            quantity: format!("Ω{}", i + 1),
            value: w.map_or(DesignValue::Unstable, DesignValue::Num),
            unit: "rad/s",
            note: if w.is_none() {
                format!(
                    "unstable mode (β = {:.4} N/m < 0 or destabilising α){}",
                    p.sensor.spring.beta(),
                    if note.is_empty() {
                        String::new()
                    } else {
                        format!("; {note}")
                    }
                )
            } else {
                note
            },
        });
    }
    for c in host.closed_forms(&p.sensor) {
        rows.push(row(c.quantity, c.value, c.unit, c.note));
    }
    rows
}

/// The `design` report of `sys` (its road amplitude sets the describing-function stroke).
pub fn design(sys: &PlantSystem) -> Vec<DesignRow> {
    let mut rows = sensor_rows(sys);
    rows.extend(plant_rows(sys));
    rows
}
