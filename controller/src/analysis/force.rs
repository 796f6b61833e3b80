//! Exact (eq 11) and cubic Taylor (eq 12) sensor force and stiffness over the stroke u
//! (the paper's Figs 4–5).

use crate::plot::Series;
use crate::table::{Cell, Table};
use qzs_fmu::model::spring::{ForceLaw, QzsSpring};

/// Force and stiffness of `spring` at `n` points of `u ∈ [−u_max, u_max]`, for each λ0.
pub fn force_table(spring: &QzsSpring, lambdas: &[f64], u_max: f64, n: usize) -> Table {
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
    for &l in lambdas {
        let exact = QzsSpring {
            lambda0: l,
            law: ForceLaw::Exact,
            ..*spring
        };
        let taylor = QzsSpring {
            lambda0: l,
            law: ForceLaw::Taylor,
            ..*spring
        };
        for i in 0..n {
            let u = -u_max + 2.0 * u_max * i as f64 / (n - 1).max(1) as f64;
            let (fe, ft) = (exact.force(u), taylor.force(u));
            let err = if fe.abs() > 1e-12 {
                (ft / fe - 1.0) * 100.0
            } else {
                0.0
            };
            t.push(vec![
                Cell::Num(l),
                Cell::Num(u),
                Cell::Num(fe),
                Cell::Num(ft),
                Cell::Num(exact.stiffness(u)),
                Cell::Num(taylor.stiffness(u)),
                Cell::Num(err),
            ]);
        }
    }
    t
}

/// Plot series of [`force_table`]: `column` of each law against u, one colour per λ0.
pub fn force_series(
    t: &Table,
    lambdas: &[f64],
    exact_col: &str,
    taylor_col: &str,
) -> Vec<crate::plot::Series> {
    let l = t.column("lambda0 [m]");
    let u = t.column("u [m]");
    let fe = t.column(exact_col);
    let ft = t.column(taylor_col);
    let mut out = vec![];
    for (c, &lam) in lambdas.iter().enumerate() {
        let pick = |y: &[f64]| {
            (0..u.len())
                .filter(|&i| l[i] == lam)
                .map(|i| (u[i], y[i]))
                .collect::<Vec<_>>()
        };
        out.push(Series::line(format!("exact, λ0 = {lam}"), pick(&fe), c));
        out.push(Series {
            name: format!("Taylor, λ0 = {lam}"),
            segments: vec![pick(&ft)],
            style: crate::plot::Style::Dots,
            color: c,
        });
    }
    out
}
