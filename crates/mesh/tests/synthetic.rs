//! `synthetic:N`: counts, the jitter bounds, exact volume, positive tets, and rank shares that
//! agree with the whole mesh.

use std::collections::HashMap;

use mesh::synthetic::{point, slab, synthetic, synthetic_share, SCALAR_NAME};

#[test]
fn counts_volume_and_jitter() {
    let n = 6;
    let m = synthetic(n);
    assert_eq!(m.tets.len(), 5 * n * n * n);
    assert_eq!(m.points.len(), (n + 1).pow(3));
    assert_eq!(m.source_cells, (n * n * n) as u64);
    let vols: Vec<f64> = (0..m.tets.len()).map(|t| m.tet_volume(t)).collect();
    assert!(vols.iter().all(|&v| v > 0.0));
    assert!((vols.iter().sum::<f64>() - 1.0).abs() < 1e-12);
    let h = 1.0 / n as f64;
    let mut moved = 0;
    for k in 0..=n {
        for j in 0..=n {
            for i in 0..=n {
                let p = m.points[i + (n + 1) * (j + (n + 1) * k)];
                assert_eq!(p, point(n, i, j, k));
                let grid = [i, j, k].map(|v| v as f64 * h);
                let interior = [i, j, k].iter().all(|&v| v > 0 && v < n);
                for a in 0..3 {
                    let d = p[a] - grid[a];
                    if interior {
                        assert!(d.abs() <= 0.1 * h + 1e-15);
                        moved += (d != 0.0) as usize;
                    } else {
                        assert_eq!(d, 0.0);
                    }
                }
            }
        }
    }
    assert_eq!(moved, 3 * (n - 1).pow(3));
    let s = m.point_array(SCALAR_NAME).unwrap();
    let (lo, hi) = s.range(None).unwrap();
    assert!(lo >= 0.0 && hi > 0.5 && hi - lo > 0.5, "{lo}..{hi}");
}

#[test]
fn interior_faces_are_shared_by_two_tets() {
    let m = synthetic(5);
    let mut faces: HashMap<[u32; 3], u32> = HashMap::new();
    for t in &m.tets {
        for skip in 0..4 {
            let mut f: Vec<u32> = (0..4).filter(|&q| q != skip).map(|q| t[q]).collect();
            f.sort_unstable();
            *faces.entry([f[0], f[1], f[2]]).or_insert(0) += 1;
        }
    }
    let boundary = faces.values().filter(|&&c| c == 1).count();
    assert!(faces.values().all(|&c| c <= 2));
    // 6 sides x 25 quads x 2 triangles.
    assert_eq!(boundary, 6 * 25 * 2);
}

#[test]
fn shares_agree_with_the_whole() {
    let n = 7;
    let whole = synthetic(n);
    let plane = (n + 1) * (n + 1);
    for size in [1, 2, 3, 4, 9] {
        let mut tets = 0;
        for r in 0..size {
            let s = synthetic_share(n, r, size);
            let (k0, k1) = slab(n, r, size);
            assert_eq!(s.tets.len(), 5 * (n + 1 - 1) * n * (k1 - k0));
            tets += s.tets.len();
            if k1 == k0 {
                assert!(s.points.is_empty());
                continue;
            }
            assert_eq!(s.points[..], whole.points[k0 * plane..(k1 + 1) * plane]);
            let off = (k0 * plane) as u32;
            for (a, b) in s.tets.iter().zip(&whole.tets[k0 * n * n * 5..]) {
                assert_eq!(a.map(|v| v + off), *b);
            }
            let sv = &s.point_array(SCALAR_NAME).unwrap().values;
            assert_eq!(
                sv[..],
                whole.point_array(SCALAR_NAME).unwrap().values[k0 * plane..(k1 + 1) * plane]
            );
        }
        assert_eq!(tets, whole.tets.len());
    }
    assert_eq!(slab(10, 0, 3), (0, 4));
    assert_eq!(slab(10, 1, 3), (4, 7));
    assert_eq!(slab(10, 2, 3), (7, 10));
}
