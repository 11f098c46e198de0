//! The per-scene part of `cpu-ray`: face adjacency of the piece's tets and, per tet, a compact
//! record of its four outward face planes, its linear scalar and its four neighbours.
//!
//! Faces are matched by their sorted vertex indices (bucketed by the smallest index, then
//! sorted within a bucket). A face's plane is always computed from its sorted vertex triple,
//! in `f64` relative to the scene origin, then rounded to `f32`: the two tets sharing a face
//! compute the same bits and differ only by the sign (negation is exact), so the ray that
//! leaves one tet (n·d > 0) enters the other with exactly −n·d < 0 and the same t. Degenerate
//! tets (zero volume, non-finite) get no record of their own: faces towards them, faces shared
//! by more than two tets and unmatched faces are boundary faces.

use geom::{DVec3, Vec3};
use rayon::prelude::*;
use std::sync::atomic::{AtomicU32, Ordering};

/// Neighbour index of a boundary face.
pub const BOUNDARY: u32 = u32::MAX;

/// Relative size below which a tet counts as degenerate: det² ≤ DEGENERATE·l⁶, l its longest
/// edge (a volume under a millionth of the cube of that edge: flat up to f32 rounding). The
/// longest edge, not the edges at one corner: a needle whose corner pair nearly coincides
/// passes a corner test but its planes, in f32, bound nothing.
const DEGENERATE: f64 = 1e-12;

/// One tet as the walk reads it (96 bytes). Face k is opposite vertex k; planes are stored
/// component by component so that the four faces are tested in one 4-lane vector.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(C, align(32))]
pub struct TetRec {
    /// Outward normals' x, y, z and offsets e (the plane is n·p = e, p relative to the origin).
    pub nx: [f32; 4],
    pub ny: [f32; 4],
    pub nz: [f32; 4],
    pub e: [f32; 4],
    /// Scalar s(p) = g·p + c (raw scalar units, p relative to the origin): (gx, gy, gz, c).
    pub grad: [f32; 4],
    /// The tet across each face, or [`BOUNDARY`].
    pub nbr: [u32; 4],
}

/// A face of the piece's boundary: its tet and which face (opposite vertex `face`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BoundaryFace {
    pub tet: u32,
    pub face: u8,
}

/// The walkable form of one piece.
#[derive(Clone, Debug, Default)]
pub struct Topology {
    /// The origin planes and scalars are relative to (the centre of the points' bounds).
    pub origin: DVec3,
    /// The diagonal of the points' bounds (0 when empty).
    pub diagonal: f64,
    /// The corners of the bounds of the finite points (all at 0 when there are none): the
    /// valid tets lie inside.
    pub corners: [DVec3; 8],
    /// One record per tet of the piece (a degenerate one: all boundary, never entered).
    pub tets: Vec<TetRec>,
    /// Whether each tet is usable (not degenerate).
    pub valid: Vec<bool>,
    pub boundary: Vec<BoundaryFace>,
    /// Tets left out as degenerate.
    pub degenerate: usize,
    /// Interior faces (matched pairs).
    pub interior_faces: usize,
}

/// The vertices of face `f` (opposite vertex `f`) in sorted order.
#[inline]
pub fn face_vertices(t: &[u32; 4], f: usize) -> [u32; 3] {
    let mut v = [0u32; 3];
    let mut n = 0;
    for (k, &x) in t.iter().enumerate() {
        if k != f {
            v[n] = x;
            n += 1;
        }
    }
    v.sort_unstable();
    v
}

fn point(points: &[[f32; 3]], i: u32, origin: DVec3) -> DVec3 {
    let p = points[i as usize];
    DVec3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2])) - origin
}

/// The record of one tet (neighbours unset), or None when degenerate.
fn record(points: &[[f32; 3]], scalars: &[f32], t: &[u32; 4], origin: DVec3) -> Option<TetRec> {
    let p: [DVec3; 4] = std::array::from_fn(|k| point(points, t[k], origin));
    if p.iter().any(|q| !q.is_finite()) {
        return None;
    }
    let (e1, e2, e3) = (p[1] - p[0], p[2] - p[0], p[3] - p[0]);
    let (c23, c31, c12) = (e2.cross(e3), e3.cross(e1), e1.cross(e2));
    let det = e1.dot(c23);
    let longest2 = geom::longest_edge_squared(&p);
    if !det.is_finite() || det * det <= DEGENERATE * longest2 * longest2 * longest2 {
        return None;
    }
    let s: [f64; 4] = std::array::from_fn(|k| f64::from(scalars[t[k] as usize]));
    let ds = [s[1] - s[0], s[2] - s[0], s[3] - s[0]];
    let g = (c23 * ds[0] + c31 * ds[1] + c12 * ds[2]) / det;
    let c = s[0] - g.dot(p[0]);
    let mut rec = TetRec {
        grad: [g.x as f32, g.y as f32, g.z as f32, c as f32],
        nbr: [BOUNDARY; 4],
        ..TetRec::default()
    };
    if !rec.grad.iter().all(|x| x.is_finite()) {
        rec.grad = [
            0.0,
            0.0,
            0.0,
            if s[0].is_finite() { s[0] as f32 } else { 0.0 },
        ];
    }
    for (f, opposite) in p.iter().enumerate() {
        let v = face_vertices(t, f);
        let q = v.map(|i| point(points, i, origin));
        let n = (q[1] - q[0]).cross(q[2] - q[0]);
        let n = n / n.length();
        if !n.is_finite() {
            return None;
        }
        let e = n.dot(q[0]);
        // Outward: the opposite vertex on the negative side.
        let sign = if n.dot(*opposite) - e > 0.0 {
            -1.0f32
        } else {
            1.0
        };
        let (n32, e32) = (n.as_vec3(), e as f32);
        rec.nx[f] = sign * n32.x;
        rec.ny[f] = sign * n32.y;
        rec.nz[f] = sign * n32.z;
        rec.e[f] = sign * e32;
    }
    Some(rec)
}

impl Topology {
    /// Builds the records and adjacency of `tets` over `points` with one scalar per point.
    /// Indices must be valid (see [`crate::scene::Scene::validate`]).
    pub fn build(points: &[[f32; 3]], scalars: &[f32], tets: &[[u32; 4]]) -> Topology {
        let to = |p: &[f32; 3]| DVec3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]));
        let finite = points.iter().filter(|p| p.iter().all(|x| x.is_finite()));
        let bounds = geom::Aabb::from_points(finite.map(to));
        let (origin, diagonal) = if bounds.is_empty() {
            (DVec3::ZERO, 0.0)
        } else {
            (bounds.center(), bounds.diagonal())
        };
        let (mut out, valid): (Vec<TetRec>, Vec<bool>) = tets
            .par_iter()
            .map(|t| match record(points, scalars, t, origin) {
                Some(r) => (r, true),
                None => (TetRec::default(), false),
            })
            .unzip();
        let nbr = match_faces(points.len(), tets, &valid);
        out.par_iter_mut().enumerate().for_each(|(i, r)| {
            for f in 0..4 {
                r.nbr[f] = nbr[4 * i + f].load(Ordering::Relaxed);
            }
        });
        let mut boundary = Vec::new();
        let mut interior = 0;
        for (i, r) in out.iter().enumerate() {
            if !valid[i] {
                continue;
            }
            for (f, &n) in r.nbr.iter().enumerate() {
                if n == BOUNDARY {
                    boundary.push(BoundaryFace {
                        tet: i as u32,
                        face: f as u8,
                    });
                } else {
                    interior += 1;
                }
            }
        }
        Topology {
            origin,
            diagonal,
            corners: if bounds.is_empty() {
                [DVec3::ZERO; 8]
            } else {
                bounds.corners()
            },
            degenerate: valid.iter().filter(|v| !**v).count(),
            tets: out,
            valid,
            boundary,
            interior_faces: interior / 2,
        }
    }

    /// Bytes per tet of the walk's data (records and flags; the boundary list not counted).
    pub fn bytes_per_tet() -> usize {
        std::mem::size_of::<TetRec>() + std::mem::size_of::<bool>()
    }
}

/// Per face slot (4·tet + face), the tet across it or [`BOUNDARY`]: faces of valid tets
/// bucketed by their smallest vertex, sorted within a bucket, equal keys paired when exactly
/// two share them.
fn match_faces(n_points: usize, tets: &[[u32; 4]], valid: &[bool]) -> Vec<AtomicU32> {
    let slots = 4 * tets.len();
    let nbr: Vec<AtomicU32> = (0..slots).map(|_| AtomicU32::new(BOUNDARY)).collect();
    let mut start = vec![0u32; n_points + 1];
    for (t, ok) in tets.iter().zip(valid) {
        if *ok {
            for f in 0..4 {
                start[face_vertices(t, f)[0] as usize + 1] += 1;
            }
        }
    }
    for i in 0..n_points {
        start[i + 1] += start[i];
    }
    let total = start[n_points] as usize;
    // Each entry: (v1, v2, slot).
    let mut items = vec![(0u32, 0u32, 0u32); total];
    let mut fill = start.clone();
    for (i, (t, ok)) in tets.iter().zip(valid).enumerate() {
        if *ok {
            for f in 0..4 {
                let v = face_vertices(t, f);
                let at = &mut fill[v[0] as usize];
                items[*at as usize] = (v[1], v[2], (4 * i + f) as u32);
                *at += 1;
            }
        }
    }
    let mut buckets: Vec<&mut [(u32, u32, u32)]> = Vec::with_capacity(n_points);
    let mut rest: &mut [(u32, u32, u32)] = &mut items;
    for i in 0..n_points {
        let len = (start[i + 1] - start[i]) as usize;
        let (b, r) = std::mem::take(&mut rest).split_at_mut(len);
        buckets.push(b);
        rest = r;
    }
    buckets.into_par_iter().with_min_len(1024).for_each(|b| {
        b.sort_unstable();
        let mut k = 0;
        while k < b.len() {
            let mut j = k + 1;
            while j < b.len() && (b[j].0, b[j].1) == (b[k].0, b[k].1) {
                j += 1;
            }
            if j - k == 2 {
                let (a, c) = (b[k].2, b[k + 1].2);
                nbr[a as usize].store(c / 4, Ordering::Relaxed);
                nbr[c as usize].store(a / 4, Ordering::Relaxed);
            }
            k = j;
        }
    });
    nbr
}

/// The walk's view of a ray: origin and direction relative to the topology's origin.
#[derive(Clone, Copy, Debug, Default)]
pub struct Ray {
    pub o: Vec3,
    pub d: Vec3,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::reference::scenes::grid_piece;

    #[test]
    fn grid_faces_match_and_planes_are_shared_exactly() {
        let p = grid_piece(3, [0.0; 3], [1.0; 3], |q| q[0] + 2.0 * q[1] - q[2]);
        let t = Topology::build(&p.points, &p.scalars, &p.tets);
        // 27 cubes × 6 tets; boundary: 6 sides × 9 squares × 2 triangles.
        assert_eq!(t.tets.len(), 162);
        assert_eq!(t.boundary.len(), 108);
        assert_eq!(t.interior_faces, (162 * 4 - 108) / 2);
        assert_eq!(t.degenerate, 0);
        for (i, r) in t.tets.iter().enumerate() {
            for f in 0..4 {
                let n = r.nbr[f];
                if n == BOUNDARY {
                    continue;
                }
                let o = &t.tets[n as usize];
                let g = (0..4).find(|&g| o.nbr[g] == i as u32).expect("symmetric");
                assert_eq!(
                    [o.nx[g], o.ny[g], o.nz[g], o.e[g]],
                    [-r.nx[f], -r.ny[f], -r.nz[f], -r.e[f]]
                );
            }
            // The scalar gradient of x + 2y − z.
            let g = r.grad;
            assert!(
                (g[0] - 1.0).abs() < 1e-5 && (g[1] - 2.0).abs() < 1e-5,
                "{g:?}"
            );
            assert!((g[2] + 1.0).abs() < 1e-5);
            // Outward: the centroid is behind every face.
            let c = p.tets[i].iter().fold(Vec3::ZERO, |a, &v| {
                a + (Vec3::from(p.points[v as usize]) - t.origin.as_vec3())
            }) * 0.25;
            for f in 0..4 {
                assert!(r.nx[f] * c.x + r.ny[f] * c.y + r.nz[f] * c.z < r.e[f]);
            }
        }
    }

    #[test]
    fn degenerate_tets_become_boundary() {
        let mut p = grid_piece(1, [0.0; 3], [1.0; 3], |q| q[0]);
        // A flat tet on the face z = 0: its neighbours lose it.
        p.tets.push([0, 1, 2, 3]);
        p.tets.push([0, 0, 1, 2]);
        let t = Topology::build(&p.points, &p.scalars, &p.tets);
        assert_eq!(t.degenerate, 2);
        assert_eq!(t.valid, [true, true, true, true, true, true, false, false]);
        assert_eq!(t.boundary.len(), 12);
        assert!(t.tets[6].nbr.iter().all(|&n| n == BOUNDARY));
    }

    /// A needle from a kd cut of heated disk: corners 0 and 1 are 3.4e-21 apart (near y = 0,
    /// where f32 resolves that), so its corner-0 edges give a fair shape while its volume is
    /// 1e-22 of its longest edge cubed. It is degenerate; a thin tet of fair shape is not.
    #[test]
    fn a_needle_with_nearly_coincident_corners_is_degenerate() {
        let points = vec![
            [-5.362, 4.228_562e-14, 1.121_112_5],
            [-5.362, 4.228_562_3e-14, 1.121_112_5],
            [-4.898_434, -0.863_726, 0.549_116_4],
            [-4.974, 5.694_056e-14, 0.549_116_4],
            [-4.974, 0.01, 0.6],
        ];
        let scalars = vec![0.0, 1.0, 2.0, 3.0, 4.0];
        assert_ne!(points[0][1], points[1][1], "the corners must differ in f32");
        let tets = vec![[0, 1, 2, 3], [0, 2, 3, 4]];
        let t = Topology::build(&points, &scalars, &tets);
        assert_eq!(t.valid, [false, true]);
        assert_eq!(t.degenerate, 1);
    }
}
