//! # qzs-fmu
//!
//! The FMI 2.0 layer of the QZS sensor FMU (Model Exchange and Co-Simulation): the exported C
//! API, the state machine with one allowed-state table per function, FMU states and logging.
//! The physics and the variable table are the `qzs-model` crate (pure safe Rust, re-exported
//! here as [`model`]); this crate holds all of the FMU's `unsafe` code, each block with a
//! `// SAFETY:` comment, as in the Modelica Association's Reference FMUs.

pub mod fmi2;

pub use qzs_model as model;
pub use qzs_model::{variables, MODEL_IDENTIFIER};
