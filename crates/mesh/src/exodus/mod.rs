//! Exodus II reader (`.ex2`, `.exo`, `.e`) over netCDF classic and 64-bit offset files:
//! element blocks of hexahedra, tetrahedra, wedges and pyramids, nodal and element variables
//! at one time step.

pub mod netcdf;

use std::path::Path;

use geom::DVec3;

use crate::tetra as vtk_type;
use crate::xml::cells::Cells;
use crate::{DataArray, Location, MeshError, TetMesh};
use netcdf::NcFile;

/// Reads an Exodus II file at time step `time_step` (0-based) and tetrahedralizes its cells.
pub fn read_exodus(path: impl AsRef<Path>, time_step: usize) -> Result<TetMesh, MeshError> {
    let path = path.as_ref();
    let cells = read_exodus_cells(path, time_step)?;
    crate::xml::cells::tetrahedralize(path, cells)
}

/// Reads an Exodus II file's 3-D element blocks as VTK-ordered cells with their arrays at time
/// step `time_step` (0-based). Blocks of other element types (2-D, beams, spheres, …) are
/// skipped; a file with no 3-D block is an error.
pub fn read_exodus_cells(path: impl AsRef<Path>, time_step: usize) -> Result<Cells, MeshError> {
    let path = path.as_ref();
    let data =
        std::fs::read(path).map_err(|e| MeshError::new(path, Location::None, e.to_string()))?;
    let nc = NcFile::parse(&data, path)?;
    let n = nc
        .dim("num_nodes")
        .ok_or_else(|| nc.error("dimension num_nodes", "missing: not an Exodus II file"))?;
    let mut cells = Cells {
        points: read_coords(&nc, n)?,
        ..Cells::default()
    };
    let blocks = read_blocks(&nc, n, &mut cells)?;
    if cells.is_empty() {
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
    if has_vars {
        let t = time_step as u64;
        cells.point_arrays = nodal_vars(&nc, n, t)?;
        cells.cell_arrays = element_vars(&nc, &blocks, t)?;
    }
    Ok(cells)
}

fn read_coords(nc: &NcFile<'_>, n: u64) -> Result<Vec<DVec3>, MeshError> {
    let axes: Vec<Vec<f64>> = if let Some(v) = nc.var("coord") {
        let shape = nc.shape(v);
        if shape.len() != 2 || shape[1] != n || shape[0] == 0 || shape[0] > 3 {
            return Err(nc.error(
                "variable coord",
                format!("shape {shape:?} is not (num_dim, {n})"),
            ));
        }
        let all = nc.read_f64(v, 0)?;
        all.chunks(n.max(1) as usize).map(<[f64]>::to_vec).collect()
    } else {
        let mut axes = Vec::new();
        for name in ["coordx", "coordy", "coordz"] {
            let Some(v) = nc.var(name) else { break };
            if v.count != n || v.is_record {
                return Err(nc.error(format!("variable {name}"), format!("expected {n} values")));
            }
            axes.push(nc.read_f64(v, 0)?);
        }
        if axes.is_empty() {
            return Err(nc.error(
                "variable coord",
                "no coordinates (coord or coordx/coordy/coordz)",
            ));
        }
        axes
    };
    let get = |k: usize, i: usize| axes.get(k).map_or(0.0, |a| a[i]);
    Ok((0..n as usize)
        .map(|i| DVec3::new(get(0, i), get(1, i), get(2, i)))
        .collect())
}

/// One element block: its type and where its cells went.
struct Block {
    elem_type: String,
    /// Its index (1-based) among the file's blocks, as in `connect<index>`.
    index: usize,
    /// Number of elements in the file's block.
    elements: u64,
    /// Whether its cells were kept (3-D types).
    kept: bool,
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

fn read_blocks(nc: &NcFile<'_>, n: u64, cells: &mut Cells) -> Result<Vec<Block>, MeshError> {
    let nblk = nc.dim("num_el_blk").unwrap_or(0);
    if nblk > nc.vars.len() as u64 {
        return Err(nc.error(
            "dimension num_el_blk",
            format!("{nblk} blocks but only {} variables", nc.vars.len()),
        ));
    }
    let mut blocks = Vec::new();
    for b in 1..=nblk as usize {
        let name = format!("connect{b}");
        let Some(v) = nc.var(&name) else {
            // A block with no elements may have no connectivity variable.
            blocks.push(Block {
                elem_type: String::new(),
                index: b,
                elements: 0,
                kept: false,
            });
            continue;
        };
        let shape = nc.shape(v);
        let elem_type = v.text_attr("elem_type").unwrap_or("").to_string();
        let [ne, npe] = shape[..] else {
            return Err(nc.error(
                format!("variable {name}"),
                format!("shape {shape:?} is not (elements, nodes)"),
            ));
        };
        let Some((ty, corners)) = vtk_cell(&elem_type, npe) else {
            blocks.push(Block {
                elem_type,
                index: b,
                elements: ne,
                kept: false,
            });
            continue;
        };
        let ids = nc.read_i64(v, 0)?;
        cells.types.reserve(ne as usize);
        cells.connectivity.reserve(ne as usize * corners);
        let mut node = [0u32; 8];
        for (e, elem) in ids.chunks(npe as usize).enumerate() {
            for (k, &id) in elem[..corners].iter().enumerate() {
                if id < 1 || id as u64 > n {
                    return Err(nc.error(
                        format!("variable {name}"),
                        format!("element {e}: node id {id} outside 1..={n}"),
                    ));
                }
                node[k] = (id - 1) as u32;
            }
            if ty == vtk_type::VTK_WEDGE {
                // Exodus orders a wedge's triangles the other way round from VTK.
                node.swap(1, 2);
                node.swap(4, 5);
            }
            cells.push(ty, &node[..corners]);
        }
        blocks.push(Block {
            elem_type,
            index: b,
            elements: ne,
            kept: true,
        });
    }
    Ok(blocks)
}

/// Names from a text variable, or `<prefix><i>` where it is missing or short.
fn names(nc: &NcFile<'_>, var: &str, count: usize, prefix: &str) -> Result<Vec<String>, MeshError> {
    let mut names = match nc.var(var) {
        Some(v) => nc.read_strings(v)?,
        None => Vec::new(),
    };
    names.truncate(count);
    for i in names.len()..count {
        names.push(format!("{prefix}{}", i + 1));
    }
    for (i, name) in names.iter_mut().enumerate() {
        if name.is_empty() {
            *name = format!("{prefix}{}", i + 1);
        }
    }
    Ok(names)
}

fn nodal_vars(nc: &NcFile<'_>, n: u64, t: u64) -> Result<Vec<DataArray>, MeshError> {
    let count = nc.dim("num_nod_var").unwrap_or(0);
    if count > nc.vars.len() as u64 + n {
        return Err(nc.error(
            "dimension num_nod_var",
            format!("{count} variables is implausible"),
        ));
    }
    let names = names(nc, "name_nod_var", count as usize, "nod_var")?;
    let mut out = Vec::with_capacity(names.len());
    if let Some(v) = nc.var("vals_nod_var") {
        if !v.is_record || Some(v.count) != count.checked_mul(n) {
            return Err(nc.error(
                "variable vals_nod_var",
                format!("expected (time_step, {count}, {n})"),
            ));
        }
        let all = nc.read_f64(v, t)?;
        for (name, vals) in names.into_iter().zip(all.chunks(n.max(1) as usize)) {
            out.push(DataArray::new(name, 1, vals.to_vec()));
        }
    } else {
        for (i, name) in names.into_iter().enumerate() {
            let vname = format!("vals_nod_var{}", i + 1);
            let v = nc
                .var(&vname)
                .ok_or_else(|| nc.error(format!("variable {vname}"), "missing"))?;
            if !v.is_record || v.count != n {
                return Err(nc.error(
                    format!("variable {vname}"),
                    format!("expected (time_step, {n})"),
                ));
            }
            out.push(DataArray::new(name, 1, nc.read_f64(v, t)?));
        }
    }
    Ok(out)
}

fn element_vars(nc: &NcFile<'_>, blocks: &[Block], t: u64) -> Result<Vec<DataArray>, MeshError> {
    let count = nc.dim("num_elem_var").unwrap_or(0);
    if count > nc.vars.len() as u64 {
        return Err(nc.error(
            "dimension num_elem_var",
            format!(
                "{count} variables but only {} variables in the file",
                nc.vars.len()
            ),
        ));
    }
    let names = names(nc, "name_elem_var", count as usize, "elem_var")?;
    let total: u64 = blocks.iter().filter(|b| b.kept).map(|b| b.elements).sum();
    // Blocks without a variable get NaN: bound what that may cost against the file's size.
    let need = count.saturating_mul(total).saturating_mul(8);
    if need > 64 * nc.file_len() as u64 + (1 << 20) {
        return Err(nc.error(
            "dimension num_elem_var",
            format!("{count} element variables over {total} elements would need {need} bytes"),
        ));
    }
    let mut out = Vec::with_capacity(names.len());
    for (i, name) in names.into_iter().enumerate() {
        let mut values = Vec::with_capacity(total as usize);
        for b in blocks.iter().filter(|b| b.kept) {
            let vname = format!("vals_elem_var{}eb{}", i + 1, b.index);
            match nc.var(&vname) {
                Some(v) if v.is_record && v.count == b.elements => {
                    values.extend(nc.read_f64(v, t)?)
                }
                Some(_) => {
                    return Err(nc.error(
                        format!("variable {vname}"),
                        format!("expected (time_step, {})", b.elements),
                    ))
                }
                // Not defined on this block (truth table false): no value there.
                None => values.extend(std::iter::repeat_n(f64::NAN, b.elements as usize)),
            }
        }
        out.push(DataArray::new(name, 1, values));
    }
    Ok(out)
}
