//! Views: the analyses' typed results as tables (text, CSV, JSON) and plot series. Only the
//! CLI, the figures and the tuner's report use them; the analyses return data.

pub mod accuracy;
pub mod design;
pub mod force;
pub mod freq;
pub mod montecarlo;
pub mod run;
pub mod simulate;
