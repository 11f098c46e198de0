//! Writers of `.vtu` (a [`TetMesh`]) and `.vtp` (a [`Surface`]) in every VTK XML encoding:
//! appended raw (ParaView's default) or base64, inline base64, ascii; uncompressed or
//! compressed in 32 KiB blocks with zlib or lz4. Types as ParaView writes them: Float64
//! points and arrays, Int64 connectivity and offsets, UInt8 cell types, UInt64 headers.

use std::fmt::Write as _;
use std::io::Write as _;
use std::path::Path;

use base64::Engine;
use quick_xml::escape::escape;
use rayon::prelude::*;

use super::numeric::{self, Scalar};
use crate::{Location, MeshError, Surface, TetMesh};

/// How array data is stored.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Encoding {
    /// Appended raw binary after `<AppendedData encoding="raw">` (ParaView's default).
    #[default]
    Raw,
    /// Appended base64 text.
    Base64Appended,
    /// Base64 inside each `<DataArray>`.
    InlineBinary,
    /// Numbers as text (never compressed).
    Ascii,
}

/// How binary array data is compressed.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Compression {
    #[default]
    None,
    Zlib,
    Lz4,
}

/// Uncompressed bytes per compressed block (VTK's default).
const BLOCK: usize = 32 * 1024;

/// One array to write: little-endian packed values.
struct Arr {
    name: String,
    ty: Scalar,
    comps: usize,
    bytes: Vec<u8>,
}

impl Arr {
    fn f64(name: &str, comps: usize, v: &[f64]) -> Arr {
        let bytes = v.par_iter().flat_map_iter(|x| x.to_le_bytes()).collect();
        Arr {
            name: name.to_string(),
            ty: Scalar::F64,
            comps,
            bytes,
        }
    }
    fn i64(name: &str, v: &[i64]) -> Arr {
        let bytes = v.par_iter().flat_map_iter(|x| x.to_le_bytes()).collect();
        Arr {
            name: name.to_string(),
            ty: Scalar::I64,
            comps: 1,
            bytes,
        }
    }
    fn u8(name: &str, comps: usize, bytes: Vec<u8>) -> Arr {
        Arr {
            name: name.to_string(),
            ty: Scalar::U8,
            comps,
            bytes,
        }
    }
}

struct Writer {
    enc: Encoding,
    comp: Compression,
    xml: String,
    appended: Vec<u8>,
}

fn compress(comp: Compression, block: &[u8]) -> Vec<u8> {
    match comp {
        Compression::Lz4 => lz4_flex::block::compress(block),
        _ => {
            let mut e = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::new(5));
            // Writing to a Vec cannot fail.
            let _ = e.write_all(block);
            e.finish().unwrap_or_default()
        }
    }
}

impl Writer {
    /// The binary header and body of an array.
    fn pack(&self, bytes: &[u8]) -> (Vec<u8>, Vec<u8>) {
        if self.comp == Compression::None {
            return ((bytes.len() as u64).to_le_bytes().to_vec(), bytes.to_vec());
        }
        let blocks: Vec<Vec<u8>> = bytes
            .par_chunks(BLOCK)
            .map(|b| compress(self.comp, b))
            .collect();
        let last = bytes.len() % BLOCK;
        let mut head = Vec::with_capacity(8 * (3 + blocks.len()));
        for v in [blocks.len(), BLOCK, last]
            .into_iter()
            .chain(blocks.iter().map(Vec::len))
        {
            head.extend_from_slice(&(v as u64).to_le_bytes());
        }
        (head, blocks.concat())
    }

    /// Base64 of a packed array: compressed headers are encoded apart from their data, as VTK does.
    fn base64(&self, head: &[u8], body: &[u8]) -> String {
        let e = &base64::engine::general_purpose::STANDARD;
        if self.comp == Compression::None {
            e.encode([head, body].concat())
        } else {
            e.encode(head) + &e.encode(body)
        }
    }

    fn array(&mut self, a: &Arr, indent: &str) {
        let _ = write!(
            self.xml,
            "{indent}<DataArray type=\"{}\" Name=\"{}\" NumberOfComponents=\"{}\"",
            a.ty.vtk_name(),
            escape(a.name.as_str()),
            a.comps
        );
        match self.enc {
            Encoding::Raw | Encoding::Base64Appended => {
                let _ = writeln!(
                    self.xml,
                    " format=\"appended\" offset=\"{}\"/>",
                    self.appended.len()
                );
                let (head, body) = self.pack(&a.bytes);
                if self.enc == Encoding::Raw {
                    self.appended.extend_from_slice(&head);
                    self.appended.extend_from_slice(&body);
                } else {
                    let text = self.base64(&head, &body);
                    self.appended.extend_from_slice(text.as_bytes());
                }
            }
            Encoding::InlineBinary => {
                let (head, body) = self.pack(&a.bytes);
                let text = self.base64(&head, &body);
                let _ = writeln!(
                    self.xml,
                    " format=\"binary\">\n{indent}  {text}\n{indent}</DataArray>"
                );
            }
            Encoding::Ascii => {
                let _ = writeln!(self.xml, " format=\"ascii\">");
                let line = 6 * a.comps.max(1);
                if a.ty.is_integer() {
                    let v = numeric::to_i64(&a.bytes, a.ty, false);
                    for chunk in v.chunks(line) {
                        let _ = write!(self.xml, "{indent} ");
                        for x in chunk {
                            let _ = write!(self.xml, " {x}");
                        }
                        self.xml.push('\n');
                    }
                } else {
                    let v = numeric::to_f64(&a.bytes, a.ty, false);
                    for chunk in v.chunks(line) {
                        let _ = write!(self.xml, "{indent} ");
                        for x in chunk {
                            let _ = write!(self.xml, " {x:?}");
                        }
                        self.xml.push('\n');
                    }
                }
                let _ = writeln!(self.xml, "{indent}</DataArray>");
            }
        }
    }

    fn group(&mut self, tag: &str, attrs: &str, arrays: &[Arr]) {
        let _ = writeln!(self.xml, "      <{tag}{attrs}>");
        for a in arrays {
            self.array(a, "        ");
        }
        let _ = writeln!(self.xml, "      </{tag}>");
    }

    fn new(kind: &str, enc: Encoding, comp: Compression) -> Writer {
        let comp = if enc == Encoding::Ascii {
            Compression::None
        } else {
            comp
        };
        let compressor = match comp {
            Compression::None => "",
            Compression::Zlib => " compressor=\"vtkZLibDataCompressor\"",
            Compression::Lz4 => " compressor=\"vtkLZ4DataCompressor\"",
        };
        let xml = format!(
            "<?xml version=\"1.0\"?>\n<VTKFile type=\"{kind}\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\"{compressor}>\n  <{kind}>\n"
        );
        Writer {
            enc,
            comp,
            xml,
            appended: Vec::new(),
        }
    }

    fn finish(mut self, kind: &str, path: &Path) -> Result<(), MeshError> {
        let _ = writeln!(self.xml, "    </Piece>\n  </{kind}>");
        let mut out = std::mem::take(&mut self.xml).into_bytes();
        if matches!(self.enc, Encoding::Raw | Encoding::Base64Appended) {
            let enc = if self.enc == Encoding::Raw {
                "raw"
            } else {
                "base64"
            };
            out.extend_from_slice(format!("  <AppendedData encoding=\"{enc}\">\n   _").as_bytes());
            out.extend_from_slice(&self.appended);
            out.extend_from_slice(b"\n  </AppendedData>\n");
        }
        out.extend_from_slice(b"</VTKFile>\n");
        std::fs::write(path, out).map_err(|e| MeshError::new(path, Location::None, e.to_string()))
    }
}

fn data_arrays(arrays: &[crate::DataArray]) -> Vec<Arr> {
    arrays
        .iter()
        .map(|a| Arr::f64(&a.name, a.components, &a.values))
        .collect()
}

fn points(p: &[geom::DVec3]) -> Arr {
    let flat: Vec<f64> = p.iter().flat_map(|q| q.to_array()).collect();
    Arr::f64("Points", 3, &flat)
}

/// Writes `mesh` as a `.vtu` file: its tets as VTK_TETRA cells, its point and cell arrays as
/// Float64 arrays.
pub fn write_vtu(
    path: impl AsRef<Path>,
    mesh: &TetMesh,
    enc: Encoding,
    comp: Compression,
) -> Result<(), MeshError> {
    let path = path.as_ref();
    let mut w = Writer::new("UnstructuredGrid", enc, comp);
    let _ = writeln!(
        w.xml,
        "    <Piece NumberOfPoints=\"{}\" NumberOfCells=\"{}\">",
        mesh.points.len(),
        mesh.tets.len()
    );
    w.group("PointData", "", &data_arrays(&mesh.point_arrays));
    w.group("CellData", "", &data_arrays(&mesh.cell_arrays));
    w.group("Points", "", &[points(&mesh.points)]);
    let n = mesh.tets.len();
    let cells = [
        Arr::i64(
            "connectivity",
            &mesh
                .tets
                .par_iter()
                .flat_map_iter(|t| t.map(i64::from))
                .collect::<Vec<_>>(),
        ),
        Arr::i64(
            "offsets",
            &(1..=n as i64).map(|c| 4 * c).collect::<Vec<_>>(),
        ),
        Arr::u8("types", 1, vec![crate::tetra::VTK_TETRA; n]),
    ];
    w.group("Cells", "", &cells);
    w.finish("UnstructuredGrid", path)
}

/// Writes `surface` as a `.vtp` file: triangles as polys, segments as lines, its scalars as the
/// Float64 point array `Scalars` and its colours as the UInt8 RGB point array `Colors`.
pub fn write_vtp(
    path: impl AsRef<Path>,
    surface: &Surface,
    enc: Encoding,
    comp: Compression,
) -> Result<(), MeshError> {
    let path = path.as_ref();
    let mut w = Writer::new("PolyData", enc, comp);
    let _ = writeln!(
        w.xml,
        "    <Piece NumberOfPoints=\"{}\" NumberOfVerts=\"0\" NumberOfLines=\"{}\" NumberOfStrips=\"0\" NumberOfPolys=\"{}\">",
        surface.points.len(),
        surface.lines.len(),
        surface.triangles.len()
    );
    let mut pd = Vec::new();
    if let Some(s) = &surface.scalars {
        pd.push(Arr::f64("Scalars", 1, s));
    }
    if let Some(c) = &surface.colors {
        let bytes = c
            .iter()
            .flat_map(|rgb| rgb.map(|x| (x.clamp(0.0, 1.0) * 255.0).round() as u8))
            .collect();
        pd.push(Arr::u8("Colors", 3, bytes));
    }
    let active = if surface.colors.is_some() {
        " Scalars=\"Colors\""
    } else if surface.scalars.is_some() {
        " Scalars=\"Scalars\""
    } else {
        ""
    };
    w.group("PointData", active, &pd);
    w.group("CellData", "", &[]);
    w.group("Points", "", &[points(&surface.points)]);
    let list = |per: i64, conn: Vec<i64>| {
        let n = conn.len() as i64 / per;
        [
            Arr::i64("connectivity", &conn),
            Arr::i64("offsets", &(1..=n).map(|c| per * c).collect::<Vec<_>>()),
        ]
    };
    let lines: Vec<i64> = surface
        .lines
        .iter()
        .flat_map(|l| l.map(i64::from))
        .collect();
    let tris: Vec<i64> = surface
        .triangles
        .iter()
        .flat_map(|t| t.map(i64::from))
        .collect();
    w.group("Lines", "", &list(2, lines));
    w.group("Polys", "", &list(3, tris));
    w.finish("PolyData", path)
}
