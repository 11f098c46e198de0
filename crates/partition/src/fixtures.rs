//! Meshes for tests and benchmarks: a jittered structured grid split five tets per hex (the
//! paper's "synthetic" data set at 100³), random tets, and splitting a mesh into rank shares.

use crate::select::SplitMix;
use geom::DVec3;
use mesh::{DataArray, TetMesh};

/// The linear field every fixture carries as point array `"scalar"`: 1 + 2x − 3y + 0.5z.
pub fn linear_field(p: DVec3) -> f64 {
    1.0 + 2.0 * p.x - 3.0 * p.y + 0.5 * p.z
}

fn uniform(rng: &mut SplitMix) -> f64 {
    (rng.next() >> 11) as f64 / (1u64 << 53) as f64
}

/// Point arrays `"scalar"` (the linear field) and `"vector"` (x, y², z), and cell array
/// `"cell_id"`.
fn with_arrays(points: Vec<DVec3>, tets: Vec<[u32; 4]>) -> TetMesh {
    let scalar = points.iter().map(|&p| linear_field(p)).collect();
    let vector = points.iter().flat_map(|p| [p.x, p.y * p.y, p.z]).collect();
    let ids = (0..tets.len()).map(|i| i as f64).collect();
    let n = tets.len() as u64;
    TetMesh {
        points,
        tets,
        point_arrays: vec![
            DataArray::new("scalar", 1, scalar),
            DataArray::new("vector", 3, vector),
        ],
        cell_arrays: vec![DataArray::new("cell_id", 1, ids)],
        source_cells: n,
    }
}

/// Orients a tet positively.
fn oriented(points: &[DVec3], mut t: [u32; 4]) -> [u32; 4] {
    let [a, b, c, d] = t.map(|i| points[i as usize]);
    if (b - a).cross(c - a).dot(d - a) < 0.0 {
        t.swap(2, 3);
    }
    t
}

/// An `n[0] × n[1] × n[2]` grid of hexahedra over the unit cube, interior points moved by up
/// to `jitter` of a cell in each direction, each hex split into five tets (alternating so that
/// faces match). `jitter = 0` gives the axis-aligned grid.
pub fn jittered_grid(n: [usize; 3], jitter: f64, seed: u64) -> TetMesh {
    let [nx, ny, nz] = n.map(|v| v.max(1));
    let mut rng = SplitMix(seed);
    let h = DVec3::new(1.0 / nx as f64, 1.0 / ny as f64, 1.0 / nz as f64);
    let mut points = Vec::with_capacity((nx + 1) * (ny + 1) * (nz + 1));
    for k in 0..=nz {
        for j in 0..=ny {
            for i in 0..=nx {
                let mut p = DVec3::new(i as f64, j as f64, k as f64) * h;
                let inner = [(i, nx), (j, ny), (k, nz)];
                for (axis, &(c, m)) in inner.iter().enumerate() {
                    let r = uniform(&mut rng) * 2.0 - 1.0;
                    if c > 0 && c < m {
                        p[axis] += r * jitter * h[axis];
                    }
                }
                points.push(p);
            }
        }
    }
    let id = |i: usize, j: usize, k: usize| (i + (nx + 1) * (j + (ny + 1) * k)) as u32;
    const EVEN: [[usize; 4]; 5] = [
        [1, 2, 4, 7],
        [0, 1, 2, 4],
        [3, 1, 2, 7],
        [5, 1, 4, 7],
        [6, 2, 4, 7],
    ];
    const ODD: [[usize; 4]; 5] = [
        [0, 3, 5, 6],
        [1, 0, 3, 5],
        [2, 0, 3, 6],
        [4, 0, 5, 6],
        [7, 3, 5, 6],
    ];
    let mut tets = Vec::with_capacity(5 * nx * ny * nz);
    for k in 0..nz {
        for j in 0..ny {
            for i in 0..nx {
                let v: [u32; 8] =
                    std::array::from_fn(|c| id(i + (c & 1), j + (c >> 1 & 1), k + (c >> 2)));
                let pattern = if (i + j + k) % 2 == 0 { &EVEN } else { &ODD };
                for t in pattern {
                    tets.push(oriented(&points, t.map(|c| v[c])));
                }
            }
        }
    }
    with_arrays(points, tets)
}

/// `n` independent random tets of size up to `size` in the unit cube (they may overlap).
pub fn random_tets(n: usize, size: f64, seed: u64) -> TetMesh {
    let mut rng = SplitMix(seed);
    let mut points = Vec::with_capacity(4 * n);
    let mut tets = Vec::with_capacity(n);
    for t in 0..n {
        let c = DVec3::new(uniform(&mut rng), uniform(&mut rng), uniform(&mut rng));
        for _ in 0..4 {
            let d = DVec3::new(uniform(&mut rng), uniform(&mut rng), uniform(&mut rng));
            points.push(c + (d - 0.5) * size);
        }
        let b = 4 * t as u32;
        tets.push(oriented(&points, [b, b + 1, b + 2, b + 3]));
    }
    with_arrays(points, tets)
}

/// The tets `range` of `mesh` with only the points they use (renumbered) and their arrays.
pub fn take(mesh: &TetMesh, range: std::ops::Range<usize>) -> TetMesh {
    let mut map = vec![u32::MAX; mesh.points.len()];
    let mut used = Vec::new();
    let tets: Vec<[u32; 4]> = mesh.tets[range.clone()]
        .iter()
        .map(|t| {
            t.map(|p| {
                let slot = &mut map[p as usize];
                if *slot == u32::MAX {
                    *slot = used.len() as u32;
                    used.push(p as usize);
                }
                *slot
            })
        })
        .collect();
    let point_arrays = mesh
        .point_arrays
        .iter()
        .map(|a| {
            let c = a.components;
            let v = used
                .iter()
                .flat_map(|&p| a.values[p * c..(p + 1) * c].to_vec())
                .collect();
            DataArray::new(a.name.clone(), c, v)
        })
        .collect();
    let cell_arrays = mesh
        .cell_arrays
        .iter()
        .map(|a| {
            let c = a.components;
            DataArray::new(
                a.name.clone(),
                c,
                a.values[range.start * c..range.end * c].to_vec(),
            )
        })
        .collect();
    TetMesh {
        points: used.iter().map(|&p| mesh.points[p]).collect(),
        tets,
        point_arrays,
        cell_arrays,
        source_cells: range.len() as u64,
    }
}

/// Contiguous shares of `n` cells over `ranks` ranks in a given layout.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Layout {
    /// Equal blocks.
    Even,
    /// Everything on rank 0.
    AllOnFirst,
    /// Uneven blocks with every other rank empty.
    Gappy,
}

/// The range of cells rank `rank` holds in `layout`.
pub fn share(n: usize, ranks: usize, rank: usize, layout: Layout) -> std::ops::Range<usize> {
    let ranks = ranks.max(1);
    match layout {
        Layout::Even => (n * rank / ranks)..(n * (rank + 1) / ranks),
        Layout::AllOnFirst => {
            if rank == 0 {
                0..n
            } else {
                n..n
            }
        }
        Layout::Gappy => {
            // Ranks 0, 2, 4, … hold blocks growing with the rank; odd ranks hold nothing.
            let weight = |r: usize| if r.is_multiple_of(2) { r + 1 } else { 0 };
            let total: usize = (0..ranks).map(weight).sum();
            let before: usize = (0..rank).map(weight).sum();
            (n * before / total)..(n * (before + weight(rank)) / total)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_volume_is_one_and_tets_are_positive() {
        let m = jittered_grid([4, 3, 5], 0.3, 1);
        assert_eq!(m.tets.len(), 5 * 60);
        let v: f64 = (0..m.tets.len()).map(|t| m.tet_volume(t)).sum();
        assert!((v - 1.0).abs() < 1e-12, "{v}");
        assert!((0..m.tets.len()).all(|t| m.tet_volume(t) > 0.0));
    }

    #[test]
    fn shares_cover_everything_once() {
        for layout in [Layout::Even, Layout::AllOnFirst, Layout::Gappy] {
            for ranks in 1..8 {
                let mut next = 0;
                for r in 0..ranks {
                    let s = share(101, ranks, r, layout);
                    assert_eq!(s.start, next);
                    next = s.end;
                }
                assert_eq!(next, 101);
            }
        }
        let m = jittered_grid([2, 2, 2], 0.2, 3);
        let part = take(&m, 5..12);
        assert_eq!(part.tets.len(), 7);
        assert_eq!(part.cell_arrays[0].values[0], 5.0);
        assert_eq!(
            part.points[part.tets[0][0] as usize],
            m.points[m.tets[5][0] as usize]
        );
    }
}
