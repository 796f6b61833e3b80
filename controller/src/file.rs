//! A file that could not be read or written, for every library error that touches files.

use std::path::Path;

/// What was done to which file, and why it failed.
#[derive(Debug, thiserror::Error)]
#[error("{what} {path}")]
pub struct FileError {
    /// `reading`, `writing` or `creating`, with what the file holds where that helps
    /// (`reading road profile`).
    pub what: &'static str,
    /// The file or folder.
    pub path: String,
    /// Why.
    #[source]
    pub source: std::io::Error,
}

impl FileError {
    /// The failure of `what` (`reading`, `writing`, …) on `path`, for `map_err`.
    pub fn of<'a>(
        what: &'static str,
        path: &'a Path,
    ) -> impl FnOnce(std::io::Error) -> FileError + 'a {
        move |source| FileError {
            what,
            path: path.display().to_string(),
            source,
        }
    }
}
