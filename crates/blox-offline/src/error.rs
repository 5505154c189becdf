//! Why the offline designer could not read a silhouette source or make a design.
//!
//! Each variant names the input (the icon set's file, the icon, the text, the
//! object) and, where there is one, what would be accepted; errors from the JSON
//! reader, the SVG reader, the file system and the fit are kept as sources.

use crate::fit::FitError;
use std::path::PathBuf;

/// Everything that can go wrong between a word and an offline design.
#[derive(Debug, thiserror::Error)]
pub enum OfflineError {
    /// A file or folder of the user's could not be read or written.
    #[error("cannot {action} {}: {source}", path.display())]
    Io {
        /// `read` or `write`.
        action: &'static str,
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A file of the user's that is refused before it is parsed (not a regular
    /// file, too large, not UTF-8).
    #[error("{0}")]
    Input(#[from] blox_core::InputError),
    /// An icon set (named by `origin`) is not JSON.
    #[error("{origin}: not JSON ({source})")]
    NotJson {
        origin: String,
        #[source]
        source: serde_json::Error,
    },
    /// JSON that is not an Iconify set; `what` says which part is missing.
    #[error("{origin}: {what}")]
    NotIconSet { origin: String, what: &'static str },
    /// An Iconify set none of whose icons has a drawing.
    #[error("{origin}: the set {prefix:?} has no icons with a body")]
    NoIconBodies { origin: String, prefix: String },
    /// The icon's SVG body cannot be parsed.
    #[error("the icon's SVG cannot be read: {0}")]
    Svg(#[source] resvg::usvg::Error),
    /// A raster of no pixels was asked for.
    #[error("empty raster")]
    EmptyRaster,
    /// The icon (named by its source) has a zero-sized viewBox.
    #[error("{0}: the icon has an empty viewBox")]
    EmptyViewBox(String),
    /// The icon (named by its source) covers no pixel.
    #[error("{0}: the icon draws nothing")]
    DrawsNothing(String),
    /// Cleaning (closing cuts, dropping specks) left nothing of the icon.
    #[error("{0}: nothing is left of the icon after cleaning")]
    NothingLeft(String),
    /// Text (only spaces, say) whose glyphs cover no cell.
    #[error("{0:?} has no visible characters")]
    NoVisibleCharacters(String),
    /// Text for the block font that is empty or only spaces.
    #[error("there is no text to build")]
    NoText,
    /// Text longer than the block font lays out.
    #[error("{text:?} is longer than the block font lays out ({max} characters)")]
    TextTooLong { text: String, max: usize },
    /// A character the block font does not have.
    #[error("the block font has letters A-Z and digits 0-9, not {0:?}")]
    NotInFont(char),
    /// The silhouette (named by its label) cannot be fitted with the blocks.
    #[error("{label}: {source}")]
    Fit {
        label: String,
        #[source]
        source: FitError,
    },
}
