//! Unstructured cells as a reader finds them (VTK cell types and node order), before
//! tetrahedralization, and the one conversion from them to a [`TetMesh`].

use std::path::Path;

use geom::DVec3;

use crate::{DataArray, Location, MeshError, TetMesh};

/// Unstructured cells of VTK's linear types (codes 1 to 14, [`crate::tetra`]'s constants) in
/// VTK's node order, with point arrays (one tuple per point) and cell arrays (one tuple per
/// cell).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Cells {
    pub points: Vec<DVec3>,
    /// Point indices of all cells, one cell after the other.
    pub connectivity: Vec<u32>,
    /// End of each cell's indices in `connectivity`: cell `i` is `offsets[i-1]..offsets[i]`.
    pub offsets: Vec<usize>,
    /// VTK cell type of each cell.
    pub types: Vec<u8>,
    pub point_arrays: Vec<DataArray>,
    pub cell_arrays: Vec<DataArray>,
}

impl Cells {
    /// Number of cells.
    pub fn len(&self) -> usize {
        self.types.len()
    }
    pub fn is_empty(&self) -> bool {
        self.types.is_empty()
    }
    /// The point indices of cell `i`.
    pub fn cell(&self, i: usize) -> &[u32] {
        let start = if i == 0 { 0 } else { self.offsets[i - 1] };
        &self.connectivity[start..self.offsets[i]]
    }
    /// Appends one cell.
    pub fn push(&mut self, ty: u8, nodes: &[u32]) {
        self.types.push(ty);
        self.connectivity.extend_from_slice(nodes);
        self.offsets.push(self.connectivity.len());
    }
}

impl Cells {
    /// Appends `other`'s cells and points (indices shifted); both must carry arrays of the
    /// same names and component counts.
    pub fn append(&mut self, other: Cells) -> Result<(), String> {
        if self.points.is_empty() && self.types.is_empty() {
            *self = other;
            return Ok(());
        }
        merge_arrays(&mut self.point_arrays, other.point_arrays, "point")?;
        merge_arrays(&mut self.cell_arrays, other.cell_arrays, "cell")?;
        if self.points.len() + other.points.len() > u32::MAX as usize {
            return Err("more than 2^32 points".into());
        }
        let shift = self.points.len() as u32;
        let base = self.connectivity.len();
        self.points.extend(other.points);
        self.connectivity
            .extend(other.connectivity.iter().map(|&i| i + shift));
        self.offsets.extend(other.offsets.iter().map(|&o| o + base));
        self.types.extend(other.types);
        Ok(())
    }
}

fn merge_arrays(into: &mut [DataArray], from: Vec<DataArray>, kind: &str) -> Result<(), String> {
    let same = into.len() == from.len()
        && into
            .iter()
            .zip(&from)
            .all(|(a, b)| a.name == b.name && a.components == b.components);
    if !same {
        let names = |v: &[DataArray]| v.iter().map(|a| a.name.clone()).collect::<Vec<_>>();
        return Err(format!(
            "pieces carry different {kind} arrays: {:?} and {:?}",
            names(into),
            names(&from)
        ));
    }
    for (a, b) in into.iter_mut().zip(from) {
        a.values.extend(b.values);
    }
    Ok(())
}

/// Tetrahedralizes cells read from `path` (3-D cells become tets; 2-D and 1-D cells, which
/// [`crate::tetra::tetrahedralize`] turns into a surface, are not part of the mesh).
pub fn tetrahedralize(path: &Path, cells: Cells) -> Result<TetMesh, MeshError> {
    crate::tetra::tetrahedralize(cells.into())
        .map(|t| t.mesh)
        .map_err(|e| MeshError::new(path, Location::None, e.to_string()))
}
