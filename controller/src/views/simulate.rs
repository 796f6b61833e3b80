//! Views of an FMU time series: the table and the plot series.

use crate::analysis::error::Result;
use crate::analysis::simulate::TimeSeries;
use crate::plot::{Series, Style};
use crate::table::{Cell, Table};

/// The series as a table (time first).
pub fn series_table(ts: &TimeSeries, step: f64) -> Table {
    let mut cols = vec!["time [s]".to_string()];
    cols.extend(ts.names.iter().cloned());
    let refs: Vec<&str> = cols.iter().map(String::as_str).collect();
    let mut t = Table::new(format!("FMU time series, step {step} s"), &refs);
    for (i, &ti) in ts.time.iter().enumerate() {
        let mut row = vec![Cell::Num(ti)];
        row.extend(ts.values.iter().map(|v| Cell::Num(v[i])));
        t.push(row);
    }
    t.notes = ts.warnings.clone();
    t
}

/// Plot series: each named output against time, with a sign (the paper plots −x against u).
pub fn time_series(ts: &TimeSeries, columns: &[(&str, f64, Style)]) -> Result<Vec<Series>> {
    columns
        .iter()
        .enumerate()
        .map(|(c, &(name, sign, style))| {
            let y = ts.output(name)?;
            let label = if sign < 0.0 {
                format!("−{name}")
            } else {
                name.to_string()
            };
            let pts = ts
                .time
                .iter()
                .zip(y)
                .map(|(&a, &b)| (a, sign * b))
                .collect();
            Ok(Series {
                name: label,
                segments: vec![pts],
                style,
                color: c,
            })
        })
        .collect()
}
