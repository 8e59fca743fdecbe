//! The error type of every drawing function.

use std::path::PathBuf;

/// Why a figure could not be drawn or written.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// The figure data is inconsistent (e.g. series of different lengths).
    #[error("invalid figure data: {0}")]
    Data(String),
    /// The embedded font could not be registered with plotters.
    #[error("the embedded font could not be registered")]
    Font,
    /// plotters failed while drawing the figure for `path`.
    #[error("drawing {path}: {message}")]
    Draw { path: PathBuf, message: String },
    /// Encoding a PNG or GIF failed.
    #[error("encoding {path}: {message}")]
    Encode { path: PathBuf, message: String },
    /// Writing a file failed.
    #[error("writing {path}: {error}")]
    Write {
        path: PathBuf,
        error: std::io::Error,
    },
    /// Reading a file (a figure for a report) failed.
    #[error("reading {path}: {error}")]
    Read {
        path: PathBuf,
        error: std::io::Error,
    },
}

/// An error raised inside a drawing routine, before the output path is known.
#[derive(Debug)]
pub(crate) struct DrawError(pub(crate) String);

impl<E: std::error::Error + Send + Sync> From<plotters::drawing::DrawingAreaErrorKind<E>>
    for DrawError
{
    fn from(e: plotters::drawing::DrawingAreaErrorKind<E>) -> Self {
        DrawError(e.to_string())
    }
}

pub(crate) type DrawResult = Result<(), DrawError>;
