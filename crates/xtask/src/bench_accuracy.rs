//! The accuracy section: 800×800 renders against the CPU reference (being written; it adds no
//! cases yet).

use crate::bench::Case;
use std::path::Path;

/// The accuracy cases (none yet).
pub fn accuracy(_root: &Path, _quick: bool, _out: &mut Vec<Case>) {}
