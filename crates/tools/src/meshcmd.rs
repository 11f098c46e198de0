//! `tessera info`, `generate` and `convert`: single-process mesh commands (under mpirun only
//! rank 0 works, the others exit quietly).

use crate::cli::{Compress, Encoding, WriteArgs};
use anyhow::{bail, Result};
use mesh::read::{Info, MeshSource};
use std::fmt::Write as _;
use std::path::Path;

/// `tessera info MESH [--q F] [--json]`.
pub fn info(mesh: &str, q: Option<&Path>, json: bool) -> Result<()> {
    let src = MeshSource::parse(mesh, q.map(Path::to_path_buf))?;
    let loaded = crate::progress::while_busy("reading", || mesh::read::read(&src))?;
    if json {
        println!("{}", serde_json::to_string_pretty(&loaded.info)?);
    } else {
        print!("{}", info_text(&loaded.info));
    }
    Ok(())
}

/// The human-readable form of [`Info`].
pub fn info_text(i: &Info) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "mesh     {} ({:?})", i.mesh, i.format);
    let _ = writeln!(s, "points   {}", i.points);
    let cells: Vec<String> = i.cells.iter().map(|(k, v)| format!("{v} {k}")).collect();
    let _ = writeln!(
        s,
        "cells    {}",
        if cells.is_empty() {
            "none".into()
        } else {
            cells.join(", ")
        }
    );
    let _ = writeln!(
        s,
        "tets     {} ({} degenerate, {} inverted)",
        i.tets, i.degenerate_tets, i.inverted_tets
    );
    if i.surface_triangles + i.surface_lines > 0 {
        let _ = writeln!(
            s,
            "surface  {} triangles, {} lines",
            i.surface_triangles, i.surface_lines
        );
    }
    let [lo, hi] = i.bounds;
    let _ = writeln!(
        s,
        "bounds   x {} .. {}, y {} .. {}, z {} .. {}",
        lo[0], hi[0], lo[1], hi[1], lo[2], hi[2]
    );
    for a in &i.arrays {
        let range = a
            .range
            .map(|[l, h]| {
                // A constant array renders as nothing under the default opacity ramp.
                let constant = if l == h { " (constant)" } else { "" };
                format!("{l} .. {h}{constant}")
            })
            .unwrap_or_else(|| "no finite values".into());
        let comps = if a.components > 1 {
            format!(" ({} components, magnitude)", a.components)
        } else {
            String::new()
        };
        let _ = writeln!(
            s,
            "array    {} [{}]{}: {}",
            a.name, a.association, comps, range
        );
    }
    s
}

fn encoding(w: &WriteArgs) -> (mesh::xml::Encoding, mesh::xml::Compression) {
    let e = match w.encoding {
        Encoding::Raw => mesh::xml::Encoding::Raw,
        Encoding::Base64 => mesh::xml::Encoding::Base64Appended,
        Encoding::Binary => mesh::xml::Encoding::InlineBinary,
        Encoding::Ascii => mesh::xml::Encoding::Ascii,
    };
    let c = match w.compress {
        Compress::None => mesh::xml::Compression::None,
        Compress::Zlib => mesh::xml::Compression::Zlib,
        Compress::Lz4 => mesh::xml::Compression::Lz4,
    };
    (e, c)
}

/// `tessera generate synthetic:N --out FILE.vtu`.
pub fn generate(mesh: &str, out: &Path, w: &WriteArgs) -> Result<()> {
    let src = MeshSource::parse(mesh, None)?;
    if !matches!(src, MeshSource::Synthetic(_)) {
        bail!("generate takes synthetic:N, not {mesh}");
    }
    convert(mesh, None, out, w)
}

/// `tessera convert IN OUT`: a volume mesh to `.vtu`, a surface to `.vtp`.
pub fn convert(input: &str, q: Option<&Path>, out: &Path, w: &WriteArgs) -> Result<()> {
    let src = MeshSource::parse(input, q.map(Path::to_path_buf))?;
    let loaded = crate::progress::while_busy("reading", || mesh::read::read(&src))?;
    let (e, c) = encoding(w);
    let ext = out
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    match ext.as_str() {
        "vtu" => mesh::xml::write_vtu(out, &loaded.mesh, e, c)?,
        "vtp" => mesh::xml::write_vtp(out, &loaded.surface, e, c)?,
        _ => bail!(
            "{}: the output must end in .vtu (volume) or .vtp (surface)",
            out.display()
        ),
    }
    eprintln!(
        "wrote {} ({} points, {} tets)",
        out.display(),
        loaded.mesh.points.len(),
        loaded.mesh.tets.len()
    );
    Ok(())
}
