//! # qzs-fmu
//!
//! The quasi-zero-stiffness (QZS) vibration sensor of Zhao et al. (IEEE TIE 2014) and its host
//! plants as an FMI 2.0 Co-Simulation FMU. Three layers, kept apart as in the Modelica
//! Association's Reference FMUs:
//!
//! - [`model`]: the physics, pure safe Rust (one file per plant);
//! - [`variables`]: the variable table read by the FMI layer and the XML generator;
//! - [`fmi2`]: the exported C API, the state machine and logging.
//!
//! `model` and `variables` forbid unsafe code; the unsafe pointer handling of the C API lives
//! in [`fmi2`] only, each block with a `// SAFETY:` comment.

pub mod fmi2;
pub mod model;
pub mod variables;

/// The FMU's model identifier: the shared library is `binaries/<platform>/QzsSensor.so`.
pub const MODEL_IDENTIFIER: &str = "QzsSensor";
