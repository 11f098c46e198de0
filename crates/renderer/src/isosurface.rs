//! Isosurfaces by marching tetrahedra, on a rank's [`Piece`] (rendering) or a whole
//! [`mesh::TetMesh`] (files).
//!
//! A vertex is *inside* when its scalar is ≥ the value. A tet with one or three inside vertices
//! gives one triangle, with two a quad (two triangles), with its corners on the crossing edges
//! at the linear interpolation point t = (value − s_a)/(s_b − s_a). Corners on the same edge are
//! shared between tets (the mesh is welded along shared edges). Triangles are oriented so that
//! their normal points towards lower scalars; zero-area triangles are dropped. Shading is flat:
//! backends use each triangle's geometric normal (see [`crate::scene::shade`]).

use crate::backend::{OpaqueMesh, Piece};
use crate::transfer::TransferFunction;
use geom::DVec3;
use std::collections::HashMap;

/// Triangles of the isosurface at `value` of a tet mesh of `np` points given through
/// accessors; tets with an index ≥ `np` are skipped.
fn march(
    tets: &[[u32; 4]],
    np: u32,
    point: impl Fn(u32) -> DVec3,
    scalar: impl Fn(u32) -> f64,
    value: f64,
) -> (Vec<DVec3>, Vec<[u32; 3]>) {
    let mut points = Vec::new();
    let mut tris = Vec::new();
    let mut on_edge: HashMap<(u32, u32), u32> = HashMap::new();
    let mut corner = |a: u32, b: u32, points: &mut Vec<DVec3>| -> u32 {
        let key = (a.min(b), a.max(b));
        *on_edge.entry(key).or_insert_with(|| {
            let (sa, sb) = (scalar(key.0), scalar(key.1));
            let t = if sb != sa {
                ((value - sa) / (sb - sa)).clamp(0.0, 1.0)
            } else {
                0.5
            };
            points.push(point(key.0).lerp(point(key.1), t));
            (points.len() - 1) as u32
        })
    };
    for tet in tets.iter().filter(|t| t.iter().all(|&i| i < np)) {
        let s = tet.map(&scalar);
        if s.iter().any(|v| !v.is_finite()) {
            continue;
        }
        let inside: Vec<usize> = (0..4).filter(|&i| s[i] >= value).collect();
        let outside: Vec<usize> = (0..4).filter(|&i| s[i] < value).collect();
        let v = |i: usize| tet[i];
        let faces: Vec<[u32; 3]> = match (inside.len(), outside.len()) {
            (1, 3) | (3, 1) => {
                let (lone, others) = if inside.len() == 1 {
                    (inside[0], &outside)
                } else {
                    (outside[0], &inside)
                };
                let c: Vec<u32> = others
                    .iter()
                    .map(|&o| corner(v(lone), v(o), &mut points))
                    .collect();
                vec![[c[0], c[1], c[2]]]
            }
            (2, 2) => {
                let (a, b, c, d) = (v(inside[0]), v(inside[1]), v(outside[0]), v(outside[1]));
                let ac = corner(a, c, &mut points);
                let ad = corner(a, d, &mut points);
                let bd = corner(b, d, &mut points);
                let bc = corner(b, c, &mut points);
                vec![[ac, ad, bd], [ac, bd, bc]]
            }
            _ => continue,
        };
        // a point on the inside, to orient the normals away from it
        let in_pt = point(v(inside[0]));
        for f in faces {
            let [p0, p1, p2] = f.map(|k| points[k as usize]);
            let n = (p1 - p0).cross(p2 - p0);
            if n.length_squared() <= 1e-30 * (p1 - p0).length_squared().max(1e-300) {
                continue;
            }
            let centroid = (p0 + p1 + p2) / 3.0;
            if n.dot(in_pt - centroid) > 0.0 {
                tris.push([f[0], f[2], f[1]]);
            } else {
                tris.push(f);
            }
        }
    }
    (points, tris)
}

/// The isosurface at `value` of a piece, as opaque geometry of one colour.
pub fn piece_isosurface(piece: &Piece, value: f64, color: [f32; 3]) -> OpaqueMesh {
    let np = piece.points.len().min(piece.scalars.len()) as u32;
    let (points, triangles) = march(
        &piece.tets,
        np,
        |i| {
            let p = piece.points[i as usize];
            DVec3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]))
        },
        |i| f64::from(piece.scalars[i as usize]),
        value,
    );
    OpaqueMesh {
        colors: vec![color; points.len()],
        points: points.iter().map(|p| p.as_vec3().to_array()).collect(),
        triangles,
        lines: Vec::new(),
    }
}

/// The isosurface at `value`, coloured by the colour map at the value (as ParaView colours a
/// contour by the contoured array).
pub fn piece_isosurface_colored(piece: &Piece, value: f64, tf: &TransferFunction) -> OpaqueMesh {
    let c = tf.color_at(value);
    piece_isosurface(piece, value, [c[0] as f32, c[1] as f32, c[2] as f32])
}

/// The isosurface at `value` of `mesh` with one scalar per point in `scalars` (e.g. a point
/// array's magnitudes), as a surface whose points carry the value as their scalar. Tets with an
/// out-of-range index are skipped.
pub fn mesh_isosurface(mesh: &mesh::TetMesh, scalars: &[f64], value: f64) -> mesh::Surface {
    let np = mesh.points.len().min(scalars.len()) as u32;
    let (points, triangles) = march(
        &mesh.tets,
        np,
        |i| mesh.points[i as usize],
        |i| scalars[i as usize],
        value,
    );
    let n = points.len();
    mesh::Surface {
        points,
        triangles,
        lines: Vec::new(),
        scalars: Some(vec![value; n]),
        colors: None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn one_tet(s: [f32; 4]) -> Piece {
        Piece {
            points: vec![
                [0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [0.0, 1.0, 0.0],
                [0.0, 0.0, 1.0],
            ],
            scalars: s.to_vec(),
            tets: vec![[0, 1, 2, 3]],
        }
    }

    #[test]
    fn one_inside_vertex_gives_one_triangle() {
        let m = piece_isosurface(&one_tet([1.0, 0.0, 0.0, 0.0]), 0.5, [1.0, 0.0, 0.0]);
        assert_eq!(m.triangles.len(), 1);
        let mut pts = m.points.clone();
        pts.sort_by(|a, b| a.partial_cmp(b).unwrap());
        assert_eq!(pts, vec![[0.0, 0.0, 0.5], [0.0, 0.5, 0.0], [0.5, 0.0, 0.0]]);
        // the normal points away from the inside vertex (the origin)
        let [a, b, c] = m.triangles[0].map(|i| geom::Vec3::from(m.points[i as usize]));
        assert!((b - a).cross(c - a).dot(geom::Vec3::ONE) > 0.0);
    }

    /// Total area of the triangles.
    fn area(m: &OpaqueMesh) -> f32 {
        m.triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| geom::Vec3::from(m.points[i as usize]));
                (b - a).cross(c - a).length() / 2.0
            })
            .sum()
    }

    #[test]
    fn two_inside_vertices_give_a_quad() {
        let m = piece_isosurface(&one_tet([1.0, 1.0, 0.0, 0.0]), 0.25, [1.0; 3]);
        assert_eq!(m.triangles.len(), 2);
        assert_eq!(m.points.len(), 4);
        // area of the quad: corners at t = 0.75 of the way from the inside vertices
        let area = area(&m);
        // corners: (0.25,0,0)... compute: edges 0-2 → (0,0.75,0), 0-3 → (0,0,0.75),
        // 1-3 → (0.25,0,0.75), 1-2 → (0.25,0.75,0): a 0.25 × 0.75·√2 rectangle
        assert!((area - 0.25 * 0.75 * 2f32.sqrt()).abs() < 1e-6, "{area}");
        assert!(piece_isosurface(&one_tet([1.0; 4]), 0.5, [1.0; 3])
            .triangles
            .is_empty());
    }

    #[test]
    fn cube_cross_section_is_welded_hexagon() {
        // the unit cube split into the 6 Kuhn tets, scalar x + y + z: the level 1.5 is the
        // regular hexagon with side √2/2, area 3√3/4
        let piece =
            crate::reference::scenes::grid_piece(1, [0.0; 3], [1.0; 3], |p| p[0] + p[1] + p[2]);
        let m = piece_isosurface(&piece, 1.5, [1.0; 3]);
        let area = area(&m);
        assert!((area - 3.0 * 3f32.sqrt() / 4.0).abs() < 1e-5, "{area}");
        let mut keys: Vec<[i32; 3]> = m
            .points
            .iter()
            .map(|p| p.map(|c| (c * 1000.0).round() as i32))
            .collect();
        keys.sort();
        let n = keys.len();
        keys.dedup();
        assert_eq!(keys.len(), n, "welded: no duplicate points");
        for p in &m.points {
            assert!((p[0] + p[1] + p[2] - 1.5).abs() < 1e-6);
        }
        let s = mesh_isosurface(
            &mesh::TetMesh {
                points: piece
                    .points
                    .iter()
                    .map(|p| geom::DVec3::from(geom::Vec3::from(*p)))
                    .collect(),
                tets: piece.tets.clone(),
                ..Default::default()
            },
            &piece
                .scalars
                .iter()
                .map(|&v| f64::from(v))
                .collect::<Vec<_>>(),
            1.5,
        );
        assert_eq!(s.triangles.len(), m.triangles.len());
    }
}
