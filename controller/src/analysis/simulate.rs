//! Time series through the FMU (the `fmi` crate) for any excitation the FMU offers
//! (the paper's Figs 8, 10–12).

use crate::config::Config;
use crate::fmu::Fmu;
use crate::plot::Series;
use crate::table::{Cell, Table};
use anyhow::{bail, Result};

/// Runs `fmu` with the configuration `cfg` from 0 to `stop` [s] at communication step `step`
/// [s], recording `outputs` (FMU names); the first column is time.
pub fn simulate(
    fmu: &Fmu,
    cfg: &Config,
    outputs: &[String],
    stop: f64,
    step: f64,
    name: &str,
) -> Result<Table> {
    if !(stop.is_finite() && stop > 0.0) {
        bail!("--stop: must be a finite time > 0 s, got {stop}");
    }
    if !(step.is_finite() && step > 0.0 && step <= stop) {
        bail!("--step: must be > 0 s and ≤ --stop, got {step}");
    }
    cfg.parameters()?;
    let mut s = fmu.instantiate(name)?;
    let (reals, ints) = cfg.assignments();
    s.set_integers(&ints)?;
    s.set_reals(&reals)?;
    s.initialize(0.0, None)?;
    let names: Vec<&str> = outputs.iter().map(String::as_str).collect();
    let rows = s.record(&names, stop, step)?;
    let mut cols = vec!["time [s]".to_string()];
    cols.extend(outputs.iter().cloned());
    let refs: Vec<&str> = cols.iter().map(String::as_str).collect();
    let mut t = Table::new(format!("FMU time series, step {step} s"), &refs);
    for r in rows {
        t.push(r.into_iter().map(Cell::Num).collect());
    }
    for m in s.messages() {
        if m.level <= log::Level::Warn {
            t.notes.push(format!("FMU {}: {}", m.level, m.text));
        }
    }
    Ok(t)
}

/// Plot series of a simulate table: each output against time, with an optional sign flip
/// (the paper plots −x against u).
pub fn time_series(t: &Table, columns: &[(&str, f64, crate::plot::Style)]) -> Vec<Series> {
    let time = t.column("time [s]");
    columns
        .iter()
        .enumerate()
        .map(|(c, &(name, sign, style))| {
            let y = t.column(name);
            let label = if sign < 0.0 {
                format!("−{name}")
            } else {
                name.to_string()
            };
            Series {
                name: label,
                segments: vec![time.iter().zip(&y).map(|(&a, &b)| (a, sign * b)).collect()],
                style,
                color: c,
            }
        })
        .collect()
}
