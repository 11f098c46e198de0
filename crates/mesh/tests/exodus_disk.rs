//! The heated disk (`disk_out_ref.ex2`): counts, arrays and their ranges, checked against
//! figures computed independently from the netCDF bytes.

use std::path::{Path, PathBuf};

use mesh::exodus::{read_exodus, read_exodus_cells};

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
    let names: Vec<&str> = m.point_arrays.iter().map(|a| a.name.as_str()).collect();
    assert_eq!(
        names,
        ["Temp", "VX", "VY", "VZ", "Pres", "AsH3", "GaMe3", "CH4", "H2"]
    );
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
