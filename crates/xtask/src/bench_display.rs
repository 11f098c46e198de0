//! The display section: frames/s of `tessera display` while interacting (being written; it adds
//! no cases yet).

use crate::bench::Case;
use std::path::Path;

/// The display cases (none yet).
pub fn display(_root: &Path, _quick: bool, _out: &mut Vec<Case>) {}
