//! The analyses behind the CLI's commands: each returns a [`crate::table::Table`] (and plot
//! series) so that the `figures` command can reuse them.

pub mod accuracy;
pub mod design;
pub mod force;
pub mod freq;
pub mod simulate;
