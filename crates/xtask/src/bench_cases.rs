//! The suite's cases beyond the memory-copy baseline: one function per crate's benchmark.

use crate::bench::Case;
use anyhow::Result;
use std::path::Path;

/// Every case of the suite, in order.
pub fn all(_root: &Path, _quick: bool) -> Result<Vec<Case>> {
    Ok(Vec::new())
}
