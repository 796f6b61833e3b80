//! The FMI 2.0 Co-Simulation layer: C types, the exported functions, the state machine with
//! its table of allowed states per function, the instance and FMU states. No physics: it
//! reaches the model only through [`crate::variables`] and [`crate::model::Simulation`].

pub mod api;
pub mod instance;
pub mod snapshot;
pub mod states;
pub mod types;
