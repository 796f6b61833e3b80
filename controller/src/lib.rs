//! # qzs-controller
//!
//! Analysis and design tools for the QZS sensor: harmonic balance with continuation and
//! stability (the `qzs-hb` crate) on the FMU's own model code ([`plants`]), and the FMU driven through a
//! real FMI 2.0 importer, the libloading-based `fmi` crate ([`fmu`]).

#![forbid(unsafe_code)]

pub mod analysis;
pub mod config;
pub mod experiments;
pub mod figures;
pub mod file;
pub mod fmu;
pub mod format;
pub mod plants;
pub mod plot;
pub mod progress;
pub mod settings;
pub mod ssp;
pub mod table;
pub mod tune;
pub mod views;
