//! Result tables and their three output formats: an aligned text table, CSV and JSON.

use crate::format::short;
use serde_json::json;
use std::fmt::Write;

/// A cell: a number or a text.
#[derive(Clone, Debug, PartialEq)]
pub enum Cell {
    /// A number (printed with 6 significant digits in tables, full precision in CSV/JSON).
    Num(f64),
    /// A whole number (a count or an index).
    Int(i64),
    /// A text.
    Text(String),
    /// No value (blank in tables and CSV, null in JSON).
    Empty,
}

impl Cell {
    fn display(&self) -> String {
        match self {
            Cell::Num(v) => short(*v),
            Cell::Int(i) => i.to_string(),
            Cell::Text(t) => t.clone(),
            Cell::Empty => String::new(),
        }
    }
}

impl From<f64> for Cell {
    fn from(v: f64) -> Self {
        Cell::Num(v)
    }
}

impl From<&str> for Cell {
    fn from(v: &str) -> Self {
        Cell::Text(v.to_string())
    }
}

impl From<String> for Cell {
    fn from(v: String) -> Self {
        Cell::Text(v)
    }
}

impl From<bool> for Cell {
    fn from(v: bool) -> Self {
        Cell::Text(if v { "yes" } else { "no" }.into())
    }
}

/// Output format of a command.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    /// Aligned columns.
    Table,
    /// Comma-separated values.
    Csv,
    /// JSON: an object with `title`, `columns`, `rows`, `notes` (and `settings` where
    /// numerical settings apply); `qzs tune` and `qzs montecarlo` print their reports instead
    /// (docs/tuning.md, docs/dask.md).
    Json,
}

/// A titled table with notes.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Table {
    /// Title.
    pub title: String,
    /// Column headers (with units).
    pub columns: Vec<String>,
    /// Rows.
    pub rows: Vec<Vec<Cell>>,
    /// Lines of text shown after the table (folds, jumps, warnings).
    pub notes: Vec<String>,
    /// Numerical settings behind the result, reported in the JSON output.
    pub settings: Option<serde_json::Value>,
}

impl Table {
    /// An empty table.
    pub fn new(title: impl Into<String>, columns: &[&str]) -> Self {
        Table {
            title: title.into(),
            columns: columns.iter().map(|c| c.to_string()).collect(),
            rows: vec![],
            notes: vec![],
            settings: None,
        }
    }

    /// Appends a row.
    pub fn push(&mut self, row: Vec<Cell>) {
        self.rows.push(row);
    }

    /// Renders in `format`.
    pub fn render(&self, format: Format) -> String {
        match format {
            Format::Table => self.text(),
            Format::Csv => self.csv(),
            Format::Json => {
                serde_json::to_string_pretty(&self.json()).expect("serialisable") + "\n"
            }
        }
    }

    fn text(&self) -> String {
        let cells: Vec<Vec<String>> = self
            .rows
            .iter()
            .map(|r| r.iter().map(Cell::display).collect())
            .collect();
        let widths: Vec<usize> = (0..self.columns.len())
            .map(|j| {
                cells
                    .iter()
                    .map(|r| r.get(j).map_or(0, |s| s.chars().count()))
                    .chain([self.columns[j].chars().count()])
                    .max()
                    .unwrap_or(0)
            })
            .collect();
        let mut out = String::new();
        if !self.title.is_empty() {
            writeln!(out, "{}", self.title).ok();
        }
        // Numeric columns right-aligned, text columns left-aligned.
        let numeric: Vec<bool> = (0..self.columns.len())
            .map(|j| {
                self.rows.iter().all(|r| {
                    matches!(
                        r.get(j),
                        Some(Cell::Num(_) | Cell::Int(_) | Cell::Empty) | None
                    )
                })
            })
            .collect();
        let line = |row: &[String]| {
            row.iter()
                .enumerate()
                .map(|(j, c)| {
                    if numeric[j] {
                        format!("{c:>w$}", w = widths[j])
                    } else {
                        format!("{c:<w$}", w = widths[j])
                    }
                })
                .collect::<Vec<_>>()
                .join("  ")
                .trim_end()
                .to_string()
        };
        writeln!(out, "{}", line(&self.columns)).ok();
        for r in &cells {
            writeln!(out, "{}", line(r)).ok();
        }
        for n in &self.notes {
            writeln!(out, "{n}").ok();
        }
        out
    }

    /// CSV (notes as unquoted `# ` comment lines after the data).
    pub fn csv(&self) -> String {
        let esc = |s: &str| {
            if s.contains([',', '"', '\n']) {
                format!("\"{}\"", s.replace('"', "\"\""))
            } else {
                s.to_string()
            }
        };
        let mut out = self
            .columns
            .iter()
            .map(|c| esc(c))
            .collect::<Vec<_>>()
            .join(",")
            + "\n";
        for r in &self.rows {
            let line: Vec<String> = r
                .iter()
                .map(|c| match c {
                    Cell::Num(v) => format!("{v:e}"),
                    Cell::Int(i) => i.to_string(),
                    Cell::Text(t) => esc(t),
                    Cell::Empty => String::new(),
                })
                .collect();
            out += &(line.join(",") + "\n");
        }
        // Notes as comment lines, all alike: `# ` and the text on one line, never quoted, so that
        // comment-aware readers (pandas' `comment='#'`, numpy's `comments='#'`) skip them whole.
        for n in &self.notes {
            out += &format!("# {}\n", n.replace(['\r', '\n'], " "));
        }
        out
    }

    fn json(&self) -> serde_json::Value {
        let rows: Vec<serde_json::Value> = self
            .rows
            .iter()
            .map(|r| {
                serde_json::Value::Array(
                    r.iter()
                        .map(|c| match c {
                            Cell::Num(v) if v.is_finite() => json!(v),
                            Cell::Num(_) | Cell::Empty => serde_json::Value::Null,
                            Cell::Int(i) => json!(i),
                            Cell::Text(t) => json!(t),
                        })
                        .collect(),
                )
            })
            .collect();
        let mut v = json!({ "title": self.title, "columns": self.columns, "rows": rows, "notes": self.notes });
        if let Some(s) = &self.settings {
            v["settings"] = s.clone();
        }
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_keeps_integers_blanks_and_writes_every_note_as_a_plain_comment_line() {
        let mut t = Table::new("t", &["branch", "value", "state"]);
        t.push(vec![Cell::Int(1), Cell::Empty, Cell::from("a, b")]);
        t.notes.push("fold at 5.1, |x| = 2".into());
        t.notes.push("plain \"quoted\"\nsecond line".into());
        let csv = t.csv();
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(lines[1], "1,,\"a, b\"");
        assert_eq!(lines[2], "# fold at 5.1, |x| = 2");
        assert_eq!(lines[3], "# plain \"quoted\" second line");
        assert_eq!(lines.len(), 4);
        let j: serde_json::Value = serde_json::from_str(&t.render(Format::Json)).unwrap();
        assert_eq!(j["rows"][0][0], 1);
        assert!(j["rows"][0][1].is_null());
    }
}
