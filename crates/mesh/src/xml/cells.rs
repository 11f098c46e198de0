//! Unstructured cells as a reader finds them (VTK cell types and node order), before
//! tetrahedralization, and the one conversion from them to a [`TetMesh`].

use geom::DVec3;

use crate::{DataArray, TetMesh};

/// VTK cell type codes this crate reads.
pub mod vtk_type {
    pub const VERTEX: u8 = 1;
    pub const POLY_VERTEX: u8 = 2;
    pub const LINE: u8 = 3;
    pub const POLY_LINE: u8 = 4;
    pub const TRIANGLE: u8 = 5;
    pub const TRIANGLE_STRIP: u8 = 6;
    pub const POLYGON: u8 = 7;
    pub const PIXEL: u8 = 8;
    pub const QUAD: u8 = 9;
    pub const TETRA: u8 = 10;
    pub const VOXEL: u8 = 11;
    pub const HEXAHEDRON: u8 = 12;
    pub const WEDGE: u8 = 13;
    pub const PYRAMID: u8 = 14;
}

/// Unstructured 3-D cells: VTK's linear tetra, hexahedron, wedge and pyramid, in VTK's node
/// order, with point arrays (one tuple per point) and cell arrays (one tuple per cell).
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
