//! The analyses' errors: a request they refuse (the message names the option and the value),
//! and a computation that fails, with its cause (settings, configuration, FMU, harmonic
//! balance, a file).

use qzs_hb::{HbError, SettingError};

/// Why an analysis did not run or did not finish.
#[derive(Debug, thiserror::Error)]
pub enum AnalysisError {
    /// A request the analysis refuses (an option's value, or options that do not go
    /// together): the message names them and says what is accepted.
    #[error("{0}")]
    Refused(String),
    /// A numerical setting out of its range.
    #[error(transparent)]
    Setting(#[from] SettingError),
    /// A configuration the model does not accept.
    #[error(transparent)]
    Config(#[from] crate::config::ConfigError),
    /// The FMU refused a call or a step.
    #[error(transparent)]
    Fmu(#[from] crate::fmu::FmuError),
    /// Harmonic balance failed on a curve.
    #[error("{curve}: {what}")]
    Hb {
        /// The curve's label.
        curve: String,
        /// What failed (`continuation failed`, …).
        what: String,
        /// Why.
        #[source]
        source: HbError,
    },
    /// A file could not be read.
    #[error(transparent)]
    File(#[from] crate::file::FileError),
    /// A batch of FMU experiments could not run (its back-end failed).
    #[error(transparent)]
    Experiments(#[from] crate::experiments::ExperimentError),
}

/// Result of an analysis.
pub type Result<T, E = AnalysisError> = std::result::Result<T, E>;

/// Returns [`AnalysisError::Refused`] with the formatted message.
macro_rules! refuse {
    ($($arg:tt)*) => {
        return Err($crate::analysis::error::AnalysisError::Refused(format!($($arg)*)))
    };
}
pub(crate) use refuse;
