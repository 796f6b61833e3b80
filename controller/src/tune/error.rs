//! The tuner's errors: a request it refuses or a result it cannot give (the message says which
//! option or limit, and what to do), and the failures of what it runs (harmonic balance, the
//! FMU, the configuration, a plot, a file), each with what was being done.

use crate::analysis::error::AnalysisError;
use crate::config::ConfigError;
use crate::fmu::FmuError;
use crate::plot::PlotError;

/// Why a tuning did not run or did not finish.
#[derive(Debug, thiserror::Error)]
pub enum TuneError {
    /// A request the tuner refuses, or a result it cannot give.
    #[error("{0}")]
    Refused(String),
    /// An analysis (harmonic balance, a road profile) failed.
    #[error(transparent)]
    Analysis(#[from] AnalysisError),
    /// A configuration the model does not accept.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The FMU refused a call or a step.
    #[error(transparent)]
    Fmu(#[from] FmuError),
    /// Harmonic balance failed at one point.
    #[error(transparent)]
    Hb(#[from] qzs_hb::HbError),
    /// The numerical settings could not be written as TOML.
    #[error(transparent)]
    Toml(#[from] toml::ser::Error),
    /// A plot could not be drawn.
    #[error(transparent)]
    Plot(#[from] PlotError),
    /// A file could not be written.
    #[error(transparent)]
    File(#[from] crate::file::FileError),
    /// A failure while doing `doing`.
    #[error("{doing}")]
    While {
        /// What was being done.
        doing: String,
        /// The failure.
        #[source]
        source: Box<TuneError>,
    },
}

impl TuneError {
    /// The message with every cause after it, `a: b: c` (as the CLI prints an error).
    pub fn chain(&self) -> String {
        let mut text = self.to_string();
        let mut cause = std::error::Error::source(self);
        while let Some(c) = cause {
            text.push_str(": ");
            text.push_str(&c.to_string());
            cause = c.source();
        }
        text
    }
}

/// Result of the tuner.
pub type Result<T, E = TuneError> = std::result::Result<T, E>;

/// Returns [`TuneError::Refused`] with the formatted message.
macro_rules! refuse {
    ($($arg:tt)*) => {
        return Err($crate::tune::error::TuneError::Refused(format!($($arg)*)))
    };
}
pub(crate) use refuse;

/// Says what was being done when a call failed.
pub trait While<T> {
    /// The error, as the failure of `doing`.
    fn doing(self, doing: impl FnOnce() -> String) -> Result<T>;
}

impl<T, E: Into<TuneError>> While<T> for std::result::Result<T, E> {
    fn doing(self, doing: impl FnOnce() -> String) -> Result<T> {
        self.map_err(|e| TuneError::While {
            doing: doing(),
            source: Box::new(e.into()),
        })
    }
}
