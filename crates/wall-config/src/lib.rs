//! The display-wall layout: a TOML schema, its validation (errors name the key and its line),
//! and its resolution into plain tile data for the renderer, the compositor and the windows.
//!
//! # Schema
//!
//! ```toml
//! [wall]                       # wall-level defaults
//! tile_size = [1920, 1080]     # pixels of one panel (grid walls, and the default tile size)
//! mullion = [64, 54]           # hidden pixels between neighbouring panels: [horizontal, vertical]
//! background = [0.0, 0.0, 0.0] # RGB 0..1
//!
//! [grid]                       # the regular-grid shorthand ...
//! columns = 4
//! rows = 3
//! hosts = ["n01", "n02"]       # optional: host of each tile in tile order (or one per row)
//! display_ranks = [0, 1]       # optional: display rank of each tile (default: the tile id)
//!
//! [[tile]]                     # ... or explicit tiles (not both)
//! id = 0
//! viewport = [0, 0, 1920, 1080]  # [x, y, width, height] in wall pixels, origin top left, y down
//! display_rank = 0
//! host = "n01"
//! monitor = 0
//! fullscreen = true
//! window = [0, 0, 1920, 1080]    # window position and size when not fullscreen
//! controller = true              # the tile that takes user input (default: the first tile)
//!
//! [[host]]                     # optional: monitors per host, checked against its tiles
//! name = "n01"
//! monitors = 1
//! ```
//!
//! Grid tiles are numbered row-major from the top left from 0 (ParaView's order). Mullions are
//! gaps in the wall viewport: the picture runs on unbroken behind the bezels.

mod resolve;
mod schema;

pub use resolve::{resolve, ResolvedTile, Wall};
pub use schema::WallFile;

use std::path::{Path, PathBuf};

/// A wall-file error: the file, the line (if known), the key and what is wrong.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
#[error("{}{}: {message}", path.display(), line.map(|l| format!(":{l}")).unwrap_or_default())]
pub struct WallError {
    pub path: PathBuf,
    pub line: Option<usize>,
    pub message: String,
}

/// Read, parse, validate and resolve a wall file.
pub fn load(path: &Path) -> Result<Wall, WallError> {
    let text = std::fs::read_to_string(path).map_err(|e| WallError {
        path: path.to_path_buf(),
        line: None,
        message: format!("cannot read: {e}"),
    })?;
    parse(&text, path)
}

/// Parse, validate and resolve wall TOML; `path` only names the source in errors.
pub fn parse(text: &str, path: &Path) -> Result<Wall, WallError> {
    let file = schema::parse(text).map_err(|(offset, message)| WallError {
        path: path.to_path_buf(),
        line: offset.map(|o| line_of(text, o)),
        message,
    })?;
    resolve(&file).map_err(|(offset, message)| WallError {
        path: path.to_path_buf(),
        line: offset.map(|o| line_of(text, o)),
        message,
    })
}

/// A single tile of `w × h` pixels on display rank 0: what `--size WxH` means.
pub fn single(w: u32, h: u32) -> Wall {
    let file = WallFile::single(w, h);
    // A single positive-size tile always resolves.
    resolve(&file).unwrap_or_else(|_| unreachable!("a single tile always resolves"))
}

/// 1-based line of a byte offset.
fn line_of(text: &str, offset: usize) -> usize {
    geom::line_col(text, offset).0
}
