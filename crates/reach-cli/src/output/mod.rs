//! Output layer: atomic files, the MCAP recording and SVG figures.
//!
//! Everything here takes plain data (slices, `f64`, strings) so it does not depend on the
//! simulator or filter types. Every file is written through [`AtomicFile`]: it is built under a
//! temporary sibling name and renamed into place only when complete, so an interrupted run never
//! leaves a file that looks finished.

pub mod atomic;
pub mod mcap_out;
pub mod plot;

use std::path::PathBuf;

pub use atomic::{AtomicFile, FileSet, write_atomic};
pub use mcap_out::McapRecorder;

/// An error of the output layer; every variant names the file it concerns.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    /// Creating, writing, syncing or renaming the file failed.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file (final name) being written.
        path: PathBuf,
        /// The underlying I/O error.
        #[source]
        source: std::io::Error,
    },
    /// The MCAP writer rejected a record.
    #[error("{}: MCAP: {source}", path.display())]
    Mcap {
        /// The MCAP file being written.
        path: PathBuf,
        /// The underlying MCAP error.
        #[source]
        source: mcap::McapError,
    },
    /// A figure could not be drawn.
    #[error("{}: plot: {message}", path.display())]
    Plot {
        /// The SVG file being written.
        path: PathBuf,
        /// What the plotting library reported.
        message: String,
    },
    /// The data handed to the output layer is inconsistent (mismatched lengths, a negative or
    /// non-finite time stamp, an unknown alarm kind, ...).
    #[error("{}: {message}", path.display())]
    Invalid {
        /// The file the data was meant for.
        path: PathBuf,
        /// What is wrong with the data.
        message: String,
    },
}
