//! Exact (eq 11) and cubic Taylor (eq 12) sensor force and stiffness over the stroke u
//! (the paper's Figs 4–5).

use crate::analysis::error::{refuse, Result};
use qzs_model::spring::{ForceLaw, QzsSpring, StrokeLimits};

/// Largest number of points per curve accepted.
pub const MAX_POINTS: usize = 100_000;

/// Force and stiffness of both laws at one stroke.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ForcePoint {
    /// Pre-compression λ0 [m].
    pub lambda0: f64,
    /// Stroke u [m].
    pub u: f64,
    /// Exact force [N].
    pub f_exact: f64,
    /// Taylor force [N].
    pub f_taylor: f64,
    /// Exact tangent stiffness [N/m].
    pub k_exact: f64,
    /// Taylor tangent stiffness [N/m].
    pub k_taylor: f64,
}

impl ForcePoint {
    /// Relative Taylor error of the force [%] (0 where the exact force vanishes).
    pub fn taylor_error_pct(&self) -> f64 {
        if self.f_exact.abs() > 1e-12 {
            (self.f_taylor / self.f_exact - 1.0) * 100.0
        } else {
            0.0
        }
    }
}

/// Checks the grid of a force table; errors name the option.
pub fn check_grid(spring: &QzsSpring, lambdas: &[f64], u_max: f64, n: usize) -> Result<()> {
    if let Some(l) = lambdas.iter().find(|&&l| !(l > 0.0 && l < spring.l0)) {
        refuse!(
            "--lambda0: every value must be in (0, sensor.l0 = {} m), got {l}",
            spring.l0
        );
    }
    if !(u_max.is_finite() && u_max > 0.0) {
        refuse!("--u-max must be a finite stroke > 0 m, got {u_max}");
    }
    if !(2..=MAX_POINTS).contains(&n) {
        refuse!("--points must be in [2, {MAX_POINTS}], got {n}");
    }
    Ok(())
}

/// Force and stiffness of `spring` at `n` points of `u ∈ [−u_max, u_max]`, for each λ0.
pub fn force_points(spring: &QzsSpring, lambdas: &[f64], u_max: f64, n: usize) -> Vec<ForcePoint> {
    let mut out = Vec::with_capacity(lambdas.len() * n);
    for &lambda0 in lambdas {
        let exact = QzsSpring {
            lambda0,
            law: ForceLaw::Exact,
            ..*spring
        };
        let taylor = QzsSpring {
            law: ForceLaw::Taylor,
            ..exact
        };
        for i in 0..n {
            let u = -u_max + 2.0 * u_max * i as f64 / (n - 1).max(1) as f64;
            out.push(ForcePoint {
                lambda0,
                u,
                f_exact: exact.force(u),
                f_taylor: taylor.force(u),
                k_exact: exact.stiffness(u),
                k_taylor: taylor.stiffness(u),
            });
        }
    }
    out
}

/// Warnings for each pre-compression whose stroke range `±u_max` [m] leaves the device's
/// geometry (`limits.geometry_fraction` of the centre length `l0 − λ0`): the force there is a
/// value of the formula, not of a real mechanism.
pub fn stroke_notes(
    spring: &QzsSpring,
    lambdas: &[f64],
    u_max: f64,
    limits: &StrokeLimits,
) -> Vec<String> {
    lambdas
        .iter()
        .filter_map(|&lambda0| {
            let s = QzsSpring {
                lambda0,
                law: ForceLaw::Exact,
                ..*spring
            };
            let problem = s.check_stroke_within(u_max, limits)?;
            Some(format!(
                "λ0 = {lambda0} m: warning: at the largest stroke {problem}"
            ))
        })
        .collect()
}
