//! VTK XML files in the layouts VTK and ParaView write that our writer does not (32-bit
//! headers, big-endian data, Float32/Int32 arrays, many small compressed blocks, ghost cells,
//! voxels, mixed cell types), built here byte by byte and committed under
//! `tests/fixtures/xml/` for the fuzz test; plus a file written by VTK itself.

use std::io::Write;
use std::path::{Path, PathBuf};

use base64::Engine;
use mesh::xml::{read_vtp, read_vtu, read_vtu_cells};

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/xml")
}

#[derive(Clone, Copy, Debug)]
enum Mode {
    Raw,
    Base64,
    Inline,
    Ascii,
}

#[derive(Clone, Copy, Debug)]
struct Layout {
    big: bool,
    h64: bool,
    comp: &'static str,
    mode: Mode,
}

/// One array's values, typed.
enum Vals {
    F32(Vec<f32>),
    I32(Vec<i32>),
    U8(Vec<u8>),
}

impl Vals {
    fn ty(&self) -> &'static str {
        match self {
            Vals::F32(_) => "Float32",
            Vals::I32(_) => "Int32",
            Vals::U8(_) => "UInt8",
        }
    }
    fn bytes(&self, big: bool) -> Vec<u8> {
        macro_rules! b {
            ($v:expr) => {
                $v.iter()
                    .flat_map(|x| {
                        if big {
                            x.to_be_bytes().to_vec()
                        } else {
                            x.to_le_bytes().to_vec()
                        }
                    })
                    .collect()
            };
        }
        match self {
            Vals::F32(v) => b!(v),
            Vals::I32(v) => b!(v),
            Vals::U8(v) => v.clone(),
        }
    }
    fn ascii(&self) -> String {
        let s: Vec<String> = match self {
            Vals::F32(v) => v.iter().map(|x| format!("{x:?}")).collect(),
            Vals::I32(v) => v.iter().map(|x| x.to_string()).collect(),
            Vals::U8(v) => v.iter().map(|x| x.to_string()).collect(),
        };
        s.join(" ")
    }
}

/// Bytes of a block-compressed array with 16-byte blocks (so every array has several).
fn compressed(l: Layout, data: &[u8]) -> (Vec<u8>, Vec<u8>) {
    let blocks: Vec<Vec<u8>> = data
        .chunks(16)
        .map(|b| match l.comp {
            "lz4" => lz4_flex::block::compress(b),
            _ => {
                let mut e =
                    flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::default());
                e.write_all(b).unwrap();
                e.finish().unwrap()
            }
        })
        .collect();
    let mut head = Vec::new();
    let words = [blocks.len(), 16, data.len() % 16]
        .into_iter()
        .chain(blocks.iter().map(Vec::len));
    for w in words {
        head.extend(uint(l, w as u64));
    }
    (head, blocks.concat())
}

fn uint(l: Layout, v: u64) -> Vec<u8> {
    match (l.h64, l.big) {
        (true, true) => v.to_be_bytes().to_vec(),
        (true, false) => v.to_le_bytes().to_vec(),
        (false, true) => (v as u32).to_be_bytes().to_vec(),
        (false, false) => (v as u32).to_le_bytes().to_vec(),
    }
}

/// Header and body of an array in this layout.
fn packed(l: Layout, v: &Vals) -> (Vec<u8>, Vec<u8>) {
    let data = v.bytes(l.big);
    if l.comp.is_empty() {
        (uint(l, data.len() as u64), data)
    } else {
        compressed(l, &data)
    }
}

/// Base64 as VTK writes it: header and data one stream when uncompressed, apart otherwise.
fn b64(l: Layout, head: &[u8], body: &[u8]) -> String {
    let e = base64::engine::general_purpose::STANDARD;
    if l.comp.is_empty() {
        e.encode([head, body].concat())
    } else {
        e.encode(head) + &e.encode(body)
    }
}

struct Builder {
    l: Layout,
    xml: String,
    appended: Vec<u8>,
}

impl Builder {
    fn array(&mut self, name: &str, comps: usize, v: &Vals) {
        let head = format!(
            "<DataArray type=\"{}\" Name=\"{name}\" NumberOfComponents=\"{comps}\"",
            v.ty()
        );
        let (h, b) = packed(self.l, v);
        match self.l.mode {
            Mode::Raw | Mode::Base64 => {
                self.xml += &format!(
                    "{head} format=\"appended\" offset=\"{}\"/>\n",
                    self.appended.len()
                );
                if let Mode::Raw = self.l.mode {
                    self.appended.extend(h);
                    self.appended.extend(b);
                } else {
                    self.appended.extend(b64(self.l, &h, &b).into_bytes());
                }
            }
            Mode::Inline => {
                let text = b64(self.l, &h, &b);
                // A line break inside the text, as some writers wrap base64.
                let (a, z) = text.split_at(text.len() / 8 * 4);
                self.xml += &format!("{head} format=\"binary\">\n   {a}\n   {z}\n</DataArray>\n");
            }
            Mode::Ascii => {
                self.xml += &format!("{head} format=\"ascii\">\n{}\n</DataArray>\n", v.ascii())
            }
        }
    }

    fn finish(mut self) -> Vec<u8> {
        let mut out = std::mem::take(&mut self.xml).into_bytes();
        if matches!(self.l.mode, Mode::Raw | Mode::Base64) {
            let enc = if let Mode::Raw = self.l.mode {
                "raw"
            } else {
                "base64"
            };
            out.extend(format!("<AppendedData encoding=\"{enc}\">\n_").into_bytes());
            out.extend(&self.appended);
            out.extend(b"\n</AppendedData>\n");
        }
        out.extend(b"</VTKFile>\n");
        out
    }
}

fn start(l: Layout, kind: &str) -> Builder {
    let order = if l.big { "BigEndian" } else { "LittleEndian" };
    let header = if l.h64 { "UInt64" } else { "UInt32" };
    let comp = match (l.comp, l.mode) {
        (_, Mode::Ascii) | ("", _) => String::new(),
        ("lz4", _) => " compressor=\"vtkLZ4DataCompressor\"".into(),
        _ => " compressor=\"vtkZLibDataCompressor\"".into(),
    };
    let xml = format!(
        "<?xml version=\"1.0\"?>\n<!-- test fixture -->\n<VTKFile type=\"{kind}\" version=\"1.0\" byte_order=\"{order}\" header_type=\"{header}\"{comp}>\n<{kind}>\n"
    );
    Builder {
        l,
        xml,
        appended: Vec::new(),
    }
}

/// Points: a unit cube (voxel order) and an apex above it.
fn cube_points() -> Vec<f32> {
    let mut p = Vec::new();
    for k in 0..2 {
        for j in 0..2 {
            for i in 0..2 {
                p.extend([i as f32, j as f32, k as f32]);
            }
        }
    }
    p.extend([0.5, 0.5, 2.0]);
    p
}

/// An unstructured grid: a voxel, a tetra, a ghost tetra and a triangle; point array `p`,
/// cell array `c`, ghost array `vtkGhostType`.
fn vtu(l: Layout) -> Vec<u8> {
    let mut b = start(l, "UnstructuredGrid");
    b.xml += "<Piece NumberOfPoints=\"9\" NumberOfCells=\"4\">\n<PointData Scalars=\"p\">\n";
    b.array("p", 1, &Vals::F32((0..9).map(|i| i as f32 * 0.5).collect()));
    b.xml += "</PointData>\n<CellData>\n";
    b.array("c", 1, &Vals::I32(vec![10, 20, 30, 40]));
    b.array("vtkGhostType", 1, &Vals::U8(vec![0, 0, 1, 0]));
    b.xml += "</CellData>\n<Points>\n";
    b.array("Points", 3, &Vals::F32(cube_points()));
    b.xml += "</Points>\n<Cells>\n";
    b.array(
        "connectivity",
        1,
        &Vals::I32(vec![
            0, 1, 2, 3, 4, 5, 6, 7, 4, 5, 7, 8, 0, 1, 2, 8, 0, 1, 2,
        ]),
    );
    b.array("offsets", 1, &Vals::I32(vec![8, 12, 16, 19]));
    b.array("types", 1, &Vals::U8(vec![11, 10, 10, 5]));
    b.xml += "</Cells>\n</Piece>\n</UnstructuredGrid>\n";
    b.finish()
}

/// Poly data: a quad polygon, a strip of 4 points, a polyline of 3 and a vertex.
fn vtp(l: Layout) -> Vec<u8> {
    let mut b = start(l, "PolyData");
    b.xml += "<Piece NumberOfPoints=\"9\" NumberOfVerts=\"1\" NumberOfLines=\"1\" NumberOfStrips=\"1\" NumberOfPolys=\"1\">\n<PointData Scalars=\"rgb\">\n";
    b.array("s", 1, &Vals::F32((0..9).map(|i| i as f32).collect()));
    b.array("rgb", 3, &Vals::U8((0..27).map(|i| i as u8 * 9).collect()));
    b.xml += "</PointData>\n<Points>\n";
    b.array("Points", 3, &Vals::F32(cube_points()));
    b.xml += "</Points>\n";
    for (tag, conn, offs) in [
        ("Verts", vec![8], vec![1]),
        ("Lines", vec![0, 4, 8], vec![3]),
        ("Strips", vec![0, 1, 2, 3], vec![4]),
        ("Polys", vec![4, 5, 7, 6], vec![4]),
    ] {
        b.xml += &format!("<{tag}>\n");
        b.array("connectivity", 1, &Vals::I32(conn));
        b.array("offsets", 1, &Vals::I32(offs));
        b.xml += &format!("</{tag}>\n");
    }
    b.xml += "</Piece>\n</PolyData>\n";
    b.finish()
}

fn layouts() -> Vec<(String, Layout)> {
    let mut out = Vec::new();
    for (mode, m) in [
        (Mode::Raw, "raw"),
        (Mode::Base64, "b64"),
        (Mode::Inline, "inline"),
        (Mode::Ascii, "ascii"),
    ] {
        for comp in ["", "zlib", "lz4"] {
            if matches!(mode, Mode::Ascii) && !comp.is_empty() {
                continue;
            }
            for (big, h64) in [(false, false), (true, true), (true, false), (false, true)] {
                let name = format!(
                    "{m}-{}-{}-{}",
                    if comp.is_empty() { "none" } else { comp },
                    if big { "be" } else { "le" },
                    if h64 { "u64" } else { "u32" }
                );
                out.push((
                    name,
                    Layout {
                        big,
                        h64,
                        comp,
                        mode,
                    },
                ));
            }
        }
    }
    out
}

/// The fixtures committed for the fuzz test: (file name, bytes).
fn committed() -> Vec<(String, Vec<u8>)> {
    let pick = [
        "raw-zlib-le-u32",
        "raw-lz4-be-u64",
        "raw-none-be-u32",
        "b64-zlib-be-u64",
        "inline-lz4-le-u32",
        "inline-none-le-u64",
        "ascii-none-le-u32",
    ];
    let mut out: Vec<(String, Vec<u8>)> = layouts()
        .into_iter()
        .filter(|(n, _)| pick.contains(&n.as_str()))
        .map(|(n, l)| (format!("{n}.vtu"), vtu(l)))
        .collect();
    let l = Layout {
        big: false,
        h64: true,
        comp: "zlib",
        mode: Mode::Raw,
    };
    out.push(("raw-zlib-le-u64.vtp".into(), vtp(l)));
    out
}

#[test]
fn committed_fixtures_match_the_builder() {
    let regenerate = std::env::var_os("REGENERATE_FIXTURES").is_some();
    for (name, bytes) in committed() {
        let path = fixtures().join(&name);
        if regenerate {
            std::fs::create_dir_all(fixtures()).unwrap();
            std::fs::write(&path, &bytes).unwrap();
        }
        assert!(bytes.len() <= 64 * 1024);
        assert_eq!(
            std::fs::read(&path).unwrap_or_default(),
            bytes,
            "{name} is stale: rerun with REGENERATE_FIXTURES=1"
        );
    }
}

fn tmp(name: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("xml_fixtures");
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

#[test]
fn every_layout_reads_the_same_cells_and_arrays() {
    let expect_points: Vec<f64> = cube_points().into_iter().map(f64::from).collect();
    for (name, l) in layouts() {
        let path = tmp(&format!("{name}.vtu"));
        std::fs::write(&path, vtu(l)).unwrap();
        let c = read_vtu_cells(&path).unwrap_or_else(|e| panic!("{name}: {e}"));
        let pts: Vec<f64> = c.points.iter().flat_map(|p| p.to_array()).collect();
        assert_eq!(pts, expect_points, "{name}");
        // The ghost tetra is gone; the voxel became a hexahedron in VTK hex order.
        assert_eq!(c.types, [12, 10, 5], "{name}");
        assert_eq!(c.cell(0), [0, 1, 3, 2, 4, 5, 7, 6], "{name}");
        assert_eq!(c.cell(1), [4, 5, 7, 8], "{name}");
        assert_eq!(c.cell(2), [0, 1, 2], "{name}");
        assert_eq!(
            c.cell_arrays.len(),
            1,
            "{name}: vtkGhostType is not an output array"
        );
        assert_eq!(c.cell_arrays[0].values, [10.0, 20.0, 40.0], "{name}");
        assert_eq!(
            c.point_arrays[0].values,
            (0..9).map(|i| i as f64 * 0.5).collect::<Vec<_>>(),
            "{name}"
        );

        let m = read_vtu(&path).unwrap();
        let volume: f64 = (0..m.tets.len()).map(|t| m.tet_volume(t)).sum();
        // Unit cube plus the tetra (4,5,7,8): base triangle area 1/2, height 1, volume 1/6.
        assert!(
            (volume - (1.0 + 1.0 / 6.0)).abs() < 1e-12,
            "{name}: volume {volume}"
        );
        assert!((0..m.tets.len()).all(|t| m.tet_volume(t) > 0.0), "{name}");
        let c_of_tets = &m.cell_array("c").unwrap().values;
        assert_eq!(c_of_tets.last(), Some(&20.0), "{name}");
    }
}

#[test]
fn vtp_polygons_strips_and_lines() {
    for (name, l) in layouts() {
        let path = tmp(&format!("{name}.vtp"));
        std::fs::write(&path, vtp(l)).unwrap();
        let s = read_vtp(&path).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(s.points.len(), 9);
        // Quad 4,5,7,6 fans to two triangles; strip 0,1,2,3 to (0,1,2), (2,1,3).
        assert_eq!(
            s.triangles,
            [[0, 1, 2], [2, 1, 3], [4, 5, 7], [4, 7, 6]],
            "{name}"
        );
        assert_eq!(s.lines, [[0, 4], [4, 8]], "{name}");
        assert_eq!(
            s.scalars.as_deref(),
            Some(&(0..9).map(f64::from).collect::<Vec<_>>()[..]),
            "{name}"
        );
        let c = s.colors.unwrap();
        assert_eq!(c[1], [27.0 / 255.0, 36.0 / 255.0, 45.0 / 255.0], "{name}");
    }
}

#[test]
fn lzma_and_broken_files_give_clear_errors() {
    let l = Layout {
        big: false,
        h64: false,
        comp: "zlib",
        mode: Mode::Raw,
    };
    let good = String::from_utf8_lossy(&vtu(l)).into_owned();
    let lzma = good.replace("vtkZLibDataCompressor", "vtkLZMADataCompressor");
    let path = tmp("lzma.vtu");
    std::fs::write(&path, lzma.as_bytes()).unwrap();
    let e = read_vtu(&path).unwrap_err().to_string();
    assert!(
        e.contains("lzma.vtu") && e.contains("LZMA") && e.contains("not supported"),
        "{e}"
    );

    let path = tmp("truncated.vtu");
    let bytes = vtu(l);
    std::fs::write(&path, &bytes[..bytes.len() - 60]).unwrap();
    let e = read_vtu(&path).unwrap_err().to_string();
    assert!(
        e.contains("truncated.vtu") && e.contains("DataArray Name="),
        "{e}"
    );

    let path = tmp("badxml.vtu");
    std::fs::write(&path, b"<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\">\n<UnstructuredGrid>\n</Piece>").unwrap();
    let e = read_vtu(&path).unwrap_err().to_string();
    assert!(e.contains("badxml.vtu: byte"), "{e}");

    let path = tmp("polyhedron.vtu");
    let poly = String::from_utf8_lossy(&vtu(Layout {
        mode: Mode::Ascii,
        comp: "",
        ..l
    }))
    .replace("11 10 10 5", "42 10 10 5");
    std::fs::write(&path, poly).unwrap();
    let e = read_vtu(&path).unwrap_err().to_string();
    assert!(
        e.contains("polyhedron") && e.contains("<DataArray Name=\"types\">"),
        "{e}"
    );
}

/// The output of VTK's own `vtkXMLUnstructuredGridWriter` (zlib, UInt32 headers, inline base64
/// with the header encoded apart from the data, an `InformationKey` child inside a
/// `DataArray`), as quoted in a public project's tests: two triangles on a unit square.
const VTK_WRITTEN: &str = r#"<?xml version="1.0"?>
<VTKFile type="UnstructuredGrid" version="0.1" byte_order="LittleEndian" header_type="UInt32" compressor="vtkZLibDataCompressor">
<UnstructuredGrid>
<Piece NumberOfPoints="4" NumberOfCells="2">
<PointData>
</PointData>
<CellData>
</CellData>
<Points>
<DataArray type="Float32" Name="Points" NumberOfComponents="3" format="binary" RangeMin="0" RangeMax="1.4142135623730951">
AQAAAACAAAAwAAAAFQAAAA==eAFjYEAGDfYIHoiNzmdgAAA65AL9
<InformationKey name="L2_NORM_RANGE" location="vtkDataArray" length="2">
<Value index="0">
0
</Value>
<Value index="1">
1.4142135624
</Value>
</InformationKey>
</DataArray>
</Points>
<Cells>
<DataArray type="Int64" Name="connectivity" format="binary" RangeMin="0" RangeMax="3">
AQAAAACAAAAwAAAAFQAAAA==eAFjYIAARijNhEYzQ/kwCgAA+AAJ
</DataArray>
<DataArray type="Int64" Name="offsets" format="binary" RangeMin="3" RangeMax="6">
AQAAAACAAAAQAAAADgAAAA==eAFjZoAANigNAABwAAo=
</DataArray>
<DataArray type="UInt8" Name="types" format="binary" RangeMin="5" RangeMax="5">
AQAAAACAAAACAAAACgAAAA==eAFjZQUAABEACw==
</DataArray>
</Cells>
</Piece>
</UnstructuredGrid>
</VTKFile>"#;

#[test]
fn reads_a_file_written_by_vtk() {
    let path = tmp("vtk-written.vtu");
    std::fs::write(&path, VTK_WRITTEN).unwrap();
    let c = read_vtu_cells(&path).unwrap();
    let pts: Vec<[f64; 3]> = c.points.iter().map(|p| p.to_array()).collect();
    assert_eq!(
        pts,
        [
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
            [0.0, 1.0, 0.0]
        ]
    );
    assert_eq!(c.types, [5, 5]);
    assert_eq!((c.cell(0), c.cell(1)), (&[0, 1, 2][..], &[2, 3, 0][..]));
}
