//! A small Exodus II file written here by a test-only netCDF-3 writer (classic and 64-bit
//! offset): a hex, a wedge on top of it and a skipped QUAD4 block; two time steps of
//! separate nodal variables (`dispX/Y/Z` glommed into a vector) and element variables (one
//! pair glommed, one pair with different truth tables left as scalars); shares of it. Committed under `tests/fixtures/exodus/`
//! for the fuzz test.

use std::path::{Path, PathBuf};

use mesh::exodus::{read_exodus, read_exodus_cells};

/// A netCDF-3 variable: type code, dimension ids, text attributes, data (one entry per record
/// for record variables, one entry otherwise).
struct Var {
    name: &'static str,
    ty: u32,
    dims: Vec<usize>,
    attrs: Vec<(&'static str, &'static str)>,
    data: Vec<Vec<u8>>,
}

fn name(out: &mut Vec<u8>, s: &str) {
    out.extend((s.len() as u32).to_be_bytes());
    out.extend(s.as_bytes());
    pad(out);
}

fn pad(out: &mut Vec<u8>) {
    while !out.len().is_multiple_of(4) {
        out.push(0);
    }
}

/// Writes a netCDF-3 file; `dims` of length 0 is the record dimension.
fn netcdf(version: u8, dims: &[(&str, u32)], vars: &[Var], numrecs: u32) -> Vec<u8> {
    let offset_bytes = if version == 2 { 8 } else { 4 };
    let header = |begins: &[u64]| {
        let mut h = b"CDF".to_vec();
        h.push(version);
        h.extend(numrecs.to_be_bytes());
        h.extend(0x0Au32.to_be_bytes());
        h.extend((dims.len() as u32).to_be_bytes());
        for (n, len) in dims {
            name(&mut h, n);
            h.extend(len.to_be_bytes());
        }
        h.extend([0u8; 8]); // no global attributes
        h.extend(0x0Bu32.to_be_bytes());
        h.extend((vars.len() as u32).to_be_bytes());
        for (v, begin) in vars.iter().zip(begins) {
            name(&mut h, v.name);
            h.extend((v.dims.len() as u32).to_be_bytes());
            for d in &v.dims {
                h.extend((*d as u32).to_be_bytes());
            }
            if v.attrs.is_empty() {
                h.extend([0u8; 8]);
            } else {
                h.extend(0x0Cu32.to_be_bytes());
                h.extend((v.attrs.len() as u32).to_be_bytes());
                for (k, val) in &v.attrs {
                    name(&mut h, k);
                    h.extend(2u32.to_be_bytes());
                    name(&mut h, val);
                }
            }
            h.extend(v.ty.to_be_bytes());
            let vsize = v.data[0].len().div_ceil(4) * 4;
            h.extend((vsize as u32).to_be_bytes());
            if offset_bytes == 8 {
                h.extend(begin.to_be_bytes());
            } else {
                h.extend((*begin as u32).to_be_bytes());
            }
        }
        h
    };
    let is_rec = |v: &Var| v.dims.first().is_some_and(|&d| dims[d].1 == 0);
    let size = header(&vec![0; vars.len()]).len() as u64;
    let mut begins = vec![0u64; vars.len()];
    let mut at = size;
    for (i, v) in vars.iter().enumerate().filter(|(_, v)| !is_rec(v)) {
        begins[i] = at;
        at += v.data[0].len().div_ceil(4) as u64 * 4;
    }
    for (i, v) in vars.iter().enumerate().filter(|(_, v)| is_rec(v)) {
        begins[i] = at;
        at += v.data[0].len().div_ceil(4) as u64 * 4;
    }
    let mut out = header(&begins);
    for v in vars.iter().filter(|v| !is_rec(v)) {
        out.extend(&v.data[0]);
        pad(&mut out);
    }
    for r in 0..numrecs as usize {
        for v in vars.iter().filter(|v| is_rec(v)) {
            out.extend(&v.data[r]);
            pad(&mut out);
        }
    }
    out
}

fn f64s(v: impl IntoIterator<Item = f64>) -> Vec<u8> {
    v.into_iter().flat_map(f64::to_be_bytes).collect()
}
fn i32s(v: &[i32]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_be_bytes()).collect()
}
fn text(rows: &[&str], width: usize) -> Vec<u8> {
    rows.iter()
        .flat_map(|r| {
            let mut b = r.as_bytes().to_vec();
            b.resize(width, 0);
            b
        })
        .collect()
}

/// Node coordinates: the unit cube (Exodus hex order) and a triangle two units up.
const X: [f64; 11] = [0.0, 1.0, 1.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 1.0, 0.0];
const Y: [f64; 11] = [0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 1.0];
const Z: [f64; 11] = [0.0, 0.0, 0.0, 0.0, 1.0, 1.0, 1.0, 1.0, 2.0, 2.0, 2.0];

fn exodus(version: u8) -> Vec<u8> {
    let dims = [
        ("len_string", 33),
        ("time_step", 0),
        ("num_dim", 3),
        ("num_nodes", 11),
        ("num_el_blk", 3),
        ("num_el_in_blk1", 1),
        ("num_nod_per_el1", 8),
        ("num_el_in_blk2", 1),
        ("num_nod_per_el2", 6),
        ("num_el_in_blk3", 1),
        ("num_nod_per_el3", 4),
        ("num_nod_var", 5),
        ("num_elem_var", 5),
    ];
    let rec = |f: &dyn Fn(usize) -> Vec<u8>| (0..2).map(f).collect::<Vec<_>>();
    let vars = vec![
        Var {
            name: "coordx",
            ty: 6,
            dims: vec![3],
            attrs: vec![],
            data: vec![f64s(X)],
        },
        Var {
            name: "coordy",
            ty: 6,
            dims: vec![3],
            attrs: vec![],
            data: vec![f64s(Y)],
        },
        Var {
            name: "coordz",
            ty: 6,
            dims: vec![3],
            attrs: vec![],
            data: vec![f64s(Z)],
        },
        Var {
            name: "connect1",
            ty: 4,
            dims: vec![5, 6],
            attrs: vec![("elem_type", "HEX8")],
            data: vec![i32s(&[1, 2, 3, 4, 5, 6, 7, 8])],
        },
        // The wedge's bottom triangle is the cube's top (5, 6, 8), counterclockwise from above.
        Var {
            name: "connect2",
            ty: 4,
            dims: vec![7, 8],
            attrs: vec![("elem_type", "WEDGE6")],
            data: vec![i32s(&[5, 6, 8, 9, 10, 11])],
        },
        Var {
            name: "connect3",
            ty: 4,
            dims: vec![9, 10],
            attrs: vec![("elem_type", "QUAD4")],
            data: vec![i32s(&[1, 2, 3, 4])],
        },
        Var {
            name: "name_nod_var",
            ty: 2,
            dims: vec![11, 0],
            attrs: vec![],
            data: vec![text(&["temp", "pres", "dispX", "dispY", "dispZ"], 33)],
        },
        Var {
            name: "name_elem_var",
            ty: 2,
            dims: vec![12, 0],
            attrs: vec![],
            data: vec![text(&["stress", "SX", "SY", "qx", "qy"], 33)],
        },
        Var {
            name: "time_whole",
            ty: 6,
            dims: vec![1],
            attrs: vec![],
            data: rec(&|t| f64s([t as f64 * 0.5])),
        },
        Var {
            name: "vals_nod_var1",
            ty: 6,
            dims: vec![1, 3],
            attrs: vec![],
            data: rec(&|t| f64s((0..11).map(|n| n as f64 * 10.0 + t as f64))),
        },
        Var {
            name: "vals_nod_var2",
            ty: 6,
            dims: vec![1, 3],
            attrs: vec![],
            data: rec(&|_| f64s((0..11).map(|n| -(n as f64)))),
        },
        Var {
            name: "vals_nod_var3",
            ty: 6,
            dims: vec![1, 3],
            attrs: vec![],
            data: rec(&|_| f64s((0..11).map(|n| n as f64))),
        },
        Var {
            name: "vals_nod_var4",
            ty: 6,
            dims: vec![1, 3],
            attrs: vec![],
            data: rec(&|_| f64s((0..11).map(|n| 2.0 * n as f64))),
        },
        Var {
            name: "vals_nod_var5",
            ty: 6,
            dims: vec![1, 3],
            attrs: vec![],
            data: rec(&|t| f64s((0..11).map(|_| t as f64))),
        },
        Var {
            name: "vals_elem_var1eb1",
            ty: 6,
            dims: vec![1, 5],
            attrs: vec![],
            data: rec(&|t| f64s([100.0 + t as f64])),
        },
        Var {
            name: "vals_elem_var1eb2",
            ty: 6,
            dims: vec![1, 7],
            attrs: vec![],
            data: rec(&|t| f64s([200.0 + t as f64])),
        },
    ];
    // SX on both blocks, SY on the hex only (so they stay scalars); qx, qy on both (one vector).
    let elem = |name, dim, v: f64| Var {
        name,
        ty: 6,
        dims: vec![1, dim],
        attrs: vec![],
        data: rec(&|t| f64s([v + t as f64])),
    };
    let mut vars = vars;
    vars.extend([
        elem("vals_elem_var2eb1", 5, 1.0),
        elem("vals_elem_var2eb2", 7, 2.0),
        elem("vals_elem_var3eb1", 5, 3.0),
        elem("vals_elem_var4eb1", 5, 4.0),
        elem("vals_elem_var4eb2", 7, 5.0),
        elem("vals_elem_var5eb1", 5, 6.0),
        elem("vals_elem_var5eb2", 7, 7.0),
    ]);
    netcdf(version, &dims, &vars, 2)
}

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/exodus")
}

#[test]
fn committed_fixtures_match_the_writer() {
    for (file, version) in [("hex-wedge-classic.exo", 1), ("hex-wedge-64bit.e", 2)] {
        let bytes = exodus(version);
        let path = fixtures().join(file);
        if std::env::var_os("REGENERATE_FIXTURES").is_some() {
            std::fs::create_dir_all(fixtures()).unwrap();
            std::fs::write(&path, &bytes).unwrap();
        }
        assert!(bytes.len() <= 64 * 1024);
        assert_eq!(
            std::fs::read(&path).unwrap_or_default(),
            bytes,
            "{file} is stale: rerun with REGENERATE_FIXTURES=1"
        );
    }
}

#[test]
fn hex_and_wedge_at_both_time_steps_in_both_formats() {
    for file in ["hex-wedge-classic.exo", "hex-wedge-64bit.e"] {
        let path = fixtures().join(file);
        let c = read_exodus_cells(&path, 1).unwrap();
        assert_eq!(c.types, [12, 13], "{file}: the QUAD4 block is skipped");
        // Exodus wedge (5,6,8 | 9,10,11), 1-based, in VTK's order.
        assert_eq!(c.cell(1), [4, 7, 5, 8, 10, 9], "{file}");
        for t in 0..2 {
            let m = read_exodus(&path, t).unwrap();
            assert_eq!((m.points.len(), m.source_cells), (11, 2), "{file}");
            // Ids 0..8 put the top face's diagonal through node 4 (4-6) while the faces around
            // node 0 take 0-2, 0-5, 0-7: no inscribed tet, so 6 tets; the wedge gives 3.
            assert_eq!(m.tets.len(), 6 + 3, "{file}");
            let vol: Vec<f64> = (0..m.tets.len()).map(|i| m.tet_volume(i)).collect();
            assert!(vol.iter().all(|&v| v > 0.0), "{file}: {vol:?}");
            assert!((vol.iter().sum::<f64>() - 1.5).abs() < 1e-12, "{file}");
            let temp = m.point_array("temp").unwrap();
            assert_eq!(
                temp.values,
                (0..11)
                    .map(|n| n as f64 * 10.0 + t as f64)
                    .collect::<Vec<_>>()
            );
            assert_eq!(m.point_array("pres").unwrap().values[10], -10.0);
            let stress = &m.cell_array("stress").unwrap().values;
            let want: Vec<f64> = [100.0; 6]
                .into_iter()
                .chain([200.0; 3])
                .map(|v| v + t as f64)
                .collect();
            assert_eq!(stress, &want, "{file}");
            // dispX, dispY, dispZ glom into one vector "disp".
            let disp = m.point_array("disp").unwrap();
            assert_eq!(disp.components, 3);
            assert_eq!(disp.values[3 * 7..3 * 8], [7.0, 14.0, t as f64]);
            let names: Vec<&str> = m.cell_arrays.iter().map(|a| a.name.as_str()).collect();
            assert_eq!(names, ["stress", "SX", "SY", "q"], "{file}");
            let sy = &m.cell_array("SY").unwrap().values;
            assert_eq!(sy[0], 3.0 + t as f64);
            assert!(sy[6..].iter().all(|v| v.is_nan()), "no SY on the wedge");
            let q = m.cell_array("q").unwrap();
            assert_eq!(q.components, 2);
            let tt = t as f64;
            assert_eq!(q.values[..2], [4.0 + tt, 6.0 + tt]);
            assert_eq!(q.values[12..14], [5.0 + tt, 7.0 + tt]);
        }
        let e = read_exodus(&path, 2).unwrap_err().to_string();
        assert!(
            e.contains(file) && e.contains("time step 2 out of range: the file has 2"),
            "{e}"
        );
    }
}

fn tmp(name: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("exodus_small");
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

#[test]
fn hdf5_and_cdf5_name_the_nccopy_workaround() {
    for (name, magic) in [
        ("h5.exo", &b"\x89HDF\r\n\x1a\n"[..]),
        ("cdf5.e", b"CDF\x05\0\0\0\0"),
    ] {
        let path = tmp(name);
        std::fs::write(&path, magic).unwrap();
        let e = read_exodus(&path, 0).unwrap_err().to_string();
        assert!(
            e.contains(name) && e.contains("nccopy -k classic IN OUT"),
            "{e}"
        );
    }
}

#[test]
fn truncated_data_is_an_error_naming_the_variable() {
    let bytes = exodus(1);
    let path = tmp("short.exo");
    std::fs::write(&path, &bytes[..bytes.len() - 8]).unwrap();
    let e = read_exodus(&path, 0).unwrap_err().to_string();
    assert!(
        e.contains("short.exo")
            && e.contains("variable vals_elem_var5eb2")
            && e.contains("past the end"),
        "{e}"
    );
}

#[test]
fn two_shares_split_hex_and_wedge() {
    let path = fixtures().join("hex-wedge-classic.exo");
    let a = mesh::exodus::read_exodus_share_cells(&path, 1, 0, 2).unwrap();
    let b = mesh::exodus::read_exodus_share_cells(&path, 1, 1, 2).unwrap();
    assert_eq!(
        (a.types.as_slice(), b.types.as_slice()),
        (&[12u8][..], &[13u8][..])
    );
    // The hex uses nodes 0..8, the wedge 4, 5, 7, 8, 9, 10 (VTK order 4 7 5 8 10 9):
    // renumbered in id order.
    assert_eq!((a.points.len(), b.points.len()), (8, 6));
    assert_eq!(b.cell(0), [0, 2, 1, 3, 5, 4]);
    assert_eq!(b.points[0], geom::DVec3::new(0.0, 0.0, 1.0));
    let temp = |c: &mesh::xml::Cells| c.point_arrays[0].values.clone();
    assert_eq!(temp(&b), [41.0, 51.0, 71.0, 81.0, 91.0, 101.0]);
    assert_eq!(
        temp(&a),
        (0..8).map(|n| n as f64 * 10.0 + 1.0).collect::<Vec<_>>()
    );
    assert_eq!(b.cell_arrays[0].values, [201.0]);
}
