//! # qzs-controller
//!
//! Drives the QZS sensor FMU through a real FMI 2.0 importer (the libloading-based `fmi`
//! crate) and reports on the paper's plants.

pub mod fmu;
pub mod report;
