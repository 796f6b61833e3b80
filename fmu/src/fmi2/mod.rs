//! The FMI 2.0 Co-Simulation layer: C types, the exported functions, the state machine with
//! its table of allowed states per function, the instance and FMU states. No physics: it
//! reaches the model only through [`crate::variables`] and [`crate::model::Simulation`].
//!
//! The only unsafe code of the crate is here: every unsafe operation sits in its own
//! `unsafe { }` block, also inside `unsafe fn`, with a `// SAFETY:` comment saying why it holds.

#![deny(unsafe_op_in_unsafe_fn)]
#![deny(clippy::undocumented_unsafe_blocks)]

pub mod api;
pub mod instance;
pub mod snapshot;
pub mod states;
pub mod types;
