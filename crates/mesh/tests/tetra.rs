//! Tetrahedralization: conformity (every interior face in exactly two tets, every other face on
//! the domain boundary), volume conservation and orientation, on structured grids and on
//! unstructured hexes, wedges and pyramids with shuffled node ids.

use std::collections::HashMap;

use geom::DVec3;
use mesh::tetra::{
    tetrahedralize, CellSoup, Topology, VTK_HEXAHEDRON, VTK_PYRAMID, VTK_TETRA, VTK_TRIANGLE,
    VTK_VOXEL, VTK_WEDGE,
};
use mesh::{DataArray, TetMesh};
use proptest::prelude::*;

/// Checks conformity of a mesh filling the box [0, size]: faces shared by at most two tets, and
/// faces used once lie on the box's boundary. Returns the number of interior faces.
fn check_conforming(m: &TetMesh, size: DVec3) -> usize {
    let mut faces: HashMap<[u32; 3], u32> = HashMap::new();
    for t in &m.tets {
        for skip in 0..4 {
            let mut f = [0u32; 3];
            let mut q = 0;
            for (v, &id) in t.iter().enumerate() {
                if v != skip {
                    f[q] = id;
                    q += 1;
                }
            }
            f.sort_unstable();
            *faces.entry(f).or_insert(0) += 1;
        }
    }
    let mut interior = 0;
    for (f, n) in &faces {
        assert!(*n <= 2, "face {f:?} in {n} tets");
        if *n == 1 {
            let p = f.map(|i| m.points[i as usize]);
            let on = (0..3).any(|a| {
                let lo = p.iter().all(|v| v[a].abs() < 1e-12);
                let hi = p.iter().all(|v| (v[a] - size[a]).abs() < 1e-12);
                lo || hi
            });
            assert!(on, "face {f:?} used once but not on the boundary: {p:?}");
        } else {
            interior += 1;
        }
    }
    interior
}

fn total_volume(m: &TetMesh) -> f64 {
    (0..m.tets.len()).map(|t| m.tet_volume(t)).sum()
}

fn min_volume(m: &TetMesh) -> f64 {
    (0..m.tets.len())
        .map(|t| m.tet_volume(t))
        .fold(f64::INFINITY, f64::min)
}

/// Grid points of an `n` cell grid with interior points jittered (deterministic in `seed`).
fn grid_points(n: [usize; 3], seed: u64) -> Vec<DVec3> {
    let mut pts = Vec::new();
    let mut s = seed;
    let mut rnd = || {
        s = mesh::synthetic::splitmix64(s);
        (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    for k in 0..=n[2] {
        for j in 0..=n[1] {
            for i in 0..=n[0] {
                let mut p = DVec3::new(i as f64, j as f64, k as f64);
                for (a, &v) in [i, j, k].iter().enumerate() {
                    if v > 0 && v < n[a] {
                        p[a] += 0.2 * rnd();
                    }
                }
                pts.push(p);
            }
        }
    }
    pts
}

/// A shuffled renumbering of `count` ids.
fn permutation(count: usize, seed: u64) -> Vec<u32> {
    let mut p: Vec<u32> = (0..count as u32).collect();
    let mut s = seed;
    for i in (1..count).rev() {
        s = mesh::synthetic::splitmix64(s);
        p.swap(i, (s % (i as u64 + 1)) as usize);
    }
    p
}

/// Hexes of the grid (VTK order), in renumbered ids; also returns the renumbered points.
fn renumbered(n: [usize; 3], seed: u64) -> (Vec<DVec3>, Vec<[u32; 8]>) {
    let pts = grid_points(n, seed);
    let perm = permutation(pts.len(), seed ^ 0xabc);
    let mut out = vec![DVec3::ZERO; pts.len()];
    for (old, &new) in perm.iter().enumerate() {
        out[new as usize] = pts[old];
    }
    let id = |i: usize, j: usize, k: usize| perm[i + (n[0] + 1) * (j + (n[1] + 1) * k)];
    let mut hexes = Vec::new();
    for k in 0..n[2] {
        for j in 0..n[1] {
            for i in 0..n[0] {
                hexes.push([
                    id(i, j, k),
                    id(i + 1, j, k),
                    id(i + 1, j + 1, k),
                    id(i, j + 1, k),
                    id(i, j, k + 1),
                    id(i + 1, j, k + 1),
                    id(i + 1, j + 1, k + 1),
                    id(i, j + 1, k + 1),
                ]);
            }
        }
    }
    (out, hexes)
}

fn soup(points: Vec<DVec3>, cells: &[(u8, Vec<u32>)]) -> CellSoup {
    let mut types = Vec::new();
    let mut offsets = Vec::new();
    let mut connectivity = Vec::new();
    for (t, c) in cells {
        types.push(*t);
        connectivity.extend_from_slice(c);
        offsets.push(connectivity.len());
    }
    let ids: Vec<f64> = (0..cells.len()).map(|c| c as f64).collect();
    CellSoup {
        points,
        topology: Topology::Unstructured {
            types,
            offsets,
            connectivity,
        },
        point_arrays: Vec::new(),
        cell_arrays: vec![DataArray::new("cell_id", 1, ids)],
    }
}

fn size_of(n: [usize; 3]) -> DVec3 {
    DVec3::new(n[0] as f64, n[1] as f64, n[2] as f64)
}

fn check(m: &TetMesh, n: [usize; 3]) {
    check_conforming(m, size_of(n));
    let vol = (n[0] * n[1] * n[2]) as f64;
    assert!((total_volume(m) - vol).abs() < 1e-9 * vol, "volume");
    assert!(min_volume(m) > 0.0, "inverted or flat tet");
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, rng_seed: proptest::test_runner::RngSeed::Fixed(3), ..ProptestConfig::default() })]

    #[test]
    fn structured_grids_conform(ni in 1usize..5, nj in 1usize..5, nk in 1usize..5, seed in any::<u64>(), ok in 0usize..3) {
        let n = [ni, nj, nk];
        let soup = CellSoup {
            points: grid_points(n, seed),
            topology: Topology::Structured { dims: [ni + 1, nj + 1, nk + 1], origin: [0, 0, ok], cell_type: VTK_HEXAHEDRON, blank: Vec::new() },
            point_arrays: Vec::new(),
            cell_arrays: vec![DataArray::new("c", 1, (0..ni * nj * nk).map(|c| c as f64).collect())],
        };
        let t = tetrahedralize(soup).unwrap();
        prop_assert_eq!(t.mesh.tets.len(), 5 * ni * nj * nk);
        prop_assert_eq!(t.mesh.source_cells, (ni * nj * nk) as u64);
        check(&t.mesh, n);
        // Cell arrays are replicated: tet t carries its hex's value.
        let c = t.mesh.cell_array("c").unwrap();
        for (q, v) in c.values.iter().enumerate() {
            prop_assert_eq!(*v, (q / 5) as f64);
        }
    }

    #[test]
    fn unstructured_hexes_conform(ni in 1usize..4, nj in 1usize..4, nk in 1usize..4, seed in any::<u64>()) {
        let n = [ni, nj, nk];
        let (pts, hexes) = renumbered(n, seed);
        let cells: Vec<(u8, Vec<u32>)> = hexes.iter().map(|h| (VTK_HEXAHEDRON, h.to_vec())).collect();
        let t = tetrahedralize(soup(pts, &cells)).unwrap();
        let count = t.mesh.tets.len();
        prop_assert!(count >= 5 * hexes.len() && count <= 6 * hexes.len());
        check(&t.mesh, n);
        // Each tet carries its own hex's id and lies inside that hex's index box.
        let ids = t.mesh.cell_array("cell_id").unwrap();
        prop_assert_eq!(ids.len(), count);
        for (q, tet) in t.mesh.tets.iter().enumerate() {
            let h = &hexes[ids.values[q] as usize];
            prop_assert!(tet.iter().all(|v| h.contains(v)));
        }
    }

    #[test]
    fn wedges_conform(ni in 1usize..4, nj in 1usize..4, nk in 1usize..4, seed in any::<u64>()) {
        let n = [ni, nj, nk];
        let (pts, hexes) = renumbered(n, seed);
        let mut cells = Vec::new();
        for h in &hexes {
            cells.push((VTK_WEDGE, vec![h[0], h[3], h[1], h[4], h[7], h[5]]));
            cells.push((VTK_WEDGE, vec![h[1], h[3], h[2], h[5], h[7], h[6]]));
        }
        let t = tetrahedralize(soup(pts, &cells)).unwrap();
        prop_assert_eq!(t.mesh.tets.len(), 3 * cells.len());
        check(&t.mesh, n);
    }

    #[test]
    fn hexes_and_pyramids_conform(ni in 1usize..4, nj in 1usize..4, nk in 1usize..3, seed in any::<u64>(), mask in any::<u64>()) {
        let n = [ni, nj, nk];
        let (mut pts, hexes) = renumbered(n, seed);
        let mut cells = Vec::new();
        let mut pyramids = 0;
        for (c, h) in hexes.iter().enumerate() {
            if mask >> (c % 64) & 1 == 0 {
                cells.push((VTK_HEXAHEDRON, h.to_vec()));
                continue;
            }
            // Six pyramids from the hex's centre, bases wound towards the apex.
            let centre = h.iter().map(|&v| pts[v as usize]).sum::<DVec3>() / 8.0;
            let apex = pts.len() as u32;
            pts.push(centre);
            for f in [[0, 1, 2, 3], [4, 5, 6, 7], [0, 1, 5, 4], [1, 2, 6, 5], [2, 3, 7, 6], [3, 0, 4, 7]] {
                let mut b: Vec<u32> = f.iter().map(|&l| h[l]).collect();
                let p: Vec<DVec3> = b.iter().map(|&v| pts[v as usize]).collect();
                let normal = (p[1] - p[0]).cross(p[2] - p[0]);
                if normal.dot(centre - p[0]) < 0.0 {
                    b.reverse();
                }
                b.push(apex);
                cells.push((VTK_PYRAMID, b));
                pyramids += 1;
            }
        }
        let t = tetrahedralize(soup(pts, &cells)).unwrap();
        let hex_count = cells.len() - pyramids;
        prop_assert!(t.mesh.tets.len() >= 5 * hex_count + 2 * pyramids);
        prop_assert!(t.mesh.tets.len() <= 6 * hex_count + 2 * pyramids);
        check(&t.mesh, n);
    }
}

/// Every ordering of node ids on one cell: the right tet count, positive tets, exact volume.
#[test]
fn single_cells_under_every_id_order() {
    let cube: Vec<DVec3> = [
        [0, 0, 0],
        [1, 0, 0],
        [1, 1, 0],
        [0, 1, 0],
        [0, 0, 1],
        [1, 0, 1],
        [1, 1, 1],
        [0, 1, 1],
    ]
    .iter()
    .map(|c| DVec3::new(c[0] as f64, c[1] as f64, c[2] as f64))
    .collect();
    let wedge: Vec<DVec3> = [
        [0, 0, 0],
        [0, 1, 0],
        [1, 0, 0],
        [0, 0, 1],
        [0, 1, 1],
        [1, 0, 1],
    ]
    .iter()
    .map(|c| DVec3::new(c[0] as f64, c[1] as f64, c[2] as f64))
    .collect();
    let mut pyramid = cube[..4].to_vec();
    pyramid.push(DVec3::new(0.5, 0.5, 1.0));
    let mut five = 0;
    for seed in 0..400u64 {
        for (ty, pts, vol, counts) in [
            (VTK_HEXAHEDRON, &cube, 1.0, [5usize, 6]),
            (VTK_WEDGE, &wedge, 0.5, [3, 3]),
            (VTK_PYRAMID, &pyramid, 1.0 / 3.0, [2, 2]),
        ] {
            let perm = permutation(pts.len(), seed);
            let mut placed = vec![DVec3::ZERO; pts.len()];
            for (l, &g) in perm.iter().enumerate() {
                placed[g as usize] = pts[l];
            }
            let t = tetrahedralize(soup(placed, &[(ty, perm.clone())])).unwrap();
            let k = t.mesh.tets.len();
            assert!(counts.contains(&k), "type {ty}: {k} tets");
            if ty == VTK_HEXAHEDRON && k == 5 {
                five += 1;
            }
            assert!((total_volume(&t.mesh) - vol).abs() < 1e-12);
            assert!(min_volume(&t.mesh) > 0.0);
            assert_eq!(t.cell_counts.get(&ty), Some(&1));
        }
    }
    // 8 of the 8! id orders put every face's smallest node on one inscribed tet only rarely;
    // both splits must occur over 400 orders.
    assert!(five > 0 && five < 400, "5-tet splits: {five}");
}

#[test]
fn voxels_tets_and_surface_cells() {
    let pts: Vec<DVec3> = (0..8)
        .map(|v| DVec3::new((v & 1) as f64, (v >> 1 & 1) as f64, (v >> 2) as f64))
        .collect();
    let cells = vec![
        (VTK_VOXEL, (0..8).collect::<Vec<u32>>()),
        (VTK_TETRA, vec![0, 1, 2, 4]),
        (VTK_TRIANGLE, vec![0, 1, 2]),
    ];
    let t = tetrahedralize(soup(pts, &cells)).unwrap();
    // Voxel (unit cube) 5 or 6 tets plus the tetra; the triangle goes to the surface.
    let vol = total_volume(&t.mesh);
    assert!((vol - (1.0 + 1.0 / 6.0)).abs() < 1e-12, "{vol}");
    assert!(min_volume(&t.mesh) > 0.0);
    assert_eq!(t.surface.triangles.len(), 1);
    assert_eq!(t.surface.points.len(), 3);
    assert_eq!(t.mesh.source_cells, 3);
    // The tetra is the last tet, carrying cell id 1.
    let ids = t.mesh.cell_array("cell_id").unwrap();
    assert_eq!(ids.values.last(), Some(&1.0));
}

#[test]
fn bad_cells_are_errors() {
    let pts = vec![DVec3::ZERO; 4];
    assert!(tetrahedralize(soup(pts.clone(), &[(VTK_TETRA, vec![0, 1, 2, 9])])).is_err());
    assert!(tetrahedralize(soup(pts.clone(), &[(VTK_HEXAHEDRON, vec![0, 1, 2, 3])])).is_err());
    assert!(tetrahedralize(soup(pts.clone(), &[(42, vec![0, 1, 2, 3])])).is_err());
    assert!(tetrahedralize(soup(pts, &[(VTK_TRIANGLE, vec![0, 1])])).is_err());
}

/// A left-handed structured grid (x mirrored) is flipped as a whole into positive tets.
#[test]
fn left_handed_grid_is_flipped() {
    let n = [2, 2, 2];
    let pts: Vec<DVec3> = grid_points(n, 5)
        .into_iter()
        .map(|p| DVec3::new(-p.x, p.y, p.z))
        .collect();
    let soup = CellSoup {
        points: pts,
        topology: Topology::Structured {
            dims: [3, 3, 3],
            origin: [0, 0, 0],
            cell_type: VTK_HEXAHEDRON,
            blank: Vec::new(),
        },
        point_arrays: Vec::new(),
        cell_arrays: Vec::new(),
    };
    let t = tetrahedralize(soup).unwrap();
    assert!(min_volume(&t.mesh) > 0.0);
    assert!((total_volume(&t.mesh) - 8.0).abs() < 1e-9);
}
