//! The draws file (`--out`, CSV): a first comment line that names the run's settings, a
//! header, one row per draw. Rows are appended as draws complete and the file is rewritten in
//! draw order at the end, so an interrupted run's file holds every finished draw and a
//! resumed run ends with the same file as an uninterrupted one. Numbers are written in
//! Rust's shortest round-trip form, so reading a row back gives the same bits; texts (the
//! first FMU warning of the draw's runs, the failure) are quoted.

use super::{Draw, MonteCarloSpec, Quantities, QUANTITIES};
use crate::analysis::error::{refuse, Result};
use std::io::Write;
use std::path::Path;

/// The first line: what a resumed run must match.
pub fn settings_line(spec: &MonteCarloSpec, config: &str) -> String {
    let spread = spec.spread.describe();
    match &spec.road {
        Some(r) => format!(
            "# qzs montecarlo: seed {}, ISO 8608 class {} road at {} m/s over {:?} rad/s (road.seed + draw), settle {} s, spread {spread}, config {config}",
            spec.seed, r.class, r.speed, r.band, spec.settle
        ),
        None => format!(
            "# qzs montecarlo: seed {}, band {:?} rad/s, settle {} s, {} periods, spread {spread}, config {config}",
            spec.seed, spec.omegas, spec.settle, spec.periods
        ),
    }
}

/// The header row.
pub fn header(spec: &MonteCarloSpec) -> String {
    let mut cols = vec!["draw".to_string()];
    cols.extend(spec.spread.entries.iter().map(|(n, _)| n.clone()));
    for variant in ["design", "passive"] {
        cols.extend(
            spec.quantities()
                .iter()
                .map(|(q, _, _)| format!("{variant}_{q}")),
        );
    }
    cols.push("warning".into());
    cols.push("failed".into());
    cols.join(",")
}

/// A text cell, quoted (quotes doubled, line breaks as spaces).
fn text_cell(t: &str) -> String {
    format!("\"{}\"", t.replace(['\n', '\r'], " ").replace('"', "\"\""))
}

/// One draw's row.
pub fn row(d: &Draw) -> String {
    let mut cells = vec![d.index.to_string()];
    cells.extend(d.values.iter().map(|v| format!("{v:?}")));
    match &d.outcome {
        Ok((design, passive)) => {
            for q in [design, passive] {
                cells.extend(QUANTITIES.iter().map(|(_, _, f)| format!("{:?}", f(q))));
            }
        }
        Err(_) => cells.extend(std::iter::repeat_n(String::new(), 2 * QUANTITIES.len())),
    }
    cells.push(d.warning.as_deref().map(text_cell).unwrap_or_default());
    cells.push(
        d.outcome
            .as_ref()
            .err()
            .map(|w| text_cell(w))
            .unwrap_or_default(),
    );
    cells.join(",")
}

/// The cells of a CSV line (quoted cells unquoted); `None` for an unterminated quote.
fn cells(line: &str) -> Option<Vec<String>> {
    let (mut out, mut cur, mut quoted, mut chars) =
        (vec![], String::new(), false, line.chars().peekable());
    while let Some(c) = chars.next() {
        match (c, quoted) {
            ('"', true) if chars.peek() == Some(&'"') => {
                cur.push('"');
                chars.next();
            }
            ('"', _) => quoted = !quoted,
            (',', false) => out.push(std::mem::take(&mut cur)),
            _ => cur.push(c),
        }
    }
    out.push(cur);
    (!quoted).then_some(out)
}

/// Parses a row written by [`row`] for `n_values` spread parameters.
fn parse_row(line: &str, n_values: usize) -> Option<Draw> {
    let c = cells(line)?;
    let nq = 2 * QUANTITIES.len();
    if c.len() != 1 + n_values + nq + 2 {
        return None;
    }
    let num = |s: &String| s.parse::<f64>().ok();
    let index = c[0].parse().ok()?;
    let values: Vec<f64> = c[1..1 + n_values].iter().map(num).collect::<Option<_>>()?;
    let text = |s: &String| (!s.is_empty()).then(|| s.clone());
    let (warning, failed) = (text(&c[c.len() - 2]), text(&c[c.len() - 1]));
    let outcome = match failed {
        Some(why) => Err(why),
        None => {
            let q: Vec<f64> = c[1 + n_values..1 + n_values + nq]
                .iter()
                .map(num)
                .collect::<Option<_>>()?;
            let of = |s: &[f64]| Quantities {
                objective: s[0],
                force: s[1],
                travel: s[2],
                tyre_load: s[3],
            };
            Ok((of(&q[..4]), of(&q[4..])))
        }
    };
    Some(Draw {
        index,
        values,
        outcome,
        warning,
    })
}

/// The draws of an earlier run's file, refused when its settings or header differ from this
/// run's or a row does not parse (a row cut short by an interruption is dropped).
pub fn read(path: &Path, settings: &str, header_line: &str, n_values: usize) -> Result<Vec<Draw>> {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(vec![]),
        Err(e) => refuse!("--resume: cannot read {}: {e}", path.display()),
    };
    let mut lines = text.lines();
    if lines.next() != Some(settings) || lines.next() != Some(header_line) {
        refuse!("--resume: {} is from a run with other settings (its first line names them: seed, the road (harmonic: band and points, periods; ISO: class, speed and band), settling, spread, config): remove it or give another --out", path.display());
    }
    let complete = text.ends_with('\n');
    let rows: Vec<&str> = lines.collect();
    let mut out = vec![];
    for (i, line) in rows.iter().enumerate() {
        match parse_row(line, n_values) {
            Some(d) => out.push(d),
            None if i + 1 == rows.len() && !complete => {}
            None => refuse!(
                "--resume: {} row {} does not parse: {line}",
                path.display(),
                i + 3
            ),
        }
    }
    out.sort_by_key(|d| d.index);
    out.dedup_by_key(|d| d.index);
    Ok(out)
}

/// Appends rows to the draws file as draws complete.
pub struct Appender {
    file: std::fs::File,
}

impl Appender {
    /// Opens `path` for appending after the `settings` line, the header and `done` rows (the
    /// file is rewritten with those first).
    pub fn start(
        path: &Path,
        settings: &str,
        header_line: &str,
        done: &[Draw],
    ) -> Result<Appender> {
        write_all(path, settings, header_line, done)?;
        match std::fs::OpenOptions::new().append(true).open(path) {
            Ok(file) => Ok(Appender { file }),
            Err(e) => refuse!("--out {}: {e}", path.display()),
        }
    }

    /// Appends one draw's row.
    pub fn push(&mut self, d: &Draw) -> Result<()> {
        match writeln!(self.file, "{}", row(d)).and_then(|_| self.file.flush()) {
            Ok(()) => Ok(()),
            Err(e) => refuse!("writing the draws file: {e}"),
        }
    }
}

/// Writes the whole file: settings, header, `draws` in index order.
pub fn write_all(path: &Path, settings: &str, header_line: &str, draws: &[Draw]) -> Result<()> {
    let mut sorted: Vec<&Draw> = draws.iter().collect();
    sorted.sort_by_key(|d| d.index);
    let mut text = format!("{settings}\n{header_line}\n");
    for d in sorted {
        text.push_str(&row(d));
        text.push('\n');
    }
    let tmp = path.with_extension("csv.tmp");
    let done = std::fs::write(&tmp, text).and_then(|_| std::fs::rename(&tmp, path));
    match done {
        Ok(()) => Ok(()),
        Err(e) => refuse!("--out {}: {e}", path.display()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_read_back_to_the_same_draws() {
        let q = Quantities {
            objective: 5.634389846684259,
            force: 1498.0012,
            travel: 0.1,
            tyre_load: 1.0 / 3.0,
        };
        for d in [
            Draw {
                index: 3,
                values: vec![1000.1, 0.1 + 0.2],
                outcome: Ok((q, q)),
                warning: Some("a, \"b\"".into()),
            },
            Draw {
                index: 4,
                values: vec![-1.0, 2.0],
                outcome: Err("fmi2SetReal: body.m = -1 kg, \"out\", of range".into()),
                warning: None,
            },
        ] {
            assert_eq!(parse_row(&row(&d), 2), Some(d));
        }
    }
}
