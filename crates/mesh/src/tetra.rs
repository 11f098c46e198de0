//! The readers' intermediate "cell soup" (points plus VTK cells or a structured grid) and its
//! conforming tetrahedralization into a [`TetMesh`] and a [`Surface`].
//!
//! Conformity: a quad face shared by two cells must be split by the same diagonal on both sides.
//! - Structured grids: 5 tets per hex, the pattern alternating with the parity of `i + j + k`
//!   (global indices), so neighbouring hexes' face diagonals agree.
//! - Unstructured hexes, wedges and pyramids: every quad face is split by the diagonal through its
//!   smallest global node id. A hex becomes 5 tets when all six chosen diagonals form one of the
//!   two inscribed tetrahedra, 6 otherwise (a cone from its smallest node over the three faces
//!   away from it); a wedge gives 3 tets, a pyramid 2.
//!
//! Tets are oriented positive ([`TetMesh::tet_volume`] > 0) for cells in VTK's node order; the
//! orientation is decided topologically (on the cell's reference shape), so cells that really are
//! folded in the data stay visible as inverted tets. A grid whose majority of tets come out
//! negative (a left-handed structured grid) is flipped as a whole.

use std::collections::BTreeMap;

use geom::DVec3;
use rayon::prelude::*;

use crate::{DataArray, Surface, TetMesh};

pub const VTK_VERTEX: u8 = 1;
pub const VTK_POLY_VERTEX: u8 = 2;
pub const VTK_LINE: u8 = 3;
pub const VTK_POLY_LINE: u8 = 4;
pub const VTK_TRIANGLE: u8 = 5;
pub const VTK_TRIANGLE_STRIP: u8 = 6;
pub const VTK_POLYGON: u8 = 7;
pub const VTK_PIXEL: u8 = 8;
pub const VTK_QUAD: u8 = 9;
pub const VTK_TETRA: u8 = 10;
pub const VTK_VOXEL: u8 = 11;
pub const VTK_HEXAHEDRON: u8 = 12;
pub const VTK_WEDGE: u8 = 13;
pub const VTK_PYRAMID: u8 = 14;

/// VTK's name of a cell type ("HEXAHEDRON"), or "TYPE_<n>" for others.
pub fn cell_type_name(t: u8) -> String {
    let s = match t {
        VTK_VERTEX => "VERTEX",
        VTK_POLY_VERTEX => "POLY_VERTEX",
        VTK_LINE => "LINE",
        VTK_POLY_LINE => "POLY_LINE",
        VTK_TRIANGLE => "TRIANGLE",
        VTK_TRIANGLE_STRIP => "TRIANGLE_STRIP",
        VTK_POLYGON => "POLYGON",
        VTK_PIXEL => "PIXEL",
        VTK_QUAD => "QUAD",
        VTK_TETRA => "TETRA",
        VTK_VOXEL => "VOXEL",
        VTK_HEXAHEDRON => "HEXAHEDRON",
        VTK_WEDGE => "WEDGE",
        VTK_PYRAMID => "PYRAMID",
        _ => return format!("TYPE_{t}"),
    };
    s.to_string()
}

/// How the soup's points are connected.
#[derive(Clone, Debug, PartialEq)]
pub enum Topology {
    /// A structured grid of `dims` points, i fastest. `origin` is the global (i, j, k) of the
    /// first point (non-zero for a share of a larger grid; it fixes the 5-tet parity).
    /// `cell_type` is what the cells are called ([`VTK_HEXAHEDRON`] or [`VTK_VOXEL`]).
    /// `blank` marks blanked points (PLOT3D IBLANK 0), one per point, or is empty: the cells
    /// touching a blanked point are left out (3D grids).
    Structured {
        dims: [usize; 3],
        origin: [usize; 3],
        cell_type: u8,
        blank: Vec<bool>,
    },
    /// Explicit VTK cells, offsets as in VTK XML: cell `c` has type `types[c]` and nodes
    /// `connectivity[offsets[c - 1]..offsets[c]]` (from 0 for the first; `offsets.len() ==
    /// types.len()`).
    Unstructured {
        types: Vec<u8>,
        offsets: Vec<usize>,
        connectivity: Vec<u32>,
    },
}

/// Points, cells and their arrays as a reader found them, before tetrahedralization.
#[derive(Clone, Debug, PartialEq)]
pub struct CellSoup {
    pub points: Vec<DVec3>,
    pub topology: Topology,
    /// One tuple per point.
    pub point_arrays: Vec<DataArray>,
    /// One tuple per cell.
    pub cell_arrays: Vec<DataArray>,
}

/// Why a soup cannot be tetrahedralized.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum TetraError {
    #[error("cell {cell}: unsupported cell type {ty}")]
    UnsupportedType { cell: usize, ty: u8 },
    #[error("cell {cell}: type {ty} needs {need} nodes, has {has}")]
    NodeCount {
        cell: usize,
        ty: u8,
        /// "8" or "at least 3".
        need: String,
        has: usize,
    },
    #[error("cell {cell}: node {node} is out of range ({points} points)")]
    NodeRange {
        cell: usize,
        node: u32,
        points: usize,
    },
    #[error("bad cell offsets: {0}")]
    Offsets(String),
    #[error("{what} array {name:?} has {has} values, expected {need}")]
    ArrayLength {
        what: &'static str,
        name: String,
        has: usize,
        need: usize,
    },
    #[error("grid of {dims:?} points does not match {points} points")]
    GridSize { dims: [usize; 3], points: usize },
    #[error("too many points for 32-bit indices: {0}")]
    TooManyPoints(usize),
}

/// The result of tetrahedralizing a soup.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Tetrahedralized {
    pub mesh: TetMesh,
    pub surface: Surface,
    /// Input cells counted per VTK cell type.
    pub cell_counts: BTreeMap<u8, u64>,
    /// TETRA cells given with negative volume (against VTK's node order) and turned over.
    pub reoriented: u64,
}

/// Reference coordinates of a hexahedron's nodes in VTK order (also used for structured grids).
const HEX_REF: [[f64; 3]; 8] = [
    [0.0, 0.0, 0.0],
    [1.0, 0.0, 0.0],
    [1.0, 1.0, 0.0],
    [0.0, 1.0, 0.0],
    [0.0, 0.0, 1.0],
    [1.0, 0.0, 1.0],
    [1.0, 1.0, 1.0],
    [0.0, 1.0, 1.0],
];
const HEX_FACES: [&[u8]; 6] = [
    &[0, 1, 2, 3],
    &[4, 5, 6, 7],
    &[0, 1, 5, 4],
    &[1, 2, 6, 5],
    &[2, 3, 7, 6],
    &[3, 0, 4, 7],
];
/// The two inscribed tetrahedra of a hex (even and odd corners) and each one's complement.
const HEX_EVEN: [u8; 4] = [0, 2, 5, 7];
const HEX_ODD: [u8; 4] = [1, 3, 4, 6];
/// Corner tets: a corner and its three edge neighbours.
const HEX_CORNER: [[u8; 4]; 8] = [
    [0, 1, 3, 4],
    [1, 0, 2, 5],
    [2, 1, 3, 6],
    [3, 0, 2, 7],
    [4, 0, 5, 7],
    [5, 1, 4, 6],
    [6, 2, 5, 7],
    [7, 3, 4, 6],
];
const WEDGE_REF: [[f64; 3]; 6] = [
    [0.0, 0.0, 0.0],
    [0.0, 1.0, 0.0],
    [1.0, 0.0, 0.0],
    [0.0, 0.0, 1.0],
    [0.0, 1.0, 1.0],
    [1.0, 0.0, 1.0],
];
const WEDGE_FACES: [&[u8]; 5] = [
    &[0, 1, 2],
    &[3, 4, 5],
    &[0, 1, 4, 3],
    &[1, 2, 5, 4],
    &[2, 0, 3, 5],
];
const PYRAMID_REF: [[f64; 3]; 5] = [
    [0.0, 0.0, 0.0],
    [1.0, 0.0, 0.0],
    [1.0, 1.0, 0.0],
    [0.0, 1.0, 0.0],
    [0.5, 0.5, 1.0],
];
const PYRAMID_FACES: [&[u8]; 5] = [
    &[0, 1, 2, 3],
    &[0, 1, 4],
    &[1, 2, 4],
    &[2, 3, 4],
    &[3, 0, 4],
];

fn ref_volume(r: &[[f64; 3]], t: [u8; 4]) -> f64 {
    let p = t.map(|i| DVec3::from_array(r[i as usize]));
    (p[1] - p[0]).cross(p[2] - p[0]).dot(p[3] - p[0])
}

/// `t` reordered so that its volume on the reference shape is positive.
fn orient(r: &[[f64; 3]], t: [u8; 4]) -> [u8; 4] {
    if ref_volume(r, t) < 0.0 {
        [t[0], t[2], t[1], t[3]]
    } else {
        t
    }
}

/// The 5 tets of a hex (local nodes), positive on the reference hex: `central` is the inscribed
/// tet, the other four are the corners not in it.
fn five_split(central: [u8; 4]) -> [[u8; 4]; 5] {
    let others = if central == HEX_EVEN {
        HEX_ODD
    } else {
        HEX_EVEN
    };
    let mut out = [orient(&HEX_REF, central); 5];
    for (o, &c) in out[1..].iter_mut().zip(&others) {
        *o = orient(&HEX_REF, HEX_CORNER[c as usize]);
    }
    out
}

impl From<crate::xml::cells::Cells> for CellSoup {
    fn from(c: crate::xml::cells::Cells) -> Self {
        CellSoup {
            points: c.points,
            topology: Topology::Unstructured {
                types: c.types,
                offsets: c.offsets,
                connectivity: c.connectivity,
            },
            point_arrays: c.point_arrays,
            cell_arrays: c.cell_arrays,
        }
    }
}

/// Splits the soup's 3D cells into tets and its 2D/1D cells into a surface.
pub fn tetrahedralize(soup: CellSoup) -> Result<Tetrahedralized, TetraError> {
    let n_points = soup.points.len();
    if u32::try_from(n_points).is_err() {
        return Err(TetraError::TooManyPoints(n_points));
    }
    for a in &soup.point_arrays {
        check_len("point", a, n_points)?;
    }
    let CellSoup {
        points,
        topology,
        point_arrays,
        cell_arrays,
    } = soup;
    let (tets, tet_cell, surf, cell_counts, n_cells) = match &topology {
        Topology::Structured {
            dims,
            origin,
            cell_type,
            blank,
        } => structured(&points, *dims, *origin, *cell_type, blank)?,
        Topology::Unstructured {
            types,
            offsets,
            connectivity,
        } => unstructured(n_points, types, offsets, connectivity)?,
    };
    for a in &cell_arrays {
        check_len("cell", a, n_cells)?;
    }
    let mut mesh = TetMesh {
        points,
        tets,
        point_arrays,
        cell_arrays: Vec::new(),
        source_cells: n_cells as u64,
    };
    fix_handedness(&mut mesh);
    let reoriented = match (&topology, &tet_cell) {
        (Topology::Unstructured { types, .. }, TetCell::Explicit(cells)) => {
            reorient_tetra_cells(&mut mesh, types, cells)
        }
        _ => 0,
    };
    mesh.cell_arrays = cell_arrays
        .iter()
        .map(|a| gather(a, &tet_cell, mesh.tets.len()))
        .collect();
    let surface = surf.build(&mesh.points, &mesh.point_arrays);
    Ok(Tetrahedralized {
        mesh,
        surface,
        cell_counts,
        reoriented,
    })
}

fn check_len(what: &'static str, a: &DataArray, n: usize) -> Result<(), TetraError> {
    let need = n.saturating_mul(a.components);
    if a.components == 0 || a.values.len() != need {
        return Err(TetraError::ArrayLength {
            what,
            name: a.name.clone(),
            has: a.values.len(),
            need,
        });
    }
    Ok(())
}

/// Which input cell each tet came from.
enum TetCell {
    /// Structured: tet `t` comes from cell `t / 5`.
    Every5,
    Explicit(Vec<u32>),
}

fn gather(a: &DataArray, tc: &TetCell, n_tets: usize) -> DataArray {
    let c = a.components;
    let mut values = vec![0.0; n_tets * c];
    values
        .par_chunks_mut(c * 4096)
        .enumerate()
        .for_each(|(chunk, out)| {
            for (k, o) in out.chunks_mut(c).enumerate() {
                let t = chunk * 4096 + k;
                let cell = match tc {
                    TetCell::Every5 => t / 5,
                    TetCell::Explicit(v) => v[t] as usize,
                };
                o.copy_from_slice(&a.values[cell * c..(cell + 1) * c]);
            }
        });
    DataArray::new(a.name.clone(), c, values)
}

/// Turns over the tets of input TETRA cells that have negative volume (a tet's node order carries
/// no other information); returns how many.
fn reorient_tetra_cells(m: &mut TetMesh, types: &[u8], cells: &[u32]) -> u64 {
    let points = &m.points;
    m.tets
        .par_iter_mut()
        .zip(cells.par_iter())
        .map(|(t, &c)| {
            let [a, b, cc, d] = t.map(|i| points[i as usize]);
            let v = (b - a).cross(cc - a).dot(d - a);
            if types[c as usize] == VTK_TETRA && v < 0.0 {
                t.swap(1, 2);
                1
            } else {
                0
            }
        })
        .sum()
}

/// Flips every tet when most of them have negative volume (a left-handed grid).
fn fix_handedness(m: &mut TetMesh) {
    let (neg, pos) = (0..m.tets.len())
        .into_par_iter()
        .map(|t| {
            let v = m.tet_volume(t);
            ((v < 0.0) as usize, (v > 0.0) as usize)
        })
        .reduce(|| (0, 0), |a, b| (a.0 + b.0, a.1 + b.1));
    if neg > pos {
        m.tets.par_iter_mut().for_each(|t| t.swap(1, 2));
    }
}

type Split = (
    Vec<[u32; 4]>,
    TetCell,
    SurfaceCells,
    BTreeMap<u8, u64>,
    usize,
);

fn structured(
    points: &[DVec3],
    dims: [usize; 3],
    origin: [usize; 3],
    cell_type: u8,
    blank: &[bool],
) -> Result<Split, TetraError> {
    let [ni, nj, nk] = dims;
    let np = ni.checked_mul(nj).and_then(|v| v.checked_mul(nk));
    if np != Some(points.len()) {
        return Err(TetraError::GridSize {
            dims,
            points: points.len(),
        });
    }
    let mut surf = SurfaceCells::default();
    let mut counts = BTreeMap::new();
    let id = |i: usize, j: usize, k: usize| (i + ni * (j + nj * k)) as u32;
    let flat = dims.iter().filter(|&&d| d <= 1).count();
    if points.is_empty() {
        return Ok((Vec::new(), TetCell::Every5, surf, counts, 0));
    }
    if flat > 0 {
        // A 2D or 1D grid: quads (as triangles) or lines on the surface.
        let axes: Vec<usize> = (0..3).filter(|&a| dims[a] > 1).collect();
        let n_cells = axes.iter().map(|&a| dims[a] - 1).product::<usize>();
        let step = [1, ni, ni * nj];
        match axes.as_slice() {
            [a, b] => {
                for v in 0..dims[*b] - 1 {
                    for u in 0..dims[*a] - 1 {
                        let p0 = (u * step[*a] + v * step[*b]) as u32;
                        let p1 = p0 + step[*a] as u32;
                        let p3 = p0 + step[*b] as u32;
                        let p2 = p1 + step[*b] as u32;
                        surf.triangles.push([p0, p1, p2]);
                        surf.triangles.push([p0, p2, p3]);
                    }
                }
                counts.insert(VTK_QUAD, n_cells as u64);
            }
            [a] => {
                for u in 0..dims[*a] - 1 {
                    let p0 = (u * step[*a]) as u32;
                    surf.lines.push([p0, p0 + step[*a] as u32]);
                }
                counts.insert(VTK_LINE, n_cells as u64);
            }
            _ => {
                counts.insert(VTK_VERTEX, 1);
                return Ok((Vec::new(), TetCell::Every5, surf, counts, 1));
            }
        }
        return Ok((Vec::new(), TetCell::Every5, surf, counts, n_cells));
    }
    let (ci, cj, ck) = (ni - 1, nj - 1, nk - 1);
    let n_cells = ci * cj * ck;
    counts.insert(cell_type, n_cells as u64);
    let tables = [five_split(HEX_EVEN), five_split(HEX_ODD)];
    let corners = |i: usize, j: usize, k: usize| {
        [
            id(i, j, k),
            id(i + 1, j, k),
            id(i + 1, j + 1, k),
            id(i, j + 1, k),
            id(i, j, k + 1),
            id(i + 1, j, k + 1),
            id(i + 1, j + 1, k + 1),
            id(i, j + 1, k + 1),
        ]
    };
    let hex = |i: usize, j: usize, k: usize| {
        let c = corners(i, j, k);
        let parity = (i + j + k + origin[0] + origin[1] + origin[2]) & 1;
        tables[parity].map(|t| t.map(|l| c[l as usize]))
    };
    if blank.iter().any(|&b| b) {
        if blank.len() != points.len() {
            return Err(TetraError::ArrayLength {
                what: "point",
                name: "IBLANK".into(),
                has: blank.len(),
                need: points.len(),
            });
        }
        // Cells touching a blanked point are left out.
        let layers: Vec<(Vec<[u32; 4]>, Vec<u32>)> = (0..ck)
            .into_par_iter()
            .map(|k| {
                let (mut tets, mut cells) = (Vec::new(), Vec::new());
                for j in 0..cj {
                    for i in 0..ci {
                        if corners(i, j, k).iter().any(|&v| blank[v as usize]) {
                            continue;
                        }
                        tets.extend_from_slice(&hex(i, j, k));
                        cells.extend([(i + ci * (j + cj * k)) as u32; 5]);
                    }
                }
                (tets, cells)
            })
            .collect();
        let (tets, cells) =
            layers
                .into_iter()
                .fold((Vec::new(), Vec::new()), |(mut t, mut c), (lt, lc)| {
                    t.extend_from_slice(&lt);
                    c.extend_from_slice(&lc);
                    (t, c)
                });
        return Ok((tets, TetCell::Explicit(cells), surf, counts, n_cells));
    }
    let mut tets = vec![[0u32; 4]; n_cells * 5];
    tets.par_chunks_mut(ci * cj * 5)
        .enumerate()
        .for_each(|(k, layer)| {
            for (q, five) in layer.chunks_exact_mut(5).enumerate() {
                five.copy_from_slice(&hex(q % ci, q / ci, k));
            }
        });
    Ok((tets, TetCell::Every5, surf, counts, n_cells))
}

/// Number of nodes a fixed-size VTK cell type has, `Some(0)` for variable-size 2D/1D/0D types,
/// `None` when unsupported.
fn node_count(ty: u8) -> Option<usize> {
    Some(match ty {
        VTK_TETRA => 4,
        VTK_VOXEL | VTK_HEXAHEDRON => 8,
        VTK_WEDGE => 6,
        VTK_PYRAMID => 5,
        VTK_LINE => 2,
        VTK_TRIANGLE => 3,
        VTK_PIXEL | VTK_QUAD => 4,
        VTK_VERTEX => 1,
        VTK_POLY_VERTEX | VTK_POLY_LINE | VTK_TRIANGLE_STRIP | VTK_POLYGON => 0,
        _ => return None,
    })
}

fn unstructured(
    n_points: usize,
    types: &[u8],
    offsets: &[usize],
    conn: &[u32],
) -> Result<Split, TetraError> {
    let n = types.len();
    if offsets.len() != n {
        return Err(TetraError::Offsets(format!(
            "{} offsets for {n} cells",
            offsets.len()
        )));
    }
    if offsets.last().copied().unwrap_or(0) != conn.len() {
        return Err(TetraError::Offsets(format!(
            "offsets end at {}, connectivity has {}",
            offsets.last().copied().unwrap_or(0),
            conn.len()
        )));
    }
    let start = |c: usize| if c == 0 { 0 } else { offsets[c - 1] };
    let mut counts: BTreeMap<u8, u64> = BTreeMap::new();
    for c in 0..n {
        let (a, b) = (start(c), offsets[c]);
        if b < a {
            return Err(TetraError::Offsets(format!("offsets decrease at cell {c}")));
        }
        let ty = types[c];
        let has = b - a;
        match node_count(ty) {
            None => return Err(TetraError::UnsupportedType { cell: c, ty }),
            Some(0) => {
                let min = match ty {
                    VTK_POLY_VERTEX => 1,
                    VTK_POLY_LINE => 2,
                    _ => 3,
                };
                if has < min {
                    return Err(TetraError::NodeCount {
                        cell: c,
                        ty,
                        need: format!("at least {min}"),
                        has,
                    });
                }
            }
            Some(k) if k != has => {
                return Err(TetraError::NodeCount {
                    cell: c,
                    ty,
                    need: k.to_string(),
                    has,
                })
            }
            Some(_) => {}
        }
        if let Some(&node) = conn[a..b].iter().find(|&&v| v as usize >= n_points) {
            return Err(TetraError::NodeRange {
                cell: c,
                node,
                points: n_points,
            });
        }
        *counts.entry(ty).or_insert(0) += 1;
    }
    const CHUNK: usize = 1 << 14;
    let parts: Vec<(Vec<[u32; 4]>, Vec<u32>)> = (0..n.div_ceil(CHUNK))
        .into_par_iter()
        .map(|ch| {
            let mut tets = Vec::new();
            let mut cells = Vec::new();
            for c in ch * CHUNK..((ch + 1) * CHUNK).min(n) {
                split_cell(types[c], &conn[start(c)..offsets[c]], &mut tets);
                cells.resize(tets.len(), c as u32);
            }
            (tets, cells)
        })
        .collect();
    let total: usize = parts.iter().map(|p| p.0.len()).sum();
    let mut tets = Vec::with_capacity(total);
    let mut tet_cell = Vec::with_capacity(total);
    for (t, c) in parts {
        tets.extend_from_slice(&t);
        tet_cell.extend_from_slice(&c);
    }
    let mut surf = SurfaceCells::default();
    for c in 0..n {
        surf.add(types[c], &conn[start(c)..offsets[c]]);
    }
    Ok((tets, TetCell::Explicit(tet_cell), surf, counts, n))
}

/// Appends the tets of one 3D cell (nothing for other cells); tets with a repeated node are
/// dropped.
fn split_cell(ty: u8, ids: &[u32], out: &mut Vec<[u32; 4]>) {
    let mut push = |t: [u32; 4]| {
        if t[0] != t[1]
            && t[0] != t[2]
            && t[0] != t[3]
            && t[1] != t[2]
            && t[1] != t[3]
            && t[2] != t[3]
        {
            out.push(t);
        }
    };
    match ty {
        VTK_TETRA => push([ids[0], ids[1], ids[2], ids[3]]),
        VTK_HEXAHEDRON | VTK_VOXEL => {
            let h: [u32; 8] = if ty == VTK_VOXEL {
                [
                    ids[0], ids[1], ids[3], ids[2], ids[4], ids[5], ids[7], ids[6],
                ]
            } else {
                [
                    ids[0], ids[1], ids[2], ids[3], ids[4], ids[5], ids[6], ids[7],
                ]
            };
            // Five tets when every face's smallest node lies in the same inscribed tet.
            let face_min = |f: &[u8]| *f.iter().min_by_key(|&&l| h[l as usize]).unwrap_or(&f[0]);
            let even = HEX_FACES.iter().all(|f| HEX_EVEN.contains(&face_min(f)));
            let odd = HEX_FACES.iter().all(|f| HEX_ODD.contains(&face_min(f)));
            if even || odd {
                for t in five_split(if even { HEX_EVEN } else { HEX_ODD }) {
                    push(t.map(|l| h[l as usize]));
                }
            } else {
                cone(&h, &HEX_FACES, &HEX_REF, &mut push);
            }
        }
        VTK_WEDGE => cone(ids, &WEDGE_FACES, &WEDGE_REF, &mut push),
        VTK_PYRAMID => cone(ids, &PYRAMID_FACES, &PYRAMID_REF, &mut push),
        _ => {}
    }
}

/// Cone from the cell's smallest node over every face not containing it; quad faces split by
/// the diagonal through their smallest node.
fn cone(ids: &[u32], faces: &[&[u8]], r: &[[f64; 3]], push: &mut impl FnMut([u32; 4])) {
    let m = (0..ids.len()).min_by_key(|&l| ids[l]).unwrap_or(0) as u8;
    for f in faces {
        if f.contains(&m) {
            continue;
        }
        let mut emit = |a: u8, b: u8, c: u8| {
            let t = orient(r, [a, b, c, m]);
            push(t.map(|l| ids[l as usize]));
        };
        if f.len() == 3 {
            emit(f[0], f[1], f[2]);
        } else {
            let d = (0..4).min_by_key(|&q| ids[f[q] as usize]).unwrap_or(0);
            let g = |q: usize| f[(d + q) % 4];
            emit(g(0), g(1), g(2));
            emit(g(0), g(2), g(3));
        }
    }
}

/// 2D and 1D cells collected for the surface, in the soup's point ids.
#[derive(Default)]
struct SurfaceCells {
    triangles: Vec<[u32; 3]>,
    lines: Vec<[u32; 2]>,
}

impl SurfaceCells {
    fn add(&mut self, ty: u8, ids: &[u32]) {
        match ty {
            VTK_LINE | VTK_POLY_LINE => {
                self.lines.extend(ids.windows(2).map(|w| [w[0], w[1]]));
            }
            VTK_TRIANGLE | VTK_POLYGON | VTK_QUAD => {
                self.triangles
                    .extend((1..ids.len() - 1).map(|k| [ids[0], ids[k], ids[k + 1]]));
            }
            VTK_PIXEL => {
                self.triangles.push([ids[0], ids[1], ids[3]]);
                self.triangles.push([ids[0], ids[3], ids[2]]);
            }
            VTK_TRIANGLE_STRIP => {
                for k in 0..ids.len() - 2 {
                    let t = if k % 2 == 0 {
                        [ids[k], ids[k + 1], ids[k + 2]]
                    } else {
                        [ids[k + 1], ids[k], ids[k + 2]]
                    };
                    self.triangles.push(t);
                }
            }
            _ => {}
        }
    }

    /// The surface over the used points only; scalars from the first point array (magnitude).
    fn build(self, points: &[DVec3], arrays: &[DataArray]) -> Surface {
        if self.triangles.is_empty() && self.lines.is_empty() {
            return Surface::default();
        }
        let mut remap = vec![u32::MAX; points.len()];
        let mut used = Vec::new();
        let mut map = |v: u32| {
            let r = &mut remap[v as usize];
            if *r == u32::MAX {
                *r = used.len() as u32;
                used.push(v as usize);
            }
            *r
        };
        let triangles = self.triangles.iter().map(|t| t.map(&mut map)).collect();
        let lines = self.lines.iter().map(|l| l.map(&mut map)).collect();
        Surface {
            points: used.iter().map(|&v| points[v]).collect(),
            triangles,
            lines,
            scalars: arrays
                .first()
                .map(|a| used.iter().map(|&v| a.magnitude(v)).collect()),
            colors: None,
        }
    }
}
