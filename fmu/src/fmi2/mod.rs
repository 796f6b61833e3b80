//! The FMI 2.0 layer (Model Exchange and Co-Simulation): C types, the exported functions, the state machine with
//! its table of allowed states per function, the instance and FMU states. No physics: it
//! reaches the model only through [`qzs_model::variables`] and [`qzs_model::Simulation`].
//!
//! The only unsafe code of the crate is here: every unsafe operation sits in its own
//! `unsafe { }` block, also inside `unsafe fn`, with a `// SAFETY:` comment saying why it holds.

#![deny(unsafe_op_in_unsafe_fn)]
#![deny(clippy::undocumented_unsafe_blocks)]

/// The value of a `Result<T, Status>`, or return the status from the enclosing function.
macro_rules! tri {
    ($e:expr) => {
        match $e {
            Ok(v) => v,
            Err(s) => return s,
        }
    };
}

pub mod api;
pub mod api_me;
pub mod instance;
pub mod model_exchange;
pub mod snapshot;
pub mod states;
pub mod types;
