//! Readers of VTK XML `.vtu` (unstructured grid), `.vtp` (poly data) and `.pvtu` (pieces).

use std::path::{Path, PathBuf};

use geom::DVec3;

use super::cells::Cells;
use super::decode::{Compressor, Ctx};
use super::doc::{Doc, Element};
use crate::tetra as vt;
use crate::{DataArray, Location, MeshError, Surface, TetMesh};

pub(crate) fn load(path: &Path) -> Result<Vec<u8>, MeshError> {
    std::fs::read(path).map_err(|e| MeshError::new(path, Location::None, e.to_string()))
}

/// Reads the `<VTKFile>` attributes and finds the data set element of type `kind`.
fn open<'a>(
    path: &'a Path,
    data: &'a [u8],
    doc: &'a Doc,
    kind: &str,
) -> Result<(Ctx<'a>, usize), MeshError> {
    let root = &doc.elems[doc.root];
    let err = |m: String| MeshError::new(path, Location::Element(root.describe()), m);
    match root.attr("type") {
        Some(t) if t == kind => {}
        t => return Err(err(format!("type is {t:?}, expected {kind:?}"))),
    }
    let big_endian = match root.attr("byte_order").unwrap_or("LittleEndian") {
        "LittleEndian" => false,
        "BigEndian" => true,
        o => return Err(err(format!("unknown byte_order {o:?}"))),
    };
    let header64 = match root.attr("header_type").unwrap_or("UInt32") {
        "UInt32" => false,
        "UInt64" => true,
        h => return Err(err(format!("unsupported header_type {h:?}"))),
    };
    let compressor = match root.attr("compressor").unwrap_or("") {
        "" => Compressor::None,
        "vtkZLibDataCompressor" => Compressor::Zlib,
        "vtkLZ4DataCompressor" => Compressor::Lz4,
        "vtkLZMADataCompressor" => Compressor::Lzma,
        c => return Err(err(format!("unknown compressor {c:?}"))),
    };
    let set = doc
        .child(doc.root, kind)
        .ok_or_else(|| err(format!("no <{kind}> element")))?;
    Ok((
        Ctx {
            path,
            data,
            doc,
            big_endian,
            header64,
            compressor,
        },
        set,
    ))
}

fn count(ctx: &Ctx<'_>, el: &Element, key: &str) -> Result<usize, MeshError> {
    match el.attr(key) {
        None => Ok(0),
        Some(v) => v
            .trim()
            .parse()
            .map_err(|_| ctx.err(el, format!("bad {key} {v:?}"))),
    }
}

/// The value count of `n` tuples of `comps` components.
fn tuples(ctx: &Ctx<'_>, el: &Element, n: usize, comps: usize) -> Result<usize, MeshError> {
    n.checked_mul(comps)
        .ok_or_else(|| ctx.err(el, format!("{n} tuples of {comps} components overflow")))
}

/// The `<DataArray>` children of `id`.
fn arrays<'d>(doc: &'d Doc, id: usize) -> impl Iterator<Item = &'d Element> + 'd {
    doc.children(id, "DataArray").map(|c| &doc.elems[c])
}

fn points(ctx: &Ctx<'_>, piece: usize, n: usize) -> Result<Vec<DVec3>, MeshError> {
    let doc = ctx.doc;
    let Some(p) = doc.child(piece, "Points") else {
        return if n == 0 {
            Ok(Vec::new())
        } else {
            Err(ctx.err(&doc.elems[piece], "no <Points>"))
        };
    };
    let el = arrays(doc, p)
        .next()
        .ok_or_else(|| ctx.err(&doc.elems[p], "no <DataArray> in <Points>"))?;
    if ctx.components(el)? != 3 {
        return Err(ctx.err(el, "points need NumberOfComponents=\"3\""));
    }
    let v = ctx.read_f64(el, Some(tuples(ctx, el, n, 3)?))?;
    Ok(v.chunks_exact(3)
        .map(|c| DVec3::new(c[0], c[1], c[2]))
        .collect())
}

/// Named arrays of `<PointData>` / `<CellData>` with `n` tuples each; `vtkGhostType` is
/// returned apart. Arrays of types we cannot hold (strings, bits) are left out.
fn data_arrays(
    ctx: &Ctx<'_>,
    piece: usize,
    tag: &str,
    n: usize,
) -> Result<(Vec<DataArray>, Option<Vec<i64>>), MeshError> {
    let doc = ctx.doc;
    let mut out = Vec::new();
    let mut ghost = None;
    let Some(d) = doc.child(piece, tag) else {
        return Ok((out, ghost));
    };
    for (i, el) in arrays(doc, d).enumerate() {
        if matches!(el.attr("type"), Some("String" | "Bit")) {
            continue;
        }
        let name = el
            .attr("Name")
            .map_or_else(|| format!("Array{i}"), str::to_string);
        let comps = ctx.components(el)?;
        if name == "vtkGhostType" {
            ghost = Some(ctx.read_i64(el, Some(n))?);
            continue;
        }
        let values = ctx.read_f64(el, Some(tuples(ctx, el, n, comps)?))?;
        out.push(DataArray::new(name, comps, values));
    }
    Ok((out, ghost))
}

/// A validated cell list (`connectivity`, `offsets`) under element `id` (`<Cells>`, `<Polys>`…).
struct CellList {
    conn: Vec<u32>,
    /// Cell `i` is `conn[ends[i-1]..ends[i]]`.
    ends: Vec<usize>,
}

impl CellList {
    fn cell(&self, i: usize) -> &[u32] {
        let s = if i == 0 { 0 } else { self.ends[i - 1] };
        &self.conn[s..self.ends[i]]
    }
}

fn cell_list(ctx: &Ctx<'_>, id: usize, n: usize, npoints: usize) -> Result<CellList, MeshError> {
    let doc = ctx.doc;
    let el = &doc.elems[id];
    let find = |name: &str| {
        arrays(doc, id)
            .find(|a| a.attr("Name") == Some(name))
            .ok_or_else(|| ctx.err(el, format!("no <DataArray Name=\"{name}\">")))
    };
    let (c_el, o_el) = (find("connectivity")?, find("offsets")?);
    let conn = ctx.read_i64(c_el, None)?;
    let mut offs = ctx.read_i64(o_el, None)?;
    if offs.len() == n + 1 && offs.first() == Some(&0) {
        offs.remove(0);
    }
    if offs.len() != n {
        return Err(ctx.err(o_el, format!("has {} values for {n} cells", offs.len())));
    }
    let mut prev = 0i64;
    for (i, &o) in offs.iter().enumerate() {
        if o < prev || o as u64 > conn.len() as u64 {
            return Err(ctx.err(
                o_el,
                format!("offset {o} of cell {i} is out of order or past the connectivity"),
            ));
        }
        prev = o;
    }
    if prev as usize != conn.len() {
        return Err(ctx.err(
            o_el,
            format!(
                "last offset {prev} differs from the connectivity length {}",
                conn.len()
            ),
        ));
    }
    let mut out = Vec::with_capacity(conn.len());
    for (k, &p) in conn.iter().enumerate() {
        if p < 0 || p as u64 >= npoints as u64 {
            return Err(ctx.err(c_el, format!("entry {k}: point {p} outside 0..{npoints}")));
        }
        out.push(p as u32);
    }
    Ok(CellList {
        conn: out,
        ends: offs.into_iter().map(|o| o as usize).collect(),
    })
}

/// How a VTK cell type is read: `Some((linear type, corners))` keeps its first `corners` nodes
/// (quadratic and higher cells become their linear cell), `Some((type, 0))` keeps every node,
/// `None` skips an empty cell; other types are an error.
fn linear(ty: i64) -> Result<Option<(u8, usize)>, String> {
    Ok(match ty {
        0 => None,
        1..=14 => Some((ty as u8, 0)),
        21 | 35 => Some((vt::VTK_LINE, 2)),
        22 | 34 => Some((vt::VTK_TRIANGLE, 3)),
        23 | 28 | 30 => Some((vt::VTK_QUAD, 4)),
        24 => Some((vt::VTK_TETRA, 4)),
        25 | 29 | 33 => Some((vt::VTK_HEXAHEDRON, 8)),
        26 | 31 | 32 => Some((vt::VTK_WEDGE, 6)),
        27 | 37 => Some((vt::VTK_PYRAMID, 5)),
        42 => return Err("polyhedron cells (type 42) are not supported".into()),
        t => return Err(format!("cell type {t} is not supported")),
    })
}

fn read_ugrid_piece(ctx: &Ctx<'_>, piece: usize) -> Result<Cells, MeshError> {
    let doc = ctx.doc;
    let pel = &doc.elems[piece];
    let np = count(ctx, pel, "NumberOfPoints")?;
    let nc = count(ctx, pel, "NumberOfCells")?;
    let points = points(ctx, piece, np)?;
    let (point_arrays, _) = data_arrays(ctx, piece, "PointData", np)?;
    let (cell_arrays, ghost) = data_arrays(ctx, piece, "CellData", nc)?;
    let mut cells = Cells {
        points,
        point_arrays,
        ..Cells::default()
    };
    if nc == 0 {
        cells.cell_arrays = cell_arrays;
        return Ok(cells);
    }
    let cid = doc
        .child(piece, "Cells")
        .ok_or_else(|| ctx.err(pel, "no <Cells>"))?;
    let list = cell_list(ctx, cid, nc, np)?;
    let t_el = arrays(doc, cid)
        .find(|a| a.attr("Name") == Some("types"))
        .ok_or_else(|| ctx.err(&doc.elems[cid], "no <DataArray Name=\"types\">"))?;
    let types = ctx.read_i64(t_el, Some(nc))?;
    let mut kept = Vec::with_capacity(nc);
    for (i, &t) in types.iter().enumerate() {
        if ghost.as_ref().is_some_and(|g| g[i] & 1 != 0) {
            continue;
        }
        let Some((ty, corners)) = linear(t).map_err(|m| ctx.err(t_el, format!("cell {i}: {m}")))?
        else {
            continue;
        };
        let nodes = list.cell(i);
        if nodes.len() < corners {
            return Err(ctx.err(
                t_el,
                format!("cell {i} of type {t} has only {} points", nodes.len()),
            ));
        }
        match (ty, nodes) {
            (vt::VTK_VOXEL, &[a, b, c, d, e, f, g, h]) => {
                cells.push(vt::VTK_HEXAHEDRON, &[a, b, d, c, e, f, h, g])
            }
            (_, _) if corners > 0 => cells.push(ty, &nodes[..corners]),
            _ => cells.push(ty, nodes),
        }
        kept.push(i);
    }
    cells.cell_arrays = cell_arrays
        .into_iter()
        .map(|a| {
            let c = a.components;
            let values = kept
                .iter()
                .flat_map(|&i| a.values[i * c..(i + 1) * c].iter().copied())
                .collect();
            DataArray::new(a.name, c, values)
        })
        .collect();
    Ok(cells)
}

/// Reads a `.vtu` file's cells (every piece, ghost cells skipped) in VTK node order, quadratic
/// cells as their linear corners and voxels as hexahedra.
pub fn read_vtu_cells(path: impl AsRef<Path>) -> Result<Cells, MeshError> {
    let path = path.as_ref();
    let data = load(path)?;
    let doc = Doc::parse(&data, path)?;
    let (ctx, set) = open(path, &data, &doc, "UnstructuredGrid")?;
    let mut all = Cells::default();
    for piece in doc.children(set, "Piece") {
        let cells = read_ugrid_piece(&ctx, piece)?;
        all.append(cells)
            .map_err(|m| ctx.err(&doc.elems[piece], m))?;
    }
    Ok(all)
}

/// Reads a `.vtu` file and tetrahedralizes its cells.
pub fn read_vtu(path: impl AsRef<Path>) -> Result<TetMesh, MeshError> {
    let path = path.as_ref();
    super::cells::tetrahedralize(path, read_vtu_cells(path)?)
}

/// The piece files of a `.pvtu`, resolved against its folder.
pub fn pvtu_pieces(path: impl AsRef<Path>) -> Result<Vec<PathBuf>, MeshError> {
    let path = path.as_ref();
    let data = load(path)?;
    let doc = Doc::parse(&data, path)?;
    let (ctx, set) = open(path, &data, &doc, "PUnstructuredGrid")?;
    let dir = path.parent().unwrap_or(Path::new(""));
    doc.children(set, "Piece")
        .map(|p| {
            let el = &doc.elems[p];
            el.attr("Source")
                .map(|s| dir.join(s))
                .ok_or_else(|| ctx.err(el, "no Source attribute"))
        })
        .collect()
}

/// Reads rank `rank`'s share of a `.pvtu`'s pieces (a contiguous block of about
/// pieces / `size` of them) as cells.
pub fn read_pvtu_share_cells(
    path: impl AsRef<Path>,
    rank: usize,
    size: usize,
) -> Result<Cells, MeshError> {
    let path = path.as_ref();
    if rank >= size {
        return Err(MeshError::new(
            path,
            Location::None,
            format!("rank {rank} is not below the rank count {size}"),
        ));
    }
    let pieces = pvtu_pieces(path)?;
    let n = pieces.len();
    let mut all = Cells::default();
    for piece in &pieces[rank * n / size..(rank + 1) * n / size] {
        let cells = read_vtu_cells(piece)?;
        all.append(cells)
            .map_err(|m| MeshError::new(piece, Location::None, m))?;
    }
    Ok(all)
}

/// Reads every piece of a `.pvtu` and tetrahedralizes the cells.
pub fn read_pvtu(path: impl AsRef<Path>) -> Result<TetMesh, MeshError> {
    read_pvtu_share(path, 0, 1)
}

/// Reads rank `rank` of `size`'s share of a `.pvtu`'s pieces and tetrahedralizes them.
pub fn read_pvtu_share(
    path: impl AsRef<Path>,
    rank: usize,
    size: usize,
) -> Result<TetMesh, MeshError> {
    let path = path.as_ref();
    super::cells::tetrahedralize(path, read_pvtu_share_cells(path, rank, size)?)
}

/// Reads a `.vtp` file as a surface: polygons fan-triangulated, strips split into triangles,
/// polylines into segments; vertices are ignored. The active point scalars (or the first
/// one-component point array) become the surface's scalars; a 3- or 4-component UInt8 point
/// array (the active one if it is such) becomes its colours.
pub fn read_vtp(path: impl AsRef<Path>) -> Result<Surface, MeshError> {
    let path = path.as_ref();
    let data = load(path)?;
    let doc = Doc::parse(&data, path)?;
    let (ctx, set) = open(path, &data, &doc, "PolyData")?;
    let mut s = Surface::default();
    for (i, piece) in doc.children(set, "Piece").enumerate() {
        read_poly_piece(&ctx, piece, i == 0, &mut s)?;
    }
    Ok(s)
}

fn read_poly_piece(
    ctx: &Ctx<'_>,
    piece: usize,
    first: bool,
    s: &mut Surface,
) -> Result<(), MeshError> {
    let doc = ctx.doc;
    let pel = &doc.elems[piece];
    let np = count(ctx, pel, "NumberOfPoints")?;
    let base = u32::try_from(s.points.len()).map_err(|_| ctx.err(pel, "too many points"))?;
    let pts = points(ctx, piece, np)?;
    // Scalars or colours for this piece.
    let (scalars, colors) = surface_values(ctx, piece, np)?;
    merge_opt(&mut s.scalars, scalars, first);
    merge_opt(&mut s.colors, colors, first);
    s.points.extend(pts);
    for (tag, key) in [
        ("Lines", "NumberOfLines"),
        ("Strips", "NumberOfStrips"),
        ("Polys", "NumberOfPolys"),
    ] {
        let n = count(ctx, pel, key)?;
        let Some(id) = doc.child(piece, tag) else {
            if n > 0 {
                return Err(ctx.err(pel, format!("{key}={n} but no <{tag}>")));
            }
            continue;
        };
        let list = cell_list(ctx, id, n, np)?;
        for i in 0..n {
            let c: Vec<u32> = list.cell(i).iter().map(|&p| p + base).collect();
            match tag {
                "Lines" => s.lines.extend(c.windows(2).map(|w| [w[0], w[1]])),
                "Strips" => s.triangles.extend(c.windows(3).enumerate().map(|(j, w)| {
                    if j % 2 == 0 {
                        [w[0], w[1], w[2]]
                    } else {
                        [w[1], w[0], w[2]]
                    }
                })),
                _ => s.triangles.extend(
                    c.iter()
                        .skip(1)
                        .zip(c.iter().skip(2))
                        .map(|(&b, &d)| [c[0], b, d]),
                ),
            }
        }
    }
    Ok(())
}

type SurfaceValues = (Option<Vec<f64>>, Option<Vec<[f32; 3]>>);

fn surface_values(ctx: &Ctx<'_>, piece: usize, np: usize) -> Result<SurfaceValues, MeshError> {
    let doc = ctx.doc;
    let Some(pd) = doc.child(piece, "PointData") else {
        return Ok((None, None));
    };
    let active = doc.elems[pd].attr("Scalars");
    // The active array if it qualifies, else the first that does.
    let pick = |ok: &dyn Fn(&Element) -> bool| {
        arrays(doc, pd)
            .find(|a| active.is_some() && a.attr("Name") == active && ok(a))
            .or_else(|| arrays(doc, pd).find(|a| ok(a)))
    };
    let comps = |a: &Element| ctx.components(a).unwrap_or(0);
    let is_scalar = |a: &Element| comps(a) == 1 && ctx.scalar(a).is_ok();
    let is_color = |a: &Element| matches!(comps(a), 3 | 4) && a.attr("type") == Some("UInt8");
    let scalars = match pick(&is_scalar) {
        Some(el) => Some(ctx.read_f64(el, Some(np))?),
        None => None,
    };
    let colors = match pick(&is_color) {
        Some(el) => {
            let c = comps(el);
            let v = ctx.read_f64(el, Some(tuples(ctx, el, np, c)?))?;
            Some(
                v.chunks_exact(c)
                    .map(|t| [t[0], t[1], t[2]].map(|x| x as f32 / 255.0))
                    .collect(),
            )
        }
        None => None,
    };
    Ok((scalars, colors))
}

/// Merges per-point values of a later piece: kept only if every piece has them.
fn merge_opt<T>(into: &mut Option<Vec<T>>, from: Option<Vec<T>>, first: bool) {
    *into = match (into.take(), from) {
        (_, f) if first => f,
        (Some(mut v), Some(f)) => {
            v.extend(f);
            Some(v)
        }
        _ => None,
    };
}
