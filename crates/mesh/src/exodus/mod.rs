//! Exodus II reader (`.ex2`, `.exo`, `.e`) over netCDF classic and 64-bit offset files:
//! element blocks of hexahedra, tetrahedra, wedges and pyramids, nodal and element variables
//! at one time step (X/Y/Z components glommed into vectors as ParaView does, [`glom`]).
//!
//! A share ([`read_exodus_share_cells`]): the elements of all 3-D blocks, in block order, are
//! split into `size` contiguous runs; rank `rank` reads only its run's connectivity, element
//! values, and the coordinates and nodal values of the nodes it touches (their smallest
//! covering range of node ids), renumbered in ascending global id order, so the
//! smallest-node-id diagonals of the tetrahedralization agree between neighbouring shares.

pub mod glom;
pub mod netcdf;
mod vars;

use std::path::Path;

use geom::DVec3;

use crate::tetra as vtk_type;
use crate::xml::cells::Cells;
use crate::{MeshError, TetMesh};
use netcdf::{NcFile, Var};

/// Reads an Exodus II file at time step `time_step` (0-based) and tetrahedralizes its cells.
pub fn read_exodus(path: impl AsRef<Path>, time_step: usize) -> Result<TetMesh, MeshError> {
    let path = path.as_ref();
    let cells = read_exodus_cells(path, time_step)?;
    crate::xml::cells::tetrahedralize(path, cells)
}

/// Reads an Exodus II file's 3-D element blocks as VTK-ordered cells with their arrays at time
/// step `time_step` (0-based). Blocks of other element types (2-D, beams, spheres, …) are
/// skipped; a file with no 3-D element is an error. Every node is kept, used or not.
pub fn read_exodus_cells(path: impl AsRef<Path>, time_step: usize) -> Result<Cells, MeshError> {
    read_exodus_share_cells(path, time_step, 0, 1)
}

/// Rank `rank`'s share of `size` (see the module's doc): its elements, the nodes they use and
/// the arrays on both. Shares of one file together hold every 3-D element once; a rank past
/// the number of elements gets no cells (but the arrays, empty). With `size` 1 this is
/// [`read_exodus_cells`].
pub fn read_exodus_share_cells(
    path: impl AsRef<Path>,
    time_step: usize,
    rank: usize,
    size: usize,
) -> Result<Cells, MeshError> {
    let path = path.as_ref();
    let nc = NcFile::open(path)?;
    let n = nc
        .dim("num_nodes")
        .ok_or_else(|| nc.error("dimension num_nodes", "missing: not an Exodus II file"))?;
    let coords = coord_vars(&nc, n)?;
    let blocks = read_blocks(&nc)?;
    let total: u64 = blocks
        .iter()
        .filter_map(|b| b.kept.as_ref())
        .map(|k| k.elements)
        .sum();
    if total == 0 {
        let found: Vec<&str> = blocks.iter().map(|b| b.elem_type.as_str()).collect();
        return Err(nc.error(
            "element blocks",
            format!("no 3-D element block (HEX8, TETRA4, WEDGE6, PYRAMID5); found {found:?}"),
        ));
    }
    let numrecs = nc.numrecs;
    let has_vars = nc.dim("num_nod_var").unwrap_or(0) + nc.dim("num_elem_var").unwrap_or(0) > 0;
    if (time_step as u64) >= numrecs.max(1) || (has_vars && numrecs == 0) {
        return Err(nc.error(
            "dimension time_step",
            format!("time step {time_step} out of range: the file has {numrecs} time steps"),
        ));
    }
    let (lo, hi) = share_range(total, rank, size);
    let (mut cells, parts) = read_connectivity(&nc, n, &blocks, lo, hi)?;
    let nodes = if size <= 1 {
        Nodes::all(n)
    } else {
        Nodes::used(n, &mut cells.connectivity)
    };
    cells.points = read_coords(&nc, &coords, n, &nodes)?;
    if has_vars {
        let t = time_step as u64;
        cells.point_arrays = vars::nodal(&nc, n, t, &nodes)?;
        cells.cell_arrays = vars::element(&nc, &blocks, &parts, t)?;
    }
    Ok(cells)
}

/// Elements `[lo, hi)` of `total` for rank `rank` of `size` (earlier ranks get the extra).
fn share_range(total: u64, rank: usize, size: usize) -> (u64, u64) {
    let size = size.max(1) as u64;
    let rank = rank as u64;
    let (base, extra) = (total / size, total % size);
    let lo = rank.saturating_mul(base).saturating_add(rank.min(extra));
    let hi = lo.saturating_add(base + u64::from(rank < extra));
    (lo.min(total), hi.min(total))
}

/// The nodes a share holds, as global 0-based ids.
pub(crate) struct Nodes {
    /// Ascending ids of the share's points; None: all nodes, in order.
    ids: Option<Vec<u32>>,
    /// The number of nodes of the file.
    n: u64,
}

impl Nodes {
    fn all(n: u64) -> Nodes {
        Nodes { ids: None, n }
    }

    /// The nodes `connectivity` (global ids) uses, which it is renumbered to.
    /// The ids were checked to be below `n`, which the coordinates bound by the file's size.
    fn used(n: u64, connectivity: &mut [u32]) -> Nodes {
        let mut local = vec![u32::MAX; n as usize];
        for &g in connectivity.iter() {
            local[g as usize] = 0;
        }
        let mut ids = Vec::new();
        for (g, l) in local.iter_mut().enumerate() {
            if *l == 0 {
                *l = ids.len() as u32;
                ids.push(g as u32);
            }
        }
        for g in connectivity.iter_mut() {
            *g = local[*g as usize];
        }
        Nodes { ids: Some(ids), n }
    }

    /// The smallest range of node ids holding the share's nodes: (first, count).
    pub(crate) fn span(&self) -> (u64, u64) {
        match &self.ids {
            None => (0, self.n),
            Some(ids) => match (ids.first(), ids.last()) {
                (Some(&a), Some(&b)) => (a as u64, (b - a) as u64 + 1),
                _ => (0, 0),
            },
        }
    }

    /// The share's values (one per node) out of the values of its [`Nodes::span`].
    pub(crate) fn pick(&self, span: Vec<f64>) -> Vec<f64> {
        match &self.ids {
            None => span,
            Some(ids) => {
                let first = self.span().0 as usize;
                ids.iter().map(|&g| span[g as usize - first]).collect()
            }
        }
    }
}

/// Where the coordinates are: one `coord(num_dim, num_nodes)` or `coordx`, `coordy`, `coordz`.
enum Coords<'v> {
    Joint(&'v Var, u64),
    Split(Vec<&'v Var>),
}

/// Finds the coordinate variables and checks their shapes against `n` nodes.
fn coord_vars<'v>(nc: &'v NcFile<'_>, n: u64) -> Result<Coords<'v>, MeshError> {
    if let Some(v) = nc.var("coord") {
        let shape = nc.shape(v);
        if shape.len() != 2 || shape[1] != n || shape[0] == 0 || shape[0] > 3 || v.is_record {
            return Err(nc.error(
                "variable coord",
                format!("shape {shape:?} is not (num_dim, {n})"),
            ));
        }
        return Ok(Coords::Joint(v, shape[0]));
    }
    let mut axes = Vec::new();
    for name in ["coordx", "coordy", "coordz"] {
        let Some(v) = nc.var(name) else { break };
        if v.count != n || v.is_record {
            return Err(nc.error(format!("variable {name}"), format!("expected {n} values")));
        }
        axes.push(v);
    }
    if axes.is_empty() {
        return Err(nc.error(
            "variable coord",
            "no coordinates (coord or coordx/coordy/coordz)",
        ));
    }
    Ok(Coords::Split(axes))
}

fn read_coords(
    nc: &NcFile<'_>,
    coords: &Coords<'_>,
    n: u64,
    nodes: &Nodes,
) -> Result<Vec<DVec3>, MeshError> {
    let (first, count) = nodes.span();
    let axes: Vec<Vec<f64>> = match coords {
        Coords::Joint(v, dims) => (0..*dims)
            .map(|k| nc.read_f64_range(v, 0, k * n + first, count))
            .collect::<Result<_, _>>()?,
        Coords::Split(vs) => vs
            .iter()
            .map(|v| nc.read_f64_range(v, 0, first, count))
            .collect::<Result<_, _>>()?,
    };
    let axes: Vec<Vec<f64>> = axes.into_iter().map(|a| nodes.pick(a)).collect();
    let len = axes.first().map_or(0, Vec::len);
    let get = |k: usize, i: usize| axes.get(k).map_or(0.0, |a| a[i]);
    Ok((0..len)
        .map(|i| DVec3::new(get(0, i), get(1, i), get(2, i)))
        .collect())
}

/// A block of 3-D elements this reader keeps.
struct Kept<'v> {
    connect: &'v Var,
    vtk: u8,
    corners: usize,
    /// Nodes per element in the file (at least `corners`).
    per_elem: u64,
    elements: u64,
}

/// One element block: its type and, for 3-D types, how to read it.
pub(crate) struct Block<'v> {
    elem_type: String,
    /// Its index (1-based) among the file's blocks, as in `connect<index>`.
    index: usize,
    kept: Option<Kept<'v>>,
}

/// The part of a kept block a share reads: elements `first..first + count` of block `index`.
pub(crate) struct Part {
    pub index: usize,
    pub first: u64,
    pub count: u64,
}

/// The VTK type and corner count of an Exodus element type, if it is a 3-D type we read.
fn vtk_cell(elem_type: &str, nodes: u64) -> Option<(u8, usize)> {
    let t = elem_type.to_ascii_uppercase();
    let (ty, corners) = if t.starts_with("HEX") {
        (vtk_type::VTK_HEXAHEDRON, 8)
    } else if t.starts_with("TET") {
        (vtk_type::VTK_TETRA, 4)
    } else if t.starts_with("WEDGE") {
        (vtk_type::VTK_WEDGE, 6)
    } else if t.starts_with("PYRAMID") {
        (vtk_type::VTK_PYRAMID, 5)
    } else {
        return None;
    };
    (nodes >= corners as u64).then_some((ty, corners))
}

fn read_blocks<'v>(nc: &'v NcFile<'_>) -> Result<Vec<Block<'v>>, MeshError> {
    let nblk = nc.dim("num_el_blk").unwrap_or(0);
    if nblk > nc.vars.len() as u64 {
        return Err(nc.error(
            "dimension num_el_blk",
            format!("{nblk} blocks but only {} variables", nc.vars.len()),
        ));
    }
    let mut blocks = Vec::new();
    for index in 1..=nblk as usize {
        let name = format!("connect{index}");
        // A block with no elements may have no connectivity variable.
        let Some(v) = nc.var(&name) else {
            blocks.push(Block {
                elem_type: String::new(),
                index,
                kept: None,
            });
            continue;
        };
        let shape = nc.shape(v);
        let elem_type = v.text_attr("elem_type").unwrap_or("").to_string();
        let [elements, per_elem] = shape[..] else {
            return Err(nc.error(
                format!("variable {name}"),
                format!("shape {shape:?} is not (elements, nodes)"),
            ));
        };
        let kept = vtk_cell(&elem_type, per_elem).map(|(vtk, corners)| Kept {
            connect: v,
            vtk,
            corners,
            per_elem,
            elements,
        });
        blocks.push(Block {
            elem_type,
            index,
            kept,
        });
    }
    Ok(blocks)
}

/// The cells of kept elements `[lo, hi)` (counted over the kept blocks in order), with global
/// 0-based node ids, and the part of each block they come from.
fn read_connectivity(
    nc: &NcFile<'_>,
    n: u64,
    blocks: &[Block<'_>],
    lo: u64,
    hi: u64,
) -> Result<(Cells, Vec<Part>), MeshError> {
    if n > u32::MAX as u64 {
        return Err(nc.error("dimension num_nodes", "more than 2^32 nodes"));
    }
    let mut cells = Cells::default();
    let mut parts = Vec::new();
    let mut start = 0u64;
    for b in blocks {
        let Some(k) = &b.kept else { continue };
        let (a, e) = (lo.max(start), hi.min(start + k.elements));
        start += k.elements;
        if a >= e {
            continue;
        }
        let (first, count) = (a - (start - k.elements), e - a);
        let name = format!("variable connect{}", b.index);
        // Both bounded by the variable's extent, which lies inside the file.
        let ids = nc.read_i64_range(k.connect, 0, first * k.per_elem, count * k.per_elem)?;
        cells.types.reserve(count as usize);
        cells.offsets.reserve(count as usize);
        cells.connectivity.reserve(count as usize * k.corners);
        let mut node = [0u32; 8];
        for (i, elem) in ids.chunks(k.per_elem as usize).enumerate() {
            for (c, &id) in elem[..k.corners].iter().enumerate() {
                if id < 1 || id as u64 > n {
                    return Err(nc.error(
                        &name,
                        format!("element {}: node id {id} outside 1..={n}", first + i as u64),
                    ));
                }
                node[c] = (id - 1) as u32;
            }
            if k.vtk == vtk_type::VTK_WEDGE {
                // Exodus orders a wedge's triangles the other way round from VTK.
                node.swap(1, 2);
                node.swap(4, 5);
            }
            cells.push(k.vtk, &node[..k.corners]);
        }
        parts.push(Part {
            index: b.index,
            first,
            count,
        });
    }
    Ok((cells, parts))
}

#[cfg(test)]
mod tests {
    use super::share_range;

    #[test]
    fn share_ranges_tile_the_elements() {
        for total in [0u64, 1, 7, 7472] {
            for size in 1..6 {
                let mut next = 0;
                for rank in 0..size {
                    let (lo, hi) = share_range(total, rank, size);
                    assert_eq!(lo, next, "{total} {rank}/{size}");
                    assert!(hi - lo <= total / size as u64 + 1);
                    next = hi;
                }
                assert_eq!(next, total);
            }
        }
    }
}
