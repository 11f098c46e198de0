//! PLOT3D reader: every layout (f32/f64, both byte orders, IBLANK or not, Fortran record
//! markers or not, grid-count prefix or not, trailing bytes) written here is detected and read
//! to the same grid and derived fields; shares agree with the whole.

use std::path::Path;

use mesh::plot3d::{detect_grid, parse_plot3d, Mem};
use mesh::tetra::{tetrahedralize, CellSoup, Topology};

mod plot3d_writer;

use plot3d_writer::{all_variants, coord, qval, write_grid, write_q, Variant, BLANKED, DIMS};

fn n() -> usize {
    DIMS.iter().product()
}

fn names() -> (&'static Path, &'static Path) {
    (Path::new("g.xyz"), Path::new("g.q"))
}

fn read(g: &[u8], q: &[u8], rank: usize, size: usize) -> CellSoup {
    parse_plot3d(g, Some(q), names(), rank, size).unwrap()
}

#[test]
fn every_layout_is_detected_and_read_alike() {
    let reference = read(
        &write_grid(all_variants()[0]),
        &write_q(all_variants()[0]),
        0,
        1,
    );
    assert_eq!(reference.points.len(), n());
    for (p, x) in reference.points.iter().enumerate() {
        assert_eq!(x.to_array(), [coord(p, 0), coord(p, 1), coord(p, 2)]);
    }
    for v in all_variants() {
        let g = write_grid(v);
        let layout = detect_grid(&Mem(&g)).unwrap_or_else(|| panic!("{v:?} not detected"));
        assert_eq!(layout.dims, DIMS);
        assert_eq!(layout.precision, if v.f64 { 8 } else { 4 }, "{v:?}");
        assert_eq!(
            (layout.big_endian, layout.iblank, layout.record_markers),
            (v.big, v.iblank, v.markers)
        );
        // Mixed precision between grid and solution is allowed too.
        let qv = Variant { f64: !v.f64, ..v };
        for q in [write_q(v), write_q(qv)] {
            let mut s = read(&g, &q, 0, 1);
            if let Topology::Structured { blank, .. } = &mut s.topology {
                // Only the IBLANK 0 point is blanked.
                let want: Vec<bool> = if v.iblank {
                    (0..n()).map(|p| p == BLANKED).collect()
                } else {
                    Vec::new()
                };
                assert_eq!(*blank, want);
                blank.clear();
            }
            assert_eq!(s, reference, "{v:?}");
        }
    }
}

#[test]
fn derived_fields() {
    let v = all_variants()[3];
    let t = tetrahedralize(read(&write_grid(v), &write_q(v), 0, 1)).unwrap();
    let m = &t.mesh;
    assert_eq!(m.tets.len(), 5 * 3 * 2 * 4);
    let get = |name: &str| m.point_array(name).unwrap();
    for p in 0..n() {
        let rho = qval(p, 0);
        let mom = [qval(p, 1), qval(p, 2), qval(p, 3)];
        let m2: f64 = mom.iter().map(|x| x * x).sum();
        assert_eq!(get("Density").values[p], rho);
        assert_eq!(get("Momentum").tuple(p), &mom);
        assert_eq!(get("StagnationEnergy").values[p], qval(p, 4));
        let pressure = 0.4 * (qval(p, 4) - 0.5 * m2 / rho);
        assert!((get("Pressure").values[p] - pressure).abs() < 1e-12 * pressure.abs());
        assert!((get("VelocityMagnitude").values[p] - m2.sqrt() / rho).abs() < 1e-12);
    }
}

#[test]
fn shares_cover_the_grid_once() {
    let v = all_variants()[9];
    let (g, q) = (write_grid(v), write_q(v));
    let whole = tetrahedralize(read(&g, &q, 0, 1)).unwrap().mesh;
    let plane = DIMS[0] * DIMS[1];
    for size in 1..=6 {
        let mut k0 = 0;
        let mut tets = 0;
        for r in 0..size {
            let s = tetrahedralize(read(&g, &q, r, size)).unwrap().mesh;
            tets += s.tets.len();
            if s.points.is_empty() {
                continue;
            }
            let planes = s.points.len() / plane;
            assert_eq!(
                s.points[..],
                whole.points[k0 * plane..(k0 + planes) * plane]
            );
            let off = (k0 * plane) as u32;
            let first = k0 * 5 * 3 * 2;
            for (a, b) in s.tets.iter().zip(&whole.tets[first..]) {
                assert_eq!(a.map(|x| x + off), *b);
            }
            k0 += planes - 1;
        }
        assert_eq!(k0, DIMS[2] - 1, "size {size}");
        assert_eq!(tets, whole.tets.len());
    }
}

#[test]
fn bad_files_are_errors() {
    let v = all_variants()[0];
    let g = write_grid(v);
    let q = write_q(v);
    // Truncated grid, solution of another size, garbage.
    assert!(parse_plot3d(&g[..g.len() - 10], None, names(), 0, 1).is_err());
    let mut q2 = q.clone();
    q2[3] = 9;
    let e = parse_plot3d(&g, Some(&q2), names(), 0, 1).unwrap_err();
    assert!(e.to_string().starts_with("g.q: byte 0"), "{e}");
    assert!(parse_plot3d(b"not a grid at all", None, names(), 0, 1).is_err());
    // Without a solution: points only.
    let s = parse_plot3d(&g, None, names(), 0, 1).unwrap();
    assert!(s.point_arrays.is_empty());
}

#[test]
fn iblank_zero_removes_the_cells_around_the_hole() {
    let v = all_variants()[4 + 8];
    assert!(v.iblank);
    let t = tetrahedralize(read(&write_grid(v), &write_q(v), 0, 1)).unwrap();
    // Point (1, 1, 0) is a corner of 4 hexes of the bottom layer; 24 hexes in all.
    assert_eq!(t.mesh.tets.len(), 5 * (24 - 4));
    assert_eq!(t.mesh.source_cells, 24);
    assert!(t.mesh.tets.iter().all(|t| !t.contains(&(BLANKED as u32))));
}
