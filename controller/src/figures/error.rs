//! The figures' errors: what a figure runs (harmonic balance, the FMU, a configuration, a
//! plot) failed, a file could not be written, or a figure was asked of the wrong plant; each
//! with the figure it belongs to.

use crate::analysis::error::AnalysisError;
use crate::config::ConfigError;
use crate::fmu::FmuError;
use crate::plot::PlotError;

/// Why a figure was not made.
#[derive(Debug, thiserror::Error)]
pub enum FigureError {
    /// A figure asked of a configuration it does not show.
    #[error("{0}")]
    Refused(String),
    /// An analysis failed.
    #[error(transparent)]
    Analysis(#[from] AnalysisError),
    /// A numerical setting out of its range.
    #[error(transparent)]
    Setting(#[from] qzs_hb::SettingError),
    /// A configuration the model does not accept.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The FMU refused a call or a step.
    #[error(transparent)]
    Fmu(#[from] FmuError),
    /// A plot could not be drawn.
    #[error(transparent)]
    Plot(#[from] PlotError),
    /// A file or folder could not be written.
    #[error(transparent)]
    File(#[from] crate::file::FileError),
    /// One figure failed.
    #[error("{figure} failed")]
    Figure {
        /// Its label.
        figure: String,
        /// Why.
        #[source]
        source: Box<FigureError>,
    },
}

/// Result of making figures.
pub type Result<T, E = FigureError> = std::result::Result<T, E>;
