//! The paper's synthetic data set, `synthetic:N`: (N+1)³ points on the unit cube, N³ hexes × 5
//! tets, interior points jittered by up to ±0.1 grid spacing per axis, and a smooth scalar field.
//!
//! Every point is a pure function of (seed, point id) — a splitmix64 hash, no RNG state — so
//! each rank generates its share (a slab of z layers) on its own and all shares agree with the
//! whole mesh.

use geom::DVec3;
use rayon::prelude::*;

use crate::tetra::{tetrahedralize, CellSoup, Topology, VTK_HEXAHEDRON};
use crate::{DataArray, TetMesh};

/// The largest N whose (N+1)³ points fit 32-bit point indices.
pub const MAX_N: usize = 1624;
/// The fixed seed of `synthetic:N`.
pub const SEED: u64 = 0x7e55_e7a0_2007_0001;
/// Name of the generated point scalar.
pub const SCALAR_NAME: &str = "scalar";

/// splitmix64's output function: a well-mixed 64-bit hash of `x`.
pub fn splitmix64(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// A uniform value in [-1, 1) from (seed, point id, axis).
fn unit(seed: u64, id: u64, axis: u64) -> f64 {
    let h = splitmix64(seed ^ splitmix64(id.wrapping_mul(3).wrapping_add(axis)));
    ((h >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
}

/// Position of grid point (i, j, k) of `synthetic:n`.
pub fn point(n: usize, i: usize, j: usize, k: usize) -> DVec3 {
    let h = 1.0 / n as f64;
    let id = (i + (n + 1) * (j + (n + 1) * k)) as u64;
    let mut p = DVec3::new(i as f64, j as f64, k as f64) * h;
    let interior = |v: usize| v > 0 && v < n;
    if interior(i) && interior(j) && interior(k) {
        let d = DVec3::new(unit(SEED, id, 0), unit(SEED, id, 1), unit(SEED, id, 2));
        p += d * (0.1 * h);
    }
    p
}

/// The scalar field: three Gaussian blobs and a swirl around the cube's vertical axis.
pub fn field(p: DVec3) -> f64 {
    const BLOBS: [([f64; 3], f64, f64); 3] = [
        ([0.30, 0.30, 0.30], 0.12, 1.0),
        ([0.70, 0.62, 0.40], 0.15, 0.8),
        ([0.50, 0.70, 0.78], 0.10, 0.9),
    ];
    let mut s = 0.0;
    for (c, sigma, a) in BLOBS {
        let d2 = (p - DVec3::from_array(c)).length_squared();
        s += a * (-d2 / (2.0 * sigma * sigma)).exp();
    }
    let (dx, dy) = (p.x - 0.5, p.y - 0.5);
    let r = (dx * dx + dy * dy).sqrt();
    let theta = dy.atan2(dx);
    let ring = (-((r - 0.32) / 0.07).powi(2)).exp();
    s + 0.5 * ring * (0.5 + 0.5 * (3.0 * theta + 9.0 * p.z).cos())
}

/// Hex layers `[k0, k1)` of rank `rank` of `size` (as even as possible; earlier ranks get the
/// extra layers).
pub fn slab(layers: usize, rank: usize, size: usize) -> (usize, usize) {
    let size = size.max(1);
    let base = layers / size;
    let extra = layers % size;
    let k0 = rank * base + rank.min(extra);
    let k1 = k0 + base + usize::from(rank < extra);
    (k0.min(layers), k1.min(layers))
}

/// The whole `synthetic:n` mesh: 5·n³ tets.
pub fn synthetic(n: usize) -> TetMesh {
    synthetic_share(n, 0, 1)
}

/// Rank `rank`'s share of `synthetic:n` out of `size`: the z-slab of hex layers given by
/// [`slab`], its points numbered locally (plane k0 first). The share's `source_cells` are its
/// own hexes, so the sum over ranks is n³. An empty mesh when the rank has no layer or
/// `n > MAX_N`.
pub fn synthetic_share(n: usize, rank: usize, size: usize) -> TetMesh {
    let n = n.max(1);
    if n > MAX_N {
        return TetMesh::default();
    }
    let (k0, k1) = slab(n, rank, size);
    if k0 >= k1 {
        return TetMesh::default();
    }
    let m = n + 1;
    let planes = k1 - k0 + 1;
    let mut points = vec![DVec3::ZERO; m * m * planes];
    points
        .par_chunks_mut(m * m)
        .enumerate()
        .for_each(|(kl, plane)| {
            for (q, p) in plane.iter_mut().enumerate() {
                *p = point(n, q % m, q / m, k0 + kl);
            }
        });
    let scalar: Vec<f64> = points.par_iter().map(|&p| field(p)).collect();
    let soup = CellSoup {
        points,
        topology: Topology::Structured {
            dims: [m, m, planes],
            origin: [0, 0, k0],
            cell_type: VTK_HEXAHEDRON,
            blank: Vec::new(),
        },
        point_arrays: vec![DataArray::new(SCALAR_NAME, 1, scalar)],
        cell_arrays: Vec::new(),
    };
    // The soup is consistent by construction: the grid matches its points and arrays.
    match tetrahedralize(soup) {
        Ok(t) => t.mesh,
        Err(_) => TetMesh::default(),
    }
}
