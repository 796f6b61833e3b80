//! The FMI 2.0 Co-Simulation layer: C types, the exported functions, the per-instance state
//! machine and FMU states. No physics: it reaches the model only through
//! [`crate::variables`] and [`crate::model::Simulation`].

pub mod api;
pub mod instance;
pub mod snapshot;
pub mod types;
