//! The analyses behind the CLI's commands: each returns typed data (curves, rows, points,
//! time series) that the CLI and the figures show through [`crate::views`].

pub mod accuracy;
pub mod design;
pub mod error;
pub mod force;
pub mod freq;
pub mod montecarlo;
pub mod run;
pub mod simulate;
