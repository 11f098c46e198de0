//! The reader front door: the typed error every reader returns, the mesh source (`synthetic:N`
//! or a path), format detection from content and extension, whole and per-rank reads.

use std::fmt;
use std::path::{Path, PathBuf};

/// Where in a file a problem was found.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Location {
    /// The file as a whole (or not a position in it).
    File,
    /// A byte offset from the start of the file.
    Byte(u64),
    /// A line (1-based) of a text file and the byte offset where the problem starts.
    Line { line: u64, byte: u64 },
    /// An XML element (or netCDF variable/attribute) named by its path or key.
    Element(String),
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Location::File => Ok(()),
            Location::Byte(b) => write!(f, "byte {b}: "),
            Location::Line { line, byte } => write!(f, "line {line} (byte {byte}): "),
            Location::Element(e) => write!(f, "{e}: "),
        }
    }
}

/// The one error of every reader: the file, where in it, and what is wrong.
#[derive(Debug, thiserror::Error)]
#[error("{}: {location}{message}", path.display())]
pub struct MeshError {
    pub path: PathBuf,
    pub location: Location,
    pub message: String,
}

impl MeshError {
    pub fn new(path: impl AsRef<Path>, location: Location, message: impl Into<String>) -> Self {
        MeshError {
            path: path.as_ref().to_path_buf(),
            location,
            message: message.into(),
        }
    }
    /// An error at byte offset `byte`.
    pub fn at_byte(path: impl AsRef<Path>, byte: u64, message: impl Into<String>) -> Self {
        Self::new(path, Location::Byte(byte), message)
    }
    /// An error about the file as a whole.
    pub fn file(path: impl AsRef<Path>, message: impl Into<String>) -> Self {
        Self::new(path, Location::File, message)
    }
    /// An I/O error while reading the file.
    pub fn io(path: impl AsRef<Path>, err: &std::io::Error) -> Self {
        Self::new(path, Location::File, format!("cannot read: {err}"))
    }
}
