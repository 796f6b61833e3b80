//! The `design` report as a table.

use crate::analysis::design::{DesignRow, DesignValue};
use crate::table::{Cell, Table};

/// The design report as a table.
pub fn design_table(rows: &[DesignRow], plant: &str) -> Table {
    let mut t = Table::new(
        format!("QZS sensor design: {plant}"),
        &["quantity", "value", "unit", "note"],
    );
    for r in rows {
        let value = match r.value {
            DesignValue::Num(v) => Cell::Num(v),
            DesignValue::Unstable => Cell::from("unstable"),
            DesignValue::Overflow => Cell::from("overflow (beyond 1.8e308)"),
        };
        t.push(vec![
            Cell::from(r.quantity.as_str()),
            value,
            Cell::from(r.unit),
            Cell::from(r.note.as_str()),
        ]);
    }
    t
}
