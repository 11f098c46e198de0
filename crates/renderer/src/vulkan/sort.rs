//! Visibility sort of tets, back to front, by a perspective-correct distance from the eye.
//!
//! Both keys are power distances of the eye to a sphere per tet, key(e) = |e − m|² − w, so
//! one frame loop serves both ([`SortKey`]):
//! - [`SortKey::Centroid`] (the default): the squared distance from the eye to the centroid.
//!   Robust on any mesh; a heuristic: two adjacent tets are misordered when the eye lies
//!   between their shared face's plane and the bisector plane of their centroids (thin slivers
//!   of the image near silhouettes; exact for mirror-image neighbours).
//! - [`SortKey::Power`]: the power distance to the circumsphere. For two tets sharing a face
//!   the radical plane of their circumspheres is that face's plane, so a locally Delaunay pair
//!   is always ordered right and a Delaunay mesh gets a true visibility order (Edelsbrunner
//!   1989); but a non-Delaunay pair is ordered exactly backwards, so use it only for Delaunay
//!   meshes. Cospherical tets (one hexahedron of a tetrahedralized grid) tie and are broken
//!   by a weight [`LAMBDA`] of the centroid distance.
//!
//! No sort resolves visibility cycles. For parallel projection the eye moves to infinity
//! against the view direction and the key becomes the depth of m along it. Flat tets use
//! their centroid.

use geom::DVec3;
use rayon::prelude::*;

/// Weight of the centroid distance in the key (tie-break of cospherical tets).
pub const LAMBDA: f64 = 1e-6;

/// Which distance orders the tets.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum SortKey {
    #[default]
    Centroid,
    Power,
}

/// Per tet (m, K): key(e) = K − 2 e·m = power distance − |e|² (the |e|² term is common).
pub fn prepare(points: &[[f32; 3]], tets: &[[u32; 4]], mode: SortKey) -> Vec<[f64; 4]> {
    tets.par_iter()
        .map(|t| {
            let p = t.map(|i| {
                let q = points[i as usize];
                DVec3::new(f64::from(q[0]), f64::from(q[1]), f64::from(q[2]))
            });
            let g = (p[0] + p[1] + p[2] + p[3]) * 0.25;
            let (u, v, w) = (p[1] - p[0], p[2] - p[0], p[3] - p[0]);
            let det = u.dot(v.cross(w));
            let scale = u.length() * v.length() * w.length();
            let (m, k) = if mode == SortKey::Power && det.abs() > 1e-12 * scale && scale > 0.0 {
                let o = (v.cross(w) * u.length_squared()
                    + w.cross(u) * v.length_squared()
                    + u.cross(v) * w.length_squared())
                    / (2.0 * det);
                let c = p[0] + o;
                // |c|² − r² = |a + o|² − |o|² = |a|² + 2 a·o
                let cr = p[0].length_squared() + 2.0 * p[0].dot(o);
                (
                    c * (1.0 - LAMBDA) + g * LAMBDA,
                    cr * (1.0 - LAMBDA) + g.length_squared() * LAMBDA,
                )
            } else {
                (g, g.length_squared())
            };
            [m.x, m.y, m.z, k]
        })
        .collect()
}

fn ordered(x: f64) -> u64 {
    let b = x.to_bits();
    if b >> 63 == 1 {
        !b
    } else {
        b | (1 << 63)
    }
}

/// Tet indices far to near. `eye` is the camera position (perspective), or `None` with
/// `dir` the unit view direction (parallel). `scratch` is reused across frames.
pub fn back_to_front(
    prep: &[[f64; 4]],
    eye: DVec3,
    dir: DVec3,
    parallel: bool,
    scratch: &mut Vec<(u64, u32)>,
    order: &mut Vec<u32>,
) {
    prep.par_iter()
        .enumerate()
        .map(|(i, q)| {
            let m = DVec3::new(q[0], q[1], q[2]);
            let d = if parallel {
                dir.dot(m)
            } else {
                q[3] - 2.0 * eye.dot(m)
            };
            (!ordered(d), i as u32)
        })
        .collect_into_vec(scratch);
    scratch.par_sort_unstable_by_key(|p| p.0);
    scratch.par_iter().map(|p| p.1).collect_into_vec(order);
}

#[cfg(test)]
mod tests {
    use super::*;

    fn order(points: &[[f32; 3]], mode: SortKey, eye: DVec3, dir: DVec3, par: bool) -> Vec<u32> {
        let prep = prepare(points, &[[0, 1, 2, 3], [0, 1, 2, 4]], mode);
        let (mut s, mut o) = (Vec::new(), Vec::new());
        back_to_front(&prep, eye, dir, par, &mut s, &mut o);
        o
    }

    #[test]
    fn stacked_tets_far_one_first() {
        // Two tets sharing face (0, 1, 2) in z = 0, apexes above (tet 0) and below (tet 1).
        let p = [
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.3, 0.2, 1.0],
            [0.3, 0.2, -1.0],
        ];
        for mode in [SortKey::Centroid, SortKey::Power] {
            assert_eq!(
                order(&p, mode, DVec3::new(0.2, 0.2, 5.0), DVec3::Z, false),
                [1, 0]
            );
            assert_eq!(
                order(&p, mode, DVec3::new(0.2, 0.2, -5.0), DVec3::Z, false),
                [0, 1]
            );
            // Parallel, looking down −z from above: the lower tet is farther.
            assert_eq!(order(&p, mode, DVec3::ZERO, DVec3::NEG_Z, true), [1, 0]);
            assert_eq!(order(&p, mode, DVec3::ZERO, DVec3::Z, true), [0, 1]);
        }
    }

    #[test]
    fn power_key_orders_a_delaunay_pair_by_its_shared_face() {
        // A locally Delaunay pair; the eye is far to the side just above the shared plane, where
        // tet 1's centroid is nearer than tet 0's although tet 0 is in front.
        let p = [
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.3, 0.2, 1.0],
            [2.0, 2.0, -0.5],
        ];
        let eye = DVec3::new(30.0, 30.0, 0.5);
        assert_eq!(order(&p, SortKey::Power, eye, DVec3::Z, false), [1, 0]);
        assert_eq!(order(&p, SortKey::Centroid, eye, DVec3::Z, false), [0, 1]);
    }
}
