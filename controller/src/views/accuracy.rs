//! Views of the sensor-accuracy map: the table, the per-pair summary line and the plot series.

use crate::analysis::accuracy::{AccuracyMap, AccuracySpec, PairSummary};
use crate::analysis::freq::Direction;
use crate::format::short;
use crate::plot::Series;
use crate::table::{Cell, Table};

/// The sentence summarising one (z0, λ0) pair.
pub fn summary_text(s: &PairSummary, spec: &AccuracySpec) -> String {
    let head = format!("z0 = {} m, λ0 = {} m", s.z0, s.lambda0);
    let n = spec.omegas.len();
    match (s.evaluated, s.exceeding.first(), s.exceeding.last()) {
        (0, _, _) => format!("{head}: no stable periodic state at any of the {n} grid frequencies: nothing to assess"),
        (e, None, _) => format!("{head}: amplitude ratio error ≤ {} on the stable states at {e} of {n} grid frequencies{}", spec.tolerance, if e < n { " (the others have no stable periodic state)" } else { "" }),
        (e, Some(a), Some(b)) if a == b => format!("{head}: amplitude ratio error > {} (on some stable state) at {} rad/s only, of {e} grid frequencies with a stable state", spec.tolerance, short(*a)),
        (e, Some(a), Some(b)) => format!("{head}: amplitude ratio error > {} (on some stable state) at {} of {e} grid frequencies with a stable state, between {} and {} rad/s", spec.tolerance, s.exceeding.len(), short(*a), short(*b)),
        _ => unreachable!("a non-empty list has a last element"),
    }
}

/// The map as a table, the summaries and warnings as notes.
pub fn accuracy_table(map: &AccuracyMap, spec: &AccuracySpec) -> Table {
    let mut t = Table::new(
        if spec.auto_harmonics {
            "Sensor accuracy on the stable states of up- and down-sweeps, H chosen per (z0, λ0) by the convergence check".to_string()
        } else {
            format!(
                "Sensor accuracy on the stable states of up- and down-sweeps, H = {}",
                spec.harmonics
            )
        },
        &[
            "z0 [m]",
            "lambda0 [m]",
            "omega [rad/s]",
            "sweep",
            "A_u [m]",
            "A_x [m]",
            "amplitude ratio error |A_u−A_x|/A_x",
            "phase error [deg]",
            "complex error |U+X|/|X|",
            "exceeds tolerance",
            "within validity",
        ],
    );
    for r in &map.rows {
        let mut row = vec![
            Cell::Num(r.z0),
            Cell::Num(r.lambda0),
            Cell::Num(r.omega),
            Cell::from(r.direction.name()),
        ];
        match r.errors {
            Some(e) => row.extend([
                Cell::Num(e.a_u),
                Cell::Num(e.a_x),
                Cell::Num(e.amplitude_ratio),
                Cell::Num(e.phase_deg),
                Cell::Num(e.complex),
                Cell::from(e.amplitude_ratio > spec.tolerance),
            ]),
            None => row.extend([
                Cell::Empty,
                Cell::Empty,
                Cell::Empty,
                Cell::Empty,
                Cell::Empty,
                Cell::from("no stable state"),
            ]),
        }
        row.push(r.valid.map_or(Cell::Empty, Cell::from));
        t.push(row);
    }
    for s in &map.summaries {
        t.notes.push(summary_text(s, spec));
        t.notes.extend(s.warnings.iter().cloned());
    }
    t.settings = serde_json::to_value(spec.numerics).ok();
    t
}

/// Plot series: amplitude ratio error against ω, one line per (z0, λ0, sweep).
pub fn accuracy_series(map: &AccuracyMap) -> Vec<Series> {
    let mut out = vec![];
    for (c, s) in map.summaries.iter().enumerate() {
        for direction in [Direction::Up, Direction::Down] {
            let pts: Vec<(f64, f64)> = map
                .rows
                .iter()
                .filter(|r| r.z0 == s.z0 && r.lambda0 == s.lambda0 && r.direction == direction)
                .filter_map(|r| r.errors.map(|e| (r.omega, e.amplitude_ratio)))
                .collect();
            let mut series = Series::line(
                format!("z0 = {}, λ0 = {}, {}", s.z0, s.lambda0, direction.name()),
                pts,
                c,
            );
            if direction == Direction::Down {
                series.style = crate::plot::Style::Dots;
            }
            out.push(series);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::settings::NumericalSettings;

    #[test]
    fn a_summary_over_no_stable_state_says_so() {
        let spec = AccuracySpec {
            omegas: vec![10.0, 20.0],
            z0s: vec![0.003],
            lambdas: vec![0.32],
            harmonics: 5,
            auto_harmonics: false,
            tolerance: 0.05,
            numerics: NumericalSettings::default(),
        };
        let s = PairSummary {
            z0: 0.003,
            lambda0: 0.32,
            evaluated: 0,
            exceeding: vec![],
            warnings: vec![],
        };
        let text = summary_text(&s, &spec);
        assert!(text.contains("no stable periodic state at any of the 2 grid frequencies"));
        assert!(!text.contains("≤"), "{text}");
    }
}
