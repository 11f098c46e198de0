//! ParaView side by side: pvbatch timings where ParaView is installed (being written).

use anyhow::Result;
use std::path::Path;

/// Whole-frame render times of ParaView on `mesh` at `np` ranks; None where pvbatch is absent.
#[allow(dead_code)]
pub fn paraview_render_s(_root: &Path, _mesh: &str, _np: usize) -> Result<Option<Vec<f64>>> {
    Ok(None)
}
