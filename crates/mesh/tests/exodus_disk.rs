//! The heated disk (`disk_out_ref.ex2`): counts, arrays and their ranges, checked against
//! figures computed independently from the netCDF bytes.

use std::path::{Path, PathBuf};

use mesh::exodus::{read_exodus, read_exodus_cells, read_exodus_share_cells};

fn disk() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/heated-disk/disk_out_ref.ex2")
}

/// Finds `name`'s data offset by scanning the header for the variable name followed by its
/// dims, attributes, type, vsize and begin: an independent, naive reading of netCDF classic.
fn var_begin(data: &[u8], name: &str) -> usize {
    let mut key = (name.len() as u32).to_be_bytes().to_vec();
    key.extend_from_slice(name.as_bytes());
    while !key.len().is_multiple_of(4) {
        key.push(0);
    }
    // The last occurrence is the variable (the first may be an attribute value or a dim name).
    let at = data
        .windows(key.len())
        .rposition(|w| w == key.as_slice())
        .expect("variable in header");
    let mut p = at + key.len();
    let word = |p: usize| u32::from_be_bytes(data[p..p + 4].try_into().unwrap()) as usize;
    let ndims = word(p);
    p += 4 + 4 * ndims;
    // Attributes: tag, count, then name/type/len/values each.
    if word(p) == 0x0C {
        let n = word(p + 4);
        p += 8;
        for _ in 0..n {
            let len = word(p);
            p += 4 + len.div_ceil(4) * 4;
            let ty = word(p);
            let count = word(p + 4);
            let size = [0, 1, 1, 2, 4, 4, 8][ty];
            p += 8 + (count * size).div_ceil(4) * 4;
        }
    } else {
        p += 8;
    }
    word(p + 8)
}

#[test]
fn heated_disk_counts_and_temp_range() {
    let path = disk();
    let m = read_exodus(&path, 0).expect("read heated disk");
    assert_eq!(m.points.len(), 8499);
    assert_eq!(m.source_cells, 7472);
    assert_eq!(m.tets.len(), 44_832);
    // VX, VY, VZ glom into V, as ParaView's Exodus reader names them.
    let names: Vec<&str> = m.point_arrays.iter().map(|a| a.name.as_str()).collect();
    assert_eq!(names, ["Temp", "V", "Pres", "AsH3", "GaMe3", "CH4", "H2"]);
    assert!(m
        .tets
        .iter()
        .all(|t| t.iter().all(|&i| (i as usize) < 8499)));
    assert!(
        (0..m.tets.len()).all(|t| m.tet_volume(t) > 0.0),
        "inverted tets"
    );

    // Temp is the first nodal variable of vals_nod_var(time, var, node): float32 big-endian.
    let data = std::fs::read(&path).unwrap();
    let begin = var_begin(&data, "vals_nod_var");
    let temp: Vec<f64> = data[begin..begin + 4 * 8499]
        .chunks(4)
        .map(|c| f32::from_be_bytes(c.try_into().unwrap()) as f64)
        .collect();
    let lo = temp.iter().cloned().fold(f64::INFINITY, f64::min);
    let hi = temp.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    assert!(
        (lo - 293.15).abs() < 1e-3 && (hi - 913.15).abs() < 1e-3,
        "{lo} {hi}"
    );
    let read = m.point_array("Temp").unwrap();
    assert_eq!(read.values, temp);
    assert_eq!(read.range(None), Some((lo, hi)));

    // Bounds from the README.
    let b = m.bounds();
    assert!((b.min.x + 5.75).abs() < 1e-4 && (b.max.x - 5.75).abs() < 1e-4);
    assert!((b.min.z + 10.0).abs() < 1e-4 && (b.max.z - 10.16).abs() < 1e-4);
}

#[test]
fn heated_disk_cells_are_hexes_in_file_order() {
    let path = disk();
    let c = read_exodus_cells(&path, 0).unwrap();
    assert_eq!(c.len(), 7472);
    assert!(c.types.iter().all(|&t| t == mesh::tetra::VTK_HEXAHEDRON));
    // connect1 holds 1-based ids as big-endian int32.
    let data = std::fs::read(&path).unwrap();
    let begin = var_begin(&data, "connect1");
    let first: Vec<u32> = data[begin..begin + 32]
        .chunks(4)
        .map(|w| i32::from_be_bytes(w.try_into().unwrap()) as u32 - 1)
        .collect();
    assert_eq!(c.cell(0), first.as_slice());
}

#[test]
fn time_step_out_of_range_is_an_error() {
    let e = read_exodus(disk(), 1).unwrap_err().to_string();
    assert!(e.contains("time step 1 out of range"), "{e}");
    assert!(e.contains("disk_out_ref.ex2"), "{e}");
}

/// Nodal variable `k` (0-based) of `vals_nod_var(time, var, node)`, straight from the bytes.
fn nodal_from_bytes(data: &[u8], k: usize) -> Vec<f64> {
    let begin = var_begin(data, "vals_nod_var") + k * 4 * 8499;
    data[begin..begin + 4 * 8499]
        .chunks(4)
        .map(|c| f32::from_be_bytes(c.try_into().unwrap()) as f64)
        .collect()
}

#[test]
fn velocity_is_one_vector_of_vx_vy_vz() {
    let path = disk();
    let m = read_exodus(&path, 0).unwrap();
    let v = m.point_array("V").expect("V");
    assert_eq!((v.components, v.len()), (3, 8499));
    let data = std::fs::read(&path).unwrap();
    // Variables 1, 2, 3 of the file are VX, VY, VZ.
    let comps: Vec<Vec<f64>> = (1..4).map(|k| nodal_from_bytes(&data, k)).collect();
    for (i, tuple) in v.values.chunks(3).enumerate() {
        let want = [comps[0][i], comps[1][i], comps[2][i]];
        assert_eq!(tuple, want, "node {i}");
    }
    assert!(comps.iter().all(|c| c.iter().any(|&x| x != 0.0)));
    assert_eq!(
        m.point_array("Pres").unwrap().values,
        nodal_from_bytes(&data, 4)
    );
}

#[test]
fn shares_hold_every_element_once_with_the_same_tets_and_values() {
    let path = disk();
    let whole = read_exodus_cells(&path, 0).unwrap();
    let whole_mesh = mesh::exodus::read_exodus(&path, 0).unwrap();
    // Points by their coordinates (the disk has no duplicate points).
    let key = |p: geom::DVec3| [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()];
    let global: std::collections::HashMap<_, u32> = whole
        .points
        .iter()
        .enumerate()
        .map(|(i, &p)| (key(p), i as u32))
        .collect();
    assert_eq!(global.len(), 8499);
    for size in [2usize, 3, 5] {
        let mut cells = 0;
        let mut tets: Vec<[u32; 4]> = Vec::new();
        for rank in 0..size {
            let c = read_exodus_share_cells(&path, 0, rank, size).unwrap();
            let (lo, hi) = (7472 * rank / size, 7472 * (rank + 1) / size);
            assert!(c.len().abs_diff(hi - lo) <= 1, "{rank}/{size}: {}", c.len());
            // Only the nodes the share's elements use, all of them used.
            let mut used = vec![false; c.points.len()];
            c.connectivity.iter().for_each(|&i| used[i as usize] = true);
            assert!(used.iter().all(|&u| u), "{rank}/{size}: an unused point");
            let to_global: Vec<u32> = c.points.iter().map(|&p| global[&key(p)]).collect();
            // Local numbering follows the global ids, so the hex diagonals agree.
            assert!(to_global.windows(2).all(|w| w[0] < w[1]));
            for i in 0..c.len() {
                let g: Vec<u32> = c.cell(i).iter().map(|&l| to_global[l as usize]).collect();
                assert_eq!(g, whole.cell(cells + i), "{rank}/{size} cell {i}");
            }
            cells += c.len();
            // Arrays on the share's points equal the whole read's at the same points.
            let names: Vec<&str> = c.point_arrays.iter().map(|a| a.name.as_str()).collect();
            assert_eq!(names, ["Temp", "V", "Pres", "AsH3", "GaMe3", "CH4", "H2"]);
            for (a, w) in c.point_arrays.iter().zip(&whole.point_arrays) {
                let k = a.components;
                for (l, &g) in to_global.iter().enumerate() {
                    let g = g as usize;
                    assert_eq!(a.values[l * k..l * k + k], w.values[g * k..g * k + k]);
                }
            }
            let m = mesh::xml::cells::tetrahedralize(&path, c).unwrap();
            tets.extend(
                m.tets
                    .iter()
                    .map(|t| t.map(|l| to_global_of(&m, &global, l))),
            );
        }
        assert_eq!(cells, 7472, "P={size}");
        assert_eq!(
            tets, whole_mesh.tets,
            "P={size}: the shares' tets are the whole's"
        );
    }
}

/// The global id of local point `l` of a share's mesh, by its coordinates.
fn to_global_of(
    m: &mesh::TetMesh,
    global: &std::collections::HashMap<[u64; 3], u32>,
    l: u32,
) -> u32 {
    let p = m.points[l as usize];
    global[&[p.x.to_bits(), p.y.to_bits(), p.z.to_bits()]]
}

#[test]
fn a_share_past_the_elements_is_empty() {
    let c = read_exodus_share_cells(disk(), 0, 7472, 7473).unwrap();
    assert_eq!((c.len(), c.points.len()), (0, 0));
    assert_eq!(c.point_arrays.len(), 7);
    assert!(c.point_arrays.iter().all(|a| a.values.is_empty()));
}

#[test]
fn read_share_splits_the_disk_between_ranks() {
    use mesh::read::{read, read_share, MeshSource};
    let src = MeshSource::parse(&disk().to_string_lossy(), None).unwrap();
    let whole = read(&src).unwrap().info;
    let mut merged: Option<mesh::read::Info> = None;
    for rank in 0..3 {
        let share = read_share(&src, rank, 3).unwrap();
        assert!(share.mesh.tets.len() > 14_000, "rank {rank} read its part");
        match &mut merged {
            None => merged = Some(share.info),
            Some(m) => m.merge(&share.info),
        }
    }
    let m = merged.unwrap();
    assert_eq!(m.tets, 44_832);
    assert_eq!(m.cells["HEXAHEDRON"], 7472);
    assert_eq!((m.bounds, m.inverted_tets), (whole.bounds, 0));
    let range =
        |i: &mesh::read::Info, name: &str| i.arrays.iter().find(|a| a.name == name).unwrap().range;
    for name in ["Temp", "V", "Pres"] {
        assert_eq!(range(&m, name), range(&whole, name), "{name}");
    }
}
