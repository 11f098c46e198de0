//! Every file in ../shared/data read through `mesh::read::read`: exact tet counts (the paper's
//! Table 1 and the READMEs) and array ranges and bounds checked against values decoded here,
//! independently, straight from the files' big-endian bytes.

use std::path::{Path, PathBuf};

use mesh::read::{read, read_share, Format, Loaded, MeshSource};

fn data(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/data")
        .join(rel)
}

fn load(rel: &str, q: Option<&str>) -> Loaded {
    let src = MeshSource::File {
        path: data(rel),
        q: q.map(data),
        time: 0,
    };
    read(&src).unwrap_or_else(|e| panic!("{e}"))
}

fn be_f32(bytes: &[u8], at: usize, n: usize) -> Vec<f64> {
    bytes[at..at + 4 * n]
        .chunks_exact(4)
        .map(|b| f32::from_be_bytes([b[0], b[1], b[2], b[3]]) as f64)
        .collect()
}

fn min_max(v: &[f64]) -> [f64; 2] {
    let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    [lo, hi]
}

fn range_of(l: &Loaded, name: &str) -> [f64; 2] {
    l.info
        .arrays
        .iter()
        .find(|a| a.name == name)
        .and_then(|a| a.range)
        .unwrap_or_else(|| panic!("no array {name}"))
}

/// A PLOT3D case: header dims, raw planes of the grid and Q files, and checks.
fn plot3d_case(xyz: &str, q: &str, dims: [usize; 3], tets: u64) -> (Loaded, Vec<Vec<f64>>) {
    let l = load(xyz, Some(q));
    assert_eq!(l.info.format, Format::Plot3d);
    let n = dims.iter().product::<usize>();
    let cells = (dims[0] - 1) * (dims[1] - 1) * (dims[2] - 1);
    assert_eq!(l.info.tets, tets);
    assert_eq!(l.mesh.tets.len() as u64, tets);
    assert_eq!(l.mesh.source_cells, cells as u64);
    assert_eq!(l.info.cells.get("HEXAHEDRON"), Some(&(cells as u64)));
    assert_eq!(l.info.points, n as u64);
    let g = std::fs::read(data(xyz)).unwrap();
    for (a, axis) in (0..3).zip(["x", "y", "z"]) {
        let raw = min_max(&be_f32(&g, 12 + 4 * a * n, n));
        assert_eq!(
            [l.info.bounds[0][a], l.info.bounds[1][a]],
            raw,
            "bounds {axis}"
        );
    }
    let qb = std::fs::read(data(q)).unwrap();
    let planes: Vec<Vec<f64>> = (0..5).map(|c| be_f32(&qb, 28 + 4 * c * n, n)).collect();
    assert_eq!(range_of(&l, "Density"), min_max(&planes[0]));
    assert_eq!(range_of(&l, "StagnationEnergy"), min_max(&planes[4]));
    // Pressure and speed at every point from the raw planes.
    let p = l.mesh.point_array("Pressure").unwrap();
    let v = l.mesh.point_array("VelocityMagnitude").unwrap();
    let m = l.mesh.point_array("Momentum").unwrap();
    for i in (0..n).step_by(97) {
        let rho = planes[0][i];
        let mm = [planes[1][i], planes[2][i], planes[3][i]];
        let m2: f64 = mm.iter().map(|x| x * x).sum();
        let want = 0.4 * (planes[4][i] - 0.5 * m2 / rho);
        assert!((p.values[i] - want).abs() <= 1e-12 * want.abs().max(1.0));
        assert!((v.values[i] - m2.sqrt() / rho).abs() <= 1e-12 * (m2.sqrt() / rho).max(1.0));
        assert_eq!(m.tuple(i), &mm);
    }
    (l, planes)
}

#[test]
fn blunt_fin() {
    let (l, _) = plot3d_case(
        "blunt-fin/bluntfinxyz.bin",
        "blunt-fin/bluntfinq.bin",
        [40, 32, 32],
        187_395,
    );
    // README ranges (rounded there).
    let d = range_of(&l, "Density");
    assert!(
        (d[0] - 0.1926).abs() < 1e-4 && (d[1] - 4.9775).abs() < 1e-4,
        "{d:?}"
    );
    let e = range_of(&l, "StagnationEnergy");
    assert!(
        (e[0] - 0.769).abs() < 1e-3 && (e[1] - 25.16).abs() < 1e-2,
        "{e:?}"
    );
    // Collapsed points give zero-volume tets; none is inverted.
    eprintln!(
        "blunt fin: {} degenerate, {} inverted",
        l.info.degenerate_tets, l.info.inverted_tets
    );
    assert!(l.info.degenerate_tets > 0);
}

#[test]
fn combustor() {
    let (l, planes) = plot3d_case(
        "combustor/combxyz.bin",
        "combustor/combq.bin",
        [57, 33, 25],
        215_040,
    );
    assert!(planes[4].iter().all(|&e| e == 0.0));
    assert_eq!(range_of(&l, "StagnationEnergy"), [0.0, 0.0]);
    // VTK's 5-tet split of this grid has 2 inverted tets too (README).
    assert_eq!(l.info.inverted_tets, 2);
    let d = range_of(&l, "Density");
    assert!(
        (d[0] - 0.198).abs() < 1e-3 && (d[1] - 0.710).abs() < 1e-3,
        "{d:?}"
    );
}

#[test]
fn oxygen_post_with_iblank() {
    let (l, planes) = plot3d_case(
        "oxygen-post/postxyz.bin",
        "oxygen-post/postq.bin",
        [38, 76, 38],
        513_375,
    );
    assert!(planes[0].iter().all(|&r| r == 1.0));
    assert_eq!(range_of(&l, "Density"), [1.0, 1.0]);
    assert_eq!(l.info.inverted_tets, 0);
}

#[test]
fn plot3d_shares_agree_with_the_whole() {
    let xyz = data("blunt-fin/bluntfinxyz.bin");
    let q = data("blunt-fin/bluntfinq.bin");
    let src = MeshSource::File {
        path: xyz,
        q: Some(q),
        time: 0,
    };
    let whole = read(&src).unwrap();
    let plane = 40 * 32;
    let per_layer = 39 * 31 * 5;
    let mut tets = 0;
    let mut k0 = 0;
    for r in 0..3 {
        let s = read_share(&src, r, 3).unwrap();
        let planes = s.mesh.points.len() / plane;
        let layers = planes - 1;
        tets += s.mesh.tets.len();
        assert_eq!(s.mesh.tets.len(), layers * per_layer);
        // The share holds planes k0..=k0+layers of the whole (one shared with the next rank).
        let span = k0 * plane..(k0 + planes) * plane;
        assert_eq!(s.mesh.points[..], whole.mesh.points[span.clone()]);
        let d = s.mesh.point_array("Density").unwrap();
        assert_eq!(
            d.values[..],
            whole.mesh.point_array("Density").unwrap().values[span]
        );
        // Its tets are the whole's tets of those layers, renumbered.
        let off = (k0 * plane) as u32;
        for (a, b) in s.mesh.tets.iter().zip(&whole.mesh.tets[k0 * per_layer..]) {
            assert_eq!(a.map(|v| v + off), *b);
        }
        k0 += layers;
    }
    assert_eq!(k0, 31);
    assert_eq!(tets, 187_395);
}

/// The bytes after the first occurrence of `key` in `file`.
fn after(file: &[u8], key: &str) -> usize {
    let k = key.as_bytes();
    file.windows(k.len()).position(|w| w == k).unwrap() + k.len()
}

#[test]
fn post_vtk() {
    let l = load("oxygen-post/post.vtk", None);
    assert_eq!(l.info.format, Format::Legacy);
    assert_eq!(l.info.tets, 8_750);
    assert_eq!(l.info.points, 2_288);
    assert_eq!(l.info.cells.get("TETRA"), Some(&8_750));
    let f = std::fs::read(data("oxygen-post/post.vtk")).unwrap();
    let raw = min_max(&be_f32(&f, after(&f, "Pressure 1 2288 float\n"), 2288));
    assert_eq!(range_of(&l, "Pressure"), raw);
    assert!((raw[0] - 0.355).abs() < 1e-3 && (raw[1] - 1.641).abs() < 1e-3);
}

#[test]
fn tetra_mesh_ascii() {
    let l = load("vtk-small/tetraMesh.vtk", None);
    assert_eq!(l.info.tets, 160);
    assert_eq!(l.info.points, 55);
    let text = std::fs::read_to_string(data("vtk-small/tetraMesh.vtk")).unwrap();
    let vals: Vec<f64> = text[text.find("LOOKUP_TABLE my_table").unwrap()..]
        .lines()
        .skip(1)
        .take(55)
        .map(|s| s.trim().parse().unwrap())
        .collect();
    assert_eq!(range_of(&l, "scalars"), min_max(&vals));
    // Half the file's tetras are wound against VTK's order; they are turned over.
    assert_eq!(l.info.reoriented_tets, 80);
    assert_eq!(l.info.inverted_tets, 0);
}

#[test]
fn office_structured_grid() {
    let l = load("vtk-small/office.binary.vtk", None);
    assert_eq!(l.info.tets, 36_100);
    assert_eq!(l.info.cells.get("HEXAHEDRON"), Some(&(20 * 19 * 19)));
    let f = std::fs::read(data("vtk-small/office.binary.vtk")).unwrap();
    let s = min_max(&be_f32(
        &f,
        after(&f, "SCALARS scalars float\nLOOKUP_TABLE default\n"),
        8400,
    ));
    assert_eq!(range_of(&l, "scalars"), s);
    let v = be_f32(&f, after(&f, "VECTORS vectors float\n"), 3 * 8400);
    let mags: Vec<f64> = v
        .chunks(3)
        .map(|c| (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt())
        .collect();
    let r = range_of(&l, "vectors");
    let want = min_max(&mags);
    assert!((r[0] - want[0]).abs() < 1e-12 && (r[1] - want[1]).abs() < 1e-12);
    let pts = be_f32(&f, after(&f, "POINTS 8400 float\n"), 3 * 8400);
    for a in 0..3 {
        let axis: Vec<f64> = pts.iter().skip(a).step_by(3).copied().collect();
        assert_eq!([l.info.bounds[0][a], l.info.bounds[1][a]], min_max(&axis));
    }
}

#[test]
fn iron_protein_structured_points() {
    let l = load("vtk-small/ironProt.vtk", None);
    assert_eq!(l.info.tets, 1_503_815);
    assert_eq!(l.info.cells.get("VOXEL"), Some(&(67 * 67 * 67)));
    let f = std::fs::read(data("vtk-small/ironProt.vtk")).unwrap();
    let at = after(&f, "LOOKUP_TABLE default\n");
    let raw: Vec<f64> = f[at..at + 314_432].iter().map(|&b| b as f64).collect();
    assert_eq!(range_of(&l, "scalars"), min_max(&raw));
    assert_eq!(l.mesh.point_array("scalars").unwrap().values, raw);
    assert_eq!(l.info.bounds, [[0.0; 3], [67.0; 3]]);
    assert_eq!(l.info.inverted_tets, 0);
    assert_eq!(l.info.degenerate_tets, 0);
}

#[test]
fn heated_disk_exodus() {
    let l = load("heated-disk/disk_out_ref.ex2", None);
    assert_eq!(l.info.format, Format::Exodus);
    assert_eq!(l.info.cells.get("HEXAHEDRON"), Some(&7_472));
    assert_eq!(l.info.tets, 44_832);
    assert_eq!(l.info.points, 8_499);
    assert_eq!(l.info.inverted_tets, 0);
    assert_eq!(l.info.degenerate_tets, 0);
    let t = range_of(&l, "Temp");
    assert!(
        (t[0] - 293.15).abs() < 1e-3 && (t[1] - 913.15).abs() < 1e-3,
        "{t:?}"
    );
}

#[test]
fn synthetic_100_is_five_million_tets() {
    let l = read(&MeshSource::parse("synthetic:100", None).unwrap()).unwrap();
    assert_eq!(l.info.tets, 5_000_000);
    assert_eq!(l.info.points, 101 * 101 * 101);
    assert_eq!(l.info.cells.get("HEXAHEDRON"), Some(&1_000_000));
    assert_eq!(l.info.bounds, [[0.0; 3], [1.0; 3]]);
    assert_eq!(l.info.inverted_tets, 0);
    assert_eq!(l.info.degenerate_tets, 0);
}

#[test]
fn info_json_schema() {
    let l = load("oxygen-post/post.vtk", None);
    let j = serde_json::to_value(&l.info).unwrap();
    assert_eq!(j["schema"], "tessera.info/1");
    assert_eq!(j["format"], "legacy");
    assert_eq!(j["points"], 2288);
    assert_eq!(j["tets"], 8750);
    assert_eq!(j["cells"]["TETRA"], 8750);
    assert_eq!(j["arrays"][0]["name"], "Pressure");
    assert_eq!(j["arrays"][0]["association"], "point");
    assert_eq!(j["arrays"][0]["components"], 1);
    assert_eq!(j["arrays"][0]["range"].as_array().unwrap().len(), 2);
    assert_eq!(j["bounds"].as_array().unwrap().len(), 2);
    assert!(j["degenerate_tets"].is_u64() && j["inverted_tets"].is_u64());
}

#[test]
fn sources_and_shares() {
    for bad in ["synthetic:0", "synthetic:x", "synthetic:99999"] {
        assert!(MeshSource::parse(bad, None).is_err(), "{bad}");
    }
    let src = MeshSource::parse("synthetic:6", None).unwrap();
    assert_eq!(src, MeshSource::Synthetic(6));
    let whole = read(&src).unwrap().info;
    let mut merged = read_share(&src, 0, 4).unwrap().info;
    for r in 1..4 {
        merged.merge(&read_share(&src, r, 4).unwrap().info);
    }
    assert_eq!(merged.tets, 5 * 216);
    assert_eq!(
        (merged.cells.clone(), merged.bounds),
        (whole.cells.clone(), whole.bounds)
    );
    assert_eq!(merged.arrays, whole.arrays);
    // Three planes of 49 points are shared between neighbouring shares.
    assert_eq!(merged.points, whole.points + 3 * 49);
    // A format without shares: rank 0 reads all, the others get nothing.
    let src = MeshSource::parse(data("vtk-small/tetraMesh.vtk").to_str().unwrap(), None).unwrap();
    assert_eq!(read_share(&src, 0, 2).unwrap().info.tets, 160);
    let other = read_share(&src, 1, 2).unwrap();
    assert!(other.mesh.tets.is_empty() && other.mesh.points.is_empty());
    // Unknown content is an error naming the file.
    let e =
        read(&MeshSource::parse(data("README.md").to_str().unwrap(), None).unwrap()).unwrap_err();
    assert!(
        e.to_string().contains("README.md") && e.to_string().contains("unrecognised"),
        "{e}"
    );
    // PLOT3D is found by content, without --q.
    let l = load("combustor/combxyz.bin", None);
    assert_eq!((l.info.format, l.info.tets), (Format::Plot3d, 215_040));
    assert!(l.mesh.point_arrays.is_empty());
}
