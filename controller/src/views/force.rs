//! Views of the force law: the table and the plot series.

use crate::analysis::force::ForcePoint;
use crate::plot::{Series, Style};
use crate::table::{Cell, Table};
use qzs_model::spring::QzsSpring;

/// Which curves a force plot shows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ForceCurves {
    /// Exact law (lines) and Taylor law (dots) per λ0.
    Both,
    /// The Taylor law only (lines).
    Taylor,
}

/// The points as a table.
pub fn force_table(spring: &QzsSpring, points: &[ForcePoint]) -> Table {
    let mut t = Table::new(
        format!(
            "QZS force, k2 = {} N/m, k3 = {} N/m, l0 = {} m",
            spring.k2, spring.k3, spring.l0
        ),
        &[
            "lambda0 [m]",
            "u [m]",
            "f exact [N]",
            "f Taylor [N]",
            "k exact [N/m]",
            "k Taylor [N/m]",
            "Taylor error [%]",
        ],
    );
    for p in points {
        t.push(
            [
                p.lambda0,
                p.u,
                p.f_exact,
                p.f_taylor,
                p.k_exact,
                p.k_taylor,
                p.taylor_error_pct(),
            ]
            .map(Cell::Num)
            .to_vec(),
        );
    }
    t
}

/// Plot series of force against u, one colour per λ0.
pub fn force_series(points: &[ForcePoint], lambdas: &[f64], curves: ForceCurves) -> Vec<Series> {
    let mut out = vec![];
    for (c, &lam) in lambdas.iter().enumerate() {
        let pick = |f: fn(&ForcePoint) -> f64| {
            points
                .iter()
                .filter(|p| p.lambda0 == lam)
                .map(|p| (p.u, f(p)))
                .collect::<Vec<_>>()
        };
        match curves {
            ForceCurves::Both => {
                out.push(Series::line(
                    format!("exact, λ0 = {lam}"),
                    pick(|p| p.f_exact),
                    c,
                ));
                out.push(Series {
                    name: format!("Taylor, λ0 = {lam}"),
                    segments: vec![pick(|p| p.f_taylor)],
                    style: Style::Dots,
                    color: c,
                });
            }
            ForceCurves::Taylor => out.push(Series::line(
                format!("Taylor, λ0 = {lam}"),
                pick(|p| p.f_taylor),
                c,
            )),
        }
    }
    out
}
