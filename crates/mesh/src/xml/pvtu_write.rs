//! Writer of a `.pvtu` index: the piece files and the arrays they hold, as ParaView writes it.

use std::fmt::Write as _;
use std::path::Path;

use quick_xml::escape::escape;

use crate::{Location, MeshError, TetMesh};

/// Write `path`, a `.pvtu` listing `pieces` (file names relative to its folder, each a `.vtu`
/// written by [`super::write_vtu`]); `like` is any piece, for the names and sizes of its arrays.
pub fn write_pvtu(
    path: impl AsRef<Path>,
    pieces: &[String],
    like: &TetMesh,
) -> Result<(), MeshError> {
    let path = path.as_ref();
    let mut s = String::from("<?xml version=\"1.0\"?>\n<VTKFile type=\"PUnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n  <PUnstructuredGrid GhostLevel=\"0\">\n    <PPointData>\n");
    let arr = |s: &mut String, name: &str, comps: usize| {
        let _ = writeln!(
            s,
            "      <PDataArray type=\"Float64\" Name=\"{}\" NumberOfComponents=\"{comps}\"/>",
            escape(name)
        );
    };
    for a in &like.point_arrays {
        arr(&mut s, &a.name, a.components);
    }
    s.push_str("    </PPointData>\n    <PCellData>\n");
    for a in &like.cell_arrays {
        arr(&mut s, &a.name, a.components);
    }
    s.push_str("    </PCellData>\n    <PPoints>\n      <PDataArray type=\"Float64\" NumberOfComponents=\"3\"/>\n    </PPoints>\n");
    for p in pieces {
        let _ = writeln!(s, "    <Piece Source=\"{}\"/>", escape(p.as_str()));
    }
    s.push_str("  </PUnstructuredGrid>\n</VTKFile>\n");
    std::fs::write(path, s)
        .map_err(|e| MeshError::new(path, Location::None, format!("cannot write: {e}")))
}
