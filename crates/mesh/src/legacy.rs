//! VTK legacy `.vtk` reader, file versions 1.0 to 5.1, ASCII and BINARY (big-endian):
//! UNSTRUCTURED_GRID, POLYDATA, STRUCTURED_GRID, STRUCTURED_POINTS and RECTILINEAR_GRID with
//! POINT_DATA / CELL_DATA attributes (SCALARS with LOOKUP_TABLE, COLOR_SCALARS, VECTORS,
//! NORMALS, TEXTURE_COORDINATES, TENSORS, GLOBAL_IDS, FIELD arrays). Version 5 cell arrays
//! (OFFSETS / CONNECTIVITY) and METADATA blocks are understood.
//!
//! Every count is checked against the bytes left in the file before anything is allocated; every
//! malformed input is a [`MeshError`] naming the line (ASCII) or byte offset (binary).

mod lexer;

use std::path::Path;

use geom::DVec3;

use crate::tetra::{
    CellSoup, Topology, VTK_HEXAHEDRON, VTK_LINE, VTK_POLYGON, VTK_POLY_LINE, VTK_POLY_VERTEX,
    VTK_QUAD, VTK_TRIANGLE, VTK_TRIANGLE_STRIP, VTK_VERTEX, VTK_VOXEL,
};
use crate::{DataArray, MeshError};
use lexer::{decode_name, DataType, Lexer};

/// Reads a legacy `.vtk` file into a cell soup.
pub fn read_legacy(path: impl AsRef<Path>) -> Result<CellSoup, MeshError> {
    let path = path.as_ref();
    let data = std::fs::read(path)
        .map_err(|e| MeshError::new(path, crate::Location::None, format!("cannot read: {e}")))?;
    parse_legacy(&data, path)
}

/// Whether `data` starts like a legacy VTK file.
pub fn is_legacy(data: &[u8]) -> bool {
    data.starts_with(b"# vtk DataFile")
}

/// Most points a STRUCTURED_POINTS or RECTILINEAR_GRID may imply without point data of that
/// length in the file.
const IMPLICIT_POINTS: usize = 1 << 16;

#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Kind {
    Unstructured,
    Poly,
    StructuredGrid,
    StructuredPoints,
    Rectilinear,
}

/// Cells as offsets (end of each cell) into a connectivity list.
#[derive(Default)]
struct CellList {
    offsets: Vec<usize>,
    conn: Vec<u32>,
}

#[derive(Default)]
struct State {
    points: Option<Vec<DVec3>>,
    cells: Option<(usize, CellList)>,
    types: Option<(usize, Vec<u8>)>,
    poly: [Option<(usize, CellList)>; 4],
    dims: Option<(usize, [usize; 3])>,
    origin: [f64; 3],
    spacing: [f64; 3],
    coords: [Option<Vec<f64>>; 3],
    point_arrays: Vec<DataArray>,
    cell_arrays: Vec<DataArray>,
    /// (association is point, expected tuples, keyword offset)
    section: Option<(bool, usize, usize)>,
}

/// Parses a legacy `.vtk` file's bytes (`path` only names the file in errors).
pub fn parse_legacy(data: &[u8], path: &Path) -> Result<CellSoup, MeshError> {
    let mut lx = Lexer::new(data, path);
    let header = lx.rest_of_line();
    let header = std::str::from_utf8(header).unwrap_or("");
    let version = header
        .strip_prefix("# vtk DataFile Version")
        .ok_or_else(|| lx.error(0, "not a VTK legacy file (no \"# vtk DataFile Version\")"))?;
    let major = version
        .trim()
        .split('.')
        .next()
        .and_then(|v| v.parse::<u32>().ok())
        .ok_or_else(|| lx.error(0, format!("bad version {:?}", version.trim())))?;
    if major > 5 {
        return Err(lx.error(0, format!("unsupported file version {}", version.trim())));
    }
    lx.rest_of_line(); // title
    let (at, fmt) = lx.word("ASCII or BINARY")?;
    if fmt.eq_ignore_ascii_case("binary") {
        lx.binary = true;
    } else if !fmt.eq_ignore_ascii_case("ascii") {
        return Err(lx.error(at, format!("expected ASCII or BINARY, found {fmt:?}")));
    }
    let (at, kw) = lx.word("DATASET")?;
    if !kw.eq_ignore_ascii_case("dataset") {
        return Err(lx.error(at, format!("expected DATASET, found {kw:?}")));
    }
    let (at, ds) = lx.word("a dataset type")?;
    let kind = match ds.to_ascii_uppercase().as_str() {
        "UNSTRUCTURED_GRID" => Kind::Unstructured,
        "POLYDATA" => Kind::Poly,
        "STRUCTURED_GRID" => Kind::StructuredGrid,
        "STRUCTURED_POINTS" => Kind::StructuredPoints,
        "RECTILINEAR_GRID" => Kind::Rectilinear,
        _ => return Err(lx.error(at, format!("unsupported dataset type {ds:?}"))),
    };
    let mut st = State {
        spacing: [1.0; 3],
        ..State::default()
    };
    while let Some((at, tok)) = lx.token() {
        let kw = std::str::from_utf8(tok)
            .map_err(|_| lx.error(at, "expected a keyword, found non-text bytes"))?
            .to_ascii_uppercase();
        keyword(&mut lx, &mut st, major, at, &kw)?;
    }
    build(&lx, st, kind)
}

fn keyword(
    lx: &mut Lexer<'_>,
    st: &mut State,
    major: u32,
    at: usize,
    kw: &str,
) -> Result<(), MeshError> {
    match kw {
        "POINTS" => {
            let n = lx.count("the point count")?;
            let t = lx.data_type()?;
            let v = lx.values(n.saturating_mul(3), t, "POINTS")?;
            st.points = Some(
                v.chunks_exact(3)
                    .map(|c| DVec3::new(c[0], c[1], c[2]))
                    .collect(),
            );
        }
        "CELLS" => st.cells = Some((at, cell_list(lx, major, "CELLS")?)),
        "VERTICES" | "LINES" | "POLYGONS" | "TRIANGLE_STRIPS" => {
            let slot = ["VERTICES", "LINES", "POLYGONS", "TRIANGLE_STRIPS"]
                .iter()
                .position(|k| *k == kw)
                .unwrap_or(0);
            st.poly[slot] = Some((at, cell_list(lx, major, kw)?));
        }
        "CELL_TYPES" => {
            let n = lx.count("the cell count")?;
            let v = lx.values(n, DataType::I32, "CELL_TYPES")?;
            let mut types = Vec::with_capacity(n);
            for x in v {
                if !(0.0..=255.0).contains(&x) || x.fract() != 0.0 {
                    return Err(lx.error(at, format!("CELL_TYPES: bad cell type {x}")));
                }
                types.push(x as u8);
            }
            st.types = Some((at, types));
        }
        "DIMENSIONS" => {
            let d = [
                lx.count("the x dimension")?,
                lx.count("the y dimension")?,
                lx.count("the z dimension")?,
            ];
            st.dims = Some((at, d));
        }
        "ORIGIN" => st.origin = triple(lx, "ORIGIN")?,
        "SPACING" | "ASPECT_RATIO" => st.spacing = triple(lx, kw)?,
        "X_COORDINATES" | "Y_COORDINATES" | "Z_COORDINATES" => {
            let axis = (kw.as_bytes()[0] - b'X') as usize;
            let n = lx.count("the coordinate count")?;
            let t = lx.data_type()?;
            st.coords[axis] = Some(lx.values(n, t, kw)?);
        }
        "POINT_DATA" | "CELL_DATA" => {
            let n = lx.count("the tuple count")?;
            st.section = Some((kw == "POINT_DATA", n, at));
        }
        "METADATA" => skip_metadata(lx),
        "FIELD" => {
            let arrays = field(lx)?;
            // A FIELD before POINT_DATA/CELL_DATA is the data set's field data: not mesh arrays.
            if let Some((is_point, n, _)) = st.section {
                for a in arrays {
                    if a.len() != n {
                        return Err(lx.error(
                            at,
                            format!(
                                "FIELD array {:?} has {} tuples, expected {n}",
                                a.name,
                                a.len()
                            ),
                        ));
                    }
                    push_array(st, is_point, a);
                }
            }
        }
        "LOOKUP_TABLE" => {
            let _ = lx.word("the table name")?;
            let n = lx.count("the table size")?;
            lx.colors(n.saturating_mul(4), "LOOKUP_TABLE")?;
        }
        _ => {
            let (is_point, n, _) = st
                .section
                .ok_or_else(|| lx.error(at, format!("unexpected keyword {kw:?}")))?;
            let a = attribute(lx, at, kw, n)?;
            push_array(st, is_point, a);
        }
    }
    Ok(())
}

fn push_array(st: &mut State, is_point: bool, a: DataArray) {
    if is_point {
        st.point_arrays.push(a);
    } else {
        st.cell_arrays.push(a);
    }
}

fn triple(lx: &mut Lexer<'_>, what: &str) -> Result<[f64; 3], MeshError> {
    Ok([lx.number(what)?, lx.number(what)?, lx.number(what)?])
}

/// Skips a version-5 METADATA block: lines up to the first empty one.
fn skip_metadata(lx: &mut Lexer<'_>) {
    lx.rest_of_line();
    loop {
        let before = lx.pos;
        let line = lx.rest_of_line();
        if line.iter().all(|c| c.is_ascii_whitespace()) || lx.pos == before {
            break;
        }
    }
}

/// A dataset attribute (SCALARS, VECTORS, …) of `n` tuples.
fn attribute(lx: &mut Lexer<'_>, at: usize, kw: &str, n: usize) -> Result<DataArray, MeshError> {
    let name = decode_name(lx.word("the array name")?.1);
    let (comps, values) = match kw {
        "SCALARS" => {
            let t = lx.data_type()?;
            let comps = match lx.same_line() {
                Some(c) => std::str::from_utf8(c)
                    .ok()
                    .and_then(|c| c.parse::<usize>().ok())
                    .filter(|c| (1..=4).contains(c))
                    .ok_or_else(|| lx.error(at, "SCALARS: bad component count"))?,
                None => 1,
            };
            if lx
                .peek()
                .is_some_and(|p| p.eq_ignore_ascii_case(b"LOOKUP_TABLE"))
            {
                lx.token();
                lx.word("the lookup table name")?;
            }
            (comps, lx.values(n.saturating_mul(comps), t, kw)?)
        }
        "COLOR_SCALARS" => {
            let comps = lx.count("the component count")?.max(1);
            (comps, lx.colors(n.saturating_mul(comps), kw)?)
        }
        "VECTORS" | "NORMALS" => {
            let t = lx.data_type()?;
            (3, lx.values(n.saturating_mul(3), t, kw)?)
        }
        "TENSORS" | "TENSORS6" => {
            let t = lx.data_type()?;
            let c = if kw == "TENSORS" { 9 } else { 6 };
            (c, lx.values(n.saturating_mul(c), t, kw)?)
        }
        "TEXTURE_COORDINATES" => {
            let c = lx.count("the dimension")?.clamp(1, 3);
            let t = lx.data_type()?;
            (c, lx.values(n.saturating_mul(c), t, kw)?)
        }
        "GLOBAL_IDS" | "PEDIGREE_IDS" => {
            let t = lx.data_type()?;
            (1, lx.values(n, t, kw)?)
        }
        _ => return Err(lx.error(at, format!("unknown keyword {kw:?}"))),
    };
    Ok(DataArray::new(name, comps, values))
}

/// A FIELD block's arrays.
fn field(lx: &mut Lexer<'_>) -> Result<Vec<DataArray>, MeshError> {
    let _ = lx.word("the field name")?;
    let count = lx.count("the number of arrays")?;
    let mut out = Vec::new();
    for _ in 0..count {
        let (a_at, name) = lx.word("a field array name")?;
        if name == "NULL_ARRAY" {
            continue;
        }
        let name = decode_name(name);
        let comps = lx.count("the component count")?;
        let tuples = lx.count("the tuple count")?;
        let t = lx.data_type()?;
        if comps == 0 {
            return Err(lx.error(a_at, format!("FIELD array {name:?} has 0 components")));
        }
        let values = lx.values(comps.saturating_mul(tuples), t, "FIELD array")?;
        out.push(DataArray::new(name, comps, values));
        if lx
            .peek()
            .is_some_and(|p| p.eq_ignore_ascii_case(b"METADATA"))
        {
            lx.token();
            skip_metadata(lx);
        }
    }
    Ok(out)
}

fn to_id(lx: &Lexer<'_>, at: usize, what: &str, v: f64) -> Result<u32, MeshError> {
    if v >= 0.0 && v <= u32::MAX as f64 && v.fract() == 0.0 {
        Ok(v as u32)
    } else {
        Err(lx.error(at, format!("{what}: bad point index {v}")))
    }
}

/// A cell array: `n size` then `n` runs of (count, ids) before version 5; `offsets conn` then
/// OFFSETS and CONNECTIVITY arrays from version 5 on.
fn cell_list(lx: &mut Lexer<'_>, major: u32, what: &str) -> Result<CellList, MeshError> {
    let at = lx.pos;
    let n = lx.count("the cell count")?;
    let size = lx.count("the cell list size")?;
    let mut cl = CellList::default();
    if major >= 5 {
        let mut arrays = [Vec::new(), Vec::new()];
        for (k, (key, len)) in [("OFFSETS", n), ("CONNECTIVITY", size)]
            .into_iter()
            .enumerate()
        {
            let (kat, kw) = lx.word(key)?;
            if !kw.eq_ignore_ascii_case(key) {
                return Err(lx.error(kat, format!("{what}: expected {key}, found {kw:?}")));
            }
            let t = lx.data_type()?;
            arrays[k] = lx.values(len, t, key)?;
        }
        let [offs, conn] = arrays;
        if offs.first().is_some_and(|&o| o != 0.0) {
            return Err(lx.error(at, format!("{what}: offsets must start at 0")));
        }
        let mut prev = 0usize;
        for &o in offs.iter().skip(1) {
            let o = to_id(lx, at, what, o)? as usize;
            if o < prev || o > size {
                return Err(lx.error(at, format!("{what}: bad offset {o}")));
            }
            cl.offsets.push(o);
            prev = o;
        }
        if prev != size {
            return Err(lx.error(
                at,
                format!("{what}: offsets end at {prev}, connectivity has {size}"),
            ));
        }
        cl.conn = conn
            .into_iter()
            .map(|v| to_id(lx, at, what, v))
            .collect::<Result<_, _>>()?;
    } else {
        let v = lx.values(size, DataType::I32, what)?;
        let mut p = 0usize;
        cl.conn.reserve(size.saturating_sub(n));
        for c in 0..n {
            let k = v.get(p).copied().ok_or_else(|| {
                lx.error(at, format!("{what}: the list ends before cell {c} of {n}"))
            })?;
            let k = to_id(lx, at, what, k)? as usize;
            let ids = v.get(p + 1..p + 1 + k).ok_or_else(|| {
                lx.error(
                    at,
                    format!("{what}: cell {c} runs past the list's {size} entries"),
                )
            })?;
            for &id in ids {
                cl.conn.push(to_id(lx, at, what, id)?);
            }
            cl.offsets.push(cl.conn.len());
            p += 1 + k;
        }
        if p != size {
            return Err(lx.error(at, format!("{what}: {n} cells use {p} of {size} entries")));
        }
    }
    Ok(cl)
}

fn build(lx: &Lexer<'_>, st: State, kind: Kind) -> Result<CellSoup, MeshError> {
    let end = usize::MAX;
    let (points, topology) = match kind {
        Kind::Unstructured | Kind::Poly => {
            let points = st.points.ok_or_else(|| lx.error(end, "no POINTS"))?;
            let (types, cl) = if kind == Kind::Unstructured {
                match (st.cells, st.types) {
                    (Some((_, cl)), Some((tat, types))) => {
                        if types.len() != cl.offsets.len() {
                            return Err(lx.error(
                                tat,
                                format!(
                                    "{} CELL_TYPES for {} CELLS",
                                    types.len(),
                                    cl.offsets.len()
                                ),
                            ));
                        }
                        (types, cl)
                    }
                    (None, None) => (Vec::new(), CellList::default()),
                    (Some((at, _)), None) => return Err(lx.error(at, "CELLS without CELL_TYPES")),
                    (None, Some((at, _))) => return Err(lx.error(at, "CELL_TYPES without CELLS")),
                }
            } else {
                poly_cells(st.poly)
            };
            (
                points,
                Topology::Unstructured {
                    types,
                    offsets: cl.offsets,
                    connectivity: cl.conn,
                },
            )
        }
        Kind::StructuredGrid | Kind::StructuredPoints | Kind::Rectilinear => {
            let (dat, dims) = st.dims.ok_or_else(|| lx.error(end, "no DIMENSIONS"))?;
            let n = dims[0]
                .checked_mul(dims[1])
                .and_then(|v| v.checked_mul(dims[2]))
                .ok_or_else(|| lx.error(dat, "DIMENSIONS overflow"))?;
            // Implicit points are only generated in numbers the file backs with point data.
            if kind != Kind::StructuredGrid
                && n > IMPLICIT_POINTS
                && !st.point_arrays.iter().any(|a| a.len() == n)
            {
                return Err(lx.error(
                    dat,
                    format!(
                        "DIMENSIONS {dims:?} give {n} points but no point array of that length"
                    ),
                ));
            }
            let points = match kind {
                Kind::StructuredGrid => st.points.ok_or_else(|| lx.error(end, "no POINTS"))?,
                Kind::StructuredPoints => {
                    grid(dims, |a, i| st.origin[a] + st.spacing[a] * i as f64)
                }
                _ => {
                    let c = &st.coords;
                    for (a, v) in c.iter().enumerate() {
                        let len = v.as_ref().map_or(0, |v| v.len());
                        if len != dims[a] {
                            return Err(lx.error(
                                dat,
                                format!(
                                    "{} coordinates on axis {a}, DIMENSIONS says {}",
                                    len, dims[a]
                                ),
                            ));
                        }
                    }
                    grid(dims, |a, i| c[a].as_ref().map_or(0.0, |v| v[i]))
                }
            };
            if points.len() != n {
                return Err(lx.error(
                    dat,
                    format!("DIMENSIONS {dims:?} but {} points", points.len()),
                ));
            }
            let cell_type = if kind == Kind::StructuredGrid {
                VTK_HEXAHEDRON
            } else {
                VTK_VOXEL
            };
            (
                points,
                Topology::Structured {
                    dims,
                    origin: [0; 3],
                    cell_type,
                    blank: Vec::new(),
                },
            )
        }
    };
    let n_cells = match &topology {
        Topology::Structured { dims, .. } => {
            if dims.contains(&0) {
                0
            } else {
                dims.iter().map(|&d| (d - 1).max(1)).product()
            }
        }
        Topology::Unstructured { types, .. } => types.len(),
    };
    for (arrays, n, what) in [
        (&st.point_arrays, points.len(), "point"),
        (&st.cell_arrays, n_cells, "cell"),
    ] {
        if let Some(a) = arrays
            .iter()
            .find(|a| a.len() != n || a.values.len() % a.components != 0)
        {
            return Err(lx.error(
                st.section.map_or(end, |s| s.2),
                format!(
                    "{what} array {:?} has {} tuples, the data set has {n} {what}s",
                    a.name,
                    a.len()
                ),
            ));
        }
    }
    Ok(CellSoup {
        points,
        topology,
        point_arrays: st.point_arrays,
        cell_arrays: st.cell_arrays,
    })
}

/// Points of a grid whose coordinate on axis `a` at index `i` is `coord(a, i)`, i fastest.
fn grid(dims: [usize; 3], coord: impl Fn(usize, usize) -> f64) -> Vec<DVec3> {
    let mut p = Vec::with_capacity(dims.iter().product());
    for k in 0..dims[2] {
        for j in 0..dims[1] {
            for i in 0..dims[0] {
                p.push(DVec3::new(coord(0, i), coord(1, j), coord(2, k)));
            }
        }
    }
    p
}

/// POLYDATA's four cell lists, in VTK's order, typed by their sizes as vtkPolyData does.
fn poly_cells(lists: [Option<(usize, CellList)>; 4]) -> (Vec<u8>, CellList) {
    let mut types = Vec::new();
    let mut out = CellList::default();
    for (slot, l) in lists.into_iter().enumerate() {
        let Some((_, l)) = l else { continue };
        let mut start = 0;
        for &end in &l.offsets {
            let k = end - start;
            types.push(match (slot, k) {
                (0, 1) => VTK_VERTEX,
                (0, _) => VTK_POLY_VERTEX,
                (1, 2) => VTK_LINE,
                (1, _) => VTK_POLY_LINE,
                (2, 3) => VTK_TRIANGLE,
                (2, 4) => VTK_QUAD,
                (2, _) => VTK_POLYGON,
                _ => VTK_TRIANGLE_STRIP,
            });
            out.conn.extend_from_slice(&l.conn[start..end]);
            out.offsets.push(out.conn.len());
            start = end;
        }
    }
    (types, out)
}
