//! VTK legacy reader on the committed fixtures (tests/fixtures/legacy, written by its
//! make_fixtures.py): every data set in versions 2.0, 4.2 and 5.1, ASCII and BINARY, reads to the
//! same soup; counts, volumes, arrays and surfaces are checked against the figures the fixtures
//! were built from; malformed files give located errors.

use std::path::{Path, PathBuf};

use mesh::legacy::{parse_legacy, read_legacy};
use mesh::tetra::{tetrahedralize, CellSoup, Tetrahedralized};
use mesh::{Location, TetMesh};

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/legacy")
        .join(name)
}

/// Reads `name` in all six versions/encodings, checks they agree, returns one.
fn all_variants(name: &str) -> CellSoup {
    let mut first: Option<CellSoup> = None;
    for v in ["20", "42", "51"] {
        for e in ["ascii", "binary"] {
            let f = format!("{name}_{v}_{e}.vtk");
            let s = read_legacy(fixture(&f)).unwrap_or_else(|e| panic!("{f}: {e}"));
            match &first {
                None => first = Some(s),
                Some(a) => assert_eq!(a, &s, "{f} differs from {name}_20_ascii"),
            }
        }
    }
    first.unwrap()
}

fn volume(m: &TetMesh) -> f64 {
    (0..m.tets.len()).map(|t| m.tet_volume(t)).sum()
}

fn min_volume(m: &TetMesh) -> f64 {
    (0..m.tets.len())
        .map(|t| m.tet_volume(t))
        .fold(f64::INFINITY, f64::min)
}

fn tets(s: CellSoup) -> Tetrahedralized {
    tetrahedralize(s).unwrap()
}

#[test]
fn mixed_unstructured_grid() {
    let soup = all_variants("mixed");
    assert_eq!(soup.points.len(), 14);
    let t = tets(soup.clone());
    let m = &t.mesh;
    // hex 6 (its faces' smallest nodes are not on one inscribed tet) + 2 wedges x 3 +
    // pyramid 2 + tetra 1.
    assert_eq!(m.tets.len(), 15);
    assert_eq!(m.source_cells, 8);
    let counts: Vec<(u8, u64)> = t.cell_counts.iter().map(|(&a, &b)| (a, b)).collect();
    assert_eq!(
        counts,
        [(1, 1), (3, 1), (5, 1), (10, 1), (12, 1), (13, 2), (14, 1)]
    );
    assert!((volume(m) - (2.0 + 1.0 / 3.0 + 0.125)).abs() < 1e-12);
    assert!(min_volume(m) > 0.0);
    // Cell arrays follow their cells onto the tets.
    let ids = m.cell_array("cell_id").unwrap();
    let per_cell: Vec<usize> = (0..5)
        .map(|c| ids.values.iter().filter(|&&v| v == c as f64).count())
        .collect();
    assert_eq!(per_cell, [6, 3, 3, 2, 1]);
    let w = m.cell_array("weight").unwrap();
    let p = m.cell_array("pair").unwrap();
    assert_eq!(p.components, 2);
    for (q, &id) in ids.values.iter().enumerate() {
        assert_eq!(w.values[q], 0.25 * id);
        assert_eq!(p.tuple(q), &[id, -id]);
    }
    // Point arrays, names decoded.
    let names: Vec<(&str, usize)> = m
        .point_arrays
        .iter()
        .map(|a| (a.name.as_str(), a.components))
        .collect();
    assert_eq!(
        names,
        [
            ("temperature K", 1),
            ("velocity", 3),
            ("normals", 3),
            ("uv", 2),
            ("level", 1),
            ("rgb", 3)
        ]
    );
    let temp = m.point_array("temperature K").unwrap();
    for (i, p) in m.points.iter().enumerate() {
        assert_eq!(temp.values[i], 10.0 + p.x + 2.0 * p.y + 4.0 * p.z);
        assert_eq!(
            m.point_array("velocity").unwrap().tuple(i),
            &[p.z, -p.x, 0.5]
        );
        assert_eq!(m.point_array("level").unwrap().values[i], (i % 7) as f64);
        let rgb = m.point_array("rgb").unwrap().tuple(i);
        assert_eq!(rgb[1], 1.0);
        assert!((rgb[2] - 0.2 * (i % 6) as f64).abs() < 1e-15);
    }
    // The triangle and the line make the surface; the vertex is dropped.
    assert_eq!(t.surface.triangles.len(), 1);
    assert_eq!(t.surface.lines.len(), 1);
    assert_eq!(t.surface.points.len(), 5);
}

#[test]
fn polydata_is_a_surface() {
    let t = tets(all_variants("poly"));
    assert!(t.mesh.tets.is_empty());
    // triangle 1 + quad 2 + pentagon 3 + strip of 5 points 3.
    assert_eq!(t.surface.triangles.len(), 9);
    // line 1 + polyline of 3 points 2.
    assert_eq!(t.surface.lines.len(), 3);
    let counts: Vec<(u8, u64)> = t.cell_counts.iter().map(|(&a, &b)| (a, b)).collect();
    assert_eq!(
        counts,
        [
            (1, 1),
            (2, 1),
            (3, 1),
            (4, 1),
            (5, 1),
            (6, 1),
            (7, 1),
            (9, 1)
        ]
    );
    let s = t.surface.scalars.as_ref().unwrap();
    for (p, v) in t.surface.points.iter().zip(s) {
        assert_eq!(*v, p.z + 0.125 * p.x);
    }
}

#[test]
fn rectilinear_grid() {
    let soup = all_variants("rect");
    let t = tets(soup);
    assert_eq!(t.mesh.tets.len(), 30);
    assert_eq!(t.cell_counts.get(&11), Some(&6));
    assert!((volume(&t.mesh) - 4.0).abs() < 1e-12);
    assert!(min_volume(&t.mesh) > 0.0);
    let c = t.mesh.cell_array("c").unwrap();
    for (q, v) in c.values.iter().enumerate() {
        assert_eq!(*v, 100.0 + (q / 5) as f64);
    }
    let r = t.mesh.point_array("r").unwrap();
    for (p, v) in t.mesh.points.iter().zip(&r.values) {
        assert_eq!(*v, p.x * p.x + p.y + p.z);
    }
    let b = t.mesh.bounds();
    assert_eq!(
        (b.min.to_array(), b.max.to_array()),
        ([0.0, -1.0, 0.0], [2.0, 1.0, 1.0])
    );
}

#[test]
fn structured_grid_and_points() {
    let t = tets(all_variants("sgrid"));
    assert_eq!(t.mesh.tets.len(), 10);
    assert!((volume(&t.mesh) - 3.0).abs() < 1e-12);
    let flow = t.mesh.cell_array("flow").unwrap();
    assert_eq!(flow.tuple(0), &[1.0, 2.0, 3.0]);
    assert_eq!(flow.tuple(9), &[4.0, 5.0, 6.0]);
    let t = tets(all_variants("spoints"));
    assert_eq!(t.mesh.tets.len(), 20);
    assert!((volume(&t.mesh) - 2.0).abs() < 1e-12);
    let b = t.mesh.bounds();
    assert_eq!(
        (b.min.to_array(), b.max.to_array()),
        ([1.0, 2.0, 3.0], [2.0, 3.0, 5.0])
    );
    let s = t.mesh.point_array("s").unwrap();
    assert_eq!(s.range(None), Some((-9.0, 8.0)));
}

fn parse(text: &[u8]) -> Result<CellSoup, mesh::MeshError> {
    parse_legacy(text, Path::new("bad.vtk"))
}

#[test]
fn errors_name_the_line_or_byte() {
    let e = parse(b"# vtk DataFile Version 2.0\nt\nASCII\nDATASET UNSTRUCTURED_GRID\nPOINTS 2 float\n0 0 0\n1 x 0\n")
        .unwrap_err();
    assert_eq!(e.location, Location::Line(7));
    assert!(e.to_string().starts_with("bad.vtk: line 7"), "{e}");
    // A count far beyond the file: no allocation, an error at the data.
    let text = b"# vtk DataFile Version 3.0\nt\nBINARY\nDATASET UNSTRUCTURED_GRID\nPOINTS 100000000000 float\n\0\0";
    let e = parse(text).unwrap_err();
    assert_eq!(e.location, Location::Byte(text.len() as u64 - 2));
    let e = parse(b"# vtk DataFile Version 2.0\nt\nASCII\nDATASET STRUCTURED_POINTS\nDIMENSIONS 100000 100000 100000\n")
        .unwrap_err();
    assert_eq!(e.location, Location::Line(5));
    for (text, what) in [
        (&b"# vtk DataFile Version 6.0\nt\nASCII\n"[..], "unsupported file version"),
        (b"# vtk DataFile Version 2.0\nt\nASCII\nDATASET IMAGE_DATA\n", "unsupported dataset type"),
        (b"# vtk DataFile Version 2.0\nt\nASCII\nDATASET POLYDATA\nPOINTS 1 bit\n", "bit arrays"),
        (b"# vtk DataFile Version 2.0\nt\nTEXT\n", "ASCII or BINARY"),
        (b"hello", "not a VTK legacy file"),
        (b"# vtk DataFile Version 2.0\nt\nASCII\nDATASET UNSTRUCTURED_GRID\nPOINTS 1 float\n0 0 0\nCELLS 1 5\n4 0 0 0 7\nCELL_TYPES 1\n10\n", ""),
    ] {
        let r = parse(text).and_then(|s| {
            tetrahedralize(s).map_err(|e| mesh::MeshError::new("bad.vtk", Location::None, e.to_string()))
        });
        let e = r.unwrap_err().to_string();
        assert!(e.contains(what), "{e}");
    }
}

#[test]
fn real_ascii_file_parses_with_its_lookup_table() {
    let p =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/vtk-small/tetraMesh.vtk");
    let s = read_legacy(&p).unwrap();
    assert_eq!(s.points.len(), 55);
    assert_eq!(s.point_arrays.len(), 1);
}
