//! Errors of this crate: bad input (a design the export cannot represent, a folder
//! that is not a run folder) and I/O, each with a message that says what to do.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum ViewError {
    /// The input cannot be shown or exported (e.g. a non-finite pose).
    #[error("{0}")]
    Invalid(String),
    /// The folder given to the viewer is not a run folder.
    #[error("{path} is not a run folder: {why}")]
    NotARun { path: PathBuf, why: String },
    /// A file path asked of the viewer that leads outside the run folder (`..`, an
    /// absolute path, a backslash, a NUL byte, a link pointing out).
    #[error("{0:?} is outside the run folder")]
    OutsideRun(String),
    /// A file path inside the run folder where there is no file.
    #[error("{0:?}: no such file in the run folder")]
    NoSuchFile(String),
    #[error("cannot render: {0}")]
    Render(#[from] blox_render::RenderError),
    #[error("{what} {path}: {source}")]
    Io {
        what: &'static str,
        path: PathBuf,
        source: std::io::Error,
    },
}

impl ViewError {
    pub(crate) fn io(what: &'static str, path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        ViewError::Io {
            what,
            path: path.into(),
            source,
        }
    }
}
